"""The robot file's torque limits reach the plant and the controller; a command beyond them voids the certificate."""

import copy

import numpy as np
import pytest

from robosmc.controllers import SuctionController
from robosmc.experiments.build import build
from robosmc.experiments.run import design_scenario
from robosmc.experiments.scenario import ScenarioError, validate
from robosmc.models import file_torque_limits, load
from robosmc.simulation import Plant, metrics, simulate
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

SCENARIO = {
    "duration": 0.2, "robot": {"model": "lkc3"},
    "trajectory": {"kind": "quintic", "start": [0.0, 0.5, 0.0], "end": [0.3, 0.2, 0.2], "duration": 0.2},
    "controllers": [{"kind": "suction", "bandwidth": 20.0, "period": 0.001, "uncertainty": {"inertia": 0.05}}],
}


def scenario(**plant):
    sc = copy.deepcopy(SCENARIO)
    sc["plant"] = plant
    return validate(sc)


def test_the_files_limits_reach_the_plant_unless_switched_off_or_given():
    arm = load("lkc3")
    np.testing.assert_array_equal(file_torque_limits(arm), [100.0, 100.0, 100.0])  # the bundled MJCF's ranges
    np.testing.assert_array_equal(Plant.from_file(arm).torque_limits, [100.0, 100.0, 100.0])
    np.testing.assert_array_equal(build(scenario()).plant.torque_limits, [100.0, 100.0, 100.0])
    assert build(scenario(file_limits=False)).plant.torque_limits is None
    # limits below the motion's own torque (joint 2 needs 7.03 N·m at 0.146 s) are refused before any run
    with pytest.raises(ScenarioError, match=r"^trajectory: no controller can follow .* joint 1 needs -5.02 N·m"):
        build(scenario(torque_limits=[5.0, 6.0, 7.0]))
    np.testing.assert_array_equal(build(scenario(torque_limits=[8.0, 9.0, 10.0])).plant.torque_limits, [8, 9, 10])
    with pytest.raises(ScenarioError, match=r"plant\.torque_limits: not supported with engine = 'mujoco'"):
        build(scenario(engine="mujoco", torque_limits=[5.0, 6.0, 7.0]))


def test_the_files_friction_reaches_the_scenario_plant_and_adds_to_the_given_one():
    sc = copy.deepcopy(SCENARIO)
    sc["robot"] = {"model": "puma560"}
    sc["trajectory"] = {"kind": "quintic", "start": [0.0] * 6, "end": [0.1] * 6, "duration": 0.2}
    sc["controllers"][0]["bandwidth"] = 5.0
    sc["plant"] = {"viscous_friction": 1.0}
    puma = load("puma560")
    plant = build(validate(sc)).plant
    np.testing.assert_allclose(plant.viscous_friction, puma.viscous_friction + 1.0)
    np.testing.assert_allclose(plant.coulomb_friction, puma.coulomb_friction)
    sc["plant"]["file_friction"] = False
    np.testing.assert_allclose(build(validate(sc)).plant.viscous_friction, 1.0)


def test_a_command_beyond_the_limits_voids_the_certificate_from_that_tick():
    arm, traj = load("lkc3"), lkc_trajectory()
    unc = ModelUncertainty.links(arm, 0.05)
    assert SuctionController(unc, traj, bandwidth=20.0, period=1e-3).torque_limits.tolist() == [100.0] * 3
    free = simulate(Plant(arm), SuctionController(unc, traj, bandwidth=20.0, period=1e-3, torque_limits=None),
                    traj, duration=1.0)
    assert free.signals["certificate_void"].max() == 0.0 and metrics(free).certificate_void_from is None
    a = np.abs(free.tau[:, 1])
    limits = [50.0, 0.5 * (a.min() + a.max()), 50.0]  # joint 2's command crosses it during the motion
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, torque_limits=limits)
    res = simulate(Plant(arm), ctrl, traj, duration=1.0)
    np.testing.assert_allclose(res.tau, free.tau, rtol=0, atol=0)  # the controller does not clip its command
    over = np.any(np.abs(res.tau) > limits, axis=1)
    assert over.any() and not over.all()
    void = res.signals["certificate_void"][:, 0] > 0
    np.testing.assert_array_equal(void, over)  # nothing else voids it on this nominal plant
    assert metrics(res).certificate_void_from == pytest.approx(res.t[np.argmax(over)])


def test_design_states_the_limits_against_the_feedforward():
    text = design_scenario(scenario())
    assert "torque limits [100.0, 100.0, 100.0] N m; the nominal feedforward peaks at" in text
    assert "exceed them" not in text
