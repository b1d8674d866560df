"""Command line: ``robosmc --version``, ``reproduce NAME``, ``run``, ``design``, ``report``, ``limits``, ``list``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .errors import RobosmcError


def _parser() -> argparse.ArgumentParser:
    from .experiments import EXPERIMENTS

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
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``robosmc`` command; returns the exit code."""
    from .experiments import EXPERIMENTS

    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            for name, fn in sorted(EXPERIMENTS.items()):
                doc = (fn.__module__ and sys.modules[fn.__module__].__doc__ or "").strip().splitlines()
                print(f"{name:12s} {doc[0] if doc else ''}")
            return 0
        if args.command == "run":
            from .experiments.run import run_scenario
            from .experiments.scenario import load_scenario

            print(f"wrote {run_scenario(load_scenario(args.scenario), args.out)}")
            return 0
        if args.command == "design":
            from .experiments.run import design_scenario
            from .experiments.scenario import load_scenario

            print(design_scenario(load_scenario(args.scenario)))
            return 0
        if args.command == "sweep":
            from .experiments.sweep import run_sweep

            if args.workers < 1:
                print(f"robosmc: error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
                return 2
            print(f"wrote {run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume)}")
            return 0
        if args.command == "report":
            from .experiments.run import regenerate_report

            if not (args.dir / "summary.json").is_file():
                print(f"robosmc: error: {args.dir}/summary.json does not exist", file=sys.stderr)
                return 2
            print(f"wrote {regenerate_report(args.dir)}")
            return 0
        if args.command == "limits":
            from .design import bandwidth_limit, sampling_limit, structural_limit

            if args.mode_hz is not None:
                print(structural_limit(args.mode_hz))
            if args.sampling_hz is not None:
                print(sampling_limit(args.sampling_hz, args.delay))
            best = bandwidth_limit(structural_frequency=args.mode_hz, sampling_rate=args.sampling_hz, delay=args.delay)
            print(f"admissible bandwidth: lambda < {best.value:.4g} rad/s")
            return 0
        summary = EXPERIMENTS[args.name](args.out)
        print(f"wrote {summary}")
        return 0
    except RobosmcError as exc:
        print(f"robosmc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
