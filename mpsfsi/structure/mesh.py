"""Hexahedral meshes: Gmsh geometry (``meshes/*.geo``) -> ``.msh`` -> meshio -> skfem.

The loader keeps the corner nodes of each hexahedron (8-node or 27-node Gmsh
cells), so a second-order file gives the same linear :class:`skfem.MeshHex1` on
which the quadratic elements (``Hex2``, ``HexS2``) are built. Gmsh physical
surfaces become named facet sets (``mesh.boundaries``).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import meshio
import numpy as np
import skfem
from skfem.io.meshio import from_meshio

from meshes import GEO_DIR
from mpsfsi.scene import BoxMesh


def mesh_box(spec: BoxMesh, path: str | Path | None = None, order: int = 1) -> skfem.MeshHex1:
    """Mesh ``meshes/<spec.geometry>.geo`` with Gmsh and load it.

    Parameters
    ----------
    spec : BoxMesh
        Size (m), element counts and origin (m) of the box.
    path : path-like, optional
        Where to keep the ``.msh`` file; a temporary file when omitted.
    order : {1, 2}
        Order of the Gmsh elements written to the file.

    Returns
    -------
    skfem.MeshHex1
        With the geometry's named facet sets as ``mesh.boundaries``.
    """
    import gmsh

    params = dict(zip(("Lx", "Ly", "Lz"), spec.size))
    params.update(zip(("nx", "ny", "nz"), spec.cells))
    params.update(zip(("x0", "y0", "z0"), spec.origin))
    params["order"] = order
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(path) if path is not None else Path(tmp) / f"{spec.geometry}.msh"
        argv = ["gmsh"]
        for name, value in params.items():  # as `gmsh -setnumber NAME VALUE` on the shell
            argv += ["-setnumber", name, repr(float(value))]
        gmsh.initialize(argv, readConfigFiles=False, interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.open(str(GEO_DIR / f"{spec.geometry}.geo"))
            gmsh.model.mesh.generate(3)
            if order > 1:
                gmsh.model.mesh.setOrder(order)
            gmsh.write(str(out))
        finally:
            gmsh.finalize()
        return load_mesh(out)


def load_mesh(path: str | Path, require: tuple[str, ...] | set[str] = ()) -> skfem.MeshHex1:
    """Read a Gmsh file of hexahedra into a :class:`skfem.MeshHex1` with named facets.

    Parameters
    ----------
    path : path-like
        A ``.msh`` (or any meshio-readable) file with hexahedra and physical surfaces.
    require : collection of str
        Facet names that must exist.

    Returns
    -------
    skfem.MeshHex1
        The mesh of the corner nodes, with the physical surfaces as ``mesh.boundaries``.

    Raises
    ------
    ValueError
        If the file does not exist, holds no hexahedra, or lacks a required name.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"mesh file {str(path)!r} does not exist")
    try:
        raw = meshio.read(path)
    except Exception as err:  # meshio raises several types for unreadable files
        raise ValueError(f"mesh file {str(path)!r} could not be read: {err}") from None
    hexes = [c.data[:, :8] for c in raw.cells if c.type.startswith("hexahedron")]
    if not hexes:
        kinds = sorted({c.type for c in raw.cells})
        raise ValueError(f"mesh file {str(path)!r} has no hexahedra (it holds: {', '.join(kinds)}); "
                         "mesh with Recombine and transfinite/extruded layers")
    cells = np.concatenate(hexes)
    used, cells = np.unique(cells, return_inverse=True)
    cells = cells.reshape(-1, 8)
    old_to_new = np.full(len(raw.points), -1)
    old_to_new[used] = np.arange(len(used))
    mesh = from_meshio(meshio.Mesh(raw.points[used], [("hexahedron", cells)]))

    # Named facets: boundary facets whose nodes all lie in a physical surface.
    names = {}
    for name, per_block in raw.cell_sets.items():
        if name.startswith("gmsh:"):
            continue
        for block, idx in zip(raw.cells, per_block):
            if block.type.startswith("quad") and idx is not None and len(idx):
                names.setdefault(name, []).append(old_to_new[block.data[idx, :4]].ravel())
    boundary = mesh.boundary_facets()
    # from_meshio may reorder points: match by coordinates of our compacted points
    order = _match_points(mesh.p.T, raw.points[used])
    boundaries = {}
    for name, node_lists in names.items():
        nodes = np.zeros(mesh.p.shape[1], dtype=bool)
        nodes[order[np.concatenate(node_lists)]] = True
        boundaries[name] = boundary[np.all(nodes[mesh.facets[:, boundary]], axis=0)]
    missing = sorted(set(require) - set(boundaries))
    if missing:
        raise ValueError(f"mesh file {str(path)!r} lacks the physical group(s) {', '.join(missing)}; "
                         f"it names: {', '.join(sorted(boundaries)) or 'none'}")
    return mesh.with_boundaries(boundaries)


def _match_points(mesh_points: np.ndarray, file_points: np.ndarray) -> np.ndarray:
    """Index map from file point number to skfem point number (same coordinates)."""
    if mesh_points.shape == file_points.shape and np.array_equal(mesh_points, file_points):
        return np.arange(len(file_points))
    a = np.lexsort(mesh_points.T[::-1])
    b = np.lexsort(file_points.T[::-1])
    out = np.empty(len(file_points), dtype=np.int64)
    out[b] = a
    return out
