"""The S85 §2 reproduction: its claims, computed from the runs, and its output files."""

from __future__ import annotations

import json

from .helpers import assert_claims, assert_reports_render

import numpy as np
import pytest

from robosmc.cli import main
from robosmc.experiments import s85_sec2

from .test_cli import RUN_FIELDS


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("s85")
    assert main(["reproduce", "s85-sec2", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


# the whole S85 §2 reproduction (12 runs, ~40 s): make test-long; the n-th order law's own checks: test_sliding.py
@pytest.mark.long
def test_every_claim_of_the_paper_holds(summary):
    _, s = summary
    assert s["experiment"] == "s85-sec2"
    assert_claims(s, {
        "boundary_layer_runs_within_bounds": True, "k_desired_varies_along_trajectory": True,
        "dynamic_balance_smaller_error_than_static": True, "switched_law_chatters_much_more": True,
        "chosen_lambda_within_structural_limit": True, "lambda_above_bound_excites_5hz_mode": True,
        "switched_law_near_perfect_on_ideal_plant": True, "literal_eq10_needs_a_thicker_layer": True,
        "lambda_rule_holds_for_a_damped_mode": True, "lambda_rule_fails_for_a_lightly_damped_mode": True,
    })
    by = {r["name"]: r for r in s["runs"]}
    ideal, static = by["eq10 switched, ideal plant (no mode)"], by["static balance"]
    # perfect tracking in the limit: 0.37 mrad against the static layer's 57 mrad, at 700 sign changes a second
    assert ideal["max_error_after_settle"][0] < 0.01 * static["max_error_after_settle"][0]
    assert ideal["switching_rate"] > 50 * static["switching_rate"]
    # (10) as printed (gamma > d + v) against x_d^(n) available: k1max 8.77 vs 5.83, eps1 0.134 vs 0.089
    literal = by["static balance, literal eq10 (v bound)"]
    assert literal["k_max"] == pytest.approx(8.77, abs=0.02) and static["k_max"] == pytest.approx(5.83, abs=0.02)
    assert literal["epsilon"] == pytest.approx(0.134, abs=0.001) and static["epsilon"] == pytest.approx(0.089, abs=0.001)
    # the zeta sweep: the rule (2 pi / 3) nu = 10.47 rad/s holds from zeta ~ 0.4 up (linearised loop)
    sweep = s["mode_damping_sweep"]
    assert [z for z, v in sweep.items() if v["rule_holds"]] == ["0.4", "0.5", "0.7", "1"]
    assert sweep["0.5"]["largest_stable_lambda"] == pytest.approx(4 * np.pi, rel=1e-6)  # 12.566 rad/s (the Routh-Hurwitz test below)
    # the numbers behind them (measured): chattering 15.5x (margin 10x), dynamic / static error 0.85
    values = {k: v["values"] for k, v in s["claim_details"].items()}
    assert values["switched_law_chatters_much_more"]["ratio"] > 10
    assert values["dynamic_balance_smaller_error_than_static"]["ratio"] < 1
    assert_reports_render(summary[0])
    assert "max error (rad, rad/s)" in (summary[0] / "report.md").read_text()  # one unit per entry, both named


# the whole S85 §2 reproduction (12 runs, ~40 s): make test-long; the n-th order law's own checks: test_sliding.py
@pytest.mark.long
def test_runs_have_the_public_fields_and_per_order_errors(summary):
    out, s = summary
    laws = [r["law"] for r in s["runs"]]
    assert laws.count("switched") == 3 and {"static", "dynamic", "time-varying-lambda", "quasi-static"} <= set(laws)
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


def test_largest_stable_bandwidth_against_the_routh_hurwitz_boundary():
    """The linearised loop's characteristic polynomial s^4 + 2ζw s^3 + w² s² + 2w²λ s + w²λ², by Routh-Hurwitz
    (independent of the eigenvalue scan): for ζ = 0.5, w = 2π 5, the boundary is where the first column's
    fourth entry vanishes."""
    from scipy.optimize import brentq

    from robosmc.experiments.s85_sec2 import largest_stable_bandwidth

    for zeta in (0.1, 0.5, 1.0):
        w = 2 * np.pi * 5.0
        a3, a2 = 2 * zeta * w, w * w

        def routh(lam):  # b1 = (a3 a2 - a1) / a3, c1 = (b1 a1 - a3 a0) / b1 with a1 = 2w²λ, a0 = w²λ²
            a1, a0 = 2 * w * w * lam, w * w * lam * lam
            b1 = (a3 * a2 - a1) / a3
            return (b1 * a1 - a3 * a0) / b1

        boundary = brentq(routh, 1e-6, min(a3 * a2 / (2 * w * w), 1e3) * (1 - 1e-12))
        assert largest_stable_bandwidth(5.0, zeta) == pytest.approx(boundary, rel=1e-6), zeta
