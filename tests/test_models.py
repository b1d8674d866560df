"""Robot models: closed forms, algorithm identities, published reference values, loaders."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.errors import InvalidParameter, ModelError
from robosmc.models import BUNDLED, RobotModel, bundled_path, from_mjcf, from_urdf, load

from .conftest import load_tool, random_state

make_models = load_tool("make_models")
G = 9.81
seeds = st.integers(min_value=0, max_value=2**32 - 1)


def planar2_closed_form(q, qd):
    """M, C, g of a 2-link arm in a vertical plane (q counter-clockwise from horizontal)."""
    p = make_models.PLANAR2
    m1, l1, m2, l2, r = p["m1"], p["l1"], p["m2"], p["l2"], p["r"]
    lc1, lc2 = l1 / 2, l2 / 2
    I1 = m1 * (3 * r**2 + l1**2) / 12  # solid cylinder about a transverse axis through its centre
    I2 = m2 * (3 * r**2 + l2**2) / 12
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array(
        [
            [I1 + m1 * lc1**2 + I2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2), I2 + m2 * (lc2**2 + l1 * lc2 * c2)],
            [I2 + m2 * (lc2**2 + l1 * lc2 * c2), I2 + m2 * lc2**2],
        ]
    )
    hh = m2 * l1 * lc2 * s2
    C = np.array([[-hh * qd[1], -hh * (qd[0] + qd[1])], [hh * qd[0], 0.0]])
    g = np.array(
        [
            (m1 * lc1 + m2 * l1) * G * np.cos(q[0]) + m2 * lc2 * G * np.cos(q[0] + q[1]),
            m2 * lc2 * G * np.cos(q[0] + q[1]),
        ]
    )
    return M, C, g


@settings(max_examples=50, deadline=None)
@given(seeds)
def test_planar2_matches_closed_form(seed):
    arm = load("planar2")
    q, qd, _ = random_state(arm, np.random.default_rng(seed), speed=3.0)
    M, C, g = planar2_closed_form(q, qd)
    # tolerances: the closed form and Pinocchio differ only by rounding, ~1e-15 relative
    np.testing.assert_allclose(arm.mass_matrix(q), M, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(arm.gravity(q), g, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arm.coriolis_matrix(q, qd), C, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arm.bias(q, qd), C @ qd + g, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["lkc3", "puma560", "puma560_dd", "planar2"])
@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_model_identities(name, seed):
    arm = load(name)
    q, qd, qdd = random_state(arm, np.random.default_rng(seed))
    M = arm.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    tau = arm.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(arm.bias(q, qd), arm.inverse_dynamics(q, qd, np.zeros(arm.n)), atol=1e-12)
    np.testing.assert_allclose(tau, M @ qdd + arm.bias(q, qd), atol=1e-10)
    np.testing.assert_allclose(arm.regressor(q, qd, qdd) @ arm.parameters(), tau, atol=1e-10)
    # Ṁ - 2C skew: Ṁ by a central difference along qd (error O(h²) ~ 1e-10 for h = 1e-5)
    h = 1e-5
    Mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
    S = Mdot - 2 * arm.coriolis_matrix(q, qd)
    np.testing.assert_allclose(S, -S.T, atol=1e-7 * max(1.0, np.abs(Mdot).max()))


def test_puma560_against_published_reference_values():
    ref = json.loads(bundled_path("puma560").with_name("puma560_parameters.json").read_text())
    ref = ref["reference_values_from_the_toolbox"]
    dd, geared = load("puma560_dd"), load("puma560")
    for pose, key in (("qz", "gravity_torque_at_qz"), ("qn", "gravity_torque_at_qn")):
        q = np.array(ref[pose])
        # the toolbox's numbers are printed to ~1e-14; gravity does not see the rotors
        np.testing.assert_allclose(dd.gravity(q), ref[key], atol=1e-12)
        np.testing.assert_allclose(geared.gravity(q), ref[key], atol=1e-12)
    qn = np.array(ref["qn"])
    np.testing.assert_allclose(dd.mass_matrix(qn), ref["link_inertia_matrix_at_qn_without_motor_inertia"], atol=1e-12)
    np.testing.assert_allclose(geared.mass_matrix(qn), ref["inertia_matrix_at_qn_with_reflected_motor_inertia_G2Jm"],
                               atol=1e-12)


def test_puma560_geared_friction_and_armature_from_published_motor_data():
    par = json.loads(bundled_path("puma560").with_name("puma560_parameters.json").read_text())["links"]
    geared = load("puma560")
    Gr = np.array([L["gear_ratio"] for L in par])
    np.testing.assert_allclose(geared.armature, Gr**2 * [L["motor_inertia"] for L in par], rtol=1e-12)
    np.testing.assert_allclose(geared.viscous_friction, Gr**2 * [L["viscous_friction_motor"] for L in par], rtol=1e-12)
    tc = np.array([L["coulomb_friction_motor"] for L in par])
    np.testing.assert_allclose(geared.coulomb_friction, np.abs(Gr) * (tc[:, 0] - tc[:, 1]) / 2, rtol=1e-12)
    assert np.all(load("puma560_dd").armature == 0)


def test_lkc3_is_the_spec_arm():
    arm = load("lkc3")
    assert arm.n == 3
    # q = 0: arm stretched horizontally along +x; tip at 2 l = 0.46 m
    pin.framesForwardKinematics(arm.pin_model, arm.data, np.zeros(3))
    tip = arm.data.oMf[arm.pin_model.getFrameId("tool")].translation
    np.testing.assert_allclose(tip, [0.46, 0, 0], atol=1e-15)
    # waist inertia at full stretch: D + two rods about the vertical axis
    m, l = 0.782, 0.23
    rods = m * l**2 / 3 + (m * l**2 / 12 + m * (1.5 * l) ** 2)
    assert arm.mass_matrix(np.zeros(3))[0, 0] == pytest.approx(0.0243 + rods, rel=1e-12)
    # positive q2 lifts the arm, so gravity opposes it with a positive torque
    g = arm.gravity(np.zeros(3))
    assert g[1] == pytest.approx(9.81 * m * (l / 2 + 1.5 * l), rel=1e-12)
    assert g[2] == pytest.approx(9.81 * m * l / 2, rel=1e-12)


def test_bundled_files_are_what_the_generator_writes():
    data = bundled_path("lkc3").parent
    for name, text in make_models.files().items():
        assert (data / name).read_text() == text, name


def test_limits_and_names():
    arm = load("lkc3")
    assert arm.joint_names == ("joint1", "joint2", "joint3")
    np.testing.assert_array_equal(arm.torque_limits, [100.0, 100.0, 100.0])
    np.testing.assert_allclose(arm.upper_limits, np.pi)
    assert set(BUNDLED) == {"planar2", "lkc3", "puma560", "puma560_dd"}


def test_pickle_round_trip():
    import pickle

    arm = load("puma560")
    other = pickle.loads(pickle.dumps(arm))
    q = np.linspace(-1, 1, 6)
    np.testing.assert_array_equal(other.mass_matrix(q), arm.mass_matrix(q))


def test_mjcf_and_urdf_loaders(tmp_path):
    arm = from_urdf(bundled_path("lkc3"))
    assert arm.name == "lkc3" and arm.n == 3
    mj = tmp_path / "arm.xml"
    mj.write_text(
        '<mujoco><compiler angle="radian"/><worldbody><body name="b"><joint name="j" axis="0 0 1" range="-1 1" '
        'armature="0.2" damping="0.1"/><inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body>'
        "</worldbody></mujoco>"
    )
    one = from_mjcf(mj)
    assert one.n == 1
    assert one.mass_matrix([0.0])[0, 0] == pytest.approx(0.01 + 1 * 0.1**2 + 0.2)
    np.testing.assert_allclose(one.viscous_friction, [0.1])


def test_bad_model_input(tmp_path):
    with pytest.raises(ModelError, match="unknown model name 'ur5'"):
        load("ur5")
    with pytest.raises(ModelError, match="does not exist"):
        from_urdf(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(ModelError, match="cannot parse URDF"):
        from_urdf(bad)
    free = tmp_path / "free.xml"
    free.write_text('<mujoco><worldbody><body name="b"><freejoint/><inertial pos="0 0 0" mass="1" '
                    'diaginertia="1 1 1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="floating bases"):
        from_mjcf(free)
    arm = load("lkc3")
    with pytest.raises(InvalidParameter, match=r"q has shape \(2,\), expected \(3,\)"):
        arm.mass_matrix([0.0, 0.0])
    with pytest.raises(InvalidParameter, match="qd must be finite"):
        arm.bias(np.zeros(3), [0.0, np.nan, 0.0])
    with pytest.raises(InvalidParameter, match="tip_frame 'hand'"):
        RobotModel(arm.pin_model, tip_frame="hand")


@pytest.mark.parametrize("joint, message", [
    ('<limit effort="5" velocity="2" lower="1.0" upper="-1.0"/>',
     r"joint 'j': its position range has lower \[1.0\] above upper \[-1.0\] \(swapped in the file\?"),
    ('<limit effort="5" velocity="2" lower="-1" upper="1"/><dynamics damping="-3"/>',
     r"joint 'j': damping \[-3.0\] N·m·s/rad, expected finite values >= 0"),
    ('<limit effort="5" velocity="2" lower="-1" upper="1"/><dynamics damping="0.1" friction="-0.2"/>',
     r"cannot parse URDF file .*min_dry_friction are greater than max_dry_friction")])  # Pinocchio's own
def test_a_file_whose_joints_cannot_be_a_robots_is_refused_naming_the_joint(tmp_path, joint, message):
    """Found by mutating UR5's file: these loaded silently (every position outside a swapped range; a negative
    damping, which puts energy in, compensated by the controller as friction)."""
    link = ('<inertial><mass value="1"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" '
            'ixz="0" iyz="0"/></inertial>')
    urdf = tmp_path / "one.urdf"
    urdf.write_text(f'<robot name="one"><link name="base"/><link name="b">{link}</link><joint name="j" '
                    f'type="revolute"><parent link="base"/><child link="b"/><axis xyz="0 0 1"/>{joint}</joint>'
                    f'</robot>')
    with pytest.raises(ModelError, match=message):
        from_urdf(urdf)
    fixed = joint.replace('lower="1.0" upper="-1.0"', 'lower="-1.0" upper="1.0"').replace("-3", "3").replace(
        "-0.2", "0.2")
    urdf.write_text(urdf.read_text().replace(joint, fixed))  # the advice followed: it loads
    assert from_urdf(urdf).n == 1


def test_numbers_too_large_for_floating_point_are_refused_not_a_linear_algebra_crash(tmp_path):
    """Found by mutating UR5's and lkc3's files: an inertia of 1e308, or a body placed at infinity, raised
    numpy's LinAlgError (eigenvalues of an overflowed matrix) instead of naming what is wrong."""
    urdf = tmp_path / "big.urdf"
    urdf.write_text('<robot name="big"><link name="base"/><link name="b"><inertial><mass value="1"/><origin '
                    'xyz="0.1 0 0"/><inertia ixx="0.01" iyy="1e308" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
                    '</link><joint name="j" type="revolute"><parent link="base"/><child link="b"/><axis xyz="0 0 1"/>'
                    '<limit effort="5" velocity="2" lower="-1" upper="1"/></joint></robot>')
    with pytest.raises(ModelError, match=r"body 'b' \(joint 'j'\): principal moments .*e\+308\] break the "
                                         r"triangle inequality"):
        from_urdf(urdf)
    mj = tmp_path / "far.xml"
    body = '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'
    mj.write_text(f'<mujoco><worldbody><body name="a"><joint name="j" axis="0 0 1" range="-1 1"/>{body}<body '
                  f'name="b" pos="inf 0 0"><joint name="k" axis="0 0 1" range="-1 1"/>{body}</body></body>'
                  f'</worldbody></mujoco>')
    with pytest.raises(ModelError, match=r"joint 'k': its placement in its parent body, .* m, is not a robot's"):
        from_mjcf(mj)  # Pinocchio's reader gave it [0, 6e-323, 2e243] m
    pytest.importorskip("mujoco")
    mj.write_text(mj.read_text().replace('pos="inf 0 0"', 'pos="1 2"'))  # a number missing: MuJoCo's parser says so
    with pytest.raises(ModelError, match=r"MuJoCo's parser says: XML Error: attribute 'pos' does not have enough"):
        from_mjcf(mj)


def test_a_moving_link_whose_inertial_the_parser_cannot_read_is_refused_not_loaded_massless(tmp_path):
    """urdfdom prints "Could not parse inertial element for Link [link1]" and goes on without it: the arm loaded
    with that link massless (a warning only), link2 keeping the mass matrix regular."""
    text = bundled_path("planar2").read_text()
    first = text.index('<mass value="') + len('<mass value="')  # link1's: link2 still gives joint 1 a mass
    bad = tmp_path / "planar2.urdf"
    bad.write_text(text[:first] + "abc" + text[text.index('"', first):])
    with pytest.raises(ModelError, match=r"the <inertial> of moving link link1 could not be read, so it would load "
                                         r"massless \(the parser said: Error: Inertial: mass \[abc\] is not a float"):
        from_urdf(bad)


def test_an_mjcf_with_a_negative_armature_is_refused(tmp_path):
    mj = tmp_path / "arm.xml"
    mj.write_text('<mujoco><worldbody><body name="b"><joint name="j" axis="0 0 1" range="-1 1" armature="-0.2"/>'
                  '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match=r"joint 'j': armature \[-0.2\] kg·m², expected finite values >= 0"):
        from_mjcf(mj)


def test_a_urdf_with_continuous_joints_is_refused_with_advice_that_loads_it():
    """Issue 28, item 8: the raw Kinova URDF of example-robot-data (three continuous joints: nq = 9, nv = 6) was
    refused with no way out. The refusal now names the joints and ``continuous="revolute"``; following it loads
    the arm, with the dynamics of the package's dynamics-only copy (mass matrix and gravity at a pose), and the
    scenario key does the same."""
    from importlib import metadata

    from robosmc.errors import ModelError
    from robosmc.experiments.build import build_robot
    from robosmc.experiments.scenario import validate
    from robosmc.models import from_urdf
    from robosmc.models.third_party import example_robot

    raw = metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots/kinova_description/robots/kinova.urdf")
    with pytest.raises(ModelError, match=r"nq=9 != nv=6.*\['j2s6s200_joint_1', 'j2s6s200_joint_4', "
                                         r"'j2s6s200_joint_6'\].*continuous=\"revolute\".*robot\.continuous"):
        from_urdf(raw)
    arm = from_urdf(raw, continuous="revolute")
    ref = example_robot("kinova")[0]
    q = np.array([0.0, 2.9, 1.3, 4.2, 1.4, 0.0])
    np.testing.assert_allclose(arm.mass_matrix(q), ref.mass_matrix(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arm.gravity(q), ref.gravity(q), rtol=1e-12, atol=1e-12)
    sc = validate({"duration": 0.1, "robot": {"urdf": str(raw), "continuous": "revolute"},
                   "trajectory": {"kind": "quintic", "start": list(q), "end": list(q), "duration": 0.1},
                   "controllers": [{"kind": "pd", "bandwidth": 10.0, "period": 0.001}]})
    assert build_robot(sc["robot"]).n == 6


def _srdf_armature(srdf, joints) -> np.ndarray:
    """Each joint's rotor inertia times its gear ratio squared, read from the SRDF's ``<rotor_params>`` as text
    (not through Pinocchio's loadRotorParameters, which the loader uses)."""
    import xml.etree.ElementTree as ET

    rotor = {j.get("name"): float(j.get("mass")) * float(j.get("gear_ratio")) ** 2
             for j in ET.parse(srdf).getroot().iter("joint") if j.get("gear_ratio") is not None}
    return np.array([rotor.get(name, 0.0) for name in joints])


def test_a_urdf_given_an_srdf_of_rotors_gets_their_armature_and_a_bad_srdf_is_refused(tmp_path):
    """``from_urdf(..., rotors=SRDF)``: each listed joint's armature is its rotor inertia times its gear ratio
    squared (here a 2-link arm, 2e-4 x 50² = 0.5 and 1e-4 x 10² = 0.01 kg m²), entering the mass matrix's
    diagonal; a missing file, or one naming none of the model's joints, is refused with what to give; one that
    names some of them says which are loaded without a rotor."""
    path = bundled_path("planar2")
    names = list(load("planar2").pin_model.names)[1:]
    srdf = tmp_path / "rotors.srdf"
    srdf.write_text(f'<robot name="r"><rotor_params><joint name="{names[0]}" mass="2e-4" gear_ratio="50"/>'
                    f'<joint name="{names[1]}" mass="1e-4" gear_ratio="10"/></rotor_params></robot>')
    plain, geared = from_urdf(path), from_urdf(path, rotors=srdf)
    np.testing.assert_allclose(geared.armature, [0.5, 0.01], rtol=1e-15)
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(geared.mass_matrix(q) - plain.mass_matrix(q), np.diag([0.5, 0.01]), atol=1e-15)
    with pytest.raises(ModelError, match="SRDF file .*missing.srdf.* does not exist"):
        from_urdf(path, rotors=tmp_path / "missing.srdf")
    other = tmp_path / "other.srdf"
    other.write_text('<robot name="r"><rotor_params><joint name="elsewhere" mass="1e-5" gear_ratio="100"/>'
                     '</rotor_params></robot>')
    with pytest.raises(ModelError, match=f"gives none of the model's joints a rotor inertia.*{names[0]}"):
        from_urdf(path, rotors=other)
    half = tmp_path / "half.srdf"  # one joint of two: the other is said to be loaded without a rotor
    half.write_text(f'<robot name="r"><rotor_params><joint name="{names[0]}" mass="2e-4" gear_ratio="50"/>'
                    f'</rotor_params></robot>')
    with pytest.warns(UserWarning, match=f"no rotor inertia for joint {names[1]}: loaded with armature 0"):
        np.testing.assert_allclose(from_urdf(path, rotors=half).armature, [0.5, 0.0], rtol=1e-15)


def test_every_fixed_base_arm_of_example_robot_data_loads_with_a_home_inside_its_ranges():
    """Issue 26, item 5: the fixed-base arms the package ships (12: those ``example-robot-data``'s own loaders
    build without a free flyer, less the two-armed, humanoid, mobile and unactuated ones), each with its payload
    frame on a moving body and a home pose inside its joint ranges whose +0.3 rad motion stays inside them too;
    the mass matrix at home is symmetric positive definite and equals Pinocchio's CRBA of the file read directly
    (the copy drops only geometry and locks the listed joints), plus the rotors' armature where the arm's loader
    reads an SRDF's (the Talos arm's: 0.1 kg m² a joint, read here from the SRDF's text)."""
    import pinocchio as pin

    from robosmc.models.third_party import HOME, ROBOTS, ROTORS, example_robot, example_robot_rotors

    assert set(HOME) == set(ROBOTS) and len(ROBOTS) == 12 and set(ROTORS) == {"talos_arm"}
    for name in ROBOTS:
        arm, path = example_robot(name)
        q = np.array(HOME[name])
        assert q.size == arm.n >= 2, name
        lo, hi = arm.pin_model.lowerPositionLimit, arm.pin_model.upperPositionLimit
        assert np.all(lo <= q) and np.all(q + 0.3 <= hi), name
        assert arm.pin_model.frames[arm.pin_model.getFrameId(arm.tip_frame)].parentJoint > 0, name
        M = arm.mass_matrix(q)
        assert np.allclose(M, M.T) and np.linalg.eigvalsh(M).min() > 0, name
        direct = pin.buildModelFromUrdf(str(path))
        rotors = (np.zeros(arm.n) if name not in ROTORS
                  else _srdf_armature(example_robot_rotors(name), list(direct.names)[1:]))
        assert (rotors > 0).all() == (name in ROTORS), name
        np.testing.assert_allclose(arm.armature, direct.armature + rotors, rtol=1e-15, err_msg=name)
        np.testing.assert_allclose(M, pin.crba(direct, direct.createData(), q) + np.diag(direct.armature + rotors),
                                   rtol=1e-10, atol=1e-12, err_msg=name)
