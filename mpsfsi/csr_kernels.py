"""Numba kernels of CSR sparse products and Gauss-Seidel sweeps, parallel over rows.

A CSR matrix enters as its three arrays: ``indptr`` (shape (m + 1,)), ``indices``
(column of each entry) and ``data`` (value of each entry), int32 or int64 indices.
The products gather over a row's entries and write only that row, so their results
do not depend on the number of threads.

Loop counters and indices are cast to unsigned integers (``U``): Numba then indexes
without its negative-index wraparound test, which otherwise costs a compare and a
select per entry and made a one-thread product slower than SciPy's. A row's sum runs
in two interleaved partial sums, whose additions do not wait on each other.
"""
import numba
import numpy as np

from ._jit import CHUNKS, U, njit, njit_inline, prange, spread


@njit_inline
def dot(indices, data, x, start, end):
    """sum_e data[e] x[indices[e]] over the entries start <= e < end, in two partial sums."""
    a = 0.0
    b = 0.0
    e = start
    while e + U(1) < end:
        a += data[e] * x[U(indices[e])]
        b += data[e + U(1)] * x[U(indices[e + U(1)])]
        e += U(2)
    if e < end:
        a += data[e] * x[U(indices[e])]
    return a + b


@njit_inline
def row_dot(indptr, indices, data, x, i):
    """sum_e data[e] x[indices[e]] over the entries e of row i."""
    return dot(indices, data, x, U(indptr[i]), U(indptr[i + U(1)]))


@njit_inline
def _pick(inside, outside, lo, width, j):
    """inside[j] for lo <= j < lo + width (unsigned: j < lo wraps above width), else outside[j]."""
    return inside[j] if j - lo < width else outside[j]


@njit_inline
def block_dot(indices, data, inside, outside, lo, width, start, end, reverse):
    """sum_e data[e] x_j, j = indices[e], over start <= e < end (from the end if ``reverse``):
    x = ``inside`` for the columns lo <= j < lo + width of a row block, ``outside`` for
    the others; four partial sums.

    A Gauss-Seidel row waits on the row before it, so the latency of its sum, a chain
    of additions, sets the sweep's pace: four partial sums shorten the chain. A backward
    sweep reads its rows from the end, so that the matrix streams in one direction,
    which the hardware prefetch follows. The two directions are written out: one loop
    with the entry index chosen per entry ran 1.2-1.4x slower (a scratch timing).
    """
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    if reverse:
        e = end
        while e >= start + U(4):
            e -= U(4)
            s0 += data[e + U(3)] * _pick(inside, outside, lo, width, U(indices[e + U(3)]))
            s1 += data[e + U(2)] * _pick(inside, outside, lo, width, U(indices[e + U(2)]))
            s2 += data[e + U(1)] * _pick(inside, outside, lo, width, U(indices[e + U(1)]))
            s3 += data[e] * _pick(inside, outside, lo, width, U(indices[e]))
        while e > start:
            e -= U(1)
            s0 += data[e] * _pick(inside, outside, lo, width, U(indices[e]))
    else:
        e = start
        while e + U(3) < end:
            s0 += data[e] * _pick(inside, outside, lo, width, U(indices[e]))
            s1 += data[e + U(1)] * _pick(inside, outside, lo, width, U(indices[e + U(1)]))
            s2 += data[e + U(2)] * _pick(inside, outside, lo, width, U(indices[e + U(2)]))
            s3 += data[e + U(3)] * _pick(inside, outside, lo, width, U(indices[e + U(3)]))
            e += U(4)
        while e < end:
            s0 += data[e] * _pick(inside, outside, lo, width, U(indices[e]))
            e += U(1)
    return (s0 + s1) + (s2 + s3)


@njit
def matvec(indptr, indices, data, x, y):
    """y = A x.

    Parameters
    ----------
    indptr, indices, data : CSR arrays of A, shape (m, k)
    x : ndarray, shape (k,)
    y : ndarray, shape (m,), out
    """
    for c in prange(SUM_CHUNKS):
        lo, hi = _sum_chunk(spread(c), len(y))
        for i in range(lo, hi):
            y[i] = row_dot(indptr, indices, data, x, i)


@njit
def matvec_add(indptr, indices, data, x, y):
    """y += A x (shapes as in :func:`matvec`; y in/out)."""
    for c in prange(SUM_CHUNKS):
        lo, hi = _sum_chunk(spread(c), len(y))
        for i in range(lo, hi):
            y[i] += row_dot(indptr, indices, data, x, i)


@njit
def residual(indptr, indices, data, x, b, r):
    """r = b - A x for a square A (x, b, r of shape (m,); r out)."""
    for c in prange(SUM_CHUNKS):
        lo, hi = _sum_chunk(spread(c), len(r))
        for i in range(lo, hi):
            r[i] = b[i] - row_dot(indptr, indices, data, x, i)


SUM_CHUNKS = CHUNKS
"""Row chunks of the products and dot products below, taken in the order of
``mpsfsi._jit.spread`` (each thread's share spans all rows, so that PPE rows of the water
at one end do not load one thread); a dot product sums each chunk's part, then the chunks
in order, so that it does not depend on the number of threads."""


@njit_inline
def _sum_chunk(c, n):
    """Indices [lo, hi) of chunk c of n entries (unsigned)."""
    return U(c * n // SUM_CHUNKS), U((c + 1) * n // SUM_CHUNKS)


@njit_inline
def _in_order(partial):
    """The sum of ``partial`` from its first entry to its last (a ``range`` loop: ``partial.sum()``
    in a parallel kernel would be a parallel reduction, whose order depends on the threads)."""
    total = 0.0
    for c in range(len(partial)):
        total += partial[c]
    return total


@njit
def matvec_dot(indptr, indices, data, x, y):
    """y = A x, and return x . y (x, y of shape (m,) for a square A; y out)."""
    partial = np.zeros(SUM_CHUNKS)
    for c in prange(SUM_CHUNKS):
        s, k = 0.0, spread(c)
        lo, hi = _sum_chunk(k, len(y))
        for i in range(lo, hi):
            y[i] = row_dot(indptr, indices, data, x, i)
            s += x[i] * y[i]
        partial[k] = s
    return _in_order(partial)


@njit
def cg_update(x, r, p, q, alpha):
    """x += alpha p, r -= alpha q, and return r . r (the step of conjugate gradients)."""
    partial = np.zeros(SUM_CHUNKS)
    for c in prange(SUM_CHUNKS):
        s = 0.0
        lo, hi = _sum_chunk(c, len(x))
        for i in range(lo, hi):
            x[i] += alpha * p[i]
            r[i] -= alpha * q[i]
            s += r[i] * r[i]
        partial[c] = s
    return _in_order(partial)


@njit
def vector_dot(x, y):
    """x . y, summed in chunks, then the chunks in order (independent of the thread count)."""
    partial = np.zeros(SUM_CHUNKS)
    for c in prange(SUM_CHUNKS):
        s = 0.0
        lo, hi = _sum_chunk(c, len(x))
        for i in range(lo, hi):
            s += x[i] * y[i]
        partial[c] = s
    return _in_order(partial)


@njit
def cg_direction(z, p, beta):
    """p = z + beta p (the next search direction of conjugate gradients)."""
    for i in prange(len(p)):
        p[i] = z[i] + beta * p[i]


@njit
def inverse_diagonal(indptr, indices, data, out):
    """out_i = 1 / a_ii for a square A (the sum of row i's entries in column i; inf where none)."""
    for i in prange(len(out)):
        d = 0.0
        for e in range(U(indptr[i]), U(indptr[i + 1])):
            if U(indices[e]) == U(i):
                d += data[e]
        out[i] = 1.0 / d if d != 0.0 else np.inf


@njit
def abs_row_sums(indptr, indices, data, out):
    """out_i = sum_j |a_ij| (shape (m,), out)."""
    for i in prange(len(out)):
        s = 0.0
        for e in range(U(indptr[i]), U(indptr[i + 1])):
            s += abs(data[e])
        out[i] = s


@njit
def gauss_seidel(indptr, indices, data, inv_diag, x, b, starts, backward, x_old):
    """One Gauss-Seidel sweep for A x = b in row blocks, the blocks in parallel.

    Block k holds the rows starts[k] <= i < starts[k + 1] (``sparse.row_blocks``: about
    equal numbers of entries, so that the threads share the work evenly). Within a block
    the sweep is Gauss-Seidel in row order (reversed if ``backward``); entries that
    couple to another block take x from before the sweep (block Jacobi between the
    blocks, "hybrid" Gauss-Seidel):

        x <- x + (D + L_b)^-1 (b - A x)      (forward; D + U_b backward)

    with D the diagonal and L_b (U_b) the strictly lower (upper) part of A inside the
    blocks. For symmetric A, U_b = L_b^T: a forward sweep before a coarse correction
    and a backward sweep after it give a symmetric V-cycle. With one block it is
    the classical sweep. The result depends on the blocks, not on the thread count.

    Parameters
    ----------
    indptr, indices, data : CSR arrays of A, shape (m, m)
    inv_diag : ndarray, shape (m,)
        1 / a_ii.
    x : ndarray, shape (m,), in/out
    b : ndarray, shape (m,)
    starts : ndarray, shape (blocks + 1,), int64
        First row of each block, then m (non-decreasing, from 0).
    backward : bool
    x_old : ndarray, shape (m,), scratch
    """
    for i in prange(len(x)):
        x_old[i] = x[i]
    for blk in prange(len(starts) - 1):
        lo = U(starts[blk])
        width = U(starts[blk + 1]) - lo
        for step in range(width):
            i = lo + width - U(1) - step if backward else lo + step
            s = block_dot(indices, data, x, x_old, lo, width, U(indptr[i]), U(indptr[i + U(1)]), backward)
            x[i] += (b[i] - s) * inv_diag[i]


@njit_inline
def _partition(indices, data, first, last, i):
    """Swap a row's entries first <= e < last so that those with column j <= i come first."""
    a, b = first, last - U(1)
    while True:
        while a <= b and U(indices[a]) <= i:
            a += U(1)
        while a <= b and U(indices[b]) > i:
            b -= U(1)
        if a >= b:
            return
        indices[a], indices[b] = indices[b], indices[a]
        data[a], data[b] = data[b], data[a]
        a += U(1)
        b -= U(1)


@njit
def split_rows(indptr, indices, data, mid, inv_diag):
    """Reorder each row's entries in place, columns j <= i first and j > i after (the matrix is
    unchanged), and take its inverse diagonal.

    mid[i] (shape (m,), out) is the first entry of row i with j > i; inv_diag[i] (shape (m,),
    out) is 1 / a_ii, the sum of the row's entries in column i (inf where none). A row
    already in that order (a sorted row, or the PPE's, diagonal first) is only read: its
    entries j <= i are counted and checked to come first, in integer loops that
    vectorise, and a single diagonal entry in first place is read directly.
    """
    for i in prange(len(mid)):
        first, last, iu = U(indptr[i]), U(indptr[i + 1]), U(i)
        low = U(0)
        diagonals = U(0)
        for e in range(first, last):
            if U(indices[e]) <= iu:
                low += U(1)
            if U(indices[e]) == iu:
                diagonals += U(1)
        late = U(0)
        for e in range(first, first + low):
            if U(indices[e]) > iu:
                late += U(1)
        if late > U(0):
            _partition(indices, data, first, last, iu)
        if diagonals == U(1) and U(indices[first]) == iu:
            d = data[first]
        else:
            d = 0.0
            for e in range(first, first + low):
                if U(indices[e]) == iu:
                    d += data[e]
        mid[i] = first + low
        inv_diag[i] = 1.0 / d if d != 0.0 else np.inf


@njit
def gauss_seidel_from_zero(indptr, indices, data, mid, inv_diag, b, starts, x, r):
    """The forward sweep of :func:`gauss_seidel` from x = 0, and its residual r = b - A x.

    From x = 0 the sweep is x = (D + L_b)^-1 b: row i reads only its entries j < i in
    its block, the first part of the rows :func:`split_rows` ordered (``mid``). The
    residual is then b - A x = -(A - D - L_b) x: the entries j > i and those of the
    earlier blocks. Together one pass over the matrix instead of a sweep and a product.

    Parameters
    ----------
    indptr, indices, data : CSR arrays of A, shape (m, m), rows ordered by :func:`split_rows`
    mid : ndarray, shape (m,)
        From :func:`split_rows`.
    inv_diag : ndarray, shape (m,)
        1 / a_ii.
    b : ndarray, shape (m,)
    starts : ndarray, shape (blocks + 1,), int64
        The row blocks, as in :func:`gauss_seidel`.
    x, r : ndarray, shape (m,), out
    """
    for blk in prange(len(starts) - 1):
        lo = U(starts[blk])
        for i in range(lo, U(starts[blk + 1])):
            s = b[i]
            for e in range(U(indptr[i]), U(mid[i])):
                j = U(indices[e])
                if lo <= j < i:
                    s -= data[e] * x[j]
            x[i] = s * inv_diag[i]
    for blk in prange(len(starts) - 1):
        lo = U(starts[blk])
        for i in range(lo, U(starts[blk + 1])):
            s = 0.0
            for e in range(U(indptr[i]), U(mid[i])):   # the row in storage order, for the prefetch
                j = U(indices[e])
                if j < lo:
                    s += data[e] * x[j]
            r[i] = -(s + dot(indices, data, x, U(mid[i]), U(indptr[i + U(1)])))


@njit
def matmat_count(a_indptr, a_indices, b_indptr, b_indices, b_cols, chunks, counts):
    """Entries of each row of C = A B (Gustavson's row-by-row product): counts, shape (m,), out.

    The rows run in ``chunks`` contiguous chunks in parallel, each with its own marker of
    the columns seen (``b_cols`` entries); a row's result does not depend on the chunks.
    """
    m = len(counts)
    for c in prange(chunks):
        seen = np.full(b_cols, -1, np.int64)
        for i in range(c * m // chunks, (c + 1) * m // chunks):
            k = 0
            for e in range(U(a_indptr[i]), U(a_indptr[i + 1])):
                j = U(a_indices[e])
                for f in range(U(b_indptr[j]), U(b_indptr[j + U(1)])):
                    col = U(b_indices[f])
                    if seen[col] != i:
                        seen[col] = i
                        k += 1
            counts[i] = k


@njit
def matmat_fill(a_indptr, a_indices, a_data, b_indptr, b_indices, b_data, b_cols, chunks, indptr, indices, data):
    """Columns and values of C = A B into the rows ``indptr`` from :func:`matmat_count`
    (indices, data out; columns in the order they first appear in a row)."""
    m = len(indptr) - 1
    for c in prange(chunks):
        at = np.full(b_cols, -1, np.int64)              # entry of the column in the current row
        for i in range(c * m // chunks, (c + 1) * m // chunks):
            start = indptr[i]
            k = start
            for e in range(U(a_indptr[i]), U(a_indptr[i + 1])):
                j = U(a_indices[e])
                v = a_data[e]
                for f in range(U(b_indptr[j]), U(b_indptr[j + U(1)])):
                    col = U(b_indices[f])
                    if at[col] < start:                 # not yet in row i (earlier rows lie below start)
                        at[col] = k
                        indices[k] = col
                        data[k] = v * b_data[f]
                        k += 1
                    else:
                        data[at[col]] += v * b_data[f]


def threads() -> int:
    """Numba's thread count: the row blocks that keep every thread busy in :func:`gauss_seidel`.

    Returns
    -------
    int
    """
    return numba.get_num_threads()
