"""A fuzzer for scenario and sweep files: mutations of the example files, run through the command line.

Each case is one mutation of an example file (a key deleted, a value
replaced by a wrong type, a non-finite, extreme or zero number, a list of a
wrong length, an unknown key or name, a bad path, unicode, a NUL, or raw
non-UTF-8 bytes), written to a fresh folder and run as ``robosmc run`` (or
``robosmc sweep``) would be, with the scenario's duration first cut to a
few ticks so that a run that is accepted finishes quickly (a mutation may
still set a long one: the work budget must refuse it). The outcome is one
of:

``ok``
    exit 0 and nothing lost: a result file per controller, no metric
    ``null`` in a run that is not flagged ``diverged``;
``refused``
    exit 2 with one line on stderr;
``unexpected``
    anything else (exit 1, a traceback, a second line, a loss).

The default suite runs a few hundred derandomised cases
(``tests/test_fuzz.py``); ``make fuzz`` runs ``python -m tests.fuzzing
--cases 10000`` and prints the counts (docs/robustness.md).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import random
import tempfile
import time
import tomllib
from collections import Counter
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SHORT = 0.01  # s: every base scenario cut to this duration before mutating
MAX_TICKS = 20_000  # the fuzz run's work budget (ticks): a mutation asking for more must be refused


def _bases() -> dict[str, dict]:
    out = {}
    for p in sorted(EXAMPLES.glob("*.toml")):
        data = tomllib.loads(p.read_text())
        if "duration" in data:
            data["duration"], data["settle_time"] = SHORT, 0.0
            if isinstance(data.get("trajectory"), dict) and "duration" in data["trajectory"]:
                data["trajectory"]["duration"] = min(SHORT, data["trajectory"]["duration"])
        out[p.name] = data
    return out


WEIRD_VALUES = [
    None, "x", "", "名前", "a" * 300, "bad\x00name", True, False, 0, -1, 1, 7, 1.7, -3.5, 2**64, 10**31,
    float("nan"), float("inf"), -float("inf"), 1e308, 5e-324, 1e-300, 1e-9, 1e9, [], [1], [0, 0], [1.0, 2.0, 3.0, 4.0],
    [[1, 2], [3]], ["a"], {}, {"x": 1}, "/proc/nonexistent", "../../../etc/passwd", "missing_file.urdf",
]


def _paths(x, prefix=()):
    """Every (path, value) in a nested dict/list."""
    yield prefix, x
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _paths(v, prefix + (i,))


def _set(root, path, value):
    node = root
    for p in path[:-1]:
        node = node[p]
    if value is None:
        if isinstance(node, dict):
            node.pop(path[-1], None)
        else:
            node.pop(path[-1])
    else:
        node[path[-1]] = value


def mutate(data: dict, rng: random.Random) -> dict:
    """One to three random mutations of a copy of ``data``."""
    out = json.loads(json.dumps(data))
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        paths = [p for p, _ in _paths(out) if p]
        if not paths:
            break
        path = rng.choice(paths)
        kind = rng.random()
        if kind < 0.15:  # an unknown key next to it
            parent = out
            for p in path[:-1]:
                parent = parent[p]
            if isinstance(parent, dict):
                parent[rng.choice(["unknown", "Kv ", "bandwith", "ключ"])] = rng.choice([1, "x", [1]])
            continue
        if kind < 0.3:  # scale a number
            node = out
            for p in path:
                node = node[p]
            if isinstance(node, (int, float)) and not isinstance(node, bool):
                _set(out, path, type(node)(node * rng.choice([-1, 0, 10, 1e6, 1e-6])) if isinstance(node, float)
                     else int(node * rng.choice([-1, 0, 10, 1000])))
                continue
        value = rng.choice(WEIRD_VALUES)
        _set(out, path, json.loads(json.dumps(value)) if value is not None else None)
    return out


def _encode(data: dict, rng: random.Random) -> bytes:
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # e.g. a nan tomli_w refuses: write it by hand
        text = tomli_w.dumps({k: v for k, v in data.items() if not isinstance(v, float)}) + "\nseed = nan\n"
    raw = text.encode("utf-8")
    if rng.random() < 0.03:  # raw non-UTF-8 bytes somewhere
        i = rng.randrange(len(raw) + 1)
        raw = raw[:i] + b"\xff\xfe\x80" + raw[i:]
    return raw


def _lost(out: Path) -> str | None:
    """What an exit-0 run lost: a missing result file or a null metric in a run not flagged as diverged."""
    summary = json.loads((out / "summary.json").read_text())
    runs = summary["runs"]
    sc = summary.get("scenario", {})
    if sc.get("outputs", {}).get("results", True):
        files = list((out / "results").glob("*.npz")) if (out / "results").is_dir() else []
        if len(files) != len(runs):
            return f"{len(runs)} runs, {len(files)} result files"
    for r in runs:
        if not r.get("diverged") and (r.get("rms_error") is None or r.get("max_error") is None):
            return f"run {r['name']!r}: null metric, not flagged as diverged"
    return None


def run_case(raw: bytes, folder: Path, *, command: str = "run", name: str = "case.toml",
             report: bool = True) -> tuple[str, str]:
    """Write ``raw`` into ``folder`` (beside copies of the example files) and run the command line on it
    (``report=False``: with ``--no-report``, as the default suite does: the reports are ``make fuzz``'s)."""
    from robosmc.cli import main

    for base_name, data in _bases().items():  # the short versions, which a sweep's base then names
        (folder / base_name).write_text(tomli_w.dumps(data))
    f = folder / name
    f.write_bytes(raw)
    out = folder / "out"
    err = io.StringIO()
    argv = [command, str(f), "--out", str(out), "--max-ticks", str(MAX_TICKS)] + ([] if report else ["--no-report"])
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    except BaseException as exc:  # noqa: BLE001 - the outcome being measured
        return "unexpected", f"{type(exc).__name__}: {exc}"[:300]
    message = err.getvalue().strip()
    if code == 2 and message and "\n" not in message:
        return "refused", message[:300]
    if code == 0:
        lost = _lost(out) if command == "run" else None
        return ("unexpected", f"silent loss: {lost}") if lost else ("ok", "")
    return "unexpected", f"exit {code}: {message[:300]}"


def case(seed: int, *, bases: dict | None = None) -> tuple[str, bytes]:
    """The base file's name and the mutated bytes of case ``seed`` (deterministic)."""
    rng = random.Random(seed)
    bases = bases or _bases()
    name = rng.choice(sorted(bases))
    return name, _encode(mutate(bases[name], rng), rng)


def fuzz(cases: int, *, start: int = 0, verbose: bool = False) -> Counter:
    """Run ``cases`` cases; return the outcome counts (and print the unexpected ones)."""
    bases, counts, signatures = _bases(), Counter(), Counter()
    for seed in range(start, start + cases):
        name, raw = case(seed, bases=bases)
        command = "sweep" if name.startswith("sweep") else "run"
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            outcome, message = run_case(raw, Path(tmp), command=command, name=name if command == "sweep" else
                                        "case.toml")
            if time.perf_counter() - t0 > 60:
                outcome, message = "unexpected", f"took {time.perf_counter() - t0:.0f} s: {message}"
        counts[outcome] += 1
        if outcome == "unexpected":
            signatures[message.split(":")[0]] += 1
            print(f"case {seed} ({name}): {message}")
        elif verbose:
            print(f"case {seed} ({name}): {outcome} {message}")
    return counts


def command_line(run, description: str, cases: int) -> None:  # pragma: no cover
    """A fuzzer's command line (``--cases``, ``--start``, ``--verbose``): ``run(cases, start=, verbose=)``'s
    counts and the time taken, printed."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--cases", type=int, default=cases)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args()
    t = time.perf_counter()
    print(dict(run(a.cases, start=a.start, verbose=a.verbose)), f"{time.perf_counter() - t:.0f} s")


if __name__ == "__main__":  # pragma: no cover
    command_line(fuzz, "fuzz robosmc's scenario and sweep files", 10_000)
