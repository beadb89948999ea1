"""Convergence ladders: run a case over a parameter, measure the observed order and
extrapolate (Richardson) a metric; time and error side by side."""
from __future__ import annotations

import numpy as np

from mpsfsi.case import load_case, resolve_params, run_case


def observed_order(h, f) -> float:
    """Observed order p of f(h) = f0 + C h^p from the three finest values.

    Parameters
    ----------
    h : sequence of float
        Resolutions (e.g. element size), any order; need not halve exactly.
    f : sequence of float
        The metric at each resolution.

    Returns
    -------
    float
        The observed order p, or NaN where a value is not finite (a failed run), the three
        values are not monotone or no order in [0.001, 20] fits.
    """
    h, f = np.asarray(h, float), np.asarray(f, float)
    if not (np.all(np.isfinite(h)) and np.all(np.isfinite(f))):
        return float("nan")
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
    """Richardson extrapolation f0 = f1 + (f1 - f2) / ((h2/h1)^p - 1) from the two finest values.

    Parameters
    ----------
    h : sequence of float
        Resolutions, any order.
    f : sequence of float
        The metric at each resolution.
    order : float
        The order p of convergence (e.g. from :func:`observed_order`).

    Returns
    -------
    float
        The extrapolated value f0.
    """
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
    """The study as a plain-text table.

    Parameters
    ----------
    study : dict
        As returned by :func:`convergence`.
    param : str
        The resolution parameter of the study.
    metric : str
        The metric studied.

    Returns
    -------
    str
        One line per run (param value, DOFs, metric, rel_error in %, wall time in s)
        and a last line with the observed order and the Richardson value.
    """
    lines = [f"{param:>10s} {'DOFs':>8s} {metric:>14s} {'rel_error %':>12s} {'wall s':>8s}"]
    for r in study["rows"]:
        err = f"{100 * r['rel_error']:+12.3f}" if r["rel_error"] is not None else f"{'-':>12s}"
        lines.append(f"{r[param]:10.4g} {r['dofs'] or 0:8d} {r[metric]:14.6g} {err} {r['wall_time']:8.2f}")
    lines.append(f"observed order {study['order']:.2f}, Richardson {study['extrapolated']:.6g}")
    return "\n".join(lines)


# --- parameter studies over any scene parameters -------------------------------

def ladder(varies: dict) -> list[dict]:
    """Every combination of the varied parameters (cartesian product), in order.

    Parameters
    ----------
    varies : dict of str to list
        Parameter name -> values.

    Returns
    -------
    list of dict
        One dict of parameter name -> value per combination, the last parameter
        varying fastest.
    """
    import itertools

    keys = list(varies)
    return [dict(zip(keys, values)) for values in itertools.product(*(varies[k] for k in keys))]


def _init_worker(threads: int) -> None:
    import os

    os.environ["NUMBA_NUM_THREADS"] = str(threads)  # before Numba is imported in this process


_WARMED: set = set()
"""The cases that :func:`_warm_up` ran in this process."""


def _warm_up(case: str, preset: str | None, overrides: dict) -> None:
    """Run ``case`` at this point for three of its steps, untimed, once per process.

    The first run in a process loads (or compiles) the Numba kernels, about a second on
    the 2-core machine: without this, the first point of a study looked slower than the
    same point run later (the 2D dam break at L/10 over 0.05 s: 1.02 s first, 0.08 s after
    another run), and the ranking of time against error was wrong. A point whose
    parameters fail is left to its own run to report."""
    if case in _WARMED:
        return
    _WARMED.add(case)
    module = load_case(case)
    try:
        _, params = resolve_params(module.PRESETS, preset, overrides)
        if "t_end" in params:
            run_case(case, preset, {**overrides, "t_end": 3 * module.scene(params).dt}, progress=False)
    except (RuntimeError, ValueError):
        pass


def run_one(case: str, preset: str | None, overrides: dict) -> dict:
    """Run one study point; returns its row: parameters, wall time, peak memory, sizes, metrics.

    Parameters
    ----------
    case : str
        The case name.
    preset : str or None
        The preset name; None for the case's first.
    overrides : dict
        Parameter overrides of this point.

    Returns
    -------
    dict
        ``overrides``, ``status`` ('ok', or 'failed: ' and the error of a run that
        diverged, whose other entries are then only ``wall_time``), ``wall_time`` (s),
        ``peak_memory_mb`` (MB: the process's peak resident memory so far, so in a serial
        study at least that of the largest run before), ``size_*`` (the model sizes) and, per metric, its
        value and ``NAME_rel_error``.
    """
    import resource
    import time

    _warm_up(case, preset, overrides)
    start = time.perf_counter()
    try:
        _, params, result, metrics = run_case(case, preset, overrides, progress=False)
    except (RuntimeError, ValueError) as err:   # DivergenceError, a particle leaving the domain
        return {**overrides, "status": f"failed: {err}", "wall_time": time.perf_counter() - start}
    row = dict(overrides, status="ok")
    row.update(wall_time=result.wall_time,
               peak_memory_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    row.update({f"size_{k}": v for k, v in result.sizes.items()})
    for name, m in metrics.items():
        row[name] = m.value
        row[f"{name}_rel_error"] = m.rel_error
    return row


def run_study(case: str, varies: dict, preset: str | None = None, fixed: dict | None = None,
              workers: int = 1, scheduler: str | None = None) -> list[dict]:
    """Run ``case`` over the ladder of ``varies`` (independent runs, in parallel).

    Parameters
    ----------
    case, preset : str
    varies : dict of str to list
        Parameter name -> values; every combination is run.
    fixed : dict, optional
        Overrides common to every run.
    workers : int
        Parallel processes on this machine (each gets cores / workers Numba threads).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); the runs are
        submitted there instead (needs ``dask[distributed]`` installed).

    Returns
    -------
    list of dict
        One row per run, in ladder order (see :func:`run_one`).

    Raises
    ------
    ValueError
        With ``scheduler`` but Dask not installed.
    """
    points = [{**(fixed or {}), **p} for p in ladder(varies)]
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError(f"--scheduler {scheduler!r}: Dask is not installed; "
                             "pip install 'dask[distributed]'") from None
        with Client(scheduler) as client:
            futures = [client.submit(run_one, case, preset, p, pure=False) for p in points]
            return client.gather(futures)
    if workers <= 1:
        return [run_one(case, preset, p) for p in points]
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    threads = max(1, (os.cpu_count() or 1) // workers)
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                             initargs=(threads,)) as pool:
        return list(pool.map(run_one, [case] * len(points), [preset] * len(points), points))


def pareto(cost, error) -> np.ndarray:
    """Mask of the runs no other run beats in both cost and |error| (NaN errors excluded).

    Parameters
    ----------
    cost : sequence of float
        The cost of each run (e.g. wall time, s).
    error : sequence of float
        The error of each run; its absolute value is compared.

    Returns
    -------
    numpy.ndarray of bool
        True for the Pareto-optimal runs.
    """
    cost, error = np.asarray(cost, float), np.abs(np.asarray(error, float))
    keep = np.ones(len(cost), dtype=bool)
    for i in range(len(cost)):
        better = (cost <= cost[i]) & (error <= error[i]) & ((cost < cost[i]) | (error < error[i]))
        keep[i] = not better.any()
    return keep & np.isfinite(cost) & np.isfinite(error)


def fastest_within(cost, error, levels=(0.01, 0.05, 0.10)) -> dict:
    """The cheapest run whose |error| is within each level.

    Parameters
    ----------
    cost : sequence of float
        The cost of each run (e.g. wall time, s).
    error : sequence of float
        The error of each run (relative, or absolute for a metric that is an error).
    levels : sequence of float
        The error levels (0.01: 1 %).

    Returns
    -------
    dict
        Level -> index of the cheapest run with |error| <= level, or None if no run is.
    """
    cost, error = np.asarray(cost, float), np.abs(np.asarray(error, float))
    out = {}
    for level in levels:
        ok = np.flatnonzero(error <= level)
        out[level] = int(ok[np.argmin(cost[ok])]) if ok.size else None
    return out


def write_study(rows: list[dict], out, metric: str, resolution: str | None = None,
                reference: float | str | None = None, varied=()) -> dict:
    """Write a study's table, summary and plots into ``out``.

    ``study.csv`` (one row per run), ``study.json`` (the metric, the error column,
    the varied parameters and the returned dict), ``front.png`` (|error| of
    ``metric`` against wall time, Pareto-optimal runs marked) and, for a numeric
    ``resolution`` parameter, ``convergence.png`` with the observed order.

    Parameters
    ----------
    rows : list of dict
        From :func:`run_study`, in ladder order.
    out : path
        Output folder (created).
    metric : str
        The metric studied. Its error is the case's ``METRIC_rel_error`` unless
        ``reference`` is given.
    resolution : str, optional
        The varied parameter of the convergence plot. With other ``varied``
        parameters, the plot uses the runs at their last (finest) values.
    reference : float or 'finest', optional
        Value the error is measured against, written as ``METRIC_error_vs_reference``
        (relative); 'finest' is the metric of the last run of the ladder (list each
        parameter's values coarse to fine), for cases without an external reference.
    varied : sequence of str
        The varied parameters (the keys of ``run_study``'s ``varies``).

    Returns
    -------
    dict
        ``pareto`` (row indices), ``fastest_within`` (see :func:`fastest_within`),
        ``reference`` (the value used, if any) and, with
        ``resolution``, ``order`` and ``extrapolated``.

    Raises
    ------
    ValueError
        For a ``metric`` that no run reports (None included) or a ``reference`` that gives
        a non-finite or zero value; ``study.csv`` is written first.
    """
    import csv
    import difflib
    import json
    from pathlib import Path

    import matplotlib

    from mpsfsi.io.summary import json_ready

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    info = {}

    def write_csv(rows):
        keys = list(dict.fromkeys(k for r in rows for k in r))
        with (out / "study.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, keys)
            w.writeheader()
            w.writerows(rows)

    columns = list(dict.fromkeys(k for r in rows for k in r))
    if metric not in columns:
        write_csv(rows)
        reported = [k[:-len("_rel_error")] for k in columns if k.endswith("_rel_error")]
        near = difflib.get_close_matches(str(metric), reported, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"metric = {metric!r}: no run reports it{hint}; they report {', '.join(reported) or 'none'} "
                         f"(the runs are in {out / 'study.csv'})")
    if reference is not None:
        ref = float(rows[-1].get(metric, np.nan) if reference == "finest" else reference)
        if not (np.isfinite(ref) and ref != 0):
            write_csv(rows)
            raise ValueError(f"reference = {reference!r}: gives {ref}; the error needs a finite, non-zero value "
                             f"(the runs are in {out / 'study.csv'})")
        info["reference"] = ref
        rows = [{**r, f"{metric}_error_vs_reference": (r.get(metric, np.nan) - ref) / ref} for r in rows]
    write_csv(rows)
    err_key = (f"{metric}_error_vs_reference" if reference is not None
               else f"{metric}_rel_error" if rows and rows[0].get(f"{metric}_rel_error") is not None else metric)
    err = np.array([abs(r.get(err_key, np.nan)) for r in rows], float)
    cost = np.array([r["wall_time"] for r in rows], float)
    front = pareto(cost, err)
    info["pareto"] = [int(i) for i in np.nonzero(front)[0]]
    info["fastest_within"] = fastest_within(cost, err)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(cost, err, "o", color="0.6", label="runs")
    order = np.argsort(cost[front])
    ax.loglog(cost[front][order], err[front][order], "o-", color="C3", label="Pareto front")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel(f"|{err_key}|")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "front.png", dpi=120)
    plt.close(fig)
    ladder_rows = [i for i, r in enumerate(rows)
                   if all(r[k] == rows[-1][k] for k in varied if k != resolution)]
    if resolution is not None and len({rows[i][resolution] for i in ladder_rows}) >= 3:
        h = np.array([rows[i][resolution] for i in ladder_rows], float)
        f = np.array([rows[i].get(metric, np.nan) for i in ladder_rows], float)
        err = err[ladder_rows]
        info["order"] = observed_order(h, f)
        info["extrapolated"] = richardson(h, f, info["order"]) if np.isfinite(info["order"]) else float("nan")
        fig, ax = plt.subplots(figsize=(6, 4))
        shown = err > 0     # the reference run itself when reference = 'finest'
        ax.loglog(h[shown], err[shown], "o-")
        ax.set_xlabel(resolution)
        ax.set_ylabel(f"|{err_key}|")
        ax.set_title(f"observed order {info['order']:.2f}")
        fig.tight_layout()
        fig.savefig(out / "convergence.png", dpi=120)
        plt.close(fig)
    summary = {"metric": metric, "error": err_key, "varied": list(varied), "resolution": resolution, **info}
    (out / "study.json").write_text(json.dumps(json_ready(summary), indent=1, allow_nan=False) + "\n")
    return info
