"""The certificates reproduction, fast: lkc3, the two extreme vertices and one plant outside, both engines."""

from __future__ import annotations

import json

import numpy as np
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
    assert s["arms"]["lkc3"]["friction_stiffness"] == 0.0  # no friction in its file
    assert s["claims"]["zero_violations_inside_where_the_sampling_resolves_the_friction"]


def test_friction_stiffer_than_the_sampling_is_measured():
    """The Z1's file: b = F_c = 1 on a wrist of 0.00076 kg m²: h (b + F_c / v_s) / R = 133 at 1 kHz (> 2.7)."""
    from pathlib import Path
    import tempfile

    model, _, traj = certificates.arm("z1", Path(tempfile.mkdtemp()))
    k = certificates.friction_stiffness(model, traj, 1e-3)
    R = np.diag(model.mass_matrix(traj.position(0.0)))
    assert k == pytest.approx(max(1e-3 * (model.viscous_friction + model.coulomb_friction / 0.01) / R))
    assert k > certificates.STIFF


def test_tightness_is_reported_per_joint_from_the_in_box_runs(summary):
    out, s = summary
    t = s["tightness"]["lkc3"]
    ratios = [r["tightness"] for r in s["runs"] if not r["outside_declared_bounds"]]
    assert t["plants"] == len(ratios) == 4
    assert t["worst_per_joint"] == [max(r[j] for r in ratios) for j in range(3)]
    assert 0 < t["worst"] < 1  # inside its certificate, and using some of it
    assert (out / "tightness.png").stat().st_size > 5_000 and (out / "lkc3_worst.png").is_file()
