"""MPS fluid: moving particle semi-implicit method (Section 2.1 of Zhang, Zha & Wan 2022).

Particles sit on a lattice of spacing ``l0`` (kinds FLUID, WALL, GHOST, MOVING,
MOVING_GHOST); walls are one layer of wall particles (PPE unknowns) and two layers
of ghost particles (Fig 2). Each step is a viscosity + gravity predictor, the PPE
with the mixed source term (Eq 8) on the fluid and wall particles off the free
surface (Eqs 10-11), solved by AMG-preconditioned CG, and a pressure-gradient
corrector (Eq 4); the time step follows the CFL condition (Eq 20). Kernels are in
the ``*_kernels`` modules (Numba); everything else is plain Python.

Examples
--------
A 2D water column collapsing in a tank, and its surge front after 0.1 s::

    from mpsfsi.fluid import (MPSParams, MPSSolver, Particles, box_tank, fluid_block,
                              pressure_at, surge_front, water_height)

    L, l0 = 0.146, 0.146 / 20
    tank = ((0.0, 0.0), (4 * L, 3 * L))                      # inner box, m
    particles = Particles.concatenate(box_tank(*tank, l0),
                                      fluid_block((0.0, 0.0), (L, 2 * L), l0, tank=tank))
    solver = MPSSolver(particles, MPSParams(l0=l0, dim=2))   # gravity (0, -9.81)
    solver.run(0.1)                                          # adaptive dt (Eq 20)
    state = solver.particles                                 # in the original order
    front = surge_front(state, l0)                           # m
    h = water_height(state, 0.5 * L, l0)                     # m, at x = L/2
    p = pressure_at(state, (0.5 * L, 0.02), 2.1 * l0)        # Pa
    info = solver.step()      # dt, PPE iterations and residual, timings per phase

For a structure coupling, give the wetted particles the kinds MOVING and
MOVING_GHOST and call ``solver.set_moving(x, v)`` before each step.
"""
import importlib

_EXPORTS = {
    "LatticeConstants": "operators", "lattice_constants": "operators", "weight": "operators",
    "FLUID": "particles", "GHOST": "particles", "MOVING": "particles", "MOVING_GHOST": "particles",
    "WALL": "particles", "Particles": "particles",
    "PPEConvergenceError": "ppe",
    "pressure_at": "probes", "surge_front": "probes", "water_height": "probes",
    "box_tank": "seeding", "fluid_block": "seeding", "lattice": "seeding", "rigid_wall": "seeding",
    "MPSParams": "params", "MPSSolver": "solver",
}
__all__ = list(_EXPORTS)


def __getattr__(name):
    """Import on first use, so that ``mpsfsi.fluid.params`` loads without Numba."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
