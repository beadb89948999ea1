"""MPS time step (Section 2.1): parameters, hydrostatic tank, ordering, moving walls, checks, probes."""
import math

import numpy as np
import pytest

from mpsfsi.fluid.particles import FLUID, GHOST, MOVING, MOVING_GHOST, WALL, Particles
from mpsfsi.fluid.probes import pressure_at, surge_front, water_height
from mpsfsi.fluid.seeding import box_tank, fluid_block
from mpsfsi.fluid.solver import MPSParams, MPSSolver

RHO_G = 1000 * 9.81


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
    ("skin", -0.1, "skin = -0.1"), ("dt_max", 0.0, "dt_max = 0.0"),
])
def test_bad_parameters(field, value, match):
    kwargs = {"l0": 0.01, field: value}
    with pytest.raises(ValueError, match=match):
        MPSParams(**kwargs)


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


def test_hydrostatic_tank_2d():
    l0, depth = 0.01, 0.2
    parts = tank_with_water(2, l0, 0.2, depth, 0.3)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2))
    floor = parts.indices(WALL)
    floor = floor[(parts.x[floor, 1] < 0) & (np.abs(parts.x[floor, 0] - 0.1) < 0.05)]
    mean_floor, mid = [], []
    while solver.time < 0.6:
        solver.step()
        if solver.time > 0.3:
            mean_floor.append(solver.particles.p[floor].mean())
            mid.append(pressure_at(solver.particles, (0.1, 0.1), 2.1 * l0))
    state = solver.particles
    fluid = state.kind == FLUID
    assert fluid.sum() == parts.count(FLUID) and state.n == parts.n           # nothing created or lost
    np.testing.assert_array_equal(state.kind, parts.kind)                      # original order kept
    # no fluid particle left the tank's inner box (walls sit l0/2 outside it)
    assert np.all((state.x[fluid] > 0) & (state.x[fluid] < [0.2, 0.3]))
    # time-averaged floor pressure vs rho g H: the settling lattice's pressure noise averages out; the
    # remaining bias (+2-3 %) comes from the truncated Laplacian stencil under the free surface
    assert np.mean(mean_floor) == pytest.approx(RHO_G * depth, rel=0.05)
    # time-averaged mid-depth probe (its kernel average is exact for a linear field); same noise
    # and bias, relative to half the pressure
    assert np.mean(mid) == pytest.approx(RHO_G * (depth - 0.1), rel=0.1)
    assert water_height(state, 0.1, l0) == pytest.approx(depth, abs=l0)      # a settling of < 1 row


def test_hydrostatic_tank_3d():
    l0, depth = 0.02, 0.12
    parts = tank_with_water(3, l0, 0.12, depth, 0.16)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=3))
    floor = parts.indices(WALL)
    floor = floor[(parts.x[floor, 1] < 0) & np.all(np.abs(parts.x[floor][:, [0, 2]] - 0.06) < 0.03, axis=1)]
    mean_floor = []
    while solver.time < 0.3:
        solver.step()
        if solver.time > 0.15:
            mean_floor.append(solver.particles.p[floor].mean())
    state = solver.particles
    assert state.n == parts.n and np.all(state.x[state.kind == FLUID, 1] > 0)
    # six rows of water only: the surface-stencil bias is larger than in the 2D test
    assert np.mean(mean_floor) == pytest.approx(RHO_G * depth, rel=0.1)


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


def test_nan_and_escape_are_reported():
    l0 = 0.02
    parts = tank_with_water(2, l0, 0.1, 0.06, 0.1)
    k = int(parts.indices(FLUID)[0])      # the lowest index: the first NaN once it spreads to neighbours
    parts.v[k] = [np.nan, 0.0]
    with pytest.raises(ValueError, match=f"fluid particle {k} .*NaN.*Courant number"):
        MPSSolver(parts, MPSParams(l0=l0, dim=2)).step(1e-3)
    parts.v[k] = 0.0
    top = int(parts.indices(FLUID)[-1])
    parts.v[top] = [0.0, 50.0]                                                 # shoots out of the open top
    lo, hi = parts.x.min(0), parts.x.max(0) + 0.05
    with pytest.raises(ValueError, match=f"step 1 .*fluid particle {top} .*left the domain"):
        MPSSolver(parts, MPSParams(l0=l0, dim=2), domain=(lo, hi)).step(2e-3)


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


def test_probes_on_a_prescribed_field():
    l0 = 0.01
    block = fluid_block((0, 0), (0.3, 0.2), l0)
    block.p[:] = 5000.0 - RHO_G * block.x[:, 1]
    # kernel-weighted average of a linear field around a lattice point is exact by symmetry
    assert pressure_at(block, (0.155, 0.105), 2.1 * l0) == pytest.approx(5000 - RHO_G * 0.105, rel=1e-12)
    assert math.isnan(pressure_at(block, (1.0, 1.0), 2.1 * l0))
    assert surge_front(block, l0) == pytest.approx(0.3, rel=1e-12)
    assert water_height(block, 0.1, l0) == pytest.approx(0.2, rel=1e-12)
    assert water_height(block, 0.5, l0) == 0.0
    with pytest.raises(ValueError, match="gauge"):
        water_height(block, (0.1, 0.1), l0)
