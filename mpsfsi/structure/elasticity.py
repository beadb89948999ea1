"""Linear elasticity on hexahedra with scikit-fem: K, M, loads and stresses.

Small-strain isotropic elasticity, sigma = lambda tr(eps) I + 2 mu eps, assembled as
the stiffness K and the consistent (or row-sum lumped) mass M of Eq 12; the
self-weight rho g and a facet pressure (traction -p n) as consistent load vectors.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import BilinearForm, LinearForm
from skfem.helpers import dot, eye, trace

from mpsfsi.scene import Material

ELEMENT_TYPES = {"Hex1": skfem.ElementHex1, "HexS2": skfem.ElementHexS2, "Hex2": skfem.ElementHex2}
# Gauss order per element: 2x2x2 points integrate the trilinear stiffness exactly,
# order 4 the quadratic ones (the default, 7 points per axis, is 5x more work).
INTORDER = {"Hex1": 2, "HexS2": 4, "Hex2": 4}


def vector_basis(mesh: skfem.MeshHex1, element: str) -> skfem.CellBasis:
    """Displacement basis (3 components) of ``element`` on ``mesh``.

    Parameters
    ----------
    mesh : skfem.MeshHex1
        Hexahedral mesh (coordinates in m).
    element : {'Hex1', 'HexS2', 'Hex2'}
        Element of each displacement component; also sets the Gauss order (``INTORDER``).

    Returns
    -------
    skfem.CellBasis
        The vector displacement basis.
    """
    return skfem.Basis(mesh, skfem.ElementVector(ELEMENT_TYPES[element]()), intorder=INTORDER[element])


def stress(eps, lam: float, mu: float):
    """Cauchy stress of a small strain ``eps``, Pa.

    Parameters
    ----------
    eps : ndarray, shape (3, 3, ...)
        Small-strain tensor, e.g. at every quadrature point of every element.
    lam, mu : float
        Lamé parameters, Pa.

    Returns
    -------
    ndarray, shape of ``eps``
        sigma = lambda tr(eps) I + 2 mu eps, Pa.
    """
    return lam * eye(trace(eps), eps.shape[0]) + 2.0 * mu * eps


def _scalar_basis(basis: skfem.CellBasis) -> skfem.CellBasis:
    """The scalar basis whose three copies make the vector ``basis``."""
    return skfem.CellBasis(basis.mesh, basis.elem.elem, quadrature=basis.quadrature)


def _vector_matrix(basis: skfem.CellBasis, blocks) -> sp.csr_matrix:
    """Assemble 3 x 3 scalar blocks (test component, trial component) in the DOF order of ``basis``."""
    comps = basis.split_indices()
    rows, cols, vals = [], [], []
    for c in range(3):
        for d in range(3):
            if blocks[c][d] is None:
                continue
            B = blocks[c][d].tocoo()
            rows.append(comps[c][B.row])
            cols.append(comps[d][B.col])
            vals.append(B.data)
    n = basis.N
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


def stiffness(basis: skfem.CellBasis, material: Material) -> sp.csr_matrix:
    """Stiffness matrix K of int sigma(u) : eps(v), N/m.

    Assembled from the nine scalar matrices D_ij = int d_i phi_b d_j phi_a (25x faster
    than the vector form on quadratic hexahedra): block (c, d) is
    lambda D_dc + mu D_cd + mu delta_cd sum_k D_kk.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis (:func:`vector_basis`).
    material : Material
        Gives the Lamé parameters, Pa.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n_dofs, n_dofs)
        The stiffness matrix K, N/m.
    """
    lam, mu = material.lame
    sb = _scalar_basis(basis)
    D = [[BilinearForm(lambda u, v, _, i=i, j=j: u.grad[i] * v.grad[j]).assemble(sb) for j in range(3)]
         for i in range(3)]
    trace_D = D[0][0] + D[1][1] + D[2][2]
    blocks = [[lam * D[d][c] + mu * D[c][d] + (mu * trace_D if c == d else 0) for d in range(3)]
              for c in range(3)]
    return _vector_matrix(basis, blocks)


def mass(basis: skfem.CellBasis, rho: float, lumped: bool = False) -> sp.csr_matrix:
    """Mass matrix M of int rho u . v, kg; ``lumped`` sums each row onto the diagonal.

    Row-sum lumping of quadratic serendipity elements gives negative corner masses;
    it is offered for Hex1 and Hex2 (positive for these) and refused for HexS2.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis (:func:`vector_basis`).
    rho : float
        Density, kg/m3.
    lumped : bool, default False
        Return the row-sum lumped (diagonal) mass instead of the consistent one.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n_dofs, n_dofs)
        The mass matrix M, kg.

    Raises
    ------
    ValueError
        If ``lumped`` and lumping gives a non-positive mass (HexS2).
    """
    Ms = BilinearForm(lambda u, v, _: rho * u * v).assemble(_scalar_basis(basis))
    M = _vector_matrix(basis, [[Ms if c == d else None for d in range(3)] for c in range(3)])
    if not lumped:
        return M
    diag = np.asarray(M.sum(axis=1)).ravel()
    if np.any(diag <= 0):
        raise ValueError("mass = 'lumped': row-sum lumping gives non-positive masses for this element "
                         "(serendipity HexS2); use mass = 'consistent' or element Hex1/Hex2")
    return sp.diags(diag).tocsr()


def body_force(basis: skfem.CellBasis, rho: float, g) -> np.ndarray:
    """Consistent load of the self-weight rho g, N.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis (:func:`vector_basis`).
    rho : float
        Density, kg/m3.
    g : (gx, gy, gz)
        Gravitational acceleration, m/s2.

    Returns
    -------
    ndarray, shape (n_dofs,)
        The load vector, N.
    """
    g = np.asarray(g, dtype=float)

    @LinearForm
    def form(v, _):
        return rho * (g[0] * v[0] + g[1] * v[1] + g[2] * v[2])

    return form.assemble(basis)


def facet_basis(basis: skfem.CellBasis, facets: np.ndarray, element: str) -> skfem.FacetBasis:
    """Trace of ``basis`` (of ``element``) on the boundary ``facets``.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis (:func:`vector_basis`).
    facets : ndarray of int
        Indices of the boundary facets, e.g. ``mesh.boundaries[name]``.
    element : {'Hex1', 'HexS2', 'Hex2'}
        Element of ``basis``; sets the Gauss order.

    Returns
    -------
    skfem.FacetBasis
        The vector basis on ``facets``.
    """
    return skfem.FacetBasis(basis.mesh, basis.elem, facets=facets, intorder=INTORDER[element])


def pressure_load(fbasis: skfem.FacetBasis, p) -> np.ndarray:
    """Consistent load of a pressure ``p`` (Pa) pushing into the body: traction -p n, N.

    ``p`` is a number or an array of shape ``(n_facets, n_quadrature_points)``.

    Parameters
    ----------
    fbasis : skfem.FacetBasis
        Vector basis on the loaded facets (:func:`facet_basis`).
    p : float or ndarray, shape (n_facets, n_quadrature_points)
        Pressure, Pa.

    Returns
    -------
    ndarray, shape (n_dofs,)
        The load vector, N.
    """

    @LinearForm
    def form(v, w):
        return -w.p * dot(w.n, v)

    pq = np.broadcast_to(np.asarray(p, dtype=float), fbasis.default_parameters()["x"].shape[1:])
    return form.assemble(fbasis, p=pq)


def traction_load(fbasis: skfem.FacetBasis, t) -> np.ndarray:
    """Consistent load of a uniform traction vector ``t`` (Pa), N.

    Parameters
    ----------
    fbasis : skfem.FacetBasis
        Vector basis on the loaded facets (:func:`facet_basis`).
    t : (tx, ty, tz)
        Traction vector, Pa.

    Returns
    -------
    ndarray, shape (n_dofs,)
        The load vector, N.
    """
    t = np.asarray(t, dtype=float)

    @LinearForm
    def form(v, _):
        return t[0] * v[0] + t[1] * v[1] + t[2] * v[2]

    return form.assemble(fbasis)


def von_mises_elements(basis: skfem.CellBasis, u: np.ndarray, material: Material) -> np.ndarray:
    """Von Mises stress of the small-strain stress, mean over each element's quadrature points, Pa.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis (:func:`vector_basis`).
    u : ndarray, shape (n_dofs,)
        Displacement, m.
    material : Material
        Gives the Lamé parameters, Pa.

    Returns
    -------
    ndarray, shape (n_elements,)
        Von Mises stress of each element, Pa.
    """
    lam, mu = material.lame
    grad = basis.interpolate(u).grad  # (3, 3, n_elements, n_points)
    eps = 0.5 * (grad + grad.transpose(1, 0, 2, 3))
    s = stress(eps, lam, mu)
    dev = s - trace(s) / 3.0 * np.eye(3)[:, :, None, None]
    return np.sqrt(1.5 * np.einsum("ij...,ij...->...", dev, dev)).mean(axis=1)


def to_vertices(mesh: skfem.Mesh, per_element: np.ndarray) -> np.ndarray:
    """Mean of the element values around each mesh vertex.

    Parameters
    ----------
    mesh : skfem.Mesh
        The mesh of the elements.
    per_element : ndarray, shape (n_elements,)
        One value per element.

    Returns
    -------
    ndarray, shape (n_vertices,)
        Mean of ``per_element`` over the elements around each vertex (same unit).
    """
    acc = np.bincount(mesh.t.ravel(), weights=np.repeat(per_element[None, :], mesh.t.shape[0], 0).ravel(),
                      minlength=mesh.p.shape[1])
    return acc / np.bincount(mesh.t.ravel(), minlength=mesh.p.shape[1])
