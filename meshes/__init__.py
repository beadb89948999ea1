"""Parametric Gmsh geometry of the library's bodies (``plate.geo``, ``gate.geo``).

Open a file in the Gmsh GUI to see it, or mesh it from the shell, e.g.
``gmsh -3 -setnumber nx 20 -setnumber nz 20 meshes/plate.geo``. The library meshes
them through :func:`mpsfsi.structure.mesh.mesh_box`.
"""
from pathlib import Path

GEO_DIR = Path(__file__).resolve().parent
"""Folder holding the ``.geo`` files."""
