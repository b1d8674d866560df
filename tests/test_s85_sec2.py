"""The S85 §2 reproduction: its claims, computed from the runs, and its output files."""

from __future__ import annotations

import json

from .helpers import assert_claims, assert_reports_render

import pytest

from robosmc.cli import main
from robosmc.experiments import s85_sec2

from .test_cli import RUN_FIELDS


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("s85")
    assert main(["reproduce", "s85-sec2", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_every_claim_of_the_paper_holds(summary):
    _, s = summary
    assert s["experiment"] == "s85-sec2"
    assert_claims(s, {
        "boundary_layer_runs_within_bounds": True, "k_desired_varies_along_trajectory": True,
        "dynamic_balance_smaller_error_than_static": True, "switched_law_chatters_much_more": True,
        "chosen_lambda_within_structural_limit": True, "lambda_above_bound_excites_5hz_mode": True,
    })
    # the numbers behind them (measured): chattering 15.5x (margin 10x), dynamic / static error 0.85
    values = {k: v["values"] for k, v in s["claim_details"].items()}
    assert values["switched_law_chatters_much_more"]["ratio"] > 10
    assert values["dynamic_balance_smaller_error_than_static"]["ratio"] < 1
    assert_reports_render(summary[0])
    assert "max error (rad, rad/s)" in (summary[0] / "report.md").read_text()  # one unit per entry, both named


def test_runs_have_the_public_fields_and_per_order_errors(summary):
    out, s = summary
    laws = [r["law"] for r in s["runs"]]
    assert laws.count("switched") == 2 and {"static", "dynamic", "time-varying-lambda", "quasi-static"} <= set(laws)
    for r in s["runs"]:
        assert RUN_FIELDS <= set(r)
        assert len(r["max_error"]) == 2  # derivative orders 0 and 1
        if r["law"] == "switched":
            assert r["predicted_bound"] is None
        else:
            assert len(r["predicted_bound"]) == 2
    static = next(r for r in s["runs"] if r["name"] == "static balance")
    # ε₁ = β₁ k₁max / λ² (the §2.3.1 example), and the searched k_max is below the a-priori bound
    assert static["epsilon"] == pytest.approx(static["beta"] * static["k_max"] / 10.0**2)
    assert static["k_max"] <= static["k_max_a_priori"]
    high = next(r for r in s["runs"] if r["expect_violation"])
    assert high["outside_declared_bounds"] and high["mode_stability_real_part"] > 0
    for f in s["figures"]:
        assert (out / f).stat().st_size > 10_000


def test_mode_stability_matches_the_rule_of_thumb_only_for_a_damped_mode():
    assert s85_sec2.mode_stability(10.0, 5.0, 0.5) < 0  # chosen: λ = 10 stable at ζ = 0.5
    assert s85_sec2.mode_stability(20.0, 5.0, 0.5) > 0
    assert s85_sec2.mode_stability(10.0, 5.0, 0.1) > 0  # a lightly damped mode breaks the rule
