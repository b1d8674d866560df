"""The certificates reproduction, fast: lkc3, the two extreme vertices and one plant outside, both engines."""

from __future__ import annotations

import json

import pytest

from robosmc.experiments import certificates


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("certificates")
    certificates.run(out, arms=("lkc3",), count=2)
    return out, json.loads((out / "summary.json").read_text())


def test_claims_are_computed_from_the_runs(summary):
    out, s = summary
    runs = s["runs"]
    assert len(runs) == 6  # 2 engines x (2 vertices + 1 outside)
    inside = [r for r in runs if not r["outside_declared_bounds"]]
    assert all(certificates.clean(r) for r in inside)  # nothing undeclared: a real test of the certificate
    assert s["claims"]["zero_violations_inside_declared_set"] is all(r["bound_violations"] == 0 for r in inside)
    assert s["claims"]["zero_violations_inside_declared_set"]
    outside = [r for r in runs if r["outside_declared_bounds"]]
    assert s["claims"]["violations_detected_outside_declared_set"] and any(r["layer_violations"] for r in outside)
    pin_out = next(r for r in outside if r["engine"] == "pinocchio")
    assert {u["kind"] for u in pin_out["undeclared"]} == {"inertial_parameters"}  # it is outside the box, said so
    assert s["claims"]["every_arm_certifies_the_standard_declaration"] and s["arms"]["lkc3"]["refused_standard"] is None


def test_tightness_is_reported_per_joint_from_the_in_box_runs(summary):
    out, s = summary
    t = s["tightness"]["lkc3"]
    ratios = [r["tightness"] for r in s["runs"] if not r["outside_declared_bounds"]]
    assert t["plants"] == len(ratios) == 4
    assert t["worst_per_joint"] == [max(r[j] for r in ratios) for j in range(3)]
    assert 0 < t["worst"] < 1  # inside its certificate, and using some of it
    assert (out / "tightness.png").stat().st_size > 5_000 and (out / "lkc3_worst.png").is_file()
