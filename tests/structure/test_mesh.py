"""Gmsh box meshes: all-hex, named facets, second-order files, bad files."""
import meshio
import numpy as np
import pytest

from mpsfsi.scene import BoxMesh
from mpsfsi.structure.mesh import load_mesh, mesh_box


def test_plate_mesh_counts_and_named_faces():
    m = mesh_box(BoxMesh((0.4, 0.04, 0.4), (5, 2, 4), (0.0, -0.04, 0.0), "plate"))
    assert m.t.shape == (8, 5 * 2 * 4)
    assert m.p.shape[1] == 6 * 3 * 5
    counts = {k: len(v) for k, v in m.boundaries.items()}
    assert counts["top"] == counts["bottom"] == counts["wetted"] == 20
    assert counts["xmin"] == counts["xmax"] == 2 * 4 and counts["zmin"] == counts["zmax"] == 5 * 2
    top_y = m.p[1, m.facets[:, m.boundaries["top"]]]
    assert np.allclose(top_y, 0.0) and np.isclose(m.p[1].min(), -0.04)


def test_gate_faces():
    m = mesh_box(BoxMesh((0.004, 0.079, 0.1), (3, 41, 16), (0.1, 0.001, 0.0), "gate"))
    x_wet = m.p[0, m.facets[:, m.boundaries["wetted"]]]
    y_clamp = m.p[1, m.facets[:, m.boundaries["clamped"]]]
    assert np.allclose(x_wet, 0.1) and np.allclose(y_clamp, 0.08)
    assert len(m.boundaries["wetted"]) == 41 * 16 and len(m.boundaries["free"]) == 3 * 16


def test_second_order_file_gives_same_linear_mesh(tmp_path):
    spec = BoxMesh((1.0, 0.5, 0.25), (3, 2, 1))
    m1 = mesh_box(spec)
    m2 = mesh_box(spec, tmp_path / "q.msh", order=2)
    assert any(c.type == "hexahedron27" for c in meshio.read(tmp_path / "q.msh").cells)
    assert m1.t.shape == m2.t.shape and m1.p.shape == m2.p.shape
    assert np.allclose(np.sort(m1.p, axis=1), np.sort(m2.p, axis=1))
    assert {k: len(v) for k, v in m1.boundaries.items()} == {k: len(v) for k, v in m2.boundaries.items()}


def test_missing_file():
    with pytest.raises(ValueError, match="does not exist"):
        load_mesh("no/such/file.msh")


def test_file_without_hexahedra(tmp_path):
    path = tmp_path / "tets.vtu"
    meshio.write(path, meshio.Mesh(np.eye(4, 3), [("tetra", np.array([[0, 1, 2, 3]]))]))
    with pytest.raises(ValueError, match="no hexahedra"):
        load_mesh(path)


def test_missing_physical_group(tmp_path):
    mesh_box(BoxMesh((1.0, 1.0, 1.0), (1, 1, 1)), tmp_path / "b.msh")
    with pytest.raises(ValueError, match="lacks the physical group.*wet"):
        load_mesh(tmp_path / "b.msh", require={"wet"})
