"""Lattice seeding of water blocks and tanks (Fig 2: one wall layer, two ghost layers)."""
import numpy as np
import pytest

from mpsfsi.fluid.particles import FLUID, GHOST, WALL, Particles
from mpsfsi.fluid.seeding import box_tank, fluid_block


@pytest.mark.parametrize("dim", [2, 3])
def test_block_is_cell_centred(dim):
    lo, hi, l0 = np.zeros(dim), np.array([0.3, 0.2, 0.1][:dim]), 0.1
    b = fluid_block(lo, hi, l0)
    assert b.n == np.prod(np.round((hi - lo) / l0)) and np.all(b.kind == FLUID)
    np.testing.assert_allclose(b.x.min(0), lo + l0 / 2, atol=1e-15)
    np.testing.assert_allclose(b.x.max(0), hi - l0 / 2, atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("open_top", [True, False])
def test_tank_layers(dim, open_top):
    l0 = 0.1
    lo, hi = np.zeros(dim), np.array([0.4, 0.3, 0.2][:dim])
    t = box_tank(lo, hi, l0, open_top=open_top)
    outside = np.maximum(np.maximum(lo - t.x, t.x - hi), 0).max(axis=1)
    # wall particles l0/2 outside the inner box, ghosts 3/2 and 5/2 l0 outside
    np.testing.assert_allclose(outside[t.kind == WALL], l0 / 2, atol=1e-12)
    assert set(np.round(outside[t.kind == GHOST] / l0, 9)) == {1.5, 2.5}
    assert (t.x[:, 1].max() < hi[1]) == open_top
    inner = np.prod(np.round((hi - lo) / l0)).astype(int)
    outer_hi = hi + 3 * l0
    if open_top:
        outer_hi[1] = hi[1]
    assert t.n == np.prod(np.round((outer_hi - lo + 3 * l0) / l0)).astype(int) - inner
    # the water block shares the lattice: its nearest wall particle is l0 away
    water = fluid_block(lo, hi, l0, tank=(lo, hi))
    d = np.linalg.norm(water.x[:, None] - t.x[None], axis=-1).min()
    assert d == pytest.approx(l0, rel=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: fluid_block((0, 0), (1, 1), 0.0), "l0 = 0.0"),
    (lambda: fluid_block((0, 0), (1, 1), -1), "l0 = -1"),
    (lambda: fluid_block((0, 0), (1, 0.05), 0.1), "l0 = 0.1: larger than the block"),
    (lambda: fluid_block((0, 0), (1, 1), 0.1, tank=((2, 0), (3, 1))), "lies outside the tank"),
    (lambda: fluid_block((0, 0), (1, 1), 0.1, tank=((0.5, 0), (3, 1))), "overlaps the walls"),
    (lambda: fluid_block((0, 0), (0, 1), 0.1), "must be finite and exceed lo"),
    (lambda: box_tank((0, 0), (1, 1), float("nan")), "l0 = nan"),
    (lambda: box_tank((0, 0), (1.05, 1), 0.1), "whole number of l0"),
    (lambda: box_tank((0, 0, 0), (1, 1), 0.1), "must both have 2 or 3 coordinates"),
])
def test_bad_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_particles_container():
    t = box_tank((0, 0), (0.2, 0.2), 0.1)
    w = fluid_block((0, 0), (0.2, 0.1), 0.1)
    p = Particles.concatenate(t, w)
    assert p.count(FLUID) == w.n and p.count(WALL, GHOST) == t.n
    assert np.all(p.subset(WALL).kind == WALL)
    np.testing.assert_array_equal(p.indices(FLUID), np.arange(t.n, p.n))
    with pytest.raises(ValueError, match="particles.kind contains \\[7\\]"):
        Particles(np.zeros((2, 2)), np.array([0, 7]))
    for kind in (257, 1.7):                                  # not wrapped or rounded to a wall (1)
        with pytest.raises(ValueError, match=f"particles.kind contains \\[{kind}\\]"):
            Particles(np.zeros((2, 2)), np.array([0, kind]))
    with pytest.raises(ValueError, match="particles.x has shape"):
        Particles(np.zeros((2, 4)), np.zeros(2))
