"""The gate rows of the README's stability matrix: the 2D elastic gate (``dambreak-gate``,
``coarse-2d``) under the staggered scheme (CSS, 20 ms) and IQN-ILS (5 ms) for each
material; prints how each run ended, the free end's last, mean and extreme u_x (sampled
every ms) and the coupling iterations (asserts nothing).

    python benchmarks/stability_matrix.py
    python benchmarks/stability_matrix.py --set cavitation=false --set freeze=false   # water that holds tension
"""
import argparse

import mpsfsi
from mpsfsi.case import parse_value
from mpsfsi.errors import DivergenceError

MATERIALS = {
    "rubber": {},
    "light-0.5": {"rho_gate": 500.0},
    "light-0.1": {"rho_gate": 100.0},
    "soft": {"E": 1e6},
    "steel": {"E": 200e9, "rho_gate": 7850.0},
}
SCHEMES = {
    "css": {"scheme": "css", "t_end": 0.02},
    "css, 4 structure steps": {"scheme": "css", "mode": "structure-substeps", "k": 4, "t_end": 0.02},
    "iqn-ils": {"scheme": "iqn-ils", "t_end": 0.005},
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a further case parameter for every run")
    fixed = {k: parse_value(v) for k, v in (item.split("=", 1) for item in ap.parse_args().set)}
    for name, material in MATERIALS.items():
        for scheme, settings in SCHEMES.items():
            if "k" in settings and name != "steel":
                continue
            scene = mpsfsi.build_scene("dambreak-gate", "coarse-2d", output_interval=0.001, **material, **settings,
                                       **fixed)
            try:
                result = mpsfsi.simulate(scene, progress=False)
            except DivergenceError as err:
                print(f"{name:10s} {scheme:24s} stopped: {str(err)[:110]}")
                continue
            c = result.timings["coupling"] if "coupling" in result.timings else {}
            its = (f"{c['iterations_mean']:.2f} iterations per step (max {c['iterations_max']}, "
                   f"stalled {c['stalled_steps']})" if c else "")
            ux = 1e3 * result.probes["C_ux"]
            print(f"{name:10s} {scheme:24s} ran {result.steps} steps: C_ux {ux[-1]:.4f} mm (mean {ux[1:].mean():.4f}, "
                  f"{ux[1:].min():.4f} to {ux[1:].max():.4f}) {its}")


if __name__ == "__main__":
    main()
