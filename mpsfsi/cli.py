"""Command line: ``mpsfsi list`` and ``mpsfsi run [CASE] [--preset P] [--out DIR] [--set k=v ...]``.

A run checkpoints its state (``--checkpoint-every SECONDS``, at its end and on
Ctrl-C, which exits with status 130); ``mpsfsi run --resume DIR`` continues the run
in DIR from its latest checkpoint, with the case and parameters stored there
(``--set t_end=...`` alone may change, to run on or stop earlier).
"""
from __future__ import annotations

import argparse
import math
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
    """``mpsfsi list``: print every case with its presets and one-line summary.

    Parameters
    ----------
    _args : argparse.Namespace
        The parsed command line (unused).

    Returns
    -------
    int
        The exit code, 0.
    """
    for name in cases.CASES:
        module = load_case(name)
        summary = (module.__doc__ or "").strip().splitlines()[0]
        print(f"{name:18s} presets: {', '.join(module.PRESETS):44s} {summary}")
    return 0


def _output_folder(out: Path) -> Path:
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise PermissionError(f"{out} is not writable")
    except OSError as err:
        raise ValueError(f"--out {str(out)!r}: cannot write there ({err}); choose another folder") from None
    return out


def _resumed_run(args) -> tuple[str, str, dict, Path]:
    """Case, preset, parameters and folder of the run ``--resume`` names."""
    from mpsfsi.io.checkpoint import read_newest

    folder = Path(args.resume)
    newest = read_newest(folder, state=False) if folder.is_dir() else None
    if newest is None:
        raise ValueError(f"--resume {str(folder)!r}: no checkpoint (checkpoint_*.pkl) in that folder; "
                         "nothing to resume")
    latest, header, _ = newest
    meta = header["meta"] or {}
    if "case" not in meta:
        raise ValueError(f"--resume {str(folder)!r}: {latest.name} was not written by 'mpsfsi run' "
                         "(no case in it); resume it with mpsfsi.simulate(scene, resume=...)")
    if args.case not in (None, meta["case"]):
        raise ValueError(f"--resume {str(folder)!r}: the run there is of case {meta['case']!r}, not {args.case!r}")
    sets = _parse_sets(args.set)
    if args.preset or set(sets) - {"t_end"} or (args.out and Path(args.out).resolve() != folder.resolve()):
        raise ValueError(f"--resume {str(folder)!r}: the preset, parameters and output folder come from the "
                         "checkpoint; drop --preset, --set (all but --set t_end=..., to run on or stop "
                         "earlier) and --out")
    return meta["case"], meta["preset"], {**meta["params"], **sets}, folder


def cmd_run(args) -> int:
    """``mpsfsi run``: run a case (or resume one) and write its summary, probes and plot.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``case``, ``preset``, ``out``, ``set``,
        ``no_progress``, ``checkpoint_every`` (s) and ``resume``.

    Returns
    -------
    int
        The exit code: 0, or 130 when interrupted by Ctrl-C.

    Raises
    ------
    ValueError
        For a negative ``--checkpoint-every``, an unknown case, preset or parameter, a
        bad ``--set``, an unwritable ``--out`` or a ``--resume`` that cannot be resumed.
    """
    from mpsfsi.errors import DivergenceError
    from mpsfsi.io.summary import write_probes, write_summary
    from mpsfsi.runner import simulate

    if not args.checkpoint_every >= 0:                  # NaN too
        raise ValueError(f"--checkpoint-every {args.checkpoint_every:g}: must be >= 0 seconds (0: only at the end)")
    if args.resume:
        name, preset, params, out = _resumed_run(args)
        module = load_case(name)
        # a parameter that the case gained after the run started keeps its preset value
        params = {**module.PRESETS.get(preset, {}), **params}
    else:
        name = args.case or cases.DEFAULT_CASE
        module = load_case(name)
        preset, params = resolve_params(module.PRESETS, args.preset, _parse_sets(args.set))
        out = Path(args.out) if args.out else Path("runs") / f"{name}-{preset}"
    scene = module.scene(params)  # validates everything before anything is written
    _output_folder(out)
    try:
        result = simulate(scene, progress=not args.no_progress, out=out,
                          checkpoint_every=args.checkpoint_every or None, resume=out if args.resume else None,
                          meta={"case": name, "preset": preset, "params": params})
    except KeyboardInterrupt as stop:
        partial = getattr(stop, "partial", None)
        if partial is not None and len(partial.t):
            write_probes(out, partial)              # the samples so far, as a failed run leaves them
        return _interrupted(out)
    except (DivergenceError, ValueError) as err:
        partial = getattr(err, "partial", None)
        if partial is not None and len(partial.t):
            write_probes(out, partial)
            err.args = (f"{err} (the samples up to t = {partial.t[-1]:.6g} s are in {out / 'probes.csv'})",)
        raise
    metrics = module.metrics(result, params)
    write_summary(out, name, preset, params, result, metrics)
    write_probes(out, result)
    module.plot(result, params, out / "plot.png")
    print(f"{name} [{preset}]  {result.sizes}  wall {result.wall_time:.2f} s  -> {out}")
    for key, m in metrics.items():
        err = f"  ({100 * m.rel_error:+.3f} % vs {m.reference:.6g})" if m.rel_error is not None else ""
        value = f"{m.value:.6g} {m.unit}" if math.isfinite(m.value) else "not measured (NaN)"
        print(f"  {key:34s} {value}{err}")
    return 0


def _interrupted(out: Path) -> int:
    """Say where an interrupted run stands and how to go on; the exit status of SIGINT."""
    from mpsfsi.io.checkpoint import latest_checkpoint, read_header

    latest = latest_checkpoint(out)
    if latest is None:
        print(f"mpsfsi: interrupted before any checkpoint was written in {out}", file=sys.stderr)
    else:
        t = read_header(latest)["time"]
        print(f"mpsfsi: interrupted; the latest checkpoint {latest} is at t = {t:.6g} s\n"
              f"  continue with: mpsfsi run --resume {out}", file=sys.stderr)
    return 130


def _parse_varies(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key or not values:
            raise ValueError(f"--vary {item!r}: expected key=a,b,c, e.g. --vary grid=0.04,0.02,0.01")
        out[key.strip()] = [parse_value(v) for v in values.split(",")]
    return out


def cmd_study(args) -> int:
    """``mpsfsi study``: run a case over a ladder of parameters; write the table and plots.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``case``, ``preset``, ``vary``, ``set``, ``metric``,
        ``reference``, ``resolution``, ``workers``, ``scheduler`` and ``out``.

    Returns
    -------
    int
        The exit code, 0.

    Raises
    ------
    ValueError
        For an unknown case, preset or parameter, a bad ``--vary`` or ``--set``, or a
        ``--reference`` that is neither a number nor ``finest`` or comes without ``--metric``.
    """
    from mpsfsi.studies import ladder, run_study, write_study

    module = load_case(args.case)
    varies = _parse_varies(args.vary)
    fixed = _parse_sets(args.set)
    preset, _ = resolve_params(module.PRESETS, args.preset, {**fixed, **{k: v[0] for k, v in varies.items()}})
    for point in ladder(varies):
        module.scene(resolve_params(module.PRESETS, preset, {**fixed, **point})[1])  # validate all first
    reference = args.reference
    if reference is not None and reference != "finest":
        try:
            reference = float(reference)
        except ValueError:
            raise ValueError(f"--reference {reference!r}: give a number or 'finest'") from None
    if reference is not None and args.metric is None:
        raise ValueError(f"--reference {args.reference}: name the metric it refers to with --metric")
    out = Path(args.out) if args.out else Path("runs") / f"study-{args.case}-{preset}"
    rows = run_study(args.case, varies, preset, fixed, workers=args.workers, scheduler=args.scheduler)
    ran = next((r for r in rows if r.get("status") == "ok"), {})
    metric = args.metric or next((k[:-10] for k in ran if k.endswith("_rel_error") and ran[k] is not None), None)
    resolution = args.resolution or (next(iter(varies)) if len(varies) == 1 else None)
    info = write_study(rows, out, metric, resolution, reference, varied=list(varies))
    print(f"{len(rows)} runs -> {out}/study.csv; Pareto-optimal: {info['pareto']}")
    for i, r in enumerate(rows):
        mark = "*" if i in info["pareto"] else " "
        point = ", ".join(f"{k}={r[k]}" for k in varies)
        if metric not in r:
            print(f"   {point:40s} {r['status'][:60]}  {r['wall_time']:8.2f} s")
            continue
        err = (r[metric] - info["reference"]) / info["reference"] if "reference" in info else r.get(f"{metric}_rel_error")
        err_txt = f"{100 * err:+.3f} %" if err is not None else f"{r[metric]:.6g}"
        print(f" {mark} {point:40s} {metric} {err_txt:>12s}  {r['wall_time']:8.2f} s")
    for level, i in info["fastest_within"].items():
        best = (", ".join(f"{k}={rows[i][k]}" for k in varies) + f" ({rows[i]['wall_time']:.1f} s)"
                if i is not None else "none")
        print(f"fastest within {100 * level:g} %: {best}")
    if "order" in info:
        print(f"observed order {info['order']:.2f}, Richardson {metric} = {info['extrapolated']:.6g}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """The ``mpsfsi`` command: parse ``argv`` and run its subcommand (``run`` by default).

    Parameters
    ----------
    argv : list of str or None, optional
        The arguments; None for ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: that of the subcommand, 2 on a ``ValueError`` (bad input) and
        3 when the run diverged.
    """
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
    run.add_argument("--checkpoint-every", type=float, default=600.0, metavar="SECONDS",
                     help="wall-clock seconds between checkpoints (default 600; 0: only at the end and on Ctrl-C)")
    run.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    run.set_defaults(func=cmd_run)
    study = sub.add_parser("study", help="run a case over a ladder of parameters; table and plots")
    study.add_argument("case")
    study.add_argument("--preset")
    study.add_argument("--vary", action="append", default=[], metavar="KEY=A,B,C", required=True,
                       help="a parameter and its values; several --vary give every combination")
    study.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="fixed override")
    study.add_argument("--metric", help="metric whose error is studied (default: the first with a reference)")
    study.add_argument("--reference", metavar="VALUE|finest",
                       help="measure the metric's error against VALUE, or against the last (finest) run")
    study.add_argument("--resolution", help="parameter for the convergence plot (default: the only varied one)")
    study.add_argument("--workers", type=int, default=1, help="parallel processes on this machine")
    study.add_argument("--scheduler", help="Dask distributed scheduler address (tcp://host:port)")
    study.add_argument("--out", help="output folder (default runs/study-CASE-PRESET)")
    study.set_defaults(func=cmd_study)
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv if argv is not None else sys.argv[1:])])
    from mpsfsi.errors import DivergenceError

    try:
        return args.func(args)
    except ValueError as err:
        print(f"mpsfsi: error: {err}", file=sys.stderr)
        return 2
    except DivergenceError as err:
        print(f"mpsfsi: the run diverged: {err}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
