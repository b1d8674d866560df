"""Whether a robot can follow a desired motion at all, checked before any work.

A desired motion that leaves a joint's range, exceeds its velocity limit
or needs more torque than the actuators give cannot be tracked by any
controller: the error it leaves is the motion's, not the controller's.
:func:`motion_problems` samples the motion and compares it with the
robot's own limits (the description file's position and velocity limits,
and the torque limits the actuators apply): each problem names the joint,
the first time and the value against the limit. The torque is the
feedforward ``τ_d = R(q_d) q̈_d + h(q_d, q̇_d)`` of the nominal model,
what every model-based controller here commands on the motion itself.
Limits that are not finite (or not positive, for velocity and torque)
are not checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .models import RobotModel
from .trajectories import Trajectory

#: samples per second of motion (at least :data:`MIN_SAMPLES`, at most :data:`MAX_SAMPLES`, beyond which the
#: grid is coarser): a 1-kHz grid finds a limit crossed for 1 ms
RATE, MIN_SAMPLES, MAX_SAMPLES = 1000, 200, 200_000


@dataclass(frozen=True)
class MotionProblem:
    """One limit the desired motion exceeds.

    Attributes
    ----------
    kind : str
        ``"position"``, ``"velocity"`` or ``"torque"``.
    joint : int
        1-based.
    t : float
        The first sampled time (s) where it is exceeded.
    value : float
        The motion's value there (rad, rad/s, N·m).
    limit : tuple of float
        The range ``(low, high)`` it leaves.
    """

    kind: str
    joint: int
    t: float
    value: float
    limit: tuple[float, float]

    def __str__(self) -> str:
        lo, hi = self.limit
        if self.kind == "torque":
            return (f"joint {self.joint} needs {self.value:.4g} N·m at t = {self.t:.4g} s (the motion's own "
                    f"torque), outside the actuators' [{lo:.4g}, {hi:.4g}] N·m")
        unit = {"position": "rad", "velocity": "rad/s"}[self.kind]
        return (f"joint {self.joint}'s {self.kind} reaches {self.value:.4g} {unit} at t = {self.t:.4g} s, outside "
                f"the file's [{lo:.4g}, {hi:.4g}] {unit}")


def _first(kind: str, t: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> list[MotionProblem]:
    out = []
    for j in range(x.shape[1]):
        if not (np.isfinite(lo[j]) and np.isfinite(hi[j])):
            continue
        bad = np.flatnonzero((x[:, j] < lo[j]) | (x[:, j] > hi[j]))
        if bad.size:
            k = bad[0]
            out.append(MotionProblem(kind, j + 1, float(t[k]), float(x[k, j]), (float(lo[j]), float(hi[j]))))
    return out


def motion_problems(model: RobotModel, trajectory: Trajectory, torque_limits=None,
                    until: float | None = None) -> list[MotionProblem]:
    """Every joint limit the desired motion exceeds (module docstring), positions first.

    Parameters
    ----------
    model : RobotModel
        The robot, with its file's position and velocity limits.
    trajectory : Trajectory
        The desired motion, sampled at :data:`RATE` over its duration.
    torque_limits : (n,) array or None
        The actuators' limits (N·m); ``None``: the torque is not checked.
    until : float or None
        The end of the part that runs (s; ``None``: the motion's duration); the motion holds its end after
        its duration, so nothing later is checked.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import Quintic
    >>> arm = load("puma560")
    >>> [str(p) for p in motion_problems(arm, Quintic((0, 0, 0, 0, 0, 0), (0, 0, 1.0, 0, 0, 0), 1.0))]
    ["joint 3's position reaches 0.7862 rad at t = 0.664 s, outside the file's [-3.927, 0.7854] rad"]
    """
    end = trajectory.duration if until is None else min(trajectory.duration, until)
    t = np.linspace(0.0, end, int(np.clip(RATE * end + 1, MIN_SAMPLES, MAX_SAMPLES)))
    q, qd, qdd = trajectory.evaluate(t)
    out = _first("position", t, q, model.lower_limits, model.upper_limits)
    v = np.where(model.velocity_limits > 0, model.velocity_limits, np.inf)
    out += _first("velocity", t, qd, -v, v)
    if torque_limits is not None:
        lim = np.broadcast_to(np.asarray(torque_limits, dtype=float), (model.n,))
        lim = np.where(lim > 0, lim, np.inf)
        tau = np.array([model.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
        out += _first("torque", t, tau, -lim, lim)
    return out


def degrees_hint(problems: list[MotionProblem]) -> str:
    """``" (were the angles given in degrees? ...)"`` when a position problem has a value above ``2π`` in
    magnitude (no revolute joint's range reaches it), else ``""``."""
    if any(p.kind == "position" and abs(p.value) > 2 * np.pi for p in problems):
        return " (were the angles given in degrees? positions are in radians: multiply by pi/180)"
    return ""
