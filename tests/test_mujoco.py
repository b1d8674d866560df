"""MuJoCo as an independent plant: the same physics as ours to rounding, and clear refusals."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.errors import InvalidParameter, ModelError
from robosmc.models import Perturbation, bundled_path, from_mjcf
from robosmc.simulation import Plant, simulate, undeclared
from robosmc.trajectories import Quintic, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

from .helpers import OpenLoop, assert_claims, assert_reports_render

mujoco = pytest.importorskip("mujoco")  # an optional extra; CI installs it with the test extra
from robosmc.simulation.mujoco_plant import MujocoPlant  # noqa: E402

NAMES = ["planar2", "lkc3", "puma560_dd"]


def path(name):
    return bundled_path("lkc3").with_name(f"mujoco_{name}.xml")


@pytest.mark.parametrize("name", NAMES)
def test_mass_matrix_and_bias_agree_with_pinocchio(name):
    mp, arm = MujocoPlant(path(name)), from_mjcf(path(name))
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd = rng.uniform(-1, 1, arm.n), rng.uniform(-2, 2, arm.n)
        mp.data.qpos[:], mp.data.qvel[:] = q, qd
        mujoco.mj_forward(mp.model, mp.data)
        M = np.zeros((arm.n, arm.n))
        mujoco.mj_fullM(mp.model, mp.data, M)
        # two engines, two algorithms (CRBA/RNEA in Pinocchio, MuJoCo's own): rounding only
        np.testing.assert_allclose(M, arm.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(mp.data.qfrc_bias, arm.bias(q, qd), atol=1e-11)


@pytest.mark.parametrize("name", NAMES)
def test_same_torques_same_trajectory_to_1e_9_over_2_s(name):
    arm = from_mjcf(path(name))
    n = arm.n
    traj = lkc_trajectory() if name == "lkc3" else Quintic(tuple(np.linspace(-0.3, 0.3, n)),
                                                           tuple(np.linspace(0.4, -0.2, n)), 2.0)
    recorded = simulate(Plant(arm), ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3), traj, duration=2.0).tau

    def replay(t):
        return recorded[int(round(t * 1000))]

    ours = simulate(Plant(arm), OpenLoop(n, 1e-3, replay), traj, duration=2.0)
    theirs = simulate(MujocoPlant(path(name), timestep=1e-3), OpenLoop(n, 1e-3, replay), traj, duration=2.0)
    # both RK4 at the same step on the same torques; the open-loop replay amplifies rounding
    # (measured: 6e-14 planar2, 4.5e-10 lkc3, 2.0e-10 puma560_dd)
    assert np.abs(ours.q - theirs.q).max() < 1e-9


def test_payload_added_through_mjspec_matches_the_perturbed_model():
    p = path("lkc3")
    arm = from_mjcf(p)
    mp = MujocoPlant(p, payload=0.5)
    q = np.array([0.2, 0.3, -0.4])
    mp.data.qpos[:] = q
    mujoco.mj_forward(mp.model, mp.data)
    M = np.zeros((3, 3))
    mujoco.mj_fullM(mp.model, mp.data, M)
    loaded = Perturbation.uniform(3, payload=0.5).apply(arm)
    # the payload is a point mass in both engines: rounding only (the 1e-9 kg·m² inertias MuJoCo's payload body
    # had once were a difference of 1e-9 here, an undeclared torque on a light arm)
    np.testing.assert_allclose(M, loaded.mass_matrix(q), rtol=0, atol=1e-12)


def test_refusals(tmp_path):
    free = tmp_path / "free.xml"
    free.write_text('<mujoco><worldbody><body name="b"><freejoint/><inertial pos="0 0 0" mass="1" '
                    'diaginertia="1 1 1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="free/ball joints or floating bases are not supported"):
        MujocoPlant(free)
    tendon = tmp_path / "tendon.xml"
    tendon.write_text(
        '<mujoco><worldbody><body name="a"><joint name="j1" axis="0 0 1"/><geom size="0.1" mass="1"/>'
        '<body name="b" pos="1 0 0"><joint name="j2" axis="0 0 1"/><geom size="0.1" mass="1"/></body></body>'
        '</worldbody><tendon><fixed name="t"><joint joint="j1" coef="1"/><joint joint="j2" coef="1"/></fixed>'
        "</tendon></mujoco>")
    with pytest.raises(ModelError, match="1 tendons and 0 equality constraints"):
        MujocoPlant(tendon)
    servo = tmp_path / "servo.xml"
    servo.write_text('<mujoco><worldbody><body name="a"><joint name="j1" axis="0 0 1"/><geom size="0.1" mass="1"/>'
                     '</body></worldbody><actuator><position joint="j1" kp="100"/></actuator></mujoco>')
    with pytest.warns(UserWarning, match="1 actuators are disabled"):
        MujocoPlant(servo)
    with pytest.raises(ModelError, match="does not exist"):
        MujocoPlant(tmp_path / "none.xml")
    traj = Quintic((0.0, 0.0), (0.1, 0.1), 0.1)
    with pytest.raises(InvalidParameter, match=r"control period 0.001 s is not a whole multiple of the fastest "
                                               r"period 0.0003 s"):
        simulate(MujocoPlant(path("planar2"), timestep=3e-4), OpenLoop(2, 1e-3), traj, duration=0.1)
    with pytest.raises(InvalidParameter, match="integrator must be one of"):
        MujocoPlant(path("planar2"), integrator="RK45")


def test_third_party_arms_load_identically_in_both_engines(tmp_path):
    """The same URDF copy in both engines; the Talos arm's rotors (an SRDF's, which no URDF holds) given to
    MuJoCo as ``armature=model.armature``: without them MuJoCo's mass matrix lacks 0.1 kg m² a joint, and
    ``undeclared`` says so."""
    from robosmc.models.third_party import HOME, example_robot

    for name, n in (("panda", 7), ("ur5", 6), ("talos_arm", 6)):
        arm, urdf = example_robot(name, tmp_path)
        assert arm.n == n
        mp = MujocoPlant(urdf, armature=arm.armature)
        q, qd = np.linspace(-0.5, 0.5, n), np.linspace(1, -1, n)
        mp.data.qpos[:], mp.data.qvel[:] = q, qd
        mujoco.mj_forward(mp.model, mp.data)
        M = np.zeros((n, n))
        mujoco.mj_fullM(mp.model, mp.data, M)
        # the Talos arm's force-torque sensor links have no inertia, which MuJoCo refuses: raised to 1e-12 kg m²
        # (plant.bounded_inertia), 2.0e-12 kg m² in its mass matrix (measured)
        assert mp.bounded_inertia == (1e-12 if name == "talos_arm" else 0.0), name
        np.testing.assert_allclose(M, arm.mass_matrix(q), atol=1e-11 if mp.bounded_inertia else 1e-12)
        np.testing.assert_allclose(mp.data.qfrc_bias, arm.bias(q, qd), atol=1e-11)
    bare = MujocoPlant(urdf)  # the Talos arm's URDF alone: no rotors
    mujoco.mj_forward(bare.model, bare.data)
    Mb = np.zeros((n, n))
    mujoco.mj_fullM(bare.model, bare.data, Mb)
    np.testing.assert_allclose(arm.mass_matrix(np.zeros(n)) - Mb, 0.1 * np.eye(n), atol=1e-11)
    q0 = np.array(HOME["talos_arm"])
    ctrl = SuctionController(ModelUncertainty.links(arm, 0.1, payload=0.5),
                             Quintic(tuple(q0), tuple(q0 + 0.1), 0.1), bandwidth=20.0, period=1e-3, horizon=0.2)
    missing = [u for u in undeclared(bare, ctrl) if u.kind == "armature"]
    # each joint's rotor inertia the plant lacks (0.1 kg m² from what the controller was told), against a declared
    # half-width of 0
    assert [(u.joint, round(u.plant, 12), u.declared) for u in missing] == [(j, 0.1, 0.0) for j in range(1, n + 1)]
    assert not [u for u in undeclared(mp, ctrl) if u.kind == "armature"]


def test_mujoco_validation_reproduction(tmp_path):
    import json

    from robosmc.experiments import mujoco_validation

    mujoco_validation.run(tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert_claims(s, {"our_rk4_plant_matches_mujoco_rk4_to_1e-9": True, "suction_zero_certificate_violations": True,
                      "suction_beats_computed_torque": True})
    assert_reports_render(tmp_path)
    assert max(s["cross_check_max_abs_q_difference"].values()) < 1e-9
    assert {r["name"] for r in s["runs"]} == {"panda | suction", "panda | computed torque", "ur5 | suction",
                                              "ur5 | computed torque"}
    for r in s["runs"]:
        assert {"max_error", "predicted_bound", "bound_violations", "chattering", "diverged"} <= set(r)


def test_the_controller_may_be_told_less_than_the_file():
    geared = bundled_path("puma560")  # armature from the published rotor inertias
    told = from_mjcf(geared, armature=False)
    full = from_mjcf(geared)
    q = np.zeros(6)
    np.testing.assert_allclose(full.mass_matrix(q) - told.mass_matrix(q), np.diag(full.armature), atol=1e-12)
    assert np.all(told.armature == 0) and np.all(full.armature > 0)


@pytest.mark.parametrize("name", NAMES)
def test_a_perturbed_mujoco_truth_equals_the_same_perturbation_in_pinocchio(name):
    """MujocoPlant(perturbation=...) scales the file's bodies as Perturbation.apply scales the Pinocchio links."""
    arm = from_mjcf(path(name))
    rng = np.random.default_rng(7)
    pert = Perturbation.random(arm.n, rng, mass=0.2, com=0.1, inertia=0.2)
    mp, true = MujocoPlant(path(name), perturbation=pert), pert.apply(arm)
    for _ in range(10):
        q, qd = rng.uniform(-1, 1, arm.n), rng.uniform(-2, 2, arm.n)
        mp.data.qpos[:], mp.data.qvel[:] = q, qd
        mujoco.mj_forward(mp.model, mp.data)
        M = np.zeros((arm.n, arm.n))
        mujoco.mj_fullM(mp.model, mp.data, M)
        np.testing.assert_allclose(M, true.mass_matrix(q), atol=1e-12)  # two engines: rounding only
        np.testing.assert_allclose(mp.data.qfrc_bias, true.bias(q, qd), atol=1e-11)
        assert np.abs(M - arm.mass_matrix(q)).max() > 1e-4  # and the perturbation did change the robot
    with pytest.raises(InvalidParameter, match="length factors, rotor-inertia factors and a payload"):
        MujocoPlant(path(name), perturbation=Perturbation.uniform(arm.n, length=1.1))
    rotors = Perturbation(*(tuple(np.ones(arm.n)),) * 4, 0.0, (0.0, 0.0, 0.0), tuple(np.full(arm.n, 1.1)))
    with pytest.raises(InvalidParameter, match="rotor-inertia factors"):  # refused, never silently dropped
        MujocoPlant(path(name), perturbation=rotors)


def test_a_scenario_draws_a_mujoco_truth_and_design_reports_it(tmp_path):
    from robosmc.experiments.run import design_scenario, simulate_scenario
    from robosmc.experiments.scenario import ScenarioError, validate

    sc = validate({"name": "mujoco random", "duration": 0.2, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
                   "plant": {"engine": "mujoco", "mujoco_timestep": 1e-3, "random": {"links": 0.2, "seed": 3},
                             "payload": 0.02},
                   "controllers": [{"kind": "suction", "name": "s", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"inertia": 0.1, "payload": 0.05}}]})
    results, entries, _ = simulate_scenario(sc)
    params = entries["s"]["params"]["perturbation"]
    assert max(abs(f - 1) for f in params["mass"]) > 0.01 and params["payload"] == pytest.approx(0.02)
    assert "inertial_parameters" not in [u["kind"] for u in entries["s"]["undeclared"]]  # the Pinocchio check only
    assert "undeclared" in design_scenario(sc) and results["s"].success
    with pytest.raises(ScenarioError, match=r"plant\.mujoco_timestep"):  # the export's 2 ms step, named
        simulate_scenario(validate({**sc, "plant": {**sc["plant"], "mujoco_timestep": None}}))


DUMMY_TIP = """<mujoco model="dummy tip">
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.02" mass="0.5"/>
      </body>
    </body>
    <body name="camera_mount" pos="1 1 1"/>
  </worldbody>
</mujoco>
"""


def test_the_default_tip_is_the_last_moving_body_in_both_engines(tmp_path):
    """A file whose last body is a dummy on the base: the payload goes on the last link in both engines."""
    f = tmp_path / "arm.xml"
    f.write_text(DUMMY_TIP)
    arm = from_mjcf(f)
    assert arm.tip_frame == "link2"
    mp = MujocoPlant(f, payload=0.3, payload_offset=(0.1, 0.0, 0.0))
    assert mp.model.body(int(mp.model.body("robosmc_payload").parentid[0])).name == "link2"
    true = Perturbation.uniform(2, payload=0.3, payload_offset=(0.1, 0.0, 0.0)).apply(arm)
    q = np.array([0.3, -0.7])
    mp.data.qpos[:] = q
    mujoco.mj_forward(mp.model, mp.data)
    M = np.zeros((2, 2))
    mujoco.mj_fullM(mp.model, mp.data, M)
    np.testing.assert_allclose(M, true.mass_matrix(q), rtol=0, atol=1e-12)  # a point mass in both: rounding


def test_a_perturbation_needs_the_files_own_inertias(tmp_path):
    """A body whose inertia MuJoCo would compute from its geoms is refused; a massless frame is left alone."""
    def arm(link: str):
        f = tmp_path / f"{len(link)}.xml"
        f.write_text(f"""<mujoco><worldbody><body name="a"><joint name="j" type="hinge" axis="0 0 1"/>
            {link}<body name="frame" pos="0.1 0 0"/></body></worldbody></mujoco>""")
        return f

    explicit = arm('<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>')
    plant = MujocoPlant(explicit, perturbation=Perturbation.uniform(1, mass=2.0, inertia=2.0))
    assert plant.model.body_mass[1] == pytest.approx(2.0) and plant.model.body_mass[2] == 0.0
    with pytest.raises(InvalidParameter, match="body 'a' has no <inertial>"):
        MujocoPlant(arm('<geom type="sphere" size="0.05" pos="0.1 0 0"/>'),
                    perturbation=Perturbation.uniform(1, mass=2.0))


def test_a_link_of_welded_bodies_refuses_a_centre_of_mass_factor_and_says_what_works():
    """Issue 28, item 8: the Panda's joint 7 carries six bodies welded together (link 7, the flange, the hand,
    its fingers); a centre-of-mass factor there is refused naming them and the ways out, and each way out named
    works: com left at 1 (mass and inertia factors applied: the MuJoCo gravity torque of joint 6 changes), or the
    Pinocchio plant, which scales the link as one."""
    from robosmc.errors import InvalidParameter
    from robosmc.models.third_party import example_robot

    arm, path = example_robot("panda")
    ones = (1.0,) * 7
    com = list(ones)
    com[6] = 1.1
    with pytest.raises(InvalidParameter, match=r"^perturbation\.com\[6\]: joint 7 carries 6 welded bodies "
                                               r"\('panda_link7', .*leave com\[6\] at 1 .*Pinocchio plant"):
        MujocoPlant(path, perturbation=Perturbation(ones, tuple(com), ones, ones))
    heavy = Perturbation(ones[:6] + (1.1,), ones, ones[:6] + (1.1,), ones)
    q, z = np.array([0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8]), np.zeros(7)
    g0 = MujocoPlant(path).rigid_body_torque(q, z, z)
    g1 = MujocoPlant(path, perturbation=heavy).rigid_body_torque(q, z, z)
    assert abs(g1[5] - g0[5]) > 1e-3 * abs(g0[5])
    moved = Perturbation(ones, tuple(com), ones, ones).apply(arm)
    assert not np.allclose(moved.gravity(q), arm.gravity(q))


ROD = """<robot name="rod">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="0.4"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="2e-3"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 -0.09"/><mass value="0.03"/>
    <inertia ixx="1.2e-4" ixy="0" ixz="0" iyy="1.2e-4" iyz="0" izz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="5" lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit effort="5" velocity="5" lower="-3" upper="3"/></joint>
</robot>
"""


def test_a_file_with_a_zero_principal_inertia_runs_in_mujoco_said_and_as_pinocchio_reads_it(tmp_path):
    """finger_edu's lower link is a thin rod, ``izz = 0``: Pinocchio takes it and MuJoCo refuses it ("inertia must
    have positive eigenvalues"). The plant raises that inertia to ``BOUND_INERTIA``, says so, and its dynamics
    stay those of the file: the mass matrix equals Pinocchio's to 1e-11 (the bound is 1e-12 kg·m²), and the
    payload (a point mass in both engines) too."""
    from robosmc.models import from_urdf
    from robosmc.simulation.mujoco_plant import BOUND_INERTIA

    f = tmp_path / "rod.urdf"
    f.write_text(ROD)
    arm = from_urdf(f)
    for payload in (0.0, 0.05):
        mp = MujocoPlant(f, payload=payload)
        assert mp.bounded_inertia == BOUND_INERTIA and mp.describe()["bounded_inertia"] == BOUND_INERTIA
        q = np.array([0.4, -0.9])
        mp.data.qpos[:] = q
        mujoco.mj_forward(mp.model, mp.data)
        M = np.zeros((2, 2))
        mujoco.mj_fullM(mp.model, mp.data, M)
        true = Perturbation.uniform(2, payload=payload).apply(arm) if payload else arm
        np.testing.assert_allclose(M, true.mass_matrix(q), rtol=0, atol=1e-11)
    assert MujocoPlant(path("lkc3")).bounded_inertia == 0.0  # a file MuJoCo takes as it is: nothing changed
