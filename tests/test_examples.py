"""Every script in examples/ runs and prints what it says it prints."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


def numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", line)]


def line_with(out: str, start: str) -> str:
    found = [ln for ln in out.splitlines() if ln.startswith(start)]
    assert found, f"no line starting {start!r} in:\n{out}"
    return found[0]


def check_computed_torque(out):
    err = numbers(line_with(out, "max |e| per joint (rad):"))
    assert len(err) == 3 and max(err) > 0.01  # the unknown 0.5 kg payload shows: centimetre-scale errors


def check_lkc_hybrid(out):
    e, s = numbers(line_with(out, "max ||e|| (rad):"))
    assert 0 < e < 0.1 and s > 0.1  # tracks, but ||s|| leaves the gamma = 0.1 tube with the 0.3 kg payload
    assert "theorem1=False" in line_with(out, "TheoremCheck(")  # as the design notes state for this payload


def check_suction_certificate(out):
    err = numbers(line_with(out, "max |e| (rad):"))
    cert_line = line_with(out, "certificate  :")
    *cert, violations = numbers(cert_line)
    assert len(err) == len(cert) == 6 and violations == 0
    assert all(0 < x <= b for x, b in zip(err, cert))  # the measured error inside its certificate, per joint


def check_estimating_suction(out):
    lo, hi = numbers(line_with(out, "payload interval at the end (kg):"))
    assert lo <= 0.1 <= hi and hi - lo < 0.06  # the 0.1 kg picked up, in a set well inside the declared 0-0.12 kg
    fixed, est = (numbers(line_with(out, start)) for start in ("fixed box ", "estimated "))
    assert fixed[3] == est[3] == 0  # no violation at any certified tick
    assert all(e < f for e, f in zip(est[:3], fixed[:3]))  # the estimated set's certificate is tighter per joint


def check_declare_from_logs(out):
    payload = [ln for ln in out.splitlines() if ln.strip().startswith("payload 0..1 kg")]
    lo, hi = numbers(payload[0].split("x in", 1)[1])[:2]
    assert lo <= -0.4 <= hi and hi - lo < 0.2  # the truth's 0.3 kg is x = -0.4 in the prior's 0-1 kg
    assert "held-back logs: the declaration encloses the logs" in out
    assert "|e| <=" in out  # its scenario designs


def check_runtime_shared_memory(out):
    """The plant in its own process at wall-clock 1 kHz: the ticks ran on both sides (a tick the controller
    missed is caught up and flagged "behind", never dropped from the count), and no certified tick exceeds its
    bound (the ticks the plant reports late are void; how many there are depends on the machine's scheduling, so
    it is printed, not asserted)."""
    plant, controller = numbers(line_with(out, "ticks: plant"))
    assert plant == controller == 1000  # every plant tick is a loop tick: one it missed it caught up (behind)
    misses = numbers(line_with(out, "deadline misses"))[-1]
    behind = [int(x) for x in re.findall(r"behind (\d+)", line_with(out, "loop flags:"))]
    share, violations = numbers(line_with(out, "certificate (rad):"))[-2:]
    assert violations == 0 and 0 <= share <= 1
    if misses == 0 and not behind:  # nothing went wrong: then the whole run after the transient is certified
        assert share >= 0.99


CHECKS = {"runtime_shared_memory": check_runtime_shared_memory, "estimating_suction": check_estimating_suction, "declare_from_logs": check_declare_from_logs, "computed_torque": check_computed_torque, "lkc_hybrid": check_lkc_hybrid,
          "suction_certificate": check_suction_certificate}


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs(path, capsys):
    runpy.run_path(str(path), run_name="__main__")
    CHECKS[path.stem](capsys.readouterr().out)  # a new example needs its check here


def test_there_are_examples():
    assert len(EXAMPLES) >= 3


def test_the_readme_example_runs(capsys):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("[") and out.count(",") == 2  # max |e| of the three joints


def test_the_readme_sweep_analysis_runs_on_a_sweep_folder(tmp_path, monkeypatch, capsys):
    """The README's pandas snippet, as pasted, on a small sweep over plant.payload written to out/sweep."""
    from robosmc.experiments.scenario import save_scenario, validate
    from robosmc.experiments.sweep import run_sweep

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    (code,) = [b.split("```", 1)[0] for b in readme.split("```python\n")[1:] if "read_frame" in b.split("```")[0]]
    save_scenario(validate({"duration": 0.1, "robot": {"model": "planar2"},
                            "trajectory": {"kind": "quintic", "start": [0.0, 0.5], "end": [0.3, 0.2],
                                           "duration": 0.1},
                            "controllers": [{"kind": "pd", "bandwidth": 10.0, "period": 0.001},
                                            {"kind": "computed-torque", "bandwidth": 10.0, "period": 0.001}]}),
                  tmp_path / "base.toml")
    (tmp_path / "sweep.toml").write_text('base = "base.toml"\n[axes]\n"plant.payload" = [0.0, 0.5]\n')
    monkeypatch.chdir(tmp_path)
    run_sweep("sweep.toml", "out/sweep", progress=False, report=False)
    capsys.readouterr()
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "plant.payload" in out and "computed-torque 2" in out and "pd 1" in out and out.count("0.5 ") == 2, out


def test_the_controller_package_example_runs_beside_suction_and_computed_torque(monkeypatch, tmp_path):
    """examples/my_controller (issue 32): the passivity-based law, written against the contract alone, tracks
    (its error within 2x computed torque's) and records what it promised; suction certifies; the extended-Fig. 3
    file is a valid extra."""
    import json
    import sys

    from robosmc.experiments.extra import load_extra
    from robosmc.experiments.run import run_scenario
    from robosmc.experiments.scenario import load_scenario

    example = Path(__file__).resolve().parents[1] / "examples" / "my_controller"
    monkeypatch.syspath_prepend(str(example))
    try:
        summary = json.loads(run_scenario(load_scenario(example / "pbc_vs_suction.toml"), tmp_path / "run",
                                          report=False).read_text())
        assert load_extra(example / "extra_fig3.toml")[0]["name"] == "passivity-based"
    finally:
        for name in [m for m in sys.modules if m.startswith("my_controller")]:
            del sys.modules[name]
    by = {r["name"].split(" | ")[1]: r for r in summary["runs"]}
    pbc, ct, suction = by["passivity-based"], by["computed-torque 3"], by["suction 2"]
    assert max(pbc["max_error"]) < 2 * max(ct["max_error"])  # measured 0.0203 against 0.0246 rad
    assert suction["certified_share"] == 1.0 and suction["violations_while_valid"] == 0
    assert pbc["params"]["controller"]["periods"] == [1e-3, 0.01]



def test_the_readme_runtime_snippet_runs_after_the_library_example(capsys):
    """The "In your own 1 kHz loop" snippet, as pasted, with the names the README's first example defines."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    first = readme.split("```python\n", 1)[1].split("```", 1)[0]
    loop = readme.split("## In your own 1 kHz loop", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    names: dict = {}
    exec(compile(first, "README.md", "exec"), names)
    capsys.readouterr()
    exec(compile(loop, "README.md", "exec"), names)
    counts = names["loop"].counts
    assert names["loop"].k == 2000 and set(counts) >= {"watchdog", "fallback", "torque_clipped"}
