"""Geometrically nonlinear elasticity: total Lagrangian St Venant-Kirchhoff.

With F = I + grad u, the Green-Lagrange strain E = (F^T F - I) / 2 and the second
Piola-Kirchhoff stress S = lambda tr(E) I + 2 mu E, the internal force and its
tangent (on the reference configuration) are

    f_int(u) . v = int (F S) : grad v dV
    K_T(u)[du, v] = int C : sym(F^T grad du) : sym(F^T grad v) + S : (grad du^T grad v) dV.

Large rotations are exact; strains must stay small (the material law is linear
in E). Loads are dead loads (fixed direction and magnitude). Element integrals
are evaluated with NumPy contractions over the scalar shape-function gradients
(the three displacement components share one scalar basis), which is ~100x faster
than a vector-valued scikit-fem form on 27-node hexahedra. The internal force, which
a modified Newton solve evaluates at every update, contracts over the nodes by batched
matrix products and does the 3 x 3 algebra per quadrature point in Numba
(``svk_kernels``): in ``mpsfsi run`` (the 2D gate's 16 HexS2 elements of 27 points) the
gate's solves took 1.37 ms per coupling iteration against 2.51 ms with NumPy contractions
throughout (``timings`` in its ``summary.json``).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import skfem

from mpsfsi.errors import DivergenceError


class SaintVenantKirchhoff:
    """Internal force, tangent and strain energy of a vector ``basis``, Pa material (lam, mu).

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector displacement basis, its components interleaved (DOF 3 i + c).
    lam, mu : float
        Lamé parameters, Pa.

    Raises
    ------
    RuntimeError
        If the vector DOFs of ``basis`` are not interleaved.
    """

    def __init__(self, basis: skfem.CellBasis, lam: float, mu: float):
        sb = skfem.CellBasis(basis.mesh, basis.elem.elem, quadrature=basis.quadrature)
        self.G = np.stack([phi[0].grad for phi in sb.basis])  # (n_loc, 3, n_el, n_q)
        self.dx = sb.dx  # (n_el, n_q), m3 per quadrature point
        self.scalar_dofs = sb.element_dofs  # (n_loc, n_el)
        self.vdofs = 3 * self.scalar_dofs[:, None, :] + np.arange(3)[None, :, None]  # (n_loc, 3, n_el)
        comps = basis.split_indices()
        if not all(np.array_equal(comps[c], 3 * np.arange(sb.N) + c) for c in range(3)):
            raise RuntimeError("vector DOFs are not interleaved as expected")
        self.N = basis.N
        self.lam, self.mu = lam, mu
        self._csr = None
        n_loc, n_el, n_q = self.G.shape[0], self.G.shape[2], self.G.shape[3]
        # per element, the gradients as one matrix (n_loc, 3 n_q) and the DOFs by (component,
        # node) and (node, component): the contractions over the nodes are batched matmuls
        self._Gm = np.ascontiguousarray(self.G.transpose(2, 0, 1, 3).reshape(n_el, n_loc, 3 * n_q))
        self._dofs_cn = np.ascontiguousarray(self.vdofs.transpose(2, 1, 0))
        self._dofs_nc = np.ascontiguousarray(self.vdofs.transpose(2, 0, 1))

    def _strain(self, u):
        """F, E and S at the quadrature points, shape (n_el, 3, 3, n_q) each."""
        from mpsfsi.structure import svk_kernels  # here: a linear structure-only scene never loads Numba
        n_el, n_q = self.dx.shape
        H = (u[self._dofs_cn] @ self._Gm).reshape(n_el, 3, 3, n_q)  # H[e, c, k, q] = du_c / dX_k
        F, E, S = np.empty_like(H), np.empty_like(H), np.empty_like(H)
        svk_kernels.stresses(H, self.lam, self.mu, F, E, S)
        return F, E, S

    def _stress(self, u):
        """F, E and S in the layout (3, 3, n_el, n_q) of the tangent and the outputs."""
        return tuple(a.transpose(1, 2, 0, 3) for a in self._strain(u))

    def internal_force(self, u: np.ndarray) -> np.ndarray:
        """f_int(u), N.

        Parameters
        ----------
        u : ndarray, shape (n_dofs,)
            Displacement, m.

        Returns
        -------
        ndarray, shape (n_dofs,)
            The internal force f_int(u), N.
        """
        from mpsfsi.structure import svk_kernels  # see _strain
        F, _, S = self._strain(u)
        n_el, n_q = self.dx.shape
        P = np.empty_like(F)
        svk_kernels.first_piola(F, S, self.dx, P)
        fe = self._Gm @ P.reshape(n_el, 3, 3 * n_q).transpose(0, 2, 1)  # fe[e, a, c]
        return np.bincount(self._dofs_nc.ravel(), weights=fe.ravel(), minlength=self.N)

    def tangent(self, u: np.ndarray) -> sp.csr_matrix:
        """Consistent tangent K_T(u), N/m.

        The element matrices are batched matrix products over (element, quadrature
        point) pairs, so BLAS does the work.

        Parameters
        ----------
        u : ndarray, shape (n_dofs,)
            Displacement, m.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_dofs, n_dofs)
            The tangent stiffness K_T(u), N/m.
        """
        F, _, S = self._stress(u)
        n_loc, n_el, n_q = self.G.shape[0], self.G.shape[2], self.G.shape[3]
        n = 3 * n_loc
        # B[a, c, i, j] = sym(F^T grad(phi_a e_c))_ij = (F_ci g_aj + F_cj g_ai) / 2
        FG = np.einsum("cieq,ajeq->acijeq", F, self.G, optimize=True)
        B = 0.5 * (FG + FG.transpose(0, 1, 3, 2, 4, 5))
        Bm = B.reshape(n, 9, n_el, n_q).transpose(2, 0, 3, 1).reshape(n_el, n, 9 * n_q)
        trB = np.einsum("aciieq->eacq", B).reshape(n_el, n, n_q)
        w = self.dx[:, None, :]  # (n_el, 1, n_q)
        Ke = 2 * self.mu * Bm @ (Bm * np.repeat(w, 9, axis=2)).transpose(0, 2, 1)
        Ke += self.lam * trB @ (trB * w).transpose(0, 2, 1)
        Gm = self.G.transpose(2, 0, 3, 1)  # (n_el, n_loc, n_q, 3)
        GS = np.einsum("eaqk,kleq->eaql", Gm, S, optimize=True).reshape(n_el, n_loc, 3 * n_q)
        geo = GS @ (Gm * self.dx[:, None, :, None]).reshape(n_el, n_loc, 3 * n_q).transpose(0, 2, 1)
        Ke = Ke.reshape(n_el, n_loc, 3, n_loc, 3)
        Ke += geo[:, :, None, :, None] * np.eye(3)[None, None, :, None, :]
        indptr, indices, slot = self._pattern()
        data = np.bincount(slot, weights=Ke.ravel(), minlength=len(indices))
        return sp.csr_matrix((data, indices, indptr), shape=(self.N, self.N))

    def _pattern(self):
        """CSR structure of the tangent and the slot of every element-matrix entry (built once)."""
        if self._csr is None:
            n, n_el = 3 * self.vdofs.shape[0], self.vdofs.shape[2]
            dofs = self.vdofs.reshape(n, n_el).T  # (n_el, n)
            rows = np.broadcast_to(dofs[:, :, None], (n_el, n, n)).ravel()
            cols = np.broadcast_to(dofs[:, None, :], (n_el, n, n)).ravel()
            keys, slot = np.unique(rows.astype(np.int64) * self.N + cols, return_inverse=True)
            indptr = np.searchsorted(keys // self.N, np.arange(self.N + 1))
            self._csr = (indptr, (keys % self.N).astype(np.int32), slot.ravel())
        return self._csr

    def von_mises(self, u: np.ndarray) -> np.ndarray:
        """Von Mises stress of the Cauchy stress sigma = F S F^T / det F, mean per element, Pa.

        Parameters
        ----------
        u : ndarray, shape (n_dofs,)
            Displacement, m.

        Returns
        -------
        ndarray, shape (n_elements,)
            Von Mises stress of each element, Pa.
        """
        F, _, S = self._stress(u)
        J = np.linalg.det(F.transpose(2, 3, 0, 1))  # (n_el, n_q)
        sigma = np.einsum("ikeq,kleq,jleq->ijeq", F, S, F) / J
        dev = sigma - (sigma[0, 0] + sigma[1, 1] + sigma[2, 2]) / 3.0 * np.eye(3)[:, :, None, None]
        return np.sqrt(1.5 * np.einsum("ijeq,ijeq->eq", dev, dev)).mean(axis=1)

    def strain_energy(self, u: np.ndarray) -> float:
        """int (lambda/2 tr(E)^2 + mu E : E) dV, J.

        Parameters
        ----------
        u : ndarray, shape (n_dofs,)
            Displacement, m.

        Returns
        -------
        float
            The strain energy, J.
        """
        _, E, _ = self._stress(u)
        trE = E[0, 0] + E[1, 1] + E[2, 2]
        return float(np.sum((0.5 * self.lam * trE**2 + self.mu * np.einsum("kleq,kleq->eq", E, E)) * self.dx))


GROWTH = 10.0
"""Residual growth over one Newton update beyond which the update is halved."""


def newton(residual, factor, x0: np.ndarray, scale: float, tol: float, maxiter: int, what: str,
           min_iterations: int = 0, solver=None, contraction: float = 0.0):
    """Damped Newton's method for residual(x) = 0 on the free DOFs; modified Newton with ``solver``.

    An update with a fresh Jacobian that multiplies |r| by more than ``GROWTH`` is
    halved (up to six times), so a large load step does not throw the iteration
    off; smaller increases are allowed, as the first updates of a large rotation
    need them.

    Parameters
    ----------
    residual : callable
        ``residual(x) -> r``.
    factor : callable
        ``factor(x)`` returns the factorised Jacobian at ``x``: an object with
        ``solve(b)``.
    x0 : ndarray
        Starting point.
    scale : float
        Convergence when |r| <= tol * scale (a force norm, N), or when the
        Newton update falls to round-off (|dx| <= 1e-12 |x|).
    tol : float
        Relative tolerance on |r| (see ``scale``).
    maxiter : int
        Most Newton updates.
    what : str
        Named in the error when Newton fails.
    min_iterations : int
        Updates done whatever the residual: with 1, the result depends smoothly on
        the load even when the start already meets the tolerance (as a strongly
        coupled fluid-structure iteration needs).
    solver : object, optional
        A factorised Jacobian from an earlier solve, used first (modified Newton).
    contraction : float
        A kept Jacobian is used while its update cuts |r| at least by this factor;
        when one does not, the update is redone with the Jacobian refactorised at
        the current x. 0 refactorises at every iteration (full Newton, quadratic
        convergence).

    Returns
    -------
    x : ndarray
        The solution.
    iterations : int
        Number of updates done.
    solver : object
        The factorised Jacobian last used (pass it to the next solve to reuse it).

    Raises
    ------
    DivergenceError
        If |r| does not meet the tolerance within ``maxiter`` updates or becomes non-finite.
    """
    goal = tol * scale

    def update(x, dx, step):
        y = x - step * dx
        r = residual(y)
        return y, r, np.linalg.norm(r)

    x = x0.copy()
    r = residual(x)
    norm = np.linalg.norm(r)
    for it in range(maxiter + 1):
        if not np.isfinite(norm):
            break
        if it >= min_iterations and norm <= goal:
            return x, it, solver
        if it == maxiter:
            break
        fresh = solver is None or contraction == 0.0
        if fresh:
            solver = factor(x)
        dx = solver.solve(r)
        y, r_y, n_y = update(x, dx, 1.0)
        if not fresh and n_y > max(contraction * norm, goal):
            solver, fresh = factor(x), True
            dx = solver.solve(r)
            y, r_y, n_y = update(x, dx, 1.0)
        step = 1.0
        while fresh and not n_y <= GROWTH * norm and step > 1 / 64:
            step /= 2
            y, r_y, n_y = update(x, dx, step)
        if np.linalg.norm(step * dx) <= 1e-12 * np.linalg.norm(y):
            return y, it + 1, solver
        x, r, norm = y, r_y, n_y
    raise DivergenceError(f"{what}: Newton did not converge in {maxiter} iterations (residual "
                          f"{norm:.3e} N > {tol:.1e} x {scale:.3e} N); use more load steps "
                          "or a smaller dt")
