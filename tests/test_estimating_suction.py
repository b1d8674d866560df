"""Suction on the set estimated on line (docs/theory.md §5.3), the payload-changing plant, and the reproduction."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosmc.controllers import EstimatingSuction, SuctionController
from robosmc.errors import InvalidParameter
from robosmc.estimation import coordinates
from robosmc.experiments import beyond_adaptive
from robosmc.models import Perturbation, load
from robosmc.simulation import PayloadChange, Plant, simulate
from robosmc.trajectories import Sinusoid
from robosmc.uncertainty import ModelUncertainty

T = 1e-3
MOTION = Sinusoid((0.3, -0.2, 0.4), (0.5, 0.4, 0.6), (0.3, 0.45, 0.6), duration=3.0)


def plant_pair(picked=0.1, at=1.5):
    arm = load("lkc3")
    before = Perturbation.uniform(3, mass=1.01, inertia=1.01).apply(arm)
    after = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=picked).apply(arm)

    def mk(m):
        return Plant(m, viscous_friction=0.02, coulomb_friction=0.05, delay_samples=1,
                     disturbance=lambda t, q, qd, rng: 0.05 * np.sign(np.sin(7 * t + np.arange(3))))

    return PayloadChange(mk(before), mk(after), at), before, after


def declared(payload):
    return ModelUncertainty.links(load("lkc3"), 0.02, payload=payload, viscous=0.02, coulomb=0.05, disturbance=0.05)


def test_the_payload_change_plant_is_before_then_after():
    """The switching plant's run equals ``before``'s up to the change, and after it differs (the payload acts)."""
    plant, before, _ = plant_pair(picked=0.3, at=0.5)
    ctrl = SuctionController(declared(0.1), MOTION, bandwidth=20.0, period=T, sampling_delay=T, gains="simplified")
    a = simulate(plant, ctrl, MOTION, duration=1.0)
    b = simulate(plant.before, ctrl, MOTION, duration=1.0)
    k = 500
    assert np.array_equal(a.q[: k + 1], b.q[: k + 1])  # the tick at 0.5 s integrates `after` from then
    assert np.abs(a.q[k + 2:] - b.q[k + 2:]).max() > 1e-6
    with pytest.raises(InvalidParameter, match="same delay"):
        PayloadChange(Plant(load("lkc3")), Plant(load("lkc3"), delay_samples=1), 1.0)


@pytest.mark.parametrize("learn", ["in_step", pytest.param("after_write", marks=pytest.mark.long)])  # 3 s
def test_the_estimating_controller_certifies_every_tick_it_claims_and_tightens(learn):
    """lkc3, 0-0.15 kg declared (the fixed box certifies), 0.1 kg picked up at 1.5 s, 1-sample delay, friction
    and disturbance at their bounds: the truth stays in the estimated box, ``|e| <= B`` at every certified tick,
    the set was redesigned, and in the last 0.5 s the certificate is tighter than the fixed box's on every
    joint; the same when it learns after the write (the event's reopening still one delay ahead)."""
    unc = declared(0.15)
    plant, before, after = plant_pair(picked=0.1, at=1.5)
    fixed = simulate(plant, SuctionController(unc, MOTION, bandwidth=20.0, period=T, sampling_delay=T), MOTION,
                     duration=3.0)
    ctrl = EstimatingSuction(unc, MOTION, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0,
                             events=(1.5,), learn=learn)
    res = simulate(plant, ctrl, MOTION, duration=3.0)
    S = res.signals
    ok = S["certificate_void"][:, 0] == 0
    assert ok.mean() > 0.9
    assert np.all(np.abs(res.e[ok]) <= S["precision_bound"][ok])
    truth = np.where(res.t[:, None] < 1.5, coordinates(unc, before), coordinates(unc, after))
    assert np.all(S["estimate_lower"] <= truth + 1e-9) and np.all(truth <= S["estimate_upper"] + 1e-9)
    d = ctrl.describe()
    assert d["redesigns"] >= 2 and all(x["guaranteed"] for x in d["designs"])
    assert any(abs(x["t"] - (1.5 - T)) < 1e-9 for x in d["designs"])  # reopened one delay ahead of the change
    last = res.t >= 2.5
    assert np.all(S["precision_bound"][last].max(axis=0) < fixed.signals["precision_bound"][last].max(axis=0))
    for key in ("s", "Phi", "precision_bound", "estimate_lower", "guaranteed"):
        assert S[key].shape[0] == res.t.size


def test_phi_is_continuous_across_a_redesign():
    """A redesign takes over Φ (no jump at the switch beyond one tick of the balance) and ∫e."""
    unc = declared(0.15)
    plant, _, _ = plant_pair(picked=0.1, at=1.5)
    ctrl = EstimatingSuction(unc, MOTION, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0)
    res = simulate(plant.before, ctrl, MOTION, duration=1.0)
    phi, switch = res.signals["Phi"], np.flatnonzero(res.signals["redesign"][:, 0])
    assert switch.size >= 1
    steps = np.abs(np.diff(phi, axis=0)) / phi[:-1]
    for k in switch:
        assert steps[k - 1].max() <= 1.2 * steps[max(k - 10, 0): k - 1].max() + 1e-3, k


def test_a_set_too_wide_to_certify_runs_provisionally_and_restarts_the_certificate():
    """0-0.5 kg is refused by the fixed box (ρ(P) reaches 1 on the motion: the one-sided β_min no longer fails
    (45), the Neumann series itself does); the estimating controller starts on a
    provisional design, its ticks void, and certifies once the set has shrunk: from then on ``|e| <= B``."""
    unc = declared(0.5)
    with pytest.raises(Exception, match="spectral radius of P"):
        SuctionController(unc, MOTION, bandwidth=20.0, period=T, sampling_delay=T)
    plant, _, _ = plant_pair(picked=0.3, at=1.5)
    ctrl = EstimatingSuction(unc, MOTION, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0,
                             events=(1.5,))
    res = simulate(plant, ctrl, MOTION, duration=3.0)
    S = res.signals
    g = S["guaranteed"][:, 0]
    assert g[0] == 0 and g[-1] == 1 and "spectral radius of P" in ctrl.first_refusal
    assert np.all(S["certificate_void"][g == 0] == 1)
    ok = S["certificate_void"][:, 0] == 0
    assert ok.mean() > 0.8
    assert np.all(np.abs(res.e[ok]) <= S["precision_bound"][ok])


def test_bad_input_names_the_parameter():
    unc = declared(0.1)
    for kw, word in ((dict(sampling_delay=0.5e-3), "whole number"), (dict(events=(0.0005,)), "events"),
                     (dict(shrink=1.0), "shrink"), (dict(horizon=-1.0), "horizon"), (dict(design=None), "design"),
                     (dict(acceleration_max=-1), "acceleration_max")):
        args = dict(bandwidth=20.0, period=T, acceleration_max=200.0)
        args.update(kw)
        with pytest.raises(InvalidParameter, match=word):
            EstimatingSuction(unc, MOTION, **args)


# the whole reproduction (~15 s): make test-long; every claim's mechanism is a test of its own here
@pytest.mark.long
def test_the_reproduction_computes_its_claims(tmp_path):
    """``beyond-adaptive`` on lkc3 over 4 s: every claim is computed (and holds here), the figures are written; the
    containment claim is false for a truth the run did not have."""
    path = beyond_adaptive.run(tmp_path, arms=("lkc3",), duration=4.0)
    s = json.loads(path.read_text())
    expected = {"lkc3_estimate_contains_truth", "lkc3_estimator_premise", "lkc3_estimating_certificate_holds",
                "lkc3_fixed_box", "lkc3_adaptive_beats_computed_torque", "lkc3_only_estimation_certifies",
                "lkc3_estimating_certified_share"}
    assert expected <= set(s["claims"])
    for key in expected - {"lkc3_adaptive_beats_computed_torque"}:
        assert s["claims"][key], s["claim_details"][key]
    # the share counts a certificate only until a premise fails (issue 25): here only the provisional phases
    # (the start, the pick-up) are void, the disturbance's jumps absorbed by the sliding condition's margin
    share = s["claim_details"]["lkc3_estimating_certified_share"]
    assert [c.split(" at ")[0] for c in share["values"]["void_causes"]] == ["provisional design"] * 2
    assert (tmp_path / "lkc3_payload_interval.png").stat().st_size > 10_000
    lo, hi = s["arms"]["lkc3"]["payload_interval_final"]
    assert lo <= 0.3 <= hi and hi - lo < 0.1
    # a wrong truth: 0.45 kg instead of 0.3 kg picked up is outside the final box
    _, unc, motion, plant, before, after = beyond_adaptive.setting("lkc3", tmp_path, 4.0)
    ctrl = EstimatingSuction(unc, motion, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0,
                             events=(beyond_adaptive.PICKUP,))
    res = simulate(plant, ctrl, motion, duration=4.0)
    wrong = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=0.45).apply(load("lkc3"))
    assert beyond_adaptive.containment(res, ctrl, unc, before, after)["outside"] == 0
    assert beyond_adaptive.containment(res, ctrl, unc, before, wrong)["outside"] > 0


def test_a_restart_raises_phi_and_the_bound_with_it():
    """``continue_from(restart=r)``: Φ becomes ``max(Φ, r)`` and the next precision bound is the steady-state one of
    that Φ (``2Φ/(eλ)`` on e for the integral surface), not the old layer's."""
    unc = declared(0.1)
    a = SuctionController(unc, MOTION, bandwidth=20.0, period=T)
    for k in range(5):
        a.step(k * T, MOTION.evaluate(k * T)[0], MOTION.evaluate(k * T)[1])
    b = SuctionController(unc, MOTION, bandwidth=20.0, period=T)
    r = 10 * a.thickness
    b.continue_from(a, restart=r)
    assert np.allclose(b.thickness, r) and b.tick == 5
    b.step(5 * T, *MOTION.evaluate(5 * T)[:2])
    B = b.signals()["precision_bound"][-1]
    assert np.all(B >= 0.9 * 2 * r / (np.e * 20.0))


def test_the_estimator_uses_the_saturated_torque_the_actuators_held():
    """Actuator limits that clip the command at some ticks: the estimator takes the clipped, delayed command (what
    the plant held), and the truth stays inside; a wrong held torque (the unclipped command) would lose it."""
    unc = declared(0.15)
    limits = np.array([0.3, 3.8, 1.2])  # the run commands up to 0.36, 4.2, 1.3 N·m
    arm = load("lkc3")
    true = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=0.1).apply(arm)
    plant = Plant(true, viscous_friction=0.02, coulomb_friction=0.05, delay_samples=1, torque_limits=limits)
    ctrl = EstimatingSuction(unc, MOTION, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0,
                             torque_limits=limits)
    res = simulate(plant, ctrl, MOTION, duration=2.0)
    assert res.saturated.sum() > 20  # the limits did act
    x = coordinates(unc, true)
    S = res.signals
    assert np.all(S["estimate_lower"] <= x + 1e-9) and np.all(x <= S["estimate_upper"] + 1e-9)
    assert ctrl.estimator.contradictions == 0


def test_a_certified_redesign_begins_a_new_certificate_one_delay_window_later(tmp_path):
    """``certificate_restart`` is 1 exactly ``w = 1 + delay`` ticks after each redesign that ends a provisional
    phase (the first tick whose delay premise compares the new design's commands with its own), never after a
    redesign from one certified set to the next, and the ticks from there are certified until a premise fails:
    a provisional start no longer hides them (issue 25)."""
    from robosmc.simulation import certified_ticks, metrics

    _, unc, motion, plant, _, _ = beyond_adaptive.setting("lkc3", tmp_path, 1.0)
    ctrl = EstimatingSuction(unc, motion, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0)
    res = simulate(plant, ctrl, motion, duration=1.0)
    S = res.signals
    w = 2
    g, r = S["guaranteed"][:, 0] > 0, S["redesign"][:, 0] > 0
    ending_provisional = np.flatnonzero(r & g & ~np.concatenate([[True], g[:-1]]))
    assert np.any(r & g & np.concatenate([[True], g[:-1]])), "the run should also redesign on a certified set"
    restarts = np.flatnonzero(S["certificate_restart"][:, 0] > 0)
    assert ending_provisional.size and restarts.tolist() == (ending_provisional + w).tolist()
    ok = certified_ticks(res)
    assert not ok[: restarts[0]].any() and ok[restarts[0]]
    m = metrics(res)
    assert m.first_certified_at == pytest.approx(res.t[restarts[0]])
    assert m.certificate_restarts == restarts.size and m.violations_while_valid == 0


@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_a_strip_that_contradicts_the_declaration_voids_the_certificate_to_the_end_and_says_so(tmp_path, learn):
    """The truth leaves the declared set mid-run (1.0 kg picked up at 1 s against a declared 0-0.5 kg, no
    event declared): the first strip that empties the box is reported (``declaration_contradicted`` from that
    tick, ``contradicted_at``), the certificate is void from there to the end with that cause (never restarted),
    the estimate is dropped for the declared box (not kept as a collapsed set), and no tick marked certified
    violates its bound. Break-checked: ignoring the contradiction (the old behaviour: the direction left as it
    was, counted) fails every assertion on the flag and the cause."""
    from dataclasses import replace

    from robosmc.simulation import certified_ticks, metrics

    # beyond-adaptive's lkc3 (certified once its set has shrunk); the truth picks up 1.0 kg at 1 s, unannounced
    _, unc, motion, plant, _, _ = beyond_adaptive.setting("lkc3", tmp_path, 2.0)
    heavy = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=1.0).apply(load("lkc3"))
    plant = replace(plant, after=replace(plant.after, model=heavy), time=1.0)
    ctrl = EstimatingSuction(unc, motion, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0,
                             learn=learn)
    res = simulate(plant, ctrl, motion, duration=2.0)
    assert ctrl.contradicted_at is not None and 1.0 <= ctrl.contradicted_at < 1.1
    flag = res.signals["declaration_contradicted"][:, 0]
    k = int(np.argmax(flag > 0))
    assert res.t[k] == pytest.approx(ctrl.contradicted_at) and flag[k:].all() and not flag[:k].any()
    ok = certified_ticks(res)
    assert ok[:k].any() and not ok[k:].any()
    m = metrics(res)
    assert m.certificate_void_causes[-1] == {"t": pytest.approx(ctrl.contradicted_at), "joint": None,
                                            "cause": "declaration_contradicted", "until": None}
    assert m.violations_while_valid == 0
    lo, hi = res.signals["estimate_lower"][-1], res.signals["estimate_upper"][-1]
    np.testing.assert_array_equal(lo, -1.0)  # the declared box, not a set the data contradicted
    np.testing.assert_array_equal(hi, 1.0)
    assert ctrl.describe()["contradicted_at"] == ctrl.contradicted_at


@pytest.mark.parametrize("controller", ["estimating", "fixed box"])
@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
@pytest.mark.parametrize("direction, kind", [
    ("heavier payload", {"inertial_parameters", "rigid_body_dynamics"}),
    ("payload elsewhere", {"inertial_parameters", "rigid_body_dynamics"}),
    ("a link beyond its factor", {"inertial_parameters", "rigid_body_dynamics"}),
    ("friction beyond", {"viscous_friction"}),
    ("an unmodelled delay", {"delay"}),
])
def test_a_suction_controller_on_plants_outside_its_set_is_flagged_and_never_certifies_a_violation(
        controller, engine, direction, kind):
    """lkc3, links ±5% and 0-0.05 kg at the tip declared, the estimating or the fixed-box suction controller, a
    plant outside in each direction (a 0.5 kg payload; the declared 0.05 kg 0.3 m from the tip; link 3 at 1.3x;
    0.5 N·m·s/rad of viscous friction on joint 2; a 3-sample delay), in either engine: the report names it before
    the run; no tick marked certified is above its bound, while the runs do leave it (measured over 0.5 s:
    231-431 ticks above it, none with the delay or the moved payload), and the certificate ends at or before
    the first such tick. The estimating controller's data contradict the set at the first strip (measured: 1 ms
    in all ten); the fixed box's certificate ends at a run-time premise (the delay premise or a layer exit,
    measured at certified shares of 0.2-15%; 97.6% with the delay, which never leaves the bound)."""
    from robosmc.models import bundled_path
    from robosmc.simulation import MujocoPlant, metrics, undeclared

    arm = load("lkc3")
    unc = ModelUncertainty.links(arm, 0.05, payload=0.05)
    ctrl = (EstimatingSuction(unc, MOTION, bandwidth=20.0, period=T, acceleration_max=200.0)
            if controller == "estimating" else SuctionController(unc, MOTION, bandwidth=20.0, period=T,
                                                                 horizon=1.0))
    payload = {"heavier payload": 0.5, "payload elsewhere": 0.05}.get(direction, 0.0)
    offset = (0.3, 0.0, 0.0) if direction == "payload elsewhere" else (0.0, 0.0, 0.0)
    f = np.array([1.0, 1.0, 1.3 if direction == "a link beyond its factor" else 1.0])
    pert = Perturbation.uniform(3, mass=f, inertia=f)
    friction = np.array([0.0, 0.5 if direction == "friction beyond" else 0.0, 0.0])
    delay = 3 if direction == "an unmodelled delay" else 0
    if engine == "pinocchio":
        true = Perturbation.uniform(3, mass=f, inertia=f, payload=payload, payload_offset=offset).apply(arm)
        plant = Plant(true, viscous_friction=friction, delay_samples=delay)
    else:
        plant = MujocoPlant(bundled_path("lkc3").with_name("mujoco_lkc3.xml"), timestep=T, perturbation=pert,
                            payload=payload, payload_offset=offset, damping=friction, delay_samples=delay)
    found = {u.kind for u in undeclared(plant, ctrl)}
    assert found and found <= kind | {"rigid_body_dynamics"} and found & kind, found
    res = simulate(plant, ctrl, MOTION, duration=0.5, on_divergence="return")
    m = metrics(res)
    assert m.violations_while_valid == 0
    if controller == "estimating":
        assert ctrl.contradicted_at is not None and m.certificate_void_causes[0]["cause"] == "declaration_contradicted"
    above = np.flatnonzero(np.any(np.abs(res.e) > res.signals["precision_bound"], axis=1))
    if direction not in ("an unmodelled delay", "payload elsewhere"):  # the zero above is not empty
        assert above.size > 0
        assert m.certificate_void_causes and m.certificate_void_causes[0]["t"] <= res.t[above[0]]


def test_a_set_with_no_provisional_design_passes_on_that_designs_advice_which_constructs():
    """Issue 26 item 2: at λ = 600 rad/s and 1 kHz not even the centre of lkc3's box (links ±2%, 0-0.5 kg) with
    every half-width divided by 64 certifies: the hold and delay's loop gain (1.23, measured). The refusal
    passes on that design's own refusal, whose λ, followed as printed, constructs the controller (before, it
    said "declare smaller friction or disturbance bounds", of a declaration that has none)."""
    import re

    from robosmc.uncertainty import UncertaintyTooLarge

    unc = ModelUncertainty.links(load("lkc3"), 0.02, payload=0.5)
    with pytest.raises(UncertaintyTooLarge) as info:
        EstimatingSuction(unc, MOTION, bandwidth=600.0, period=T, acceleration_max=200.0)
    text = str(info.value)
    assert info.value.term == "provisional" and "that design's own refusal: the sampling and delay" in text
    lam = float(re.search(r"lambda = \[([0-9.]+), [0-9., ]+\] rad/s or lower passes", text).group(1))
    assert 100.0 < lam < 600.0
    c = EstimatingSuction(unc, MOTION, bandwidth=lam, period=T, acceleration_max=200.0)
    assert np.allclose(c.inner.bandwidth, lam)


def _estimating_scenario(duration: float, motion: float) -> dict:
    from robosmc.experiments.scenario import validate

    return validate({"name": "est", "duration": duration, "settle_time": 0.0, "robot": {"model": "lkc3"},
                     "trajectory": {"kind": "quintic", "start": [0.0, 0.0, 0.0], "end": [0.3, 0.2, 0.1],
                                    "duration": motion},
                     "controllers": [{"kind": "suction", "name": "est", "bandwidth": 20.0, "period": 1e-3,
                                      "uncertainty": {"kind": "links", "inertia": 0.02, "payload": 0.1},
                                      "estimation": {"acceleration_max": 200.0}}]})


def test_a_scenarios_estimating_table_spans_the_motion_but_never_more_than_the_run():
    """A fuzz case: a motion of 5e5 s in a 0.01-s run tabulated the whole motion (26 GiB, a MemoryError), past
    the work budget, which counts the run's ticks. The table now stops at the run's end; a run longer than its
    motion keeps the motion's table (past it a tick's gains are computed on line, as before)."""
    from robosmc.experiments.build import build
    from robosmc.experiments.run import simulate_scenario

    short = _estimating_scenario(0.05, 200.0)
    (ctrl,) = build(short).controllers.values()
    assert ctrl.table_ticks == 51  # ticks 0 .. 50 of the 0.05-s run, not the 200,001 of the motion
    _, entries, _ = simulate_scenario(short)
    assert not entries["est"]["diverged"]
    (longer,) = build(_estimating_scenario(1.0, 0.5)).controllers.values()
    assert longer.table_ticks == 501  # the motion's 0.5 s, as before this change
