"""The command line and the demo's summary.json (shape fixed by docs/outputs.md)."""

from __future__ import annotations

import html
import json
import re
import subprocess
import sys

import pytest

from robosmc import __version__
from robosmc.cli import main

from .helpers import assert_claims, assert_reports_render

RUN_FIELDS = {
    "name", "robot", "controller", "law", "params", "payload", "T_beta", "outside_declared_bounds",
    "expect_violation", "max_error", "rms_error", "max_error_after_settle", "predicted_bound",
    "bound_violations", "chattering", "max_torque", "diverged", "diverged_at",
}


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"robosmc {__version__}"


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "robosmc.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and __version__ in out.stdout


def test_unknown_experiment_is_refused(capsys):
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "nope", "--out", "x"])
    assert info.value.code == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_demo_writes_summary_and_figures(tmp_path, capsys):
    assert main(["reproduce", "demo", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # the console says what was found, not only where (issue 28, item 1): the claims' count and the report
    printed = capsys.readouterr().out
    held = sum(summary["claims"].values())
    assert f"demo: {held} of {len(summary['claims'])} claims hold" in printed
    assert f"report: {tmp_path / 'report.html'}" in printed
    assert summary["experiment"] == "demo"
    assert summary["robosmc_version"] == __version__
    assert summary["created"].endswith("Z")
    assert summary["claims"] and all(isinstance(v, bool) for v in summary["claims"].values())
    assert_claims(summary, {"computed_torque_exact_model_precise": True, "model_error_degrades_computed_torque": True,
                            "integral_action_reduces_final_error": True})
    assert_reports_render(tmp_path)
    assert len(summary["runs"]) == 4
    for run in summary["runs"]:
        assert RUN_FIELDS <= set(run), RUN_FIELDS - set(run)
        assert len(run["max_error"]) == 3 and run["robot"] == "lkc3"
        assert not run["diverged"]
        assert run["params"]["simulation"]["seed"] == 0
    for png in ("errors.png", "torques.png", "error_norm.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def test_limits_command(capsys):
    assert main(["limits", "--mode-hz", "5", "--sampling-hz", "1000", "--delay", "0.001"]) == 0
    out = capsys.readouterr().out
    assert "structural mode at 5 Hz" in out and "lambda < 250 rad/s" in out
    assert "admissible bandwidth: lambda < 10.47 rad/s" in out
    assert main(["limits", "--mode-hz", "-1"]) == 2
    assert "frequency must be finite and > 0" in capsys.readouterr().err


def test_command_line_parses_without_importing_the_experiments():
    """``--version``/``--help`` must start at once: parsing imports no experiment, plot or compiled law."""
    code = ("import sys; from robosmc.cli import _parser; _parser().parse_args(['list']); "
            "heavy = [m for m in ('robosmc.experiments.run', 'robosmc.experiments.demo', 'matplotlib', 'numba', "
            "'pinocchio', 'scipy') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_schema_command_prints_the_scenario_schema(tmp_path, capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["required"] == ["duration", "robot", "trajectory", "controllers"]
    assert main(["schema", "--out", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text()) == schema


def test_design_with_a_required_precision(capsys):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "puma_structural_mode.toml"
    assert main(["design", str(example), "--precision", "0.005"]) == 0
    out = capsys.readouterr().out
    assert "precision-first design" in out and out.count("  joint ") - out.count("k(X_d) in") == 6  # one per joint
    assert "precision search for |e| <= 0.005 rad on every joint" in out  # and the search of the choices
    assert main(["design", str(example), "--precision", "-1"]) == 2


def test_the_claims_digest_names_each_claim_that_does_not_hold_with_its_numbers(tmp_path):
    from robosmc.cli import claims_digest

    summary = {"experiment": "x", "claims": {"a": True, "b": False},
               "claim_details": {"a": {"detail": "fine"}, "b": {"detail": "3 of 4 hold; first: run 2: 0.2 > 0.1"}}}
    text = claims_digest(summary, tmp_path)
    assert text.splitlines() == ["x: 1 of 2 claims hold", "  does not hold: b: 3 of 4 hold; first: run 2: 0.2 > 0.1"]


def test_run_prints_a_table_per_controller_and_strict_fails_on_a_refused_design(tmp_path, capsys):
    """Issue 28, item 4: a refusal exited 0 with the refused controller left out. ``run`` now prints one line
    per controller (its largest error and joint, the certificate there, the certified share, flags) and the
    refused design with why; ``--strict`` exits 3 on it, naming it, and 0 on a scenario that holds."""
    from robosmc.experiments.scenario import save_scenario, validate

    from .test_bad_input import LKC

    sc = validate({**LKC, "duration": 0.2, "controllers": [
        {"kind": "computed-torque", "name": "ct", "bandwidth": 20.0, "period": 0.001},
        {"kind": "suction", "name": "held", "bandwidth": 20.0, "period": 0.001,
         "uncertainty": {"inertia": 0.02}},
        {"kind": "suction", "name": "too wide", "bandwidth": 20.0, "period": 0.001,
         "uncertainty": {"inertia": 0.02, "payload": 5.0}}]})
    f = save_scenario(sc, tmp_path / "s.toml")
    assert main(["run", str(f), "--out", str(tmp_path / "a")]) == 0
    lines = capsys.readouterr().out.splitlines()
    table = lines[lines.index(next(x for x in lines if x.startswith("controller"))):]
    assert [x.split()[0] for x in table[1:]] == ["ct", "held", "too"]
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    held = next(r for r in summary["runs"] if r["name"].endswith("held"))
    j = max(range(3), key=lambda k: held["max_error"][k])
    assert f"{held['max_error'][j]:.3g} (joint {j + 1})" in table[2] and f"{held['predicted_bound'][j]:.3g}" in table[2]
    assert "refused" in table[3] and "none stated" in table[1]
    assert main(["run", str(f), "--out", str(tmp_path / "b"), "--strict"]) == 3
    assert "--strict: too wide: refused" in capsys.readouterr().err
    sc["controllers"] = sc["controllers"][:2]
    f = save_scenario(sc, tmp_path / "t.toml")
    assert main(["run", str(f), "--out", str(tmp_path / "c"), "--strict"]) == 0


def test_strict_fails_on_a_certificate_that_did_not_hold():
    from robosmc.cli import strict_failures

    run = {"name": "x | s", "predicted_bound": [0.1], "certified_share": 1.0, "violations_while_valid": 0,
           "diverged": False}
    assert strict_failures({"runs": [run]}) == []
    assert strict_failures({"runs": [{**run, "certified_share": 0.9}]}) == ["s: certified on 90.0% of the ticks after "
                                                                           "settling"]
    assert strict_failures({"runs": [{**run, "violations_while_valid": 2}]}) == ["s: 2 violations at certified ticks"]
    assert strict_failures({"runs": [{**run, "predicted_bound": None, "certified_share": None}]}) == []


def test_the_report_says_what_ran_and_what_held_in_words_first(tmp_path):
    """Issue 28, item 5: report.md opens with plain sentences whose numbers are the runs' own: how many ran,
    how many state a certificate and violate it at certified ticks, the claims that do not hold with their
    numbers, the runs expected to leave the set apart, the refused designs."""
    from robosmc.experiments.report import write_report

    run = {"name": "a | s", "controller": "suction", "robot": "lkc3", "predicted_bound": [0.1],
           "certified_share": 0.995, "violations_while_valid": 0, "outside_declared_bounds": False,
           "bound_violations": 0, "max_error": [0.01], "diverged": False}
    summary = {"experiment": "x", "claims": {"c1": True, "c2": False},
               "claim_details": {"c1": {"detail": "ok"}, "c2": {"detail": "2 of 3 fail; first: run b"}},
               "runs": [run, {**run, "name": "a | out", "outside_declared_bounds": True, "bound_violations": 4},
                        {**run, "name": "a | ct", "controller": "computed-torque", "predicted_bound": None,
                         "certified_share": None}],
               "refused": {"wide": {"message": "joint 3: beta_min <= 0", "term": "beta_min", "joint": 3,
                                    "largest_scale": 0.5, "largest_component": {}, "tolerance": 0.01,
                                    "bandwidth_note": "no bandwidth certifies it"}}}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    text = write_report(tmp_path).read_text()
    words = text.split("## In words\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert words == [
        "- **What ran**: 3 runs of computed-torque, suction on lkc3.",
        "- **What is guaranteed**: 2 runs state a precision certificate; of the 1 inside their declared set, 0 "
        "violate it at a certified tick, certified on 99.5% of their ticks after settling.",
        "- **Claims**: 1 of 2 hold; not: c2 (2 of 3 fail; first: run b).",
        "- **Expected to leave their certificate** (plants outside the declared set, shown so): 1 run, 1 of them do.",
        "- **Refused designs**: wide (why, and what would certify: below).",
    ]
    assert text.index("## In words") < text.index("## Claims")
    # report.html says the same sentences first (item 5), its markup aside
    page = (tmp_path / "report.html").read_text()
    said = page.split("<h2>In words</h2><ul class='words'>", 1)[1].split("</ul>", 1)[0]
    plain = [re.sub(r"<[^>]+>", "", li) for li in said.split("<li>")[1:]]
    assert [html.unescape(s) for s in plain] == [w.removeprefix("- ").replace("**", "") for w in words]
    assert page.index("<h2>In words</h2>") < page.index("<h2>Claims")


def test_no_report_writes_the_summary_and_results_and_report_writes_the_rest_later(tmp_path):
    from robosmc.experiments.scenario import save_scenario, validate

    from .test_bad_input import LKC

    f = save_scenario(validate({**LKC, "controllers": LKC["controllers"][:1]}), tmp_path / "s.toml")
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--no-report"]) == 0
    assert (out / "summary.json").is_file() and list((out / "results").glob("*.npz"))
    assert not (out / "report.md").exists() and not (out / "report.html").exists()
    assert main(["report", str(out)]) == 0
    assert (out / "report.md").is_file() and (out / "report.html").is_file()


def test_the_runs_table_has_a_controller_column_when_the_names_do_not_carry_it():
    """Issue 28, item 5: lkc-fig3's run names ("lkc payload=0 T_beta=0.01") have no controller part, and its
    table showed none; the column now comes from each run's own ``controller``. A sweep, whose names carry it,
    keeps one column."""
    from robosmc.experiments.tables import run_columns, run_rows

    runs = [{"name": "lkc payload=0", "controller": "lkc-hybrid"}, {"name": "ct payload=0",
                                                                     "controller": "computed-torque"}]
    assert run_columns({"runs": runs})[:3] == ["run", "controller", "max error (rad)"]
    assert [row[:2] for row in run_rows({"runs": runs})] == [("lkc payload=0", "lkc-hybrid"),
                                                             ("ct payload=0", "computed-torque")]
    sweep = {"run_name_parts": ["run", "controller"], "runs": [{"name": "p0 | ct", "controller": "ct"}]}
    assert run_columns(sweep).count("controller") == 1 and run_rows(sweep)[0][:2] == ("p0", "ct")
