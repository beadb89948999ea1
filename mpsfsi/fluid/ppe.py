"""Pressure Poisson equation (Eq 8): symmetric CSR assembly and Krylov solves.

The matrix has one row per PPE member (fluid and wall particles): the negated MPS
Laplacian (Eq 6) plus a small diagonal shift for the members off the free surface,
an identity-like row (p = 0) for those on it (see ``ppe_kernels``); it is symmetric
positive definite. Ghost particles enter as hydrostatic Neumann mirrors through the
right-hand side. Solvers:

- ``'amg'``: conjugate gradients (:func:`mpsfsi.krylov.cg`) preconditioned by one V-cycle
  of PyAMG smoothed aggregation, smoothed by Gauss-Seidel in one row block per thread
  (:class:`mpsfsi.amg.VCycle`); :class:`PPESolver` reuses the hierarchy over several steps (the
  matrix changes little from step to step), rebuilding it every ``amg_reuse``
  steps, when the iterations grow, or when the member set changes;
- ``'jacobi'``: conjugate gradients preconditioned by the diagonal;
- ``'bicgstab'``: SciPy BiCGSTAB preconditioned by the diagonal.

The products with the matrix run in parallel (``mpsfsi.sparse``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .. import csr_kernels, krylov, sparse
from ..amg import PackedCycle, VCycle, smoothed_aggregation
from . import ppe_kernels as pk
from .params import PPE_SOLVERS as SOLVERS


class PPEConvergenceError(RuntimeError):
    """The pressure solve did not reach its tolerance."""


class CSRBuffers:
    """Storage of the column indices and values that successive :func:`assemble` calls reuse.

    Memory written for the first time is slow (page faults): on the 2-core development
    machine the assembly of the 23-million-entry PPE of the 212,652-particle set of
    ``benchmarks/fluid_step.py`` took 0.88 s per step into fresh arrays and takes 0.41 s
    into reused ones. A matrix assembled on these buffers is overwritten by the next
    assembly on them.
    """

    GROWTH = 1.25
    """Capacity allocated, relative to the entries asked for, when the buffers grow."""

    def __init__(self):
        self.indices = np.empty(0, np.int32)
        self.data = np.empty(0)

    def take(self, nnz: int) -> tuple[np.ndarray, np.ndarray]:
        """Arrays for ``nnz`` matrix entries, views of the buffers (grown if needed).

        Parameters
        ----------
        nnz : int
            Entries of the matrix to assemble.

        Returns
        -------
        indices : ndarray, shape (nnz,), int32
        data : ndarray, shape (nnz,), float64
        """
        if nnz > len(self.data):
            capacity = int(nnz * self.GROWTH)
            self.indices, self.data = np.empty(capacity, np.int32), np.empty(capacity)
        return self.indices[:nnz], self.data[:nnz]


def assemble(x, nbr, cnt, rows, row_of, surface, re: float, coef: float, shift: float,
             diag_surface: float, u=None, fluid=None, rho_dt: float = 0.0, wall_u=None,
             buffers: CSRBuffers | None = None, air_n0: float = 0.0) -> tuple[sp.csr_matrix, np.ndarray]:
    """PPE matrix as CSR, and the ghost (Neumann) mirrors' part of its right-hand side.

    Two Numba passes: count, then fill, which also sums the mirrors (see
    ``ppe_kernels.fill_matrix``).

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    nbr, cnt : neighbour lists (int32) of a radius >= re
    rows : ndarray, shape (m,), int64
        Particle of each row (the PPE members).
    row_of : ndarray, shape (n,), int64
        Row of each particle, -1 for the others (ghosts).
    surface : ndarray, shape (n,), bool
        Free-surface flags; a surface row is ``diag_surface`` on the diagonal only.
    re : float, m
        Laplacian radius.
    coef : float, 1/m2
        2 D / (lambda n0) of Eq 6.
    shift : float, 1/m2
        Diagonal shift of the rows off the surface.
    diag_surface : float, 1/m2
    u : ndarray, shape (n, D), m/s, optional
        Predicted velocities u* (prescribed ones for walls); default 0.
    fluid : ndarray, shape (n,), bool, optional
        Fluid flags; default none (every row a wall row).
    rho_dt : float, kg/m3/s
        rho / dt.
    wall_u : ndarray, shape (D,), m/s, optional
        Velocity whose head gives the wall rows' mirrors (default 0: p_j = p_i).
    buffers : CSRBuffers, optional
        Storage to assemble into (default: fresh arrays).
    air_n0 : float
        With n0 (the Laplacian's full-lattice number density): the neighbours a fluid
        row lacks are air at p = 0 (``MPSParams.missing_neighbours = 'air'``); 0: omitted.

    Returns
    -------
    A : scipy.sparse.csr_matrix, shape (m, m), 1/m2
        Symmetric positive definite.
    mirrors : ndarray, shape (m,), Pa/m2
        The ghost mirrors' part of the PPE right-hand side, one entry per row.
    """
    m, dim = len(rows), x.shape[1]
    u = np.zeros_like(x) if u is None else u
    fluid = np.zeros(len(x), np.bool_) if fluid is None else fluid
    wall_u = np.zeros(dim) if wall_u is None else np.asarray(wall_u, dtype=float)
    counts = np.empty(m, np.int64)
    pk.count_entries(x, nbr, cnt, rows, row_of, surface, re, counts)
    indptr = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices, data = (buffers or CSRBuffers()).take(int(indptr[-1]))
    mirrors = np.empty(m)
    if pk.fill_matrix(x, u, nbr, cnt, rows, row_of, surface, fluid, re, coef, shift, diag_surface, wall_u, indptr,
                      indices, data, mirrors, air_n0):
        k = int(np.flatnonzero(~np.isfinite(data[indptr[:-1]]))[0])
        raise ValueError(f"PPE matrix row {k} (particle {rows[k]}) is not finite: a particle position "
                         "is NaN or two particles coincide")
    return sp.csr_matrix((data, indices, indptr), shape=(m, m)), rho_dt * mirrors


def dirichlet_rhs(x, nbr, cnt, rows, row_of, surface, re: float, coef: float, p_fixed: np.ndarray,
                  diag_surface: float, out: np.ndarray) -> None:
    """Put the surface rows' Dirichlet values into the right-hand side of :func:`assemble`'s matrix.

    ``diag_surface p_fixed`` at a surface row, the neighbours' share at the others
    (``ppe_kernels.dirichlet_source``).

    Parameters
    ----------
    x, nbr, cnt, rows, row_of, surface, re, coef
        See :func:`assemble`.
    p_fixed : ndarray, shape (n,), Pa
        The Dirichlet value of each surface particle.
    diag_surface : float, 1/m2
        Diagonal of a free-surface row (as given to :func:`assemble`).
    out : ndarray, shape (m,), Pa/m2, in/out
        Right-hand side, one entry per row.
    """
    pk.dirichlet_source(x, nbr, cnt, rows, row_of, surface, re, coef, p_fixed, out)
    on = surface[rows]
    out[on] = diag_surface * p_fixed[rows[on]]


@dataclass(frozen=True)
class PPEResult:
    """Outcome of a pressure solve.

    Parameters
    ----------
    p : ndarray, shape (m,), Pa
        Pressure of each row.
    iterations : int
        Krylov iterations taken.
    residual : float
        Final relative residual |b - A p| / |b| (0 when b = 0).
    converged : bool
        Whether the Krylov method converged and ``residual <= 2 tol``.
    rebuilt : bool
        Whether the AMG hierarchy was (re)built for this solve.
    """

    p: np.ndarray
    iterations: int
    residual: float
    converged: bool
    rebuilt: bool = False


STRONG_WEIGHT = 0.75
"""Kernel weight W (Eq 3) from which a neighbour is a strong connection of the AMG coarsening.

PyAMG's symmetric strength keeps a_kl with |a_kl| >= theta sqrt(a_kk a_ll); with
|a_kl| = c W(r_kl) and a_kk ~ c n0 in the water, theta = STRONG_WEIGHT / n0 keeps the
neighbours nearer than 0.50 re (2.0 l0 at re = 4.01 l0, 1.5 l0 at 3.1 l0). With theta = 0
every neighbour within re is strong, an aggregate spans a whole stencil and the coarse
level is too small. On the 131,620-row PPE of the 212,652-particle 3D dam break of
``python benchmarks/fluid_step.py`` (which prints these rows): theta = 0, 305 coarse rows
and 13 AMG-CG iterations; W = 0.5 (0.61 re), 1,093 rows and 12 iterations; W = 0.75, 2,744
rows and 10 iterations, for a little more set-up (1.57 against 1.52 s in one run; a
hierarchy serves up to ``amg_reuse`` steps); W = 1.0, 3,376 rows and 10 iterations. In
the 2D speed case of ``benchmarks/dambreak_2d.py`` over 0.3 s (``--t-end 0.3``) CG took
8.85 iterations per step at W = 0.75 (commit 61c9e59) against 10.35 at 0.5 (80c4366)."""


def amg_strength(n0: float) -> float:
    """The symmetric-strength threshold of the AMG coarsening (:data:`STRONG_WEIGHT`).

    Parameters
    ----------
    n0 : float
        Full-lattice number density of the Laplacian's radius (Eq 9, dimensionless).

    Returns
    -------
    float
        theta = STRONG_WEIGHT / n0.
    """
    return STRONG_WEIGHT / n0


MAX_COARSE = 1000
"""Rows below which the AMG coarsening stops and the cycle solves its coarsest level directly
(sparse LU). The 21,002-row 2D PPE of ``benchmarks/dambreak_2d.py`` then has two levels
(816 coarse rows) instead of five (to 2 rows), and CG takes 9 iterations per step over
the first 0.3 s instead of 12 (``--t-end 0.3``); the 589,376-row 3D PPE of
``benchmarks/fluid_step.py --large`` keeps its 5,444 and 125-row levels, without the
7-row one, and takes 10 iterations instead of 12. A PPE of at most this many rows
coarsens down to :data:`SMALL_COARSE` rows instead."""

SMALL_COARSE = 10
"""The coarsest level of a PPE of at most :data:`MAX_COARSE` rows (PyAMG's default, solved
by a dense inverse, ``amg.dense_inverse``). A direct solve of the whole PPE would be
refactorised as the matrix changes, step by step: in the 2D gate (``dambreak-gate``
coarse-2d, about 700 rows) 500 factorisations took 2.9 s of a 0.02 s run's 11 s (a
scratch profile)."""


def amg_hierarchy(A, theta: float) -> pyamg.MultilevelSolver:
    """The smoothed-aggregation hierarchy that preconditions the PPE.

    Parameters
    ----------
    A : csr_matrix, shape (m, m)
        Symmetric positive definite (from :func:`assemble`); the hierarchy keeps it.
    theta : float
        Strength threshold of the coarsening (:func:`amg_strength`).

    Returns
    -------
    pyamg.MultilevelSolver
        Its ``levels`` hold the matrices of each level.
    """
    # "local" weighting of the prolongation smoother avoids a randomised spectral-radius
    # estimate, so that runs are reproducible; the cycle's sweeps are VCycle's (one
    # forward before the coarse correction, one backward after). The hierarchy is
    # PyAMG's smoothed aggregation, built without PyAMG's copies of the matrix
    if A.shape[0] > MAX_COARSE:
        return smoothed_aggregation(A, theta, MAX_COARSE, blocks=csr_kernels.threads())
    return smoothed_aggregation(A, theta, SMALL_COARSE, blocks=csr_kernels.threads(), coarse_solver="pinv")


def _amg(A, theta: float) -> VCycle:
    # one row block per thread: a sweep's result depends on the thread count (at round-off)
    return VCycle(amg_hierarchy(A, theta), blocks=csr_kernels.threads())


class PPESolver:
    """Preconditioned Krylov solves of a sequence of PPEs, reusing the AMG hierarchy.

    Parameters
    ----------
    method : {'amg', 'jacobi', 'bicgstab'}
    tol : float
        Relative residual to reach.
    maxiter : int
    amg_reuse : int
        Most solves one AMG hierarchy serves.
    theta : float
        Strength threshold of the AMG coarsening (:func:`amg_strength`; 0: every
        connection is strong).

    Notes
    -----
    The hierarchy is rebuilt when ``amg_reuse`` solves used it, when a solve took
    more than ``GROWTH`` times the iterations of the first solve with it (plus 2),
    or when the rows are no longer the same set of particle ids. Between rebuilds
    the V-cycle smooths on the current matrix and takes the coarse levels of the old
    one, through the permutation of the rows (the solver re-sorts its particles;
    :meth:`mpsfsi.amg.VCycle.operator`). A hierarchy of a nearby matrix is still a
    symmetric positive definite preconditioner, so CG stays correct; only its
    iteration count grows.
    """

    GROWTH = 1.5
    """Iteration growth (relative to the first solve with a hierarchy) that triggers a rebuild."""

    def __init__(self, method: str = "amg", tol: float = 1e-8, maxiter: int = 1000, amg_reuse: int = 1,
                 theta: float = 0.0):
        if method not in SOLVERS:
            raise ValueError(f"method = {method!r}: must be one of {', '.join(SOLVERS)}")
        self.method, self.tol, self.maxiter, self.amg_reuse, self.theta = method, tol, maxiter, amg_reuse, theta
        self.builds = 0
        self._M = None
        self.matrix = None         # a copy of the matrix the hierarchy was built from
        self._slot = None          # particle id -> row of the hierarchy
        self._uses = 0
        self._first_iterations = 0
        self._last_iterations = 0
        self._size = 0

    def _preconditioner(self, A, ids, force: bool):
        """The AMG preconditioner for A with rows ``ids``; whether it was rebuilt."""
        perm = None
        if self._M is not None and not force and self._uses < self.amg_reuse:
            if len(ids) == self._size and ids.max(initial=-1) < len(self._slot):
                perm = self._slot[ids]
                if perm.min(initial=0) < 0:
                    perm = None
        rebuilt = perm is None
        if rebuilt:
            self.matrix = A.copy()          # the hierarchy keeps its matrix; A's storage may be reused
            self._M = _amg(self.matrix, self.theta)
            self._size = len(ids)
            self._slot = np.full(int(ids.max(initial=-1)) + 1, -1, np.int64)
            self._slot[ids] = np.arange(len(ids))
            self._uses = 0
            self.builds += 1
        elif np.array_equal(perm, np.arange(len(perm))):
            perm = None
        return self._M.packed(A, perm), rebuilt

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray | None = None,
              ids: np.ndarray | None = None) -> PPEResult:
        """Solve A p = b.

        Parameters
        ----------
        A : csr_matrix, shape (m, m)
            Symmetric positive definite (from :func:`assemble`).
        b : ndarray, shape (m,)
        x0 : ndarray, shape (m,), optional
            Initial guess (e.g. the previous pressure).
        ids : ndarray, shape (m,), int, optional
            A stable id of the particle of each row (to reuse a hierarchy after the
            rows were permuted); default 0..m-1.

        Returns
        -------
        PPEResult
            The caller decides what a non-converged result means.
        """
        bnorm = np.linalg.norm(b)
        if len(b) == 0 or bnorm == 0.0:
            return PPEResult(np.zeros(len(b)), 0, 0.0, True)
        ids = np.arange(len(b)) if ids is None else np.asarray(ids)
        rebuilt = False
        if self.method == "bicgstab":
            iterations = 0

            def count(_):
                nonlocal iterations
                iterations += 1

            p, info = spla.bicgstab(sparse.operator(A), b, x0=x0, rtol=self.tol, atol=0.0, maxiter=self.maxiter,
                                    M=sp.diags(1.0 / A.diagonal()), callback=count)
            converged = info == 0
        else:
            if self.method == "amg":
                force = self._uses > 0 and self._last_iterations > self.GROWTH * self._first_iterations + 2
                M, rebuilt = self._preconditioner(A, ids, force)
            else:
                M = PackedCycle.direct(sp.diags(A.diagonal(), format="csr"))     # z = D^-1 r
            cg = krylov.cg(A, b, x0, M, self.tol, self.maxiter)
            p, iterations, converged = cg.x, cg.iterations, cg.converged
        residual = float(np.linalg.norm(sparse.residual(A, p, b)) / bnorm)
        if rebuilt:
            self._first_iterations = iterations
        self._last_iterations = iterations
        self._uses += 1
        # the true residual may exceed the recursive one the Krylov method stopped on by rounding
        return PPEResult(p, iterations, residual, converged and residual <= 2 * self.tol, rebuilt)

    MAX_PASSES = 30
    """Most active-set passes of :meth:`solve_nonnegative`."""

    def solve_nonnegative(self, A: sp.csr_matrix, b: np.ndarray, free: np.ndarray, diag_surface: float,
                          x0: np.ndarray | None = None, ids: np.ndarray | None = None, dependent=None,
                          tension: np.ndarray | None = None):
        """Solve the linear complementarity problem p >= 0, w = A p - b >= 0, p w = 0 on the rows ``free``.

        Water that cannot hold tension: the rows in tension (p = 0, w > 0) are found by the
        primal-dual active-set method (Hintermueller, Ito & Kunisch 2003; finite and
        monotone for the M-matrix of Eq 6): a free row whose pressure comes out negative
        becomes a p = 0 row of the next pass (its row and column of A replaced by
        ``diag_surface`` on the diagonal, as :func:`assemble` does for the free surface,
        in its own pattern: ``ppe_kernels.zero_rows``), and a p = 0 row whose equation
        asks for a positive pressure (w < 0) is freed again, until the set settles (at
        most ``MAX_PASSES`` passes) or within the solver's tolerance. ``dependent`` adds
        the rows that follow from the set. The first pass takes the rows ``tension`` (those of
        the step before) and the rows that follow from them as the set: for the M-matrix
        problem alone the method reaches its unique solution from any first set (within the
        solver's tolerance), in fewer passes from a close one.

        Parameters
        ----------
        A, b, x0, ids
            As for :meth:`solve`: the PPE with its free-surface rows.
        free : ndarray, shape (m,), bool
            The rows that may cavitate (those off the free surface).
        diag_surface : float
            Diagonal of a p = 0 row of A.
        dependent : callable, optional
            ``dependent(tension)`` -> the further rows (bool, shape (m,)) that are p = 0
            because of the rows ``tension`` (walls whose water has separated).
        tension : ndarray, shape (m,), bool, optional
            The first pass's rows in tension (those of ``free`` among them); default none.

        Returns
        -------
        result : PPEResult
            Of the last pass, with the Krylov iterations of all passes.
        tension : ndarray, shape (m,), bool
            The rows in tension (p = 0).
        passes : int
        """
        tension = np.zeros(len(b), bool) if tension is None else free & tension
        if dependent is not None and tension.any():
            tension |= dependent(tension)
        x0 = np.zeros(len(b)) if x0 is None else x0
        iterations, rebuilt = 0, False
        for passes in range(1, self.MAX_PASSES + 1):
            keep = (~tension).astype(float)
            At = A
            if tension.any():
                data = np.empty_like(A.data)
                pk.zero_rows(A.indptr, A.indices, A.data, tension, diag_surface, data)
                # its own column indices: the cycle may reorder a row's entries in place
                # (``sparse.split_rows``), which must not reorder A's under A's values
                At = sp.csr_matrix((data, A.indices.copy(), A.indptr), shape=A.shape)
            result = self.solve(At, b * keep, x0 * keep, ids)
            iterations, rebuilt = iterations + result.iterations, rebuilt or result.rebuilt
            if not result.converged:
                break
            p, w = result.p, sparse.matvec(A, result.p) - b
            p_tol, w_tol = self.tol * np.abs(p).max(initial=0.0), self.tol * np.abs(b).max(initial=0.0)
            new = free & np.where(tension, w > -w_tol, p < -p_tol)
            if dependent is not None:
                new |= dependent(new)
            if np.array_equal(new, tension):
                break
            tension, x0 = new, p
        return (PPEResult(result.p, iterations, result.residual, result.converged, rebuilt), tension, passes)


def solve(A: sp.csr_matrix, b: np.ndarray, method: str = "amg", tol: float = 1e-8,
          maxiter: int = 1000, x0: np.ndarray | None = None, theta: float = 0.0) -> PPEResult:
    """Solve one system A p = b (a fresh :class:`PPESolver`; see :meth:`PPESolver.solve`).

    Parameters
    ----------
    A : csr_matrix, shape (m, m)
        Symmetric positive definite (from :func:`assemble`).
    b : ndarray, shape (m,)
        Right-hand side.
    method : {'amg', 'jacobi', 'bicgstab'}
        Krylov method and preconditioner (see the module docstring).
    tol : float
        Relative residual to reach.
    maxiter : int
        Most Krylov iterations.
    x0 : ndarray, shape (m,), optional
        Initial guess.
    theta : float
        Strength threshold of the AMG coarsening (:func:`amg_strength`).

    Returns
    -------
    PPEResult
        Pressure, iterations, residual and convergence of the solve.

    Raises
    ------
    ValueError
        When ``method`` is not one of the solvers.
    """
    return PPESolver(method, tol, maxiter, theta=theta).solve(A, b, x0)
