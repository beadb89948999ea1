"""One multigrid V-cycle of a PyAMG hierarchy as a Krylov preconditioner.

PyAMG's ``MultilevelSolver.aspreconditioner`` applies ``solve(b, maxiter=1)``, which
also forms the residual b - A x before and after its cycle to test a tolerance: two
products with the finest matrix per application, that is per CG iteration, besides
the cycle's own sweeps. :class:`VCycle` applies the same cycle without them, and
keeps the levels of a scalar problem (PyAMG's 1 x 1-block BSR) as CSR, whose products
and Gauss-Seidel sweeps are faster.

On the 131,620-row PPE of the 212,652-particle 3D dam break a cycle took 204 ms
through ``aspreconditioner`` and 130 ms here (``python benchmarks/fluid_step.py``).

A hierarchy built for one matrix can precondition a nearby one (the next time
steps' PPEs): :meth:`VCycle.operator` then smooths on the new finest matrix and keeps
the coarse levels. CG streams one finest matrix instead of two.
"""
from __future__ import annotations

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _scalar_csr(M):
    """M as CSR where it is a BSR matrix of 1 x 1 blocks; else M."""
    return M.tocsr() if sp.issparse(M) and M.format == "bsr" and M.blocksize == (1, 1) else M


class VCycle:
    """The preconditioner z = M^-1 r of one V-cycle of a hierarchy, from z = 0.

    Parameters
    ----------
    ml : pyamg.MultilevelSolver
        Its levels' pre- and post-smoothers, restrictions R, prolongations P and
        coarse solver define the cycle; symmetric smoothers (a forward sweep before,
        the backward sweep after) and R = P^T make M symmetric, as CG needs.
    """

    def __init__(self, ml: pyamg.MultilevelSolver):
        self.ml = ml
        self.levels = [(_scalar_csr(lv.A), _scalar_csr(lv.P), _scalar_csr(lv.R), lv.presmoother, lv.postsmoother)
                       for lv in ml.levels[:-1]]

    def operator(self, A: sp.csr_matrix | None = None, rows: np.ndarray | None = None) -> spla.LinearOperator:
        """The cycle as a LinearOperator.

        Parameters
        ----------
        A : csr_matrix, shape (m, m), optional
            Finest matrix to smooth on and take residuals with, symmetric positive
            definite; default the hierarchy's own (then the operator equals
            ``ml.aspreconditioner(cycle='V')`` up to round-off).
        rows : ndarray, shape (m,), int, optional
            With ``A``: row ``k`` of A is row ``rows[k]`` of the hierarchy's finest
            level (a permutation); default the identity.

        Returns
        -------
        scipy.sparse.linalg.LinearOperator
            Symmetric positive definite for any such A: a valid CG preconditioner.
        """
        if rows is not None and A is None:
            raise ValueError("rows: a permutation of the rows needs the matrix A they index")
        levels = list(self.levels)
        coarsest = self.ml.levels[-1].A
        solve_coarse = self.ml.coarse_solver
        if not levels:                      # a single level: the coarse solve of its own matrix, not A's
            def direct(b):
                b = np.ravel(b)
                if rows is None:
                    return solve_coarse(coarsest, b)
                ordered = np.empty_like(b)
                ordered[rows] = b
                return solve_coarse(coarsest, ordered)[rows]

            return spla.LinearOperator(coarsest.shape, matvec=direct, dtype=coarsest.dtype)
        if A is not None:
            _, P, R, pre, post = levels[0]
            if rows is not None:
                P = P[rows]
                R = P.T.tocsr()
            levels[0] = (A, P, R, pre, post)

        def cycle(depth: int, b: np.ndarray) -> np.ndarray:
            if depth == len(levels):
                return solve_coarse(coarsest, b)
            A, P, R, pre, post = levels[depth]
            x = np.zeros_like(b)
            pre(A, x, b)
            x += P @ cycle(depth + 1, R @ (b - A @ x))
            post(A, x, b)
            return x

        def apply(b):
            return cycle(0, np.ravel(b))

        return spla.LinearOperator(levels[0][0].shape, matvec=apply, dtype=levels[0][0].dtype)
