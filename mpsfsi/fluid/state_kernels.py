"""Per-particle updates and checks of the particle state, in parallel over a subset.

The step moves the fluid particles, a subset ``rows`` of the arrays in cell order
(walls and ghosts interleaved): these kernels touch only ``rows``, without NumPy's
gather and scatter copies of ``x[rows] += ...``.
"""
import math

import numpy as np

from .._jit import U, njit, prange


@njit
def add_scaled(y, rows, w, c, a):
    """y_i += c w_i + a for every i in ``rows`` (a kick or a drift of the predictor, the
    collisions or the corrector of Eq 4).

    Parameters
    ----------
    y : ndarray, shape (n, D), in/out
    rows : ndarray of int
    w : ndarray, shape (n, D)
    c : float
    a : ndarray, shape (D,)
        Units of y.
    """
    dim = y.shape[1]
    for k in prange(len(rows)):
        i = U(rows[k])
        for d in range(dim):
            y[i, d] += c * w[i, d] + a[d]


@njit
def max_speed(v, rows):
    """max over i in ``rows`` of |v_i| (units of v; 0 for no rows)."""
    return row_norms(v, rows).max() if len(rows) else 0.0


@njit
def row_norms(a, rows):
    """|a_i| for every i in ``rows``: shape (len(rows),), units of a."""
    out = np.empty(len(rows))
    dim = a.shape[1]
    for k in prange(len(rows)):
        i = U(rows[k])
        s = 0.0
        for d in range(dim):
            s += a[i, d] * a[i, d]
        out[k] = math.sqrt(s)
    return out


@njit
def first_bad(x, v, p, lo, hi):
    """Index of the first particle with a non-finite x, v or p or an x outside [lo, hi]; -1 if none.

    Parameters
    ----------
    x, v : ndarray, shape (n, D)
    p : ndarray, shape (n,)
    lo, hi : ndarray, shape (D,), m
    """
    n, dim = x.shape
    bad = np.zeros(n, dtype=np.bool_)
    for k in prange(n):
        i = U(k)
        ok = math.isfinite(p[i])
        for d in range(dim):
            ok = ok and math.isfinite(v[i, d]) and lo[d] <= x[i, d] <= hi[d]
        bad[i] = not ok
    for k in range(n):
        if bad[k]:
            return k
    return -1
