"""Declare from data (robosmc.identification, docs/theory.md §5.4): the box found encloses the truth, is the exact
one a linear program finds over every strip (a second algorithm), shrinks with more logs, refuses logs that cannot
be right, and a checked declaration that misses the truth in any direction says where and by how much."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

import robosmc.identification as ident
from robosmc.cli import main
from robosmc.controllers import ComputedTorque
from robosmc.errors import InvalidParameter
from robosmc.experiments.build import build_robot, build_uncertainty
from robosmc.experiments.declare import declare_scenario
from robosmc.experiments.scenario import ScenarioError, load_scenario, validate
from robosmc.identification import (FrictionFamily, Log, LogRefused, MeasurementBounds, check, identify, read_log,
                                    strips_of)
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Sinusoid
from robosmc.uncertainty import ModelUncertainty

ARM = load("lkc3")
TRUTH = Perturbation.uniform(3, mass=1.06, inertia=1.06, payload=0.3).apply(ARM)
FRICTION = dict(viscous=[0.05, 0.04, 0.03], coulomb=[0.1, 0.08, 0.06])
MOTIONS = [Sinusoid((0.3, -0.2, 0.4), (0.5, 0.4, 0.6), (0.3, 0.45, 0.6), duration=1.0),
           Sinusoid((0.1, 0.2, -0.4), (0.6, 0.5, 0.4), (0.5, 0.35, 0.7), duration=1.0),
           Sinusoid((-0.2, 0.1, 0.2), (0.4, 0.6, 0.5), (0.7, 0.3, 0.5), duration=1.0)]
FAMILY = FrictionFamily(viscous_max=0.2, coulomb_max=0.4, velocity_scale=0.01)


def prior(**kw) -> ModelUncertainty:
    return ModelUncertainty.links(ARM, kw.pop("inertia", 0.2), payload=kw.pop("payload", 1.0), file_friction=False,
                                  friction_margin=0.0, **kw)


def make_log(motion, truth=TRUTH, friction=FRICTION, name="log", duration=1.0) -> Log:
    plant = Plant(truth, viscous_friction=friction["viscous"], coulomb_friction=friction["coulomb"])
    r = simulate(plant, ComputedTorque(ARM, motion, bandwidth=15.0, period=1e-3), motion, duration=duration)
    return Log(r.t, r.q, r.qd, r.tau_applied, name=name)


@pytest.fixture(scope="module")
def logs():
    return [make_log(m, name=f"log{k}") for k, m in enumerate(MOTIONS)]


@pytest.fixture(scope="module")
def short_logs():
    """0.3-s logs: the linear programs they are checked against stay small (900 strips each)."""
    return [make_log(m, name=f"short{k}", duration=0.3) for k, m in enumerate(MOTIONS[:2])]


def truth_x(found, truth=TRUTH, friction=FRICTION):
    return found.true_coordinates(truth.parameters(), friction["viscous"], friction["coulomb"])


def inside(found, x, tol=1e-9) -> bool:
    return bool(np.all(x >= found.lower - tol) and np.all(x <= found.upper + tol))


def exact_box(strips, m):
    """The exact range of each coordinate over ``{|x| <= 1, L <= A x <= U}``: one linear program per end, over
    every strip (no propagation, no subset)."""
    A_ub, b_ub = np.vstack([strips.A, -strips.A]), np.concatenate([strips.U, -strips.L])
    lo, hi = np.empty(m), np.empty(m)
    for j in range(m):
        for sign, out in ((1.0, lo), (-1.0, hi)):
            c = np.zeros(m)
            c[j] = sign
            r = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(-1, 1)] * m, method="highs")
            assert r.status == 0
            out[j] = r.x[j]
    return lo, hi


def test_the_box_encloses_the_truth_and_holds_on_held_back_logs(logs):
    found = identify(prior(), logs[:1], friction=FAMILY)
    x = truth_x(found)
    assert inside(found, x), (x, found.lower, found.upper)
    assert found.identified.all()
    assert np.all(found.widths < 0.2)  # every direction narrowed at least 5x from the prior (measured 0.0075-0.18)
    held = check(found.declaration(), logs[1:])
    assert held.encloses and held.first is None and held.margin > 0, held.text()


def test_the_box_is_the_exact_one_and_shrinks_as_logs_are_added(short_logs):
    """Against linear programming over every strip: within 2x per direction (the issue's bound), here equal to
    to its solver's tolerance; and each added log only narrows it."""
    unc = prior()
    before = None
    for k in (1, 2):
        found = identify(unc, short_logs[:k], friction=FAMILY)
        strips = ident._all_strips(unc, short_logs[:k], None, FAMILY, None, None, None)
        lo, hi = exact_box(strips, found.lower.size)
        exact = hi - lo
        ours = found.upper - found.lower
        # an outer bound; the tolerance is both programs' (HiGHS accepts a strip violated by 1e-7 N·m, ~2e-6 in
        # x here), which LP_PAD keeps outside
        assert np.all(found.lower <= lo + 5e-6) and np.all(hi <= found.upper + 5e-6)
        assert np.all(ours <= 2 * exact), (ours, exact)
        if k <= 2:  # 897 and 1,794 strips: the linear programs see every one
            assert ours == pytest.approx(exact, abs=3e-5)
        if before is not None:
            assert np.all(ours <= before + 1e-9)
        before = ours


def test_on_a_subset_of_strips_the_box_stays_within_twice_the_exact_one(short_logs, monkeypatch):
    """Above ``LP_ROWS`` strips the programs see a chosen subset: still an outer bound, and within 2x."""
    monkeypatch.setattr(ident, "LP_ROWS", 300)
    unc = prior()
    found = identify(unc, short_logs, friction=FAMILY)
    lo, hi = exact_box(ident._all_strips(unc, short_logs, None, FAMILY, None, None, None), found.lower.size)
    assert np.all(found.lower <= lo + 5e-6) and np.all(hi <= found.upper + 5e-6)  # tolerance: as above
    assert np.all(found.upper - found.lower <= 2 * (hi - lo)), (found.upper - found.lower, hi - lo)


def noisy(log: Log, rng, resolution=1e-5, velocity=1e-3) -> Log:
    """The log as an encoder of ``resolution`` (rad) and a velocity estimate within ``velocity`` (rad/s) see it."""
    return Log(log.t, np.round(log.q / resolution) * resolution, log.qd + rng.uniform(-velocity, velocity,
                                                                                       log.qd.shape),
               log.tau, name=f"{log.name} measured")


def test_a_measured_log_keeps_the_truth_when_its_noise_is_declared(logs):
    rng = np.random.default_rng(3)
    measured = [noisy(log, rng) for log in logs[:2]]
    bounds = MeasurementBounds(position=0.5e-5, velocity=1e-3)
    found = identify(prior(), measured, bounds, friction=FAMILY)
    assert inside(found, truth_x(found))
    assert found.identified.any() and found.widths.min() < 0.5  # the payload is resolved (measured 0.2)
    assert check(found.declaration(), [noisy(logs[2], rng)], bounds).encloses
    # undeclared noise: the exact-measurement strips are too narrow for these samples
    with pytest.raises(LogRefused, match="contradicts the prior"):
        identify(prior(), measured, None, friction=FAMILY)


def test_a_direction_the_logs_do_not_excite_keeps_its_prior_width():
    """Joint 1 (vertical axis) held still: link 1's inertia never enters a strip, so it is not identified."""
    still = Sinusoid((0.0, -0.2, 0.4), (0.0, 0.4, 0.6), (0.3, 0.45, 0.6), duration=1.0)
    found = identify(prior(), [make_log(still)], friction=FAMILY)
    d = {lab: (i, lo, hi) for lab, i, lo, hi in zip(found.labels, found.identified, found.lower, found.upper)}
    assert d["link 1 (x(1 +- 0.2))"] == (False, -1.0, 1.0)
    assert d["viscous 1"][0] is np.False_ or not d["viscous 1"][0]
    assert found.identified[3]  # the payload still is (measured width 0.01)


def with_file_friction(model, friction=FRICTION):
    """``model`` whose file states ``friction`` (what a declaration then models exactly, ``friction_margin = 0``)."""
    import pinocchio as pin

    from robosmc.models import RobotModel

    pm = pin.Model(model.pin_model)
    pm.damping, pm.friction = np.array(friction["viscous"], float), np.array(friction["coulomb"], float)
    return RobotModel(pm, name=model.name, tip_frame=model.tip_frame)


@pytest.mark.parametrize("truth, part", [
    (Perturbation.uniform(3, mass=1.06, inertia=1.06, payload=0.3), "links"),
    (Perturbation.uniform(3, mass=0.94, inertia=0.94, payload=0.3), "links"),
    (Perturbation.uniform(3, payload=0.5), "payload"),
    (Perturbation.uniform(3, payload=0.3), None),
])
def test_a_truth_outside_the_checked_declaration_is_found_in_each_direction(truth, part):
    """Links ±3%, a payload in 0-0.4 kg, the friction known: links 6% above, 6% below, a payload above its range
    are each reported (the interval, or a joint contradiction), and the enlargement of the part that misses encloses
    the log while 5% less does not (its bisection is to 2%); a truth inside is enclosed."""
    unc = ModelUncertainty.links(with_file_friction(ARM), 0.03, payload=0.4, friction_margin=0.0)
    log = make_log(MOTIONS[0], truth=truth.apply(ARM))
    c = check(unc, log)
    if part is None:
        assert c.encloses and c.margin > 0, c.text()
        return
    assert not c.encloses, c.text()
    assert c.first is None or (c.first["excess"] > 0 and c.margin < 0)
    f = c.enlargement[part]
    assert f is not None and f > 1, c.text()
    assert check(unc.scaled(f, part), log).encloses
    assert not check(unc.scaled(f / 1.05, part), log).encloses


def test_a_log_that_contradicts_the_prior_is_refused_with_the_interval(logs):
    with pytest.raises(LogRefused, match=r"contradicts the prior declaration: the interval from t = .* joint \d"):
        identify(prior(inertia=0.01, payload=0.1), logs[:1], friction=FAMILY)


@pytest.mark.parametrize("change, match", [
    (lambda g: Log(g.t, g.q, g.qd, -g.tau), "sign flipped"),
    (lambda g: Log(g.t * 1000, g.q, g.qd, g.tau), "do not integrate"),
    (lambda g: Log(g.t, np.degrees(g.q), g.qd, g.tau), "do not integrate"),
    (lambda g: Log(g.t, g.q, g.qd, g.tau * 100), "units"),
])
def test_a_log_that_cannot_be_right_is_refused_with_the_reason(logs, change, match):
    with pytest.raises(LogRefused, match=match):
        identify(prior(), [change(logs[0])], friction=FAMILY)


def test_bad_log_files_are_refused_in_one_line(tmp_path, logs):
    t = logs[0].t
    with pytest.raises(LogRefused, match="time must increase"):
        Log(t[::-1], logs[0].q, logs[0].qd, logs[0].tau)
    with pytest.raises(LogRefused, match="not finite at row 3"):
        Log(t, logs[0].q, np.where(np.arange(t.size)[:, None] == 3, np.nan, logs[0].qd), logs[0].tau)
    (tmp_path / "x.csv").write_text("t,q1,qd1\n0,0,0\n1,0,0\n")
    with pytest.raises(LogRefused, match="missing .*tau1"):
        read_log(tmp_path / "x.csv")
    with pytest.raises(InvalidParameter, match="must end in one of"):
        read_log(tmp_path / "x.txt") if (tmp_path / "x.txt").write_text("") is not None else None


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".parquet"])
def test_a_log_round_trips_through_each_format(tmp_path, logs, suffix):
    back = read_log(logs[0].save(tmp_path / f"log{suffix}"))
    for k in ("t", "q", "qd", "tau"):
        np.testing.assert_array_equal(getattr(back, k), getattr(logs[0], k))


def test_irregular_sampling_is_read_as_it_is(logs):
    """Every other sample dropped for a stretch: the intervals follow the times, and the truth stays inside."""
    g = logs[0]
    keep = np.ones(g.t.size, bool)
    keep[200:400:2] = False
    # the torque held over a merged interval is the mean of the two held in it: the log says so
    tau = g.tau.copy()
    for k in range(199, 399, 2):
        tau[k] = 0.5 * (g.tau[k] + g.tau[k + 1])
    sparse = Log(g.t[keep], g.q[keep], g.qd[keep], tau[keep], name="irregular")
    found = identify(prior(), [sparse], friction=FAMILY)
    assert inside(found, truth_x(found))
    s = strips_of(prior(), sparse, friction=FAMILY)
    assert np.unique(np.round(np.diff(np.unique(s.time)), 6)).tolist() == [0.001, 0.002]


def test_the_scenario_box_is_the_set_found(tmp_path, logs):
    sc = validate({"name": "p", "duration": 1.0, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
                   "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"inertia": 0.2, "payload": 1.0, "file_friction": False}}]})
    found = declare_scenario(sc, logs[:1], holdout=logs[1:2], friction=FAMILY)
    assert found.holdout.encloses
    unc = build_uncertainty(found.scenario["controllers"][0]["uncertainty"], build_robot(sc["robot"], sc["plant"]))
    np.testing.assert_allclose(unc.theta, found.identification.declaration().theta, rtol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(5):  # a drawn member of the scenario's set lies in the box found
        x = found.identification.true_coordinates(unc.sample(rng).parameters(), *[[0.0] * 3] * 2)[:4]
        assert np.all(x >= found.identification.lower[:4] - 1e-9) and np.all(x <= found.identification.upper[:4] +
                                                                                1e-9)
    half = unc.scaled(0.5)
    np.testing.assert_allclose(half.weights, 0.5 * unc.weights)
    np.testing.assert_allclose(half.theta, unc.theta)  # scaled about its own centre, not the prior's
    bad = {**found.scenario["controllers"][0]["uncertainty"], "box": [[0.0, 0.1]]}
    with pytest.raises(ScenarioError, match=r"uncertainty.box: must have one \[lo, hi\] row per declared direction"):
        build_uncertainty(bad, build_robot(sc["robot"], sc["plant"]))


def test_the_command_declares_checks_and_its_scenario_designs(tmp_path, short_logs, capsys):
    prior_file = tmp_path / "prior.toml"
    prior_file.write_text('name = "p"\nduration = 1.0\n[robot]\nmodel = "lkc3"\n[trajectory]\nkind = "lkc"\n'
                          '[[controllers]]\nkind = "suction"\nbandwidth = 20.0\nperiod = 1e-3\n'
                          '[controllers.uncertainty]\ninertia = 0.2\npayload = 1.0\nfile_friction = false\n')
    a, b = short_logs[0].save(tmp_path / "a.csv"), short_logs[1].save(tmp_path / "b.npz")
    out = tmp_path / "declared.toml"
    assert main(["declare", str(prior_file), "--log", str(a), "--holdout", str(b), "--friction", "0.2,0.4", "--out",
                 str(out)]) == 0
    printed = capsys.readouterr().out
    assert "payload 0..1 kg" in printed and "encloses the logs" in printed
    assert load_scenario(out)["controllers"][0]["uncertainty"]["box"] is not None
    assert main(["declare", str(out), "--check", "--log", str(b)]) == 0
    assert "encloses the logs" in capsys.readouterr().out
    assert main(["declare", str(prior_file), "--check", "--log", str(a)]) == 3  # the prior models no friction
    printed = capsys.readouterr().out
    assert "does NOT enclose" in printed and "disturbance" in printed
    assert main(["design", str(out)]) == 0
    assert "|e| <=" in capsys.readouterr().out


def test_an_identification_started_from_an_earlier_one_only_narrows_it(short_logs):
    logs = short_logs
    first = identify(prior(), logs[:1], friction=FAMILY)
    both = identify(prior(), logs[:2], friction=FAMILY, start=first)
    assert np.all(both.lower >= first.lower) and np.all(both.upper <= first.upper)
    assert inside(both, truth_x(both))
    with pytest.raises(InvalidParameter, match="same directions"):
        identify(prior(), logs[:1], start=first)  # no friction family: other directions


def test_a_still_joint_under_encoder_flicker_and_velocity_noise_is_not_refused(logs):
    """A joint held still reads as flicker of one encoder step and a velocity noise: its sums of |Δq| and |q̇ T|
    differ by 20x, yet its units are right; the chunked slope ignores a joint that does not move."""
    still = Sinusoid((0.0, -0.2, 0.4), (0.0, 0.4, 0.6), (0.3, 0.45, 0.6), duration=1.0)
    g = make_log(still)
    rng = np.random.default_rng(5)
    q = g.q.copy()
    q[:, 0] = rng.integers(0, 2, g.t.size) * 1e-5  # flicker
    found = identify(prior(), [Log(g.t, q, g.qd + rng.uniform(-1e-3, 1e-3, g.qd.shape), g.tau)],
                     MeasurementBounds(position=1e-5, velocity=1e-3), friction=FAMILY)
    assert inside(found, truth_x(found))


def test_a_search_on_a_declared_scenario_shrinks_the_box_about_its_centre(logs):
    """The precision search's smaller declaration scales the box's half-widths, never the prior's keys (which would
    move the box's centre toward the file)."""
    from robosmc.experiments.precision_search import Choice, option_scenario

    sc = validate({"name": "p", "duration": 1.0, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
                   "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"inertia": 0.2, "payload": 1.0, "file_friction": False}}]})
    declared = declare_scenario(sc, logs[:1], friction=FAMILY).scenario
    model = build_robot(sc["robot"], sc["plant"])
    full = build_uncertainty(declared["controllers"][0]["uncertainty"], model)
    for part in (None, "links", "payload"):
        made = option_scenario(declared, 0, Choice(1000.0, 1.0, "full", "compensated", 0.5, part), model=model)
        half = build_uncertainty(made["controllers"][0]["uncertainty"], model)
        np.testing.assert_allclose(half.theta, full.theta, rtol=1e-12)  # the same centre
        want = np.array([0.5 if part in (None, "payload" if lab.startswith("payload") else "links") else 1.0
                         for lab in full.labels])
        np.testing.assert_allclose(half.weights, want * full.weights, rtol=1e-12)
