"""Assembly of the PPE matrix (Eqs 6 and 8) as CSR, in two passes (count, then fill).

Row k belongs to particle ``rows[k]``, an unknown of the PPE (a fluid or wall
particle off the free surface). Its equation is the negated Laplacian of Eq 6,

    a_kk = shift + sum_j c W(r_ij),  a_kl = -c W(r_ij) for j = rows[l],

over the neighbours j that are PPE members (ghost particles take no part), with
c = 2 D / (lambda n0). Free-surface neighbours (p = 0, Dirichlet) add to the
diagonal only, so the matrix is symmetric; the diagonal ``shift`` (artificial
compressibility) makes it positive definite even for a region without free surface.
"""
import numpy as np

from ._jit import njit, prange
from .operator_kernels import weight

NOT_FINITE = 1
"""Status of :func:`fill_matrix`: a matrix entry is NaN or infinite."""


@njit
def count_entries(x, nbr, cnt, rows, row_of, re, counts):
    """Entries per matrix row (the diagonal plus one per unknown neighbour within re).

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    nbr, cnt : neighbour lists (int32)
    rows : ndarray, shape (m,), int64
        Particle of each row.
    row_of : ndarray, shape (n,), int64
        Row of each particle, -1 if not an unknown.
    re : float, m
        Laplacian radius.
    counts : ndarray, shape (m,), int64, out
    """
    dim = x.shape[1]
    for k in prange(len(rows)):
        i = rows[k]
        c = 1
        for s in range(cnt[i]):
            j = nbr[i, s]
            if row_of[j] < 0:
                continue
            r2 = 0.0
            for d in range(dim):
                r2 += (x[j, d] - x[i, d]) ** 2
            if weight(np.sqrt(r2), re) > 0.0:   # the same test as in fill_matrix
                c += 1
        counts[k] = c


@njit
def fill_matrix(x, nbr, cnt, rows, row_of, member, re, coef, shift, indptr, indices, data):
    """Fill the CSR arrays whose row pointers ``indptr`` come from :func:`count_entries`.

    Parameters
    ----------
    x, nbr, cnt, rows, row_of, re
        See :func:`count_entries`.
    member : ndarray, shape (n,), bool
        PPE members (fluid and wall particles, on the free surface or not).
    coef : float, 1/m2
        2 D / (lambda n0) of Eq 6.
    shift : float, 1/m2
        Added to every diagonal entry.
    indptr : ndarray, shape (m + 1,), int64
    indices : ndarray, shape (nnz,), int32, out
        Column indices; the diagonal comes first in each row.
    data : ndarray, shape (nnz,), 1/m2, out

    Returns
    -------
    status : int
        0, or NOT_FINITE if an entry is not finite.
    """
    dim = x.shape[1]
    bad = 0
    for k in prange(len(rows)):
        i = rows[k]
        pos = indptr[k] + 1
        diag = shift
        for s in range(cnt[i]):
            j = nbr[i, s]
            if not member[j]:
                continue
            r2 = 0.0
            for d in range(dim):
                r2 += (x[j, d] - x[i, d]) ** 2
            w = weight(np.sqrt(r2), re)
            if w > 0.0:
                w *= coef
                diag += w
                if row_of[j] >= 0:
                    indices[pos] = row_of[j]
                    data[pos] = -w
                    pos += 1
        indices[indptr[k]] = k
        data[indptr[k]] = diag
        if not np.isfinite(diag):
            bad += 1
    return NOT_FINITE if bad > 0 else 0
