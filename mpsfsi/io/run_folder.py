"""A finished run read back from its folder: ``summary.json``, ``probes.csv`` and the PVD series."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mpsfsi.io.summary import read_probes


@dataclass
class RunFolder:
    """What a run wrote, with the arrays of :class:`~mpsfsi.runner.Result`.

    Parameters
    ----------
    path : Path
        The run's folder.
    summary : dict
        ``summary.json``: case, preset, parameters, versions, wall time, sizes, metrics.
    t : ndarray, shape (n_samples,), s
        The sample times (column ``t`` of ``probes.csv``).
    probes, energies : dict of str to ndarray, shape (n_samples,)
        The columns of ``probes.csv``, split as in ``Result``.
    series : dict of str to list of (float, Path)
        Per PVD series (a body's name or ``particles``): the time (s) and VTU file of each frame.
    """

    path: Path
    summary: dict
    t: np.ndarray
    probes: dict
    energies: dict
    series: dict = field(default_factory=dict)

    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run, s (``summary["wall_time"]``)."""
        return self.summary["wall_time"]

    @property
    def sizes(self) -> dict:
        """The model's sizes and ``steps`` (``summary["sizes"]``)."""
        return self.summary["sizes"]

    @property
    def steps(self) -> int:
        """Number of steps of the run (``summary["sizes"]["steps"]``)."""
        return self.summary["sizes"]["steps"]

    def frame(self, name: str, index: int = -1):
        """Frame ``index`` of series ``name`` (default the last) as a :class:`meshio.Mesh`.

        Parameters
        ----------
        name : str
            Series: a body's name or ``particles`` (a key of :attr:`series`).
        index : int
            Frame number in the series (default -1, the last).

        Returns
        -------
        meshio.Mesh
            The frame read from its VTU file.

        Raises
        ------
        ValueError
            When the run has no series ``name``.
        """
        import meshio

        if name not in self.series:
            raise ValueError(f"series = {name!r}: {self.path} has {', '.join(self.series) or 'no series'}")
        return meshio.read(self.series[name][index][1])


def load(run_dir: str | Path) -> RunFolder:
    """Read the run written to ``run_dir`` (by ``mpsfsi run`` or ``mpsfsi.io`` writers).

    Parameters
    ----------
    run_dir : str or Path
        Folder of the run.

    Returns
    -------
    RunFolder
        Its summary, probe and energy series, and PVD series.

    Raises
    ------
    ValueError
        When ``run_dir`` or its ``summary.json`` or ``probes.csv`` does not exist.
    """
    from mpsfsi.io.vtk import read_pvd

    path = Path(run_dir)
    if not path.is_dir():
        raise ValueError(f"run_dir = {str(path)!r}: no such folder")
    for name in ("summary.json", "probes.csv"):
        if not (path / name).is_file():
            raise ValueError(f"run_dir = {str(path)!r}: has no {name} (not a finished run?)")
    t, probes, energies = read_probes(path / "probes.csv")
    series = {pvd.stem: read_pvd(pvd) for pvd in sorted(path.glob("*.pvd"))}
    return RunFolder(path, json.loads((path / "summary.json").read_text()), t, probes, energies, series)
