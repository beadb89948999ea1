"""2D elastic gate (``dambreak-gate``, preset ``coarse-2d``): wall time of the strongly
coupled steps and where it goes (prints, asserts nothing).

Runs the first ``--t-end`` seconds (default 0.03 s, 300 IQN-ILS steps) ``--repeat``
times after one untimed run that compiles the kernels, and prints the median wall
time, the coupling iterations per step and the seconds spent in the gate's Newton
solves. Two switches undo this library's choices for an A/B comparison:

- ``--full-newton``: refactorise the gate's tangent at every Newton iteration instead
  of keeping it over iterations and steps (modified Newton, ``contraction = 0.1``);
- ``--threaded-blas``: let OpenBLAS run its own threads beside Numba's during the run;
- ``--cold-start``: start each coupling iteration's PPE and structure solves from t_n's
  pressure and the Newmark predictor instead of the iteration before's results, and each
  step's active set of cavitating rows empty instead of with the step before's rows in
  tension.

``--seeds K`` runs K round-off variants once each instead (seed 0 as built, seed k > 0
with the water moved by 1e-9 l0, normal, seed k): the coupling iterations depend on the
stalled steps, which round-off moves. Each run's line gives the wall time, coupling
iterations per step, stalled steps and the longest step, the gate's solve time and
Newton updates per try, the PPE's AMG-CG iterations per try and the active set's passes
(PPE solves) per step where it is sought (the first try of a step; the later ones keep
its rows).

``--set KEY=VALUE`` replaces a parameter of the case (as ``mpsfsi run --set``; the run's end
is ``--t-end``), e.g. ``--set missing_neighbours=air``.

    python benchmarks/gate_2d.py [--t-end 0.03] [--repeat 3] [--full-newton] [--threaded-blas]
                                 [--cold-start] [--seeds K] [--set KEY=VALUE ...]
"""
import argparse
import contextlib
import statistics
import time

import numpy as np

from cases.dambreak_gate import build_scene
from mpsfsi import runner, simulate
from mpsfsi.case import parse_value
from mpsfsi.fluid import ppe
from mpsfsi.fluid.particles import FLUID
from mpsfsi.fluid.solver import MPSSolver
from mpsfsi.structure import nonlinear
from mpsfsi.structure.body import ElasticStructure


def cold_starts():
    """Drop the guesses that the strong coupling passes to the fluid's and the gate's steps, and
    the cavitating rows of the step before."""
    fluid_step, structure_step, active_set = MPSSolver.step, ElasticStructure.step, ppe.PPESolver.solve_nonnegative
    MPSSolver.step = lambda self, dt=None, guess=None: fluid_step(self, dt)
    ElasticStructure.step = lambda self, f=None, guess=None: structure_step(self, f)
    ppe.PPESolver.solve_nonnegative = lambda *args, tension=None, **kwargs: active_set(*args, **kwargs)


def count_passes():
    """Count the active set's solves (``PPESolver.solve_nonnegative``) into the returned list."""
    active_set, passes = ppe.PPESolver.solve_nonnegative, []

    def counted(*args, **kwargs):
        result = active_set(*args, **kwargs)
        passes.append(result[2])
        return result

    ppe.PPESolver.solve_nonnegative = counted
    return passes


def moved_water(seed: int):
    """Build the fluid with its water moved off the lattice by 1e-9 l0 (normal, ``seed``)."""
    init = MPSSolver.__init__

    def perturbed(self, particles, params, *args, **kwargs):
        water = particles.kind == FLUID
        particles.x[water] += 1e-9 * params.l0 * np.random.default_rng(seed).standard_normal(particles.x[water].shape)
        init(self, particles, params, *args, **kwargs)

    MPSSolver.__init__ = perturbed
    return init


def mean_passes(passes) -> float:
    """Active-set passes per step (0 without cavitation)."""
    return float(np.mean(passes)) if passes else 0.0


def variant_line(seed, wall, result, passes):
    gate, coupling, fluid = result.timings["gate"], result.timings["coupling"], result.timings["fluid"]
    tries = coupling["iterations_mean"] * result.steps
    newton = np.mean(next(iter(result.model.structures.values())).iterations)
    return (f"  seed {seed}: wall {wall:.1f} s, coupling iterations per step {coupling['iterations_mean']:.3f} "
            f"(stalled steps {coupling['stalled_steps']}, longest {coupling['iterations_max']}), gate solves "
            f"{gate['solve']:.2f} s ({newton:.2f} Newton updates per try), PPE {fluid['ppe_iterations'] / tries:.2f} "
            f"AMG-CG iterations per try, {mean_passes(passes):.2f} active-set passes per step")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.03)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--full-newton", action="store_true")
    ap.add_argument("--threaded-blas", action="store_true")
    ap.add_argument("--cold-start", action="store_true")
    ap.add_argument("--seeds", type=int, default=0, help="round-off variants, one run each (0: --repeat runs)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a case parameter")
    args = ap.parse_args()
    sets = {key: parse_value(value) for key, _, value in (item.partition("=") for item in args.set)}
    if "t_end" in sets:
        ap.error("--set t_end: use --t-end")

    def gate(t_end):
        return build_scene("coarse-2d", **{**sets, "t_end": t_end})
    if args.cold_start:
        cold_starts()
    if args.full_newton:
        modified = nonlinear.newton

        def full(*a, **kw):
            return modified(*a, **{**kw, "solver": None, "contraction": 0.0})

        nonlinear.newton = full
    if args.threaded_blas:
        runner._blas_threads = lambda model: contextlib.nullcontext()
    simulate(gate(0.003), progress=False)  # compile, not timed
    passes = count_passes()
    if args.seeds:
        print(f"gate 2D coarse to t = {args.t_end} s, {args.seeds} round-off variants (cold starts: {args.cold_start}"
              f"{''.join(f', {item}' for item in args.set)})")
        for seed in range(args.seeds):
            init = moved_water(seed) if seed else MPSSolver.__init__
            passes.clear()
            t0 = time.perf_counter()
            result = simulate(gate(args.t_end), progress=False)
            MPSSolver.__init__ = init
            print(variant_line(seed, time.perf_counter() - t0, result, passes), flush=True)
        return
    walls, result = [], None
    for _ in range(args.repeat):
        passes.clear()
        t0 = time.perf_counter()
        result = simulate(gate(args.t_end), progress=False)
        walls.append(time.perf_counter() - t0)
    gate, coupling = result.timings["gate"], result.timings["coupling"]
    print(f"gate 2D coarse, {result.steps} steps to t = {args.t_end} s "
          f"(full Newton: {args.full_newton}, threaded BLAS: {args.threaded_blas}"
          f"{''.join(f', {item}' for item in args.set)})")
    print(f"  wall median {statistics.median(walls):.2f} s over {args.repeat} runs "
          f"({', '.join(f'{w:.2f}' for w in walls)})")
    print(f"  coupling iterations per step {coupling['iterations_mean']:.2f} (max {coupling['iterations_max']}, "
          f"stalled steps {coupling['stalled_steps']})")
    print(f"  gate Newton solves {gate['solve']:.2f} s, factorisations {gate['setup']:.2f} s, "
          f"active-set passes per step {mean_passes(passes):.2f} (last run)")
    print(f"  C_ux at the end {result.probes['C_ux'][-1] * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
