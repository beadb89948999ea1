"""One multigrid V-cycle of a PyAMG hierarchy as a Krylov preconditioner, and the
smoothed-aggregation hierarchy of a scalar matrix (:func:`smoothed_aggregation`).

PyAMG's ``MultilevelSolver.aspreconditioner`` applies ``solve(b, maxiter=1)``, which
also forms the residual b - A x before and after its cycle to test a tolerance: two
products with the finest matrix per application, that is per CG iteration, besides
the cycle's own sweeps. :class:`VCycle` applies the same cycle without them, and
keeps the levels of a scalar problem (PyAMG's 1 x 1-block BSR) as CSR, whose products
and Gauss-Seidel sweeps are faster.

A hierarchy built for one matrix can precondition a nearby one (the next time
steps' PPEs): :meth:`VCycle.operator` then smooths on the new finest matrix and keeps
the coarse levels. CG streams one finest matrix instead of two.

The products with CSR levels run in parallel (``mpsfsi.sparse``). Given ``blocks``,
the CSR levels are also smoothed in parallel: Gauss-Seidel within row blocks, Jacobi
between them (``sparse.gauss_seidel``), instead of PyAMG's one-thread sweeps.

On the 589,376-row PPE of the 822,352-particle 3D dam break a cycle took 795 ms
through ``aspreconditioner``, 517 ms here with PyAMG's sweeps and 219 ms with two row
blocks (2 threads; ``python benchmarks/fluid_step.py --large``).
"""
from __future__ import annotations

import numpy as np
import pyamg
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import sparse


def _scalar_csr(M):
    """M as CSR where it is a BSR matrix of 1 x 1 blocks; else M."""
    return M.tocsr() if sp.issparse(M) and M.format == "bsr" and M.blocksize == (1, 1) else M


class _Level:
    """One level of the cycle: its matrix A, prolongation P, restriction R and smoothing.

    ``blocks`` (CSR A only): forward block Gauss-Seidel before the coarse correction and
    backward after, in that many row blocks of about equal entries (``sparse.row_blocks``);
    otherwise PyAMG's ``pre`` and ``post`` smoothers.
    """

    FUSED_MAX_NNZ = 2_000_000
    """Most entries of a CSR level whose pre-smoothing and residual run as one pass
    (``sparse.gauss_seidel_from_zero``, over rows split at the diagonal). The fused pass
    computes each entry once instead of twice, which pays while the matrix sits in the
    cache (24 MB of CSR arrays here, against the development machine's 32 MB); from
    memory, its two half-row passes stream worse than a sweep and a product
    (``python benchmarks/smoothing.py``)."""

    def __init__(self, A, P, R, pre, post, blocks: int | None):
        self.A, self.P, self.R = A, P, R
        self.blocks = sparse.row_blocks(A, blocks) if blocks is not None and sparse.is_csr(A) else None
        if self.blocks is None:
            self.pre, self.post = pre, post
        else:
            mid, self.inv_diag = sparse.split_rows(A)
            self.mid = mid if A.nnz <= self.FUSED_MAX_NNZ else None
            self.scratch = np.empty(A.shape[0])

    def presmooth(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pre-smoother's sweep on A x = b from x = 0, and the residual b - A x: (x, r)."""
        if self.blocks is not None and self.mid is not None:
            x, r = np.empty_like(b), np.empty_like(b)
            sparse.gauss_seidel_from_zero(self.A, self.mid, self.inv_diag, b, self.blocks, x, r)
            return x, r
        x = np.zeros_like(b)
        self.smooth(x, b, backward=False)
        return x, sparse.residual(self.A, x, b)

    def smooth(self, x: np.ndarray, b: np.ndarray, backward: bool) -> None:
        """One sweep on A x = b, in place of x: the pre-smoother, or the post-smoother if ``backward``."""
        if self.blocks is None:
            (self.post if backward else self.pre)(self.A, x, b)
        else:
            sparse.gauss_seidel(self.A, self.inv_diag, x, b, self.blocks, backward, self.scratch)


class VCycle:
    """The preconditioner z = M^-1 r of one V-cycle of a hierarchy, from z = 0.

    Parameters
    ----------
    ml : pyamg.MultilevelSolver
        Its levels' restrictions R, prolongations P and coarse solver define the cycle,
        with its pre- and post-smoothers where ``blocks`` is not given; symmetric
        smoothers (a forward sweep before, the backward sweep after) and R = P^T make
        M symmetric, as CG needs.
    blocks : int, optional
        Smooth the scalar (CSR) levels by one forward sweep of Gauss-Seidel in this many
        row blocks (of about equal entries, :func:`mpsfsi.sparse.row_blocks`) before the
        coarse correction and one backward sweep after
        (``csr_kernels.gauss_seidel``, the blocks in parallel; symmetric). With 1 block
        it is PyAMG's ``gauss_seidel`` forward and backward pair. Block levels (BSR)
        keep the hierarchy's smoothers.
    """

    def __init__(self, ml: pyamg.MultilevelSolver, blocks: int | None = None):
        self.ml, self.blocks = ml, blocks
        self.levels = [_Level(_scalar_csr(lv.A), _scalar_csr(lv.P), _scalar_csr(lv.R), lv.presmoother,
                              lv.postsmoother, blocks) for lv in ml.levels[:-1]]
        self._permuted = None       # (rows, P[rows], its transpose) of the last operator() call
        self._pack = None           # (coarse, coarsest, work) of packed(), built at its first call
        self._transfers = None      # (finest P, packed P's, packed R's) of the last packed() call

    def _permuted_transfer(self, rows: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """The finest level's P with its rows permuted by ``rows``, and its transpose, kept
        for the next call with the same permutation (a solver's particles keep their
        order between re-sorts)."""
        if self._permuted is None or not np.array_equal(self._permuted[0], rows):
            P = self.levels[0].P[rows]
            self._permuted = (rows.copy(), P, P.T.tocsr())
        return self._permuted[1:]

    def operator(self, A: sp.csr_matrix | None = None, rows: np.ndarray | None = None) -> spla.LinearOperator:
        """The cycle as a LinearOperator.

        Parameters
        ----------
        A : csr_matrix, shape (m, m), optional
            Finest matrix to smooth on and take residuals with, symmetric positive
            definite; default the hierarchy's own (then, without ``blocks``, the
            operator equals ``ml.aspreconditioner(cycle='V')`` up to round-off).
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
            finest = self.ml.levels[0]
            P, R = (levels[0].P, levels[0].R) if rows is None else self._permuted_transfer(np.asarray(rows))
            levels[0] = _Level(A, P, R, finest.presmoother, finest.postsmoother, self.blocks)

        def cycle(depth: int, b: np.ndarray) -> np.ndarray:
            if depth == len(levels):
                return solve_coarse(coarsest, b)
            level = levels[depth]
            x, r = level.presmooth(b)
            sparse.matvec_add(level.P, cycle(depth + 1, sparse.matvec(level.R, r)), x)
            level.smooth(x, b, backward=True)
            return x

        def apply(b):
            return cycle(0, np.ravel(b))

        return spla.LinearOperator(levels[0].A.shape, matvec=apply, dtype=levels[0].A.dtype)

    def packed(self, A: sp.csr_matrix | None = None, rows: np.ndarray | None = None) -> PackedCycle:
        """The cycle of :meth:`operator` (the same sweeps and transfers) in the arrays of the
        Numba CG (``krylov_kernels``). The coarsest level is solved by the dense
        inverse of its matrix (:func:`dense_inverse`; by its sparse LU factors above
        :data:`DENSE_MAX` rows), whatever the hierarchy's coarse solver.

        Parameters
        ----------
        A, rows
            As for :meth:`operator`.

        Returns
        -------
        PackedCycle

        Raises
        ------
        ValueError
            Without ``blocks`` (the hierarchy's own smoothers do not run in Numba), or
            ``rows`` without ``A``.
        """
        if self.blocks is None:
            raise ValueError("VCycle.packed: blocks = None; the packed cycle smooths in row blocks (give blocks)")
        if rows is not None and A is None:
            raise ValueError("rows: a permutation of the rows needs the matrix A they index")
        if not self.levels:                 # a single level: the direct solve of its own matrix, not A's
            coarsest = sp.csr_matrix(self.ml.levels[-1].A)
            return PackedCycle.direct(coarsest if rows is None else coarsest[rows][:, rows],
                                      dense=coarsest.shape[0] <= DENSE_MAX)
        if self._pack is None:
            self._pack = self._coarse_pack()
        coarse, coarsest, work = self._pack
        finest = self.levels[0]
        if A is None:
            level = finest
        else:
            P, R = (finest.P, finest.R) if rows is None else self._permuted_transfer(np.asarray(rows))
            level = _Level(A, P, R, None, None, self.blocks)
        if self._transfers is None or self._transfers[0] is not level.P:
            self._transfers = (level.P, _pack_csr([level.P] + [lv.P for lv in self.levels[1:]]),
                               _pack_csr([level.R] + [lv.R for lv in self.levels[1:]]))
        row_off, a_pack, _, _, mids, inv_diags, blocks, fused = coarse
        fine = (np.asarray(level.A.indptr, np.int64), np.asarray(level.A.indices, np.int32), level.A.data,
                level.mid if level.mid is not None else np.zeros(0, np.int64), level.inv_diag, level.blocks,
                level.mid is not None)
        coarse = (row_off, a_pack, self._transfers[1], self._transfers[2], mids, inv_diags, blocks, fused)
        return PackedCycle(fine, coarse, coarsest, work)

    def _coarse_pack(self) -> tuple:
        """(coarse, coarsest, work) of :meth:`packed` without the finest level's transfers."""
        sizes = [lv.A.shape[0] for lv in self.levels] + [self.ml.levels[-1].A.shape[0]]
        row_off = np.cumsum([0] + sizes, dtype=np.int64)
        coarse_levels = self.levels[1:]
        mids, inv_diags = np.zeros(row_off[-1], np.int64), np.zeros(row_off[-1])
        for k, lv in enumerate(coarse_levels, start=1):
            if lv.mid is not None:
                mids[row_off[k]:row_off[k + 1]] = lv.mid
            inv_diags[row_off[k]:row_off[k + 1]] = lv.inv_diag
        blk_off = np.cumsum([0] + [len(lv.blocks) for lv in coarse_levels], dtype=np.int64)
        starts = np.concatenate([lv.blocks for lv in coarse_levels]) if coarse_levels else np.empty(0, np.int64)
        fused = np.array([0] + [lv.mid is not None for lv in coarse_levels], np.int64)
        coarse = (row_off, _pack_csr([lv.A for lv in coarse_levels]), None, None, mids, inv_diags,
                  (blk_off, starts.astype(np.int64)), fused)
        work = tuple(np.empty(row_off[-1]) for _ in range(4))
        coarsest = self.ml.levels[-1].A
        return coarse, _direct(coarsest, coarsest.shape[0] <= DENSE_MAX), work


def _pack_csr(matrices) -> tuple:
    """CSR matrices as one pack of ``krylov_kernels``: (ptr_off, ent_off, indptr, indices, data)."""
    ptr_off = np.cumsum([0] + [M.shape[0] + 1 for M in matrices], dtype=np.int64)
    ent_off = np.cumsum([0] + [M.nnz for M in matrices], dtype=np.int64)

    def join(arrays, dtype):
        return np.concatenate([np.asarray(a, dtype) for a in arrays]) if arrays else np.empty(0, dtype)

    return (ptr_off, ent_off, join([M.indptr for M in matrices], np.int64),
            join([M.indices for M in matrices], np.int32), join([M.data for M in matrices], np.float64))


DENSE_MAX = 2000
"""Rows up to which a packed cycle solves its coarsest level by the dense inverse of its
matrix (:func:`dense_inverse`: the pseudo-inverse, as PyAMG's 'pinv' coarse solver, where
it is singular) instead of sparse LU factors. The pseudo-inverse takes the singular coarse
levels that occur (the 2D gate's PPE coarsened to a 1 x 1 zero level, an aggregate whose
candidate vanished; with LU factors of the small PPEs' coarse levels its solve missed its
tolerance at t = 0.315 s).
A coarse level's factors are nearly full: on the 378-row coarsest level of the 2D dam
break's PPE at L/40 (14,026 entries) L and U hold 25,163 entries each, and their
substitutions (then with a branch per entry) took 131 us against 61 us through SuperLU's
own solve, and the product with the dense matrix, column by column (it vectorises), 27
us (scratch timings, each call from Python)."""


PIVOT_RATIO = 1e-12
"""Ratio of Cholesky pivots (squared diagonal of the factor, smallest over largest) above which
:func:`dense_inverse` keeps the factor's inverse; at or below it, or where the factorisation
fails, the matrix counts as singular and gets its pseudo-inverse."""


def dense_inverse(A: np.ndarray) -> np.ndarray:
    """The inverse of a dense symmetric positive definite A from its Cholesky factor (LAPACK
    ``potrf``, ``potri``), or its pseudo-inverse (``scipy.linalg.pinv``) where A is singular.

    An AMG hierarchy's coarsest level is positive definite but for the singular levels of
    :data:`DENSE_MAX`'s note (an empty row where a candidate vanished), on which the
    factorisation stops or leaves a pivot :data:`PIVOT_RATIO` below the largest. On the
    378-row coarsest level of the 2D dam break's PPE at L/40 the Cholesky inverse took 6.3 ms
    on one thread, the pseudo-inverse (an SVD) 38.5 ms (``python benchmarks/ppe_solve.py``),
    once per AMG build.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Symmetric (only its lower triangle is read where it is positive definite).

    Returns
    -------
    ndarray, shape (n, n)
        A^-1, symmetric, or the pseudo-inverse A^+.
    """
    factor, info = scipy.linalg.lapack.dpotrf(A, lower=True)
    if info == 0 and len(A) > 0:
        pivots = np.diag(factor) ** 2
        if pivots.min() > PIVOT_RATIO * pivots.max():
            inverse, info = scipy.linalg.lapack.dpotri(factor, lower=True)
            if info == 0:
                return np.tril(inverse) + np.tril(inverse, -1).T
    return scipy.linalg.pinv(A)


def _direct(A, dense: bool) -> tuple:
    """The solve of a square A as ``krylov_kernels.direct_solve`` takes it: its dense
    inverse (:func:`dense_inverse`) if ``dense``, else SuperLU's factors
    Pr A Pc = L U, each as its strict triangle (CSR) and inverse diagonal."""
    A = sp.csr_matrix(A, dtype=np.float64)
    none = (np.zeros(1, np.int64), np.empty(0, np.int32), np.empty(0), np.empty(0))
    if dense:
        return (np.ascontiguousarray(dense_inverse(A.toarray()).T), *none, *none, np.empty(0, np.int64),
                np.empty(0, np.int64))
    lu = spla.splu(sp.csc_matrix(A))
    factors = []
    for F, triangle in ((lu.L, sp.tril), (lu.U, sp.triu)):
        strict = triangle(F, -1 if triangle is sp.tril else 1, format="csr")
        factors += [strict.indptr.astype(np.int64), strict.indices.astype(np.int32), strict.data, 1.0 / F.diagonal()]
    return (np.empty((0, 0)), *factors, lu.perm_r.astype(np.int64), lu.perm_c.astype(np.int64))


class PackedCycle:
    """A V-cycle (or a direct solve) in the arrays of ``krylov_kernels.vcycle``, for the
    Numba CG (:func:`mpsfsi.krylov.cg`, ``M=``). Made by :meth:`VCycle.packed` or
    :meth:`direct`.

    Parameters
    ----------
    fine : tuple
        Level 0's matrix, row split, inverse diagonal, row blocks and fused flag.
    coarse : tuple
        The other levels, the transfers and the levels' row offsets.
    coarsest : tuple
        The direct solve of the coarsest level.
    work : tuple of ndarray
        (x, b, r, scratch), packed by the levels' rows.
    """

    def __init__(self, fine: tuple, coarse: tuple, coarsest: tuple, work: tuple):
        self.fine, self.coarse, self.coarsest, self.work = fine, coarse, coarsest, work
        self.shape = (int(coarse[0][1]), int(coarse[0][1]))

    @classmethod
    def direct(cls, A, dense: bool = False) -> PackedCycle:
        """z = A^-1 r without smoothed levels: by the sparse LU factors of A (A diagonal:
        Jacobi), or by its dense inverse (:func:`dense_inverse`).

        Parameters
        ----------
        A : sparse matrix, shape (m, m)
            Nonsingular for the factors.
        dense : bool
            The dense inverse (for a few rows).
        """
        m = A.shape[0]
        none = _pack_csr([])
        fine = (np.zeros(1, np.int64), np.empty(0, np.int32), np.empty(0), np.empty(0, np.int64), np.empty(0),
                np.zeros(1, np.int64), False)
        coarse = (np.array([0, m], np.int64), none, none, none, np.empty(0, np.int64), np.empty(0),
                  (np.zeros(1, np.int64), np.empty(0, np.int64)), np.zeros(1, np.int64))
        return cls(fine, coarse, _direct(A, dense), tuple(np.empty(m) for _ in range(4)))

    def apply(self, r: np.ndarray) -> np.ndarray:
        """z = M r (one call of ``krylov_kernels.vcycle``).

        Parameters
        ----------
        r : ndarray, shape (m,)

        Returns
        -------
        ndarray, shape (m,)
        """
        from . import krylov_kernels
        m = self.shape[0]
        self.work[1][:m] = r
        krylov_kernels.vcycle(self.fine, self.coarse, self.coarsest, self.work)
        return self.work[0][:m].copy()


class SparseLU:
    """The coarse solver x = A^-1 b by SciPy's sparse LU of A, factorised at the first solve.

    PyAMG's 'splu' coarse solver maps b onto the nonzero columns and back with two
    sparse products at every solve, for coarse matrices with empty rows; those of a
    scalar symmetric positive definite hierarchy have none, and this one solves
    directly.
    """

    def __init__(self):
        self.lu = None

    def __call__(self, A, b: np.ndarray) -> np.ndarray:
        if self.lu is None:
            self.lu = spla.splu(sp.csc_matrix(A))
        return self.lu.solve(np.ravel(b))


def smoothed_aggregation(A: sp.csr_matrix, theta: float, max_coarse: int, omega: float = 4 / 3,
                         improve_sweeps: int = 4, blocks: int = 1, coarse_solver: str = "splu") -> pyamg.MultilevelSolver:
    """The smoothed-aggregation hierarchy of a scalar symmetric positive definite matrix.

    The hierarchy of ``pyamg.smoothed_aggregation_solver(A, symmetry='symmetric',
    strength=('symmetric', {'theta': theta}), smooth=('jacobi', {'omega': omega,
    'weighting': 'local'}), improve_candidates=(('gauss_seidel', {'sweep': 'symmetric',
    'iterations': improve_sweeps}), None), max_coarse=max_coarse, coarse_solver=coarse_solver)``
    (with ``blocks = 1``, up to round-off), built with PyAMG's strength of connection
    and aggregation, and without PyAMG's copies of the matrix. On the 589,376-row PPE
    of ``python benchmarks/fluid_step.py --large`` the set-up took 6.7 s, against
    20.7 s through PyAMG (6.2-8.1 s in six later runs, as the machine's speed varied).
    Per level:

    - the near-null vector B (ones) relaxed on A B = 0 by ``improve_sweeps`` forward and
      backward Gauss-Seidel sweeps in ``blocks`` row blocks (finest level only);
    - the tentative prolongation T of the aggregates (B fitted on each);
    - P = T - omega D^-1 A T with D_ii = sum_j |a_ij| (PyAMG's "local" weighting);
    - R = P^T and the Galerkin product R (A P), the products in parallel
      (:func:`mpsfsi.sparse.matmat`).

    The coarsening stops at ``max_coarse`` rows or 10 levels, as PyAMG's.

    Parameters
    ----------
    A : csr_matrix, shape (m, m), float64
    theta : float
        Symmetric strength threshold.
    max_coarse : int
        Rows below which the coarsening stops and the coarsest level is solved directly.
    omega : float
        Weight of the prolongation smoother.
    improve_sweeps : int
        Symmetric sweep pairs that relax the near-null vector (0: none).
    blocks : int
        Row blocks of those sweeps (:func:`mpsfsi.sparse.row_blocks`, :func:`mpsfsi.sparse.gauss_seidel`).
    coarse_solver : str
        Solver of the coarsest level: 'splu', :class:`SparseLU`; else PyAMG's
        (e.g. 'pinv': a dense pseudo-inverse, for a few rows).

    Returns
    -------
    pyamg.MultilevelSolver
        With forward Gauss-Seidel pre- and backward post-smoothers, as :class:`VCycle`
        uses them without ``blocks``.
    """
    A = sp.csr_matrix(A, dtype=np.float64)
    levels = []
    B = np.ones((A.shape[0], 1))
    while len(levels) < 9 and A.shape[0] > max_coarse:
        C = pyamg.strength.symmetric_strength_of_connection(A, theta)
        aggregates, _ = pyamg.aggregation.standard_aggregation(C)
        if not levels and improve_sweeps:
            x, zero, scratch = np.ones(A.shape[0]), np.zeros(A.shape[0]), np.empty(A.shape[0])
            inv_diag, starts = sparse.inverse_diagonal(A), sparse.row_blocks(A, blocks)
            for _ in range(improve_sweeps):
                sparse.gauss_seidel(A, inv_diag, x, zero, starts, False, scratch)
                sparse.gauss_seidel(A, inv_diag, x, zero, starts, True, scratch)
            B = x[:, None]
        T, B = pyamg.aggregation.fit_candidates(aggregates, B)
        T = T.tocsr()
        D = sparse.abs_row_sums(A)
        scale = np.divide(omega, D, out=np.zeros_like(D), where=D != 0)     # PyAMG's: 0 for an empty row
        P = (T - sp.diags(scale) @ sparse.matmat(A, T)).tocsr()
        R = P.T.tocsr()
        level = pyamg.MultilevelSolver.Level()
        level.A, level.P, level.R = A, P, R
        levels.append(level)
        A = sparse.matmat(R, sparse.matmat(A, P))
    level = pyamg.MultilevelSolver.Level()
    level.A = A
    levels.append(level)
    ml = pyamg.MultilevelSolver(levels, coarse_solver=SparseLU() if coarse_solver == "splu" else coarse_solver)
    pyamg.relaxation.smoothing.change_smoothers(ml, ("gauss_seidel", {"sweep": "forward"}),
                                                ("gauss_seidel", {"sweep": "backward"}))
    return ml
