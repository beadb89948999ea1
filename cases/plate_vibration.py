"""Free vibration of a simply supported plate in mode (2, 2) (paper 3.2.2, structure only).

A 0.4 x 0.4 x 0.01 m plate (E 100 MPa, nu 0.3, rho 1000 kg/m3, no gravity) starts
from rest with the velocity v_y = sin(2 pi x / a) sin(2 pi z / b). Observables: the
angular frequency from the time history at (a/4, b/4), against Kirchhoff's
472.23 rad/s (Eqs 34-35; the paper measured 488.96, +3.54 %), and the drift of the
total energy, which average-acceleration Newmark conserves to round-off.
"""
from __future__ import annotations

import numpy as np

from mpsfsi.case import Metric, resolve_params
from mpsfsi.scene import BoxMesh, ElasticBody, Material, PointProbe, Scene
from mpsfsi.signals import angular_frequency, relative_drift
from mpsfsi.theory import flexural_rigidity, plate_frequency

_BASE = dict(a=0.4, b=0.4, h=0.01, E=100e6, nu=0.3, rho=1000.0, m=2, n=2, amplitude=1.0,
             element="Hex2", layers=1, support_model="lateral-faces", solver="auto",
             periods=10.0, steps_per_period=80)
PRESETS = {
    "coarse": dict(_BASE, grid=0.04, periods=4.0, steps_per_period=40),
    "paper": dict(_BASE, grid=0.01),
}
"""``paper`` is the paper's grid (0.01 m); ``coarse`` runs in seconds."""


def omega_theory(p: dict) -> float:
    """Kirchhoff angular frequency of mode (m, n) (Eq 34), rad/s."""
    D = flexural_rigidity(p["E"], p["nu"], p["h"])
    return plate_frequency(p["m"], p["n"], p["a"], p["b"], D, p["rho"], p["h"])


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    a, b, m, n, amp = p["a"], p["b"], p["m"], p["n"], p["amplitude"]

    def velocity(x):
        v = np.zeros_like(x)
        v[1] = amp * np.sin(m * np.pi * x[0] / a) * np.sin(n * np.pi * x[2] / b)
        return v

    plate = ElasticBody(
        name="plate",
        mesh=BoxMesh((a, p["h"], b), (max(1, round(a / p["grid"])), p["layers"], max(1, round(b / p["grid"]))),
                     (0.0, -p["h"], 0.0), "plate"),
        material=Material(p["rho"], p["E"], p["nu"]),
        element=p["element"],
        simply_supported=("xmin", "xmax", "zmin", "zmax"),
        support_model=p["support_model"],
        gravity=False,
        solver=p["solver"],
        initial_velocity=velocity,
    )
    period = 2 * np.pi / omega_theory(p)
    probe = PointProbe("P", "plate", (a / (2 * m), -p["h"] / 2, b / (2 * n)))
    return Scene(bodies=(plate,), probes=(probe,), analysis="dynamic",
                 dt=period / p["steps_per_period"], t_end=p["periods"] * period, gravity=(0.0, 0.0, 0.0))


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def metrics(result, p: dict) -> dict[str, Metric]:
    """``omega_22`` against Eq 34 and ``energy_drift`` (max |E - E0| / E0)."""
    omega = angular_frequency(result.t, result.probes["P_uy"])
    return {
        "omega_22": Metric(omega, omega_theory(p), "rad/s"),
        "energy_drift": Metric(relative_drift(result.energies["plate_total"]), None, "1"),
        "time_per_step": Metric(result.timings["plate"]["solve"] / max(result.steps, 1), None, "s"),
        "dt_s_estimate": Metric(result.model.structures["plate"].stable_dt(), None, "s"),
    }


def plot(result, p: dict, path) -> None:
    """Displacement history at (a/4, b/4) against a sine at Eq 34's frequency; energies."""
    import numpy as np

    from mpsfsi.plots import compare

    uy = result.probes["P_uy"]
    ref = np.max(np.abs(uy)) * np.sin(omega_theory(p) * result.t)
    e = result.energies
    compare(path, "plate-vibration: mode (2, 2)", [
        dict(xlabel="t (s)", ylabel="u_y (m)", curves=[("mpsfsi", result.t, uy, "-"),
                                                      ("sine at 472.23 rad/s (Eq 34)", result.t, ref, "--")]),
        dict(xlabel="t (s)", ylabel="energy (J)", curves=[(k, result.t, e[f"plate_{k}"], "-")
                                                          for k in ("kinetic", "strain", "total")])])
