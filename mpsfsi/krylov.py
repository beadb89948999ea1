"""Preconditioned conjugate gradients on the parallel CSR kernels, in one Numba call.

SciPy's ``cg`` runs each iteration as a dozen NumPy calls through LinearOperator
wrappers; here an iteration is a fused product and dot (q = A p, p . q), a fused update
(x, r and |r|^2, ``csr_kernels.cg_update``), the preconditioner (a V-cycle or a direct
solve, packed: ``mpsfsi.amg.PackedCycle``), a dot r . z and the new direction, all in
compiled code (``krylov_kernels``). The iteration is SciPy's (Hestenes-Stiefel with the
preconditioned residual), with the same stopping test on the recursive residual,
|r| < rtol |b|.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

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


SERIAL_MAX_NNZ = 40_000
"""Most entries of a matrix whose CG runs on one thread: on a small PPE the parallel loops'
start-up costs more than the second thread saves. One solve of the PPE of the 2D column at
L/20 (1,002 rows, 21,484 entries, 7 iterations) took 655 / 659 us on one thread against
736 / 885 us on two; at L/40 (3,602 rows, 89,100 entries) 2,062 / 2,096 against 1,674 /
2,407 us (scratch timing, the same hierarchy). The result does not depend on the thread
count (the sweeps' row blocks are the hierarchy's, the sums' chunks fixed)."""


def cg(A, b: np.ndarray, x0: np.ndarray | None = None, M=None, rtol: float = 1e-8,
       maxiter: int = 1000) -> CGResult:
    """Solve A x = b for a symmetric positive definite A by preconditioned conjugate gradients.

    The whole solve is one Numba call (``krylov_kernels.cg``), on one thread for a matrix of
    at most :data:`SERIAL_MAX_NNZ` entries.

    Parameters
    ----------
    A : sparse matrix, shape (m, m)
        Symmetric positive definite (other formats than float64 CSR are converted).
    b : ndarray, shape (m,)
    x0 : ndarray, shape (m,), optional
        Initial guess (default 0).
    M : mpsfsi.amg.PackedCycle, optional
        The preconditioner z = M r: one V-cycle (``VCycle.packed``) or a direct solve
        (``PackedCycle.direct``; of A's diagonal: Jacobi); default none (the identity).
    rtol : float
        Relative residual |b - A x| / |b| to reach (by the recursion of the residual).
    maxiter : int
        Most iterations.

    Returns
    -------
    CGResult
    """
    import numba

    from . import krylov_kernels          # Numba, loaded at the first solve (as in ``sparse``)
    from .amg import PackedCycle

    if not sparse.is_csr(A):
        A = sp.csr_matrix(A, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=float)
    M = PackedCycle.direct(sp.identity(len(b), format="csr")) if M is None else M
    if M.shape != A.shape:
        raise ValueError(f"M: a preconditioner of shape {M.shape} for a matrix of shape {A.shape}")
    x = np.zeros(len(b)) if x0 is None else np.array(x0, dtype=float)
    threads = numba.get_num_threads()
    if A.nnz <= SERIAL_MAX_NNZ:
        numba.set_num_threads(1)
    try:
        iterations, converged = krylov_kernels.cg(np.asarray(A.indptr, np.int64), np.asarray(A.indices, np.int32),
                                                  A.data, b, x, float(rtol), int(maxiter), M.fine, M.coarse, M.coarsest,
                                                  M.work, np.empty(len(b)), np.empty(len(b)))
    finally:
        numba.set_num_threads(threads)
    return CGResult(x, int(iterations), bool(converged))
