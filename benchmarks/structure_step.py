"""Cost of the structure solver vs size: assembly, solver setup and time per Newmark step.

The aluminium plate of ``plate-static`` (HexS2, 2 layers) with the coupled case's
dt = 2e-5 s, for both linear solvers (SuperLU reused, SA-AMG-CG reused). Prints a
table and the log-log slope of the per-step cost against the DOFs.

    python benchmarks/structure_step.py [--grids 10 20 40 60] [--steps 10]
"""
import argparse
import time

import numpy as np

from cases import plate_static
from mpsfsi.case import resolve_params
from mpsfsi.structure.body import ElasticStructure


def measure(cells: int, solver: str, steps: int, dt: float) -> dict:
    _, p = resolve_params(plate_static.PRESETS, "coarse", {"grid": 0.4 / cells, "solver": solver})
    body = plate_static.scene(p).bodies[0]
    t0 = time.perf_counter()
    s = ElasticStructure(body)
    assembly = time.perf_counter() - t0
    t0 = time.perf_counter()
    s.start(dt)
    setup = time.perf_counter() - t0
    per_step = []
    for _ in range(steps):
        t0 = time.perf_counter()
        s.step()
        per_step.append(time.perf_counter() - t0)
    return {"dofs": s.sizes["dofs"], "assembly": assembly, "setup": setup,
            "step": float(np.median(per_step)), "iters": int(np.median(s.iterations)) if s.iterations else 0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[10, 20, 40, 60], help="elements per side")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--dt", type=float, default=2e-5)
    args = ap.parse_args()
    print(f"{'solver':7s} {'cells':>5s} {'DOFs':>8s} {'assembly s':>11s} {'setup s':>9s} "
          f"{'step ms (median)':>17s} {'CG iters':>9s}")
    for solver in ("direct", "amg"):
        rows = []
        for n in args.grids:
            r = measure(n, solver, args.steps, args.dt)
            rows.append(r)
            print(f"{solver:7s} {n:5d} {r['dofs']:8d} {r['assembly']:11.3f} {r['setup']:9.3f} "
                  f"{1e3 * r['step']:17.2f} {r['iters']:9d}", flush=True)
        dofs = np.log([r["dofs"] for r in rows])
        slope_step = np.polyfit(dofs, np.log([r["step"] for r in rows]), 1)[0]
        slope_setup = np.polyfit(dofs, np.log([r["setup"] for r in rows]), 1)[0]
        print(f"{solver:7s} log-log slope vs DOFs: step {slope_step:.2f}, setup {slope_setup:.2f}")


if __name__ == "__main__":
    main()
