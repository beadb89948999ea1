"""Simply supported aluminium plate under the hydrostatic load of 0.6 m of water (paper 3.2.1).

A 0.4 x 0.4 x 0.04 m plate (E 67.5 GPa, nu 0.34, rho 2700 kg/m3) carries the water
pressure rho_w g H on its top face plus its self-weight: q = 6945.5 Pa in total.
Observable: the deflection of the mid-plane centre, against Kirchhoff theory
(Eq 28, alpha = 0.00406: -1.773e-6 m) and the Mindlin (shear-deformable) Navier
series (-1.872e-6 m); a 3D solid converges near the latter. The support is the
named choice ``support_model`` (see :mod:`mpsfsi.structure.supports`).
"""
from __future__ import annotations

from mpsfsi.case import Metric, resolve_params
from mpsfsi.scene import BoxMesh, ElasticBody, Material, PointProbe, Scene
from mpsfsi.theory import flexural_rigidity, kirchhoff_center_deflection, navier_center_deflection

RHO_WATER, G = 1000.0, 9.81

_BASE = dict(a=0.4, b=0.4, h=0.04, E=67.5e9, nu=0.34, rho=2700.0, water_depth=0.6,
             element="HexS2", layers=2, support_model="lateral-faces", solver="auto")
PRESETS = {
    "coarse": dict(_BASE, grid=0.04),
    "medium": dict(_BASE, grid=0.02),
    "fine": dict(_BASE, grid=0.01),
}
"""The paper's grids 0.04 / 0.02 / 0.01 m (in-plane element size)."""


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    nx, nz = max(1, round(p["a"] / p["grid"])), max(1, round(p["b"] / p["grid"]))
    plate = ElasticBody(
        name="plate",
        mesh=BoxMesh((p["a"], p["h"], p["b"]), (nx, p["layers"], nz), (0.0, -p["h"], 0.0), "plate"),
        material=Material(p["rho"], p["E"], p["nu"]),
        element=p["element"],
        simply_supported=("xmin", "xmax", "zmin", "zmax"),
        support_model=p["support_model"],
        pressure=(("top", RHO_WATER * G * p["water_depth"]),),
        wetted=("wetted",),
        solver=p["solver"],
    )
    centre = PointProbe("center", "plate", (p["a"] / 2, -p["h"] / 2, p["b"] / 2))
    return Scene(bodies=(plate,), probes=(centre,), analysis="static")


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def load(p: dict) -> float:
    """Total load per area q = rho_w g H + rho_s g h, Pa."""
    return RHO_WATER * G * p["water_depth"] + p["rho"] * G * p["h"]


def metrics(result, p: dict) -> dict[str, Metric]:
    """Centre deflection against Kirchhoff (Eq 28) and against the Mindlin series."""
    w = float(result.probes["center_uy"][-1])
    q = load(p)
    D = flexural_rigidity(p["E"], p["nu"], p["h"])
    kirchhoff = -kirchhoff_center_deflection(q, p["a"], D)
    mindlin = -navier_center_deflection(q, p["a"], p["b"], p["h"], p["E"], p["nu"])
    solve = result.timings["plate"]["solve"] + result.timings["plate"]["setup"]
    return {
        "center_deflection": Metric(w, kirchhoff, "m"),
        "center_deflection_vs_mindlin": Metric(w, mindlin, "m"),
        "solve_time": Metric(solve, None, "s"),
        "dt_s_estimate": Metric(result.model.structures["plate"].stable_dt(), None, "s"),
    }


def plot(result, p: dict, path) -> None:
    """Deflection along the centre line z = b/2 (mid-plane) against the plate theories' centre values."""
    import numpy as np

    from mpsfsi.plots import compare

    s = result.model.structures["plate"]
    x = np.linspace(0.0, p["a"], 41)
    pts = np.stack([x, np.full_like(x, -p["h"] / 2), np.full_like(x, p["b"] / 2)])
    w = s.displacement_at(pts)[1]
    m = metrics(result, p)
    compare(path, "plate-static: simply supported plate under 0.6 m of water", [dict(
        xlabel="x (m)", ylabel="u_y (m)", curves=[("mpsfsi", x, w, "-")],
        hlines=[("Kirchhoff centre (Eq 28)", m["center_deflection"].reference),
                ("Mindlin centre", m["center_deflection_vs_mindlin"].reference)])])
