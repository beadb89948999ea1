"""The PPE's smoothing kernels on a PPE in cache and one from memory (prints, asserts nothing).

Times, interleaved, the Gauss-Seidel sweeps of ``mpsfsi.sparse`` in one row block per
thread (forward; backward; in blocks of about equal entries, ``sparse.row_blocks``, as the
solver's, and in blocks of equal rows), the fused pre-smoothing from zero with its residual
(``gauss_seidel_from_zero``), the forward sweep followed by the residual, and one
product, on two PPEs: the 2D dam break of ``dambreak_2d.py`` after 30 steps (a matrix
that fits the cache) and the 3D dam break of ``fluid_step.py``'s 1e5-particle set after
3 steps (one that does not). Prints the minimum and the median of the repeats, ms.

    python benchmarks/smoothing.py [--repeat 300]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from dambreak_2d import dam_break
from fluid_step import dam_break_3d
from mpsfsi import csr_kernels, sparse
from mpsfsi.fluid import MPSParams, MPSSolver


def ppe_2d():
    solver = dam_break(1.0, 0.01, 0.2, {})
    for _ in range(30):
        solver.step()
    return solver.ppe_system


def ppe_3d():
    parts, l0 = dam_break_3d(100_000)
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=3))
    for _ in range(3):
        solver.step()
    return solver.ppe_system


def kernels(A, b, blocks):
    """The timed calls on A (its rows split at the diagonal) and b."""
    mid, inv_diag = sparse.split_rows(A)
    starts = sparse.row_blocks(A, blocks)
    equal_rows = np.arange(blocks + 1) * A.shape[0] // blocks
    x, r, scratch = np.zeros_like(b), np.empty_like(b), np.empty_like(b)

    def sweep_and_residual():
        x[:] = 0.0
        sparse.gauss_seidel(A, inv_diag, x, b, starts, False, scratch)
        sparse.residual(A, x, b)

    return {
        "forward sweep": lambda: sparse.gauss_seidel(A, inv_diag, x, b, starts, False, scratch),
        "backward sweep": lambda: sparse.gauss_seidel(A, inv_diag, x, b, starts, True, scratch),
        "forward, equal rows": lambda: sparse.gauss_seidel(A, inv_diag, x, b, equal_rows, False, scratch),
        "backward, equal rows": lambda: sparse.gauss_seidel(A, inv_diag, x, b, equal_rows, True, scratch),
        "fused pre-smoothing": lambda: sparse.gauss_seidel_from_zero(A, mid, inv_diag, b, starts, x, r),
        "sweep + residual": sweep_and_residual,
        "product": lambda: sparse.matvec(A, b, out=r),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=300, help="timed calls of each kernel (fewer in 3D)")
    args = ap.parse_args()
    blocks = csr_kernels.threads()
    for name, build, repeat in (("2D dam break", ppe_2d, args.repeat), ("3D dam break", ppe_3d, max(5, args.repeat // 10))):
        A, b = build()
        calls = kernels(A, b, blocks)
        times = {k: [] for k in calls}
        for call in calls.values():
            call()
        for _ in range(repeat):
            for k, call in calls.items():
                t0 = time.perf_counter()
                call()
                times[k].append(time.perf_counter() - t0)
        print(f"{name}: PPE of {A.shape[0]} rows, {A.nnz} entries ({A.nnz * 12 / 1e6:.0f} MB of CSR data, "
              f"{A.indptr[A.shape[0] // 2] / A.nnz:.0%} in the first half of the rows), {blocks} row blocks, "
              f"{repeat} repeats; min / median, ms")
        for k, t in times.items():
            print(f"  {k:<20} {np.min(t) * 1e3:8.3f} / {np.median(t) * 1e3:8.3f}")


if __name__ == "__main__":
    main()
