"""Water at rest in a rigid box tank, fluid only: how the kinetic energy of a column
that should stay at rest grows (the open rest defect of docs/stability.md).

The tank is that of ``hydrostatic-plate`` (0.4 m wide, water 0.6 m deep) with rigid
walls, at rest on the lattice at t = 0. Every ``--every`` seconds it prints the fluid's
kinetic energy (J, J/m in 2D), its RMS and largest particle speed (m/s) and where
the fastest particle is (asserts nothing); with ``--rows``, at the end, how far each
row of the initial lattice has moved down on average and its mean pressure against
rho g (H - y). ``--set NAME=VALUE`` changes an ``MPSParams`` field
(``gradient=pmin``, ``gamma=0.2``, ``dt_max=2.5e-4`` ...).

    python benchmarks/rest_noise.py --dim 2 --l0 0.04 --t-end 1.0
    python benchmarks/rest_noise.py --dim 3 --l0 0.04 --t-end 1.2 --set gradient=pmin
    python benchmarks/rest_noise.py --dim 3 --l0 0.04 --t-end 0.06 --set dt_max=1e-4 --rows
"""
import argparse
import dataclasses

import numpy as np

from mpsfsi.case import parse_value
from mpsfsi.fluid import FLUID, MPSParams, MPSSolver, Particles, box_tank, fluid_block

WIDTH, DEPTH = 0.4, 0.6


def tank(dim: int, l0: float, width: float = WIDTH, depth: float = DEPTH) -> Particles:
    """The water column and its tank (walls 1.25 times the water depth high), m."""
    lo = (0.0, 0.0, 0.0)[:dim]
    hi = (width, round(1.25 * depth / l0) * l0, width)[:dim]
    water = fluid_block(lo, (width, depth, width)[:dim], l0, tank=(lo, hi))
    return Particles.concatenate(box_tank(lo, hi, l0), water)


def param_overrides(items: list[str]) -> dict:
    """The ``MPSParams`` fields of ``--set NAME=VALUE`` items."""
    fields = {f.name for f in dataclasses.fields(MPSParams)}
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in fields:
            raise SystemExit(f"--set {item}: MPSParams has no field {name!r}")
        out[name] = parse_value(value)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--l0", type=float, default=0.04)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--every", type=float, default=0.05)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--rows", action="store_true", help="print each lattice row's settling at the end")
    args = ap.parse_args()
    params = MPSParams(**{"l0": args.l0, "dim": args.dim, "dt_max": 1e-3, **param_overrides(args.set)})
    particles = tank(args.dim, args.l0)
    solver = MPSSolver(particles, params)
    fluid = np.flatnonzero(particles.kind == FLUID)
    mass = solver.particle_mass
    print(f"{args.dim}D, l0 = {args.l0} m, {len(fluid)} fluid particles, {params}")
    next_print = args.every
    while solver.time < args.t_end * (1 - 1e-12):
        solver.step()
        if solver.time >= next_print * (1 - 1e-9):
            state = solver.particles
            speed = np.linalg.norm(state.v[fluid], axis=1)
            k = fluid[np.argmax(speed)]
            print(f"t = {solver.time:6.3f} s  kinetic {0.5 * mass * np.sum(speed**2):.3e}  "
                  f"rms speed {np.sqrt(np.mean(speed**2)):.4f}  max {speed.max():.3f} m/s "
                  f"at {np.round(state.x[k], 3).tolist()}", flush=True)
            next_print += args.every
    if args.rows:
        state = solver.particles
        y0, y = particles.x[fluid, 1], state.x[fluid, 1]
        for row in np.unique(np.round(y0, 9)):
            sel = np.isclose(y0, row)
            print(f"row at y = {row:.3f} m: moved {1e3 * np.mean(y[sel] - row):+.3f} mm, p {np.mean(state.p[fluid][sel]):8.1f} Pa "
                  f"(rho g (H - y) {params.rho * 9.81 * (DEPTH - row):8.1f})")


if __name__ == "__main__":
    main()
