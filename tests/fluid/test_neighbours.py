"""Cell-linked-list neighbour search equals brute force, also for particles on cell faces."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mpsfsi.fluid.neighbours import NeighbourList


def brute_force(x, radius):
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return [set(np.flatnonzero(row < radius * radius)) for row in d2]


def listed(nl):
    return [set(nl.nbr[i, :nl.cnt[i]]) for i in range(len(nl.cnt))]


def on_faces(nl, dim, rng, count):
    """Points whose coordinates lie exactly on cell faces (multiples of the cell size)."""
    k = rng.integers(0, 4, size=(count, dim))
    return nl.lo + k * nl.h


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("reach", [1, 2, 3])
def test_random_and_face_points_match_brute_force(dim, reach):
    rng = np.random.default_rng(dim * 10 + reach)
    lo, hi, radius = np.zeros(dim), np.full(dim, 1.0), 0.25
    nl = NeighbourList(lo, hi, radius, reach=reach)
    x = np.concatenate([rng.uniform(lo, hi, size=(300, dim)), on_faces(nl, dim, rng, 60),
                        on_faces(nl, dim, rng, 20) + radius * np.eye(dim)[0]])   # pairs exactly at the radius
    nl.build(x)
    assert listed(nl) == brute_force(x, radius)


@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_spacing_equal_to_cell_size(dim):
    """A lattice whose points all lie on cell faces, and whose radius equals a lattice distance."""
    nl = NeighbourList(np.zeros(dim), np.full(dim, 1.0), 0.2)
    counts = np.floor(1.0 / nl.h + 1e-9).astype(int) + 1
    x = np.stack(np.meshgrid(*[np.arange(c) * h for c, h in zip(counts, nl.h)], indexing="ij"), -1).reshape(-1, dim)
    nl.build(x)
    assert listed(nl) == brute_force(x, 0.2)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dim=st.sampled_from([2, 3]), n=st.integers(1, 120),
       radius=st.floats(0.05, 0.6), skin=st.floats(0.0, 0.1))
def test_hypothesis_matches_brute_force(seed, dim, n, radius, skin):
    rng = np.random.default_rng(seed)
    nl = NeighbourList(np.zeros(dim), np.ones(dim), radius, skin=skin)
    x = np.concatenate([rng.uniform(0, 1, (n, dim)), on_faces(nl, dim, rng, 10)])
    nl.build(x)
    assert listed(nl) == brute_force(x, radius + skin)
    sub, cnt = nl.restrict(x, radius)
    assert [set(sub[i, :cnt[i]]) for i in range(len(x))] == brute_force(x, radius)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dim=st.sampled_from([2, 3]), n=st.integers(1, 150),
       radius=st.floats(0.1, 0.5), fraction=st.floats(0.05, 1.0), skin=st.floats(0.0, 0.1))
def test_short_lists_hold_the_pairs_within_their_radius(seed, dim, n, radius, fraction, skin):
    """Particles built ``short`` list the pairs within short_radius + skin (searched over fewer
    cells), the others within radius + skin; restrictions to short_radius are exact for all."""
    rng = np.random.default_rng(seed)
    short_radius = fraction * radius
    nl = NeighbourList(np.zeros(dim), np.ones(dim), radius, skin=skin, short_radius=short_radius)
    x = np.concatenate([rng.uniform(0, 1, (n, dim)), on_faces(nl, dim, rng, 10)])
    short = rng.random(len(x)) < 0.5
    nl.build(x, short=short)
    full, near = brute_force(x, radius + skin), brute_force(x, short_radius + skin)
    assert listed(nl) == [near[i] if short[i] else full[i] for i in range(len(x))]
    sub, cnt = nl.restrict(x, short_radius)
    assert [set(sub[i, :cnt[i]]) for i in range(len(x))] == brute_force(x, short_radius)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dim=st.sampled_from([2, 3]), n=st.integers(1, 150),
       radius=st.floats(0.05, 0.3), fraction=st.floats(0.0, 0.5), skin=st.floats(0.0, 0.1),
       reach=st.integers(1, 3), short_fraction=st.floats(0.0, 1.0))
def test_lists_around_some_particles_hold_every_pair_near_them(seed, dim, n, radius, fraction, skin, reach,
                                                               short_fraction):
    """Built ``around`` some particles, every particle within radius + skin of one of them
    has its full list, and every ``short`` one within short_radius + skin of a listed
    particle with a full list its short list; the others (in cells out of reach) have
    empty ones."""
    rng = np.random.default_rng(seed)
    short_radius = 0.5 * radius
    nl = NeighbourList(np.zeros(dim), np.ones(dim), radius, skin=skin, reach=reach, short_radius=short_radius)
    x = np.concatenate([rng.uniform(0, 1, (n, dim)), on_faces(nl, dim, rng, 10)])
    around = rng.random(len(x)) < fraction
    short = ~around & (rng.random(len(x)) < short_fraction)
    nl.build(x, short=short, around=around)
    full, near = brute_force(x, radius + skin), brute_force(x, short_radius + skin)
    close = around | np.array([any(around[j] for j in full[i]) for i in range(len(x))], dtype=bool)
    beside = short & np.array([any(nl.listed[j] and not short[j] for j in near[i]) for i in range(len(x))], dtype=bool)
    assert np.all(nl.listed[close | beside])
    assert listed(nl) == [(near[i] if short[i] else full[i]) if nl.listed[i] else set() for i in range(len(x))]
    cells = np.minimum(np.floor(x / nl.h).astype(int), nl.dims[:dim] - 1)     # the grid's last cells hold x = 1

    def within(sources, cells_reach):
        return np.array([np.any(np.all(np.abs(cells[sources] - c) <= cells_reach, axis=1)) for c in cells], dtype=bool)

    first = within(around, reach)
    np.testing.assert_array_equal(nl.listed, first | (short & within(first & ~short, nl._short_reach)))


def test_masks_of_another_length_are_refused():
    nl = NeighbourList(np.zeros(2), np.ones(2), 0.2)
    with pytest.raises(ValueError, match=r"around has shape \(3,\), not \(5,\)"):
        nl.build(np.full((5, 2), 0.5), around=np.ones(3, bool))


def test_a_short_radius_beyond_the_radius_is_refused():
    with pytest.raises(ValueError, match="short_radius = 0.3: need 0 < short_radius <= radius = 0.2"):
        NeighbourList(np.zeros(2), np.ones(2), 0.2, short_radius=0.3)


def test_capacity_grows_and_lists_are_rebuilt_only_when_needed():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, (400, 2))
    nl = NeighbourList(np.zeros(2), np.ones(2), 0.3, skin=0.1)
    nl.build(x)                       # the first capacity (8) overflows: it must grow
    assert nl.nbr.shape[1] >= nl.cnt.max()
    half = np.arange(400) < 200
    assert not nl.update(x + [0.3, 0.0])            # a translation by three skins moves no pair
    assert not nl.update(x + 0.099 * np.outer(half, [1.0, 0.0]))   # relative moves < skin: they hold
    # displacements (0.049, 0), (0, 0.049), (-0.049, 0): within 0.049 of 0, the bound that
    # holds, and not within the bounding box's half-diagonal 0.0548: the lists hold
    third = (np.arange(400) % 3)[:, None]
    assert not nl.update(x + 0.049 * np.where(third == 0, [1.0, 0.0], np.where(third == 1, [0.0, 1.0], [-1.0, 0.0])))
    assert nl.builds == 1
    assert nl.update(x + 0.101 * np.outer(half, [1.0, 0.0]))       # more: rebuilt
    assert nl.builds == 2


@pytest.mark.parametrize("dim", [2, 3])
def test_lists_that_are_still_valid_hold_every_pair_within_the_radius(dim):
    """Random displacements, a common drift plus a spread, scaled to where ``is_valid`` says
    the lists still hold: the pairs now closer than the radius are all in them."""
    rng = np.random.default_rng(dim)
    radius, skin = 0.2, 0.08
    x = rng.uniform(0, 1, (500, dim))
    nl = NeighbourList(np.zeros(dim), np.ones(dim), radius, skin=skin)
    nl.build(x)
    before = brute_force(x, radius)
    for _ in range(20):
        drift, spread = rng.normal(size=dim), rng.uniform(-1, 1, (500, dim)) ** 3
        move = lambda scale: x + scale * (drift + spread)
        scale = 1e-3
        while nl.is_valid(move(2 * scale)):
            scale *= 2
        moved = move(scale)
        assert nl.is_valid(moved) and not nl.is_valid(move(4 * scale))
        now = brute_force(moved, radius)
        assert now != before                    # pairs came within the radius and left it
        assert all(near <= held for near, held in zip(now, listed(nl)))


def test_lists_hold_a_pair_that_approaches_head_on_until_it_would_be_missing():
    """Two particles a hair beyond radius + skin apart (not listed) move towards each other
    by a each: the lists must be invalid once a > skin / 2, where they come within the
    radius; the bound on the relative displacements is exact here."""
    radius, skin = 0.2, 0.08
    x = np.array([[0.3, 0.5], [0.3 + radius + skin + 1e-9, 0.5], [0.9, 0.9]])
    nl = NeighbourList(np.zeros(2), np.ones(2), radius, skin=skin)
    nl.build(x)
    assert listed(nl) == [set(), set(), set()]
    towards = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    assert nl.is_valid(x + 0.499 * skin * towards) and not nl.is_valid(x + 0.501 * skin * towards)
    assert brute_force(x + 0.501 * skin * towards, radius)[0] == {1}
    assert nl.is_valid(x + 0.9 * skin * np.abs(towards))            # the two moving alike


def test_a_list_that_fills_its_capacity_exactly_is_complete():
    """A point whose neighbours fill the first capacity (8) exactly, with more candidates
    in its cells after them: the lists and the restricted lists are still complete."""
    ring = 0.1 * np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)])
    far = [[0.5, 0.75], [0.75, 0.5], [0.7, 0.7], [0.34, 0.34]]           # in the searched cells, out of reach
    x = np.concatenate([[[0.5, 0.5]], 0.5 + ring, far])
    nl = NeighbourList(np.zeros(2), np.ones(2), 0.15)
    nl.build(x)
    assert nl.cnt[0] == 8 and listed(nl) == brute_force(x, 0.15)
    sub, cnt = nl.restrict(x, 0.12)
    assert cnt[0] == 8 and [set(sub[i, :cnt[i]]) for i in range(len(x))] == brute_force(x, 0.12)


def test_particles_outside_the_grid_are_still_found():
    x = np.array([[-0.5, 0.5], [-0.45, 0.5], [1.2, 1.3], [0.5, 0.5]])
    nl = NeighbourList(np.zeros(2), np.ones(2), 0.1)
    nl.build(x)
    assert listed(nl) == brute_force(x, 0.1)


def test_non_finite_position_raises():
    nl = NeighbourList(np.zeros(2), np.ones(2), 0.1)
    with pytest.raises(ValueError, match="particle 1 has a non-finite position"):
        nl.build(np.array([[0.5, 0.5], [np.nan, 0.2]]))


def test_a_nan_position_invalidates_the_lists():
    x = np.array([[0.5, 0.5], [0.4, 0.2]])
    nl = NeighbourList(np.zeros(2), np.ones(2), 0.1, skin=0.1)
    nl.build(x)
    moved = x.copy()
    moved[1, 0] = np.nan
    assert nl.is_valid(x + [0.049, 0.0]) and not nl.is_valid(moved)
    with pytest.raises(ValueError, match="particle 1 has a non-finite position"):
        nl.update(moved)
