"""ParaView output: VTU files written with meshio, indexed by a PVD collection per series.

Open ``NAME.pvd`` in ParaView to see the animation; each frame is a
``NAME_NNNNNN.vtu`` beside it.
"""
from __future__ import annotations

import os
from pathlib import Path
from xml.etree import ElementTree
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np
from skfem.io.meshio import to_meshio


class SeriesWriter:
    """Write frames of one series (a body or the particles) and keep its PVD index current.

    Parameters
    ----------
    folder : path-like
    name : str
        File stem: frames are ``name_000000.vtu``, the index ``name.pvd``.
    """

    def __init__(self, folder: str | Path, name: str):
        self.folder = Path(folder)
        self.name = name
        self.frames: list[tuple[float, str]] = []

    def write(self, t: float, mesh: meshio.Mesh) -> Path:
        """Write ``mesh`` as the frame at time ``t`` (s) and rewrite the PVD index.

        Parameters
        ----------
        t : float, s
            Time of the frame.
        mesh : meshio.Mesh
            The frame.

        Returns
        -------
        Path
            Path of the VTU file written.
        """
        fname = f"{self.name}_{len(self.frames):06d}.vtu"
        meshio.write(self.folder / fname, mesh, binary=True)
        self.frames.append((float(t), fname))
        self._write_pvd()
        return self.folder / fname

    def _write_pvd(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(f)}/>' for t, f in self.frames)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                f"{rows}\n  </Collection>\n</VTKFile>\n")
        tmp = self.folder / f".{self.name}.pvd.tmp"
        tmp.write_text(text)
        os.replace(tmp, self.folder / f"{self.name}.pvd")  # never a half-written index


def read_pvd(path: str | Path) -> list[tuple[float, Path]]:
    """The frames a PVD index lists: (time in s, path of the VTU file), in file order.

    Parameters
    ----------
    path : str or Path
        The PVD file.

    Returns
    -------
    list of (float, Path)
        Time (s) and VTU file of each frame.
    """
    path = Path(path)
    return [(float(d.get("timestep")), path.parent / d.get("file"))
            for d in ElementTree.parse(path).getroot().iter("DataSet")]


def body_frame(structure) -> meshio.Mesh:
    """The deformed state of an :class:`~mpsfsi.structure.body.ElasticStructure` at its vertices.

    Point data: ``displacement`` and ``velocity`` (m, m/s, 3 components) and
    ``von_mises`` (Pa), on the undeformed mesh (warp by ``displacement`` in ParaView).

    Parameters
    ----------
    structure : ElasticStructure
        The structure.

    Returns
    -------
    meshio.Mesh
        Its undeformed mesh with the point data above.
    """
    nodal = structure.basis.nodal_dofs  # (3, n_vertices)
    data = {"displacement": structure.u[nodal].T.copy(), "velocity": structure.v[nodal].T.copy(),
            "von_mises": structure.von_mises()}
    return to_meshio(structure.mesh, point_data=data)


def particle_frame(x: np.ndarray, data: dict) -> meshio.Mesh:
    """Particles as VTK vertices; 2D positions get z = 0.

    Parameters
    ----------
    x : ndarray, shape (n, 2) or (n, 3), m
    data : dict of str to ndarray, shape (n,) or (n, D)

    Returns
    -------
    meshio.Mesh
        One vertex cell per particle; ``data`` as point data (vectors padded to 3
        components, integer arrays as float64).
    """
    n, dim = x.shape
    pts = np.zeros((n, 3))
    pts[:, :dim] = x
    point_data = {}
    for k, v in data.items():
        v = np.asarray(v)
        if v.ndim == 2 and v.shape[1] < 3:
            v = np.hstack([v, np.zeros((n, 3 - v.shape[1]))])
        point_data[k] = v.astype(np.float64) if v.dtype.kind in "biu" else v
    return meshio.Mesh(pts, [("vertex", np.arange(n).reshape(-1, 1))], point_data=point_data)
