"""Numba compile flags of the kernels (fluid particles, sparse rows), set in one place.

``njit`` compiles a kernel: parallel (``prange`` over destination particles or rows),
cached on disk, IEEE-strict arithmetic (``fastmath=False``) so that results do not
depend on the compiler's reassociation. ``njit_inline`` compiles the small scalar
helpers (the kernel function W of Eq 3) that the kernels call; ``njit_serial`` the
drivers that only call kernels (a solve's loop), whose own code has no parallel loop.
``U`` casts particle and row indices read from arrays: Numba indexes with an unsigned
integer without its negative-index wraparound test, a compare and a select per access.
``spread`` orders the 64 row chunks of a kernel's ``prange`` so that every thread's
share spans all rows.
"""
import functools

import numba
import numpy as np

njit = functools.partial(numba.njit, parallel=True, cache=True, fastmath=False)
njit_inline = functools.partial(numba.njit, cache=True, fastmath=False, inline="always")
njit_serial = functools.partial(numba.njit, cache=True, fastmath=False)
prange = numba.prange
U = np.uint64


CHUNKS = 64
"""Row chunks of the parallel kernels' ``prange`` loops (the particle kernels' and the sparse
products'), taken in the order of :func:`spread`, which is written for 64."""


@njit_inline
def spread(c):
    """Chunk c of CHUNKS = 64 with its 6 bits reversed: the chunk that the c-th iteration
    of a ``prange`` over the row chunks takes.

    Numba gives each thread an equal, contiguous share of a prange's iterations; in this
    order each share takes chunks from all over the rows (with two threads, the even and
    the odd ones). The particles are stored in cell order, so that in a dam break the
    water (the costly rows, and the PPE's full ones) fills one end of the range: with
    contiguous shares one thread did most of the work. A row's result and the order of
    the chunks' partial sums do not depend on it.
    """
    return ((c & 1) << 5) | ((c & 2) << 3) | ((c & 4) << 1) | ((c & 8) >> 1) | ((c & 16) >> 3) | ((c & 32) >> 5)
