"""Numba compile flags of the kernels (fluid particles, sparse rows), set in one place.

``njit`` compiles a kernel: parallel (``prange`` over destination particles or rows),
cached on disk, IEEE-strict arithmetic (``fastmath=False``) so that results do not
depend on the compiler's reassociation. ``njit_inline`` compiles the small scalar
helpers (the kernel function W of Eq 3) that the kernels call. ``U`` casts particle
and row indices read from arrays: Numba indexes with an unsigned integer without its
negative-index wraparound test, a compare and a select per access.
"""
import functools

import numba
import numpy as np

njit = functools.partial(numba.njit, parallel=True, cache=True, fastmath=False)
njit_inline = functools.partial(numba.njit, cache=True, fastmath=False, inline="always")
prange = numba.prange
U = np.uint64
