"""Boundary conditions of an elastic body as sets of fixed (zero) displacement DOFs.

- clamped: every component fixed on the named facets;
- symmetry: the component along the facets' normal fixed;
- simply supported, two documented realisations of a plate's edge support
  (the choice changes a plate's deflection by up to ~15 %, see the plate study):
  ``'lateral-faces'`` fixes on each named side face every component except the one
  along that face's normal (w = 0 and no tangential slip; close to Mindlin theory),
  ``'bottom-edges'`` fixes only w (the vertical, y, component) on the lowest edge of
  each named face (a knife-edge support, softer).
"""
from __future__ import annotations

import numpy as np
import skfem

from mpsfsi.scene import ElasticBody

COMPONENTS = ("u^1", "u^2", "u^3")
VERTICAL = 1  # y


def facet_axis(mesh: skfem.MeshHex1, facets: np.ndarray, name: str) -> int:
    """Axis (0, 1, 2) of the normal of a plane, axis-aligned facet group.

    Parameters
    ----------
    mesh : skfem.MeshHex1
        The body's mesh.
    facets : ndarray of int
        Indices of the facets of the group.
    name : str
        Name of the group, for the error message.

    Returns
    -------
    int
        The axis (0: x, 1: y, 2: z) normal to the facets.

    Raises
    ------
    ValueError
        If the facets do not lie in one plane normal to x, y or z.
    """
    pts = mesh.p[:, mesh.facets[:, facets].ravel()]
    spread = np.ptp(pts, axis=1)
    axis = int(np.argmin(spread))
    if spread[axis] > 1e-9 * max(spread.max(), 1e-300):
        raise ValueError(f"facet group {name!r} is not a plane normal to x, y or z; "
                         "symmetry and simple supports need axis-aligned faces")
    return axis


def fixed_dofs(basis: skfem.CellBasis, body: ElasticBody) -> np.ndarray:
    """Sorted indices of the DOFs held at zero by the body's supports.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis on the body's mesh (with its named facets).
    body : ElasticBody
        Gives the ``clamped``, ``symmetry`` and ``simply_supported`` facet groups
        and the ``support_model``.

    Returns
    -------
    ndarray of int
        The fixed DOFs, each once (empty without supports).
    """
    mesh = basis.mesh
    fixed = []
    for name in body.clamped:
        fixed.append(basis.get_dofs(mesh.boundaries[name]).all())
    for name in body.symmetry:
        axis = facet_axis(mesh, mesh.boundaries[name], name)
        fixed.append(basis.get_dofs(mesh.boundaries[name]).all([COMPONENTS[axis]]))
    for name in body.simply_supported:
        facets = mesh.boundaries[name]
        if body.support_model == "lateral-faces":
            axis = facet_axis(mesh, facets, name)
            others = [c for i, c in enumerate(COMPONENTS) if i != axis]
            fixed.append(basis.get_dofs(facets).all(others))
        else:  # bottom-edges: w = 0 where the face meets the lowest plane of the body
            dofs = basis.get_dofs(facets).all([COMPONENTS[VERTICAL]])
            y = basis.doflocs[VERTICAL, dofs]
            fixed.append(dofs[np.isclose(y, mesh.p[VERTICAL].min(), atol=1e-12 * np.ptp(mesh.p))])
    return np.unique(np.concatenate(fixed)) if fixed else np.zeros(0, dtype=np.int64)
