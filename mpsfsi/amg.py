"""One multigrid V-cycle of a PyAMG hierarchy as a Krylov preconditioner.

PyAMG's ``MultilevelSolver.aspreconditioner`` applies ``solve(b, maxiter=1)``, which
also forms the residual b - A x before and after its cycle to test a tolerance: two
products with the finest matrix per application, that is per CG iteration, besides
the cycle's own sweeps. :func:`v_cycle` applies the same cycle without them, and
keeps the levels of a scalar problem (PyAMG's 1 x 1-block BSR) as CSR, whose products
and Gauss-Seidel sweeps are faster.

On the 131,620-row PPE of the 212,652-particle 3D dam break a cycle took 204 ms
through ``aspreconditioner`` and 130 ms here (``python benchmarks/fluid_step.py``).
"""
from __future__ import annotations

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _scalar_csr(M):
    """M as CSR where it is a BSR matrix of 1 x 1 blocks; else M."""
    return M.tocsr() if sp.issparse(M) and M.format == "bsr" and M.blocksize == (1, 1) else M


def v_cycle(ml: pyamg.MultilevelSolver) -> spla.LinearOperator:
    """The preconditioner z = M^-1 r of one V-cycle of ``ml`` from z = 0.

    Parameters
    ----------
    ml : pyamg.MultilevelSolver
        Its levels' pre- and post-smoothers, restrictions R, prolongations P and
        coarse solver define the cycle; symmetric smoothers (a forward sweep before,
        the backward sweep after) and R = P^T make M symmetric, as CG needs.

    Returns
    -------
    scipy.sparse.linalg.LinearOperator
        Equal to ``ml.aspreconditioner(cycle='V')`` up to round-off.
    """
    levels = [(_scalar_csr(lv.A), _scalar_csr(lv.P), _scalar_csr(lv.R), lv.presmoother, lv.postsmoother)
              for lv in ml.levels[:-1]]
    coarsest = ml.levels[-1].A

    def cycle(depth: int, b: np.ndarray) -> np.ndarray:
        if depth == len(levels):
            return ml.coarse_solver(coarsest, b)
        A, P, R, pre, post = levels[depth]
        x = np.zeros_like(b)
        pre(A, x, b)
        x += P @ cycle(depth + 1, R @ (b - A @ x))
        post(A, x, b)
        return x

    def apply(b):
        return cycle(0, np.ravel(b))

    return spla.LinearOperator(ml.levels[0].A.shape, matvec=apply, dtype=ml.levels[0].A.dtype)
