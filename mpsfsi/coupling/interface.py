"""The fluid-structure interface of one elastic body (paper Section 3, Eqs 24-27).

The interface is the body's wetted facets (a Gmsh physical group). Interface
particles (one wall layer and two ghost layers, Fig 2) are seeded behind those
facets only, on the fluid's lattice of spacing l0, and each remembers its host
facet point X (the projection on the facet) and its depth d behind the facet:
its position is x(X) - d n(X), with x(X) = X + u(X) the deformed facet point and
n(X) the current direction of the material fibre through the body's first element
behind it (so the layers turn with a gate that bends through large angles). The
layers are 3 l0 deep whatever the body's thickness: behind a body thinner than
that they stand out past its dry face, and the fluid sees a wall 3 l0 thick.

In a 2D fluid (D = 2, the x-y plane) the body is a slab one or more elements deep
in z, held in plane strain by symmetry supports on its z faces; the particles sit
on the slab's mid-plane and each stands for a strip l0 high and as wide as the slab.

Two transfers are offered, both built once as sparse operators (the interface
moves by micrometres to millimetres, far less than l0):

``'shape'`` (default)
    Displacement and velocity at X from the finite element shape functions of the
    host facet (exact for the FE field at any mesh/particle size ratio); forces
    are the particle tractions -p n A distributed with the same shape functions
    (the transpose), so the total force and moment are those of the particles to
    round-off.
``'kernel'`` (the paper's KFBI)
    Nodal pressure p_m = sum_i p_i W(r_im) / sum_i W(r_im) over interface
    particles within r_ei = 0.5 r_e,grad (Eq 26) and consistent nodal forces from
    that nodal pressure field integrated over the facets; particle displacement
    w_k = sum_m u_m W(r_mk) / sum_m W(r_mk) over nodes within r_ei (Eq 27). A node
    or particle with no partner inside r_ei (mesh coarser than the particles)
    takes the shape-function value instead, so every value is defined.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import skfem
from scipy.spatial import cKDTree

from mpsfsi.fluid.operators import weight
from mpsfsi.structure import elasticity

TRANSFERS = ("shape", "kernel")
LAYERS = 3  # one wall layer + two ghost layers (Fig 2)


def _row_normalised(rows, cols, w, shape) -> sp.csr_matrix:
    A = sp.csr_matrix((w, (rows, cols)), shape=shape)
    s = np.asarray(A.sum(axis=1)).ravel()
    return sp.diags(np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), 0.0)) @ A


class Interface:
    """Wetted facets of an elastic structure and the particles standing for them.

    Parameters
    ----------
    structure : ElasticStructure
    wetted : tuple of str
        Facet groups in contact with the fluid.
    l0 : float, m
        Particle spacing of the fluid.
    origin : array_like, shape (3,), m
        A point of the fluid lattice's cell corners (lattice points are at
        origin + l0 (i + 1/2)).
    transfer : {'shape', 'kernel'}
    re_grad : float, in units of l0
        Gradient radius; r_ei = 0.5 re_grad l0 (Eq 26).
    dim : {2, 3}
        Dimension of the fluid; in 2D the wetted face must be normal to x or y.

    Attributes
    ----------
    X : ndarray, shape (n, 3), m
        Host facet point of every interface particle.
    depth : ndarray, shape (n,), m
        Distance behind the facet: l0/2 (wall layer), 3 l0/2, 5 l0/2 (ghosts).
    layer : ndarray, shape (n,), int
        0 for the wall layer, 1 and 2 for the ghost layers.
    normal : ndarray, shape (3,)
        Outward unit normal of the undeformed wetted face (into the fluid).
    area : float, m2
        Facet area each wall-layer particle stands for (l0^2; l0 times the slab's
        width in 2D).
    """

    def __init__(self, structure, wetted: tuple[str, ...], l0: float, origin=(0.0, 0.0, 0.0),
                 transfer: str = "shape", re_grad: float = 2.1, dim: int = 3):
        if transfer not in TRANSFERS:
            raise ValueError(f"transfer = {transfer!r}: must be one of {', '.join(TRANSFERS)}")
        if dim not in (2, 3):
            raise ValueError(f"dim = {dim!r}: must be 2 or 3")
        self.structure = structure
        self.l0 = float(l0)
        self.transfer = transfer
        self.dim = dim
        self.rei = 0.5 * re_grad * self.l0
        mesh = structure.mesh
        self.facets = np.concatenate([mesh.boundaries[name] for name in wetted])
        self.axis, self.normal = self._plane_normal(mesh, self.facets, wetted)
        if self.axis >= dim:
            raise ValueError(f"wetted = {wetted!r}: a 2D fluid lies in the x-y plane; the wetted face must be "
                             "normal to x or y")
        self.X, self.depth, self.layer = self._seed(mesh, np.asarray(origin, float))
        pts = mesh.p[:, mesh.facets[:, self.facets].ravel()]
        self.area = self.l0 ** (dim - 1) * (np.ptp(pts[2]) if dim == 2 else 1.0)
        basis = structure.basis
        # shape-function operators, rows grouped by component (3 n): u at X, and u at
        # the point one host element deep behind X (the fibre that gives n(X))
        self.cells = self._host_cells(mesh)
        self.P = probes_in(basis, self.X.T, self.cells)
        cell_depth = np.ptp(mesh.p[self.axis][mesh.t[:, self.cells]], axis=0)
        self.fibre = cell_depth[:, None] * self.normal
        self.P_fibre = probes_in(basis, (self.X - self.fibre).T, self.cells)
        self.wall = np.nonzero(self.layer == 0)[0]
        if transfer == "kernel":
            self._build_kernel_operators(mesh, basis)

    # --- geometry -------------------------------------------------------------
    @staticmethod
    def _plane_normal(mesh, facets, wetted):
        pts = mesh.p[:, mesh.facets[:, facets].ravel()]
        spread = np.ptp(pts, axis=1)
        axis = int(np.argmin(spread))
        if spread[axis] > 1e-9 * spread.max():
            raise ValueError(f"wetted = {wetted!r}: the interface must be a plane normal to x, y or z")
        # outward: from the body's centroid towards the face
        side = np.sign(pts[axis].mean() - mesh.p[axis].mean())
        n = np.zeros(3)
        n[axis] = side
        return axis, n

    def _seed(self, mesh, origin):
        """Lattice points over the (rectangular) wetted face, LAYERS deep behind it."""
        l0, axis = self.l0, self.axis
        pts = mesh.p[:, mesh.facets[:, self.facets].ravel()]
        lo, hi = pts.min(axis=1), pts.max(axis=1)
        plane = [d for d in range(3) if d != axis]
        axes = []
        for d in plane:
            if d >= self.dim:  # 2D: the slab's mid-plane
                axes.append(np.array([0.5 * (lo[d] + hi[d])]))
                continue
            i0 = np.ceil((lo[d] - origin[d]) / l0 - 0.5 - 1e-9)
            i1 = np.floor((hi[d] - origin[d]) / l0 - 0.5 + 1e-9)
            axes.append(origin[d] + l0 * (np.arange(i0, i1 + 1) + 0.5))
        if min(len(a) for a in axes) == 0:
            raise ValueError(f"l0 = {l0}: larger than the wetted face ({np.ptp(pts, axis=1)[plane]} m); "
                             "refine the particles")
        g0, g1 = np.meshgrid(*axes, indexing="ij")
        face = np.zeros((g0.size, 3))
        face[:, plane[0]], face[:, plane[1]] = g0.ravel(), g1.ravel()
        face[:, axis] = pts[axis, 0]
        layer = np.repeat(np.arange(LAYERS), len(face))
        return np.tile(face, (LAYERS, 1)), l0 * (layer + 0.5), layer

    def _host_cells(self, mesh) -> np.ndarray:
        """Element owning the wetted facet under each host point (vectorised lookup)."""
        plane = [d for d in range(3) if d != self.axis]
        corners = mesh.p[:, mesh.facets[:, self.facets]][plane]  # (2, 4, nf)
        flo, fhi = corners.min(axis=1), corners.max(axis=1)
        k = min(8, len(self.facets))
        _, near = cKDTree(((flo + fhi) / 2).T).query(self.X[:, plane], k=k)
        near = near.reshape(len(self.X), k)
        x = self.X[:, plane][:, :, None]
        tol = 1e-9 * np.ptp(mesh.p)
        inside = np.all((x >= flo[:, near].transpose(1, 0, 2) - tol) & (x <= fhi[:, near].transpose(1, 0, 2) + tol),
                        axis=1)
        if not np.all(inside.any(axis=1)):
            raise ValueError("interface particles outside the wetted facets: the wetted group must be a "
                             "plane rectangle covered by facets")
        facet = self.facets[near[np.arange(len(self.X)), np.argmax(inside, axis=1)]]
        return mesh.f2t[0, facet]

    # --- positions ------------------------------------------------------------
    def positions(self, u: np.ndarray | None = None) -> np.ndarray:
        """Particle positions x(X) - d n(X) for the structure's displacement ``u``.

        x(X) = X + u(X) is the deformed facet point; n(X) is the unit vector along
        the deformed fibre from X - f to X, where f is the host element's depth
        along the undeformed normal (n = the undeformed normal when u = 0).

        Parameters
        ----------
        u : ndarray, shape (N,), m, optional
            Displacement dofs of the structure (default: its current ``u``).

        Returns
        -------
        ndarray, shape (n, 3), m
            Position of every interface particle.
        """
        u = self.structure.u if u is None else u
        return self.X + self._to_particles(u) - self.depth[:, None] * self.normals(u)

    def normals(self, u: np.ndarray | None = None) -> np.ndarray:
        """Current fibre direction n(X) of every particle.

        Parameters
        ----------
        u : ndarray, shape (N,), m, optional
            Displacement dofs of the structure (default: its current ``u``).

        Returns
        -------
        ndarray, shape (n, 3)
            Unit vector n(X) of every interface particle.
        """
        u = self.structure.u if u is None else u
        fibre = self.fibre + (self.P @ u - self.P_fibre @ u).reshape(3, -1).T
        return fibre / np.linalg.norm(fibre, axis=1, keepdims=True)

    def displacement(self) -> np.ndarray:
        """Particle displacement, from the structure's current displacement.

        Returns
        -------
        ndarray, shape (n, 3), m
            Displacement of every interface particle.
        """
        return self._to_particles(self.structure.u)

    def velocity(self) -> np.ndarray:
        """Particle velocity, from the structure's current velocity.

        Returns
        -------
        ndarray, shape (n, 3), m/s
            Velocity of every interface particle.
        """
        return self._to_particles(self.structure.v)

    def _to_particles(self, field: np.ndarray) -> np.ndarray:
        if self.transfer == "kernel":
            nodal = field[self.structure.basis.nodal_dofs].T  # (n_vertices, 3)
            return self.K27 @ nodal + self.fallback27 @ (self.P @ field).reshape(3, -1).T
        return (self.P @ field).reshape(3, -1).T

    def leaked(self, x_fluid: np.ndarray, passed_under: np.ndarray | None = None) -> int:
        """How many of the fluid particles ``x_fluid`` got through the body.

        A particle is downstream of the body when it is behind its nearest far-layer
        (second ghost) interface particle along the current fibre, and right behind the
        body when that particle is also within 2 l0. It counts when it is right behind
        the body more than 2 l0 above the lowest wall-layer particle and has not been
        downstream lower down before (see :class:`~mpsfsi.scene.LeakProbe`): water that
        flowed under a free end, on to the end wall and back to the gate's downstream
        face is not a leak (in a 2D gate run such a particle came back at 0.29 s and
        counted while only the particles right behind the body were remembered).

        Parameters
        ----------
        x_fluid : ndarray, shape (m, D), m
            Positions of the fluid particles.
        passed_under : ndarray of bool, shape (m,), optional
            The particles found downstream of the body lower down at earlier calls, set
            here for those found there now: water that flowed under a free end and
            rose behind it. Without it, every particle high up behind the body counts.

        Returns
        -------
        int
            Number of fluid particles that got through the body.
        """
        d = self.dim
        x = self.positions()[:, :d]
        far = np.nonzero(self.layer == LAYERS - 1)[0]
        n = self.normals()[far, :d]
        dist, j = cKDTree(x[far]).query(x_fluid)
        downstream = np.einsum("ij,ij->i", x_fluid - x[far][j], n[j]) < 0
        behind = downstream & (dist <= 2 * self.l0)
        above = x_fluid[:, 1] > x[self.wall, 1].min() + 2 * self.l0
        if passed_under is None:
            return int(np.count_nonzero(behind & above))
        passed_under |= downstream & ~above
        return int(np.count_nonzero(behind & above & ~passed_under))

    # --- forces ---------------------------------------------------------------
    def nodal_forces(self, p_wall: np.ndarray) -> np.ndarray:
        """Load vector of the structure from the wall-layer particle pressures, N.

        Parameters
        ----------
        p_wall : ndarray, shape (n_wall,), Pa
            Pressure of each wall-layer particle, at its host facet point.

        Returns
        -------
        ndarray, shape (N,), N
            Nodal load vector of the structure (one entry per dof).
        """
        if self.transfer == "kernel":
            p_nodes = self.K26 @ p_wall  # Eq 26, with the shape-function fallback folded in
            return elasticity.pressure_load(self.fbasis, self.fbasis_scalar.interpolate(p_nodes))
        traction = -np.outer(p_wall * self.area, self.normal)  # (n_wall, 3)
        F = np.zeros((len(self.X), 3))
        F[self.wall] = traction
        return self.P.T @ F.T.ravel()

    def total_force(self, p_wall: np.ndarray) -> np.ndarray:
        """Force the particle pressures exert on the face: -sum p_i A n.

        Parameters
        ----------
        p_wall : ndarray, shape (n_wall,), Pa
            Pressure of each wall-layer particle.

        Returns
        -------
        ndarray, shape (3,), N
            Total force on the face.
        """
        return -np.sum(p_wall) * self.area * self.normal

    def total_moment(self, p_wall: np.ndarray, about=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Moment of the particle pressures about ``about`` (at the host points).

        Parameters
        ----------
        p_wall : ndarray, shape (n_wall,), Pa
            Pressure of each wall-layer particle.
        about : array_like, shape (3,), m
            Point the moment is taken about (default: the origin).

        Returns
        -------
        ndarray, shape (3,), N m
            Total moment of the particle pressures.
        """
        r = self.X[self.wall] - np.asarray(about)
        return np.cross(r, -np.outer(p_wall * self.area, self.normal)).sum(axis=0)

    # --- kernel (paper) operators ----------------------------------------------
    def _build_kernel_operators(self, mesh, basis):
        # distances in the fluid's dimensions (in 2D both z faces' nodes see the mid-plane particles)
        d = self.dim
        verts = np.unique(mesh.facets[:, self.facets])
        xv = mesh.p[:d, verts].T
        xw = self.X[self.wall][:, :d]
        nv = mesh.p.shape[1]
        # Eq 26: nodes <- wall particles within r_ei
        tree = cKDTree(xw)
        pairs = tree.query_ball_point(xv, r=self.rei)
        rows = np.repeat(verts, [len(c) for c in pairs])
        cols = np.concatenate([np.asarray(c, dtype=int) for c in pairs]) if len(rows) else np.zeros(0, int)
        w = weight(np.linalg.norm(mesh.p[:d, rows].T - xw[cols], axis=1), self.rei)
        K26 = _row_normalised(rows, cols, w, (nv, len(xw)))
        # fallback: nodes without a particle in r_ei take the shape-weighted mean of
        # the particles on their facets (rows of P^T restricted to the node's dofs)
        linear = skfem.CellBasis(mesh, skfem.ElementHex1())  # bilinear on facets: weights >= 0
        S = probes_in(linear, xw.T, self.cells[self.wall]).T.tocsr()  # (n_vertices, n_wall)
        empty = np.asarray(K26.sum(axis=1)).ravel() == 0
        self.K26 = (K26 + sp.diags(empty.astype(float)) @ _row_normalised(*_coo(S), S.shape)).tocsr()
        # Eq 27: particles <- nodes within r_ei
        tree_v = cKDTree(xv)
        pairs = tree_v.query_ball_point(self.X[:, :d], r=self.rei)
        rows = np.repeat(np.arange(len(self.X)), [len(c) for c in pairs])
        cols = verts[np.concatenate([np.asarray(c, dtype=int) for c in pairs])] if len(rows) else np.zeros(0, int)
        w = weight(np.linalg.norm(self.X[rows, :d] - mesh.p[:d, cols].T, axis=1), self.rei)
        self.K27 = _row_normalised(rows, cols, w, (len(self.X), nv))
        lonely = np.asarray(self.K27.sum(axis=1)).ravel() == 0
        self.fallback27 = sp.diags(lonely.astype(float)).tocsr()
        self.fbasis = elasticity.facet_basis(basis, self.facets, self.structure.body.element)
        self.fbasis_scalar = skfem.FacetBasis(mesh, skfem.ElementHex1(), facets=self.facets,
                                              quadrature=self.fbasis.quadrature)


def probes_in(basis, x: np.ndarray, cells: np.ndarray) -> sp.csr_matrix:
    """``basis.probes(x)`` with the element of each point given (no global search).

    Rows are grouped by component (3 n rows for a vector basis), as in scikit-fem.

    Parameters
    ----------
    basis : skfem.CellBasis
        Finite element basis to interpolate with.
    x : ndarray, shape (3, n), m
        Points to interpolate at.
    cells : ndarray, shape (n,), int
        Element holding each point.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (comp n, basis.N)
        Interpolation operator: the field's values at ``x`` are this matrix times
        its dof vector (``comp`` = number of components of the basis).
    """
    pts = basis.mapping.invF(x[:, :, np.newaxis], tind=cells)
    phis = np.array([basis.elem.gbasis(basis.mapping, pts, k, tind=cells)[0]
                     for k in range(basis.Nbfun)]).ravel()
    comp = int(np.prod(basis._base_tensor_order))
    rows = np.tile(np.arange(comp * x.shape[1]), basis.Nbfun)
    cols = basis.element_dofs[:, np.tile(cells, comp)].ravel()
    return sp.coo_matrix((phis, (rows, cols)), shape=(comp * x.shape[1], basis.N)).tocsr()


def _coo(A):
    A = A.tocoo()
    return A.row, A.col, A.data
