"""Sparse matrix products and sweeps of the Krylov solves: CSR through the parallel
kernels of ``csr_kernels``, any other format through SciPy.

The kernels (and Numba) are imported at the first CSR product: a structure-only scene,
whose matrices are block (BSR) matrices, does not load them.

SciPy's CSR product runs on one thread. On the 2-core development machine the
product with the 589,376-row PPE of the 822,352-particle 3D dam break
(``python benchmarks/fluid_step.py --large``) took 140 ms through SciPy and 64 ms
through :func:`matvec` (2 threads).
"""
from __future__ import annotations

import functools

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


@functools.cache
def _kernels():
    """The ``csr_kernels`` module, imported (with Numba) at the first call: see the module
    docstring. Cached, as the Krylov solves call it at every product."""
    from . import csr_kernels
    return csr_kernels


def is_csr(A) -> bool:
    """Whether A is a float64 CSR matrix, the format of the parallel kernels.

    Parameters
    ----------
    A : sparse matrix or ndarray

    Returns
    -------
    bool
    """
    return sp.issparse(A) and A.format == "csr" and A.dtype == np.float64


def matvec(A, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """A x.

    Parameters
    ----------
    A : sparse matrix, shape (m, k)
    x : ndarray, shape (k,)
    out : ndarray, shape (m,), optional
        Where to write A x (CSR only).

    Returns
    -------
    ndarray, shape (m,)
    """
    if not is_csr(A):
        return A @ x
    y = np.empty(A.shape[0]) if out is None else out
    _kernels().matvec(A.indptr, A.indices, A.data, np.ascontiguousarray(x, dtype=float), y)
    return y


def matvec_dot(A, x: np.ndarray, out: np.ndarray) -> float:
    """out = A x, and x . (A x), in one pass for CSR (``csr_kernels.matvec_dot``).

    Parameters
    ----------
    A : sparse matrix, shape (m, m)
    x : ndarray, shape (m,), float64
    out : ndarray, shape (m,), float64, out

    Returns
    -------
    float
    """
    if not is_csr(A):
        out[:] = A @ x
        return float(x @ out)
    return _kernels().matvec_dot(A.indptr, A.indices, A.data, x, out)


def matvec_add(A, x: np.ndarray, y: np.ndarray) -> None:
    """y += A x.

    Parameters
    ----------
    A : sparse matrix, shape (m, k)
    x : ndarray, shape (k,), float64
    y : ndarray, shape (m,), float64, in/out
    """
    if is_csr(A):
        _kernels().matvec_add(A.indptr, A.indices, A.data, x, y)
    else:
        y += A @ x


def residual(A, x: np.ndarray, b: np.ndarray) -> np.ndarray:
    """b - A x.

    Parameters
    ----------
    A : sparse matrix, shape (m, m)
    x, b : ndarray, shape (m,), float64

    Returns
    -------
    ndarray, shape (m,)
    """
    if not is_csr(A):
        return b - A @ x
    r = np.empty(len(b))
    _kernels().residual(A.indptr, A.indices, A.data, x, b, r)
    return r


def inverse_diagonal(A) -> np.ndarray:
    """1 / a_ii of a square CSR matrix (``csr_kernels.inverse_diagonal``).

    Parameters
    ----------
    A : csr_matrix, shape (m, m), float64

    Returns
    -------
    ndarray, shape (m,)
    """
    out = np.empty(A.shape[0])
    _kernels().inverse_diagonal(A.indptr, A.indices, A.data, out)
    return out


def matmat(A, B) -> sp.csr_matrix:
    """A B of two CSR matrices, in parallel over A's rows (``csr_kernels.matmat_count`` and
    ``matmat_fill``); other formats through SciPy.

    Parameters
    ----------
    A : sparse matrix, shape (m, k)
    B : sparse matrix, shape (k, n)

    Returns
    -------
    csr_matrix, shape (m, n)
        Column indices unsorted within a row.
    """
    if not (is_csr(A) and is_csr(B)):
        return sp.csr_matrix(A @ B)
    kernels = _kernels()
    chunks = 4 * kernels.threads()
    counts = np.empty(A.shape[0], np.int64)
    kernels.matmat_count(A.indptr, A.indices, B.indptr, B.indices, B.shape[1], chunks, counts)
    indptr = np.zeros(A.shape[0] + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices, data = np.empty(indptr[-1], np.int32), np.empty(indptr[-1])
    kernels.matmat_fill(A.indptr, A.indices, A.data, B.indptr, B.indices, B.data, B.shape[1], chunks, indptr,
                        indices, data)
    return sp.csr_matrix((data, indices, indptr), shape=(A.shape[0], B.shape[1]))


def abs_row_sums(A) -> np.ndarray:
    """sum_j |a_ij| of each row of a CSR matrix (``csr_kernels.abs_row_sums``).

    Parameters
    ----------
    A : csr_matrix, shape (m, k), float64

    Returns
    -------
    ndarray, shape (m,)
    """
    out = np.empty(A.shape[0])
    _kernels().abs_row_sums(A.indptr, A.indices, A.data, out)
    return out


def row_blocks(A, blocks: int) -> np.ndarray:
    """Cut the rows of a CSR A into ``blocks`` contiguous blocks of about equal numbers of
    entries: the blocks of :func:`gauss_seidel`, one per thread.

    Blocks of equal rows leave the work uneven where the rows are not: in the PPE of the
    212,652-particle 3D dam break (the particles in cell order, the water at one end of
    the range) the first half of the rows holds 34 % of the entries, and on 2 threads a
    forward sweep in blocks of equal rows took 11.6 ms against 9.5 ms in these, a backward
    one 12.1 against 9.4 ms (``python benchmarks/smoothing.py``, which prints both).

    Parameters
    ----------
    A : csr_matrix, shape (m, m)
    blocks : int
        >= 1.

    Returns
    -------
    starts : ndarray, shape (blocks + 1,), int64
        Block k holds the rows starts[k] <= i < starts[k + 1]: the first row whose entries
        begin at or past k nnz / blocks; starts[0] = 0, starts[blocks] = m.
    """
    if not (isinstance(blocks, (int, np.integer)) and blocks >= 1):
        raise ValueError(f"blocks = {blocks!r}: must be an integer >= 1 (row blocks of a Gauss-Seidel sweep)")
    starts = np.searchsorted(A.indptr, np.arange(blocks + 1) * (A.nnz / blocks)).astype(np.int64)
    starts[0], starts[-1] = 0, A.shape[0]
    return starts


def gauss_seidel(A, inv_diag: np.ndarray, x: np.ndarray, b: np.ndarray, starts: np.ndarray, backward: bool,
                 scratch: np.ndarray) -> None:
    """One Gauss-Seidel sweep on A x = b in row blocks, in place of x (``csr_kernels.gauss_seidel``).

    Parameters
    ----------
    A : csr_matrix, shape (m, m), float64
    inv_diag : ndarray, shape (m,)
        :func:`inverse_diagonal` of A.
    x : ndarray, shape (m,), in/out
    b : ndarray, shape (m,)
    starts : ndarray, shape (blocks + 1,), int64
        The blocks' first rows, then m (:func:`row_blocks`).
    backward : bool
    scratch : ndarray, shape (m,)
    """
    _kernels().gauss_seidel(A.indptr, A.indices, A.data, inv_diag, x, b, starts, backward, scratch)


def split_rows(A) -> tuple[np.ndarray, np.ndarray]:
    """Reorder the entries of each row of a CSR A in place, columns j <= i first, and take
    its inverse diagonal, in one pass (``csr_kernels.split_rows``).

    A is the same matrix after it, with unsorted indices.

    Parameters
    ----------
    A : csr_matrix, shape (m, m), float64

    Returns
    -------
    mid : ndarray, shape (m,), int64
        The first entry of row i with column j > i.
    inv_diag : ndarray, shape (m,)
        1 / a_ii, as :func:`inverse_diagonal`.
    """
    mid, inv_diag = np.empty(A.shape[0], np.int64), np.empty(A.shape[0])
    _kernels().split_rows(A.indptr, A.indices, A.data, mid, inv_diag)
    A.has_sorted_indices = False
    return mid, inv_diag


def gauss_seidel_from_zero(A, mid: np.ndarray, inv_diag: np.ndarray, b: np.ndarray, starts: np.ndarray,
                           x: np.ndarray, r: np.ndarray) -> None:
    """:func:`gauss_seidel` forward from x = 0, and r = b - A x, in one pass (``csr_kernels.gauss_seidel_from_zero``).

    Parameters
    ----------
    A : csr_matrix, shape (m, m), float64, its rows ordered by :func:`split_rows`
    mid : ndarray, shape (m,)
        From :func:`split_rows`.
    inv_diag : ndarray, shape (m,)
        From :func:`split_rows`.
    b : ndarray, shape (m,)
    starts : ndarray, shape (blocks + 1,), int64
        From :func:`row_blocks`.
    x, r : ndarray, shape (m,), out
    """
    _kernels().gauss_seidel_from_zero(A.indptr, A.indices, A.data, mid, inv_diag, b, starts, x, r)


def operator(A) -> spla.LinearOperator:
    """A as a LinearOperator whose products are :func:`matvec` (for SciPy's Krylov solvers).

    Parameters
    ----------
    A : sparse matrix, shape (m, k)

    Returns
    -------
    scipy.sparse.linalg.LinearOperator
    """
    return spla.LinearOperator(A.shape, matvec=lambda x: matvec(A, np.ravel(x)), dtype=A.dtype)
