"""Cell-linked-list neighbour search kernels (the sums of Eqs 4-11 run over these lists).

Particles are binned into a regular grid of cells (a parallel counting sort by
cell); each particle then gathers the particles of the ``(2 reach + 1)^D`` cells
around its own that lie within the list radius. Lists have a fixed capacity per
particle; a kernel reports overflow and the orchestrator reallocates.

Cells are indexed ``(cx * dims[1] + cy) * dims[2] + cz`` with ``dims[2] = 1`` in 2D.
"""
import numba
import numpy as np

from .._jit import CHUNKS, U, njit, njit_inline, prange, spread

BAD_POSITION = 1
"""Status of :func:`bin_particles`: a position is NaN or infinite."""


def thread_count() -> int:
    """Number of threads the parallel kernels run on.

    Returns
    -------
    int
        Numba's current number of threads.
    """
    return numba.get_num_threads()


@njit_inline
def row3(a, i):
    """Row i of an (n, m) array, m <= 3, as three numbers (0 past m).

    The kernels sum a particle's vectors in local variables, which stay in registers:
    sums into ``out[i, d]`` go through memory, as ``out`` might overlap the inputs.
    """
    m = a.shape[1]
    return a[i, 0], (a[i, 1] if m > 1 else 0.0), (a[i, 2] if m > 2 else 0.0)


@njit_inline
def chunk(c, n):
    """Rows [lo, hi) of chunk ``spread(c)`` of the CHUNKS = 64 parts of n rows (``mpsfsi._jit``;
    the particle kernels loop ``for c in prange(CHUNKS)`` and keep scratch arrays per
    chunk, :func:`list_distances2`): each thread's share spans all rows. The
    solver's neighbour-list build of the 212,652-particle 3D set takes 0.347 s on two
    threads against 0.656 s on one (``python benchmarks/fluid_step.py``).
    """
    b = spread(c)
    return b * n // CHUNKS, (b + 1) * n // CHUNKS


@njit_inline
def list_distances2(x, nbr, cnt, i, out):
    """r_ij^2 (m2) over particle i's list into out[s], s < cnt[i].

    A loop of its own, apart from what the caller does with the distances: the
    position loads of many pairs then overlap (and a loop over ``out`` alone, such as
    the square roots and divisions of ``operator_kernels.list_weights``, vectorises).
    """
    y0, y1, y2 = row3(x, i)
    for s in range(U(cnt[i])):
        t0, t1, t2 = row3(x, U(nbr[i, s]))
        t0, t1, t2 = t0 - y0, t1 - y1, t2 - y2
        out[s] = t0 * t0 + t1 * t1 + t2 * t2

@njit_inline
def dist2(x, i, j):
    """Squared distance |r_j - r_i|^2 between particles i and j, m2."""
    d2 = 0.0
    for d in range(x.shape[1]):
        t = x[j, d] - x[i, d]
        d2 += t * t
    return d2


@njit
def bin_particles(x, lo, h, dims, nchunks, cell_of, cell_start, sorted_idx):
    """Sort particles by cell (stable counting sort in ``nchunks`` parallel chunks).

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    lo : ndarray, shape (D,), m
        Lowest corner of the grid.
    h : ndarray, shape (D,), m
        Cell sizes.
    dims : ndarray, shape (3,), int64
        Cells per axis (``dims[2] = 1`` in 2D). Positions outside the grid are
        clamped into its boundary cells.
    nchunks : int
        Number of chunks counted in parallel (see :func:`thread_count`).
    cell_of : ndarray, shape (n,), int64, out
        Cell of each particle.
    cell_start : ndarray, shape (ncell + 1,), int64, out
        Particles of cell c are ``sorted_idx[cell_start[c]:cell_start[c + 1]]``.
    sorted_idx : ndarray, shape (n,), int64, out
        Particle indices in cell order (ascending index within a cell).

    Returns
    -------
    status : int
        0, or BAD_POSITION if a position is not finite.
    """
    n, dim = x.shape
    ncell = dims[0] * dims[1] * dims[2]
    bad = 0
    for i in prange(n):
        c = 0
        for d in range(3):
            k = 0
            if d < dim:
                s = (x[i, d] - lo[d]) / h[d]
                if np.isfinite(s):
                    k = min(max(int(np.floor(s)), 0), dims[d] - 1)
                else:
                    bad += 1
            c = c * dims[d] + k
        cell_of[i] = c
    chunk = (n + nchunks - 1) // nchunks
    offset = np.zeros((nchunks, ncell), np.int64)
    for t in prange(nchunks):
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            offset[t, cell_of[i]] += 1
    total = 0
    for c in range(ncell):
        cell_start[c] = total
        for t in range(nchunks):
            m = offset[t, c]
            offset[t, c] = total
            total += m
    cell_start[ncell] = total
    for t in prange(nchunks):
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            c = cell_of[i]
            sorted_idx[offset[t, c]] = i
            offset[t, c] += 1
    return BAD_POSITION if bad > 0 else 0


@njit
def cells_near(cell_of, around, dims, reach, out):
    """Whether each particle's cell lies within ``reach`` cells, along every axis, of a cell
    that holds a particle of ``around``: a window of 2 reach + 1 cells slid along each
    axis in turn over the grid's flags.

    Parameters
    ----------
    cell_of : ndarray, shape (n,), int64
        Cell of each particle (:func:`bin_particles`).
    around : ndarray, shape (n,), bool
    dims : ndarray, shape (3,), int64
        Cells per axis (C order: the last axis is contiguous).
    reach : int
    out : ndarray, shape (n,), bool, out
    """
    ncell = dims[0] * dims[1] * dims[2]
    held = np.zeros(ncell, np.int32)
    for i in range(len(cell_of)):
        if around[i]:
            held[cell_of[i]] = 1
    strides = (dims[1] * dims[2], dims[2], 1)
    for axis in range(3):
        m = dims[axis]
        if m == 1:
            continue
        stride = strides[axis]
        near = np.zeros(ncell, np.int32)
        for line in prange(ncell // m):
            # the line's first cell: its index with the axis' digit 0
            base = (line // stride) * stride * m + line % stride
            inside = 0                                  # held cells in the window [t - reach, t + reach]
            for t in range(min(reach, m)):
                inside += held[base + t * stride]
            for t in range(m):
                if t + reach < m:
                    inside += held[base + (t + reach) * stride]
                if t - reach - 1 >= 0:
                    inside -= held[base + (t - reach - 1) * stride]
                near[base + t * stride] = 1 if inside > 0 else 0
        held = near
    for i in prange(len(cell_of)):
        out[i] = held[cell_of[i]] > 0


@njit
def build_neighbours(x, dims, reach, short_reach, cell_of, cell_start, sorted_idx, radius, short_radius, short,
                     listed, nbr, cnt):
    """Neighbour lists: for each particle i with ``listed[i]``, all j != i with
    |x_j - x_i| < radius (< short_radius where ``short[i]``); an empty list for the others.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    dims, cell_of, cell_start, sorted_idx
        The grid and the output of :func:`bin_particles`.
    reach, short_reach : int
        Cells searched on each side; the cell size times ``reach`` must be >= radius,
        times ``short_reach`` >= short_radius.
    radius, short_radius : float, m
    short : ndarray, shape (n,), bool
        The particles whose lists reach ``short_radius`` only, searched over
        ``short_reach`` cells (their list is a part of the full one, in the same order).
    listed : ndarray, shape (n,), bool
        The particles that get a list.
    nbr : ndarray, shape (n, capacity), int32, out
        ``nbr[i, :cnt[i]]`` are the neighbours of i, in cell order; capacity >= 1.
    cnt : ndarray, shape (n,), int32, out
        Number of neighbours (the true number, also when the list overflowed).

    Returns
    -------
    overflow : int
        Number of particles whose neighbours did not fit with a slot to spare (the
        kernel writes every candidate into the slot after the list); 0 if all fit.
    """
    n = x.shape[0]
    cap = nbr.shape[1]
    overflow = 0
    for ch in prange(CHUNKS):
        first, end = chunk(ch, n)
        for i in range(first, end):
            if not listed[i]:
                cnt[i] = 0
                continue
            r2, reach_i = (short_radius * short_radius, short_reach) if short[i] else (radius * radius, reach)
            c = cell_of[i]
            cz = c % dims[2]
            cy = (c // dims[2]) % dims[1]
            cx = c // (dims[1] * dims[2])
            # the searched cells along the last axis (z, or y in 2D) are consecutive in the
            # cell index: their particles are one run of sorted_idx
            if dims[2] > 1:
                mid_lo, mid_hi, run_c, run_n = max(cy - reach_i, 0), min(cy + reach_i + 1, dims[1]), cz, dims[2]
            else:
                mid_lo, mid_hi, run_c, run_n = 0, 1, cy, dims[1]
            lo, hi = max(run_c - reach_i, 0), min(run_c + reach_i + 1, run_n)
            y0, y1, y2 = row3(x, i)
            k = U(0)
            for ax in range(max(cx - reach_i, 0), min(cx + reach_i + 1, dims[0])):
                for ay in range(mid_lo, mid_hi):
                    base = (ax * dims[1] + ay) * dims[2]
                    for s in range(U(cell_start[base + lo]), U(cell_start[base + hi])):
                        j = U(sorted_idx[s])
                        t0, t1, t2 = row3(x, j)
                        t0, t1, t2 = t0 - y0, t1 - y1, t2 - y2
                        # every candidate is written and kept if near: no branch to mispredict
                        nbr[i, min(k, U(cap - 1))] = j
                        k += U(t0 * t0 + t1 * t1 + t2 * t2 < r2) & U(j != U(i))
            cnt[i] = k
            if k >= U(cap):                 # the last slot took the candidates after a full list
                overflow += 1
    return overflow


@njit
def nearest_distances2(x, nbr, cnt, rows, among, out):
    """out[k] = min_j |x_j - x_i|^2 (m2) over the neighbours j of particle i = rows[k] in its
    list with ``among[j]`` (mask, shape (n,)), inf where there is none."""
    for c in prange(CHUNKS):
        d2 = np.empty(nbr.shape[1])
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_distances2(x, nbr, cnt, i, d2)
            least = np.inf
            for s in range(U(cnt[i])):
                if among[U(nbr[i, s])]:
                    least = min(least, d2[s])
            out[k] = least


@njit
def restrict_neighbours(x, nbr, cnt, radius, out_nbr, out_cnt):
    """Sub-lists of the pairs closer than ``radius`` (a smaller radius than the lists').

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    nbr, cnt
        Neighbour lists of a larger radius (see :func:`build_neighbours`).
    radius : float, m
    out_nbr : ndarray, shape (n, capacity), int32, out
        Capacity >= 1.
    out_cnt : ndarray, shape (n,), int32, out

    Returns
    -------
    overflow : int
        Number of particles whose sub-list did not fit with a slot to spare; 0 if all fit.
    """
    n = x.shape[0]
    cap = out_nbr.shape[1]
    r2 = radius * radius
    overflow = 0
    for c in prange(CHUNKS):
        d2 = np.empty(nbr.shape[1])
        lo, hi = chunk(c, n)
        for i in range(lo, hi):
            list_distances2(x, nbr, cnt, i, d2)
            k = U(0)
            for s in range(U(cnt[i])):
                out_nbr[i, min(k, U(cap - 1))] = nbr[i, s]       # as in build_neighbours: no branch
                k += U(d2[s] < r2)
            out_cnt[i] = k
            if k >= U(cap):
                overflow += 1
    return overflow


@njit
def largest_displacement2(x, x_ref):
    """max_i |x_i - x_ref,i|^2 (m2), 0 for no particles, inf where a position is NaN:
    how far the fastest particle moved since the lists were built (one pass, no
    temporaries)."""
    largest = 0.0
    for i in prange(x.shape[0]):
        d2 = 0.0
        for d in range(x.shape[1]):
            t = x[i, d] - x_ref[i, d]
            d2 += t * t
        largest = max(largest, np.inf if np.isnan(d2) else d2)     # a max reduction
    return largest


@njit
def displacement_box2(x, x_ref):
    """A quarter of the squared diagonal (m2) of the bounding box of the displacements
    d_i = x_i - x_ref,i: a bound on max_ij |d_i - d_j|^2 / 4 (0 for no particles; NaN
    positions are not seen, :func:`largest_displacement2` finds them).

    A pair's distance changes by at most |d_i - d_j|. Water that moves one way beside walls
    at rest spreads its displacements over [0, d] along that way: the box's diagonal is
    then about d, half of the bound 2 max_i |d_i| that the largest displacement gives, and
    0 for a translation of all particles.
    """
    n = x.shape[0]
    box = np.empty((CHUNKS, 6))                 # per chunk: the low and high ends along each axis
    for c in prange(CHUNKS):
        a0 = a1 = a2 = np.inf
        b0 = b1 = b2 = -np.inf
        for i in range(c * n // CHUNKS, (c + 1) * n // CHUNKS):
            y0, y1, y2 = row3(x, i)
            z0, z1, z2 = row3(x_ref, i)
            t0, t1, t2 = y0 - z0, y1 - z1, y2 - z2      # 0 past the dimension
            a0, a1, a2 = (t0 if t0 < a0 else a0), (t1 if t1 < a1 else a1), (t2 if t2 < a2 else a2)
            b0, b1, b2 = (t0 if t0 > b0 else b0), (t1 if t1 > b1 else b1), (t2 if t2 > b2 else b2)
        box[c, 0], box[c, 1], box[c, 2], box[c, 3], box[c, 4], box[c, 5] = a0, a1, a2, b0, b1, b2
    if n == 0:
        return 0.0
    diagonal2 = 0.0
    for d in range(3):
        diagonal2 += (box[:, 3 + d].max() - box[:, d].min()) ** 2
    return 0.25 * diagonal2

