"""``robosmc design --precision``: the search of rates, motion factors and structures, checked by running what it
writes (the simulated plant and the controller's own certificate are the judges, not the search's numbers)."""

from __future__ import annotations

import copy
import json
from dataclasses import replace

import numpy as np
import pytest

from robosmc.cli import main
from robosmc.errors import InvalidParameter
from robosmc.experiments.build import build, build_trajectory
from robosmc.experiments.precision_search import (AMPLE_ACCELERATION, SMALLEST, estimation_plants,
                                                  estimation_table, evaluate_option, search_designs,
                                                  slowed_trajectory, structure_groups)
from robosmc.experiments.run import run_scenario
from robosmc.experiments.scenario import load_scenario, validate
from robosmc.experiments.schema import ScenarioError
from robosmc.models import load

SCENARIO = """name = "lkc search"
duration = 2.5
settle_time = 0.3
[robot]
model = "lkc3"
[trajectory]
kind = "lkc"
[plant]
payload = 0.04
[[controllers]]
kind = "computed-torque"
bandwidth = 20.0
period = 0.01
[[controllers]]
kind = "suction"
name = "s"
bandwidth = 20.0
period = 0.01
[controllers.uncertainty]
kind = "links"
inertia = 0.05
payload = 0.05
"""


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("search") / "lkc.toml"
    path.write_text(SCENARIO)
    return load_scenario(path)


@pytest.fixture(scope="module")
def faster(scenario):
    """At 100 Hz the 10-ms hold keeps joint 3 at 0.17 rad; 500 Hz certifies 0.01 rad (measured)."""
    return search_designs(scenario, 0.01, rates=[100, 500], slower=[1.0])


def test_the_search_ranks_the_option_that_meets_first(faster):
    assert [o.rate for o in faster.options] == [500.0, 100.0]
    best, other = faster.options
    assert best.meets and max(best.certificate) <= 0.01 and not other.meets and other.ratio > 10
    assert not faster.impossible and faster.certified == [best]
    text = faster.summary()
    assert text.splitlines()[1].startswith("BEST: 500 Hz") and "IMPOSSIBLE" not in text


def test_the_written_option_runs_and_its_certificate_holds(faster, tmp_path):
    """Following the search's answer: its scenario file runs, the controller states a certificate within the
    precision asked, and the simulated error stays inside it at every certified tick; the baseline still runs."""
    paths = faster.write(tmp_path / "options")
    assert [p.name for p in paths] == ["option-1.toml"]
    doc = json.loads((tmp_path / "options" / "search.json").read_text())
    assert doc["written"] == ["option-1.toml"] and doc["options"][0]["meets"] and not doc["impossible"]
    summary = json.loads(run_scenario(load_scenario(paths[0]), tmp_path / "run", report=False).read_text())
    runs = {r["controller"]: r for r in summary["runs"]}
    assert set(runs) == {"computed-torque", "suction"} and not summary["refused"]
    s = runs["suction"]
    bound = np.max(s["predicted_bound"])
    assert bound <= 0.01, bound  # the controller's own certificate (its design, not the search's numbers)
    assert s["certified_share"] == 1.0 and s["violations_while_valid"] == 0 and s["bound_violations"] == 0
    assert not s["diverged"] and not s["undeclared"]
    assert np.max(s["max_error_after_settle"]) <= bound


@pytest.fixture(scope="module")
def impossible(scenario):
    return search_designs(scenario, 0.01, slower=[1.0, 1.5])


def test_impossible_names_the_nearest_option_and_the_declaration_that_would(impossible, scenario):
    assert impossible.impossible and len(impossible.options) == 2
    near = impossible.options[0]
    assert near.ratio <= impossible.options[1].ratio and near.ratio > 1
    text = impossible.summary()
    assert "IMPOSSIBLE with the declared set" in text and near.line() in text
    d = impossible.declaration
    assert d.meets and SMALLEST < d.declaration < 1 and d.choice == replace(near.choice, declaration=d.declaration)
    # the declaration option's file, built as a scenario: the controller's own prediction meets the precision
    b = build(d.scenario)
    (ctrl,) = [c for c in b.controllers.values() if c.name == "suction"]
    assert float(np.max(ctrl.uncertainty.declaration.inertia)) == pytest.approx(0.05 * d.declaration)
    assert float(ctrl.uncertainty.payload) == pytest.approx(0.05 * d.declaration)
    from robosmc.design import predict_precision

    pred = predict_precision(ctrl.uncertainty, b.trajectory, bandwidth=ctrl.bandwidth, period=ctrl.periods[0],
                             duration=b.trajectory.duration, gain_scale=ctrl.rho)
    assert pred.max_error_bound.max() <= 0.01
    # and the factor is the largest to the search's tolerance: 5% more misses
    more = evaluate_option((scenario, 1, np.full(3, 0.01), replace(d.choice, declaration=d.declaration * 1.05)))
    assert max(more.certificate) > 0.01


@pytest.mark.long  # its search runs every advice (~23 s): make test-long, which CI runs after make test
def test_impossible_even_at_the_smallest_declaration_names_the_rate_that_would(scenario, tmp_path):
    """1 mrad at 100 Hz: the held command alone keeps joint 3 above it whatever the declaration (0.00149 rad at
    0.001x, measured); the advice names the first faster rate that meets it, and following it certifies."""
    r = search_designs(scenario, 1e-3, slower=[1.0])
    assert r.impossible and not r.declaration.meets and r.declaration.declaration == SMALLEST
    assert "not even a declaration 0.001x" in r.summary()
    assert r.faster is not None and r.faster.meets and r.faster.rate in (200.0, 400.0, 800.0, 1600.0)
    assert f"it would at {r.faster.rate:g} Hz, as declared (--rates {r.faster.rate:g}" in r.summary()
    followed = search_designs(scenario, 1e-3, rates=[r.faster.rate], slower=[1.0])
    assert not followed.impossible and followed.certified[0].certificate == r.faster.certificate
    assert [p.name for p in r.write(tmp_path)] == ["option-1.toml"]  # the faster option, the one that meets
    written = load_scenario(tmp_path / "option-1.toml")
    assert written["controllers"][1]["period"] == pytest.approx(1 / r.faster.rate)
    assert json.loads((tmp_path / "search.json").read_text())["impossible"] is True


def test_nothing_is_written_when_no_advice_meets(scenario, tmp_path):
    r = search_designs(scenario, 1e-6, slower=[1.0])
    assert r.impossible and r.faster is None and not r.declaration.meets
    assert "not at up to 16x the highest rate allowed (at most 16000 Hz) either" in r.summary()
    assert r.write(tmp_path) == []  # nothing that certifies is written as if it did


def test_a_slower_motion_is_the_same_path_in_more_time(scenario):
    tr = slowed_trajectory(scenario["trajectory"], 2.0)
    arm = load("lkc3")
    base, slow = build_trajectory(scenario["trajectory"], arm), build_trajectory(tr, arm)
    assert slow.duration == pytest.approx(2 * base.duration)
    for t in (0.0, 0.3, 1.1, 2.0):  # q(2t) of the slow motion is q(t) of the given one, its speed halved
        q, qd, _ = base.evaluate(t)
        q2, qd2, _ = slow.evaluate(2 * t)
        np.testing.assert_allclose(q2, q, atol=1e-12)
        np.testing.assert_allclose(qd2, qd / 2, atol=1e-12)
    seq = {"kind": "sequence", "waypoints": [[0.0], [1.0]], "durations": [1.0], "profile": "quintic"}
    assert slowed_trajectory(seq, 3.0)["durations"] == [3.0]
    sine = {"kind": "sinusoid", "frequency": [2.0], "duration": None}
    assert slowed_trajectory(sine, 2.0)["frequency"] == [1.0]


def test_structures_name_their_joint_groups():
    assert structure_groups("full", 6) is None
    assert structure_groups("arm-wrist", 6) == [[0, 1, 2], [3, 4, 5]]
    assert structure_groups("per-joint", 2) == [[0], [1]]
    with pytest.raises(InvalidParameter, match="at least 4 joints"):
        structure_groups("arm-wrist", 3)


@pytest.mark.parametrize("kw, match", [
    (dict(rates=[-100.0]), "rates must be"), (dict(slower=[0.5]), "slower must be"),
    (dict(structures=["arm-wrist"]), "at least 4 joints"), (dict(structures=["diagonal"]), "structure must be"),
    (dict(precision=[0.01, 0.01]), "precision must be one value or 3"), (dict(precision=0.0), "precision must be"),
    (dict(controller="nope"), "named 'nope'"), (dict(surfaces=["sliding"]), "surfaces must be one or more of"),
    (dict(surfaces=[]), "surfaces must be"), (dict(tolerance=0.7), r"tolerance must be in \(0, 0.5\)")])
def test_choices_outside_their_ranges_are_refused_before_any_design(scenario, kw, match):
    precision = kw.pop("precision", 0.01)
    with pytest.raises((InvalidParameter, ScenarioError), match=match):
        search_designs(scenario, precision, **kw)


def test_the_surface_is_a_choice_and_the_one_that_meets_is_written_and_certifies(scenario, tmp_path):
    """The user's controller on the plain surface ``s = ė + λe`` at 200 Hz: 0.0409 rad at best on joint 3 (the
    lkc3 declaration above, measured), so 0.035 rad is missed; S85's integral surface (37) reaches 0.0292 rad
    there. Searched with both, the integral option is the answer, its file says so, and its run, the
    controller's own certificate the judge, holds 0.035 rad on every tick."""
    plain = copy.deepcopy(scenario)
    plain["controllers"][1]["surface"] = "plain"
    r = search_designs(plain, 0.035, rates=[200], slower=[1.0], surfaces=["plain", "integral"])
    best, own = r.options
    assert best.meets and best.choice.surface == "integral" and "integral surface" in best.line()
    assert not own.meets and own.choice.surface is None and max(own.certificate) > 0.035
    assert [o.choice.surface for o in r.certified] == ["integral"]
    path = r.write(tmp_path / "o", top=1)[0]
    written = load_scenario(path)
    assert written["controllers"][1]["surface"] == "integral"
    summary = json.loads(run_scenario(written, tmp_path / "run", report=False).read_text())
    s = {x["controller"]: x for x in summary["runs"]}["suction"]
    assert np.max(s["predicted_bound"]) <= 0.035 and s["certified_share"] == 1.0
    assert s["violations_while_valid"] == 0 and not s["undeclared"] and not s["diverged"]
    # where both meet, the controller's own surface ranks first; naming it twice designs it once
    both = search_designs(plain, 0.01, rates=[500], slower=[1.0], surfaces=["integral", "plain", "plain"])
    assert [o.meets for o in both.options] == [True, True]
    assert [o.choice.surface for o in both.options] == [None, "integral"]


def test_a_scenario_without_a_suction_controller_is_refused():
    sc = validate({"duration": 1.0, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
                   "controllers": [{"kind": "pd", "bandwidth": 10.0, "period": 0.01}]})
    with pytest.raises(ScenarioError, match="needs a suction controller"):
        search_designs(sc, 0.01)


def test_the_command_line_searches_and_writes(tmp_path, capsys):
    path = tmp_path / "lkc.toml"
    path.write_text(SCENARIO)
    code = main(["design", str(path), "--precision", "0.01", "--rates", "100,500", "--slower", "1",
                 "--write", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0 and "BEST: 500 Hz, motion x1, full" in out and "option-1.toml" in out
    assert (tmp_path / "o" / "option-1.toml").read_text().startswith("# robosmc design --precision, option 1")
    with pytest.raises(SystemExit) as info:  # argparse's own refusal, naming the option
        main(["design", str(path), "--precision", "0.01", "--rates", "1e3,x"])
    assert info.value.code == 2 and "--rates: expected comma-separated numbers" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:  # not argparse's "invalid <lambda> value"
        main(["design", str(path), "--precision", "0.01", "--pieces", "1,x"])
    assert info.value.code == 2 and "--pieces: expected comma-separated whole numbers, e.g. 1,8, got '1,x'" in \
        capsys.readouterr().err
    assert main(["design", str(path), "--precision", "0.01", "--slower", "0.5"]) != 0
    assert "slower must be one or more time factors >= 1" in capsys.readouterr().err
    plain = tmp_path / "plain.toml"  # the suction controller on the plain surface; 0.035 rad needs the integral
    plain.write_text(SCENARIO.replace('name = "s"', 'name = "s"\nsurface = "plain"'))
    assert main(["design", str(plain), "--precision", "0.035", "--rates", "200", "--slower", "1", "--surfaces",
                 "plain,integral"]) == 0
    assert "BEST: 200 Hz, motion x1, full, integral surface: meets it" in capsys.readouterr().out
    assert main(["design", str(path), "--precision", "0.01", "--surfaces", "sliding"]) != 0
    assert "surfaces must be one or more of ('integral', 'plain')" in capsys.readouterr().err


PUMA = """name = "puma search"
duration = 1.3
[robot]
model = "puma560"
[trajectory]
kind = "quintic"
start = [0.0, -0.5, 0.5, 0.0, 0.3, 0.0]
end = [0.6, -0.1, 0.1, 0.8, -0.2, 1.0]
duration = 1.0
[plant]
payload = 0.5
[[controllers]]
kind = "suction"
bandwidth = 20.0
period = 0.001
[controllers.uncertainty]
kind = "links"
inertia = 0.05
payload = 1.0
"""


def test_the_file_friction_bounded_instead_of_compensated_covers_the_plant(tmp_path):
    """The geared PUMA's file friction, not compensated but bounded: the option declares (1 + 0.25) times the
    file's viscous and Coulomb values, and the plant (the file's friction, a payload inside the set) has nothing
    the controller was not told of, by :func:`~robosmc.simulation.undeclared`'s own comparison."""
    from robosmc.models import load
    from robosmc.simulation import undeclared

    path = tmp_path / "puma.toml"
    path.write_text(PUMA)
    r = search_designs(load_scenario(path), 0.002, frictions=["bounded"])
    (o,) = r.options
    assert o.meets and o.choice.friction == "bounded" and "friction bounded" in o.line()
    u = o.scenario["controllers"][0]["uncertainty"]
    puma = load("puma560")
    assert u["file_friction"] is False
    np.testing.assert_allclose(u["viscous"], 1.25 * puma.viscous_friction, rtol=1e-12)
    np.testing.assert_allclose(u["coulomb"], 1.25 * puma.coulomb_friction, rtol=1e-12)
    b = build(o.scenario)
    (ctrl,) = b.controllers.values()
    assert not ctrl.uncertainty.friction.active and undeclared(b.plant, ctrl) == []
    short = build(validate({**o.scenario, "controllers": [{**o.scenario["controllers"][0], "uncertainty": {
        **u, "viscous": (0.5 * puma.viscous_friction).tolist()}}]}))
    flagged = undeclared(short.plant, next(iter(short.controllers.values())))
    assert [f.joint for f in flagged] == [1, 2, 3, 4, 5, 6] and {f.kind for f in flagged} == {"viscous_friction"}
    # the declaration without file friction has nothing to bound: "bounded" is not tried twice
    lkc = tmp_path / "lkc.toml"
    lkc.write_text(SCENARIO)
    assert len(search_designs(load_scenario(lkc), 0.01, frictions=["compensated", "bounded"]).options) == 1


# 15-25 s: make test-long; the search's other answers are checked by running them in the tests above
@pytest.mark.long
def test_on_line_estimation_is_offered_where_the_fixed_box_cannot_certify(tmp_path):
    """Item 4: the LKC arm with a 0-0.5 kg payload is refused as a fixed box (ρ(P) reaches 1); the controller's
    own estimation table lets the search simulate on-line estimation on the scenario's plant and the box's two
    corners, which certifies 0.1 rad (measured: first certified at 0.102 s, within 0.1 rad from 0.334 s on the
    worst plant, final certificate 0.0408 rad on joint 3), and that option is the one written."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "lkc_estimating_suction.toml"
    r = search_designs(load_scenario(example), 0.1, controller="suction, estimated set", slower=[1.0])
    assert r.impossible and r.options[0].refused and "spectral radius of P" in r.options[0].refused
    e = r.estimated
    assert e.meets and e.run["violations_while_valid"] == 0 and not e.run["diverged"]
    assert 0 < e.run["first_certified_at"] < 0.5 and max(e.certificate) <= 0.1
    # its plant's Coulomb friction (0.05 N·m, v_s 0.01 rad/s) needs 2 RK4 steps a tick to be the arm
    # (simulation.resolving_integration; at 1 the estimator's strips and the plant's step were undeclared): the
    # runs took them, and the written option carries them
    assert e.run["undeclared"] == [] and e.scenario["simulation"]["substeps"] == 2
    # the final certificate (the last tick's) is below the largest after settling, which the early, wider sets set
    assert all(f <= a for f, a in zip(e.certificate, e.run["largest_after_settling"]))
    assert max(e.certificate) < 0.5 * max(e.run["largest_after_settling"])  # measured 0.0318 against 0.0720
    assert "it would with on-line estimation" in r.summary() and "first certified at" in e.line()
    paths = r.write(tmp_path)
    written = load_scenario(paths[0])["controllers"]
    assert [c["name"] for c in written if c.get("estimation") is not None] == [
        "suction, estimated set (1000 Hz, motion x1, full)"]
    assert json.loads((tmp_path / "search.json").read_text())["estimated"]["run"]["first_certified_at"] == \
        e.run["first_certified_at"]


def test_without_friction_or_disturbance_declared_the_search_offers_estimation_itself(impossible, scenario):
    """Item 4 without a ``[controllers.estimation]`` table: the declaration bounds no friction and no disturbance,
    so the estimator's acceleration premise encloses nothing and the search supplies one; the option is simulated
    on the scenario's plant and the declared set's two extreme corners (links 0.95x without payload, 1.05x with
    0.05 kg), each inside the declared set. At 100 Hz its hold keeps joint 3 above 0.01 rad (measured 0.052 at
    the end): it does not meet, and the verdict says so."""
    e = impossible.estimated
    assert e is not None and not impossible.estimation_hint and not e.meets
    assert e.scenario["controllers"][1]["estimation"]["acceleration_max"] == AMPLE_ACCELERATION
    plants = estimation_plants(e.scenario, 1)
    assert list(plants) == list(e.run["plants"]) and len(plants) == 3
    corners = [(p["perturbation"]["inertia"], p["perturbation"]["mass"], p["payload"])
               for p in plants.values()][1:]
    assert corners == [(pytest.approx(0.95), pytest.approx(0.95), 0.0), (pytest.approx(1.05), pytest.approx(1.05),
                                                                          0.05)]
    assert e.run["within_from"] is None and max(e.certificate) > 0.01 and e.run["undeclared"] == []
    assert "it would not with on-line estimation" in impossible.summary()
    # the worst over the plants: no plant's final certificate is above the option's
    finals = [p["final_bound"] for p in e.run["plants"].values()]
    assert np.allclose(np.max(finals, axis=0), e.certificate) and e.run["violations_while_valid"] == 0


@pytest.mark.long  # two searches with every advice (~21 s): make test-long, which CI runs after make test
def test_a_declared_friction_or_disturbance_needs_the_users_acceleration_bound(scenario):
    """Where the estimator encloses a friction or disturbance bound over a period's velocities, the acceleration
    bound matters and is the user's to give: the search then says how, and simulates nothing."""
    from robosmc.experiments.build import build_robot

    c = scenario["controllers"][1]
    model = build_robot(scenario["robot"], scenario["plant"])
    assert estimation_table(c, model) == {"acceleration_max": AMPLE_ACCELERATION}
    for key in ("viscous", "coulomb", "disturbance"):
        u = {**c["uncertainty"], key: 0.01}
        assert estimation_table({**c, "uncertainty": u}, model) is None, key
    own = {"acceleration_max": [50.0]}
    assert estimation_table({**c, "uncertainty": {**c["uncertainty"], "coulomb": 0.01}, "estimation": own},
                            model) is own
    assert estimation_table({**c, "uncertainty": {**c["uncertainty"], "inertia": 0.0, "payload": 0.0}},
                            model) is None  # nothing to learn
    sc = copy.deepcopy(scenario)
    sc["controllers"][1]["uncertainty"]["viscous"] = 0.01
    r = search_designs(validate(sc), 0.01, slower=[1.0])
    assert r.impossible and r.estimated is None and r.estimation_hint
    assert "give the controller a [controllers.estimation] table (acceleration_max" in r.summary()


@pytest.mark.long  # three estimating runs (~15 s): make test-long, which CI runs after make test
def test_an_estimating_run_on_a_plant_with_undeclared_effects_meets_nothing(scenario):
    """A plant with friction the declaration does not have is not a truth of the declared set: the estimating
    option's runs then test nothing of it, whatever their certificates read, and the option says so (never
    "meets")."""
    sc = copy.deepcopy(scenario)
    sc["plant"]["viscous_friction"] = 0.05
    r = search_designs(validate(sc), 0.01, slower=[1.0])
    e = r.estimated
    assert e is not None and not e.meets and "the scenario's plant: viscous_friction" in e.run["undeclared"]
    assert "tests nothing of the declaration" in e.line() and "it would not with on-line estimation" in r.summary()


# 20-30 s: make test-long
@pytest.mark.long
def test_the_estimating_answer_for_a_light_arm_runs_and_holds_in_mujoco(tmp_path):
    """The 3-DOF finger of example-robot-data with links ±10% and a 0-0.5 kg payload (issue 26's declaration):
    no fixed box covers the hold and delay at 1 kHz, and on-line estimation meets 0.01 rad (measured: within it
    from 0.591 s on the worst of the three plants, final certificate 0.0084 rad). Its written file, run again on
    our plant, is within 0.01 rad at every tick from then on; run on the file's MuJoCo model (another engine, a
    truth the search never saw) no certified tick violates its bound."""
    import sys
    from pathlib import Path

    from robosmc.experiments.run import simulate_scenario
    from robosmc.simulation.certified import certified_ticks

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_precision_search import scenario as arm_scenario

    r = search_designs(arm_scenario("finger_edu"), 0.01, rates=[1000.0], slower=[1.0], workers=2)
    e = r.estimated
    assert r.impossible and e is not None and e.meets and e.run["undeclared"] == [], r.summary()
    assert 0 < e.run["first_certified_at"] <= e.run["within_from"] < 1.5 and max(e.certificate) <= 0.01
    written = load_scenario(r.write(tmp_path)[0])
    assert written["controllers"][0]["estimation"]["acceleration_max"] == AMPLE_ACCELERATION
    (res,), _ = _results(simulate_scenario(written))
    ok, bound = certified_ticks(res), res.signals["precision_bound"]
    late = res.t >= e.run["within_from"] - 1e-9
    assert ok[late].all() and np.all(bound[late] <= 0.01) and np.all(np.abs(res.e[ok]) <= bound[ok])
    mujoco = validate({**written, "plant": {**written["plant"], "engine": "mujoco", "mujoco_integrator": "RK4",
                                            "mujoco_timestep": 2.5e-4}})  # the file's 2 ms is not a 1-ms divisor
    (res,), entries = _results(simulate_scenario(mujoco))
    ok = certified_ticks(res)
    assert ok.mean() > 0.5 and np.all(np.abs(res.e[ok]) <= res.signals["precision_bound"][ok])
    assert not next(iter(entries.values()))["diverged"]


def _results(done):
    results, entries, refused = done
    assert not refused
    return list(results.values()), entries


# 15-25 s: make test-long; the search's other answers are checked by running them in the tests above
@pytest.mark.long
def test_each_declared_part_alone_is_scaled_as_far_as_it_may_and_the_printed_value_certifies(tmp_path):
    """The two-link arm of example-robot-data with links ±10% and a 0-10 kg payload: ρ(P) reaches 1 (1.01), so
    no rate helps; per direction, the links alone cannot certify 0.01 rad however small, the payload alone can, up
    to a mass the search prints in kg, and that mass typed back in as printed certifies while 5% more does not.
    (With 0-0.5 kg it certifies at 4 kHz since the one-sided β_min; before, condition (45) refused it.) The file
    has no friction: the friction margin is no declared part."""
    import re

    sc = validate({"duration": 2.0, "robot": {"example": "asr_twodof"},
                   "trajectory": {"kind": "quintic", "start": [0.3, 0.6], "end": [0.6, 0.9], "duration": 1.5},
                   "plant": {"payload": 0.25},
                   "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"kind": "links", "inertia": 0.1, "payload": 10.0}}]})
    r = search_designs(sc, 0.01, slower=[1.0], workers=2)
    assert r.impossible and "spectral radius of P" in r.options[0].refused and r.faster is None  # no rate helps
    assert set(r.parts) == {"links", "payload"} and r.parts["links"] is None
    p = r.parts["payload"]
    assert p.meets and p.choice.part == "payload" and SMALLEST < p.declaration < 1
    mass = float(re.search(r"payload alone \(the rest as declared\): up to [0-9.]+x, i\.e\. payload ([0-9.]+) kg",
                           r.summary()).group(1))
    assert 0.99 * 10.0 * p.declaration <= mass <= 10.0 * p.declaration

    def with_payload(m):
        c = {**sc["controllers"][0], "uncertainty": {**sc["controllers"][0]["uncertainty"], "payload": m}}
        return validate({**sc, "controllers": [c]})

    r.write(tmp_path)
    parts = json.loads((tmp_path / "search.json").read_text())["parts"]
    assert parts["links"] is None and parts["payload"]["values"] == f"payload {mass:g} kg"
    assert evaluate_option((with_payload(mass), 0, np.full(2, 0.01), r.options[0].choice)).meets
    assert not evaluate_option((with_payload(1.05 * mass), 0, np.full(2, 0.01), r.options[0].choice)).meets


# 7 s: make test-long
@pytest.mark.long
def test_where_only_the_stiff_solver_resolves_a_plant_the_estimating_runs_take_it():
    """The Z1's file friction (F_c / v_s = 100 N·m·s/rad on a 0.8 g·m² wrist) is beyond RK4 at up to 20 steps a
    tick near rest (tests/test_undeclared.py); the plants an estimating option is judged on are then integrated by
    the stiff solver ``resolving_integration`` falls back on (LSODA), not left at RK4, where their runs named
    ``integration`` and ``discretisation`` undeclared and tested nothing (measured on the Z1's search at 4 kHz:
    every plant, before). The scenario carries it (``simulation.ivp_method`` etc.) and its run integrates with it:
    the run's entry names nothing undeclared, and its result is the one ``simulate`` gives with those keywords."""
    from robosmc.experiments.precision_search import _resolved
    from robosmc.experiments.run import simulate_scenario
    from robosmc.models.third_party import HOME

    home = HOME["z1"]
    sc = validate({"duration": 0.05, "robot": {"example": "z1"},
                   "trajectory": {"kind": "quintic", "start": home, "end": [q + 0.01 for q in home],
                                  "duration": 0.05},
                   "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"kind": "links", "inertia": 0.05}}]})
    assert sc["simulation"]["integrator"] == "rk4"
    resolved, built = _resolved(sc, 0, {"the scenario's plant": sc["plant"]})
    sim = resolved["simulation"]
    assert (sim["integrator"], sim["ivp_method"], sim["ivp_rtol"], sim["ivp_atol"]) == ("solve_ivp", "LSODA",
                                                                                      1e-6, 1e-9)
    results, entries, _ = simulate_scenario(resolved, built=built["the scenario's plant"])
    (label, entry), = entries.items()
    assert entry["undeclared"] == []
    meta = results[label].meta
    assert (meta["integrator"], meta["ivp_method"], meta["ivp_rtol"], meta["ivp_atol"]) == ("solve_ivp", "LSODA",
                                                                                          1e-6, 1e-9)
