"""MPS time step (Section 2.1): parameters, hydrostatic tank, ordering, moving walls, checks, probes."""
import math

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from mpsfsi.fluid import operator_kernels as ok
from mpsfsi.fluid import ppe
from mpsfsi.fluid.particles import FLUID, GHOST, MOVING, MOVING_GHOST, WALL, Particles
from mpsfsi.fluid.probes import pressure_at, surge_front, water_height
from mpsfsi.fluid.seeding import box_tank, fluid_block
from mpsfsi.fluid.solver import MPSParams, MPSSolver

from cases.hydrostatic_tank import AT_REST

RHO_G = 1000 * 9.81
FLOOR_2D, PROFILE_2D, FLOOR_3D = 0.01, 0.12, 0.06
"""Allowed hydrostatic errors relative to rho g H (measured: floor -0.1 % 2D, -4.3 % 3D; profile RMS 8.7 % 2D)."""


def tank_with_water(dim, l0, width, depth, height):
    lo = np.zeros(dim)
    hi = np.array([width, height, width][:dim])
    water_hi = hi.copy()
    water_hi[1] = depth
    return Particles.concatenate(box_tank(lo, hi, l0), fluid_block(lo, water_hi, l0, tank=(lo, hi)))


@pytest.mark.parametrize("field, value, match", [
    ("l0", 0.0, "l0 = 0.0"), ("l0", -1.0, "l0 = -1.0"), ("l0", math.inf, "l0 = inf"),
    ("gamma", 1.5, "gamma = 1.5"), ("gamma", -0.1, "gamma = -0.1"),
    ("courant", 0.0, "courant = 0.0"), ("courant", 1.2, "courant = 1.2"),
    ("dim", 4, "dim = 4"), ("ppe_solver", "amgx", "ppe_solver = 'amgx'"),
    ("gradient", "pmax", "gradient = 'pmax'"), ("surface_thresholds", (0.97, 0.8), "surface_thresholds"),
    ("re_grad", 0.9, "re_grad = 0.9"), ("nu", -1e-6, "nu = -1e-06"), ("ppe_tol", 2.0, "ppe_tol = 2.0"),
    ("ppe_maxiter", 0, "ppe_maxiter = 0"), ("restitution", 1.5, "restitution = 1.5"),
    ("collision_distance", 1.0, "collision_distance = 1.0"), ("resort_interval", 0, "resort_interval = 0"),
    ("wall_collision_distance", 0.0, "wall_collision_distance = 0.0"),
    ("skin", -0.1, "skin = -0.1"), ("dt_max", 0.0, "dt_max = 0.0"), ("amg_reuse", 0, "amg_reuse = 0"),
    ("wall_pressure", "dirichlet", "wall_pressure = 'dirichlet'"), ("wall_source", "walls", "wall_source = 'walls'"),
    ("cavitation", "yes", "cavitation = 'yes'"), ("shifting", -1e-3, "shifting = -0.001"),
    ("shifting", 0.5, "shifting = 0.5"), ("shifting", True, "shifting = True"),
    ("surface_pressure", "half", "surface_pressure = 'half'"),
    ("compressibility_form", "relative", "compressibility_form = 'relative'"),
    ("wall_friction", "slip", "wall_friction = 'slip'"),
    ("missing_neighbours", "vacuum", "missing_neighbours = 'vacuum'"),
    ("dim", 2.0, "dim = 2.0"), ("nu", "1e-6", "nu = '1e-6': must be a number"), ("gamma", None, "gamma = None"),
    ("re_lap", math.inf, "re_lap = inf"), ("re_grad", 1e6, "re_grad = 1000000.0"), ("rho", math.inf, "rho = inf"),
    ("surface_thresholds", 0.8, "surface_thresholds = 0.8: must be two numbers"),
    ("surface_thresholds", ("a", "b"), "surface_thresholds = \\('a', 'b'\\): must be two numbers"),
    ("ppe_tol", 1e-17, "ppe_tol = 1e-17"), ("ppe_maxiter", True, "ppe_maxiter = True"), ("l0", True, "l0 = True"),
])
def test_bad_parameters(field, value, match):
    kwargs = {"l0": 0.01, field: value}
    with pytest.raises(ValueError, match=match):
        MPSParams(**kwargs)


def test_the_law_of_the_wall_needs_a_viscosity():
    with pytest.raises(ValueError, match="nu = 0.0: must be > 0 with wall_friction = 'log-law'"):
        MPSParams(l0=0.01, nu=0.0, wall_friction="log-law")


def test_numpy_numbers_are_parameters():
    P = MPSParams(l0=np.float32(0.02), dim=np.int64(2), ppe_maxiter=np.int64(50))
    assert P.dim == 2 and P.ppe_maxiter == 50


def test_overlapping_misspaced_or_unsupported_particles_are_refused():
    """The seeding mistakes that ran silently or failed steps later with advice about the Courant number."""
    l0, box = 0.02, ((0.0, 0.0), (0.1, 0.1))
    P = MPSParams(l0=l0, dim=2)
    tank, water = box_tank(*box, l0), fluid_block(box[0], (0.06, 0.06), l0, tank=box)
    into_wall = fluid_block((-2 * l0, 0.0), (0.06, 0.06), l0)             # its first columns on the wall's lattice
    with pytest.raises(ValueError, match=r"this fluid particle lies \S+ m from (wall|ghost) particle \d+ .* overlap"):
        MPSSolver(Particles.concatenate(tank, into_wall), P)
    beside = fluid_block((0.04, 0.0), (0.1, 0.06), l0, tank=box)          # its first column on the water's last
    with pytest.raises(ValueError, match=r"this fluid particle lies 0 m from fluid particle \d+ .* overlap"):
        MPSSolver(Particles.concatenate(tank, water, beside), P)
    with pytest.raises(ValueError, match=r"this (wall|ghost) particle lies 0 m from (wall|ghost) particle \d+ .* overlap"):
        MPSSolver(Particles.concatenate(tank, box_tank((0.0, 0.0), (0.1, 0.12), l0), water), P)
    coarse = box_tank((0.0, 0.0), (0.12, 0.12), 2 * l0)
    with pytest.raises(ValueError, match=r"params.l0 = 0.02: the wall particles lie 0.04 m apart .* 2 l0"):
        MPSSolver(Particles.concatenate(coarse, fluid_block((0.0, 0.0), (0.12, 0.06), l0)), P)
    with pytest.raises(ValueError, match=r"this fluid particle \(9 of 9\) has no wall, ghost or moving-boundary "
                                         r"particle below it along gravity \[0.0, -9.81\]"):
        MPSSolver(fluid_block((0.0, 0.0), (0.06, 0.06), l0), P)
    with pytest.raises(ValueError, match=r"this fluid particle \(9 of 9\) has no wall"):
        MPSSolver(Particles.concatenate(tank, fluid_block((0.2, 0.0), (0.26, 0.06), l0)), P)
    MPSSolver(fluid_block((0.0, 0.0), (0.06, 0.06), l0), P, gravity=(0.0, 0.0))     # nothing falls
    MPSSolver(Particles.concatenate(tank, water), P, gravity=(9.81, 0.0))          # the side wall holds it


def test_bad_solver_inputs():
    parts = tank_with_water(2, 0.02, 0.1, 0.06, 0.1)
    with pytest.raises(ValueError, match="params.dim = 3"):
        MPSSolver(parts, MPSParams(l0=0.02))
    with pytest.raises(ValueError, match="gravity"):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2), gravity=(0, -9.81, 0))
    with pytest.raises(ValueError, match="no fluid particle"):
        MPSSolver(parts.subset(WALL, GHOST), MPSParams(l0=0.02, dim=2))
    with pytest.raises(ValueError, match="domain .* is outside"):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2), domain=((0, 0), (1, 1)))
    with pytest.raises(ValueError, match="dt = -0.001"):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2)).step(-1e-3)
    with pytest.raises(ValueError, match=r"guess.shape = \(3,\): must be \(%d,\)" % parts.n):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2)).step(1e-3, guess=np.zeros(3))
    with pytest.raises(ValueError, match="guess\\[5\\] = nan"):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2)).step(1e-3, guess=np.where(np.arange(parts.n) == 5, np.nan, 0.0))
    for bad in (((-math.inf, -1.0), (1.0, 1.0)), ((math.nan, math.nan), (1.0, 1.0))):
        with pytest.raises(ValueError, match="domain = .*: must be .* finite coordinates"):
            MPSSolver(parts, MPSParams(l0=0.02, dim=2), domain=bad)
    with pytest.raises(ValueError, match=r"holds 4.63e\+09 cells .* give a smaller box"):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2), domain=((-1e3, -1e3), (1e3, 1e3)))
    parts.x[7] = [np.inf, 0.0]
    with pytest.raises(ValueError, match=r"particles.x\[7\] = \[inf, 0.0\]: must be finite"):
        MPSSolver(parts, MPSParams(l0=0.02, dim=2))


def test_steps_and_runs_outside_their_range_are_refused():
    parts = tank_with_water(2, 0.02, 0.1, 0.06, 0.1)
    solver = MPSSolver(parts, MPSParams(l0=0.02, dim=2))
    limit = 0.02 / math.sqrt(2 * 9.81 * 0.06)           # l0 / the free fall over the water's height (0.04 m) plus l0
    with pytest.raises(ValueError, match=r"dt = 0.05: moves the fluid by 2.71 l0 .* Courant number 1"):
        solver.step(0.05)
    solver.step(0.9 * limit)
    solver.run(0.03)
    for t_end in (0.02, math.nan, math.inf, "0.1"):
        with pytest.raises(ValueError, match="t_end = .*: must be a finite time"):
            solver.run(t_end)
    steps = solver.n_steps
    solver.run(solver.time + 1e-12)                     # one tiny step, not a division by zero
    assert solver.n_steps == steps + 1
    at_rest = MPSSolver(parts, MPSParams(l0=0.02, dim=2, nu=0.0), gravity=(0.0, 0.0))
    with pytest.raises(ValueError, match="dt = inf: the fluid sets no limit on its step"):
        at_rest.step()
    at_rest.run(0.01)                                   # one step to t_end: nothing moves
    assert at_rest.n_steps == 1 and np.array_equal(at_rest.particles.x, parts.x)


@pytest.mark.parametrize("l0, match", [
    (0.04, r"params.l0 = 0.04: the fluid particles lie 0.02 m apart \(median distance to the nearest particle\), 0.5 l0"),
    (0.013, r"params.l0 = 0.013: .* 0.02 m apart .* 1.54 l0"),
    (0.002, r"params.l0 = 0.002: the fluid particles lie more than 0.00882 m apart"),
])
def test_a_spacing_other_than_l0_is_refused(l0, match):
    """Particles seeded at 0.02 m, with the kernels' radii and n0 taken from another l0."""
    parts = tank_with_water(2, 0.02, 0.1, 0.06, 0.1)
    with pytest.raises(ValueError, match=match):
        MPSSolver(parts, MPSParams(l0=l0, dim=2))
    MPSSolver(parts, MPSParams(l0=0.018, dim=2))                  # 1.11 l0: within the bounds


@pytest.mark.parametrize("wall_collision_distance, h", [(0.8, 0.3), (0.5, 0.3), (0.8, 0.45)])
def test_the_wall_contact_closes_the_holes_of_a_wall_lattice(wall_collision_distance, h):
    """A particle falling at 1 m/s at height h (units of l0) over the centre of a square
    of four wall particles is at distance sqrt(1/2 + h^2) from each: within the contact
    distance each reverses (1 + e) of its approach velocity along their line, so the
    particle gets du_y = (1 + e) 4 h^2 / (1/2 + h^2) m/s, and nothing beyond it. At
    0.5 l0 (the fluid-fluid distance) the hole stays open at every height."""
    e = 0.2
    x = np.array([[0.0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1], [0.5, h, 0.5]])
    v = np.zeros_like(x)
    v[4, 1] = -1.0
    nbr = np.array([[4, 0, 0, 0]] * 4 + [[0, 1, 2, 3]])
    cnt = np.array([1, 1, 1, 1, 4])
    fluid = np.array([False] * 4 + [True])
    out = np.empty_like(x)
    ok.collision(x, v, nbr, cnt, np.array([4]), fluid, 0.5, wall_collision_distance, e, out)
    touching = 0.5 + h**2 < wall_collision_distance**2
    expected = (1 + e) * 4 * h**2 / (0.5 + h**2) if touching else 0.0
    np.testing.assert_allclose(out[4], [0.0, expected, 0.0], rtol=1e-14, atol=1e-15)
    assert touching == (wall_collision_distance == 0.8 and h == 0.3)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_drop_does_not_slip_through_the_holes_of_a_wall(dim):
    """A lone particle falling at 1.15 m/s onto the floor right above the centre of a
    square of wall particles (3D; between two in 2D) stays above the floor's wall
    layer (y = -l0/2) over 20 ms."""
    l0 = 0.005
    hi = np.array([0.1, 0.05, 0.1][:dim])
    drop = Particles(np.array([[0.05, 0.0065, 0.05][:dim]]), np.array([FLUID], np.int8),
                     v=np.array([[0.0, -1.15, 0.0][:dim]]))
    parts = Particles.concatenate(box_tank(np.zeros(dim), hi, l0), drop)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=dim))
    lowest = np.inf
    for _ in range(200):
        solver.step(1e-4)
        lowest = min(lowest, solver.particles.x[-1, 1])
    assert lowest > -l0 / 2


def floor_pressure(state, floor, l0):
    """Pressure at the floor y = 0, Pa: the mean pressure of the floor's wall particles (which sit at
    y = -l0/2), extrapolated hydrostatically up by l0/2."""
    return state.p[floor].mean() - RHO_G * l0 / 2


def settle(dim, l0, width, depth, t_end, **params):
    """Run a tank at rest to t_end; time averages over its second half of the floor pressure
    (:func:`floor_pressure`, wall particles under the middle half of the floor) and of the RMS of
    the fluid pressure against rho g (H - y), both relative to rho g H; the solver."""
    parts = tank_with_water(dim, l0, width, depth, 1.5 * depth)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=dim, **params))
    floor = parts.indices(WALL)
    floor = floor[(parts.x[floor, 1] < 0) & np.all(np.abs(parts.x[floor][:, ::2] - width / 2) < width / 4, axis=1)]
    p_floor, profile, ke = [], [], []
    while solver.time < t_end:
        solver.step()
        if solver.time > t_end / 2:
            state = solver.particles
            f = state.kind == FLUID
            p_floor.append(floor_pressure(state, floor, l0))
            profile.append(np.sqrt(np.mean((state.p[f] - RHO_G * (depth - state.x[f, 1])) ** 2)))
            ke.append(solver.kinetic_energy())
    return np.mean(p_floor) / (RHO_G * depth), np.mean(profile) / (RHO_G * depth), np.array(ke), solver, parts


def test_hydrostatic_tank_2d():
    l0, depth = 0.01, 0.2
    floor, profile, ke, solver, parts = settle(2, l0, 0.2, depth, 0.6)
    state = solver.particles
    fluid = state.kind == FLUID
    assert fluid.sum() == parts.count(FLUID) and state.n == parts.n           # nothing created or lost
    np.testing.assert_array_equal(state.kind, parts.kind)                      # original order kept
    # no fluid particle left the tank's inner box (walls sit l0/2 outside it)
    assert np.all((state.x[fluid] > 0) & (state.x[fluid] < [0.2, 0.3]))
    # time-averaged floor pressure vs rho g H (measured -0.1 %); the settling lattice's
    # pressure noise averages out over the 0.3 s window
    assert floor == pytest.approx(1.0, abs=FLOOR_2D)
    # RMS of the instantaneous pressure about rho g (H - y): the settling lattice's noise (measured 8.7 %)
    assert profile < PROFILE_2D
    assert water_height(state, 0.1, l0) == pytest.approx(depth, abs=l0)      # a settling of < 1 row


def test_hydrostatic_tank_3d():
    l0, depth = 0.02, 0.12
    floor, profile, ke, solver, parts = settle(3, l0, 0.12, depth, 0.3)
    state = solver.particles
    assert state.n == parts.n and np.all(state.x[state.kind == FLUID, 1] > 0)
    # six rows of water only (measured -4.3 %): the surface rows are a large share of the depth
    assert floor == pytest.approx(1.0, abs=FLOOR_3D)


@pytest.mark.slow
def test_hydrostatic_tank_long_run_is_stable():
    l0, depth = 0.02, 0.1
    parts = tank_with_water(2, l0, 0.2, depth, 0.2)
    # with the defaults (Eq 4 as printed, the PPE's wall rows) a particle leaves this tank at
    # step 1,491; at the CFL step of 2.9e-3 s AT_REST keeps the particles in, but the kinetic
    # energy over the last 1,000 steps averages 1.2e-3 J against 3.4e-5 J over the first
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, dt_max=2e-3, **AT_REST))
    ke = []
    for _ in range(10_000):
        solver.step()
        ke.append(solver.kinetic_energy())
    state = solver.particles
    fluid = state.kind == FLUID
    # no particle escapes the inner box in 10,000 steps
    assert np.all((state.x[fluid] > 0) & (state.x[fluid] < [0.2, 0.2]))
    # kinetic energy decays: the last tenth's mean is below the first tenth's
    assert np.mean(ke[-1000:]) < np.mean(ke[:1000])


def test_the_hydrostatic_surface_value_puts_the_surface_where_it_is():
    """Water at rest under the corrected gradient (2D, 10 rows): with p = 0 at the surface
    particles' centres, l0 / 2 below the free surface, the whole column is short by
    rho g l0 / 2 (5 % of rho g H; measured floor -4.1 %, profile RMS 4.1 %); with the
    hydrostatic surface value it is not (measured +0.86 % and 0.89 %)."""
    common = dict(gradient="corrected", wall_pressure="mirror", shifting=1e-3)
    zero = settle(2, 0.02, 0.2, 0.2, 0.6, **common)
    head = settle(2, 0.02, 0.2, 0.2, 0.6, surface_pressure="hydrostatic", **common)
    assert zero[0] - 1 < -0.03
    assert head[0] == pytest.approx(1.0, abs=0.015)
    assert head[1] < 0.02 < zero[1]


def test_air_for_the_missing_neighbours_holds_the_surface_of_water_at_rest():
    """2D, 10 rows, the case's fluid at rest for 1 s. With the absent neighbours omitted
    from Eq 6 the Laplacian of the hydrostatic field is not zero near the surface, and the
    top row rises until the density term holds it (measured 1.96 mm, 0.10 l0), the column
    reading that much deeper (floor +0.94 %); with them as air at p = 0 the rise is
    0.35 mm and the floor +0.15 %, and the water moves less (kinetic energy at the end
    6.4e-7 J against 4.8e-6 J)."""
    l0, depth = 0.02, 0.2
    runs = {mode: settle(2, l0, 0.2, depth, 1.0, dt_max=2e-3, **{**AT_REST, "missing_neighbours": mode})
            for mode in ("omitted", "air")}
    rise = {}
    for mode, (floor, _, _, solver, parts) in runs.items():
        top = (parts.kind == FLUID) & (parts.x[:, 1] > depth - l0)
        rise[mode] = solver.particles.x[top, 1].mean() - (depth - l0 / 2)
    assert rise["omitted"] > 0.075 * l0 and runs["omitted"][0] - 1 > 0.006
    assert 0 < rise["air"] < 0.025 * l0
    # the floor reads the column's height: its error is the top row's head, rho g rise
    for mode in runs:
        assert runs[mode][0] - 1 == pytest.approx(rise[mode] / depth, abs=0.002)
    assert runs["air"][0] == pytest.approx(1.0, abs=0.003)
    assert runs["air"][2][-1] < 0.3 * runs["omitted"][2][-1]


def test_the_hydrostatic_surface_value_finds_the_corners_of_a_3d_tank():
    """3D, 6 rows, walls standing above the water: the top particle of each corner column
    has n*/n0 = 0.84 and |F| = 0.68 |F|0, so Eqs 10-11 miss it (32 of the 36 top particles
    are surface). The hydrostatic surface value tests F open to the walls and finds all 36;
    the column's load on the floor is then rho g H (measured +0.12 %), where p = 0 at the
    centres leaves it short by l0 / (2 H) = 8.3 % (measured -8.6 %)."""
    common = dict(gradient="corrected", wall_pressure="mirror", shifting=1e-3, dt_max=5e-4)
    runs = {mode: settle(3, 0.02, 0.12, 0.12, 0.3, surface_pressure=mode, **common) for mode in ("zero", "hydrostatic")}
    for mode, (floor, _, _, solver, parts) in runs.items():
        fluid = parts.kind == FLUID
        top = fluid & (parts.x[:, 1] > 0.1)
        surface = solver.free_surface
        assert not np.any(surface[fluid & ~top])
        assert np.count_nonzero(surface[top]) == (36 if mode == "hydrostatic" else 32)
    assert runs["zero"][0] - 1 == pytest.approx(-0.083, abs=0.02)
    assert runs["hydrostatic"][0] == pytest.approx(1.0, abs=0.01)


def test_settled_water_stays_where_it_settled():
    """Water seeded on the lattice is not at the scheme's equilibrium: over 50 ms its potential
    energy changes by 0.032 J/m (2D, l0 = 0.02, 0.2 m deep). Settled for 0.2 s at the same step
    first, it changes by 0.0036 J/m (measured); settle() hands over a fluid at rest at t = 0."""
    l0, dt = 0.02, 1e-3
    change = []
    for duration in (0.0, 0.2):
        solver = MPSSolver(tank_with_water(2, l0, 0.2, 0.2, 0.3), MPSParams(l0=l0, dim=2))
        if duration:
            steps = []
            assert solver.settle(duration, 0.01, dt, callback=lambda s, info: steps.append(info["dt"])) == 200
            assert steps == [dt] * 200
            assert solver.time == 0.0 and solver.n_steps == 0 and solver.kinetic_energy() == 0.0
        pe = solver.potential_energy()
        for _ in range(50):
            solver.step(dt)
        change.append(abs(solver.potential_energy() - pe))
    assert change[1] < 0.25 * change[0]
    with pytest.raises(ValueError, match="settle.damping_time = 0"):
        solver.settle(0.1, 0, dt)


def test_the_increment_form_of_the_compressibility_leaves_water_at_rest_uncompressed():
    """The PPE's diagonal shift s = rho kappa / dt^2 on the absolute pressure must be balanced
    by Eq 8's density term: water at rest compresses by kappa p / gamma, 1.3 % for the mean
    pressure of this 0.6 m column with kappa = 4.5e-8 (measured 1.33 %; its floor row 1.1 %
    short of rho g (H - y)). On the change from the last step's pressure it is not biased
    (measured: -0.065 %, floor row -0.04 %)."""
    l0, depth, kappa, gamma = 0.04, 0.6, 4.5e-8, 0.01
    compression, floor_row = {}, {}
    for form in ("absolute", "increment"):
        params = MPSParams(l0=l0, dim=2, gradient="corrected", wall_pressure="mirror", shifting=1e-3,
                           surface_pressure="hydrostatic", compressibility=kappa, compressibility_form=form)
        solver = MPSSolver(tank_with_water(2, l0, 0.4, depth, 0.76), params)
        for _ in range(500):
            solver.step(1e-3)
        state = solver.particles
        f = state.kind == FLUID
        inner = f & ~solver.free_surface
        compression[form] = np.mean(solver.number_density[inner]) / solver.grad.n0 - 1
        row = f & (state.x[:, 1] < l0)
        floor_row[form] = np.mean(state.p[row]) / (RHO_G * (depth - l0 / 2)) - 1
    # kappa p / gamma at the column's mean pressure rho g H / 2 (measured within 0.4 % of it)
    assert compression["absolute"] == pytest.approx(kappa * RHO_G * depth / 2 / gamma, rel=0.03)
    assert floor_row["absolute"] < -0.005
    assert abs(compression["increment"]) < 0.002
    assert abs(floor_row["increment"]) < 0.002


def sliding_column_growth(gradient, steps=60, kick=0.01, **params):
    """Water at rest (0.4 x 0.6 m, l0 = 0.04, 2D): the growth factor over ``steps`` steps of
    1 ms of a vertical velocity ``kick`` (m/s) given to one interior column of particles,
    measured against the same run without the kick."""
    l0 = 0.04
    parts = tank_with_water(2, l0, 0.4, 0.6, 0.76)
    column = (parts.kind == FLUID) & (np.abs(parts.x[:, 0] - 0.18) < 1e-9) & (np.abs(parts.x[:, 1] - 0.3) < 0.2)
    runs = []
    for v in (0.0, kick):
        start = Particles(parts.x, parts.kind, parts.v.copy(), parts.p)
        start.v[column, 1] = v
        solver = MPSSolver(start, MPSParams(l0=l0, dim=2, gradient=gradient, **params))
        for _ in range(steps):
            solver.step(1e-3)
        runs.append(solver.particles.v[column, 1].mean())
    return (runs[1] - runs[0]) / kick


def test_a_sliding_column_grows_under_eq_4_as_printed():
    """The p_j + p_i form of Eq 4 pushes neighbours apart with a force ~ p: a column of the
    square lattice sliding along its neighbours is pushed further (measured: the kick grows
    2.05-fold in 60 ms at this depth). The p_j - p_min and corrected forms have no such
    force ~ p (measured 0.89 and 0.80: the divergence-free projection spreads the kick)."""
    assert sliding_column_growth("paper") > 1.5
    assert sliding_column_growth("pmin") < 1.0
    assert sliding_column_growth("corrected", wall_pressure="mirror") < 1.0


def test_mirror_walls_report_their_interpolated_pressure():
    """Under wall_pressure = 'mirror' the walls are not PPE rows; ppe_pressure (what the
    coupling loads a body with) gives them the pressure interpolated from the water, not 0."""
    l0, depth = 0.02, 0.2
    parts = tank_with_water(2, l0, 0.2, depth, 0.3)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, wall_pressure="mirror"))
    for _ in range(5):
        solver.step()
    floor = (parts.kind == WALL) & np.isclose(parts.x[:, 1], -l0 / 2) & (np.abs(parts.x[:, 0] - 0.1) < 0.05)
    np.testing.assert_array_equal(solver.ppe_pressure[floor], solver.particles.p[floor])
    # hydrostatic from the water (measured +4.5 % after these first 5 steps)
    np.testing.assert_allclose(solver.ppe_pressure[floor], RHO_G * depth, rtol=0.06)


def test_resorting_keeps_the_callers_order():
    l0 = 0.02
    parts = tank_with_water(2, l0, 0.2, 0.1, 0.2)
    parts.v[parts.kind == FLUID] = [0.3, 0.0]          # a sloshing start: lists are rebuilt and re-sorted
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, resort_interval=1, skin=0.0))
    for _ in range(5):
        solver.step()
    state = solver.particles
    np.testing.assert_array_equal(state.kind, parts.kind)
    walls = parts.kind != FLUID
    np.testing.assert_array_equal(state.x[walls], parts.x[walls])               # walls never move
    assert np.abs(state.x - parts.x).max() < l0                                 # each particle still near its origin


def test_the_step_runs_blas_on_one_thread(monkeypatch):
    """OpenBLAS threads that spin after the Krylov solve's dot products would share the
    cores with the Numba kernels: the step limits BLAS to one thread and gives the
    caller's setting back."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    seen, stable_dt = [], MPSSolver.stable_dt

    def recording(self):                    # called inside the step
        seen.append(blas_threads())
        return stable_dt(self)

    monkeypatch.setattr(MPSSolver, "stable_dt", recording)
    l0 = 0.02
    solver = MPSSolver(tank_with_water(2, l0, 0.1, 0.06, 0.1), MPSParams(l0=l0, dim=2))
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        solver.step()
        assert seen == [[1] * len(before)]
        assert blas_threads() == before


def test_a_copied_solver_steps_as_the_original():
    """A solver copied mid-run (to branch a run in a notebook) steps bitwise as the original,
    its PPE large enough for a factorised coarse AMG level."""
    import copy

    from mpsfsi.fluid import ppe

    l0 = 0.01
    solver = MPSSolver(tank_with_water(2, l0, 0.4, 0.3, 0.4), MPSParams(l0=l0, dim=2))
    for _ in range(2):
        solver.step()
    assert len(solver.ppe_rows) > ppe.MAX_COARSE
    twin = copy.deepcopy(solver)
    for _ in range(3):
        solver.step()
        twin.step()
    np.testing.assert_array_equal(twin.particles.x, solver.particles.x)
    np.testing.assert_array_equal(twin.particles.p, solver.particles.p)


def test_a_step_taken_again_from_its_own_pressure_starts_converged():
    """A step taken again from the same state (a strongly coupled step's next try) with the
    first try's PPE solution as the guess: its solve starts within the tolerance (at most
    one iteration) and ends at the first try's pressure, to the tolerance."""
    import copy

    l0 = 0.02
    parts = tank_with_water(2, l0, 0.4, 0.2, 0.4)
    parts.v[parts.kind == FLUID] = [0.3, 0.0]          # sloshing: the pressure is not the last step's
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2))
    for _ in range(5):
        solver.step()
    twin = copy.deepcopy(solver)
    dt = solver.stable_dt()
    first = solver.step(dt)
    again = twin.step(dt, guess=solver.ppe_pressure)
    assert first["ppe_iterations"] >= 5 and again["ppe_iterations"] <= 1
    scale = np.abs(solver.particles.p).max()
    np.testing.assert_allclose(twin.particles.p, solver.particles.p, rtol=0, atol=1e-6 * scale)


def test_moving_boundary_particles():
    l0 = 0.02
    parts = tank_with_water(2, l0, 0.2, 0.1, 0.2)
    piston = fluid_block((0.1, 0.12), (0.16, 0.18), l0)                        # a block above the water
    piston.kind[:] = MOVING
    piston.kind[piston.x[:, 1] > 0.15] = MOVING_GHOST
    parts = Particles.concatenate(parts, piston)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2))
    moving = parts.indices(MOVING, MOVING_GHOST)
    v = np.tile([0.0, -0.05], (len(moving), 1))
    solver.set_moving(parts.x[moving], v)
    info = solver.step()
    # prescribed motion: x += v dt, velocity unchanged by the fluid
    np.testing.assert_allclose(solver.particles.x[moving], parts.x[moving] + v * info["dt"], atol=1e-15)
    np.testing.assert_array_equal(solver.particles.v[moving], v)
    with pytest.raises(ValueError, match="set_moving"):
        solver.set_moving(parts.x[moving][1:], v[1:])
    far = parts.x[moving] + [0.0, 10.0]
    with pytest.raises(ValueError, match=r"set_moving = 'x\[0\] = \[0.11, 10.13\]': outside the domain"):
        solver.set_moving(far, v)


def test_nan_and_escape_are_reported():
    l0 = 0.02
    parts = tank_with_water(2, l0, 0.1, 0.06, 0.1)
    k = int(parts.indices(FLUID)[0])      # the lowest index: the first NaN once it spreads to neighbours
    parts.v[k] = [np.nan, 0.0]
    with pytest.raises(ValueError, match=rf"particles.v\[{k}\] = \[nan, 0.0\]: must be finite"):
        MPSSolver(parts, MPSParams(l0=l0, dim=2))
    parts.v[k] = 0.0
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2))
    solver._v[k] = [np.nan, 0.0]          # a NaN that arises in a run (the particles are not re-sorted yet)
    with pytest.raises(ValueError, match=f"step 1 .*fluid particle {k} .*NaN.*Courant number"):
        solver.step(1e-3)
    top = int(parts.indices(FLUID)[-1])
    parts.v[top] = [0.0, 50.0]                                                 # shoots out of the open top
    lo, hi = parts.x.min(0), parts.x.max(0) + 0.05
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2), domain=(lo, hi))
    with pytest.raises(ValueError, match=rf"step \d+ .*fluid particle {top} .*left the domain"):
        for _ in range(20):
            solver.step(0.95 * l0 / 50.0)                                      # Courant number 0.95


def test_energies_and_time_step():
    l0 = 0.02
    parts = tank_with_water(2, l0, 0.1, 0.06, 0.1)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, courant=0.2))
    fluid = parts.indices(FLUID)
    m = 1000 * l0**2
    assert solver.kinetic_energy() == 0.0
    assert solver.potential_energy() == pytest.approx(m * 9.81 * parts.x[fluid, 1].sum(), rel=1e-14)
    # at rest the CFL speed is the free fall over the fluid height (0.06 m: the particle span + l0)
    assert solver.stable_dt() == pytest.approx(0.2 * l0 / math.sqrt(2 * 9.81 * 0.06), rel=1e-12)
    info = solver.step()
    assert solver.time == info["dt"] and solver.n_steps == 1
    assert set(info["timings"]) == {"neighbours", "density", "ppe_assembly", "ppe_solve", "rest"}
    assert info["ppe_residual"] <= 2e-8 and info["ppe_iterations"] > 0


def test_a_run_splits_its_last_steps_evenly():
    """``run(t_end)`` takes no tiny last step: at rest the stable step is constant, and 2.5 of
    it are covered by three equal steps, ending at t_end exactly."""
    l0 = 0.02
    solver = MPSSolver(tank_with_water(2, l0, 0.1, 0.06, 0.1), MPSParams(l0=l0, dim=2, courant=0.2))
    limit = solver.stable_dt()
    steps = []
    solver.run(2.5 * limit, lambda s, info: steps.append(info["dt"]))
    assert len(steps) == 3 and max(steps) <= limit
    assert np.allclose(steps, 2.5 * limit / 3, rtol=1e-3)
    assert solver.time == pytest.approx(2.5 * limit, rel=1e-14)
    assert solver.next_dt(solver.time + 0.5 * limit, limit=0.1 * limit) == pytest.approx(0.1 * limit, rel=1e-12)


def test_timings_total_the_steps():
    """``MPSSolver.timings``: each phase's seconds and the PPE iterations summed over the steps,
    with the solver's neighbour-list and AMG builds."""
    l0 = 0.02
    solver = MPSSolver(tank_with_water(2, l0, 0.1, 0.06, 0.1), MPSParams(l0=l0, dim=2, amg_reuse=3))
    # the lists are built once by the constructor, which checks the particles' spacing on them
    assert solver.timings == {"neighbours": 0.0, "density": 0.0, "ppe_assembly": 0.0, "ppe_solve": 0.0,
                              "rest": 0.0, "list_builds": 1, "amg_builds": 0, "ppe_iterations": 0}
    infos = [solver.step() for _ in range(7)]
    totals = solver.timings
    assert totals["ppe_iterations"] == sum(i["ppe_iterations"] for i in infos) > 0
    for phase in infos[0]["timings"]:
        assert totals[phase] == pytest.approx(sum(i["timings"][phase] for i in infos), rel=1e-12)
        assert totals[phase] > 0
    assert totals["amg_builds"] == sum(i["amg_rebuilt"] for i in infos) == 3      # steps 1, 4 and 7
    assert totals["list_builds"] >= 1


def test_probes_on_a_prescribed_field():
    l0 = 0.01
    block = fluid_block((0, 0), (0.3, 0.2), l0)
    block.p[:] = 5000.0 - RHO_G * block.x[:, 1]
    # kernel-weighted average of a linear field around a lattice point is exact by symmetry
    assert pressure_at(block, (0.155, 0.105), 2.1 * l0) == pytest.approx(5000 - RHO_G * 0.105, rel=1e-12)
    assert math.isnan(pressure_at(block, (1.0, 1.0), 2.1 * l0))
    assert surge_front(block, l0) == pytest.approx(0.3, rel=1e-12)
    drop = Particles.concatenate(block, fluid_block((0.5, 0.0), (0.51, 0.01), l0))   # a lone droplet ahead
    assert surge_front(drop, l0) == pytest.approx(0.3, rel=1e-12)
    assert surge_front(drop, l0, min_neighbours=0) == pytest.approx(0.51, rel=1e-12)
    assert water_height(block, 0.1, l0) == pytest.approx(0.2, rel=1e-12)
    assert water_height(block, 0.5, l0) == 0.0
    with pytest.raises(ValueError, match="gauge"):
        water_height(block, (0.1, 0.1), l0)


def withdrawn_piston(l0=0.02, speed=1.0):
    """Water in a tank under a piston resting on it (l0 above the top row), pulled up at ``speed`` m/s."""
    parts = tank_with_water(2, l0, 0.2, 0.1, 0.2)
    piston = fluid_block((0.06, 0.1), (0.14, 0.16), l0)
    piston.kind[:] = MOVING
    piston.kind[piston.x[:, 1] > 0.12] = MOVING_GHOST
    parts = Particles.concatenate(parts, piston)
    moving = parts.indices(MOVING, MOVING_GHOST)
    return parts, moving, np.tile([0.0, speed], (len(moving), 1))


def test_cavitation_solves_the_complementarity_problem():
    """Under a piston pulled off the water at 1 m/s the PPE asks for a suction of about
    rho v l0 / dt; with ``cavitation`` the pressure solves the linear complementarity
    problem 0 <= p, w = A p - b >= 0, p w = 0 of that PPE, and the piston feels no pull."""
    parts, moving, v = withdrawn_piston()
    solver = MPSSolver(parts, MPSParams(l0=0.02, dim=2, cavitation=True, clamp_negative_pressure=False))
    solver.set_moving(parts.x[moving], v)
    info = solver.step(1e-3)
    A, b = solver.ppe_system                                   # the PPE before rows cavitate
    assert spla.spsolve(A.tocsc(), b).min() < -0.5 * 1000 * 1.0 * 0.02 / 1e-3
    q = solver.ppe_pressure[solver.ppe_rows]
    w = A @ q - b
    scale = np.abs(b).max()
    assert q.min() >= 0.0 and q.max() > 0.0
    assert w.min() >= -1e-6 * scale
    assert np.abs(q * w).max() <= 1e-6 * scale * q.max()
    tension = solver.switches[1] & ~solver.free_surface & ~solver.switches[0]
    assert tension.sum() >= 4 and np.all(solver.ppe_pressure[tension] == 0.0) and info["ppe_passes"] >= 2
    assert np.all(solver.ppe_pressure[moving] == 0.0)


def test_the_active_set_reaches_the_same_pressure_from_any_first_set():
    """The cavitating rows of the withdrawn piston's PPE (``PPESolver.solve_nonnegative``):
    started from the rows in tension that a first solve found, one pass and the same
    pressure; started from every free row in tension, the same pressure and rows (the
    complementarity problem of an M-matrix has one solution)."""
    parts, moving, v = withdrawn_piston()
    solver = MPSSolver(parts, MPSParams(l0=0.02, dim=2, cavitation=True, clamp_negative_pressure=False))
    solver.set_moving(parts.x[moving], v)
    solver.step(1e-3)
    A, b = (a.copy() for a in solver.ppe_system)
    rows = solver.ppe_rows
    found = (solver.switches[1] & ~solver.free_surface & ~solver.switches[0])[rows]
    free = ~solver.switches[1][rows] | found
    diag_surface = A.diagonal()[~free][0]
    cold, tension, passes = ppe.PPESolver(tol=1e-10).solve_nonnegative(A, b, free, diag_surface)
    assert passes >= 3 and np.array_equal(tension, found)
    for first in (found, free):
        warm, again, passes_warm = ppe.PPESolver(tol=1e-10).solve_nonnegative(A, b, free, diag_surface,
                                                                               tension=first)
        np.testing.assert_array_equal(again, found)
        np.testing.assert_allclose(warm.p, cold.p, rtol=0, atol=1e-8 * cold.p.max())
        assert passes_warm == 1 if first is found else passes_warm >= 2
    # rows that follow from the set (a wall whose water separated) join the first set too
    extra = np.zeros_like(free)
    extra[np.flatnonzero(free & ~found)[np.argmax(cold.p[free & ~found])]] = True

    def dependent(tension):
        return extra if tension.any() else np.zeros_like(tension)

    cold, tension, _ = ppe.PPESolver(tol=1e-10).solve_nonnegative(A, b, free, diag_surface, dependent=dependent)
    assert tension[extra].all() and cold.p[extra] == 0.0
    warm, again, passes_warm = ppe.PPESolver(tol=1e-10).solve_nonnegative(
        A, b, free, diag_surface, dependent=dependent, tension=tension & ~extra)
    np.testing.assert_array_equal(again, tension)
    np.testing.assert_allclose(warm.p, cold.p, rtol=0, atol=1e-8 * cold.p.max())
    assert passes_warm == 1


def test_frozen_switches_replace_the_solvers_own():
    """A step with ``frozen`` set to the switches of the same step repeats it; frozen
    switches with an extra p = 0 row put p = 0 there."""
    parts, moving, v = withdrawn_piston(speed=0.2)
    params = MPSParams(l0=0.02, dim=2, cavitation=True)
    first = MPSSolver(parts, params)
    first.set_moving(parts.x[moving], v)
    first.step(1e-3)
    again = MPSSolver(parts, params)
    again.frozen = first.switches
    again.set_moving(parts.x[moving], v)
    again.step(1e-3)
    np.testing.assert_allclose(again.ppe_pressure, first.ppe_pressure, rtol=0, atol=1e-6 * first.ppe_pressure.max())
    k = int(np.argmax(first.ppe_pressure))
    dry, dirichlet = (a.copy() for a in first.switches)
    dirichlet[k] = True
    third = MPSSolver(parts, params)
    third.frozen = (dry, dirichlet)
    third.set_moving(parts.x[moving], v)
    third.step(1e-3)
    assert third.ppe_pressure[k] == 0.0 and first.ppe_pressure[k] > 0.0
    np.testing.assert_array_equal(third.switches[1], dirichlet)


def test_a_wall_that_the_water_left_carries_no_pressure():
    """A side plate pulled off the water at 0.3 m/s: the water beside it cavitates and the
    plate's wall rows carry p = 0, although the water beyond that layer is under its
    hydrostatic pressure (their harmonic extension, ``wall_source = 'none'``, reaches it:
    measured 264 Pa without the separation rule)."""
    l0, depth = 0.02, 0.12
    lo, hi = np.zeros(2), np.array([0.3, 0.2])
    parts = Particles.concatenate(box_tank(lo, hi, l0), fluid_block(lo, (0.2, depth), l0, tank=(lo, hi)))
    plate = fluid_block((0.2, 0.0), (0.26, 0.16), l0)
    plate.kind[:] = MOVING
    plate.kind[plate.x[:, 0] > 0.22] = MOVING_GHOST
    parts = Particles.concatenate(parts, plate)
    moving = parts.indices(MOVING, MOVING_GHOST)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, cavitation=True, wall_source="none"))
    solver.set_moving(parts.x[moving], np.tile([0.3, 0.0], (len(moving), 1)))
    solver.step(1e-3)
    p = solver.ppe_pressure
    assert p[parts.kind == FLUID].max() > 0.5 * RHO_G * depth
    np.testing.assert_array_equal(p[parts.indices(MOVING)], 0.0)


def test_the_lists_shared_with_the_collisions_change_nothing(monkeypatch):
    """The collisions read the pair lists within re_grad + COLLISION_MARGIN l0 and the number
    density and operators reuse them; a pair beyond re_grad weighs 0 in their sums, so the
    run is bitwise the one that restricts the lists again after every collision (margin 0)."""
    l0 = 0.02
    tank = ((0.0, 0.0), (0.8, 0.5))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0), (0.2, 0.4), l0, tank=tank))
    fluid = parts.kind == FLUID
    parts.v[fluid] = np.random.default_rng(0).normal(0.0, 3.0, (fluid.sum(), 2))   # stirred: particles collide
    kicks = []
    collision = ok.collision

    def counted(*args):
        collision(*args)
        kicks.append(np.abs(args[-1][args[4]]).max())

    monkeypatch.setattr(ok, "collision", counted)

    def run(margin):
        monkeypatch.setattr(MPSSolver, "COLLISION_MARGIN", margin)
        solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, re_lap=3.1, gradient="pmin"))
        for _ in range(20):
            solver.step()
        return solver.particles

    shared, again = run(MPSSolver.COLLISION_MARGIN), run(0.0)
    for name in ("x", "v", "p"):
        assert np.array_equal(getattr(shared, name), getattr(again, name)), name
    assert sum(k > 0 for k in kicks[:20]) >= 5         # collisions in at least 5 of the 20 steps


def steps_with_lists(parts, around, steps, monkeypatch, dt=None, **params):
    """A solver stepped ``steps`` times, its lists built near the water (the default) or for all."""
    solver = MPSSolver(parts, MPSParams(dim=parts.dim, **params))
    if not around:
        monkeypatch.setattr(solver, "build_lists", lambda x: solver._list.build(x, short=~solver._member))
    for _ in range(steps):
        solver.step(dt)
    return solver


def test_lists_only_near_the_water_change_nothing(monkeypatch):
    """The lists are built only for the particles within their radius of the fluid (by
    cells) and for the ghosts beside those: a dam break's run is bitwise the one with
    lists for all particles, and the far walls are dry, with number density 0 and no
    free-surface flag."""
    l0 = 0.02
    tank = ((0.0, 0.0), (1.2, 0.6))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0), (0.2, 0.4), l0, tank=tank))
    near, every = (steps_with_lists(parts, around, 40, monkeypatch, l0=l0, re_lap=3.1, gradient="pmin")
                   for around in (True, False))
    for name in ("x", "v", "p"):
        assert np.array_equal(getattr(near.particles, name), getattr(every.particles, name)), name
    fluid = near.particles.kind == FLUID
    np.testing.assert_array_equal(near.free_surface[fluid], every.free_surface[fluid])
    unlisted = near._original(~near._list.listed)
    assert unlisted.sum() > 0.3 * parts.n                 # most of the tank's walls and ghosts
    assert not np.any(fluid[unlisted])
    assert np.all(near.number_density[unlisted] == 0) and not np.any(near.free_surface[unlisted])
    assert np.all(near.particles.p[unlisted] == 0)


def test_a_ghost_beside_a_wet_wall_keeps_its_pressure(monkeypatch):
    """A ghost farther than the list radius from the water but within the gradient's radius
    of a wall row that has water within the Laplacian's has its interpolated pressure, as
    with lists for all particles: two particles of water on a floor, at several places
    along it (a ghost of the corner two layers down is such a ghost at some of them)."""
    l0 = 0.02
    walls = box_tank((0.0, 0.0), (1.2, 0.6), l0)
    for shift in np.arange(0.0, 1.0, 0.1):
        x = np.array([[14.65 + shift, 0.5], [15.65 + shift, 0.5]]) * l0
        parts = Particles.concatenate(walls, Particles(x, np.full(2, FLUID)))
        near, every = (steps_with_lists(parts, around, 1, monkeypatch, dt=1e-4, l0=l0) for around in (True, False))
        np.testing.assert_array_equal(near.particles.p, every.particles.p)
