"""Wall time per simulated second of a 2D dam break (prints, asserts nothing).

Koshizuka & Oka's column scaled to L = 1 m: water 1 m x 2 m in a tank 4 m long,
l0 = 0.01 m (20,000 fluid particles). Runs ``--t-end`` seconds of physical time
(default 0.05 s) and extrapolates the wall time to one simulated second.

    python benchmarks/dambreak_2d.py [--t-end 0.05] [--l0 0.01]
"""
import argparse
import time

import numpy as np

from mpsfsi.fluid import MPSParams, MPSSolver, Particles, box_tank, fluid_block, surge_front


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.05, help="physical time to run, s")
    ap.add_argument("--l0", type=float, default=0.01, help="particle spacing, m")
    args = ap.parse_args()
    L, l0 = 1.0, args.l0
    tank = ((0.0, 0.0), (4 * L, 3 * L))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0), (L, 2 * L), l0, tank=tank))
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2))
    solver.step()                                   # compilation and first lists, not timed
    t0 = time.perf_counter()
    infos = []
    while solver.time < args.t_end:
        infos.append(solver.step())
    wall = time.perf_counter() - t0
    simulated = sum(i["dt"] for i in infos)
    phases = {p: sum(i["timings"][p] for i in infos) / wall for p in infos[0]["timings"]}
    print(f"particles {parts.n} (fluid {parts.count(0)}), l0 = {l0} m, {len(infos)} steps, "
          f"median dt {np.median([i['dt'] for i in infos]):.2e} s, median PPE iterations "
          f"{np.median([i['ppe_iterations'] for i in infos]):.0f}")
    print(f"simulated {simulated:.4f} s in {wall:.1f} s wall: {wall / simulated:.0f} s wall per simulated second")
    print("share of wall time: " + ", ".join(f"{p} {v:.0%}" for p, v in phases.items()))
    print(f"surge front at t = {solver.time:.3f} s: x / L = {surge_front(solver.particles, l0) / L:.3f}")


if __name__ == "__main__":
    main()
