"""Command line: ``robosmc --version``, ``reproduce NAME``, ``run``, ``design``, ``sweep``, ``report``, ``limits``,
``list``, ``schema``. Each command imports what it needs when it runs, so ``--help`` starts at once."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .errors import RobosmcError


def _parser() -> argparse.ArgumentParser:
    from .experiments import EXPERIMENTS  # names and descriptions only: no experiment is imported

    p = argparse.ArgumentParser(prog="robosmc", description="Robust control of robot manipulators by sliding control.")
    p.add_argument("--version", action="version", version=f"robosmc {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run a paper reproduction or the demo, write summary.json and figures")
    r.add_argument("name", choices=sorted(EXPERIMENTS), help="experiment name")
    r.add_argument("--out", required=True, type=Path, help="output directory")
    sub.add_parser("list", help="list the experiments")
    run = sub.add_parser("run", help="simulate a TOML scenario: results, summary.json, figures, report.md")
    run.add_argument("scenario", type=Path)
    run.add_argument("--out", required=True, type=Path)
    des = sub.add_parser("design", help="bandwidth limits, balance numbers and predicted precision of a scenario")
    des.add_argument("scenario", type=Path)
    des.add_argument("--precision", type=float, nargs="+", default=None,
                     help="required |e| (rad), one or one per joint: the lambda per joint that achieves it")
    sw = sub.add_parser("sweep", help="run a sweep file on a process pool or a Dask cluster (resumable)")
    sw.add_argument("sweep", type=Path)
    sw.add_argument("--out", required=True, type=Path)
    sw.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    sw.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:port)")
    sw.add_argument("--resume", action="store_true", help="continue a sweep: run only what is missing")
    rep = sub.add_parser("report", help="regenerate figures and report.md of an output directory, no simulation")
    rep.add_argument("dir", type=Path)
    lim = sub.add_parser("limits", help="the largest admissible bandwidth lambda (S85 §2.3.1, Remark 1)")
    lim.add_argument("--mode-hz", type=float, help="lowest unmodeled structural mode (Hz)")
    lim.add_argument("--sampling-hz", type=float, help="sampling rate (Hz)")
    lim.add_argument("--delay", type=float, default=0.0, help="processing delay (s)")
    sch = sub.add_parser("schema", help="the JSON Schema of scenario files (for editors that check TOML)")
    sch.add_argument("--out", type=Path, default=None, help="write it to this file instead of printing it")
    return p


def _fail(message: str) -> int:
    print(f"robosmc: error: {message}", file=sys.stderr)
    return 2


def _list(args) -> int:
    from .experiments import EXPERIMENTS

    for name, (_, doc) in sorted(EXPERIMENTS.items()):
        print(f"{name:18s} {doc}")
    return 0


def _run(args) -> int:
    from .experiments.run import run_scenario
    from .experiments.scenario import load_scenario

    print(f"wrote {run_scenario(load_scenario(args.scenario), args.out)}")
    return 0


def _design(args) -> int:
    from .experiments.run import design_scenario
    from .experiments.scenario import load_scenario

    if args.precision is not None and min(args.precision) <= 0:
        return _fail(f"--precision must be > 0 rad, got {args.precision}")
    precision = None if args.precision is None else (args.precision[0] if len(args.precision) == 1 else args.precision)
    print(design_scenario(load_scenario(args.scenario), precision=precision))
    return 0


def _sweep(args) -> int:
    from .experiments.sweep import run_sweep

    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    print(f"wrote {run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume)}")
    return 0


def _report(args) -> int:
    from .experiments.run import regenerate_report

    if not (args.dir / "summary.json").is_file():
        return _fail(f"{args.dir}/summary.json does not exist")
    print(f"wrote {regenerate_report(args.dir)}")
    return 0


def _limits(args) -> int:
    from .design import bandwidth_limit, sampling_limit, structural_limit

    if args.mode_hz is not None:
        print(structural_limit(args.mode_hz))
    if args.sampling_hz is not None:
        print(sampling_limit(args.sampling_hz, args.delay))
    best = bandwidth_limit(structural_frequency=args.mode_hz, sampling_rate=args.sampling_hz, delay=args.delay)
    print(f"admissible bandwidth: lambda < {best.value:.4g} rad/s")
    return 0


def _schema(args) -> int:
    from .experiments.scenario import json_schema_text

    if args.out is None:
        print(json_schema_text())
    else:
        args.out.write_text(json_schema_text() + "\n")
        print(f"wrote {args.out}")
    return 0


def _reproduce(args) -> int:
    from .experiments import experiment

    print(f"wrote {experiment(args.name)(args.out)}")
    return 0


COMMANDS = {"list": _list, "run": _run, "design": _design, "sweep": _sweep, "report": _report, "limits": _limits,
            "schema": _schema, "reproduce": _reproduce}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``robosmc`` command; returns the exit code (0 done, 2 a user error)."""
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except RobosmcError as exc:
        return _fail(str(exc))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
