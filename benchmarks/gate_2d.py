"""2D elastic gate (``dambreak-gate``, preset ``coarse-2d``): wall time of the strongly
coupled steps and where it goes (prints, asserts nothing).

Runs the first ``--t-end`` seconds (default 0.03 s, 300 IQN-ILS steps) ``--repeat``
times after one untimed run that compiles the kernels, and prints the median wall
time, the coupling iterations per step and the seconds spent in the gate's Newton
solves. Two switches undo this library's choices for an A/B comparison:

- ``--full-newton``: refactorise the gate's tangent at every Newton iteration instead
  of keeping it over iterations and steps (modified Newton, ``contraction = 0.1``);
- ``--threaded-blas``: let OpenBLAS run its own threads beside Numba's during the run.

    python benchmarks/gate_2d.py [--t-end 0.03] [--repeat 3] [--full-newton] [--threaded-blas]
"""
import argparse
import contextlib
import statistics
import time

from cases.dambreak_gate import build_scene
from mpsfsi import runner, simulate
from mpsfsi.structure import nonlinear


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.03)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--full-newton", action="store_true")
    ap.add_argument("--threaded-blas", action="store_true")
    args = ap.parse_args()
    if args.full_newton:
        modified = nonlinear.newton

        def full(*a, **kw):
            return modified(*a, **{**kw, "solver": None, "contraction": 0.0})

        nonlinear.newton = full
    if args.threaded_blas:
        runner._blas_threads = lambda model: contextlib.nullcontext()
    simulate(build_scene("coarse-2d", t_end=0.003), progress=False)  # compile, not timed
    walls, result = [], None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        result = simulate(build_scene("coarse-2d", t_end=args.t_end), progress=False)
        walls.append(time.perf_counter() - t0)
    gate, coupling = result.timings["gate"], result.timings["coupling"]
    print(f"gate 2D coarse, {result.steps} steps to t = {args.t_end} s "
          f"(full Newton: {args.full_newton}, threaded BLAS: {args.threaded_blas})")
    print(f"  wall median {statistics.median(walls):.2f} s over {args.repeat} runs "
          f"({', '.join(f'{w:.2f}' for w in walls)})")
    print(f"  coupling iterations per step {coupling['iterations_mean']:.2f} (max {coupling['iterations_max']}, "
          f"stalled steps {coupling['stalled_steps']})")
    print(f"  gate Newton solves {gate['solve']:.2f} s, factorisations {gate['setup']:.2f} s (last run)")
    print(f"  C_ux at the end {result.probes['C_ux'][-1] * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
