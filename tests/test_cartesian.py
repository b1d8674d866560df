"""Cartesian motions (robosmc.cartesian, issue 30 item 1), checked against what they promise by forward
kinematics, finite differences and inverse dynamics on densely sampled times: none of which the module uses to
make the motion (it uses Pink's IK, a spline and TOPP-RA)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robosmc.cartesian import cartesian_trajectory, frame_reach
from robosmc.design.tool_tip import ToolFrame
from robosmc.errors import InvalidParameter
from robosmc.experiments.run import simulate_scenario
from robosmc.experiments.scenario import validate
from robosmc.experiments.schema import ScenarioError
from robosmc.models import RobotModel, load
from robosmc.models.third_party import HOME, example_robot

FRAME = "panda_link8"


@pytest.fixture(scope="module")
def panda():
    return example_robot("panda")[0]


def waypoints(arm):
    p0 = ToolFrame(arm, FRAME).position(np.array(HOME["panda"]))
    return p0, [p0 + [0.15, 0.1, -0.1], p0 + [0.15, -0.15, -0.1], p0]


def distance_to_segment(p, a, b):
    u = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + u * (b - a))))


def test_the_tool_follows_straight_lines_through_the_waypoints_with_its_orientation_held(panda):
    p0, P = waypoints(panda)
    traj = cartesian_trajectory(panda, HOME["panda"], P, frame=FRAME, durations=[1.0, 1.2, 0.8])
    tool = ToolFrame(panda, FRAME)
    r0 = tool.pose(np.array(HOME["panda"])).rotation
    assert traj.duration == pytest.approx(3.0)
    corners = [p0] + P
    ends = np.cumsum([0.0, 1.0, 1.2, 0.8])
    for k in range(3):
        for t in np.linspace(ends[k], ends[k + 1], 60):
            q = traj.evaluate(float(t))[0]
            pose = tool.pose(q)
            # path_tolerance, 1e-4 m and rad, checked by the module at its samples' midpoints only
            assert distance_to_segment(pose.translation, corners[k], corners[k + 1]) <= 1e-4
            assert np.linalg.norm(pin.log3(r0.T @ pose.rotation)) <= 1e-4
            assert np.all(q >= panda.lower_limits) and np.all(q <= panda.upper_limits)
        assert np.linalg.norm(tool.position(traj.evaluate(float(ends[k + 1]))[0]) - corners[k + 1]) <= 1e-8
        assert np.all(np.abs(traj.evaluate(float(ends[k + 1]))[1]) <= 1e-9)  # at rest at each waypoint


def test_the_derivatives_are_those_of_the_positions(panda):
    """Central differences of q_d, q̇_d, q̈_d and the jerk inside each segment (a waypoint joins two at rest, the
    jerk jumps there) match the next derivative, to the differences' own error; the scalar path matches the
    vectorised one exactly."""
    _, P = waypoints(panda)
    traj = cartesian_trajectory(panda, HOME["panda"], P, frame=FRAME, durations=[1.0, 1.2, 0.8])
    h = 1e-5
    for t in (0.13, 0.55, 1.4, 2.0, 2.61, 2.9):
        d = traj._derivs(np.array([t - h, t, t + h]))
        for k in range(4):
            fd = (d[k][2] - d[k][0]) / (2 * h)
            assert np.allclose(fd, d[k + 1][1], rtol=1e-5, atol=1e-6 * max(1.0, np.abs(d[k + 1][1]).max()))
        q, qd, qdd = traj._at(t)
        assert np.array_equal(q, d[0][1]) and np.array_equal(qd, d[1][1]) and np.array_equal(qdd, d[2][1])
    after = traj._derivs(np.array([traj.duration + 0.1]))  # held at the end: every derivative 0
    assert all(np.all(x == 0) for x in after[1:])
    assert np.allclose(after[0], traj.evaluate(traj.duration)[0], atol=1e-12)


def test_toppra_timing_keeps_every_limit_and_stays_near_the_optimum(panda):
    _, P = waypoints(panda)
    acc = np.full(7, 10.0)
    traj = cartesian_trajectory(panda, HOME["panda"], P, frame=FRAME, time_scaling="toppra",
                                acceleration_limits=acc)
    t = np.linspace(0.0, traj.duration, 20001)
    q, qd, qdd = traj.evaluate(t)
    assert np.max(np.abs(qd) / panda.velocity_limits) <= 1.0 + 1e-3
    assert np.max(np.abs(qdd) / acc) <= 1.0 + 1e-3
    tau = np.array([panda.inverse_dynamics(*x) for x in zip(q[::20], qd[::20], qdd[::20])])
    assert np.all(np.abs(tau) <= panda.torque_limits * (1 + 1e-3))
    optimal = sum(traj.optimal)
    assert optimal < traj.duration <= 1.3 * optimal + 3 * 0.05  # slower than the optimum by the smoothing only
    # the tool moves forward along each line: its progress never goes back (the smoothed law is monotone)
    tool = ToolFrame(panda, FRAME)
    p0, corners = waypoints(panda)
    a, b = p0, corners[0]
    seg = t <= traj._starts[1]
    progress = np.array([np.dot(tool.position(x) - a, b - a) for x in q[seg][::50]])
    assert np.all(np.diff(progress) >= -1e-9)
    slower = cartesian_trajectory(panda, HOME["panda"], P, frame=FRAME, time_scaling="toppra",
                                  acceleration_limits=acc, time_factor=2.0)
    assert slower.duration == pytest.approx(2 * traj.duration)


def test_the_distance_from_the_planned_lines(panda):
    """``off_plan``: a point on the line is 0 away, one moved across it by 1 mm is 1 mm away (the segment of its
    time); a joint-space path has no planned line (NaN)."""
    p0, P = waypoints(panda)
    traj = cartesian_trajectory(panda, HOME["panda"], P, frame=FRAME, durations=[1.0, 1.2, 0.8])
    across = np.cross(P[0] - p0, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    mid = 0.5 * (p0 + P[0])
    d = traj.off_plan(np.array([0.5, 0.5, 1.6]), np.array([mid, mid + 1e-3 * across, 0.5 * (P[0] + P[1])]))
    assert d[0] == pytest.approx(0.0, abs=1e-15) and d[1] == pytest.approx(1e-3) and d[2] == pytest.approx(0.0,
                                                                                                          abs=1e-15)
    joint = cartesian_trajectory(panda, HOME["panda"], P, frame=FRAME, durations=[1.0, 1.2, 0.8], path="joint")
    assert np.isnan(joint.off_plan(np.array([0.5]), np.array([mid]))).all()


def test_refusals_name_the_key_and_following_their_advice_works(panda):
    arm = load("lkc3")
    start, target = [0.2, 0.3, 0.5], [[0.35, 0.1, 0.2]]
    with pytest.raises(InvalidParameter, match="3 joints carry the frame 'tool', too few to hold its orientation"):
        cartesian_trajectory(arm, start, target, durations=[1.0])
    cartesian_trajectory(arm, start, target, durations=[1.0], orientation=False)  # the advice: it runs
    with pytest.raises(InvalidParameter, match=r"positions\[0\] = \[3.0, 0.0, 0.2\] m is 3.007 m from the first "
                                               r"joint .* beyond the frame's reach from there \(0.46 m"):
        cartesian_trajectory(arm, start, [[3.0, 0.0, 0.2]], durations=[1.0], orientation=False)
    # within that bound (0.986 m from the Panda's first joint) but beyond what its joint ranges reach: the IK says so
    o, _ = frame_reach(panda, FRAME)
    with pytest.raises(InvalidParameter, match=r"positions\[0\] at s = .*cannot reach it .* m away"):
        cartesian_trajectory(panda, HOME["panda"], [o + [0.95, 0.0, 0.0]], frame=FRAME, durations=[1.0],
                             orientation=False)
    with pytest.raises(InvalidParameter, match="acceleration_limits: required with time_scaling = 'toppra'"):
        cartesian_trajectory(panda, HOME["panda"], waypoints(panda)[1], frame=FRAME, time_scaling="toppra")
    with pytest.raises(InvalidParameter, match="durations: required"):
        cartesian_trajectory(panda, HOME["panda"], waypoints(panda)[1], frame=FRAME)
    # a start outside the file's ranges (a fuzz case: the IK's QP failed inside Pink): named, with the range
    far = list(HOME["panda"])
    far[4] = 1e9
    with pytest.raises(InvalidParameter, match=r"start\[4\] = 1e\+09 rad is outside joint 5's range \[-2.8973, "
                                               r"2.8973\] rad .*give a start within them \(were the angles"):
        cartesian_trajectory(panda, far, waypoints(panda)[1], frame=FRAME, durations=[1.0] * 3)
    far[4], far[0] = 2.8, 3.0  # the advice followed on joint 5; joint 1 (+-2.8973) still outside
    with pytest.raises(InvalidParameter, match=r"start\[0\] = 3 rad is outside joint 1's"):
        cartesian_trajectory(panda, far, waypoints(panda)[1], frame=FRAME, durations=[1.0] * 3)
    far[0] = 0.0
    cartesian_trajectory(panda, far, waypoints(panda)[1], frame=FRAME, durations=[1.0] * 3)  # within: it plans


SLIDER = """<robot name="slider"><link name="base"/><link name="a"><inertial><mass value="1"/><inertia ixx="0.01"
iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="b"><inertial><mass value="1"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="turn" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
<limit effort="10" velocity="1" lower="-3" upper="3"/></joint>
<joint name="slide" type="prismatic"><parent link="a"/><child link="b"/><origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>
<limit effort="10" velocity="1" lower="-0.05" upper="0.4"/></joint></robot>"""


@pytest.mark.parametrize("arm", ["lkc3", "puma560", "panda", "slider"])
def test_the_frames_reach_bounds_every_configuration_and_a_waypoint_beyond_it_is_refused(arm, panda):
    """The reach (links' lengths summed, a prismatic joint's travel added) against forward kinematics at 3,000
    random configurations within the file's ranges: never exceeded (else a reachable waypoint would be refused),
    and attained within 2% by the planar lkc3 and the slider (else the bound would refuse nothing)."""
    model = {"panda": panda, "slider": RobotModel(pin.buildModelFromXML(SLIDER), name="slider", tip_frame="b")
             }.get(arm) or load(arm)
    frame = FRAME if arm == "panda" else model.tip_frame
    o, r = frame_reach(model, frame)
    m = model.pin_model
    d, f = m.createData(), m.getFrameId(frame)
    rng = np.random.default_rng(1)
    far = max(np.linalg.norm(d.oMf[f].translation - o) for q in rng.uniform(m.lowerPositionLimit,
              m.upperPositionLimit, (3000, m.nq)) if pin.framesForwardKinematics(m, d, q) is None)
    assert far <= r + 1e-12, (far, r)
    if arm in ("lkc3", "slider"):
        assert far >= 0.98 * r, (far, r)
    if arm == "slider":
        assert r == pytest.approx(0.2 + 0.4)  # the link to the slide's origin, then its largest travel
    start = 0.5 * (m.lowerPositionLimit + m.upperPositionLimit)
    beyond = o + np.array([0.0, 0.0, 1.001 * r])
    with pytest.raises(InvalidParameter, match=r"positions\[1\] = .* m from the first joint that carries .* beyond "
                                               r"the frame's reach from there"):
        cartesian_trajectory(model, start, [o + [0.0, 0.0, 0.5 * r], beyond], frame=frame, durations=[1.0, 1.0],
                             orientation=False)


def test_a_cartesian_scenario_runs_and_states_the_tools_tube():
    sc = validate({"name": "lkc3 line", "duration": 2.0, "settle_time": 0.3, "robot": {"model": "lkc3"},
                   "trajectory": {"kind": "cartesian", "start": [0.2, 0.3, 0.5], "positions": [[0.35, 0.1, 0.2]],
                                  "durations": [1.5], "orientation": False},
                   "controllers": [{"kind": "suction", "name": "suction", "bandwidth": 20.0, "period": 1e-3,
                                    "uncertainty": {"kind": "links", "inertia": 0.05}}]})
    _, entries, _ = simulate_scenario(sc)
    e = entries["suction"]
    assert e["tool_frame"] == "tool" and e["tool_tube_violations"] == 0 and e["tool_certified_share"] > 0.9
    assert 0 < e["tool_path_deviation_max"] <= 1e-4  # the desired path against the line asked for: path_tolerance
    bad = dict(sc, trajectory=dict(sc["trajectory"], positions=[[3.0, 0.0, 0.2]]))
    with pytest.raises(ScenarioError, match=r"^trajectory: positions\[0\] = \[3.0, 0.0, 0.2\] m is 3.007 m from"):
        simulate_scenario(validate(bad))
    with pytest.raises(ScenarioError, match=r"^trajectory\.frame: tool frame 'gripper' is not a frame"):
        simulate_scenario(validate(dict(sc, trajectory=dict(sc["trajectory"], frame="gripper"))))
