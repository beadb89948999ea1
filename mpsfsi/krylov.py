"""Preconditioned conjugate gradients on the parallel CSR kernels.

SciPy's ``cg`` runs each iteration as a dozen NumPy calls through LinearOperator
wrappers; here an iteration is a fused product and dot (q = A p, p . q), a fused update
(x, r and |r|^2, ``csr_kernels.cg_update``), the preconditioner, a dot r . z and the new
direction. The iteration is SciPy's (Hestenes-Stiefel with the preconditioned residual),
with the same stopping test on the recursive residual, |r| < rtol |b|.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import sparse


@dataclass(frozen=True)
class CGResult:
    """Outcome of :func:`cg`.

    Parameters
    ----------
    x : ndarray, shape (m,)
        The last iterate.
    iterations : int
        Updates of x taken.
    converged : bool
        Whether the recursive residual fell below rtol |b| within ``maxiter`` iterations.
    """

    x: np.ndarray
    iterations: int
    converged: bool


def cg(A, b: np.ndarray, x0: np.ndarray | None = None, M=None, rtol: float = 1e-8,
       maxiter: int = 1000) -> CGResult:
    """Solve A x = b for a symmetric positive definite A by preconditioned conjugate gradients.

    Parameters
    ----------
    A : sparse matrix, shape (m, m)
        Symmetric positive definite; float64 CSR runs on the parallel kernels
        (``csr_kernels.matvec_dot``), any other format through SciPy's product.
    b : ndarray, shape (m,)
    x0 : ndarray, shape (m,), optional
        Initial guess (default 0).
    M : callable or LinearOperator, optional
        The preconditioner z = M r, symmetric positive definite (default the identity).
    rtol : float
        Relative residual |b - A x| / |b| to reach (by the recursion of the residual).
    maxiter : int
        Most iterations.

    Returns
    -------
    CGResult
    """
    from . import csr_kernels          # Numba, loaded at the first solve (as in ``sparse``)

    b = np.ascontiguousarray(b, dtype=float)
    apply = (lambda r: r) if M is None else getattr(M, "matvec", M)
    bnorm = np.linalg.norm(b)
    if bnorm == 0.0:
        return CGResult(np.zeros(len(b)), 0, True)
    x = np.zeros(len(b)) if x0 is None else np.array(x0, dtype=float)
    r = sparse.residual(A, x, b) if x0 is not None else b.copy()
    tol2 = (rtol * bnorm) ** 2
    rr = float(r @ r)
    p, q = np.empty(len(b)), np.empty(len(b))
    rz_old = 0.0
    for iteration in range(maxiter):
        if rr < tol2:
            return CGResult(x, iteration, True)
        z = np.ravel(apply(r))
        rz = float(r @ z)
        if iteration == 0:
            p[:] = z
        else:
            csr_kernels.cg_direction(z, p, rz / rz_old)
        pq = sparse.matvec_dot(A, p, q)
        rr = csr_kernels.cg_update(x, r, p, q, rz / pq)
        rz_old = rz
    return CGResult(x, maxiter, rr < tol2)
