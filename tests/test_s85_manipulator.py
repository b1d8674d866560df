"""The S85 §3 reproduction, reduced (one draw, fewer pointwise states): claims and outputs."""

from __future__ import annotations

import json

from .helpers import assert_claims, assert_reports_render

import pytest

from robosmc.experiments import s85_manipulator

from .test_cli import RUN_FIELDS


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("s85m")
    s85_manipulator.run(out, draws=1, states=60)
    return out, json.loads((out / "summary.json").read_text())


# the S85 manipulator reproduction (~20 s): make test-long; the certificate's own checks: test_suction.py
@pytest.mark.long
def test_certificate_claims(summary):
    _, s = summary
    assert_claims(s, {
        "certificate_holds_inside_declared_set": True,
        # per robot: lkc3's outside plant exits its layers, puma560_dd's (3x friction, 1.5x box) shows nothing
        "certificate_fails_outside_declared_set": (False, "puma560_dd's plant outside the set: 0 violations"),
        "exact_gains_never_violate_sliding_condition": True,
        "suction_beats_computed_torque_on_every_plant": True,
        # lkc3, draw 0: suction 7.7 mrad, computed torque with integral action 6.7 mrad
        "suction_beats_integral_computed_torque_on_every_plant": (False, "integral action wins on lkc3 (1.14x)"),
        "appendix_conditions_hold_inside_declared_set": True,
    })
    for robot, a in s["appendix_conditions"].items():  # (A7)-(A10) at 60 states, plants inside the set
        assert a["states"] == 60 and a["a7_smallest_minor"] > 0 and a["a10_smallest_det"] > 0, robot
        assert a["compatible"] and a["a7_implies_a10"], robot
    outside = [r for r in s["runs"] if r["expect_violation"] and r["controller"] == "suction"
               and r["bounds_mode"] == "rigorous"]
    seen = {rb: any(r["bound_violations"] or r["layer_violations"] for r in outside if r["robot"] == rb)
            for rb in ("lkc3", "puma560_dd")}
    assert seen == {"lkc3": True, "puma560_dd": False}  # the claim's two halves, from the runs
    assert_reports_render(summary[0])
    assert "| robot | plant | controller |" in (summary[0] / "report.md").read_text()
    for robot in ("lkc3", "puma560_dd"):
        p = s["pointwise_sliding_condition"][robot]
        assert p["exact"]["violations"] == 0 and p["exact"]["joint_states_outside_layers"] > 20
        simp = p["simplified"]
        # the simplified gains are not pointwise rigorous (measured 2.1% / 5.9%): some violations, and the rate
        # is the count over the joint-states tested
        assert simp["joint_states_outside_layers"] > 20 and simp["violations"] > 0
        assert simp["rate"] == simp["violations"] / simp["joint_states_outside_layers"] < 0.5


# the S85 manipulator reproduction (~20 s): make test-long; the certificate's own checks: test_suction.py
@pytest.mark.long
def test_runs_and_figures(summary):
    out, s = summary
    assert s["not_admissible"]["lkc3"]  # first-order bounds lose the cancellations on this arm
    names = {r["name"].split(" | ")[-1] for r in s["runs"]}
    assert {"suction exact dynamic", "suction exact static", "suction simplified dynamic", "computed torque",
            "computed torque + integral", "suction decoupled arm/wrist"} <= names
    for r in s["runs"]:
        assert RUN_FIELDS <= set(r)
        if r["controller"] == "suction":
            assert {"gain_mode", "balance_mode", "layer_violations"} <= set(r)
    assert len(s["comparison_table"]) == len(s["runs"])
    for f in s["figures"]:
        assert (out / f).stat().st_size > 10_000
