"""A motion the robot cannot follow is found before any work (issue 28, item 3), against closed forms."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.optimize import brentq

from robosmc.experiments.build import build
from robosmc.experiments.scenario import ScenarioError, validate
from robosmc.feasibility import motion_problems
from robosmc.models import load
from robosmc.trajectories import Quintic

from .test_bad_input import LKC


def quintic(s):
    """The quintic's normalised profile ``10 s³ - 15 s⁴ + 6 s⁵`` and its derivative."""
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def test_a_position_beyond_the_range_is_found_at_the_time_the_closed_form_gives():
    """puma560's joint 3 ends at 0.7854 rad; a quintic 0 -> 1 rad in 1 s crosses it where ``p(t) = 0.7854``
    (brentq on the closed form): found within one sample (1 ms), the joint and the range named."""
    arm = load("puma560")
    (p,) = motion_problems(arm, Quintic((0,) * 6, (0, 0, 1.0, 0, 0, 0), 1.0))
    hi = arm.upper_limits[2]
    t = brentq(lambda s: quintic(s)[0] - hi, 0.0, 1.0)
    assert (p.kind, p.joint, p.limit[1]) == ("position", 3, pytest.approx(hi))
    assert t <= p.t <= t + 1e-3 and p.value > hi


def test_a_velocity_beyond_the_files_limit_is_found_and_one_within_is_not():
    """The Panda's file (Franka's published 2.175 rad/s on joint 1). A quintic of 1.5 rad in 1 s peaks at
    1.875 * 1.5 = 2.81 rad/s, above it from where ``1.5 p'(s) = 2.175``; one of 1.0 rad peaks at 1.875, within."""
    from robosmc.models.third_party import example_robot

    arm = example_robot("panda")[0]
    home = np.array([0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8])
    far = home.copy()
    far[0] = 1.5
    (p,) = motion_problems(arm, Quintic(tuple(home), tuple(far), 1.0))
    t = brentq(lambda s: 1.5 * quintic(s)[1] - 2.175, 0.0, 0.5)
    assert (p.kind, p.joint, p.limit) == ("velocity", 1, (-2.175, 2.175)) and t <= p.t <= t + 1e-3
    far[0] = 1.0
    assert motion_problems(arm, Quintic(tuple(home), tuple(far), 1.0)) == []


def test_a_hold_against_gravity_needs_the_gravity_torque():
    """A motion that holds still needs the gravity torque ``g(q)`` (Pinocchio's ``computeGeneralizedGravity``,
    not the inverse dynamics the check uses): limits 1% below it on a joint are found at t = 0, 1% above not."""
    import pinocchio as pin

    arm = load("lkc3")
    q = np.array([0.3, -0.4, 0.5])
    g = pin.computeGeneralizedGravity(arm.pin_model, arm.pin_model.createData(), q)
    hold = Quintic(tuple(q), tuple(q), 0.5)
    j = int(np.argmax(np.abs(g)))
    below = np.full(3, 1e3)
    below[j] = 0.99 * abs(g[j])
    (p,) = motion_problems(arm, hold, below)
    assert (p.kind, p.joint, p.t) == ("torque", j + 1, 0.0) and p.value == pytest.approx(g[j], rel=1e-9)
    assert motion_problems(arm, hold, 1.01 * np.abs(g) + 1e-9) == []


@pytest.mark.parametrize("change, where", [
    ({"robot": {"model": "puma560"}, "trajectory": {"kind": "quintic", "start": [0, 0, 0, 0, 0, 0],
                                                    "end": [0, 0, 1.5, 0, 0, 0], "duration": 1.0}},
     r"joint 3's position reaches .* outside the file's \[-3.927, 0.7854\] rad; change the motion"),
    ({"robot": {"model": "puma560"}, "trajectory": {"kind": "quintic", "start": [0, -30, 60, 0, 0, 0],
                                                    "end": [0, -20, 40, 0, 0, 0], "duration": 1.0}},
     r"joint 2's position reaches -30 rad at t = 0 s.*were the angles given in degrees\?"),
    ({"plant": {"torque_limits": [0.5, 0.5, 0.5]}}, r"joint 2 needs 3.511 N·m at t = 0 s"),
])
def test_a_scenario_whose_motion_no_controller_can_follow_is_refused_before_any_run(change, where):
    """The issue's three cases (an elbow beyond its range, angles in degrees, torque limits below the motion's
    own torque), each refused at build naming the joint and the time; ``trajectory.check_limits = false``
    runs it anyway, as the refusal says."""
    sc = copy.deepcopy(LKC)
    sc.update(copy.deepcopy(change))
    sc["duration"] = 1.0
    if "robot" in change:
        sc["controllers"] = [{"kind": "pd", "bandwidth": 10.0, "period": 1e-3}]
    with pytest.raises(ScenarioError, match=r"^trajectory: no controller can follow this motion on .*" + where):
        build(validate(sc))
    sc["trajectory"]["check_limits"] = False
    assert build(validate(sc)).controllers


def test_only_the_part_that_runs_is_checked_and_a_long_motion_costs_a_bounded_grid():
    """A motion beyond the range after the scenario's end is not refused (it never runs there); a motion of
    1e6 s is sampled on at most 200,000 points (it was a 1e9-point grid)."""
    arm = load("puma560")
    late = Quintic((0,) * 6, (0, 0, 1.0, 0, 0, 0), 1.0)  # crosses joint 3's end at 0.664 s
    assert motion_problems(arm, late, until=0.6) == [] and motion_problems(arm, late, until=0.7)
    assert motion_problems(arm, Quintic((0,) * 6, (0.1,) * 6, 1e6)) == []
