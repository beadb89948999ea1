"""Convergence of the plate-static centre deflection over grid and element.

    python benchmarks/plate_convergence.py [--grids 0.04 0.02 0.01] [--elements Hex1 HexS2 Hex2] [--layers 2]

Prints, per element, the deflection with its error against Kirchhoff (Eq 28), DOFs
and wall time, the observed order, the Richardson value and the errors of that
value against Kirchhoff and the Mindlin series.
"""
import argparse

from mpsfsi.studies import convergence, format_table


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=float, nargs="+", default=[0.04, 0.02, 0.01])
    ap.add_argument("--elements", nargs="+", default=["Hex1", "HexS2", "Hex2"])
    ap.add_argument("--layers", type=int, default=2)
    args = ap.parse_args()
    for element in args.elements:
        s = convergence("plate-static", "grid", args.grids, "center_deflection",
                        element=element, layers=args.layers)
        mindlin = s["rows"][0]["metrics"]["center_deflection_vs_mindlin"].reference
        print(f"\n{element}, {args.layers} layers (errors vs Kirchhoff {s['rows'][0]['reference']:.6g} m)")
        print(format_table(s, "grid", "center_deflection"))
        for r in s["rows"]:
            e = r["metrics"]["center_deflection_vs_mindlin"].rel_error
            print(f"  grid {r['grid']:.4g}: {100 * e:+.3f} % vs Mindlin {mindlin:.6g} m")
        ext = s["extrapolated"]
        print(f"  Richardson value: {100 * s['extrapolated_rel_error']:+.3f} % vs Kirchhoff, "
              f"{100 * (ext - mindlin) / mindlin:+.3f} % vs Mindlin")


if __name__ == "__main__":
    main()
