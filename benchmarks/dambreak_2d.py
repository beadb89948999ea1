"""2D dam break: wall time per simulated second, and accuracy against Koshizuka & Oka (prints, asserts nothing).

Both time the fluid of the ``dambreak`` case (``cases.dambreak.FLUID``: the Laplacian
radius 3.1 l0 and the p_j - p_min gradient, with which the column runs to its end;
with the paper's 4.01 l0 and Eq 4 as printed it blows up near the free surface).

Speed (default): Koshizuka & Oka's column scaled to L = 1 m: water 1 m x 2 m in a
tank 4 m long, l0 = 0.01 m (20,000 fluid particles). Runs ``--t-end`` seconds of
physical time (default 0.05 s), ``--repeat`` times from the start, and extrapolates
the median wall time to one simulated second; also prints the steps, PPE iterations,
AMG builds and the AMG levels of the last PPE.

Accuracy (``--accuracy 20 40``): the experiment's column, L = 0.146 m, 2L high, in a
4L tank, at l0 = L / N for each N given; runs to the last experimental time
(t sqrt(2 g / L) = 3.096) at the CFL step, records the front (``surge_front``) after
every step and prints the case's ``front_rms`` (``cases.dambreak.front_rms``: the RMS
of x / L against ``koshizuka_oka1996_exp_front_pysph.csv`` at the experiment's times,
no time shift), its ``front_speed`` (the slope of x / L against t sqrt(2 g / L) over
``cases.dambreak.SPEED_WINDOW``), the residual column's height at the back wall against
Martin & Moyce's (``cases.dambreak.height_rms``, RMS of h / (2L)), the fastest fluid particle
over the steps and the wall time. With
``--seeds K`` each N runs K round-off variants: seed 0 from the lattice, seed k > 0
with the fluid particles moved by 1e-9 l0 (normal, seed k). The flow amplifies such
differences (a run's front RMS moves by about 0.01 with the pressure solve's
round-off), so a change of the model is judged by the variants' mean and spread;
the fastest particle shows the kicks that single particles take in some variants.
Other small changes move a run further than these variants spread: ``mpsfsi run
dambreak``, whose steps split the time to t = 0.3 s instead of 0.267 s, has differed
from the variants' mean by up to 0.02.

Tolerance (``--tolerances 1e-8 1e-5``): runs the L = 1 m column to ``--t-end``, then
solves its last PPE again from p = 0, to each relative residual given and to 1e-12,
and prints the AMG-CG iterations and the largest pressure difference from the 1e-12
solution, relative to rho g 2L (the column's floor pressure).

    python benchmarks/dambreak_2d.py [--t-end 0.05] [--l0 0.01] [--courant 0.2] [--repeat 3]
    python benchmarks/dambreak_2d.py --accuracy 20 40 [--seeds 6] [--courant 0.2]
    python benchmarks/dambreak_2d.py --tolerances 1e-8 1e-6 1e-5 1e-4 --t-end 0.15
    python benchmarks/dambreak_2d.py --t-end 0.05 --set re_lap=4.01 --set gradient=paper

``--set NAME=VALUE`` replaces an ``MPSParams`` field of that fluid or any other (numbers,
strings, True/False).
"""
import argparse
import math
import time
from pathlib import Path

import numpy as np

from cases.dambreak import FLUID, G, front_rms, front_speed, height_rms
from mpsfsi.fluid import MPSParams, MPSSolver, Particles, box_tank, fluid_block, ppe, surge_front, water_height
from mpsfsi.fluid.particles import FLUID as FLUID_KIND

EXPERIMENT = str(Path(__file__).parents[1] / "cases" / "data" / "koshizuka_oka1996_exp_front_pysph.csv")


def dam_break(L: float, l0: float, courant: float, overrides: dict, seed: int = 0) -> MPSSolver:
    """Column L x 2L at the left of a tank 4L long and 3L high (inner box); for seed > 0
    the fluid particles moved off the lattice by 1e-9 l0 (normal, that seed)."""
    tank = ((0.0, 0.0), (4 * L, 3 * L))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0), (L, 2 * L), l0, tank=tank))
    if seed > 0:
        water = parts.kind == FLUID_KIND
        parts.x[water] += 1e-9 * l0 * np.random.default_rng(seed).standard_normal(parts.x[water].shape)
    return MPSSolver(parts, MPSParams(l0=l0, dim=2, **{**FLUID, "courant": courant, **overrides}))


def parse_overrides(pairs) -> dict:
    """``NAME=VALUE`` strings as MPSParams fields, each VALUE converted to the type of its default."""
    defaults = MPSParams(l0=1.0)
    out = {}
    for pair in pairs:
        name, _, value = pair.partition("=")
        default = getattr(defaults, name)                  # AttributeError names an unknown field
        out[name] = value == "True" if isinstance(default, bool) else type(default)(value)
    return out


def speed(args):
    L, l0 = 1.0, args.l0
    per_second = []
    for run in range(args.repeat):
        solver = dam_break(L, l0, args.courant, parse_overrides(args.set))
        solver.step()                               # compilation and first lists, not timed
        t0 = time.perf_counter()
        infos = []
        while solver.time < args.t_end:
            infos.append(solver.step())
        wall = time.perf_counter() - t0
        simulated = sum(i["dt"] for i in infos)
        per_second.append(wall / simulated)
        phases = {p: sum(i["timings"][p] for i in infos) / wall for p in infos[0]["timings"]}
        parts = solver.particles
        if run == 0:
            print(f"particles {parts.n} (fluid {parts.count(0)}), l0 = {l0} m, courant {args.courant}, {len(infos)} "
                  f"steps, median dt {np.median([i['dt'] for i in infos]):.2e} s, PPE iterations median "
                  f"{np.median([i['ppe_iterations'] for i in infos]):.0f}, mean "
                  f"{np.mean([i['ppe_iterations'] for i in infos]):.2f}, AMG builds "
                  f"{sum(i['amg_rebuilt'] for i in infos)}")
            print(f"surge front at t = {solver.time:.3f} s: x / L = {surge_front(parts, l0) / L:.3f}")
            A = solver.ppe_system[0]
            levels = ppe.amg_hierarchy(A, ppe.amg_strength(solver.lap.n0)).levels
            print("AMG levels of the last PPE (rows): " + " ".join(str(level.A.shape[0]) for level in levels))
        print(f"run {run + 1}: simulated {simulated:.4f} s in {wall:.1f} s wall: {wall / simulated:.0f} s wall per "
              "simulated second; share of wall time: " + ", ".join(f"{p} {v:.0%}" for p, v in phases.items()))
    print(f"median of {args.repeat}: {np.median(per_second):.0f} s wall per simulated second")


def accuracy(args):
    L = 0.146
    t_end = np.loadtxt(args.experiment, delimiter=",", skiprows=1)[-1, 0] / math.sqrt(2 * G / L)
    print(f"{'L/l0':>5} {'seed':>4} {'fluid':>6} {'steps':>6} {'wall (s)':>9} {'RMS x/L':>8} {'speed':>6} "
          f"{'RMS h/2L':>8} {'fastest (m/s)':>14}")
    for n in args.accuracy:
        l0 = L / n
        rms, speeds, heights, fastest = [], [], [], []
        for seed in range(args.seeds):
            solver = dam_break(L, l0, args.courant, parse_overrides(args.set), seed)
            start = solver.particles
            t, x, h, top = [0.0], [surge_front(start, l0)], [water_height(start, 0.0, l0)], [0.0]

            def record(s, info):
                state = s.particles
                t.append(s.time)
                x.append(surge_front(state, l0))
                h.append(water_height(state, 0.0, l0))
                top.append(s.max_speed())

            t0 = time.perf_counter()
            solver.run(t_end, record)
            wall = time.perf_counter() - t0
            rms.append(front_rms(np.array(t), np.array(x), L, Path(args.experiment).name))
            speeds.append(front_speed(np.array(t) * math.sqrt(2 * G / L), np.array(x) / L))
            heights.append(height_rms(np.array(t), np.array(h), L))
            fastest.append(max(top))
            print(f"{n:>5} {seed:>4} {solver.particles.count(0):>6} {solver.n_steps:>6} {wall:>9.1f} "
                  f"{rms[-1]:>8.3f} {speeds[-1]:>6.3f} {heights[-1]:>8.3f} {fastest[-1]:>14.2f}")
        if args.seeds > 1:
            print(f"{n:>5}  all: front RMS mean {np.mean(rms):.3f}, standard deviation {np.std(rms, ddof=1):.3f}; "
                  f"front speed mean {np.mean(speeds):.3f}, standard deviation {np.std(speeds, ddof=1):.3f}; "
                  f"column height RMS mean {np.mean(heights):.3f}, standard deviation {np.std(heights, ddof=1):.3f}; "
                  f"fastest particle median {np.median(fastest):.2f} m/s, largest {max(fastest):.2f} m/s")


def tolerances(args):
    L = 1.0
    solver = dam_break(L, args.l0, args.courant, parse_overrides(args.set))
    solver.run(args.t_end)
    A, b = solver.ppe_system
    theta = ppe.amg_strength(solver.lap.n0)
    reference = ppe.solve(A, b, "amg", 1e-12, 1000, theta=theta).p
    scale = solver.params.rho * 9.81 * 2 * L
    print(f"PPE at t = {solver.time:.3f} s: {A.shape[0]} rows; pressure differences relative to rho g 2L = {scale:.0f} Pa")
    print(f"{'tolerance':>10} {'iterations':>10} {'max |p - p_1e-12|':>18}")
    for tol in args.tolerances:
        result = ppe.solve(A, b, "amg", tol, 1000, theta=theta)
        print(f"{tol:>10.0e} {result.iterations:>10} {np.abs(result.p - reference).max() / scale:>18.1e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.05, help="physical time to run, s")
    ap.add_argument("--l0", type=float, default=0.01, help="particle spacing, m")
    ap.add_argument("--courant", type=float, default=FLUID["courant"], help="Courant number of Eq 20")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs (speed): their median is reported")
    ap.add_argument("--experiment", default=EXPERIMENT, help="CSV t*, x/L of the experiment (a file of cases/data)")
    ap.add_argument("--accuracy", type=int, nargs="+", metavar="N", help="run the accuracy study at l0 = L / N")
    ap.add_argument("--seeds", type=int, default=1, help="round-off variants per N (accuracy study)")
    ap.add_argument("--tolerances", type=float, nargs="+", metavar="TOL",
                    help="solve the last PPE at these relative residuals (tolerance study)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="replace an MPSParams field (repeatable)")
    args = ap.parse_args()
    if args.accuracy:
        accuracy(args)
    elif args.tolerances:
        tolerances(args)
    else:
        speed(args)


if __name__ == "__main__":
    main()
