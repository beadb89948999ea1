"""Checkpoints: the whole dynamic state of a run, written atomically, the last two kept.

A checkpoint file ``checkpoint_NNNNNN.pkl`` holds two pickles (protocol 5) of plain
data (dicts, floats, NumPy arrays): a small header (what the run is and where it
stands, cheap to read alone) and the state. Nothing compiled or factorised is
stored: a resumed run rebuilds its model from the scene and overwrites the dynamic
state with :func:`restore_structure` and :func:`restore_fluid`, which rebuild the
neighbour lists and the PPE's AMG hierarchy from the inputs they were built from,
so that the resumed run takes the same steps as an uninterrupted one: bitwise, but
for the hierarchy, which PyAMG builds from the matrix's column indices as assembled
and then sorts them in place: rebuilt from the sorted matrix, it differs by rounding
(the PPE solutions then differ far below the PPE tolerance), unless the solver sorts
the indices before the setup.

The size of a fluid checkpoint is dominated by the PPE matrix the current AMG
hierarchy was built from (about 270 entries per particle in 3D, 12 bytes each).
"""
from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np

KEEP = 2
"""Checkpoints kept in a folder; older ones are deleted after each successful write."""

_PATTERN = "checkpoint_*.pkl"


def checkpoints(folder: str | Path) -> list[Path]:
    """The checkpoint files in ``folder``, oldest first.

    Parameters
    ----------
    folder : str or Path
        Folder of the run.

    Returns
    -------
    list of Path
        Paths of the checkpoint files, oldest first.
    """
    return sorted(Path(folder).glob(_PATTERN))


def latest_checkpoint(folder: str | Path) -> Path | None:
    """The newest checkpoint in ``folder``, or None when it has none.

    Parameters
    ----------
    folder : str or Path
        Folder of the run.

    Returns
    -------
    Path or None
        Path of the newest checkpoint file, None when ``folder`` has none.
    """
    found = checkpoints(folder)
    return found[-1] if found else None


def clear_checkpoints(folder: str | Path) -> None:
    """Delete the checkpoints of an earlier run in ``folder``.

    Parameters
    ----------
    folder : str or Path
        Folder of the run.
    """
    for path in checkpoints(folder):
        path.unlink()


def write_checkpoint(folder: str | Path, header: dict, state: dict, keep: int = KEEP) -> Path:
    """Write ``header`` and ``state`` as the next checkpoint of ``folder``; keep the newest ``keep``.

    The file is written under a temporary name in the same folder, flushed to disk
    and renamed over its final name (``os.replace``), so a crash at any moment leaves
    the earlier checkpoints intact and never a half-written one under a final name.

    Parameters
    ----------
    folder : str or Path
        Folder of the run.
    header : dict
        Small description of the run and where it stands (readable alone with
        :func:`read_header`).
    state : dict
        Dynamic state of the run (plain data: dicts, floats, NumPy arrays).
    keep : int
        Number of checkpoints kept in ``folder``; older ones are deleted (default
        :data:`KEEP`).

    Returns
    -------
    Path
        Path of the checkpoint written, ``folder/checkpoint_NNNNNN.pkl``.
    """
    folder = Path(folder)
    latest = latest_checkpoint(folder)
    number = int(latest.stem.rsplit("_", 1)[1]) + 1 if latest else 1
    path = folder / f"checkpoint_{number:06d}.pkl"
    tmp = folder / f".{path.name}.tmp"
    try:
        with tmp.open("wb") as fh:
            pickle.dump(header, fh, protocol=5)
            pickle.dump(state, fh, protocol=5)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    _fsync_folder(folder)
    for old in checkpoints(folder)[:-keep]:
        old.unlink()
    return path


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX; a no-op where folders cannot be opened)."""
    if hasattr(os, "O_DIRECTORY"):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def read_header(path: str | Path) -> dict:
    """The header of checkpoint ``path`` (without reading its state).

    Parameters
    ----------
    path : str or Path
        Checkpoint file.

    Returns
    -------
    dict
        The header written by :func:`write_checkpoint`.
    """
    with Path(path).open("rb") as fh:
        return pickle.load(fh)


def read_checkpoint(path: str | Path) -> tuple[dict, dict]:
    """The header and the state of checkpoint ``path``.

    Parameters
    ----------
    path : str or Path
        Checkpoint file.

    Returns
    -------
    header : dict
        The header written by :func:`write_checkpoint`.
    state : dict
        The state written by :func:`write_checkpoint`.
    """
    with Path(path).open("rb") as fh:
        return pickle.load(fh), pickle.load(fh)


def read_newest(folder: str | Path, state: bool = True) -> tuple[Path, dict, dict | None] | None:
    """The newest checkpoint of ``folder`` that can be read, with a warning for each newer
    one that cannot (truncated by a full disk or a crash outside :func:`write_checkpoint`).

    Parameters
    ----------
    folder : str or Path
        Folder of the run.
    state : bool
        Read the state too (else the header alone).

    Returns
    -------
    (path, header, state) or None
        State None when not read; None when the folder has no checkpoint.

    Raises
    ------
    ValueError
        When none of its checkpoints can be read.
    """
    import warnings

    found = checkpoints(folder)[::-1]
    for k, path in enumerate(found):
        try:
            header, saved = read_checkpoint(path) if state else (read_header(path), None)
            return path, header, saved
        except (pickle.UnpicklingError, EOFError, OSError) as err:
            if k == len(found) - 1:
                raise ValueError(f"{str(folder)!r}: no checkpoint there can be read ({path.name}: {err})") from err
            warnings.warn(f"{path.name} cannot be read ({err}); taking {found[k + 1].name}", stacklevel=2)
    return None


# --- state of the sub-models ---------------------------------------------------

_STRUCTURE_FIELDS = ("u", "v", "a", "time", "n_steps", "work", "dissipated", "_f_prev", "iterations", "_jacobian_at")
_PPE_FIELDS = ("builds", "_slot", "_uses", "_first_iterations", "_last_iterations", "_size")


def structure_state(s) -> dict:
    """The dynamic state of an :class:`~mpsfsi.structure.body.ElasticStructure` after ``start(dt)``.

    Parameters
    ----------
    s : ElasticStructure
        The structure.

    Returns
    -------
    dict
        Copies of its displacement, velocity and acceleration, time, step count,
        load work and damping dissipation (J), last load, solver iteration counts,
        the displacement its Newton Jacobian was factorised at, and its timings.
    """
    state = {name: _copy(getattr(s, name)) for name in _STRUCTURE_FIELDS}
    state["timings"] = dict(s.timings)
    return state


def restore_structure(s, state: dict) -> None:
    """Overwrite the dynamic state of ``s`` (call after ``s.start(dt)``, which resets ``a``).

    Timings add up over the sessions of a run.

    Parameters
    ----------
    s : ElasticStructure
        The structure to restore.
    state : dict
        State from :func:`structure_state`.
    """
    for name in _STRUCTURE_FIELDS:
        setattr(s, name, _copy(state[name]))
    s._jacobian = None  # refactorised at the restored _jacobian_at when next needed
    for key, seconds in state["timings"].items():
        s.timings[key] = s.timings.get(key, 0.0) + seconds


def fluid_state(f, matrix: bool = True) -> dict:
    """The dynamic state of an :class:`~mpsfsi.fluid.solver.MPSSolver`, in its internal (cell-sorted) order.

    Parameters
    ----------
    f : MPSSolver
    matrix : bool
        Include the PPE matrix the solver's current AMG hierarchy was built from (the
        hierarchy is reused for later steps, so a resumed run needs it).

    Returns
    -------
    dict
        Copies of the particle arrays, time, step counts, the positions the
        neighbour lists were built at, the run's phase times and PPE iterations
        (``MPSSolver.timings``), the PPE's bookkeeping and ``amg_matrix``
        (None when no hierarchy is held or ``matrix`` is false).
    """
    ppe = f._ppe
    held = matrix and ppe._M is not None and ppe.matrix is not None
    return {
        "arrays": {name: getattr(f, name).copy() for name in f.PARTICLE_ARRAYS},
        "time": f.time, "n_steps": f.n_steps, "steps_since_sort": f._steps_since_sort,
        "list_positions": _copy(f._list._x_ref), "list_builds": f._list.builds,
        "phase_seconds": dict(f._phase_seconds), "ppe_iterations": f._ppe_iterations,
        "ppe": {name: _copy(getattr(ppe, name)) for name in _PPE_FIELDS},
        "amg_matrix": ppe.matrix.copy() if held else None,
    }


def restore_fluid(f, state: dict, totals: bool = True):
    """Overwrite the dynamic state of ``f`` with ``state`` from :func:`fluid_state`.

    The neighbour lists are rebuilt from the positions they were built at (the
    build is deterministic: a stable sort by cell), unless ``f`` still holds them (built
    at the state's positions, in its particle order, as in most coupling iterations), and the AMG
    hierarchy from its matrix. Returns that matrix (or None).

    Parameters
    ----------
    f : MPSSolver
        The fluid solver to restore.
    state : dict
        State from :func:`fluid_state`.
    totals : bool
        Add the state's phase times and PPE iterations to the solver's and take its
        counts of list and AMG builds (``MPSSolver.timings``): a resumed run counts those
        of its earlier sessions, while a coupling iteration that steps again from the
        state adds its own work, builds included (the rebuild of the lists here too).

    Returns
    -------
    scipy.sparse.csr_matrix or None
        The PPE matrix the AMG hierarchy was rebuilt from, None when the state
        holds none.
    """
    from mpsfsi.fluid import ppe

    # lists built at other positions than the state's (and only then re-sorted arrays) are
    # rebuilt; a coupling iteration whose step kept the lists of t_n keeps them, and the kinds' order
    held = (state["list_positions"] is not None and f._list._x_ref is not None
            and np.array_equal(f._list._x_ref, state["list_positions"])
            and np.array_equal(f._order, state["arrays"]["_order"]))
    for name, a in state["arrays"].items():
        setattr(f, name, a.copy())
    f.time, f.n_steps, f._steps_since_sort = state["time"], state["n_steps"], state["steps_since_sort"]
    if not held:
        f._index_kinds()
        if state["list_positions"] is not None:
            f.build_lists(state["list_positions"])
    if totals:
        f._list.builds = state["list_builds"]
        for phase, seconds in state["phase_seconds"].items():
            f._phase_seconds[phase] += seconds
        f._ppe_iterations += state["ppe_iterations"]
    for name, value in state["ppe"].items():
        if totals or name != "builds":
            setattr(f._ppe, name, _copy(value))
    A = state["amg_matrix"]
    f._ppe._M, f._ppe.matrix = (ppe._amg(A, f._ppe.theta) if A is not None else None), A
    return A


def _copy(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, list):
        return list(value)
    return value
