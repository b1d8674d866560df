"""Command line: ``robosmc --version``, ``robosmc reproduce NAME --out DIR``."""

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
        summary = EXPERIMENTS[args.name](args.out)
        print(f"wrote {summary}")
        return 0
    except RobosmcError as exc:
        print(f"robosmc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
