"""Command line: ``robosmc --version``, ``reproduce NAME``, ``run``, ``design``, ``declare``, ``sweep``,
``compare``, ``report``, ``limits``, ``list``, ``schema``. Each command imports what it needs when it runs, so
``--help`` starts at once."""

from __future__ import annotations

import argparse
import json
import sys
import traceback
import warnings
from pathlib import Path

from . import __version__
from .errors import RobosmcError


def _parser() -> argparse.ArgumentParser:
    from .experiments import EXPERIMENTS  # names and descriptions only: no experiment is imported

    p = argparse.ArgumentParser(prog="robosmc",
                                description="Robust control of robot manipulators by sliding control.")
    p.add_argument("--version", action="version", version=f"robosmc {__version__}")
    p.add_argument("--debug", action="store_true", help="on an internal error, print its traceback")
    p.add_argument("--verbose", action="store_true", help="errors in full (a parser's several lines)")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run a paper reproduction or the demo, write summary.json and figures")
    r.add_argument("name", choices=sorted(EXPERIMENTS), help="experiment name")
    r.add_argument("--out", required=True, type=Path, help="output directory")
    r.add_argument("--extra", type=Path, default=None,
                   help="a TOML file of [[controllers]] tables run beside the paper's (lkc-fig3): rows, figures; "
                        "the claims stay the paper's")
    sub.add_parser("list", help="list the experiments")
    run = sub.add_parser("run", help="simulate a TOML scenario: results, summary.json, figures, report.md")
    run.add_argument("scenario", type=Path)
    run.add_argument("--out", required=True, type=Path)
    run.add_argument("--no-report", action="store_true",
                     help="write summary.json, results and figures but not report.md/report.html "
                          "(robosmc report DIR writes them later)")
    run.add_argument("--strict", action="store_true",
                     help="exit 3 when a suction design is refused or a stated certificate does not hold on every "
                          "tick after settling")
    _budget_options(run)
    des = sub.add_parser("design", help="bandwidth limits, balance numbers and predicted precision of a scenario")
    des.add_argument("scenario", type=Path)
    _design_options(des)
    _budget_options(des)
    sw = sub.add_parser("sweep", help="run a sweep file on a process pool or a Dask cluster (resumable)")
    sw.add_argument("sweep", type=Path)
    sw.add_argument("--out", required=True, type=Path)
    sw.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    sw.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:port)")
    sw.add_argument("--resume", action="store_true", help="continue a sweep: run only what is missing")
    sw.add_argument("--no-report", action="store_true", help="no report.md/report.html (robosmc report DIR)")
    _budget_options(sw)
    rep = sub.add_parser("report", help="regenerate figures and report.md of an output directory, no simulation")
    rep.add_argument("dir", type=Path)
    lim = sub.add_parser("limits", help="the largest admissible bandwidth lambda (S85 §2.3.1, Remark 1)")
    lim.add_argument("--mode-hz", type=float, help="lowest unmodeled structural mode (Hz)")
    lim.add_argument("--sampling-hz", type=float, help="sampling rate (Hz)")
    lim.add_argument("--delay", type=float, default=0.0, help="processing delay (s)")
    _declare_options(sub.add_parser("declare", help="the smallest declaration that encloses logs of the robot, "
                                                    "or --check one"))
    cmp = sub.add_parser("compare", help="the controllers of sweep folders side by side: median and spread per "
                                         "level, wins per plant, certificates")
    cmp.add_argument("dirs", type=Path, nargs="+", help="sweep output folders")
    cmp.add_argument("--metric", default="max_error", help="the metric compared (default max_error: its largest "
                                                           "joint)")
    cmp.add_argument("--out", type=Path, default=None, help="also plot it to this PNG")
    sch = sub.add_parser("schema", help="the JSON Schema of scenario files (for editors that check TOML)")
    sch.add_argument("--sweep", action="store_true", help="the schema of sweep files instead")
    sch.add_argument("--out", type=Path, default=None, help="write it to this file instead of printing it")
    return p


def _declare_options(dec: argparse.ArgumentParser) -> None:
    """``robosmc declare``'s arguments."""
    dec.add_argument("scenario", type=Path,
                     help="the robot, and the prior: a controller's [controllers.uncertainty]")
    dec.add_argument("--log", type=Path, nargs="+", required=True,
                     help="logs (CSV or Parquet: t, q1.., qd1.., tau1.. in s, rad, rad/s, N·m; or NPZ: t, q, qd, "
                          "tau), tau held from each row's time to the next")
    dec.add_argument("--check", action="store_true",
                     help="check the scenario's declaration as written against the logs instead (exit 3 when it "
                          "does not enclose them)")
    dec.add_argument("--holdout", type=Path, nargs="+", default=[],
                     help="logs the declaration found is checked on, not used to find it (exit 3 when it does not "
                          "enclose them)")
    dec.add_argument("--controller", default=None, help="the controller whose table is the prior, by name "
                                                        "(default: the first with one)")
    dec.add_argument("--position-noise", type=float, default=0.0, help="|q - q_meas| bound, rad (encoder)")
    dec.add_argument("--velocity-noise", type=float, default=0.0, help="|qd - qd_meas| bound, rad/s")
    dec.add_argument("--torque-noise", type=float, default=0.0, help="|tau - tau_meas| bound, N·m")
    dec.add_argument("--friction", type=_numbers, default=None, metavar="VISCOUS_MAX,COULOMB_MAX",
                     help="identify friction b qd + F tanh(qd/vs) per joint too, b in [0, VISCOUS_MAX] "
                          "(N·m·s/rad), F in [0, COULOMB_MAX] (N·m); the prior must model none")
    dec.add_argument("--velocity-scale", type=float, default=0.01, help="vs of the friction family, rad/s")
    dec.add_argument("--window", type=int, nargs="+", default=None,
                     help="samples per interval (default 1; with noise 2 5 10, all used)")
    dec.add_argument("--out", type=Path, default=None,
                     help="write the scenario with the declaration found (TOML) and its numbers (.json)")


def _design_options(des: argparse.ArgumentParser) -> None:
    """``robosmc design``'s precision and search options."""
    des.add_argument("--precision", type=float, nargs="+", default=None,
                     help="required |e| (rad), one or one per joint: the lambda per joint that achieves it, and a "
                          "search of the choices below for the designs that certify it")
    des.add_argument("--tip-precision", type=float, default=None,
                     help="required tool error (m): the choices below that keep the tool frame ([tool] frame, a "
                          "Cartesian motion's, or the tip) within it, judged on its guaranteed tube")
    des.add_argument("--rates", type=_numbers, default=None,
                     help="control rates allowed, Hz, comma-separated (default: the controller's own), e.g. "
                          "1000,2000,4000")
    des.add_argument("--slower", type=_numbers, default=[1.0, 2.0],
                     help="the motion's time factors allowed, each >= 1 (default 1,2: as given, twice as long)")
    des.add_argument("--structures", type=lambda v: [x.strip() for x in v.split(",")], default=["full"],
                     help="design structures tried, comma-separated among full, arm-wrist, per-joint "
                          "(default full)")
    des.add_argument("--surfaces", type=lambda v: [x.strip() for x in v.split(",")], default=None,
                     help="sliding surfaces tried, comma-separated among integral (S85 37), plain (s = e' + "
                          "lambda e) (default: the controller's own)")
    des.add_argument("--friction", type=lambda v: [x.strip() for x in v.split(",")], default=["compensated"],
                     help="the file's friction: compensated, bounded, or both comma-separated (default "
                          "compensated; bounded: (1 + margin) x the file's values, no compensation)")
    des.add_argument("--pieces", type=_whole_numbers, default=None,
                     help="the declared payload's range bounded in this many pieces, comma-separated (default: "
                          "the controller's uncertainty.pieces; more pieces: smaller bounds on a light arm, each "
                          "tick's bounds that many times), e.g. 1,8")
    des.add_argument("--controller", default=None, help="the suction controller searched, by name (default: the "
                                                        "first)")
    des.add_argument("--write", type=Path, default=None,
                     help="write search.json and the certifying options as scenario files here")
    des.add_argument("--workers", type=int, default=1, help="local processes designing options (default 1)")


def _budget_options(p: argparse.ArgumentParser) -> None:
    from .experiments.budget import DEFAULT_MAX_MEMORY, DEFAULT_MAX_TICKS

    p.add_argument("--max-ticks", type=float, default=DEFAULT_MAX_TICKS,
                   help=f"refuse a scenario whose plant steps exceed this (default {DEFAULT_MAX_TICKS:.0e})")
    p.add_argument("--max-memory", type=float, default=DEFAULT_MAX_MEMORY,
                   help=f"refuse a scenario whose recorded data would exceed this many GiB (default "
                        f"{DEFAULT_MAX_MEMORY:g})")


def _one_line(message: str, verbose: bool = False) -> str:
    """A message on one line (a parser's several lines joined), unless ``verbose``."""
    if verbose:
        return message
    return " | ".join(line.strip() for line in message.splitlines() if line.strip())


def _fail(message: str, verbose: bool = False) -> int:
    print(f"robosmc: error: {_one_line(message, verbose)}", file=sys.stderr)
    return 2


def _budget(args):
    from .experiments.budget import Budget

    if not (args.max_ticks > 0 and args.max_memory > 0):
        raise RobosmcError(f"--max-ticks and --max-memory must be > 0, got {args.max_ticks:g}, "
                           f"{args.max_memory:g}")
    return Budget(max_ticks=args.max_ticks, max_memory_gib=args.max_memory)


def _list(args) -> int:
    from .experiments import EXPERIMENTS

    for name, (_, doc) in sorted(EXPERIMENTS.items()):
        print(f"{name:18s} {doc}")
    return 0


def _run(args) -> int:
    from .experiments.run import run_scenario
    from .experiments.scenario import load_scenario

    path = Path(run_scenario(load_scenario(args.scenario), args.out, budget=_budget(args),
                             report=not args.no_report))
    print(f"wrote {path}")
    summary = json.loads(path.read_text())
    print(run_table(summary))
    failed = strict_failures(summary)
    if args.strict and failed:
        print(f"robosmc: --strict: {'; '.join(failed)}", file=sys.stderr)
        return STRICT_EXIT
    return 0


#: the exit code of ``run --strict`` when a certificate was refused or did not hold
STRICT_EXIT = 3


def _worst(r: dict) -> tuple[str, str]:
    """The largest error with its joint, and the certificate on that joint (or why there is none)."""
    e = r.get("max_error") or []
    if not e or any(v is None for v in e):
        return "diverged" if r.get("diverged") else "-", "-"
    j = max(range(len(e)), key=lambda k: e[k])
    B = r.get("predicted_bound")
    return f"{e[j]:.3g} (joint {j + 1})", "none stated" if B is None else f"{B[j]:.3g}"


def run_table(summary: dict) -> str:
    """Per controller of a run: its largest error, the certificate on that joint, the certified share of the
    ticks after settling, and what else to know (diverged, violations at certified ticks, undeclared effects,
    refused), one line each."""
    runs = summary.get("runs", [])
    tool = any("tool_frame" in r for r in runs)  # a tool frame: its error and tube (mm) too
    head = ("controller", "max |e| rad", "certificate rad", "certified") + (("tool error mm", "tube mm")
                                                                            if tool else ()) + ("flags",)
    rows = []
    for r in runs:
        worst, bound = _worst(r)
        share = r.get("certified_share")
        flags = [f"diverged at {r['diverged_at']:g} s" for _ in [0] if r.get("diverged")]
        if r.get("violations_while_valid"):
            flags.append(f"{r['violations_while_valid']} violations at certified ticks")
        if r.get("tool_tube_violations"):
            flags.append(f"{r['tool_tube_violations']} certified ticks outside the tool's tube")
        if r.get("tool_tube_void_cause"):
            flags.append("tube void: the plant's kinematics differ")
        mm = (lambda v: "-" if v is None else f"{1e3 * v:.3g}")
        extra = (mm(r.get("tool_error_max_after_settle")), mm(r.get("tool_tube_radius_max"))) if tool else ()
        if r.get("undeclared"):
            flags.append(f"{len(r['undeclared'])} undeclared effects")
        if r.get("uncertified"):
            flags.append(f"uncertified: {r['uncertified']}")
        rows.append((r["name"].split(" | ")[-1], worst, bound, "-" if share is None else f"{100 * share:.1f}%",
                     *extra, ", ".join(flags) or "-"))
    for label, why in (summary.get("refused") or {}).items():
        rows.append((label, "-", "refused", "-", *(("-", "-") if tool else ()), why.get("message", "")[:120]))
    widths = [max(len(str(row[k])) for row in [head, *rows]) for k in range(len(head))]
    return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in [head, *rows])


def strict_failures(summary: dict) -> list[str]:
    """What ``--strict`` fails on: a refused design, and a run that states a certificate but is not certified on
    every tick after settling, violates at a certified tick or diverged, or whose tool tube is left or void."""
    out = [f"{label}: refused" for label in (summary.get("refused") or {})]
    for r in summary.get("runs", []):
        if r.get("predicted_bound") is None:
            continue
        name = r["name"].split(" | ")[-1]
        if r.get("diverged"):
            out.append(f"{name}: diverged")
        elif r.get("violations_while_valid"):
            out.append(f"{name}: {r['violations_while_valid']} violations at certified ticks")
        elif (r.get("certified_share") or 0.0) < 1.0:
            out.append(f"{name}: certified on {100 * (r.get('certified_share') or 0.0):.1f}% of the ticks after "
                       f"settling")
        elif r.get("tool_tube_violations") or r.get("tool_tube_void_cause"):
            out.append(f"{name}: the tool's tube " + (f"left at {r['tool_tube_violations']} certified ticks"
                                                      if r.get("tool_tube_violations") else
                                                      f"void ({r['tool_tube_void_cause']})"))
    return out


def _design(args) -> int:
    from .experiments.run import design_scenario
    from .experiments.scenario import load_scenario

    if args.precision is not None and min(args.precision) <= 0:
        return _fail(f"--precision must be > 0 rad, got {args.precision}")
    precision = args.precision
    if precision is not None and len(precision) == 1:
        precision = precision[0]
    sc = load_scenario(args.scenario)
    if args.tip_precision is not None:
        return _design_tip(sc, args)
    if precision is None:
        print(design_scenario(sc, precision=None, budget=_budget(args)))
        return 0
    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    from .experiments.precision_search import search_designs

    if not any(c["kind"] == "suction" for c in sc["controllers"]):
        print(design_scenario(sc, precision=precision, budget=_budget(args)))
        return 0
    found = search_designs(sc, precision, rates=args.rates, slower=args.slower, structures=args.structures,
                           frictions=args.friction, controller=args.controller, workers=args.workers,
                           pieces=args.pieces, surfaces=args.surfaces)
    print(design_scenario(sc, precision=precision, budget=_budget(args)))
    print(found.summary())
    if args.write is not None:
        paths = found.write(args.write)
        print(f"wrote {args.write / 'search.json'}" + (f" and {', '.join(p.name for p in paths)} (robosmc run "
                                                          f"FILE --out DIR runs one)" if paths else ""))
    else:
        print("(--write DIR writes the options as scenario files)")
    return 0


def _design_tip(sc: dict, args) -> int:
    """``robosmc design FILE --tip-precision P``: the choices that keep the tool within ``P`` metres."""
    from .experiments.tip_precision import search_tip

    if not args.tip_precision > 0:
        return _fail(f"--tip-precision must be > 0 m, got {args.tip_precision}")
    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    found = search_tip(sc, args.tip_precision, rates=args.rates, slower=args.slower, structures=args.structures,
                       frictions=args.friction, controller=args.controller, workers=args.workers,
                       pieces=args.pieces, surfaces=args.surfaces)
    print(found.summary())
    if args.write is not None:
        paths = found.write(args.write)
        print(f"wrote {args.write / 'tip_search.json'}" + (f" and {', '.join(p.name for p in paths)} (robosmc "
                                                              f"run FILE --out DIR runs one)" if paths else ""))
    return 0


def _declare(args) -> int:
    from .experiments.declare import check_scenario, declare_scenario
    from .experiments.scenario import load_scenario
    from .identification import FrictionFamily, MeasurementBounds

    bounds = MeasurementBounds(args.position_noise, args.velocity_noise, args.torque_noise)
    bounds.per_joint(1)  # a negative bound is refused before any log is read
    sc = load_scenario(args.scenario)
    if args.check:
        c = check_scenario(sc, args.log, controller=args.controller, bounds=bounds, window=args.window)
        print(f"{args.scenario.name}: the declaration {c.text()}")
        return 0 if c.encloses else STRICT_EXIT
    friction = None
    if args.friction is not None:
        if len(args.friction) != 2:
            return _fail(f"--friction takes VISCOUS_MAX,COULOMB_MAX (two numbers), got {args.friction}")
        friction = FrictionFamily(args.friction[0], args.friction[1], args.velocity_scale)
    found = declare_scenario(sc, args.log, holdout=args.holdout, controller=args.controller, bounds=bounds,
                             friction=friction, window=args.window)
    print(found.summary())
    if args.out is not None:
        toml, js = found.write(args.out)
        print(f"wrote {toml} (robosmc design {toml} --precision P designs on it) and {js}")
    else:
        print("(--out FILE.toml writes the scenario with this declaration)")
    return 0 if found.holdout is None or found.holdout.encloses else STRICT_EXIT


def _compare(args) -> int:
    from .experiments.compare import compare

    found = compare(args.dirs, args.metric)
    print(found.text())
    if args.out is not None:
        print(f"wrote {found.plot(args.out)}")
    return 0


def _numbers(text: str) -> list[float]:
    """A comma-separated list of numbers (an argparse type)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _whole_numbers(text: str) -> list[int]:
    """A comma-separated list of whole numbers (an argparse type)."""
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, e.g. 1,8, got {text!r}") \
            from None


def _sweep(args) -> int:
    from .experiments.sweep import run_sweep

    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    path = run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                     budget=_budget(args), progress=sys.stderr.isatty(), report=not args.no_report)
    print(f"wrote {path}")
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
    from .experiments import scenario, sweep

    text = json.dumps(sweep.json_schema(), indent=1) if args.sweep else scenario.json_schema_text()
    if args.out is None:
        print(text)
    else:
        args.out.write_text(text + "\n")
        print(f"wrote {args.out}")
    return 0


def _reproduce(args) -> int:
    from .experiments import experiment

    run = experiment(args.name)
    if args.extra is not None:
        import inspect

        if "extra" not in inspect.signature(run).parameters:
            return _fail(f"--extra: {args.name} takes no extra controllers (lkc-fig3 does)")
        path = Path(run(args.out, extra=args.extra))
    else:
        path = Path(run(args.out))
    print(f"wrote {path}")
    print(claims_digest(json.loads(path.read_text()), path.parent))
    return 0


def claims_digest(summary: dict, folder: Path) -> str:
    """What a reproduction found, in a few lines for the console: how many of its claims hold, each one that
    does not with the numbers it compared, and where the reports are."""
    claims = summary.get("claims", {})
    details = summary.get("claim_details", {})
    held = sum(1 for v in claims.values() if v)
    lines = [f"{summary.get('experiment', 'summary')}: {held} of {len(claims)} claims hold"]
    lines += [f"  does not hold: {name}: {details.get(name, {}).get('detail', '')}"[:300]
              for name, v in claims.items() if not v]
    lines += [f"  report: {folder / name}" for name in ("report.html", "report.md") if (folder / name).is_file()]
    return "\n".join(lines)


COMMANDS = {"list": _list, "run": _run, "design": _design, "declare": _declare, "compare": _compare,
            "sweep": _sweep, "report": _report, "limits": _limits,
            "schema": _schema, "reproduce": _reproduce}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``robosmc`` command; returns the exit code.

    0: done. 2: a user error (bad arguments, an invalid scenario, sweep or
    robot file, a refused budget, a file that cannot be read or written),
    one line on stderr naming the key or file. 1: an internal error, which
    is a bug: one line, and its traceback with ``--debug``. 3: ``run
    --strict`` found a refused design or a certificate that did not hold.
    """
    args = _parser().parse_args(argv)
    with warnings.catch_warnings():
        if not args.verbose:  # overflow in a diverging run is reported as its divergence, not as warnings
            warnings.simplefilter("ignore", RuntimeWarning)
        return _dispatch(args)


def _dispatch(args) -> int:
    try:
        return COMMANDS[args.command](args)
    except RobosmcError as exc:
        return _fail(str(exc), args.verbose)
    except OSError as exc:  # a file or folder the user named: missing, unwritable, a name too long
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}", args.verbose)
    except KeyboardInterrupt:
        print("robosmc: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last resort: a bug, said as one
        if args.debug:
            traceback.print_exc()
        print(f"robosmc: internal error (a bug, please report it): {type(exc).__name__}: "
              f"{_one_line(str(exc))}" + ("" if args.debug else " (run with --debug for the traceback)"),
              file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
