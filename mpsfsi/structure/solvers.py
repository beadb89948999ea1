"""Linear solvers for the structure's SPD systems (K for statics, K_eff of Eq 17 for Newmark).

Both factor or set up once and are reused for every right-hand side: the matrix of a
linear problem does not change between steps.

- :class:`DirectSolver`: SuperLU in symmetric mode (diagonal pivots, MMD(A^T + A)
  ordering): on the 31k-DOF plate it factors in 3.0 s against 10.4 s with partial
  pivoting, and each solve costs 34 ms against 59 ms.
- :class:`AMGSolver`: CG preconditioned by PyAMG smoothed aggregation with the six
  rigid-body modes as near-null-space (without them, SA needs ~10x more iterations).
"""
from __future__ import annotations

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mpsfsi.amg import VCycle
from mpsfsi.errors import DivergenceError

# Choice of 'auto' (benchmarks/structure_step.py, HexS2 plate, dt = 2e-5 s): a reused
# factorisation solves a Newmark step in 84 ms at 55k DOFs where AMG-CG needs 45
# iterations and seconds, so dynamics factor up to where the factor's memory (a few
# GB) becomes the limit; a single static solve pays the factorisation once, and
# AMG-CG's setup + solve overtakes it from a few 1e4 DOFs.
DIRECT_MAX_DOFS_STATIC = 30_000
DIRECT_MAX_DOFS_DYNAMIC = 200_000


def rigid_body_modes(doflocs: np.ndarray, components: list[np.ndarray]) -> np.ndarray:
    """The 6 rigid-body modes (3 translations, 3 rotations), shape (n_dofs, 6).

    Parameters
    ----------
    doflocs : ndarray, shape (3, n_dofs), m
        Location of each DOF.
    components : list of 3 index arrays
        DOFs of the x, y and z displacement components.

    Returns
    -------
    ndarray, shape (n_dofs, 6)
        Unit translations along x, y, z, then rotations about x, y, z through the
        mean DOF location (displacement per radian, m).
    """
    B = np.zeros((doflocs.shape[1], 6))
    x = doflocs - doflocs.mean(axis=1, keepdims=True)
    for c, idx in enumerate(components):
        B[idx, c] = 1.0
    # rotation about axis k: u = e_k x r
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        B[components[j], 3 + k] = x[i, components[j]]
        B[components[i], 3 + k] = -x[j, components[i]]
    return B


class DirectSolver:
    """Sparse LU factorisation of an SPD matrix, computed once, reused for every solve.

    Parameters
    ----------
    A : sparse matrix, shape (n, n)
        The SPD matrix to factorise.
    """

    name = "direct"

    def __init__(self, A: sp.spmatrix):
        self.lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                            options={"SymmetricMode": True})
        self.iterations = 0

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Solve A x = b with the stored factorisation.

        Parameters
        ----------
        b : ndarray, shape (n,)
            Right-hand side.
        x0 : ndarray, optional
            Ignored; accepted for the interface shared with :class:`AMGSolver`.

        Returns
        -------
        ndarray, shape (n,)
            The solution x.

        Raises
        ------
        DivergenceError
            If the solution is non-finite (singular matrix).
        """
        x = self.lu.solve(b)
        if not np.all(np.isfinite(x)):
            raise DivergenceError("direct solve gave non-finite values: the matrix is singular "
                                  "(a body without enough supports?)")
        return x


class AMGSolver:
    """CG preconditioned by a smoothed-aggregation hierarchy built once.

    Parameters
    ----------
    A : sparse matrix, shape (n, n)
        The SPD matrix.
    near_null : ndarray, shape (n, k)
        Near-null-space vectors of the aggregation, e.g. the rigid-body modes.
    tol : float
        Relative residual at which CG stops.
    maxiter : int
        Most CG iterations.
    """

    name = "amg"

    def __init__(self, A: sp.spmatrix, near_null: np.ndarray, tol: float = 1e-10, maxiter: int = 2000):
        self.A = sp.csr_matrix(A)
        self.ml = pyamg.smoothed_aggregation_solver(self.A, B=near_null, symmetry="symmetric",
                                                    coarse_solver="splu", max_coarse=500)
        self.M = VCycle(self.ml).operator()
        self.tol, self.maxiter = tol, maxiter
        self.iterations = 0

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Solve A x = b by preconditioned CG; the iteration count is kept in ``iterations``.

        Parameters
        ----------
        b : ndarray, shape (n,)
            Right-hand side.
        x0 : ndarray, optional
            Initial guess; zero when omitted.

        Returns
        -------
        ndarray, shape (n,)
            The solution x.

        Raises
        ------
        DivergenceError
            If CG does not converge within ``maxiter`` iterations or gives non-finite values.
        """
        count = [0]

        def callback(_):
            count[0] += 1

        x, info = spla.cg(self.A, b, x0=x0, rtol=self.tol, atol=0.0, maxiter=self.maxiter,
                          M=self.M, callback=callback)
        self.iterations = count[0]
        if info != 0 or not np.all(np.isfinite(x)):
            res = np.linalg.norm(b - self.A @ x) / max(np.linalg.norm(b), 1e-300)
            raise DivergenceError(f"AMG-CG did not converge in {self.iterations} iterations "
                                  f"(relative residual {res:.2e} > tol {self.tol:.1e}); "
                                  "use solver = 'direct' or loosen tol")
        return x


def make_solver(A: sp.spmatrix, kind: str, near_null: np.ndarray, tol: float, dynamic: bool):
    """A solver for ``A``; ``kind='auto'`` picks by size and by how often it is reused.

    Parameters
    ----------
    A : sparse matrix, shape (n, n)
        The SPD matrix.
    kind : {'auto', 'direct', 'amg'}
        'auto' factorises up to ``DIRECT_MAX_DOFS_DYNAMIC`` (``dynamic``) or
        ``DIRECT_MAX_DOFS_STATIC`` DOFs and uses AMG-CG above.
    near_null : ndarray, shape (n, k)
        Near-null-space vectors for AMG, e.g. the rigid-body modes.
    tol : float
        Relative residual of AMG-CG.
    dynamic : bool
        Whether the solver is reused over many Newmark steps.

    Returns
    -------
    DirectSolver or AMGSolver
        An object with ``solve(b, x0)`` and ``iterations``.
    """
    if kind == "auto":
        limit = DIRECT_MAX_DOFS_DYNAMIC if dynamic else DIRECT_MAX_DOFS_STATIC
        kind = "direct" if A.shape[0] <= limit else "amg"
    return DirectSolver(A) if kind == "direct" else AMGSolver(A, near_null, tol)
