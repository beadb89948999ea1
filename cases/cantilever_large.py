"""Cantilever under a tip load at large deflection (structure only): the elastica.

A slender beam (L = 1 m, square section h = b = 0.05 m, E = 100 MPa, nu = 0.3),
clamped at x = 0, carries a vertical dead load P on its free end, with
P L^2 / (E I) = ``load`` (I = b h^3 / 12). Observables at the tip against the
classical elastica (Bisshopp & Drucker 1945): vertical deflection, horizontal
shortening (both / L) and rotation of the end section. The linear model
(``--set kinematics=linear``) is compared with Euler-Bernoulli instead: deflection
P L^3 / (3 E I), no shortening, end slope P L^2 / (2 E I) (the rotation is measured
as the angle of the deformed end section, so its reference is the arctangent).
"""
from __future__ import annotations

import numpy as np

from mpsfsi.case import Metric, resolve_params
from mpsfsi.scene import BoxMesh, ElasticBody, Material, PointProbe, Scene

ELASTICA = {1.0: (0.3017, 0.0564, 0.4614), 5.0: (0.7138, 0.3876, 1.2154)}
"""P L^2 / (E I) -> (tip vertical deflection / L, shortening / L, rotation in rad)."""

_BASE = dict(L=1.0, h=0.05, E=100e6, nu=0.3, load=1.0, element="Hex2", cells=20, layers=1,
             kinematics="nonlinear", load_steps=10)
PRESETS = {
    "coarse": dict(_BASE),
    "large": dict(_BASE, load=5.0, load_steps=25),
    "fine": dict(_BASE, cells=40, layers=2),
}
"""``coarse``: P L^2/EI = 1 on 20 Hex2 elements; ``large``: P L^2/EI = 5."""


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    L, h = p["L"], p["h"]
    inertia = h**4 / 12
    P = p["load"] * p["E"] * inertia / L**2
    beam = ElasticBody(
        name="beam", mesh=BoxMesh((L, h, h), (p["cells"], p["layers"], p["layers"]), (0.0, -h / 2, 0.0)),
        material=Material(1000.0, p["E"], p["nu"]), element=p["element"], clamped=("xmin",),
        traction=(("xmax", (0.0, -P / h**2, 0.0)),), gravity=False, kinematics=p["kinematics"],
        load_steps=p["load_steps"])
    probes = tuple(PointProbe(n, "beam", (L, y, h / 2)) for n, y in (("tip", 0.0), ("top", h / 2), ("bottom", -h / 2)))
    return Scene(bodies=(beam,), probes=probes, analysis="static")


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def metrics(result, p: dict) -> dict[str, Metric]:
    """Tip deflection and shortening (/ L) and rotation against the elastica."""
    pr = {k: float(v[-1]) for k, v in result.probes.items()}
    L, h = p["L"], p["h"]
    ref = ELASTICA.get(float(p["load"]))
    if p["kinematics"] == "linear":  # Euler-Bernoulli: w = P L^3 / 3EI, slope P L^2 / 2EI
        ref = (p["load"] / 3.0, 0.0, float(np.arctan(p["load"] / 2.0)))
    dx = pr["top_ux"] - pr["bottom_ux"]
    dy = h + pr["top_uy"] - pr["bottom_uy"]
    rotation = float(np.arctan2(dx, dy))
    pick = (lambda i: ref[i]) if ref is not None else (lambda i: None)
    return {
        "tip_deflection": Metric(-pr["tip_uy"] / L, pick(0), "1"),
        "tip_shortening": Metric(-pr["tip_ux"] / L, pick(1) or None, "1"),
        "tip_rotation": Metric(rotation, pick(2), "rad"),
    }


def plot(result, p: dict, path) -> None:
    """Deformed centre line of the beam, with the elastica's tip position."""
    from mpsfsi.plots import compare

    s = result.model.structures["beam"]
    x = np.linspace(0.0, p["L"], 41)
    pts = np.stack([x, np.zeros_like(x), np.full_like(x, p["h"] / 2)])
    u = s.displacement_at(pts)
    ref = ELASTICA.get(float(p["load"]))
    curves = [("mpsfsi", (x + u[0]) / p["L"], u[1] / p["L"], "-")]
    if ref is not None and p["kinematics"] == "nonlinear":
        curves.append(("elastica tip", [1 - ref[1]], [-ref[0]], "ko"))
    compare(path, f"cantilever-large: P L^2 / EI = {p['load']:g}", [dict(xlabel="x / L", ylabel="y / L", curves=curves)])
