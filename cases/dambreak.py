"""Dam break of Koshizuka & Oka (1996): a water column L wide and 2L high collapses in a 4L tank.

L = 0.146 m. Observable: the surge front x/L along the floor against the
experiment (``cases/data``, time t sqrt(2 g / L)); ``front_rms`` is the RMS
difference of x/L (dimensionless, absolute) over the experiment's times the run
covers, with no time shift and no tuning. The same against Martin & Moyce's
n^2 = 2 column (same aspect ratio) is ``front_rms_martin_moyce``. ``front_speed`` (and
``front_speed_martin_moyce``) is the front's later speed, d(x/L) / d(t sqrt(2 g / L)) over
:data:`SPEED_WINDOW`, against that of each experiment: the two experiments' columns of the
same aspect ratio advance at different speeds there. ``height_rms_martin_moyce`` is the
RMS difference of the residual column's height h / (2L) at the back wall (``HeightProbe``
on the line x = 0, in 3D at z = W/2) against Martin & Moyce's Table 6 (time t sqrt(g / L)):
the collapse behind the front, which no other experiment of the folder measures.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mpsfsi.case import Metric, resolve_params
from mpsfsi.fluid.params import MPSParams
from mpsfsi.scene import FluidBlock, FrontProbe, Fluid, HeightProbe, Scene, Tank

DATA = Path(__file__).parent / "data"
G = 9.81

FLUID = dict(courant=0.2, dt_max=1e-3, ppe_solver="amg", ppe_tol=1e-8, re_lap=3.1, gradient="pmin",
             wall_pressure="ppe", shifting=1e-3, wall_friction="viscous", missing_neighbours="air",
             collision_distance=0.85)
"""The ``MPSParams`` fields of every preset (see :data:`PRESETS`); ``benchmarks/dambreak_2d.py``
times the same fluid."""
_BASE = dict(dim=2, L=0.146, l0=0.146 / 20, width=0.146 / 2, t_end=0.3, headroom=3 * 0.146, **FLUID)
PRESETS = {
    "coarse": dict(_BASE),
    "medium": dict(_BASE, l0=0.146 / 40),
    "fine": dict(_BASE, l0=0.146 / 80),
    "coarse-3d": dict(_BASE, dim=3, l0=0.146 / 15),
    "medium-3d": dict(_BASE, dim=3, l0=0.146 / 30),
}
"""2D at L/20, L/40, L/80; ``coarse-3d``: 3D at L/15 (9.7 mm), 7 l0 = 0.068 m wide (L/2 rounded
to the lattice); ``medium-3d``: 3D at L/30 (4.9 mm), 15 l0 = L/2 wide, 27,000 fluid particles
(111,078 with the tank's), about 4 minutes on 2 threads.

The presets use the Laplacian radius 3.1 l0 and the p_j - p_min gradient: with the
paper's 4.01 l0 and Eq 4 as printed, the 2D column blows up near the free surface at
t = 0.096 s at L/40 (pressure growing 6.5x per step); this pair reached 0.4 s at
L/20 and L/40. ``wall_friction`` is ``MPSParams.wall_friction`` ('log-law': the shear
of a smooth floor from the law of the wall).

Particle shifting (``MPSParams.shifting`` 1e-3, as in the hydrostatic cases) keeps the
particles from bunching: without it, single particles pressed against a neighbour at
about half a spacing were thrown out at 7-16 m/s (the flow runs at 2.5-5 m/s) in some
round-off variants of the column (the fine preset: 16.5 m/s at t = 0.155 s), and such a
kick shortens every later CFL step. Over five variants each on commit 80c4366
(``python benchmarks/dambreak_2d.py --accuracy 20 40 --seeds 5 [--set shifting=0]``) the
front RMS was the same with it (L/20 0.296 +- 0.001 against 0.298 +- 0.003, L/40 0.335
+- 0.003 against 0.339 +- 0.006) and the fastest particle up to the last experimental
time at most 4.54 m/s against 7.00 m/s at L/40. Kicks are rarer with it, not gone: after
the AMG change of 61c9e59 one of five L/40 variants reached 9.41 m/s.

The neighbours that a fluid particle lacks near the free surface count as air at p = 0
in the Laplacian of the PPE (``MPSParams.missing_neighbours = 'air'``, as in the
hydrostatic tank). Over five round-off variants each (``--accuracy 20 40 --seeds 5
[--set missing_neighbours=omitted]``, on d72dfb3) the front RMS is 0.264 +- 0.000 at L/20
and 0.314 +- 0.002 at L/40 with it, against 0.296 +- 0.001 and 0.335 +- 0.001 without,
and the fastest particle at most 2.61 / 4.61 m/s against 3.93 / 9.41 m/s; at L/80, three
variants: 0.349 +- 0.007 (fastest at most 5.31 m/s).

Two fluid particles collide from 0.85 l0 apart (``MPSParams.collision_distance``, whose
default is 0.5 l0): below 1, so that water on the lattice is not touched, and
fewer single particles pressed together are kicked as the front meets the far wall. Over
the round-off variants (``--accuracy 20 40 --seeds 5``, ``--accuracy 80 --seeds
3``, ``--set collision_distance=0.5`` for the former) the fastest particle reaches at most
2.47 / 4.35 / 4.39 m/s at L/20 / L/40 / L/80 against 2.61 / 4.59 / 6.50 m/s, the front RMS
is 0.256 / 0.310 / 0.329 +- 0.000 against 0.264 / 0.314 / 0.350 (+- 0.000 / 0.002 / 0.004)
and the column height RMS 0.027 / 0.020 / 0.016 against 0.031 / 0.024 / 0.022, in 439 / 891-893
/ 1,794-1,806 steps against 446 / 911-918 / 1,887-1,909. The presets, whose steps end at
0.3 s, still reach 5.22 m/s at L/80 (at 0.265 s; 5.29 m/s at 0.270 s with 0.5 l0).

They run to t = 0.3 s, past the experiment's last time (t sqrt(2 g / L) = 3.096, 0.267 s,
as the front reaches the far wall). After it the water runs up that wall, where there is
no data. To 0.4 s (``--set t_end=0.4``) the water's run-up throws single particles high
above the tank: the fine column, with the default ``headroom`` (``Fluid.headroom``, the
tank's height), lost a particle over the tank at 0.396 s in one round-off variant before
the particle shifting; with it it reached 0.4 s on commit 80c4366 (3,340 steps, peak speed
5.14 m/s, front RMS 0.366: the steps, split to end at t_end, differ from the 0.3 s run's),
and with the air on eaccbc8 (3,398 steps, 87 s, peak speed 5.26 m/s, front RMS 0.355);
``--set headroom=1.0`` gives it more room."""


def scene(p: dict) -> Scene:
    """The scene for resolved parameters ``p``."""
    dim, L, l0 = p["dim"], p["L"], p["l0"]
    params = MPSParams(l0=l0, dim=dim, **{name: p[name] for name in FLUID})   # checks l0 first
    width = round(p["width"] / l0) * l0
    lo = (0.0, 0.0, 0.0)[:dim]
    tank = Tank(lo, (4 * L, 3 * L, width)[:dim])
    fluid = Fluid(params, (FluidBlock(lo, (L, 2 * L, width)[:dim]),), tank, headroom=p["headroom"])
    back_wall = (0.0, 0.5 * width)[:dim - 1]
    return Scene(fluid=fluid, probes=(FrontProbe("front"), HeightProbe("column", back_wall)), dt=p["dt_max"],
                 t_end=p["t_end"],
                 output_interval=0.005, frame_interval=0.02)


def build_scene(preset: str = "coarse", **overrides) -> Scene:
    """The scene of ``preset`` with parameters replaced by ``overrides``."""
    return scene(resolve_params(PRESETS, preset, overrides)[1])


def reference(csv: str) -> np.ndarray:
    """A reference file of ``cases/data`` as (dimensionless time, value) rows, shape (n, 2)."""
    return np.loadtxt(DATA / csv, delimiter=",", skiprows=1)


def reference_rms(t_star: np.ndarray, y: np.ndarray, csv: str) -> float:
    """RMS difference of a run's y (interpolated in time) from a reference file's values at its
    times t_star > 0 within the run (dimensionless times of the file's kind; no time shift);
    NaN for a run that ends before the file's first such time."""
    ref = reference(csv)
    inside = (ref[:, 0] > 0) & (ref[:, 0] <= t_star[-1])
    if not inside.any():
        return float("nan")
    ours = np.interp(ref[inside, 0], t_star, y)
    return float(np.sqrt(np.mean((ours - ref[inside, 1]) ** 2)))


def front_rms(t: np.ndarray, x: np.ndarray, L: float, csv: str) -> float:
    """RMS of x/L (x, m) against a reference file of the front over its times t sqrt(2 g / L)
    within the run (t, s)."""
    return reference_rms(t * np.sqrt(2 * G / L), x / L, csv)


HEIGHT = "martinmoyce1952_n2eq2_height_table6_ocellaris.csv"
"""Martin & Moyce's residual column height h / (2L) at the back wall against t sqrt(g / L)."""


def height_rms(t: np.ndarray, h: np.ndarray, L: float) -> float:
    """RMS of the residual column's height h / (2L) (h, m) against :data:`HEIGHT` over its times
    t sqrt(g / L) within the run (t, s)."""
    return reference_rms(t * np.sqrt(G / L), h / (2 * L), HEIGHT)


SPEED_WINDOW = (1.5, 2.8)
"""Times t sqrt(2 g / L) over which :func:`front_speed` fits the front's advance: past the
collapse's first acceleration, before the simulated fronts reach the far wall (x = 4L at
about 3.0). It holds four of the Koshizuka & Oka experiment's points (1.537-2.719); with its
last one (3.096, x = 3.62 L) as well, over (1.5, 3.096), that experiment's slope is 1.08."""


def front_speed(t_star: np.ndarray, x_star: np.ndarray, window=SPEED_WINDOW) -> float:
    """Least-squares slope of x/L against t sqrt(2 g / L) over the samples within ``window``.

    A measure of the front without its time origin (the release of the column: a gate
    lifted, a membrane burst), which shifts a front in time but leaves its later speed;
    2 for Ritter's inviscid front 2 sqrt(g 2L) on a dry bed. NaN unless the samples span
    the window (a run that ends before its end) and two of them lie in it.

    Parameters
    ----------
    t_star : ndarray, shape (n,)
        t sqrt(2 g / L).
    x_star : ndarray, shape (n,)
        Front position x/L.
    window : tuple of float
        (first, last) t sqrt(2 g / L).

    Returns
    -------
    float
        d(x/L) / d(t sqrt(2 g / L)).
    """
    inside = (t_star >= window[0]) & (t_star <= window[1]) & np.isfinite(x_star)
    if len(t_star) == 0 or t_star.min() > window[0] or t_star.max() < window[1] or np.count_nonzero(inside) < 2:
        return float("nan")
    return float(np.polyfit(t_star[inside], x_star[inside], 1)[0])


def reference_speed(csv: str) -> float:
    """:func:`front_speed` of a reference file's points."""
    ref = reference(csv)
    return front_speed(ref[:, 0], ref[:, 1])


def metrics(result, p: dict) -> dict[str, Metric]:
    """Front RMS and speed against the experiments; the residual column's height against Martin &
    Moyce's; the fastest fluid particle's speed over the
    samples; sizes."""
    t, x = result.t, result.probes["front_x"]
    state = result.model.fluid.particles
    from mpsfsi.fluid import FLUID

    speed = front_speed(t * np.sqrt(2 * G / p["L"]), x / p["L"])
    return {
        "front_speed": Metric(speed, reference_speed("koshizuka_oka1996_exp_front_pysph.csv"), "1"),
        "front_speed_martin_moyce": Metric(speed, reference_speed("martinmoyce1952_n2eq2_front_table2_ocellaris.csv"),
                                           "1"),
        "front_rms": Metric(front_rms(t, x, p["L"], "koshizuka_oka1996_exp_front_pysph.csv"), None, "1"),
        "front_rms_martin_moyce": Metric(front_rms(t, x, p["L"], "martinmoyce1952_n2eq2_front_table2_ocellaris.csv"),
                                         None, "1"),
        "front_rms_original_mps": Metric(front_rms(t, x, p["L"], "koshizuka_oka1996_mps_front_pysph.csv"), None, "1"),
        "height_rms_martin_moyce": Metric(height_rms(t, result.probes["column_h"], p["L"]), None, "1"),
        "peak_speed": Metric(float(np.max(result.probes["fluid_max_speed"])), None, "m/s"),
        "n_particles": Metric(int(np.count_nonzero(state.kind == FLUID)), None, "1"),
        "steps": Metric(result.steps, None, "1"),
    }


def plot(result, p: dict, path) -> None:
    """Surge front x/L and residual column height h / (2L) against the experiments (no time shift)."""
    from mpsfsi.plots import compare

    L = p["L"]
    ko = reference("koshizuka_oka1996_exp_front_pysph.csv")
    mm = reference("martinmoyce1952_n2eq2_front_table2_ocellaris.csv")
    mm_h = reference(HEIGHT)
    compare(path, f"dambreak ({p['dim']}D, l0 = L/{L / p['l0']:.0f})", [
        dict(xlabel="t sqrt(2 g / L)", ylabel="x / L",
             curves=[("mpsfsi", result.t * np.sqrt(2 * G / L), result.probes["front_x"] / L, "-"),
                     ("Koshizuka & Oka exp.", ko[:, 0], ko[:, 1], "ko"),
                     ("Martin & Moyce n^2 = 2", mm[:, 0], mm[:, 1], "s")]),
        dict(xlabel="t sqrt(g / L)", ylabel="h / (2 L) at the back wall",
             curves=[("mpsfsi", result.t * np.sqrt(G / L), result.probes["column_h"] / (2 * L), "-"),
                     ("Martin & Moyce n^2 = 2", mm_h[:, 0], mm_h[:, 1], "s")])])
