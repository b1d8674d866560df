"""The certificates reproduction, fast: lkc3, the two extreme vertices and one plant outside, both engines (and the
integral surface on the two vertices, Pinocchio)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosmc.experiments import certificates

from .helpers import assert_claims, assert_reports_render


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("certificates")
    certificates.run(out, arms=("lkc3",), draws=0, vertices=False, workers=1)
    return out, json.loads((out / "summary.json").read_text())


# the reduced certificates reproduction (~15 s): make test-long; its rules: the tests below, test_adversarial.py
@pytest.mark.long
def test_claims_are_computed_from_the_runs(summary):
    out, s = summary
    assert_claims(s, {"zero_violations_inside_declared_set": True,
                      "certificate_valid_throughout_inside_declared_set": True,
                      "violations_detected_outside_declared_set": True,
                      "every_arm_certifies_the_standard_declaration": True,
                      # two vertices only (the full run, all 1,168, reaches 34-77%): lkc3's least-used joint 26%
                      "tightness_target_met_on_every_joint": (False, "reduced run: 0.256 < 0.3"),
                      "adversarial_in_box_runs_certified_on_99_percent_of_ticks": True,
                      "zero_violations_at_certified_ticks_under_adversarial_disturbances": True})
    assert_reports_render(out)
    runs = s["runs"]
    assert len(runs) == 6  # 2 engines x (2 vertices + 1 outside)
    assert len(s["integral_surface_runs"]) == 3 and all(r["surface"] == "plain" for r in runs)
    inside = [r for r in runs if not r["outside_declared_bounds"]]
    assert all(certificates.clean(r) for r in inside)  # nothing undeclared: a real test of the certificate
    assert s["claims"]["zero_violations_inside_declared_set"] is all(r["violations_while_valid"] == 0 for r in inside)
    assert s["claims"]["zero_violations_inside_declared_set"]
    assert all(r["bound_violations"] == 0 for r in inside)  # and none at all: the certificate never went void
    assert s["claims"]["certificate_valid_throughout_inside_declared_set"] is all(
        r["certificate_void_from"] is None for r in inside)
    assert s["per_arm"]["lkc3"] == {"tested": 4, "void": 0, "first_void_at": None, "vacuous_joints": [],
                                    "excluded_plant_not_resolved": 0}
    outside = [r for r in runs if r["outside_declared_bounds"]]
    assert s["claims"]["violations_detected_outside_declared_set"] and any(r["layer_violations"] for r in outside)
    pin_out = next(r for r in outside if r["engine"] == "pinocchio")
    assert {u["kind"] for u in pin_out["undeclared"]} == {"inertial_parameters"}  # it is outside the box, said so
    assert s["claims"]["every_arm_certifies_the_standard_declaration"] and s["arms"]["lkc3"]["refused_standard"] is None
    # no friction in its file: RK4 at one step per tick resolves its Pinocchio plant
    assert s["arms"]["lkc3"]["pinocchio_integration"] == {"integrator": "rk4", "substeps": 1}


# the reduced certificates reproduction (~15 s): make test-long; its rules: the tests below, test_adversarial.py
@pytest.mark.long
def test_tightness_is_reported_per_joint_from_the_in_box_runs(summary):
    out, s = summary
    t = s["tightness"]["lkc3"]
    ratios = [r["tightness"] for r in s["runs"] if not r["outside_declared_bounds"]]
    assert t["plants"] == len(ratios) == 4
    assert t["worst_per_joint"] == [max(r[j] for r in ratios) for j in range(3)]
    assert 0 < t["worst"] < 1  # inside its certificate, and using some of it
    # the claim is the numbers' own: every joint of the worst plant at >= 30% on the target arms run (lkc3 here)
    assert s["claims"]["tightness_target_met_on_every_joint"] is (min(t["worst_per_joint"]) >= certificates.TARGET)
    # the integral surface's certificate is far less tight on the same plants (its filter has no DC gain)
    ti = s["tightness_integral_surface"]["lkc3"]
    assert all(a < 0.5 * b for a, b in zip(ti["worst_per_joint"], t["worst_per_joint"]))
    assert (out / "tightness.png").stat().st_size > 5_000 and (out / "lkc3_worst.png").is_file()
    assert (out / "tightness_integral.png").is_file()


def test_tightness_is_the_largest_pointwise_ratio_after_the_transient():
    from robosmc.simulation import SimulationResult

    t = np.array([0.0, 0.2, 0.4, 0.6])
    e = np.array([[9.0, 0.0], [0.1, 0.2], [0.3, -0.1], [0.1, 0.4]])
    B = np.array([[1.0, 1.0], [1.0, 1.0], [0.5, 0.5], [1.0, 2.0]])
    res = SimulationResult(t=t, q=e, qd=e, q_d=np.zeros_like(e), qd_d=np.zeros_like(e), tau=e, tau_applied=e,
                           signals={"precision_bound": B})
    assert certificates.tightness(res) == pytest.approx([0.6, 0.2])  # 0.3/0.5 and max(0.2, 0.2, 0.2)


# the reduced certificates reproduction (~15 s): make test-long; its rules: the tests below, test_adversarial.py
@pytest.mark.long
def test_adversarial_disturbances_at_the_declared_bound_keep_the_certificate(summary):
    """The adversarial in-box runs: 2 vertices x 4 disturbances x 2 engines, each at the declared bound (nothing
    undeclared), certified on every tick, and the adversary uses more of the certificate than the plain runs do
    (lkc3's joint 3: 40% against 26%; measured)."""
    out, s = summary
    adv = s["adversarial_runs"]
    assert len(adv) == 16 and {r["disturbance"] for r in adv} == set(certificates.DISTURBANCES)
    assert all(r["undeclared"] == [] and r["certified_share_whole_run"] >= 0.99 and r["violations_while_valid"] == 0
               for r in adv)
    D = s["arms"]["lkc3"]["adversarial"]["disturbance_bound"]
    assert len(D) == 3 and min(D) >= certificates.FLOOR
    t, plain = s["tightness_adversarial"]["lkc3"], s["tightness"]["lkc3"]
    assert t["plants"] == 16 and t["worst_per_joint"][2] > plain["worst_per_joint"][2]


def test_the_adversarial_claims_can_fail():
    """A refused design and a run certified on too few ticks each make a claim false; an empty selection too."""
    run = {"robot": "a", "engine": "mujoco", "name": "a | mujoco | x", "certified_share_whole_run": 1.0,
           "violations_while_valid": 0, "diverged": False, "undeclared": [], "saturated_ticks": 0,
           "outside_declared_bounds": False}
    arms = {"a": {}}
    tasks = [("a", "mujoco", "plain", 0, False, True)]

    def claims(adv):
        return {k: c.holds for k, c in certificates._adversarial_claims({("a", "mujoco", "plain"): {
            "adversarial": adv}}, tasks, arms).items()}

    assert all(claims({"refused": None, "runs": [run]}).values())
    low = claims({"refused": None, "runs": [{**run, "certified_share_whole_run": 0.98}]})
    assert low == {"adversarial_in_box_runs_certified_on_99_percent_of_ticks": False,
                   "zero_violations_at_certified_ticks_under_adversarial_disturbances": True}
    assert not any(claims({"refused": "too large", "runs": []}).values())
    assert not any(claims({"refused": None, "runs": []}).values())
    assert not claims({"refused": None, "runs": [{**run, "violations_while_valid": 2}]})[
        "zero_violations_at_certified_ticks_under_adversarial_disturbances"]


def test_every_listed_arm_of_example_robot_data_is_in_the_reproduction_with_its_payload_and_home():
    """Issue 26 item 5: every fixed-base arm robosmc lists (``third_party.ROBOTS``) is run by ``reproduce
    certificates``, with a payload interval and a home pose: an arm added to the list and not here fails."""
    from robosmc.models.third_party import ROBOTS

    assert set(ROBOTS) <= set(certificates.ARMS)
    assert set(certificates.ARMS) == set(certificates.PAYLOAD) and all(certificates.PAYLOAD[a] > 0
                                                                         for a in certificates.ARMS)
    assert set(certificates.ARMS) - {"lkc3"} <= set(certificates.HOME)
