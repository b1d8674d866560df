"""The tool's tube along a run (simulation.tool_tube) and in a scenario's summary (issue 30, item 2).

The measured tool error comes from the plant's own kinematics (its perturbed model), or, in MuJoCo, from
MuJoCo's bodies: never from the bound's computation.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from robosmc.design.tool_tip import ToolFrame, tool_bound
from robosmc.experiments.run import simulate_scenario
from robosmc.experiments.scenario import validate
from robosmc.experiments.schema import ScenarioError
from robosmc.models import load
from robosmc.simulation import SimulationResult
from robosmc.simulation.tool_tube import tool_tube

LKC = {"name": "lkc3 tool", "duration": 2.0, "settle_time": 0.3, "robot": {"model": "lkc3"},
       "tool": {"frame": "tool"}, "trajectory": {"kind": "lkc"}, "plant": {"payload": 0.05},
       "controllers": [{"kind": "suction", "name": "suction", "bandwidth": 20.0, "period": 1e-3,
                        "uncertainty": {"kind": "links", "inertia": 0.05, "payload": 0.1}},
                       {"kind": "computed-torque", "name": "computed torque", "bandwidth": 20.0, "period": 1e-3}]}


def forged(q, q_d, bound, void=None):
    z = np.zeros_like(q)
    signals = {"precision_bound": bound}
    if void is not None:
        signals["certificate_void"] = void
    return SimulationResult(t=np.arange(len(q)) * 1e-3, q=q, qd=z, q_d=q_d, qd_d=z, tau=z, tau_applied=z,
                            signals=signals)


def test_a_certified_tick_outside_the_tube_is_counted_and_an_uncertified_one_is_not():
    tool = ToolFrame(load("planar2"))
    q_d = np.tile([0.3, 0.5], (6, 1))
    bound = np.full((6, 2), 1e-3)
    q = q_d + 5e-4
    q[2] = q_d[2] + [0.05, 0.0]  # far outside the joint box: its tool error leaves the tube
    void = np.zeros((6, 1))
    tube = tool_tube(forged(q, q_d, bound), tool)
    assert tube.certified.all() and tube.violations == 1
    assert tube.error[2] > tube.radius[2] > tube.error[0]
    void[2] = 1.0  # the controller voids that tick: the tube claims nothing there (nor after, until proven)
    tube = tool_tube(forged(q, q_d, bound, void), tool)
    assert not tube.certified[2] and tube.violations == 0
    d = tube.to_dict()
    assert d["tool_tube_violations"] == 0 and d["tool_certified_share"] < 1


def test_a_plant_whose_lengths_differ_voids_the_tube_and_says_so():
    """Perturbation ``length`` changes the plant's geometry: the model's tube no longer bounds the plant's tool
    point, so from the first tick the tube is void, with the measured kinematic difference named."""
    sc = copy.deepcopy(LKC)
    sc["duration"] = 0.5
    sc["plant"]["perturbation"] = {"length": 1.01}
    sc["controllers"] = sc["controllers"][:1]
    _, entries, _ = simulate_scenario(validate(sc))
    e = entries["suction"]
    assert e["tool_kinematics"] == "plant" and e["tool_kinematic_error_max"] > 1e-3  # 1% of ~0.7 m
    assert e["tool_certified_share"] == 0.0 and e["tool_tube_violations"] == 0
    assert "link lengths or joint offsets are in no declaration" in e["tool_tube_void_cause"]


@pytest.mark.parametrize("payload", [0.0, 0.1])
def test_the_tube_holds_on_plants_at_the_declared_sets_ends(payload):
    sc = copy.deepcopy(LKC)
    sc["plant"] = {"payload": payload, "perturbation": {"mass": 1.05 if payload else 0.95,
                                                        "inertia": 1.05 if payload else 0.95}}
    results, entries, _ = simulate_scenario(validate(sc))
    e, base = entries["suction"], entries["computed torque"]
    assert e["tool_certified_share"] > 0.9 and e["tool_tube_violations"] == 0
    assert e["tool_kinematic_error_max"] == 0.0 and e["tool_tube_void_cause"] is None
    assert 0 < e["tool_error_max"] < e["tool_tube_radius_max"]
    assert base["tool_tube_radius_max"] is None and base["tool_error_max"] > 0  # the baseline: error, no tube
    # the tube at one certified tick is the bound over that tick's joint box, recomputed
    res = results["suction"]
    tube = tool_tube(res, ToolFrame(load("lkc3"), "tool"))
    k = int(np.flatnonzero(tube.certified)[len(res.t) // 2])
    assert tube.radius[k] == tool_bound(ToolFrame(load("lkc3"), "tool"), res.q_d[k],
                                        res.signals["precision_bound"][k]).position


def test_a_tool_frame_the_robot_lacks_is_refused_before_anything_runs():
    sc = copy.deepcopy(LKC)
    sc["tool"]["frame"] = "gripper"
    with pytest.raises(ScenarioError, match=r"tool\.frame: tool frame 'gripper' is not a frame of model"):
        simulate_scenario(validate(sc))


def test_the_tube_holds_in_mujoco_with_the_tool_read_from_mujoco():
    """The Panda in MuJoCo (a heavier payload and links than the model, inside the declared set): the measured
    tool point is MuJoCo's own body placement of ``panda_link7``, not Pinocchio's, and stays in the tube at
    every certified tick (checked here by hand from ``mj_kinematics``, and by the run's summary)."""
    import mujoco

    from robosmc.models.third_party import HOME
    from robosmc.simulation.mujoco_plant import MujocoPlant

    home = HOME["panda"]
    sc = validate({"name": "panda tube", "duration": 2.0, "settle_time": 0.3, "robot": {"example": "panda"},
                   "tool": {"frame": "panda_link7"},
                   "trajectory": {"kind": "quintic", "start": home, "end": [q + 0.3 for q in home],
                                  "duration": 1.5},
                   "plant": {"engine": "mujoco", "payload": 0.4, "mujoco_timestep": 2.5e-4,
                             "perturbation": {"mass": 1.05, "inertia": 1.05}},
                   "controllers": [{"kind": "suction", "name": "suction", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"kind": "links", "inertia": 0.1, "payload": 0.5}}]})
    results, entries, _ = simulate_scenario(sc)
    res, e = results["suction"], entries["suction"]
    assert e["tool_kinematics"] == "plant"  # MuJoCo's own bodies place the tool
    assert e["tool_kinematic_error_max"] < 1e-12 and e["tool_tube_violations"] == 0
    from robosmc.experiments.build import build_robot
    from robosmc.models.third_party import example_robot

    path = example_robot("panda")[1]
    mp = MujocoPlant(path)
    body = mp.model.body("panda_link7").id
    tool = ToolFrame(build_robot(sc["robot"], sc["plant"]), "panda_link7")
    tube = tool_tube(res, tool)
    assert tube.certified.mean() > 0.9
    worst = 0.0
    for k in np.flatnonzero(tube.certified):
        mp.data.qpos[:] = res.q[k]
        mujoco.mj_kinematics(mp.model, mp.data)
        measured = np.linalg.norm(mp.data.xpos[body] - tool.position(res.q_d[k]))
        assert measured <= tube.radius[k]
        worst = max(worst, measured / tube.radius[k])
    assert 0 < worst < 1


def test_the_run_table_shows_the_tool_and_strict_fails_on_a_void_or_left_tube():
    from robosmc.cli import run_table, strict_failures

    base = {"name": "s | suction", "max_error": [1e-4, 2e-4], "predicted_bound": [1e-3, 1e-3],
            "certified_share": 1.0, "tool_frame": "tool", "tool_error_max_after_settle": 4.2e-4,
            "tool_tube_radius_max": 2.5e-3, "tool_tube_violations": 0, "tool_tube_void_cause": None}
    table = run_table({"runs": [base]})
    assert "tool error mm" in table and "0.42" in table and "2.5" in table
    assert strict_failures({"runs": [base]}) == []
    left = dict(base, tool_tube_violations=3)
    assert strict_failures({"runs": [left]}) == ["suction: the tool's tube left at 3 certified ticks"]
    assert "3 certified ticks outside the tool's tube" in run_table({"runs": [left]})
    void = dict(base, tool_tube_void_cause="from t = 0 s the plant's tool point is 0.007 m from ...")
    assert strict_failures({"runs": [void]})[0].startswith("suction: the tool's tube void (from t = 0 s")
    plain = {k: v for k, v in base.items() if not k.startswith("tool")}
    assert "tool error mm" not in run_table({"runs": [plain]})


def test_a_payload_picked_up_mid_run_is_the_plant_from_then_on_and_declared_or_said():
    """``plant.pickup``: the plant carries ``payload`` before ``time`` and ``payload + pickup.payload`` after. Inside
    the declared 0-0.1 kg the tube holds and nothing is undeclared; 0.3 kg picked up is named as undeclared."""
    from robosmc.experiments.build import build
    from robosmc.simulation import PayloadChange

    sc = copy.deepcopy(LKC)
    sc["plant"] = {"payload": 0.02, "pickup": {"time": 1.0, "payload": 0.06}}
    b = build(validate(sc))
    assert isinstance(b.plant, PayloadChange) and b.plant.time == 1.0
    mass = [sum(i.mass for i in p.model.pin_model.inertias) for p in (b.plant.before, b.plant.after)]
    assert mass[1] - mass[0] == pytest.approx(0.06)
    results, entries, _ = simulate_scenario(validate(sc))
    e, res = entries["suction"], results["suction"]
    assert e["undeclared"] == [] and e["tool_tube_violations"] == 0 and e["tool_kinematic_error_max"] == 0.0
    before, after = (res.t > 0.5) & (res.t < 1.0), (res.t > 1.0) & (res.t < 1.5)
    assert np.abs(res.e[after]).max() > 1.5 * np.abs(res.e[before]).max()  # the pick-up shows in the error
    heavy = copy.deepcopy(sc)
    heavy["plant"]["pickup"]["payload"] = 0.3
    heavy["duration"] = 1.2
    _, entries, _ = simulate_scenario(validate(heavy))
    assert entries["suction"]["undeclared"]  # 0.32 kg against a declared 0.1 kg: said
