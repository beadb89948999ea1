"""The files every run writes: ``summary.json`` and ``probes.csv``."""
from __future__ import annotations

import csv
import json
import platform
from importlib import metadata
from pathlib import Path

import numpy as np

LIBRARIES = ("mpsfsi", "numpy", "scipy", "numba", "scikit-fem", "pyamg", "meshio", "gmsh")


def versions() -> dict[str, str | None]:
    """Installed versions of the library and its numerical dependencies.

    Returns
    -------
    dict of str to str or None
        Version of Python and of each of :data:`LIBRARIES` (None when not installed).
    """
    out = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def json_ready(x):
    """``x`` in strict JSON's types.

    Parameters
    ----------
    x : dict, list, tuple, NumPy scalar, float or other JSON value
        Nested data (dict keys become strings).

    Returns
    -------
    object
        The same data with NumPy scalars as Python numbers and NaN and infinities as
        None (null), which ``json.dumps`` would write as NaN, not JSON.
    """
    if isinstance(x, dict):
        return {str(k): json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def write_summary(out: Path, case: str, preset: str, params: dict, result, metrics: dict) -> Path:
    """Write ``out/summary.json`` (case, preset, parameters, versions, wall time, sizes, metrics).

    Parameters
    ----------
    out : Path
        Folder of the run.
    case : str
        Name of the case.
    preset : str
        Name of the preset the case was run with.
    params : dict
        Parameters of the run.
    result : Result
        The run's :class:`~mpsfsi.runner.Result` (for its wall time, sizes and timings).
    metrics : dict of str to Metric
        Metrics of the run, each written with its ``as_dict()``.

    Returns
    -------
    Path
        Path of the file written.
    """
    data = {
        "case": case,
        "preset": preset,
        "parameters": params,
        "versions": versions(),
        "wall_time": result.wall_time,
        "sizes": result.sizes,
        "timings": result.timings,
        "metrics": {k: m.as_dict() for k, m in metrics.items()},
    }
    path = Path(out) / "summary.json"
    path.write_text(json.dumps(json_ready(data), indent=2, allow_nan=False) + "\n")
    return path


def is_energy(key: str) -> bool:
    """Whether series ``key`` is an energy (``Result.energies``) rather than a probe (``Result.probes``).

    Parameters
    ----------
    key : str
        Name of a series (a column of ``probes.csv``).

    Returns
    -------
    bool
        True for an energy series.
    """
    return key.startswith(("fluid_kinetic", "fluid_potential", "system_total")) or key.rsplit("_", 1)[-1] in (
        "kinetic", "strain", "gravity", "work", "dissipated", "total", "imbalance")


def write_probes(out: Path, result) -> Path:
    """Write ``out/probes.csv``: column ``t`` (s), then every probe and energy series.

    Values are written as Python floats, whose ``repr`` is the shortest text that
    reads back to the same double: :func:`read_probes` returns the arrays exactly.

    Parameters
    ----------
    out : Path
        Folder of the run.
    result : Result
        The run's :class:`~mpsfsi.runner.Result` (its ``t``, ``probes`` and ``energies``).

    Returns
    -------
    Path
        Path of the file written.
    """
    cols = {"t": result.t, **result.probes, **result.energies}
    path = Path(out) / "probes.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(cols))
        w.writerows([repr(v) for v in row] for row in np.column_stack(list(cols.values())).tolist())
    return path


def read_probes(path: str | Path) -> tuple[np.ndarray, dict, dict]:
    """Read a ``probes.csv``: ``t`` (s) and the probe and energy series, split as in ``Result``.

    Parameters
    ----------
    path : str or Path
        The ``probes.csv`` file.

    Returns
    -------
    t : ndarray, shape (n_samples,), s
        The sample times.
    probes : dict of str to ndarray, shape (n_samples,)
        The probe series.
    energies : dict of str to ndarray, shape (n_samples,)
        The energy series (see :func:`is_energy`).
    """
    with Path(path).open(newline="") as fh:
        header, *rows = list(csv.reader(fh))
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    cols = dict(zip(header, data.T.copy()))
    t = cols.pop("t")
    return (t, {k: v for k, v in cols.items() if not is_energy(k)},
            {k: v for k, v in cols.items() if is_energy(k)})
