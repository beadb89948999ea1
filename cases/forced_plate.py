"""Interface particles driven by a vibrating plate (paper 3.2.2): deformation transfer.

The ``plate-vibration`` plate (0.4 x 0.4 x 0.01 m, E 100 MPa, nu 0.3, rho 1000,
simply supported, initial velocity of mode (2, 2)) carries interface particles of
spacing l0 = 0.0025 m on its top face, moved by the structure through the
interface transfer. Observables: ``omega_22`` measured from the particle nearest
(a/4, b/4) against Eq 34 (472.23 rad/s; paper 488.96, +3.54 %);
``coincidence_error``: the largest distance between a particle and the deformed
facets (its displacement against the finite element displacement at its host
point), relative to the largest deflection; ``energy_drift`` of the plate.
"""
from __future__ import annotations

import numpy as np

from cases import plate_vibration
from mpsfsi.case import Metric, resolve_params
from mpsfsi.scene import InterfaceProbe, Scene
from mpsfsi.signals import angular_frequency, relative_drift

PRESETS = {
    "coarse": dict(plate_vibration.PRESETS["coarse"], l0=0.01, transfer="shape"),
    "paper": dict(plate_vibration.PRESETS["paper"], l0=0.0025, transfer="shape"),
}
"""``paper``: l0 = 0.0025, grid 0.01 (Hex2), 10 periods; ``coarse``: l0 = 0.01, grid 0.04."""


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    base = plate_vibration.scene(p)
    plate = base.bodies[0]
    plate = type(plate)(**{**plate.__dict__, "wetted": ("wetted",)})
    probe = InterfaceProbe("particle", "plate", p["l0"], (p["a"] / (2 * p["m"]), 0.0, p["b"] / (2 * p["n"])),
                           p["transfer"])
    return Scene(bodies=(plate,), probes=(probe,), analysis="dynamic", dt=base.dt, t_end=base.t_end,
                 gravity=base.gravity)


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def metrics(result, p: dict) -> dict[str, Metric]:
    """Frequency from the particle, coincidence error, energy drift."""
    uy = result.probes["particle_uy"]
    return {
        "omega_22": Metric(angular_frequency(result.t, uy), plate_vibration.omega_theory(p), "rad/s"),
        "coincidence_error": Metric(float(np.max(result.probes["particle_coincidence"]) / np.max(np.abs(uy))),
                                    None, "1"),
        "energy_drift": Metric(relative_drift(result.energies["plate_total"]), None, "1"),
    }


def plot(result, p: dict, path) -> None:
    """The particle's displacement against a sine at Eq 34's frequency; coincidence error."""
    import numpy as np

    from mpsfsi.plots import compare

    uy = result.probes["particle_uy"]
    ref = np.max(np.abs(uy)) * np.sin(plate_vibration.omega_theory(p) * result.t)
    compare(path, f"forced-plate: interface particle ({p['transfer']} transfer)", [
        dict(xlabel="t (s)", ylabel="u_y (m)", curves=[("particle", result.t, uy, "-"),
                                                      ("sine at 472.23 rad/s", result.t, ref, "--")]),
        dict(xlabel="t (s)", ylabel="coincidence (m)",
             curves=[("max |particle - facet|", result.t, result.probes["particle_coincidence"], "-")])])
