"""Kernel function (Eq 3), lattice constants (Eqs 7, 9, 11) and operators (Eqs 4-6) on lattices."""
import numpy as np
import pytest

from mpsfsi.fluid import operator_kernels as ok
from mpsfsi.fluid.neighbours import NeighbourList
from mpsfsi.fluid.operators import lattice_constants, weight
from mpsfsi.fluid.seeding import lattice
from mpsfsi.fluid.solver import open_asymmetry


def test_kernel_values():
    re = 2.0
    r = np.array([0.0, 0.5, 1.0, 1.999, 2.0, 3.0])
    expected = [1 / 0.15 - 1, 2 / (0.425 + 0.3) - 1, 2 / (0.85 + 0.3) - 1, 2 / (0.85 * 1.999 + 0.3) - 1, 0, 0]
    # closed-form values of Eq 3, one rounding each
    np.testing.assert_allclose(weight(r, re), expected, rtol=1e-15, atol=0)
    assert weight(np.array([re * (1 - 1e-12)]), re)[0] > 0     # continuous, positive just inside re


@pytest.mark.parametrize("dim, re, n0, lam, count", [
    (2, 2.1, 4.9159819104080285, 1.4156139101179424, 12),
    (2, 4.01, 24.671676148578936, 4.082878671706491, 48),
    (3, 2.1, 11.079345258264173, 1.737412708582962, 32),
    (3, 4.01, 91.28493287541829, 5.585718142056837, 256),
])
def test_lattice_constants(dim, re, n0, lam, count):
    c = lattice_constants(dim, re, 1.0)
    # regression of sums over <= 256 lattice points (values checked once by hand for 2D re=2.1:
    # 4 W(1) + 4 W(sqrt 2) + 4 W(2))
    assert c.n0 == pytest.approx(n0, rel=1e-13)
    assert c.lam == pytest.approx(lam, rel=1e-13)
    assert c.neighbours == count
    # lambda scales as l0^2, n0 is dimensionless
    c2 = lattice_constants(dim, re * 0.01, 0.01)
    assert c2.n0 == pytest.approx(n0, rel=1e-12) and c2.lam == pytest.approx(lam * 1e-4, rel=1e-12)


def test_n0_by_hand_2d():
    w = lambda r: 2.1 / (0.85 * r + 0.15 * 2.1) - 1
    assert lattice_constants(2, 2.1, 1.0).n0 == pytest.approx(4 * w(1) + 4 * w(np.sqrt(2)) + 4 * w(2), rel=1e-14)


def _setup(dim, re, jitter=0.0, seed=0):
    """Lattice of spacing 1 with interior rows (a full neighbourhood of radius re)."""
    k = 2 * int(np.ceil(re)) + 3
    x = lattice(np.zeros(dim), np.full(dim, float(k)), 1.0)
    x += jitter * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    nl = NeighbourList(x.min(0) - 1, x.max(0) + 1, re)
    nl.build(x)
    centre = np.full(dim, k / 2)
    interior = np.flatnonzero(np.all(np.abs(x - centre) < k / 2 - re - 0.6, axis=1))
    assert interior.size > 0
    return x, nl, interior, k


@pytest.mark.parametrize("dim", [2, 3])
def test_laplacian_of_r2_is_2d(dim):
    # Eq 6 with lambda from Eq 7: sum W (|x_j|^2 - |x_i|^2) = sum W r_ij^2 + 2 x_i . sum W r_ij;
    # the first is lambda n0 by definition and the second vanishes by lattice symmetry, so the
    # result is exactly 2D up to round-off
    re = 4.01
    x, nl, rows, _ = _setup(dim, re)
    c = lattice_constants(dim, re, 1.0)
    phi = np.sum((x - 0.3) ** 2, axis=1)[:, None]
    out = np.zeros_like(phi)
    ok.laplacian(x, phi, nl.nbr, nl.cnt, rows, re, 2 * dim / (c.lam * c.n0), np.ones(len(x), np.bool_), out)
    # round-off of ~260 terms of size ~ |x|^2 ~ 50
    np.testing.assert_allclose(out[rows, 0], 2 * dim, rtol=1e-11)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_of_linear_field(dim):
    re = 2.1
    x, nl, rows, _ = _setup(dim, re)
    c = lattice_constants(dim, re, 1.0)
    a = np.array([1.5, -9810.0, 0.25])[:dim]
    p = x @ a + 2000.0
    for mode in ok.GRADIENT_MODES.values():
        out = np.zeros_like(x)
        ok.gradient(x, p, nl.nbr, nl.cnt, rows, re, dim / c.n0, mode, out)
        # on a full lattice sum W r r^T / r^2 = (n0 / D) I and sum W r / r^2 = 0 by symmetry, so
        # every form is exact; tolerance: round-off relative to |a| p / |a| ~ 1e4
        np.testing.assert_allclose(out[rows], np.broadcast_to(a, (len(rows), dim)), atol=1e-9 * np.abs(a).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_forms_on_a_perturbed_lattice(dim):
    """The paper's form (p_j + p_i) responds to a constant offset c by 2 c D/n0 sum W r_ij / r^2;
    the p_min and corrected forms are invariant to it."""
    re = 2.1
    x, nl, rows, _ = _setup(dim, re, jitter=0.1)
    coef = dim / lattice_constants(dim, re, 1.0).n0
    p = x @ np.linspace(1.0, 2.0, dim)
    ones = np.ones(len(x))
    asym = np.zeros_like(x)
    paper = ok.GRADIENT_MODES["paper"]
    ok.gradient(x, 0.5 * ones, nl.nbr, nl.cnt, rows, re, coef, paper, asym)   # = coef sum W r / r^2
    for mode in ok.GRADIENT_MODES.values():
        g0, g1 = np.zeros_like(x), np.zeros_like(x)
        ok.gradient(x, p, nl.nbr, nl.cnt, rows, re, coef, mode, g0)
        ok.gradient(x, p + 100.0, nl.nbr, nl.cnt, rows, re, coef, mode, g1)
        shift = 2 * 100.0 * asym if mode == paper else np.zeros_like(asym)
        # linear in p: the difference is exact up to round-off of terms ~ 100 * coef
        np.testing.assert_allclose((g1 - g0)[rows], shift[rows], atol=1e-10)
    assert np.abs(asym[rows]).max() > 1e-3      # the jitter makes the paper form's offset response nonzero


@pytest.mark.parametrize("dim", [2, 3])
def test_corrected_gradient_is_exact_on_a_disordered_set(dim):
    """C_i^-1 sum (p_j - p_i) ... reproduces a linear field's gradient wherever the particles
    are; the uncorrected forms err by O(jitter)."""
    re = 2.1
    x, nl, rows, _ = _setup(dim, re, jitter=0.25, seed=3)
    coef = dim / lattice_constants(dim, re, 1.0).n0
    a = np.array([1.5, -9810.0, 0.25])[:dim]
    p = x @ a + 2000.0
    errors = {}
    for name, mode in ok.GRADIENT_MODES.items():
        out = np.zeros_like(x)
        ok.gradient(x, p, nl.nbr, nl.cnt, rows, re, coef, mode, out)
        errors[name] = np.abs(out[rows] - a).max() / np.abs(a).max()
    assert errors["corrected"] < 1e-12          # round-off of ~30 terms of size |a| p
    assert min(errors["paper"], errors["pmin"]) > 1e-2


def test_corrected_gradient_falls_back_where_neighbours_are_few():
    """Two particles: C_i is singular, the kernel returns the plain difference form, finite."""
    x = np.array([[0.0, 0.0], [1.0, 0.0]])
    nl = NeighbourList(x.min(0) - 1, x.max(0) + 1, 2.1)
    nl.build(x)
    out = np.zeros_like(x)
    coef = 2 / lattice_constants(2, 2.1, 1.0).n0
    ok.gradient(x, np.array([0.0, 3.0]), nl.nbr, nl.cnt, np.arange(2), 2.1, coef, ok.GRADIENT_MODES["corrected"], out)
    w = weight(np.array([1.0]), 2.1)[0]
    np.testing.assert_allclose(out, [[3.0 * coef * w, 0.0], [3.0 * coef * w, 0.0]], rtol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_shift_restores_a_displaced_particle(dim):
    """On a full lattice the shifting direction is zero; a particle moved off its site is
    shifted back (against grad C, so -grad C points to the site), not past it."""
    re = 2.1
    x, nl, rows, _ = _setup(dim, re)
    coef = dim / lattice_constants(dim, re, 1.0).n0
    out = np.zeros_like(x)
    ok.shift(x, nl.nbr, nl.cnt, rows, re, coef, np.inf, out)
    np.testing.assert_allclose(out[rows], 0.0, atol=1e-12)
    i = rows[len(rows) // 2]
    offset = 0.1 * np.linspace(1.0, 0.5, dim)
    x[i] += offset
    ok.shift(x, nl.nbr, nl.cnt, np.array([i]), re, coef, np.inf, out)
    step = -1e-3 * out[i]                     # shifting = 1e-3, l0 = 1
    assert step @ offset < 0                  # back towards the site
    assert np.linalg.norm(step) < 0.05 * np.linalg.norm(offset)


def test_shift_drops_the_normal_component_under_a_surface():
    """A particle in the top row of a lattice: the density gradient points into the fluid;
    with the normal limit below |F| only its tangential part (zero here) is left."""
    re = 2.1
    x, nl, _, k = _setup(2, re)
    coef = 2 / lattice_constants(2, re, 1.0).n0
    top = np.flatnonzero((x[:, 1] == x[:, 1].max()) & (np.abs(x[:, 0] - k / 2) < 1))
    out = np.zeros_like(x)
    ok.shift(x, nl.nbr, nl.cnt, top, re, coef, np.inf, out)
    assert out[top, 1].min() < -0.1 and np.abs(out[top, 0]).max() < 1e-12   # down, into the fluid
    ok.shift(x, nl.nbr, nl.cnt, top, re, coef, 0.0, out)
    np.testing.assert_allclose(out[top], 0.0, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_divergence_of_linear_field(dim):
    re = 2.1
    x, nl, rows, _ = _setup(dim, re)
    c = lattice_constants(dim, re, 1.0)
    B = np.arange(1.0, 1.0 + dim * dim).reshape(dim, dim)
    u = x @ B.T
    out = np.zeros(len(x))
    ok.divergence(x, u, nl.nbr, nl.cnt, rows, np.ones(len(x), bool), re, dim / c.n0, out)
    # Eq 5 of u = B x on a full lattice gives trace(B) exactly (same symmetry as the gradient)
    np.testing.assert_allclose(out[rows], np.trace(B), rtol=1e-12)


K = np.array([1.3, 0.7, 0.9])
"""Wave vector (rad/m) of the smooth fields of the convergence tests."""


def _centred(dim, l0, re_l0, jitter=0.0, seed=0):
    """A full lattice of spacing l0 around the point (0.3, 0.2, 0.1)[:dim], as wide as the radius
    re_l0 l0 needs, optionally jittered by up to ``jitter`` l0: positions, lists and the row of
    the particle at (nearest) the point."""
    xc = np.array([0.3, 0.2, 0.1])[:dim]
    m = int(np.ceil(re_l0)) + 1
    x = lattice(xc - (m + 0.5) * l0, xc + (m + 0.5) * l0, l0)
    x += jitter * l0 * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    row = np.array([np.argmin(np.linalg.norm(x - xc, axis=1))])
    nl = NeighbourList(x.min(0) - l0, x.max(0) + l0, re_l0 * l0)
    nl.build(x)
    return x, nl, row


def _gradient_error(dim, l0, mode, jitter=0.0, seed=0, offset=0.0):
    """|<grad p> - grad p| (Eq 4 in ``mode``) at the centre of :func:`_centred`, p = sin(k.x) + offset."""
    re_l0, k = 2.1, K[:dim]
    x, nl, row = _centred(dim, l0, re_l0, jitter, seed)
    out = np.zeros_like(x)
    ok.gradient(x, np.sin(x @ k) + offset, nl.nbr, nl.cnt, row, re_l0 * l0,
                dim / lattice_constants(dim, re_l0 * l0, l0).n0, mode, out)
    return float(np.linalg.norm(out[row[0]] - k * np.cos(x[row[0]] @ k)))


@pytest.mark.parametrize("dim", [2, 3])
def test_the_operators_converge_at_second_order_on_a_lattice(dim):
    """Eqs 4-6 of smooth fields at a fixed point as l0 halves (r_e / l0 fixed): on a full lattice the
    odd terms of their Taylor series cancel and the quadratic ones are exact (the tests above), so
    the error is O(l0^2); observed 1.999-2.000 over l0 = 0.04 / 0.02 / 0.01 m."""
    k = K[:dim]

    def laplacian(l0):
        x, nl, row = _centred(dim, l0, 4.01)
        c = lattice_constants(dim, 4.01 * l0, l0)
        out = np.zeros((len(x), 1))
        ok.laplacian(x, np.sin(x @ k)[:, None], nl.nbr, nl.cnt, row, 4.01 * l0, 2 * dim / (c.lam * c.n0),
                     np.ones(len(x), np.bool_), out)
        return abs(out[row[0], 0] + k @ k * np.sin(x[row[0]] @ k))

    def divergence(l0):
        x, nl, row = _centred(dim, l0, 2.1)
        phase = np.arange(dim)
        out = np.zeros(len(x))
        ok.divergence(x, np.sin((x @ k)[:, None] + phase), nl.nbr, nl.cnt, row, np.ones(len(x), np.bool_),
                      2.1 * l0, dim / lattice_constants(dim, 2.1 * l0, l0).n0, out)
        return abs(out[row[0]] - np.cos(x[row[0]] @ k + phase) @ k)

    gradients = [lambda l0, mode=mode: _gradient_error(dim, l0, mode) for mode in ok.GRADIENT_MODES.values()]
    for error in [laplacian, divergence, *gradients]:
        e = [error(l0) for l0 in (0.04, 0.02, 0.01)]
        order = np.log2(np.divide(e[:-1], e[1:]))
        np.testing.assert_allclose(order, 2.0, atol=0.02)


@pytest.mark.parametrize("dim", [2, 3])
def test_on_disordered_particles_only_the_corrected_gradient_converges(dim):
    """Eq 4 on a lattice jittered by up to 0.1 l0 (the same pattern at every l0), p = sin(k.x) + 3:
    the paper's form (p_j + p_i) answers the offset with 2 p_i D/n0 sum W r_ij / r_ij^2, which grows
    as 1 / l0 (observed order -1.00); the p_min form stays off by O(1) (order 0.01-0.03); the
    corrected one converges at about first order (the median over five patterns: 0.91 / 0.93 in
    2D, 1.29 / 1.21 in 3D over l0 = 0.04 / 0.02 / 0.01 m; single patterns 0.58-1.22 in 2D, so the
    bound is on the median's finest halving). The p_min form is checked against its sum written out
    in NumPy on one jittered row."""
    def median_error(l0, mode):
        return np.median([_gradient_error(dim, l0, mode, jitter=0.1, seed=s, offset=3.0) for s in range(5)])

    spacings = (0.04, 0.02, 0.01)
    orders = {}
    for name, mode in ok.GRADIENT_MODES.items():
        e = [median_error(l0, mode) for l0 in spacings]
        orders[name] = np.log2(np.divide(e[:-1], e[1:]))
    np.testing.assert_allclose(orders["paper"], -1.0, atol=0.02)
    assert np.all(np.abs(orders["pmin"]) < 0.1)
    assert 0.8 < orders["corrected"][-1] < 1.5

    # the p_min form: coef sum_j W (p_j - p_min) r_ij / r_ij^2, p_min over i and its neighbours with W > 0
    l0, re = 0.02, 2.1 * 0.02
    x, nl, row = _centred(dim, l0, 2.1, jitter=0.1, seed=3)
    i = row[0]
    p = np.sin(x @ K[:dim]) + 3.0
    j = nl.nbr[i, :nl.cnt[i]]
    r = x[j] - x[i]
    w = weight(np.linalg.norm(r, axis=1), re)
    j, r, w = j[w > 0], r[w > 0], w[w > 0]
    coef = dim / lattice_constants(dim, re, l0).n0
    expected = coef * ((p[j] - min(p[i], p[j].min())) * w / np.sum(r * r, axis=1)) @ r
    out = np.zeros_like(x)
    ok.gradient(x, p, nl.nbr, nl.cnt, row, re, coef, ok.GRADIENT_MODES["pmin"], out)
    np.testing.assert_allclose(out[i], expected, rtol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_density_and_surface_vector(dim):
    re = 2.1
    x, nl, rows, k = _setup(dim, re)
    c = lattice_constants(dim, re, 1.0)
    n = np.zeros(len(x))
    f = np.zeros_like(x)
    everyone = np.arange(len(x))
    ok.density_and_asymmetry(x, nl.nbr, nl.cnt, everyone, np.ones(len(x), dtype=np.bool_), re, dim / c.n0, n, f,
                             np.zeros_like(x))
    np.testing.assert_allclose(n[rows], c.n0, rtol=1e-13)        # Eq 9 on the lattice is n0
    np.testing.assert_allclose(f[rows], 0.0, atol=1e-13)         # symmetric neighbourhood: F = 0
    top = np.flatnonzero((x[:, 1] == x[:, 1].max()) & np.isin(everyone, rows, invert=True))
    inner_top = top[np.all(np.abs(np.delete(x[top], 1, axis=1) - k / 2) < k / 2 - re - 0.6, axis=1)]
    assert inner_top.size > 0
    np.testing.assert_allclose(np.linalg.norm(f[inner_top], axis=1), c.f0, rtol=1e-12)   # |F|0 definition
    # the lower half as walls: F unchanged; the wall part and the fluid part cancel in the
    # interior, so F open to the walls is 0 there, and F itself at the top, out of the walls' reach
    fluid = x[:, 1] > x[:, 1].mean()
    f2, wall_part = np.zeros_like(x), np.zeros_like(x)
    ok.density_and_asymmetry(x, nl.nbr, nl.cnt, everyone, fluid, re, dim / c.n0, n, f2, wall_part)
    np.testing.assert_array_equal(f2, f)
    against = rows[fluid[rows] & (x[rows, 1] < x[:, 1].mean() + re)]
    assert against.size > 0 and np.all(np.linalg.norm(wall_part[against], axis=1) > 0.1 * c.f0)
    np.testing.assert_allclose(open_asymmetry(f[against], wall_part[against]), 0.0, atol=1e-13)
    np.testing.assert_array_equal(wall_part[inner_top], 0.0)
    np.testing.assert_allclose(open_asymmetry(f[inner_top], wall_part[inner_top]), f[inner_top], rtol=1e-14)


def test_the_friction_velocity_follows_the_law_of_the_wall():
    nu = 1e-6
    # viscous sublayer (y+ = y u* / nu = 1): tau_w = rho nu u / y
    assert ok.friction_velocity(0.01, 1e-4, nu) == pytest.approx(np.sqrt(nu * 0.01 / 1e-4), rel=1e-15)
    # log layer: u / u* = ln(y+) / 0.41 + 5.2
    for u, y in [(2.0, 2e-3), (0.5, 1e-3), (5.0, 1e-2)]:
        s = ok.friction_velocity(u, y, nu)
        assert y * s / nu > ok.SUBLAYER_EDGE
        assert u / s == pytest.approx(np.log(y * s / nu) / ok.KARMAN + ok.LOG_LAW_B, rel=1e-12)
    # the two meet at the sublayer's edge: u* is continuous in u there
    y = 1e-3
    u_edge = ok.SUBLAYER_EDGE ** 2 * nu / y
    below, above = (ok.friction_velocity(u_edge * (1 + e), y, nu) for e in (-1e-9, 1e-9))
    assert above == pytest.approx(below, rel=1e-8)


def _sheet_over_a_floor(dim, l0=0.01):
    """Four rows of fluid over three rows of wall that reach 3 l0 beyond them sideways."""
    lo, hi = np.zeros(dim), np.full(dim, 6 * l0)
    hi[1] = 4 * l0
    wall_lo, wall_hi = lo - 3 * l0, hi + 3 * l0
    wall_lo[1], wall_hi[1] = -3 * l0, 0.0
    x = np.concatenate([lattice(lo, hi, l0), lattice(wall_lo, wall_hi, l0)])
    fluid = np.zeros(len(x), np.bool_)
    fluid[:len(lattice(lo, hi, l0))] = True
    nl = NeighbourList(x.min(0) - l0, x.max(0) + l0, 2.1 * l0)
    nl.build(x)
    return x, fluid, nl


@pytest.mark.parametrize("dim", [2, 3])
def test_the_wall_shear_slows_the_first_row_along_the_wall(dim):
    l0, nu, dt, U = 0.01, 1e-6, 1e-3, 1.5
    x, fluid, nl = _sheet_over_a_floor(dim, l0)
    rows = np.flatnonzero(fluid)
    first = rows[x[rows, 1] < l0]
    v = np.zeros_like(x)
    v[fluid, 0] = U
    v[fluid, 1] = -0.3                     # towards the floor: the normal part feels no shear
    out = np.full_like(x, np.nan)
    ok.wall_friction(x, v, nl.nbr, nl.cnt, rows, fluid, l0, nu, dt, out)
    # the particle of mass rho l0^D under rho u*^2 on its face l0^(D-1), y = l0 / 2
    expected = -dt * ok.friction_velocity(U, l0 / 2, nu) ** 2 / l0
    np.testing.assert_allclose(out[first, 0], expected, rtol=1e-12)
    np.testing.assert_allclose(out[first, 1:], 0.0, atol=1e-12 * abs(expected))      # round-off of the normal
    np.testing.assert_array_equal(out[np.setdiff1d(rows, first)], 0.0)      # the rows above touch no wall
    # a wall moving with the water exerts none; a long step stops the sheet and does not reverse it
    v[~fluid, 0] = U
    ok.wall_friction(x, v, nl.nbr, nl.cnt, rows, fluid, l0, nu, dt, out)
    np.testing.assert_allclose(out[rows], 0.0, atol=1e-12 * abs(expected))
    v[~fluid, 0] = 0.0
    ok.wall_friction(x, v, nl.nbr, nl.cnt, rows, fluid, l0, nu, 1e3, out)
    np.testing.assert_allclose(out[first, 0], -U, rtol=1e-15)
