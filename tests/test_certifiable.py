"""Refusals: the reason, the largest certifiable declaration (it certifies; 1.05x of it does not), no abort."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosmc.controllers import SuctionController
from robosmc.design import largest_certifiable, refusal_of
from robosmc.design.certifiable import printed_factor
from robosmc.errors import InvalidParameter
from robosmc.experiments.run import design_scenario, run_scenario
from robosmc.experiments.scenario import validate
from robosmc.models import load
from robosmc.trajectories import Quintic, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

PERIOD = 1e-3


@pytest.fixture(scope="module")
def refused():
    unc = ModelUncertainty.links(load("lkc3"), 0.15, payload=0.5, viscous=0.01)
    return unc, lkc_trajectory(), largest_certifiable(unc, lkc_trajectory(), period=PERIOD, bandwidth=20.0)


def test_the_refusal_names_its_condition(refused):
    unc, traj, r = refused
    with pytest.raises(UncertaintyTooLarge) as info:
        SuctionController(unc, traj, bandwidth=20.0, period=PERIOD)
    assert r.term == info.value.term and r.message == str(info.value)
    assert r.term in ("spectral_radius_P", "beta_min")


def test_the_largest_scale_certifies_and_five_percent_more_does_not(refused):
    unc, traj, r = refused
    s = r.largest_scale
    assert 0 < s < 1
    SuctionController(unc.scaled(s), traj, bandwidth=20.0, period=PERIOD)  # the controller itself accepts it
    with pytest.raises(UncertaintyTooLarge):
        SuctionController(unc.scaled(1.05 * s), traj, bandwidth=20.0, period=PERIOD)


def test_the_advice_read_as_printed_certifies(refused):
    """A fixed point as a user meets it: the factors read off the printed refusal (3 digits, rounded down, never
    up past the largest) design, for the whole declaration and for each part alone."""
    import re

    unc, traj, r = refused
    text = r.summary()
    whole = float(re.search(r"largest certifiable declaration: ([0-9.e-]+) x", text).group(1))
    assert whole <= r.largest_scale and whole > 0.99 * r.largest_scale
    SuctionController(unc.scaled(whole), traj, bandwidth=20.0, period=PERIOD)
    for part, f in re.findall(r"  (\w+) alone \(the rest as declared\): up to ([0-9.e-]+) x", text):
        if float(f) > 0:
            SuctionController(unc.scaled(float(f), part), traj, bandwidth=20.0, period=PERIOD)
    assert printed_factor(0.45678) == "0.456" and printed_factor(0.0) == "0"


def test_each_component_alone_has_its_largest_value(refused):
    unc, traj, r = refused
    assert set(r.largest_component) == {"links", "payload", "friction"}  # what was declared
    for part, c in r.largest_component.items():
        f = c["factor"]
        if f > 0:
            assert refusal_of(unc.scaled(f, part), traj, period=PERIOD, bandwidth=20.0) is None
        bigger = min(1.05 * f, 1.0) if f > 0 else 1e-3
        assert refusal_of(unc.scaled(bigger, part), traj, period=PERIOD, bandwidth=20.0) is not None, part
    # friction does not enter rho(P) or beta_min: no factor of it certifies while the links and payload refuse
    assert r.largest_component["friction"]["factor"] == 0.0
    assert r.largest_component["payload"]["value"] == pytest.approx(0.5 * r.largest_component["payload"]["factor"])


def test_a_declaration_that_certifies_is_not_refused():
    unc = ModelUncertainty.links(load("lkc3"), 0.03, payload=0.05)
    assert largest_certifiable(unc, lkc_trajectory(), period=0.01) is None
    with pytest.raises(InvalidParameter, match="tolerance must be in"):
        largest_certifiable(unc, lkc_trajectory(), period=0.01, tolerance=0.0)


def test_remark1_refusal_with_scaling_off():
    # links ±50%, 0-2 kg (with the one-sided β_min the Remark 1 test holds up to ±45% with 2 kg; before it, it
    # failed at ±34% with 1 kg)
    unc = ModelUncertainty.links(load("puma560_dd"), 0.5, payload=2.0)
    traj = Quintic((0.0, -0.6, 0.6, 0.0, 0.4, 0.0), (0.8, 0.0, -0.2, 1.2, -0.4, 1.5), 1.5)
    r = largest_certifiable(unc, traj, period=0.01, scaling="off")
    assert r.term == "remark1" and "enable scaling='auto'" in r.message
    assert refusal_of(unc, traj, period=0.01, scaling="auto") is None  # its advice, followed: designed
    assert refusal_of(unc.scaled(r.largest_scale), traj, period=0.01, scaling="off") is None
    assert refusal_of(unc.scaled(1.05 * r.largest_scale), traj, period=0.01, scaling="off") is not None


def test_the_beta_min_refusal_of_the_estimated_bounds_says_what_works_and_each_advice_designs():
    """Issue 26 item 2 on condition (45): the first-order bounds refuse lkc3 (links ±5%, 0-0.2 kg) with
    beta_min = -1.62 on joint 3, a declaration the rigorous bounds design. The message names both ways out;
    each, followed as printed, designs (the rigorous bounds; the largest certifiable declaration of the same
    bounds, and 1.05x of it is refused)."""
    import re

    unc, traj = ModelUncertainty.links(load("lkc3"), 0.05, payload=0.2), lkc_trajectory()
    with pytest.raises(UncertaintyTooLarge) as info:
        SuctionController(unc, traj, bandwidth=20.0, period=PERIOD, bounds="first-order")
    text = str(info.value)
    assert info.value.term == "beta_min" and info.value.joint == 3
    assert "bounds='rigorous'" in text and "robosmc.design.largest_certifiable" in text
    SuctionController(unc, traj, bandwidth=20.0, period=PERIOD, bounds="rigorous")  # the first advice
    r = largest_certifiable(unc, traj, period=PERIOD, bounds="first-order", bandwidth=20.0)
    factor = float(re.search(r"largest certifiable declaration: ([0-9.e-]+) x", r.summary()).group(1))
    SuctionController(unc.scaled(factor), traj, bandwidth=20.0, period=PERIOD, bounds="first-order")
    with pytest.raises(UncertaintyTooLarge):
        SuctionController(unc.scaled(1.05 * r.largest_scale), traj, bandwidth=20.0, period=PERIOD,
                          bounds="first-order")
    # the rigorous bounds' own refusals do not advise themselves
    with pytest.raises(UncertaintyTooLarge) as info:
        SuctionController(ModelUncertainty.links(load("lkc3"), 0.15, payload=0.5), traj, bandwidth=20.0,
                          period=PERIOD)
    assert info.value.term == "spectral_radius_P" and "bounds='rigorous'" not in str(info.value)


def test_a_state_whose_gain_system_is_inadmissible_with_scaling_off_advises_scaling_which_runs():
    """(A5) at a measured state far from the motion: with Remark 2's scaling off, puma560_dd's controller
    (designed: Remark 1 holds on the motion, 0.98x its largest declaration) meets a state whose Perron root of
    I - A reaches 1 (measured 1.05 at the 29th random state of this seed) and refuses the step. The message
    says to enable scaling; followed, the same state gives a finite torque and its tick is marked void."""
    traj = Quintic((0.0, -0.6, 0.6, 0.0, 0.4, 0.0), (0.8, 0.0, -0.2, 1.2, -0.4, 1.5), 1.5)
    declared = ModelUncertainty.links(load("puma560_dd"), 0.5, payload=2.0)
    unc = declared.scaled(0.98 * largest_certifiable(declared, traj, period=0.01, scaling="off").largest_scale)
    off = SuctionController(unc, traj, bandwidth=5.0, period=0.01, scaling="off")
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, qd = rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6)
        off.reset()
        try:
            off.step(0.0, q, qd)
        except UncertaintyTooLarge as exc:
            refused = exc
            break
    else:
        pytest.fail("no random state made (A5) inadmissible: the test would check nothing")
    assert refused.term == "A5" and "enable scaling='auto'" in str(refused)
    on = SuctionController(unc, traj, bandwidth=5.0, period=0.01, scaling="auto")
    tau = on.step(0.0, q, qd)
    assert np.all(np.isfinite(tau)) and on.latest("certificate_void")[0] == 1.0


def test_a_refused_suction_controller_does_not_abort_the_scenario(tmp_path):
    sc = validate({
        "name": "refusal", "duration": 0.2, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
        "plant": {"payload": 0.3},
        "controllers": [{"kind": "computed-torque", "name": "ct", "bandwidth": 20.0, "period": PERIOD},
                        {"kind": "suction", "name": "too wide", "bandwidth": 20.0, "period": PERIOD,
                         "uncertainty": {"inertia": 0.15, "payload": 0.5}}]})
    s = json.loads(run_scenario(sc, tmp_path).read_text())
    assert [r["name"] for r in s["runs"]] == ["refusal | ct"]  # computed torque ran
    r = s["refused"]["too wide"]
    assert 0 < r["largest_scale"] < 1 and r["term"] and "payload" in r["largest_component"]
    report = (tmp_path / "report.md").read_text()
    assert "too wide: refused" in report and "largest certifiable declaration" in report
    page = (tmp_path / "report.html").read_text()  # the interactive report says it at the top, as report.md does
    top = page[:page.index("<h2>Time series")]
    assert "too wide: refused" in top
    assert f"largest certifiable declaration: {printed_factor(r['largest_scale'])} x" in top
    text = design_scenario(sc)
    assert "[too wide] suction" in text and "largest certifiable declaration" in text


def test_vacuous_certificates_are_marked_wherever_shown(tmp_path):
    sc = validate({
        "name": "vacuous", "duration": 0.2, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
        "controllers": [{"kind": "suction", "name": "s", "bandwidth": 20.0, "period": PERIOD,
                         "vacuous_tolerance": 0.01, "uncertainty": {"inertia": 0.03, "payload": 0.05}}]})
    s = json.loads(run_scenario(sc, tmp_path).read_text())
    (run,) = s["runs"]
    expected = [b > 0.01 for b in run["predicted_bound"]]
    assert run["vacuous"] == expected and any(expected) and not all(expected)  # measured: joints 2, 3 only
    assert "(vacuous)" in (tmp_path / "report.md").read_text()
    vac = [i + 1 for i, v in enumerate(expected) if v]
    page = (tmp_path / "report.html").read_text()
    top = page[:page.index("<h2>Time series")]
    assert "<h2>Vacuous certificates</h2>" in top and f"vacuous | s: joint(s) {vac} above 0.01 rad" in top
    assert f"VACUOUS certificate on joint(s) {vac}" in design_scenario(sc)
    assert np.isclose(run["vacuous_tolerance"], 0.01)


def test_precision_first_design_meets_the_requirement_or_says_which_limit_stops_it():
    from robosmc.design import bandwidth_for_precision, predict_precision

    unc = ModelUncertainty.links(load("lkc3"), 0.03, payload=0.05)
    traj = lkc_trajectory()
    d = bandwidth_for_precision(unc, traj, [0.002, 0.04, 0.05], period=0.01, structural_frequency=8.0)
    assert float(d.limit) == pytest.approx(2 * np.pi / 3 * 8.0)  # the structural mode binds (Remark 1)
    # where feasible: the certificate at the chosen lambda meets the requirement and 2% less lambda does not
    check = predict_precision(unc, traj, bandwidth=d.bandwidth, period=0.01).max_error_bound
    np.testing.assert_allclose(check, d.certificate, rtol=1e-12)
    # feasibility is the certificate at the λ returned (the joints couple: an early look at the caps said
    # IMPOSSIBLE for a Kinova joint whose certificate, 0.000978 rad, was below the 0.001 asked)
    assert d.feasible.tolist() == (check <= d.required).tolist()
    lower = predict_precision(unc, traj, bandwidth=d.bandwidth * 0.98, period=0.01).max_error_bound
    for j in range(3):
        if d.feasible[j]:
            assert check[j] <= d.required[j] < lower[j]
        else:  # infeasible: the best λ within the limit gives a larger certificate (the achievable precision)
            assert d.bandwidth[j] <= float(d.limit) and check[j] > d.required[j]
            at_limit = predict_precision(unc, traj, bandwidth=np.where(np.arange(3) == j, float(d.limit),
                                                                       d.bandwidth), period=0.01)
            # the λ returned is the limit times (1 - 1e-9), strictly inside it: the certificate there can exceed
            # the one at the limit itself by that order (seen: 1.1e-9 relative)
            assert at_limit.max_error_bound[j] >= check[j] * (1 - 1e-7)
    # measured: joint 3 reaches 0.0912 rad at the limit (0.152 with the symmetric β_min = 1 - Q_ii; 0.067 before
    # the 10-ms hold was covered, theory §3.3)
    assert d.feasible.tolist() == [True, True, False]
    assert d.summary().count("IMPOSSIBLE within the limit") == 1


def test_a_refused_design_runs_uncertified_for_comparison_when_asked(tmp_path):
    """Issue 28, item 4: ``on_refusal = "uncertified"`` runs a refused suction design beside the others, designed
    for the largest certifiable declaration (its factor times the declared half-widths), states no certificate
    (none in its run entry, none in its saved results, so no band is drawn), says why in its entry, the console
    table and report.md, and the refusal itself is still reported (``--strict`` still fails on it)."""
    from robosmc.cli import run_table, strict_failures
    from robosmc.experiments.common import load_results

    sc = validate({"name": "cmp", "duration": 2.0, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
                   "plant": {"payload": 0.05},
                   "controllers": [{"kind": "computed-torque", "bandwidth": 20.0, "period": 0.002},
                                   {"kind": "suction", "name": "wide", "bandwidth": 20.0, "period": 0.002,
                                    "on_refusal": "uncertified",
                                    "uncertainty": {"kind": "links", "inertia": 0.15, "payload": 0.5}}]})
    summary = json.loads(run_scenario(sc, tmp_path).read_text())
    assert set(summary["refused"]) == {"wide"}
    scale = summary["refused"]["wide"]["largest_scale"]
    (run,) = [r for r in summary["runs"] if r["name"].endswith("wide (uncertified)")]
    assert run["predicted_bound"] is None and run["certified_share"] is None and not run["diverged"]
    assert run["uncertified"].startswith(f"designed for {printed_factor(scale)}x the declared set")
    assert run["params"]["controller"]["uncertainty"]["payload"] == pytest.approx(0.5 * scale)
    saved = {r.label: r.result for r in load_results(tmp_path)}
    assert "precision_bound" not in saved["wide (uncertified)"].signals
    assert "uncertified: designed for" in run_table(summary) and strict_failures(summary) == ["wide: refused"]
    assert "**Run uncertified, for comparison**: wide (uncertified)" in (tmp_path / "report.md").read_text()
