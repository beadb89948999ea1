"""Growth per step of small disturbances of water at rest: the spectrum of one MPS step.

The tank of ``rest_noise.py`` (rigid walls, water on the lattice), by default a
smaller one (``--width 0.24 --depth 0.36`` at l0 = 0.04: 324 particles in 3D), is
stepped ``--warm`` times at ``--dt``; the fluid's velocities are then set to zero
and the step is linearised about that state: column k of the Jacobian J is the
central difference of one step's fluid positions and velocities (in units of l0 and
l0 / dt) for a disturbance of the k-th coordinate, with the PPE solved to 1e-13.
Prints the largest |eigenvalue| of J and, for the leading modes, where they live
(|lambda| > 1: a disturbance that grows every step, by the factor |lambda|). Asserts
nothing. ``--set NAME=VALUE`` changes an ``MPSParams`` field.

    python benchmarks/step_spectrum.py --dim 3 --dt 1e-4
    python benchmarks/step_spectrum.py --dim 3 --dt 1e-4 --set shifting=0.01
"""
import argparse
import copy
import time

import numpy as np

import rest_noise
from mpsfsi.fluid import FLUID, MPSParams, MPSSolver

DISTURBANCE = 1e-6
"""Size of the central difference's disturbance (units of l0, and of l0 / dt)."""


def jacobian(solver: MPSSolver, fluid: np.ndarray, dt: float) -> np.ndarray:
    """J of one step of ``solver`` (not advanced) in the scaled positions and velocities of ``fluid``."""
    dim, l0 = solver.params.dim, solver.params.l0
    n = len(fluid) * dim

    def step(d):
        s = copy.deepcopy(solver)
        rows = np.argsort(s._order)[fluid]          # internal rows of the fluid particles
        s._x[rows] += d[:n].reshape(-1, dim) * l0
        s._v[rows] += d[n:].reshape(-1, dim) * l0 / dt
        s.step(dt)
        state = s.particles
        return np.concatenate([state.x[fluid].ravel() / l0, state.v[fluid].ravel() * dt / l0])

    J = np.empty((2 * n, 2 * n))
    for k in range(2 * n):
        e = np.zeros(2 * n)
        e[k] = DISTURBANCE
        J[:, k] = (step(e) - step(-e)) / (2 * DISTURBANCE)
    return J


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=3)
    ap.add_argument("--l0", type=float, default=0.04)
    ap.add_argument("--width", type=float, default=0.24)
    ap.add_argument("--depth", type=float, default=0.36)
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--warm", type=int, default=200, help="steps before the linearisation")
    ap.add_argument("--modes", type=int, default=4, help="leading modes to describe")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args()
    options = dict(gradient="corrected", wall_pressure="mirror", shifting=1e-3, surface_pressure="hydrostatic")
    params = MPSParams(**{"l0": args.l0, "dim": args.dim, **options, **rest_noise.param_overrides(args.set),
                          "ppe_tol": 1e-13})
    particles = rest_noise.tank(args.dim, args.l0, args.width, args.depth)
    solver = MPSSolver(particles, params)
    for _ in range(args.warm):
        solver.step(args.dt)
    solver._v[solver._fluid] = 0.0
    fluid = np.flatnonzero(particles.kind == FLUID)
    print(f"{args.dim}D, {len(fluid)} fluid particles, dt = {args.dt} s, {params}")
    start = time.perf_counter()
    J = jacobian(solver, fluid, args.dt)
    lam, vec = np.linalg.eig(J)
    order = np.argsort(-np.abs(lam))
    print(f"Jacobian {J.shape[0]} x {J.shape[1]} in {time.perf_counter() - start:.0f} s")
    print("largest |lambda|:", " ".join(f"{a:.6f}" for a in np.abs(lam[order[:8]])))
    n = len(fluid) * args.dim
    for r in order[:args.modes]:
        w = vec[:, r]
        amp = np.sum(np.abs(w[:n].reshape(-1, args.dim)) ** 2 + np.abs(w[n:].reshape(-1, args.dim)) ** 2, axis=1)
        top = np.argsort(-amp)[:3]
        where = "; ".join(str(np.round(particles.x[fluid][i], 3).tolist()) for i in top)
        print(f"lambda {lam[r]:.6f}: largest at {where} (share {amp[top].sum() / amp.sum():.2f})")


if __name__ == "__main__":
    main()
