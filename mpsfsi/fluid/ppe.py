"""Pressure Poisson equation (Eq 8): symmetric CSR assembly and Krylov solves.

The unknowns are the fluid and wall particles off the free surface; the matrix is
the negated MPS Laplacian (Eq 6) plus a small diagonal shift (see
``ppe_kernels``), symmetric positive definite. Solvers:

- ``'amg'``: conjugate gradients preconditioned by one V-cycle of PyAMG smoothed
  aggregation, the hierarchy built for every matrix;
- ``'jacobi'``: conjugate gradients preconditioned by the diagonal;
- ``'bicgstab'``: SciPy BiCGSTAB preconditioned by the diagonal.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import ppe_kernels as pk

from .params import PPE_SOLVERS as SOLVERS


class PPEConvergenceError(RuntimeError):
    """The pressure solve did not reach its tolerance."""


def assemble(x, nbr, cnt, rows, row_of, member, re: float, coef: float, shift: float) -> sp.csr_matrix:
    """PPE matrix as CSR (two Numba passes: count, then fill).

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    nbr, cnt : neighbour lists (int32) of a radius >= re
    rows : ndarray, shape (m,), int64
        Particle of each unknown.
    row_of : ndarray, shape (n,), int64
        Unknown of each particle, -1 for the others.
    member : ndarray, shape (n,), bool
        Fluid and wall particles (unknown or on the free surface).
    re : float, m
        Laplacian radius.
    coef : float, 1/m2
        2 D / (lambda n0) of Eq 6.
    shift : float, 1/m2
        Diagonal shift.

    Returns
    -------
    A : scipy.sparse.csr_matrix, shape (m, m), 1/m2
        Symmetric positive definite, column indices sorted.
    """
    m = len(rows)
    counts = np.empty(m, np.int64)
    pk.count_entries(x, nbr, cnt, rows, row_of, re, counts)
    indptr = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices = np.empty(indptr[-1], np.int32)
    data = np.empty(indptr[-1])
    if pk.fill_matrix(x, nbr, cnt, rows, row_of, member, re, coef, shift, indptr, indices, data):
        k = int(np.flatnonzero(~np.isfinite(data[indptr[:-1]]))[0])
        raise ValueError(f"PPE matrix row {k} (particle {rows[k]}) is not finite: a particle position "
                         "is NaN or two particles coincide")
    A = sp.csr_matrix((data, indices, indptr), shape=(m, m))
    A.has_sorted_indices = False
    A.sort_indices()
    return A


@dataclass(frozen=True)
class PPEResult:
    """Outcome of a pressure solve.

    Attributes
    ----------
    p : ndarray, shape (m,), Pa
    iterations : int
    residual : float
        Final relative residual |b - A p| / |b| (0 when b = 0).
    converged : bool
        Whether the Krylov method converged and ``residual <= 2 tol``.
    """

    p: np.ndarray
    iterations: int
    residual: float
    converged: bool


def solve(A: sp.csr_matrix, b: np.ndarray, method: str = "amg", tol: float = 1e-8,
          maxiter: int = 1000, x0: np.ndarray | None = None) -> PPEResult:
    """Solve A p = b with a preconditioned Krylov method.

    Parameters
    ----------
    A : csr_matrix, shape (m, m)
        Symmetric positive definite (from :func:`assemble`).
    b : ndarray, shape (m,)
    method : {'amg', 'jacobi', 'bicgstab'}
    tol : float
        Relative residual to reach.
    maxiter : int
    x0 : ndarray, shape (m,), optional
        Initial guess (e.g. the previous pressure).

    Returns
    -------
    PPEResult
        The caller decides what a non-converged result means.
    """
    if method not in SOLVERS:
        raise ValueError(f"method = {method!r}: must be one of {', '.join(SOLVERS)}")
    bnorm = np.linalg.norm(b)
    if len(b) == 0 or bnorm == 0.0:
        return PPEResult(np.zeros(len(b)), 0, 0.0, True)
    if method == "amg":
        # "local" weighting of the prolongation smoother avoids a randomised spectral-radius
        # estimate, so that runs are reproducible
        smooth = ("jacobi", {"weighting": "local"})
        M = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", smooth=smooth).aspreconditioner(cycle="V")
    else:
        M = sp.diags(1.0 / A.diagonal())
    krylov = spla.bicgstab if method == "bicgstab" else spla.cg
    iterations = 0

    def count(_):
        nonlocal iterations
        iterations += 1

    p, info = krylov(A, b, x0=x0, rtol=tol, atol=0.0, maxiter=maxiter, M=M, callback=count)
    residual = float(np.linalg.norm(b - A @ p) / bnorm)
    # the true residual may exceed the recursive one the Krylov method stopped on by rounding
    return PPEResult(p, iterations, residual, info == 0 and residual <= 2 * tol)
