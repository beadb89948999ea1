"""Dam break against an elastic gate (paper 4.1, Table 4; the experiment of Antoci et al. 2007).

A water column 0.1 m long (x) and 0.14 m high (y) stands behind a rubber gate
(rho 1100 kg/m3, E 10 MPa, nu 0.3, 0.004 x 0.079 m, clamped at its top to a rigid
wall above it, free at its bottom end ``gap`` above the floor). Released at t = 0,
the water pushes the gate's free end downstream and flows out beneath it. The
gate is geometrically nonlinear (total Lagrangian St Venant-Kirchhoff): its free
end moves by about half its length and rises as it bends.

In 3D the gate and the water span the tank's width W = 0.1 m (z); in 2D
(``dim = 2``) the gate is a slab one element deep in plane strain (symmetry on
its z faces) and the fluid a vertical section. The thin gate is sealed by the
interface's three particle layers (3 l0 deep, standing out past the gate's dry
face when it is thinner), and the rigid wall above it is as deep.

Observables: the free end's displacement at probes A-E across the width
(z = W/10, 3W/10, ..., 9W/10; only C in 2D), columns ``A_ux ... E_uy`` (m; ux
downstream, uy upward); metrics ``tip_ux_peak``, ``tip_uy_peak`` (at C) and their
times; ``leaked``, the largest count of fluid particles found behind the gate
(:class:`~mpsfsi.scene.LeakProbe`), which must stay 0.
"""
from __future__ import annotations

import numpy as np

from mpsfsi.case import Metric, resolve_params
from mpsfsi.fluid.params import MPSParams
from mpsfsi.scene import (BoxMesh, Coupling, ElasticBody, Fluid, FluidBlock, LeakProbe, Material, PointProbe,
                          Scene, SectionProbe, Tank, Wall)

PROBES = "ABCDE"
LAYOUTS = ("full", "asym", "sym")
"""``layout``: the water column spans the width (``full``, 4.1), or half of it against
the side wall z = 0 (``asym``, case 1 of 4.2) or centred (``sym``, case 2)."""

_BASE = dict(dim=3, l0=0.005, dt=1e-4, t_end=0.4, k=1, mode="fluid-substeps", scheme="iqn-ils", transfer="shape",
             water_length=0.1, water_height=0.14, tank_length=0.4, tank_height=0.16, width=0.1,
             gate_length=0.079, thickness=0.004, gap=0.001, rho_gate=1100.0, E=10e6, nu=0.3,
             element="HexS2", nx=1, ny=16, nz=4, kinematics="nonlinear", beta2=1e-5,
             rho_water=1000.0, nu_water=1e-6, courant=0.2, re_lap=3.1, gradient="pmin", gamma=0.01,
             wall_source="none", clamp_load=False, cavitation=True, freeze=True, missing_neighbours="omitted",
             collision_distance=0.5,
             output_interval=0.002, frame_interval=0.02, layout="full", settle=0.0, settle_damping=0.01)
PRESETS = {
    "coarse-2d": dict(_BASE, dim=2),
    "coarse": dict(_BASE),
    "medium": dict(_BASE, l0=0.0025, nx=2, ny=41, nz=8),
    "paper": dict(_BASE, l0=0.00125, nx=3, ny=41, nz=16, dt=5e-5),
    "experiment": dict(_BASE, l0=0.0025, nx=2, ny=41, nz=8, thickness=0.005, dt=5e-5),
}
"""``coarse-2d``: the 2D scene at l0 = 5 mm, gate 1 x 16 HexS2 (what ``mpsfsi run``
runs: a few minutes on 2 cores); ``coarse``: the same in 3D, gate 1 x 16 x 4;
``medium``: l0 = 2.5 mm, 2 x 41 x 8; ``paper``: Table 4, l0 = 1.25 mm, 3 x 41 x 16
(732,240 fluid particles in 3D: an overnight run) at dt = 5e-5 s (the paper's 1e-4 s
exceeds the CFL limit of Eq 20 at C = 0.2 once the jet under the gate passes 2.5 m/s:
at t = 0.067 s in 2D); ``experiment``: the medium preset with the experiment's 5 mm
gate at dt = 5e-5 s (at 1e-4 s its jet passes the CFL limit at t = 0.243 s in 2D).
``--set dim=2`` gives the 2D scene of any preset.

The numerical fluid parameters are those of the ``dambreak`` case (Laplacian radius
3.1 l0, p_j - p_min gradient), with which the free dam break is stable; the gap
under the gate (1 mm) is a parameter, not a value from the paper. The water cannot
hold tension (``cavitation``: where it separates from the free end, the gate feels no
suction and the water no pull; with the clamped pressure instead, the suction grew as
1 / dt), the wall rows of the PPE have no source (``wall_source = 'none'``), and the
PPE's discrete decisions are frozen over a step's coupling iterations (``freeze``).
``missing_neighbours`` and ``collision_distance`` are ``MPSParams`` fields; the dam break's
('air', 0.85 l0) made the 2D coarse gate 1.7x faster and the medium 2D one 2x, with fewer
stalled steps, but the 3D gate lost a splash over its side wall at t = 0.36 s (0.397 s with
the air alone; docs/coupling.md), so the gates keep 'omitted' and 0.5 l0.

``beta2 = 1e-5`` s is stiffness-proportional Rayleigh damping, damping ratio
beta2 omega / 2: 3.3e-4 for the gate's first bending mode (omega_1 = 1.875^2
sqrt(E' I / (rho A L^4)) = 65 rad/s in plane strain) and about 0.5 for the
element-scale modes near 1e5 rad/s. The MPS pressure is noisy at the particle scale;
undamped (``beta2 = 0``), Newmark's average acceleration keeps every mode that noise
excites, and the strongly coupled iteration stopped converging near t = 0.1 s in the
2D coarse run. With ``beta2 = 3e-6`` the peaks move by 1.3 % (u_x) and 4.8 % (u_y)."""


def gate_body(p: dict) -> ElasticBody:
    """The elastic gate of parameters ``p``: clamped top, free bottom end, wetted upstream face."""
    dim = p["dim"]
    mesh = BoxMesh((p["thickness"], p["gate_length"], p["width"]), (p["nx"], p["ny"], p["nz"] if dim == 3 else 1),
                   (p["water_length"], p["gap"], 0.0), "gate")
    return ElasticBody("gate", mesh, Material(p["rho_gate"], p["E"], p["nu"]), element=p["element"],
                       clamped=("clamped",), symmetry=("zmin", "zmax") if dim == 2 else (), wetted=("wetted",),
                       kinematics=p["kinematics"], rayleigh=(0.0, p["beta2"]))


def probe_points(p: dict) -> dict[str, tuple[float, float, float]]:
    """Free-end probes (mid-thickness, bottom end) across the width; C alone in 2D."""
    x, y = p["water_length"] + 0.5 * p["thickness"], p["gap"]
    names = PROBES if p["dim"] == 3 else "C"
    return {n: (x, y, p["width"] * (2 * PROBES.index(n) + 1) / 10) for n in names}


def column(p: dict) -> tuple[tuple[float, float], list[tuple[float, float]]]:
    """The water column's span in z and those of the side walls (3 l0 thick, m) that
    confine it up to the gate, for ``p['layout']``."""
    W, d = p["width"], 3 * p["l0"]
    if p["layout"] == "full":
        return (0.0, W), []
    if p["layout"] == "asym":
        return (0.0, W / 2), [(W / 2, W / 2 + d)]
    return (W / 4, 3 * W / 4), [(W / 4 - d, W / 4), (3 * W / 4, 3 * W / 4 + d)]


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    dim, l0 = p["dim"], p["l0"]
    if dim not in (2, 3):
        raise ValueError(f"dim = {dim!r}: must be 2 or 3")
    if p["layout"] not in LAYOUTS:
        raise ValueError(f"layout = {p['layout']!r}: must be one of {', '.join(LAYOUTS)}")
    if p["layout"] != "full" and dim != 3:
        raise ValueError(f"layout = {p['layout']!r}: a column narrower than the gate is 3D; use dim = 3")
    W = p["width"]
    lo = (0.0, 0.0, 0.0)[:dim]
    params = MPSParams(l0=l0, dim=dim, rho=p["rho_water"], nu=p["nu_water"], courant=p["courant"],
                       dt_max=p["dt"], re_lap=p["re_lap"], gradient=p["gradient"], gamma=p["gamma"],
                       wall_source=p["wall_source"], cavitation=p["cavitation"],
                       missing_neighbours=p["missing_neighbours"], collision_distance=p["collision_distance"])
    tank = Tank(lo, (p["tank_length"], p["tank_height"], W)[:dim])
    x0 = p["water_length"]
    top = p["gap"] + p["gate_length"]
    wall = Wall((x0, top, 0.0)[:dim], (x0 + max(p["thickness"], 3 * l0), p["tank_height"], W)[:dim])
    (z0, z1), sides = column(p)
    water = FluidBlock((0.0, 0.0, z0)[:dim], (x0, p["water_height"], z1)[:dim])
    sides = tuple(Wall((0.0, 0.0, a), (x0, p["tank_height"], b)) for a, b in sides)
    fluid = Fluid(params, (water,), tank, walls=(wall,) + sides,
                  settle=p["settle"], settle_damping=p["settle_damping"])
    points = probe_points(p)
    probes = tuple(PointProbe(n, "gate", pt) for n, pt in points.items()) + (LeakProbe("leak", "gate"),)
    if dim == 3:  # the cross-sections through the probes (Fig 28)
        probes += tuple(SectionProbe(f"section_{n}", "gate", pt[2]) for n, pt in points.items())
    return Scene(bodies=(gate_body(p),), fluid=fluid, probes=probes,
                 coupling=Coupling(k=p["k"], mode=p["mode"], transfer=p["transfer"], scheme=p["scheme"],
                                   clamp_load=p["clamp_load"], freeze=p["freeze"]),
                 dt=p["dt"], t_end=p["t_end"], output_interval=p["output_interval"],
                 frame_interval=p["frame_interval"])


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def peak(t: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """Largest value of ``x`` and its time."""
    i = int(np.argmax(x))
    return float(x[i]), float(t[i])


def metrics(result, p: dict) -> dict[str, Metric]:
    """Peak free-end displacements at C and their times, leakage, sizes."""
    t, pr = result.t, result.probes
    ux, t_ux = peak(t, pr["C_ux"])
    uy, t_uy = peak(t, pr["C_uy"])
    out = {
        "tip_ux_peak": Metric(ux, None, "m"),
        "tip_ux_peak_time": Metric(t_ux, None, "s"),
        "tip_uy_peak": Metric(uy, None, "m"),
        "tip_uy_peak_time": Metric(t_uy, None, "s"),
        "leaked": Metric(int(np.max(pr["leak_n"])), None, "1"),
        "steps": Metric(result.steps, None, "1"),
    }
    if p["dim"] == 3:
        out["tip_ux_ratio_E_A"] = Metric(float(np.max(pr["E_ux"]) / np.max(pr["A_ux"])), None, "1")
        for n in PROBES:
            out[f"section_{n}_u_max"] = Metric(float(np.max(pr[f"section_{n}_u"])), None, "m")
            out[f"section_{n}_von_mises_max"] = Metric(float(np.max(pr[f"section_{n}_von_mises"])), None, "Pa")
    return out


def plot(result, p: dict, path) -> None:
    """Horizontal and vertical displacement of the free end at the probes; the gate's energies."""
    from mpsfsi.plots import compare

    names = [n for n in PROBES if f"{n}_ux" in result.probes]
    e = result.energies
    compare(path, f"dambreak-gate ({p['dim']}D, l0 = {p['l0'] * 1e3:g} mm)", [
        dict(xlabel="t (s)", ylabel="u_x free end (m)",
             curves=[(n, result.t, result.probes[f"{n}_ux"], "-") for n in names]),
        dict(xlabel="t (s)", ylabel="u_y free end (m)",
             curves=[(n, result.t, result.probes[f"{n}_uy"], "-") for n in names]),
        dict(xlabel="t (s)", ylabel="gate energy (J)",
             curves=[(k, result.t, e[f"gate_{k}"], "-") for k in ("kinetic", "strain", "gravity", "total")])])
