"""The tool frame's error over a box of joint errors (design.tool_tip, docs/theory.md §6).

Truths the bound is not built from: the planar arm's closed-form forward kinematics, and brute force over
every vertex of the box and random points inside it (forward kinematics only, no Jacobian), on public arms
of example-robot-data and on a chain with a prismatic joint.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.design.tool_tip import ToolFrame, tool_bound, tool_bounds
from robosmc.errors import InvalidParameter
from robosmc.models import RobotModel, load
from robosmc.models.third_party import HOME, example_robot

#: rounding of forward kinematics over ~1 m of arm (1e-12 m) is far below this; a bound 1e-9 m short is wrong
ROUNDING = 1e-9


def planar_tip(q):
    """planar2's tool point in its x-z plane, from the file's lengths (0.5 m and 0.4 m), by hand."""
    q1, q12 = q[0], q[0] + q[1]
    return np.array([0.5 * np.cos(q1) + 0.4 * np.cos(q12), 0.5 * np.sin(q1) + 0.4 * np.sin(q12)])


def corners(q_d, box):
    """Every vertex of the box around ``q_d``, ``(2^n, n)``."""
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * len(box))).reshape(len(box), -1).T
    return q_d + signs * box


def worst(tool, q_d, box, rng, draws=400):
    """The largest tool-point distance and frame rotation, and each joint's largest distance from the tool
    point to its axis (``|J_j|`` at that point), over the box's vertices and ``draws`` points inside it: lower
    bounds on the true worst cases."""
    p0, r0 = tool.pose(q_d).translation, tool.pose(q_d).rotation
    pts = np.vstack([corners(q_d, box), q_d + rng.uniform(-1, 1, (draws, len(box))) * box])
    dist = ang = 0.0
    reach = np.zeros(len(box))
    for q in pts:
        pose = tool.pose(q)
        dist = max(dist, float(np.linalg.norm(pose.translation - p0)))
        ang = max(ang, float(np.linalg.norm(pin.log3(r0.T @ pose.rotation))))
        reach = np.maximum(reach, np.linalg.norm(tool.jacobian(q)[:3], axis=0))
    return dist, ang, reach


def test_planar_arm_against_its_closed_form():
    tool = ToolFrame(load("planar2"), "tool")
    q_d, box = np.array([0.4, 0.9]), np.array([0.05, 0.1])
    b = tool_bound(tool, q_d, box)
    # the closed form agrees with the model's frame (the x-z plane: world x and z)
    assert np.allclose(tool.position(q_d)[[0, 2]], planar_tip(q_d), atol=1e-12)
    grid = np.array([[a, c] for a in np.linspace(-1, 1, 41) for c in np.linspace(-1, 1, 41)]) * box + q_d
    true = max(np.linalg.norm(planar_tip(q) - planar_tip(q_d)) for q in grid)
    assert true <= b.position + ROUNDING
    assert b.position <= 1.2 * true  # within 20% of the true worst case at a 0.1-rad box
    assert b.orientation == pytest.approx(0.15)  # the frame turns by e1 + e2 in the plane: exact


@settings(max_examples=60, deadline=None)
@given(q1=st.floats(-3, 3), q2=st.floats(-3, 3), b1=st.floats(0, 0.5), b2=st.floats(0, 0.5))
def test_planar_bound_holds_at_every_vertex_and_is_exact_at_zero_width(q1, q2, b1, b2):
    tool = ToolFrame(load("planar2"), "tool")
    q_d, box = np.array([q1, q2]), np.array([b1, b2])
    b = tool_bound(tool, q_d, box)
    for q in corners(q_d, box):
        assert np.linalg.norm(planar_tip(q) - planar_tip(q_d)) <= min(b.lipschitz, b.second_order) + ROUNDING
    if b1 == b2 == 0:
        assert b.position == 0 and b.orientation == 0


@pytest.mark.parametrize("arm", ["panda", "ur5", "kinova", "so100"])
def test_public_arms_bound_holds_over_the_box_by_brute_force(arm):
    model = example_robot(arm)[0]
    tool = ToolFrame(model)
    rng = np.random.default_rng(7)
    ratios = []
    for width in (1e-4, 1e-2, 0.1, 0.3):
        for _ in range(3):
            q_d = np.asarray(HOME[arm]) + rng.uniform(-0.5, 0.5, model.n)
            box = width * rng.uniform(0.2, 1.0, model.n)
            b = tool_bound(tool, q_d, box)
            dist, ang, reach = worst(tool, q_d, box, rng, draws=200)
            assert np.all(reach[tool.revolute] <= b.reach[tool.revolute] + ROUNDING), (arm, width, reach, b)
            assert dist <= min(b.lipschitz, b.second_order) + ROUNDING, (arm, width, dist, b)  # each holds
            assert ang <= b.orientation + ROUNDING, (arm, width, ang, b.orientation)
            ratios.append((width, dist / b.position))
    # exact to first order: at a 0.1 mrad box the worst vertex reaches the bound to within 1%
    assert min(r for w, r in ratios if w == 1e-4) >= 0.99, ratios


def _chain(name: str, joints: list, tool: tuple, com: float) -> RobotModel:
    """A serial chain: ``(joint model, its offset from the last joint (m))`` each, a 1-kg body with its centre
    ``com`` m along x on each, and the frame ``tool`` at ``tool`` (m) from the last joint."""
    m, parent = pin.Model(), 0
    inertia = pin.Inertia(1.0, np.array([com, 0, 0]), np.diag([0.01, 0.01, 0.01]))
    for k, (joint, offset) in enumerate(joints):
        parent = m.addJoint(parent, joint, pin.SE3(np.eye(3), np.array(offset, dtype=float)), f"j{k + 1}")
        m.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    m.addFrame(pin.Frame("tool", parent, 0, pin.SE3(np.eye(3), np.array(tool, dtype=float)), pin.FrameType.OP_FRAME))
    return RobotModel(m, name=name, tip_frame="tool")


def _folded_arm() -> RobotModel:
    """Two 0.4-m links turning about parallel z axes, the tool at the second link's end."""
    return _chain("folded", [(pin.JointModelRZ(), (0, 0, 0)), (pin.JointModelRZ(), (0.4, 0, 0))], (0.4, 0, 0),
                  0.2)


def test_the_distance_to_an_axis_grows_over_the_box():
    """Folded, the tool sits on the shoulder's axis (ρ_1 = 0 at q_d); the elbow's 0.2 rad takes it 2 x 0.4 sin 0.1
    = 0.0799 m off that axis, which (T1)'s R_1 = ρ_1 + R_2 B_2 = 0.4 x 0.2 m covers, within 0.2%."""
    tool = ToolFrame(_folded_arm())
    q_d, box = np.array([0.0, np.pi]), np.array([1.5, 0.2])
    b = tool_bound(tool, q_d, box)
    assert tool.jacobian(q_d)[:3, 0] == pytest.approx(np.zeros(3), abs=1e-12)
    dist, _, reach = worst(tool, q_d, box, np.random.default_rng(0), draws=200)
    assert reach[0] == pytest.approx(0.8 * np.sin(0.1)) and reach[0] <= b.reach[0]
    assert b.reach[0] == pytest.approx(0.4 * 0.2) and b.reach[1] == pytest.approx(0.4)
    assert dist <= min(b.lipschitz, b.second_order) + ROUNDING


def _slider_arm() -> RobotModel:
    """A revolute, a prismatic and a revolute joint in series, the tool 0.2 m beyond the last."""
    return _chain("slider", [(pin.JointModelRZ(), (0, 0, 0)), (pin.JointModelPX(), (0.3, 0, 0)),
                             (pin.JointModelRY(), (0.2, 0, 0.1))], (0.2, 0.05, 0), 0.1)


def test_a_prismatic_joint_counts_one_metre_per_metre_and_no_turn():
    tool = ToolFrame(_slider_arm())
    rng = np.random.default_rng(3)
    for _ in range(20):
        q_d, box = rng.uniform(-1, 1, 3), rng.uniform(0, 0.3, 3)
        b = tool_bound(tool, q_d, box)
        dist, ang, reach = worst(tool, q_d, box, rng)
        assert dist <= min(b.lipschitz, b.second_order) + ROUNDING and ang <= b.orientation + ROUNDING
        assert np.all(reach[[0, 2]] <= b.reach[[0, 2]] + ROUNDING)
        assert b.orientation == pytest.approx(box[0] + box[2])
        assert b.reach[1] == 1.0


def test_joints_that_do_not_carry_the_frame_add_nothing():
    model = example_robot("panda")[0]
    elbow = ToolFrame(model, "panda_link4")  # carried by joints 1-4 only
    assert elbow.carrying.tolist() == [0, 1, 2, 3]
    q_d = np.asarray(HOME["panda"])
    wide = np.r_[np.full(4, 0.01), np.full(3, 1.0)]
    assert tool_bound(elbow, q_d, wide).position == tool_bound(elbow, q_d, np.r_[np.full(4, 0.01),
                                                                                  np.zeros(3)]).position


def test_along_a_run_and_bad_input():
    tool = ToolFrame(load("planar2"))
    q_d = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    box = np.array([[1e-3, 1e-3], [np.inf, 1e-3], [0.0, 0.0]])
    pos, ang = tool_bounds(tool, q_d, box)
    assert pos[0] == tool_bound(tool, q_d[0], box[0]).position and np.isnan(pos[1]) and pos[2] == 0.0
    with pytest.raises(InvalidParameter, match="box must be finite and >= 0"):
        tool_bound(tool, q_d[0], [-1e-3, 0.0])
    with pytest.raises(InvalidParameter, match="not a frame of model"):
        ToolFrame(load("planar2"), "gripper")
    with pytest.raises(InvalidParameter, match="fixed base"):
        ToolFrame(load("planar2"), "base_link")
