"""Convergence ladders: run a case over a parameter, measure the observed order and
extrapolate (Richardson) a metric; time and error side by side."""
from __future__ import annotations

import numpy as np

from mpsfsi.case import run_case


def observed_order(h, f) -> float:
    """Observed order p of f(h) = f0 + C h^p from the three finest values.

    Parameters
    ----------
    h : sequence of float
        Resolutions (e.g. element size), any order; need not halve exactly.
    f : sequence of float
        The metric at each resolution.
    """
    h, f = np.asarray(h, float), np.asarray(f, float)
    i = np.argsort(h)[:3]
    h1, h2, h3 = h[i]
    f1, f2, f3 = f[i]
    if (f2 - f1) * (f3 - f2) <= 0:
        return float("nan")  # not monotone: no asymptotic order
    # solve (f3 - f2) / (f2 - f1) = (h3^p - h2^p) / (h2^p - h1^p) for p by bisection
    ratio = (f3 - f2) / (f2 - f1)
    g = lambda p: (h3**p - h2**p) / (h2**p - h1**p) - ratio  # noqa: E731
    lo, hi = 1e-3, 20.0
    if g(lo) * g(hi) > 0:
        return float("nan")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(lo) * g(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def richardson(h, f, order: float) -> float:
    """Richardson extrapolation f0 = f1 + (f1 - f2) / ((h2/h1)^p - 1) from the two finest values."""
    h, f = np.asarray(h, float), np.asarray(f, float)
    i = np.argsort(h)[:2]
    (h1, h2), (f1, f2) = h[i], f[i]
    return float(f1 + (f1 - f2) / ((h2 / h1) ** order - 1.0))


def convergence(case: str, param: str, values, metric: str, preset: str | None = None,
                **fixed) -> dict:
    """Run ``case`` for each value of ``param`` and study ``metric``.

    Parameters
    ----------
    case, preset : str
    param : str
        The resolution parameter (e.g. ``'grid'``), smaller is finer.
    values : sequence
    metric : str
        A metric name of the case's summary.
    **fixed
        Other parameter overrides, the same for every run.

    Returns
    -------
    dict
        ``rows`` (one per run: param value, metric value, reference, rel_error,
        wall_time, dofs), ``order`` (observed), ``extrapolated`` (Richardson) and its
        relative error against the reference. Each row keeps all the run's
        ``metrics`` too.
    """
    rows = []
    for v in values:
        _, _, result, metrics = run_case(case, preset, {**fixed, param: v}, progress=False)
        m = metrics[metric]
        rows.append({param: v, metric: m.value, "reference": m.reference, "rel_error": m.rel_error,
                     "wall_time": result.wall_time, "dofs": result.sizes.get("dofs"), "metrics": metrics})
    h = [r[param] for r in rows]
    f = [r[metric] for r in rows]
    order = observed_order(h, f) if len(rows) >= 3 else float("nan")
    extrapolated = richardson(h, f, order) if np.isfinite(order) else float("nan")
    ref = rows[0]["reference"]
    return {"rows": rows, "order": order, "extrapolated": extrapolated,
            "extrapolated_rel_error": (extrapolated - ref) / ref if ref else None}


def format_table(study: dict, param: str, metric: str) -> str:
    """The study as a plain-text table."""
    lines = [f"{param:>10s} {'DOFs':>8s} {metric:>14s} {'rel_error %':>12s} {'wall s':>8s}"]
    for r in study["rows"]:
        err = f"{100 * r['rel_error']:+12.3f}" if r["rel_error"] is not None else f"{'-':>12s}"
        lines.append(f"{r[param]:10.4g} {r['dofs'] or 0:8d} {r[metric]:14.6g} {err} {r['wall_time']:8.2f}")
    lines.append(f"observed order {study['order']:.2f}, Richardson {study['extrapolated']:.6g}")
    return "\n".join(lines)
