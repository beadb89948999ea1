"""One PPE solve of the 2D dam break, small to mid-sized: time per solve and per V-cycle (prints, asserts nothing).

Koshizuka & Oka's column (``benchmarks/dambreak_2d.py``'s fluid, L = 0.146 m) at
l0 = L / N for each N given, after ``--steps`` steps from rest; then its last PPE is
solved again from p = 0 to the solver's tolerance by AMG-CG (the whole solve one Numba
call, ``krylov.cg`` with ``VCycle.packed``) and by Jacobi-CG, ``--repeat`` times each,
with the hierarchy built once: the median time per solve and per iteration, and of one
V-cycle alone; and the dense inverse of its coarsest level that a packed cycle keeps
(``amg.dense_inverse``, by Cholesky factors) against the pseudo-inverse (an SVD), each
taken once per AMG build (median of --repeat / 10 + 1). The small PPEs (L/20: about
1,000 rows) are those of the 2D gate (``mpsfsi run``), where the time between kernel
calls counted most; L/100 has the rows of the 2D speed case (20,000 fluid particles).

    python benchmarks/ppe_solve.py [--n 20 40 100] [--steps 30] [--repeat 50]
"""
import argparse

import scipy.linalg
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from dambreak_2d import dam_break
from fluid_step import median_of
from mpsfsi import krylov, krylov_kernels
from mpsfsi.amg import PackedCycle, dense_inverse
from mpsfsi.fluid import ppe


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[20, 40, 100], help="L / l0 of each column")
    ap.add_argument("--steps", type=int, default=30, help="steps from rest before the PPE is taken")
    ap.add_argument("--repeat", type=int, default=50, help="timed solves (and 20 x as many cycles)")
    args = ap.parse_args()
    L = 0.146
    print(f"{'L/l0':>5} {'rows':>7} {'entries':>8}  {'AMG levels (rows)':<20} {'solver':>7} {'it':>4} "
          f"{'per solve (us)':>14} {'per it (us)':>11} {'V-cycle (us)':>12}")
    inverses = []
    for n in args.n:
        solver = dam_break(L, L / n, 0.2, {})
        for _ in range(args.steps):
            solver.step()
        A, b = solver.ppe_system
        A = A.copy()
        cycle = ppe._amg(A.copy(), ppe.amg_strength(solver.lap.n0))
        levels = " ".join(str(level.A.shape[0]) for level in cycle.ml.levels)
        tol = solver.params.ppe_tol
        jacobi = PackedCycle.direct(sp.diags(A.diagonal(), format="csr"))
        M = cycle.packed(A)
        M.apply(b)                                      # compilation
        t_cycle = median_of(lambda: krylov_kernels.vcycle(M.fine, M.coarse, M.coarsest, M.work), 20 * args.repeat)
        for name, solve in (("amg", lambda: krylov.cg(A, b, None, cycle.packed(A), tol, 1000)),
                            ("jacobi", lambda: krylov.cg(A, b, None, jacobi, tol, 5000))):
            its = solve().iterations                    # and compilation
            t = median_of(solve, args.repeat)
            print(f"{n:>5} {A.shape[0]:>7} {A.nnz:>8}  {levels:<20} {name:>7} {its:>4} {t * 1e6:>14.0f} "
                  f"{t / its * 1e6:>11.1f} {t_cycle * 1e6 if name == 'amg' else float('nan'):>12.1f}")
        coarsest = cycle.ml.levels[-1].A.toarray()
        inverses.append((n, len(coarsest), *(median_of(lambda: f(coarsest), args.repeat // 10 + 1)
                                              for f in (dense_inverse, scipy.linalg.pinv))))
    print(f"\n{'L/l0':>5} {'coarsest rows':>13} {'Cholesky inverse (ms)':>22} {'pseudo-inverse (ms)':>20}")
    for n, rows, t_chol, t_pinv in inverses:
        print(f"{n:>5} {rows:>13} {t_chol * 1e3:>22.2f} {t_pinv * 1e3:>20.2f}")


if __name__ == "__main__":
    with threadpool_limits(limits=1, user_api="blas"):
        main()
