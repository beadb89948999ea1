"""Time per MPS step of 3D dam-break particle sets, split by phase (prints tables, asserts nothing).

A water column L x 2L x L in a tank 4L x 2.5L x L (one wall + two ghost layers), with
L / l0 chosen for about 2e4 and 1e5 fluid particles (5e5 with --large). For each set:
median time per phase over several steps (one step of each set in turn, so that a slow
spell of the machine slows them all), particle-steps per second, PPE iterations; then
the log-log slope of step time vs N (all particles, the fluid ones, the PPE rows: the
tank's walls and ghosts, which cost less than the fluid, are a smaller share of a
larger set), the number-density pass (Eqs 9, 11) at
r_e = 4.01 l0 in ns per particle-neighbour interaction on the largest set, the SpMV
memory bandwidth of the PPE matrix (the solver's parallel product, ``mpsfsi.sparse``,
and SciPy's) against a NumPy copy measured in the same run, AMG-CG (with the
coarsening's strength threshold ``ppe.STRONG_WEIGHT`` / n0, with the weights W = 0.5
and 1.0 in its place and with 0; time with the set-up, and the set-up alone) vs
Jacobi-CG on one PPE, one build of the neighbour lists for each search reach (the
phase times are those of steps from rest, which rarely rebuild them), and one V-cycle
through PyAMG's ``aspreconditioner``, ``mpsfsi.amg.VCycle`` with PyAMG's sweeps, with the
row-block sweeps, and packed for the Numba CG (``VCycle.packed``, the solver's). BLAS runs one thread, as in the solver's step.

    python benchmarks/fluid_step.py [--large] [--steps 5]
"""
import argparse
import time

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from mpsfsi import csr_kernels, sparse
from mpsfsi.amg import VCycle
from mpsfsi.fluid import MPSParams, MPSSolver, Particles, box_tank, fluid_block, ppe
from mpsfsi.fluid import operator_kernels as ok
from mpsfsi.fluid.neighbours import NeighbourList
from mpsfsi.fluid.particles import FLUID

PHASES = ("neighbours", "density", "ppe_assembly", "ppe_solve", "rest")


def dam_break_3d(n_fluid: int, L: float = 0.2):
    m = max(2, 2 * round((n_fluid / 2) ** (1 / 3) / 2))     # even, so that 2.5 L is whole in l0
    l0 = L / m
    tank = ((0.0, 0.0, 0.0), (4 * L, 2.5 * L, L))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0, 0), (L, 2 * L, L), l0, tank=tank))
    return parts, l0


def median_of(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def copy_bandwidth(nbytes=400_000_000):
    a = np.ones(nbytes // 8)
    b = np.empty_like(a)
    return 2 * a.nbytes / median_of(lambda: np.copyto(b, a), 5)       # read + write


def spmv_bandwidth(A, product):
    x = np.ones(A.shape[1])
    t = median_of(lambda: product(A, x), 10)
    nbytes = A.data.nbytes + A.indices.nbytes + A.indptr.nbytes + 2 * x.nbytes
    return nbytes / t, t


def density_pass(solver):
    """Median time of the number-density and asymmetry pass (Eqs 9, 11) at r_e = re_lap l0 over
    lists of exactly that radius, the particles in cell order; and the interactions it sums."""
    P, x = solver.params, solver.particles.x
    re = P.re_lap * P.l0
    nl = NeighbourList(x.min(0) - P.l0, x.max(0) + P.l0, re)
    nl.build(x)
    x = np.ascontiguousarray(x[nl.cell_order])
    nl.build(x)
    fluid = solver.particles.kind[nl.cell_order] == FLUID
    n_out, f_out, fw_out = np.empty(len(x)), np.empty_like(x), np.empty_like(x)
    rows = np.arange(len(x))
    t = median_of(lambda: ok.density_and_asymmetry(x, nl.nbr, nl.cnt, rows, fluid, re, P.dim / solver.lap.n0,
                                                   n_out, f_out, fw_out), 5)
    return t, int(nl.cnt.sum())


def list_builds(solver, reaches=(1, 2, 3)):
    """Median time of one build of the solver's neighbour lists (its radius and skin, its
    particles in their order, full lists for all) with cells 1 / reach of the list radius
    wide, for each reach; and of the solver's own build (short lists for the ghosts, none
    far from the water) on all threads and on one."""
    nl, x = solver._list, solver._x
    hi = nl.lo + nl.h * nl.dims[:x.shape[1]]
    times = {}
    for reach in reaches:
        lists = NeighbourList(nl.lo, hi, nl.radius, nl.skin, reach)
        lists.build(x)                                  # compilation, capacity
        times[f"reach {reach}"] = median_of(lambda: lists.build(x), 7)
    times["the solver's"] = median_of(lambda: solver.build_lists(x), 7)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    times["the solver's on 1 thread"] = median_of(lambda: solver.build_lists(x), 7)
    numba.set_num_threads(threads)
    return times


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--large", action="store_true", help="also run the 5e5-particle set")
    ap.add_argument("--steps", type=int, default=5, help="timed steps per set (after one warm-up step)")
    args = ap.parse_args()
    sizes = [20_000, 100_000] + ([500_000] if args.large else [])
    sets = []
    for n_fluid in sizes:
        parts, l0 = dam_break_3d(n_fluid)
        solver = MPSSolver(parts, MPSParams(l0=l0, dim=3))
        solver.step()                                   # warm-up: compilation, first list
        sets.append((parts, l0, solver, []))
    for _ in range(args.steps):                         # interleaved: a slow spell of the machine hits every set
        for parts, l0, solver, infos in sets:
            infos.append(solver.step())
    print(f"{'N total':>9} {'N fluid':>8} {'l0 (m)':>8} " + " ".join(f"{p:>12}" for p in PHASES)
          + f" {'step (s)':>9} {'PPE it':>6} {'part-steps/s':>12}")
    rows = []
    for parts, l0, solver, infos in sets:
        phase = {p: np.median([i["timings"][p] for i in infos]) for p in PHASES}
        total = float(np.median([sum(i["timings"].values()) for i in infos]))
        its = int(np.median([i["ppe_iterations"] for i in infos]))
        rows.append((parts.n, parts.count(FLUID), len(solver.ppe_rows), total))
        print(f"{parts.n:>9} {parts.count(FLUID):>8} {l0:>8.4f} " + " ".join(f"{phase[p]:>12.3f}" for p in PHASES)
              + f" {total:>9.3f} {its:>6} {parts.n / total:>12.3g}")
    last = sets[-1][2]
    if len(rows) > 1:
        n_total, n_fluid, n_rows, t = np.log(np.array(rows)).T
        print("\nlog-log slope of step time vs N (all particles): "
              f"{np.polyfit(n_total, t, 1)[0]:.2f}; vs the fluid particles: {np.polyfit(n_fluid, t, 1)[0]:.2f}; "
              f"vs the PPE rows: {np.polyfit(n_rows, t, 1)[0]:.2f} (the tank's wall and ghost layers are a "
              "smaller share of a larger set: a time proportional to the fluid particles would give "
              f"{np.polyfit(n_total, n_fluid, 1)[0]:.2f} against all particles)")
    builds = list_builds(last)
    print(f"\none build of the step's neighbour lists ({last.particles.n} particles, radius "
          f"{last.params.re_lap} + skin {last.params.skin} l0), cells 1 / reach of it wide: "
          + ", ".join(f"{name} {t:.3f} s" for name, t in builds.items())
          + f" (the solver's reach: {last._list.reach}); a list serves until two particles may have moved by "
          "skin relative to each other")
    t_density, pairs = density_pass(last)
    print(f"\nnumber density at r_e = {last.params.re_lap} l0 ({last.particles.n} particles, {pairs / last.particles.n:.0f} "
          f"neighbours each): {t_density * 1e3:.1f} ms, {t_density / pairs * 1e9:.2f} ns per interaction")
    A, b = last.ppe_system
    copy = copy_bandwidth()
    print(f"\nPPE matrix {A.shape[0]} rows, {A.nnz} nonzeros ({A.nnz / A.shape[0]:.0f} per row); "
          f"NumPy copy {copy / 1e9:.1f} GB/s")
    for name, product in (("mpsfsi.sparse", sparse.matvec), ("SciPy", lambda A, x: A @ x)):
        bw, t_spmv = spmv_bandwidth(A, product)
        print(f"SpMV, {name}: {t_spmv * 1e3:.1f} ms, {bw / 1e9:.1f} GB/s ({bw / copy:.0%} of copy)")
    print(f"\n{'solver':>16} {'iterations':>10} {'time (s)':>9} {'set-up (s)':>10} {'residual':>9}  AMG levels (rows)")
    n0 = last.lap.n0
    theta = ppe.amg_strength(n0)
    for name, method, t in (("amg", "amg", theta), ("amg W = 0.5", "amg", 0.5 / n0), ("amg W = 1.0", "amg", 1.0 / n0),
                            ("amg theta = 0", "amg", 0.0), ("jacobi", "jacobi", theta)):
        t0 = time.perf_counter()
        res = ppe.solve(A, b, method, tol=1e-8, maxiter=5000, theta=t)
        elapsed = time.perf_counter() - t0
        setup, levels = "", ""
        if method == "amg":
            t0 = time.perf_counter()
            ml = ppe.amg_hierarchy(A, t)
            setup = f"{time.perf_counter() - t0:.2f}"
            levels = " ".join(str(level.A.shape[0]) for level in ml.levels)
        print(f"{name:>16} {res.iterations:>10} {elapsed:>9.2f} {setup:>10} {res.residual:>9.1e}  {levels}")
    ml = ppe.amg_hierarchy(A, theta)
    blocks = csr_kernels.threads()
    for name, apply in (("PyAMG's aspreconditioner", ml.aspreconditioner(cycle="V").matvec),
                        ("mpsfsi.amg.VCycle, PyAMG's sweeps", VCycle(ml).operator().matvec),
                        (f"mpsfsi.amg.VCycle, {blocks} row blocks", VCycle(ml, blocks=blocks).operator().matvec),
                        ("the same packed, in Numba (the solver's)", VCycle(ml, blocks=blocks).packed().apply)):
        print(f"one V-cycle, {name}: {median_of(lambda: apply(b), 10) * 1e3:.1f} ms")


if __name__ == "__main__":
    with threadpool_limits(limits=1, user_api="blas"):
        main()
