"""The load the 2D elastic gate receives, against the water column's hydrostatic
pressure at the gate's wall particles, and the free end's motion, for one time step
(asserts nothing). A diagnostic of the open time-step dependence of ``dambreak-gate``.

Every 2 ms (``--every``) it prints the mean over that window of mean(p_wall) /
mean(rho g (H - y_wall)) at the last coupling iteration of each step, H = 0.14 m, the
mean pressure of the free end's wall particle (the lowest, Pa) and u_x at C.

    python benchmarks/gate_load.py --dt 1e-4
    python benchmarks/gate_load.py --dt 5e-5 --t-end 0.03
    python benchmarks/gate_load.py --dt 1e-4 --t-end 0.12 --every 0.01
"""
import argparse

import numpy as np

import mpsfsi
import mpsfsi.runner as runner

RHO, G = 1000.0, 9.81


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--t-end", type=float, default=0.03)
    ap.add_argument("--every", type=float, default=0.002)
    args = ap.parse_args()
    samples = {}     # fluid time -> ratio; the last coupling iteration of a step overwrites the others
    wall_pressures = runner._Coupled.wall_pressures

    def recorded(coupled):
        out = wall_pressures(coupled)
        itf = coupled.model.interfaces["gate"]
        y = itf.positions()[itf.wall][:, 1]
        samples[coupled.model.fluid.time] = (out["gate"].mean() / np.mean(RHO * G * (0.14 - y)),
                                             out["gate"][np.argmin(y)])
        return out

    runner._Coupled.wall_pressures = recorded
    scene = mpsfsi.build_scene("dambreak-gate", "coarse-2d", dt=args.dt, t_end=args.t_end)
    result = mpsfsi.simulate(scene, progress=False)
    s = np.array([(t, *v) for t, v in sorted(samples.items())])
    for t0 in np.arange(0.0, args.t_end - 1e-12, args.every):
        window = (s[:, 0] >= t0) & (s[:, 0] < t0 + args.every)
        i = np.argmin(np.abs(result.t - (t0 + args.every)))
        print(f"t {1e3 * t0:5.1f}-{1e3 * (t0 + args.every):5.1f} ms  load / hydrostatic {s[window, 1].mean():.3f}  "
              f"free end {s[window, 2].mean():8.1f} Pa  u_x(C) {1e3 * result.probes['C_ux'][i]:7.3f} mm")


if __name__ == "__main__":
    main()
