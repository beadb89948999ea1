"""Command line: ``mpsfsi list`` and ``mpsfsi run [CASE] [--preset P] [--out DIR] [--set k=v ...]``."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import cases
from mpsfsi.case import load_case, parse_value, resolve_params


def _parse_sets(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected key=value, e.g. --set grid=0.02")
        out[key.strip()] = parse_value(value)
    return out


def cmd_list(_args) -> int:
    for name in cases.CASES:
        module = load_case(name)
        summary = (module.__doc__ or "").strip().splitlines()[0]
        print(f"{name:18s} presets: {', '.join(module.PRESETS):28s} {summary}")
    return 0


def cmd_run(args) -> int:
    from mpsfsi.io.summary import write_probes, write_summary
    from mpsfsi.runner import simulate

    name = args.case or cases.DEFAULT_CASE
    module = load_case(name)
    preset, params = resolve_params(module.PRESETS, args.preset, _parse_sets(args.set))
    scene = module.scene(params)  # validates everything before anything is written
    out = Path(args.out) if args.out else Path("runs") / f"{name}-{preset}"
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise PermissionError(f"{out} is not writable")
    except OSError as err:
        raise ValueError(f"--out {str(out)!r}: cannot write there ({err}); choose another folder") from None
    result = simulate(scene, progress=not args.no_progress, out=out)
    metrics = module.metrics(result, params)
    write_summary(out, name, preset, params, result, metrics)
    write_probes(out, result)
    print(f"{name} [{preset}]  {result.sizes}  wall {result.wall_time:.2f} s  -> {out}")
    for key, m in metrics.items():
        err = f"  ({100 * m.rel_error:+.3f} % vs {m.reference:.6g})" if m.rel_error is not None else ""
        print(f"  {key:34s} {m.value:.6g} {m.unit}{err}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mpsfsi", description=__doc__)
    sub = parser.add_subparsers(dest="command")
    sub.add_parser("list", help="cases and their presets").set_defaults(func=cmd_list)
    run = sub.add_parser("run", help="run a case and write summary.json and probes.csv")
    run.add_argument("case", nargs="?", help=f"case name (default {cases.DEFAULT_CASE})")
    run.add_argument("--preset", help="preset name (default: the case's first)")
    run.add_argument("--out", help="output folder (default runs/CASE-PRESET)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a parameter, e.g. --set element=Hex2")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    run.set_defaults(func=cmd_run)
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv if argv is not None else sys.argv[1:])])
    try:
        return args.func(args)
    except ValueError as err:
        print(f"mpsfsi: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
