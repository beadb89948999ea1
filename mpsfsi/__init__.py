"""mpsfsi: free-surface fluid-structure interaction with MPS (Numba) and FEM (scikit-fem).

Public API::

    from mpsfsi import build_scene, load, simulate, run_case
    scene = build_scene("plate-static", "coarse", grid=0.02)
    result = simulate(scene)
    result.probes["center_uy"]
    run = load("runs/plate-static-coarse")   # a finished run folder read back
"""
from mpsfsi.case import Metric, load_case, run_case
from mpsfsi.io.run_folder import load
from mpsfsi.runner import Result, simulate
from mpsfsi.scene import (BoxMesh, ElasticBody, Fluid, FluidBlock, Material, MeshFile, PointProbe, Scene,
                          Tank, Wall, load_scene)

__version__ = "0.1.0"


def build_scene(case: str, preset: str | None = None, **overrides) -> Scene:
    """The scene of case ``case`` at ``preset`` with parameters replaced by ``overrides``."""
    from mpsfsi.case import resolve_params

    module = load_case(case)
    return module.scene(resolve_params(module.PRESETS, preset, overrides)[1])


__all__ = ["BoxMesh", "ElasticBody", "Fluid", "FluidBlock", "Material", "MeshFile", "Metric", "PointProbe",
           "Result", "Scene", "Tank", "Wall", "build_scene", "load", "load_case", "load_scene", "run_case",
           "simulate"]
