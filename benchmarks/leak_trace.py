"""Where the fluid particles that a gate run's leak counter flags came from.

Reads the particle frames (``particles.pvd``) of a finished ``dambreak-gate`` or
``narrow-gate-*`` run folder, finds in each frame the fluid particles behind the gate
by the rule of ``Interface.leaked`` (within 2 l0 of the far ghost layer, behind it
along the layer's normal, more than 2 l0 above the free end's lowest wall particle;
the far layer is taken as the moving ghosts more than 1.5 l0 from every wall-layer
particle), and prints the first one's track over the earlier frames next to the gate
at its z: x range of the wall layer and the free end's height. A particle that went
under the free end shows a height below the free end's while its x passes the gate's.
Prints; asserts nothing.

    python benchmarks/leak_trace.py runs/narrow-gate-asym-coarse --l0 0.005
"""
import argparse
import re
from pathlib import Path

import meshio
import numpy as np
from scipy.spatial import cKDTree

from mpsfsi.fluid.particles import FLUID, MOVING, MOVING_GHOST


def flagged(points: np.ndarray, kind: np.ndarray, l0: float) -> np.ndarray:
    """Indices of the fluid particles behind the gate in one frame."""
    wall, ghosts = points[kind == MOVING], points[kind == MOVING_GHOST]
    fluid_ids = np.flatnonzero(kind == FLUID)
    fluid = points[fluid_ids]
    far = ghosts[cKDTree(wall).query(ghosts)[0] > 1.5 * l0]
    dist, j = cKDTree(far).query(fluid, distance_upper_bound=2 * l0)
    near = np.isfinite(dist)
    normal = far[j[near]] - wall[cKDTree(wall).query(far[j[near]])[1]]
    behind = np.einsum("ij,ij->i", fluid[near] - far[j[near]], normal) > 0
    above = fluid[near][:, 1] > wall[:, 1].min() + 2 * l0
    return fluid_ids[near][behind & above]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--l0", type=float, required=True, help="particle spacing of the run (m)")
    args = ap.parse_args()
    pvd = (args.folder / "particles.pvd").read_text()
    frames = [(float(t), args.folder / f) for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd)]
    loaded = {}
    for t, path in frames:
        mesh = meshio.read(path)
        loaded[t] = (mesh.points, mesh.point_data["kind"].astype(int))
        ids = flagged(*loaded[t], args.l0)
        if ids.size:
            break
    else:
        print("no frame has a fluid particle behind the gate")
        return
    i = int(ids[0])
    print(f"t = {t:.3f} s: {ids.size} particle(s) behind the gate; the track of particle {i}:")
    for s, (points, kind) in loaded.items():
        x = points[i]
        wall = points[kind == MOVING]
        here = wall[np.abs(wall[:, -1] - x[-1]) < args.l0] if points.shape[1] == 3 else wall
        print(f"  t = {s:.3f} s: particle at {np.round(x, 4).tolist()} m; gate at its z: x "
              f"{here[:, 0].min():.4f}-{here[:, 0].max():.4f} m, free end at y = {here[:, 1].min():.4f} m")


if __name__ == "__main__":
    main()
