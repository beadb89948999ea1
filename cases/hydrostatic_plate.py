"""Water column at rest on a simply supported elastic plate (paper 3.2.1, coupled).

A 0.4 x 0.4 x 0.6 m column of water stands on the aluminium plate of
``plate-static`` (0.4 x 0.4 x 0.04 m, E 67.5 GPa, nu 0.34, rho 2700), which forms
the tank's floor; the tank's walls are rigid. The fluid loads the plate through
the interface on its ``wetted`` (top) face; the plate's motion moves the interface
particles. Observables (averaged over the second half of the run, when the plate
oscillates about its equilibrium):

- ``plate_force``: the fluid's load on the plate against rho g H a b = 941.76 N;
- ``center_deflection``: mid-plane centre against Kirchhoff (Eq 28, -1.773e-6 m);
- ``center_deflection_vs_structure_only``: against ``plate-static``'s solution on
  the same mesh under the exact hydrostatic load (isolates the coupling error);
- ``energy_drift``: max |E - E0| / E0 of the system energy (Eqs 29-32).
"""
from __future__ import annotations

import numpy as np

from cases import plate_static
from mpsfsi.case import Metric, resolve_params
from mpsfsi.fluid.params import MPSParams
from mpsfsi.scene import Coupling, Fluid, FluidBlock, PointProbe, Scene, Tank
from mpsfsi.signals import relative_drift
from mpsfsi.theory import flexural_rigidity, kirchhoff_center_deflection

G = 9.81
PAPER_FLUID = dict(gradient="paper", wall_pressure="ppe", shifting=0.0, surface_pressure="zero", settle=0.0)
"""The paper's fluid (Eq 4, wall particles in the PPE, p = 0 on the surface, from the lattice)."""
WATER_AT_REST = dict(gradient="corrected", wall_pressure="mirror", shifting=1e-3, surface_pressure="hydrostatic",
                     settle=0.2)
"""The defaults: water settled for 0.2 s, corrected gradient, mirror walls, shifting 1e-3 and
the hydrostatic surface value (docs/stability.md)."""
AT_THE_FLUIDS_STEP = dict(dt=1e-3, scheme="iqn-ils", compressibility=4.5e-8, compressibility_form="increment")
"""Strong coupling at the fluid's step of 1e-3 s (the staggered exchange needs 1e-4 s against
the added mass), with the PPE's diagonal shift rho kappa / dt^2 that the default has at
1e-4 s, on the pressure's change from the last step (``MPSParams.compressibility_form``):
without it the water's pressure alternates from step to step at this dt."""
_BASE = dict(plate_static.PRESETS["coarse"], l0=0.04, dt=1e-4, t_end=0.06, k=1, transfer="shape", scheme="css",
             rho_water=1000.0, courant=0.2, compressibility=4.5e-10, compressibility_form="absolute",
             beta2=2e-5, settle_damping=0.01, missing_neighbours="omitted", **WATER_AT_REST)
PRESETS = {
    "coarse": dict(_BASE),
    "medium": dict(_BASE, l0=0.02, dt=5e-5),
    "paper": dict(_BASE, l0=0.008, dt=2e-5, t_end=0.2, grid=0.01),
}
"""``coarse``: l0 = 0.04 (1,500 fluid particles), about a minute on 2 cores;
``medium``: l0 = 0.02 (12,000); ``paper``: the paper's l0 = 0.008, dt = 2e-5 and
0.2 s (an overnight run). The water is that of :data:`WATER_AT_REST`, which meets the
benchmark's goals at l0 = 0.04 and 0.02 (force within 0.09 %, deflection within 0.6 %
of the structure-only one, energy drift below 1.5e-5); ``--set`` the entries of
:data:`PAPER_FLUID` for the paper's fluid (force +0.41 %, drift 9.7e-4 at l0 = 0.04).

``scheme`` is the coupling's (``Coupling.scheme``, default ``'css'``) and
``compressibility``, ``compressibility_form``, ``missing_neighbours`` the fluid's (``MPSParams``;
``missing_neighbours`` 'omitted' here, with which the figures were measured). With
:data:`AT_THE_FLUIDS_STEP` (``--set dt=1e-3 --set scheme=iqn-ils --set
compressibility=4.5e-8 --set compressibility_form=increment``) the plate takes the
fluid's step: the same goals in 60 steps (force +0.022 %, deflection +0.57 %, drift
2.1e-5), and the water is held for 1 s (``--set t_end=1.0``: force +0.034 %, drift
5.7e-5), which the staggered scheme's 10,000 steps of 1e-4 s do not (README,
"Stability at the extremes").

The plate carries light stiffness-proportional Rayleigh damping (``beta2`` = 2e-5 s:
4 % of critical at its first dry mode) so that it settles to the static equilibrium
the benchmark asks for; the dissipated energy is part of the energy balance.
Without it, the undamped average-acceleration plate and the staggered exchange
grow an oscillation of the load (measured at l0 = 0.04: load swinging 0-2,400 N
after 0.05 s); at dt = 5e-4 s the exchange is unstable at once (added mass)."""


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    plate = plate_static.scene(p).bodies[0]
    plate = type(plate)(**{**plate.__dict__, "pressure": (), "rayleigh": (0.0, p["beta2"])})  # fluid loads it
    a, b, H, l0 = p["a"], p["b"], p["water_depth"], p["l0"]
    params = MPSParams(l0=l0, dim=3, rho=p["rho_water"], courant=p["courant"], dt_max=p["dt"],
                       gradient=p["gradient"], wall_pressure=p["wall_pressure"], shifting=p["shifting"],
                       surface_pressure=p["surface_pressure"], missing_neighbours=p["missing_neighbours"],
                       compressibility=p["compressibility"], compressibility_form=p["compressibility_form"])
    top = round(1.25 * H / l0) * l0
    fluid = Fluid(params, (FluidBlock((0.0, 0.0, 0.0), (a, H, b)),), Tank((0.0, 0.0, 0.0), (a, top, b)),
                  settle=p["settle"], settle_damping=p["settle_damping"])
    centre = PointProbe("center", "plate", (a / 2, -p["h"] / 2, b / 2))
    return Scene(bodies=(plate,), fluid=fluid, probes=(centre,),
                 coupling=Coupling(k=p["k"], transfer=p["transfer"], scheme=p["scheme"]), dt=p["dt"], t_end=p["t_end"],
                 output_interval=p["dt"] * p["k"], frame_interval=p["t_end"] / 10)


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def structure_only_deflection(p: dict) -> float:
    """Centre deflection of ``plate-static`` on the same mesh under rho_w g H + self-weight, m."""
    from mpsfsi.runner import simulate

    return float(simulate(plate_static.scene(p), progress=False).probes["center_uy"][-1])


def metrics(result, p: dict) -> dict[str, Metric]:
    """Force, deflection (vs Kirchhoff and vs structure-only) and energy drift."""
    late = result.t >= 0.5 * result.t[-1]
    force = -float(np.mean(result.probes["plate_fluid_force_y"][late]))
    w = float(np.mean(result.probes["center_uy"][late]))
    q = p["rho_water"] * G * p["water_depth"] + p["rho"] * G * p["h"]
    kirchhoff = -kirchhoff_center_deflection(q, p["a"], flexural_rigidity(p["E"], p["nu"], p["h"]))
    e = result.energies["system_total"] + result.energies["plate_dissipated"]
    return {
        "plate_force": Metric(force, p["rho_water"] * G * p["water_depth"] * p["a"] * p["b"], "N"),
        "center_deflection": Metric(w, kirchhoff, "m"),
        "center_deflection_vs_structure_only": Metric(w, structure_only_deflection(p), "m"),
        "energy_drift": Metric(relative_drift(e), None, "1"),
        "steps": Metric(result.steps, None, "1"),
    }


def plot(result, p: dict, path) -> None:
    """Fluid force and centre deflection histories against their references; system energy."""
    from mpsfsi.plots import compare

    m = metrics(result, p)
    e = result.energies["system_total"] + result.energies["plate_dissipated"]
    compare(path, "hydrostatic-plate: water column on an elastic plate", [
        dict(xlabel="t (s)", ylabel="force (N)", curves=[("fluid on plate", result.t, -result.probes["plate_fluid_force_y"], "-")],
             hlines=[("rho g H a b", m["plate_force"].reference)]),
        dict(xlabel="t (s)", ylabel="u_y centre (m)", curves=[("coupled", result.t, result.probes["center_uy"], "-")],
             hlines=[("structure-only", m["center_deflection_vs_structure_only"].reference)]),
        dict(xlabel="t (s)", ylabel="E / E0 - 1", curves=[("system (Eqs 29-32)", result.t, e / e[0] - 1, "-")])])
