"""Water at rest in a box tank (fluid only): hydrostatic pressure, stability.

A column of water H deep in a tank W wide (and W deep in 3D). After settling, the
pressure on the floor must be rho g H and the pressure field rho g (H - y).
Observables: ``bottom_pressure`` (the floor wall particles' pressure extrapolated
to the floor with the wall's Neumann condition, p_wall - rho g l0 / 2, averaged
over the central half of the floor) against rho g H; ``profile_rms`` (RMS of
p - rho g (H - y) over the fluid particles, relative to rho g H); the kinetic
energy at the end relative to its maximum; particles that left the tank.
"""
from __future__ import annotations

import numpy as np

from mpsfsi.case import Metric, resolve_params
from mpsfsi.fluid.params import MPSParams
from mpsfsi.scene import Fluid, FluidBlock, PressureProbe, Scene, Tank

AT_REST = dict(gradient="corrected", wall_pressure="mirror", shifting=1e-3, surface_pressure="hydrostatic",
               missing_neighbours="air", compressibility=4.5e-8, compressibility_form="increment")
"""The defaults: the fluid that holds the water at rest (case parameters and ``MPSParams``
fields): the corrected gradient, mirror walls, shifting 1e-3, the hydrostatic surface value,
air at p = 0 for the neighbours a particle near the surface lacks in Eq 6, and the
compressibility 4.5e-8 on the pressure's change. With it the coarse tank stays at rest for
20 s (10,000 steps of 2e-3 s) in 2D and 3D (README, "Stability at the extremes")."""
PAPER_FLUID = dict(gradient="paper", wall_pressure="ppe", shifting=0.0, surface_pressure="zero",
                   missing_neighbours="omitted", compressibility=4.5e-10, compressibility_form="absolute")
"""The paper's fluid (Eq 4, wall particles in the PPE, p = 0 on the surface, the compressibility
of water on the pressure): over 20 s the 2D coarse tank's floor pressure ends 17 % off rho g H."""
_BASE = dict(dim=3, width=0.2, depth=0.2, l0=0.02, t_end=1.0, courant=0.2, dt_max=2e-3,
             ppe_solver="amg", rho=1000.0, gamma=0.01, settle=0.0, settle_damping=0.01, **AT_REST)

PRESETS = {
    "coarse": dict(_BASE),
    "medium": dict(_BASE, l0=0.01),
}
"""``coarse``: 3D, l0 = 0.02 (1,000 fluid particles); ``--set dim=2`` for the 2D tank. The fluid's
fields (``gamma``, ``gradient`` ... ``compressibility_form``) are those of ``MPSParams``, by default
:data:`AT_REST` and the paper's gamma = 0.01 (the weight of the density term of Eq 8; at 0.03
the coarse floor is closer to rho g H after 1 s, but the 2D tank at l0 = 0.01 sloshes and the
3D one loses a particle at 3.35 s: docs/accuracy.md); ``--set`` the entries of :data:`PAPER_FLUID` for
the paper's fluid."""


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    dim, W, H, l0 = p["dim"], p["width"], p["depth"], p["l0"]
    lo = (0.0, 0.0, 0.0)[:dim]
    params = MPSParams(l0=l0, dim=dim, rho=p["rho"], courant=p["courant"], dt_max=p["dt_max"],
                       ppe_solver=p["ppe_solver"], gamma=p["gamma"],
                       gradient=p["gradient"], wall_pressure=p["wall_pressure"], shifting=p["shifting"],
                       surface_pressure=p["surface_pressure"], missing_neighbours=p["missing_neighbours"],
                       compressibility=p["compressibility"],
                       compressibility_form=p["compressibility_form"])
    top = H + 0.5 * H
    hi_tank = (W, round(top / l0) * l0, W)[:dim]
    fluid = Fluid(params, (FluidBlock(lo, (W, H, W)[:dim]),), Tank(lo, hi_tank),
                  settle=p["settle"], settle_damping=p["settle_damping"])
    mid = (W / 2, H / 2, W / 2)[:dim]
    return Scene(fluid=fluid, probes=(PressureProbe("mid", mid),), dt=p["dt_max"], t_end=p["t_end"],
                 output_interval=p["t_end"] / 100, frame_interval=p["t_end"] / 10,
                 gravity=(0.0, -9.81, 0.0))


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def metrics(result, p: dict) -> dict[str, Metric]:
    """Floor pressure, profile RMS, final/peak kinetic energy, escaped particles."""
    from mpsfsi.fluid import FLUID, WALL

    g, rho, H, W, l0 = 9.81, p["rho"], p["depth"], p["width"], p["l0"]
    state = result.model.fluid.particles
    x, kind, pr = state.x, state.kind, state.p
    horizontal = [0] if p["dim"] == 2 else [0, 2]
    central = np.all(np.abs(x[:, horizontal] - W / 2) < W / 4, axis=1)
    floor = (kind == WALL) & np.isclose(x[:, 1], -0.5 * l0) & central
    p_floor = float(np.mean(pr[floor]) - 0.5 * l0 * rho * g)
    fluid = kind == FLUID
    profile = np.sqrt(np.mean((pr[fluid] - rho * g * (H - x[fluid, 1])) ** 2)) / (rho * g * H)
    ke = result.energies["fluid_kinetic"]
    inside = np.all((x[fluid][:, horizontal] > 0) & (x[fluid][:, horizontal] < W), axis=1) & (x[fluid, 1] > 0)
    return {
        "bottom_pressure": Metric(p_floor, rho * g * H, "Pa"),
        "profile_rms": Metric(float(profile), None, "1"),
        "kinetic_energy_final_over_peak": Metric(float(ke[-1] / max(ke.max(), 1e-300)), None, "1"),
        "escaped_particles": Metric(int(np.count_nonzero(~inside)), None, "1"),
        "n_particles": Metric(int(np.count_nonzero(fluid)), None, "1"),
        "steps": Metric(result.steps, None, "1"),
    }


def plot(result, p: dict, path) -> None:
    """Final pressure of every fluid particle against rho g (H - y)."""
    import numpy as np

    from mpsfsi.fluid import FLUID
    from mpsfsi.plots import compare

    s = result.model.fluid.particles
    f = s.kind == FLUID
    y = np.linspace(0.0, p["depth"], 2)
    compare(path, "hydrostatic-tank: pressure profile", [dict(
        xlabel="y (m)", ylabel="p (Pa)", curves=[("particles", s.x[f, 1], s.p[f], "."),
                                                  ("rho g (H - y)", y, p["rho"] * 9.81 * (p["depth"] - y), "k-")])])
