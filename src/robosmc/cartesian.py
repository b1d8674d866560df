"""Cartesian motions of a named frame, turned into a smooth joint trajectory (issue 30, item 1).

A motion is a start configuration and waypoints of a frame (positions in
metres, world; orientations optional, else the start's held), one segment
between each two, the arm at rest at every waypoint (a pick, a place).

- **The path.** Each segment is the straight line between its waypoints
  (``path = "line"``; the orientation turns at a constant rate about one
  axis) or the joint-space line between their IK solutions (``"joint"``).
  The line is sampled every ``spacing`` metres (at least 9 samples) and
  solved there by inverse kinematics: Pink's differential IK on Pinocchio,
  each sample from the last (so the arm stays on one branch), the joint
  ranges respected (``pink.limits.ConfigurationLimit``), to 1e-9 m and 1e-9
  rad. A degree-7 spline in the path parameter ``s`` through the samples
  gives ``q(s)`` and its first four derivatives; its distance from the line
  (and its rotation from the line's) at the samples' midpoints is checked
  (``path_tolerance``, m and rad) and the sampling refined where it is not
  met.
- **The timing.** Given durations: ``s(t)`` is the quintic rest-to-rest law
  of each segment. ``time_scaling = "toppra"``: each segment's
  time-optimal ``s(t)`` under the joint velocity, acceleration and torque
  limits (TOPP-RA, ``toppra``), then made smooth: its ``s(t)``, at rest
  before and after, is averaged over a C∞ bump ``smoothing`` seconds wide.
  The average of a monotone law is monotone, and its ``ṡ`` and ``s̈`` stay
  within the optimum's bounds; the motion is then slowed by the smallest
  factor that keeps every sampled velocity, acceleration and torque within
  its limit (what the averaging moved along the path). ``time_factor``
  slows it further (a margin for the controller).

``q_d(t) = q(s(t))``, so its derivatives follow by the chain rule (Faà di
Bruno) up to the fourth, which the controllers' tables need.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.interpolate import BSpline, make_interp_spline

from .errors import InvalidParameter, as_vector
from .models.robot import RobotModel
from .trajectories import Trajectory, Triple

#: IK accuracy (m, rad): far below any certificate; Pink's Newton steps reach it in 3-5 iterations a sample
IK_TOLERANCE = 1e-9
IK_ITERATIONS = 200
#: the largest joint step between two path samples (rad) before the IK is taken to have jumped branches
BRANCH_JUMP = 0.25


def _quintic(u):
    """σ(u) = 10u³ - 15u⁴ + 6u⁵ and its first four derivatives (u in [0, 1])."""
    return (10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4, 60 * u - 180 * u**2 + 120 * u**3,
            60 - 360 * u + 360 * u**2, -360 + 720 * u)


@dataclass(frozen=True)
class TimeLaw:
    """``s(t)`` on ``[0, duration]``, from 0 to 1 at rest at both ends, and its first four derivatives.

    ``spline``: a smoothed TOPP-RA law (a BSpline of ``t``); ``None``: the quintic law.
    """

    duration: float
    spline: BSpline | None = None
    scale: float = 1.0

    def slowed(self, c: float) -> "TimeLaw":
        """The same law ``c`` times slower: ``s(t/c)``."""
        return TimeLaw(self.duration * c, self.spline, self.scale * c)

    def derivatives(self, t: np.ndarray) -> np.ndarray:
        """``(5, N)``: ``s, ṡ, s̈, s⃛, s⁗`` at times ``t`` (clamped to the law's span, at rest outside)."""
        tt = np.clip(t, 0.0, self.duration)
        inside = ((t >= 0) & (t <= self.duration)).astype(float)
        if self.spline is None:
            D = self.duration
            out = np.array(_quintic(tt / D)) / np.array([1, D, D**2, D**3, D**4])[:, None]
        else:
            c = self.scale
            out = np.array([self.spline(tt / c, nu=k) / c**k for k in range(5)])
        out[1:] *= inside
        out[0] = np.clip(out[0], 0.0, 1.0)
        return out


@dataclass(frozen=True)
class JointPath:
    """``q(s)`` for ``s`` in ``[0, 1]``: a degree-7 spline through the IK samples ``(s_i, q_i)``."""

    s: np.ndarray
    q: np.ndarray
    spline: BSpline = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "spline", make_interp_spline(self.s, self.q, k=7))

    def derivatives(self, s: np.ndarray) -> np.ndarray:
        """``(5, N, n)``: ``q`` and its first four derivatives in ``s``."""
        return np.array([self.spline(s, nu=k) for k in range(5)])


def chain(dq: np.ndarray, ds: np.ndarray) -> tuple[np.ndarray, ...]:
    """``q_d`` and its first four time derivatives from the path's derivatives in ``s`` (``dq``: (5, N, n)) and
    the time law's (``ds``: (5, N)), Faà di Bruno's formula."""
    s1, s2, s3, s4 = (d[:, None] for d in ds[1:])
    q0, q1, q2, q3, q4 = dq
    return (q0, q1 * s1, q2 * s1**2 + q1 * s2, q3 * s1**3 + 3 * q2 * s1 * s2 + q1 * s3,
            q4 * s1**4 + 6 * q3 * s1**2 * s2 + q2 * (3 * s2**2 + 4 * s1 * s3) + q1 * s4)


@dataclass(frozen=True)
class CartesianTrajectory(Trajectory):
    """The joint trajectory of a Cartesian motion: one :class:`JointPath` and :class:`TimeLaw` per segment.

    Attributes
    ----------
    paths, laws : tuple
        Per segment, the joint path and its time law; segment k starts at ``starts[k]``.
    frame : str
        The frame the motion moves.
    planned : (K + 1, 3) array
        The waypoints' positions (m, world): the path the user asked for.
    optimal : tuple of float or None
        With TOPP-RA, each segment's time-optimal duration (s) before smoothing.
    line : bool
        Whether the segments are the frame's straight lines (``path = "line"``) or the joints' (``"joint"``).
    """

    paths: tuple
    laws: tuple
    frame: str
    planned: np.ndarray
    optimal: tuple | None = None
    line: bool = True
    _starts: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum([w.duration for w in self.laws])]
                                                           ).tolist())

    @property
    def n(self) -> int:
        return self.paths[0].q.shape[1]

    @property
    def duration(self) -> float:  # type: ignore[override]
        return float(self._starts[-1])

    def _derivs(self, t):
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self._starts, tt, side="right") - 1, 0, len(self.laws) - 1)
        out = [np.empty((tt.size, self.n)) for _ in range(5)]
        for i, (path, law) in enumerate(zip(self.paths, self.laws)):
            sel = k == i
            if np.any(sel):
                ds = law.derivatives(tt[sel] - self._starts[i])
                for o, p in zip(out, chain(path.derivatives(ds[0]), ds)):
                    o[sel] = p
        return out

    def _at(self, t: float) -> Triple:
        k = min(max(bisect_right(self._starts, t) - 1, 0), len(self.laws) - 1)
        ds = self.laws[k].derivatives(np.array([t - self._starts[k]]))
        q, qd, qdd = chain(self.paths[k].derivatives(ds[0]), ds)[:3]
        return q[0], qd[0], qdd[0]

    def _derivatives_at(self, t: float) -> np.ndarray:
        return np.array([d[0] for d in self._derivs(t)])

    def off_plan(self, t: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``(N,)``: the distance (m) of ``points`` ``(N, 3)`` from the planned line segment the motion is on at
        each of the times ``t``: how far the desired tool path is from the straight lines asked for (NaN where
        the segments are the joints' lines, ``path = "joint"``)."""
        t, points = np.asarray(t, dtype=float), np.asarray(points, dtype=float)
        if not self.line:
            return np.full(t.shape, np.nan)
        k = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self.laws) - 1)
        a, b = self.planned[k], self.planned[k + 1]
        ab = b - a
        u = np.clip(np.einsum("ij,ij->i", points - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300),
                    0.0, 1.0)
        return np.linalg.norm(points - (a + u[:, None] * ab), axis=1)


class _IK:
    """Pink's differential IK of one frame of ``model``, each solve from the configuration it last reached."""

    def __init__(self, model: RobotModel, frame: str, q0: np.ndarray, orientation: bool) -> None:
        import pink
        from pink.limits import ConfigurationLimit
        from pink.tasks import FrameTask, PostureTask

        self._pink, self.frame, self.orientation = pink, frame, orientation
        m = model.pin_model
        self.config = pink.Configuration(m, m.createData(), np.array(q0, dtype=float))
        self.task = FrameTask(frame, position_cost=1.0, orientation_cost=1.0 if orientation else 0.0)
        posture = PostureTask(cost=1e-6)  # a redundant arm keeps near its start (it does not pull the frame off)
        posture.set_target(np.array(q0, dtype=float))
        self.tasks, self.limits = [self.task, posture], [ConfigurationLimit(m)]
        self.fk = m.createData()  # forward kinematics beside the IK's own data (the path's checks)

    def pose(self) -> pin.SE3:
        return self.config.get_transform_frame_to_world(self.frame)

    def solve(self, target: pin.SE3, where: str) -> np.ndarray:
        """The configuration putting the frame at ``target`` (to :data:`IK_TOLERANCE`), or a refusal naming
        ``where`` and how far it stayed."""
        self.task.set_target(target)
        for _ in range(IK_ITERATIONS):
            err = self.task.compute_error(self.config)
            err = err[:3] if not self.orientation else err
            if np.max(np.abs(err)) <= IK_TOLERANCE:
                return self.config.q.copy()
            v = self._pink.solve_ik(self.config, self.tasks, 1.0, solver="daqp", limits=self.limits,
                                    safety_break=False)
            self.config.integrate_inplace(v, 1.0)
        gap = np.linalg.norm(self.pose().translation - target.translation)
        raise InvalidParameter(f"{where}: the frame {self.frame!r} cannot reach it within the joint ranges (the "
                               f"closest the IK came is {gap:.4g} m away); move the waypoint, or give a start "
                               f"posture nearer to it")


def _line(a: pin.SE3, b: pin.SE3, s: float) -> pin.SE3:
    """The straight-line pose at ``s`` in [0, 1]: the position linear, the orientation about one axis at a
    constant rate."""
    turn = pin.log3(a.rotation.T @ b.rotation)
    return pin.SE3(a.rotation @ pin.exp3(s * turn), (1 - s) * a.translation + s * b.translation)


def _segment(ik: _IK, a: pin.SE3, b: pin.SE3, q_a: np.ndarray, *, line: bool, spacing: float, tolerance: float,
             where: str) -> JointPath:
    """One segment's joint path: IK samples along the line (refined until the spline keeps within
    ``tolerance`` of it at the midpoints), or the joint-space line to the end's IK solution."""
    length = np.linalg.norm(b.translation - a.translation) + 0.1 * np.linalg.norm(pin.log3(a.rotation.T @
                                                                                          b.rotation))
    count = max(9, int(math.ceil(length / spacing)) + 1)
    if not line:
        q_b = ik.solve(b, where)
        s = np.linspace(0.0, 1.0, 9)
        return JointPath(s, q_a + np.outer(s, q_b - q_a))
    for _ in range(4):
        s = np.linspace(0.0, 1.0, count)
        ik.config.update(np.array(q_a, dtype=float))
        Q = np.array([q_a] + [ik.solve(_line(a, b, si), f"{where} at s = {si:.3g}") for si in s[1:]])
        jump = np.max(np.abs(np.diff(Q, axis=0)))
        if jump > BRANCH_JUMP:
            raise InvalidParameter(f"{where}: the IK jumps {jump:.3g} rad between two samples {spacing:g} m apart "
                                   f"(a singularity or a joint range on the way); split the segment with a "
                                   f"waypoint, or use path = \"joint\"")
        path = JointPath(s, Q)
        mid = 0.5 * (s[1:] + s[:-1])
        off = max(_off_line(ik, q, _line(a, b, m)) for q, m in zip(path.spline(mid), mid))
        if off <= tolerance:
            return path
        count = 2 * count - 1
    raise InvalidParameter(f"{where}: the joint path leaves the line by {off:.3g} m between IK samples even at "
                           f"{count} samples; raise path_tolerance, or split the segment")


def _off_line(ik: _IK, q: np.ndarray, target: pin.SE3) -> float:
    """How far the frame at ``q`` is from ``target``: metres, with its rotation (when followed) counted at a
    1-m lever (rad as m)."""
    m = ik.config.model
    data = ik.fk
    pin.framesForwardKinematics(m, data, q)
    pose = data.oMf[m.getFrameId(ik.frame)]
    off = float(np.linalg.norm(pose.translation - target.translation))
    if ik.orientation:
        off = max(off, float(np.linalg.norm(pin.log3(target.rotation.T @ pose.rotation))))
    return off


class _ToppraPath:
    """A :class:`JointPath` as TOPP-RA's geometric path (``toppra.interpolator.AbstractGeometricPath``)."""

    def __init__(self, path: JointPath) -> None:
        self.path = path

    def __call__(self, ss, order: int = 0):
        return self.path.spline(ss, nu=order)

    @property
    def dof(self) -> int:
        return self.path.q.shape[1]

    @property
    def path_interval(self):
        return np.array([0.0, 1.0])

    @property
    def waypoints(self):
        return None

    def eval(self, ss):
        return self(ss, 0)

    def evald(self, ss):
        return self(ss, 1)

    def evaldd(self, ss):
        return self(ss, 2)


@dataclass(frozen=True)
class Limits:
    """The joint limits a TOPP-RA timing keeps to: velocity (rad/s), acceleration (rad/s²), torque (N·m), per
    joint (``inf``: none), with the nominal ``model``'s inverse dynamics for the torque."""

    model: RobotModel
    velocity: np.ndarray
    acceleration: np.ndarray
    torque: np.ndarray

    def factor(self, dq: tuple) -> float:
        """The smallest slow-down ``c >= 1`` that keeps the sampled motion ``dq`` (``q, q̇, q̈``) within the
        limits: ``q̇/c``, ``q̈/c²`` and ``τ = (τ(q, q̇, q̈) - g(q))/c² + g(q)``."""
        q, qd, qdd = dq[:3]
        c = max(1.0, float(np.max(np.abs(qd) / self.velocity)), math.sqrt(float(np.max(np.abs(qdd) /
                                                                                          self.acceleration))))
        if np.all(np.isinf(self.torque)):
            return c
        for k in range(0, q.shape[0], max(1, q.shape[0] // 400)):
            g = self.model.gravity(q[k])
            room = self.torque - np.abs(g)
            if np.any(room <= 0):
                j = int(np.argmin(room))
                raise InvalidParameter(f"the torque limit of joint {j + 1} ({self.torque[j]:.4g} N·m) does not "
                                       f"hold the arm against gravity ({g[j]:.4g} N·m) on the path: no timing "
                                       f"is feasible")
            a = self.model.inverse_dynamics(q[k], qd[k], qdd[k]) - g
            c = max(c, math.sqrt(float(np.max(np.abs(a) / room))))
        return c


def _bump(width: float, step: float) -> np.ndarray:
    """A C∞ bump ``exp(-1/(1 - x²))`` on ``width`` seconds, sampled every ``step`` and summing to 1."""
    x = np.linspace(-1.0, 1.0, max(3, int(round(width / step)) | 1))[1:-1]
    w = np.exp(-1.0 / (1.0 - x * x))
    return w / w.sum()


def toppra_law(path: JointPath, limits: Limits, *, smoothing: float, step: float = 2e-4) -> tuple[TimeLaw, float]:
    """A segment's smooth time law from its TOPP-RA optimum, and the optimum's duration (s)."""
    import toppra

    toppra.setup_logging("WARNING")
    n = path.q.shape[1]
    cons = [toppra.constraint.JointVelocityConstraint(np.c_[-limits.velocity, limits.velocity]),
            toppra.constraint.JointAccelerationConstraint(np.c_[-limits.acceleration, limits.acceleration])]
    if not np.all(np.isinf(limits.torque)):
        cons.append(toppra.constraint.JointTorqueConstraint(
            lambda q, qd, qdd: limits.model.inverse_dynamics(q, qd, qdd), np.c_[-limits.torque, limits.torque],
            np.zeros(n)))
    grid = np.linspace(0.0, 1.0, 201)
    algo = toppra.algorithm.TOPPRA(cons, _ToppraPath(path), gridpoints=grid)
    sdd, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None:
        raise InvalidParameter("TOPP-RA finds no timing of the segment within the velocity, acceleration and "
                               "torque limits (a torque limit below what the path needs at rest?)")
    sd = np.sqrt(np.maximum(np.asarray(sd, dtype=float) ** 2, 0.0))
    dt = 2 * np.diff(grid) / np.maximum(sd[1:] + sd[:-1], 1e-12)  # constant s̈ on each interval
    times = np.concatenate([[0.0], np.cumsum(dt)])
    optimal = float(times[-1])
    half = 0.5 * smoothing  # the bump's half-width: s_w moves on [-half, optimal + half]
    tt = np.arange(-half, optimal + half + step, step)
    kernel = _bump(smoothing, step)
    h = kernel.size // 2
    s_opt = _quadratic_fill(np.r_[tt[0] - step * np.arange(h, 0, -1), tt, tt[-1] + step * np.arange(1, h + 1)],
                            times, grid, sd)
    s_w = np.clip(np.convolve(s_opt, kernel, mode="valid"), 0.0, 1.0)  # the bump's average: monotone, C∞
    return TimeLaw(float(tt[-1] - tt[0]), make_interp_spline(tt - tt[0], s_w, k=7)), optimal


def _quadratic_fill(tt: np.ndarray, times: np.ndarray, grid: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """TOPP-RA's ``s(t)`` at ``tt``: on each grid interval ``s̈`` is constant, so
    ``s = s_i + ṡ_i τ + s̈ τ²/2``
    (0 before the start, 1 after the end)."""
    i = np.clip(np.searchsorted(times, tt, side="right") - 1, 0, len(times) - 2)
    tau = np.clip(tt - times[i], 0.0, times[i + 1] - times[i])
    acc = (sd[i + 1] - sd[i]) / np.maximum(times[i + 1] - times[i], 1e-15)
    s = grid[i] + sd[i] * tau + 0.5 * acc * tau**2
    return np.where(tt < 0, 0.0, np.where(tt > times[-1], 1.0, np.minimum(s, 1.0)))


def _poses(home: pin.SE3, P: np.ndarray, orientations) -> list:
    """The waypoints' poses, the start's first: each position with its quaternion ``[w, x, y, z]``, or the
    start's orientation held."""
    K = P.shape[0]
    rots = [home.rotation] * K if orientations is None else [
        _quaternion(*w) for w in np.atleast_2d(np.asarray(orientations, dtype=float))]
    if len(rots) != K:
        raise InvalidParameter(f"orientations has {len(rots)} rows, expected one per position ({K})")
    return [home] + [pin.SE3(R, p) for R, p in zip(rots, P)]


def _optimal_law(path: JointPath, limits: Limits, smoothing: float, time_factor: float) -> tuple[TimeLaw, float]:
    """TOPP-RA's smoothed law (:func:`toppra_law`) slowed by the factor that keeps the sampled motion within
    ``limits``, then by ``time_factor``; and the optimum's duration (s)."""
    law, best = toppra_law(path, limits, smoothing=smoothing)
    ds = law.derivatives(np.linspace(0.0, law.duration, 600))
    return law.slowed(limits.factor(chain(path.derivatives(ds[0]), ds)) * time_factor), best


def _quaternion(w: float, x: float, y: float, z: float) -> np.ndarray:
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0:
        raise InvalidParameter("orientations: a quaternion [w, x, y, z] must not be zero")
    return pin.Quaternion(w / norm, x / norm, y / norm, z / norm).toRotationMatrix()


def _checked_limits(model: RobotModel, velocity, acceleration, torque) -> Limits:
    """The TOPP-RA limits: the file's velocity and torque limits where none are given; the acceleration is the
    user's (a file has none)."""
    n = model.n
    if acceleration is None:
        raise InvalidParameter("acceleration_limits: required with time_scaling = 'toppra' (rad/s² per joint; a "
                               "robot file states none), e.g. the arm's datasheet values")
    v = model.velocity_limits if velocity is None else as_vector("velocity_limits", velocity, n)
    if np.any(~(v > 0)):
        raise InvalidParameter(f"velocity_limits must be > 0 rad/s per joint (the file's are {v.tolist()}); "
                               f"give velocity_limits")
    a = as_vector("acceleration_limits", acceleration, n)
    if np.any(~(a > 0)):
        raise InvalidParameter(f"acceleration_limits must be > 0 rad/s² per joint, got {a.tolist()}")
    tau = model.torque_limits if torque is None else as_vector("torque_limits", torque, n)
    return Limits(model, v, a, np.where(tau > 0, tau, np.inf))


def frame_reach(model: RobotModel, frame: str) -> tuple[np.ndarray, float]:
    """``(o, r)``: the frame is never farther than ``r`` metres from ``o``, whatever the joints do.

    ``o`` is the origin of the first moving joint that carries the frame, fixed in the world (a fixed base);
    ``r`` sums the translations from it to the next joints and to the frame (a revolute joint turns them, it
    does not lengthen them) and each prismatic joint's largest travel (inf where its range is unbounded).
    """
    m = model.pin_model
    fr = m.frames[m.getFrameId(frame)]
    chain = [j for j in m.supports[fr.parentJoint] if j > 0]
    if not chain:  # a frame on the base: it never moves
        return np.array(fr.placement.translation), 0.0
    data = m.createData()
    pin.forwardKinematics(m, data, pin.neutral(m))
    origin = np.array(data.oMi[chain[0]].translation)
    reach = float(np.linalg.norm(fr.placement.translation))
    for j in chain:
        if j != chain[0]:
            reach += float(np.linalg.norm(m.jointPlacements[j].translation))
        if m.joints[j].shortname().startswith("JointModelP"):  # PX, PY, PZ, PrismaticUnaligned (Planar too)
            i = m.joints[j].idx_q
            reach += float(max(abs(m.lowerPositionLimit[i]), abs(m.upperPositionLimit[i])))
    return origin, reach


def _checked_request(model: RobotModel, frame: str, start, positions, orientation: bool, durations,
                     time_scaling: str, path: str, limits: tuple, time_factor: float, smoothing: float):
    """``(start, positions (K, 3), durations or None, TOPP-RA limits or None)``, every argument checked (named,
    with its range) before any IK."""
    if not model.pin_model.existFrame(frame):
        raise InvalidParameter(f"frame {frame!r} is not a frame of model {model.name!r}")
    q0 = as_vector("start", start, model.n)
    lo, hi = model.lower_limits, model.upper_limits
    if lo.shape == q0.shape:  # the IK keeps the path within the file's ranges: a start outside them has no path
        out = [j for j in range(model.n) if not lo[j] <= q0[j] <= hi[j]]
        if out:
            j = out[0]
            degrees = (" (were the angles given in degrees? positions are in radians)" if abs(q0[j]) > 2 * np.pi
                       else "")
            raise InvalidParameter(
                f"start[{j}] = {q0[j]:.6g} rad is outside joint {j + 1}'s range [{lo[j]:.6g}, {hi[j]:.6g}] rad "
                f"(the file's limits, which the inverse kinematics keeps to); give a start within them"
                + (f" ({len(out) - 1} more joint{'s' if len(out) > 2 else ''} outside)" if len(out) > 1 else "")
                + degrees)
    P = np.atleast_2d(np.asarray(positions, dtype=float))
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 1 or not np.all(np.isfinite(P)):
        raise InvalidParameter(f"positions must be finite rows [x, y, z] (m), at least one, got shape {P.shape}")
    origin, reach = frame_reach(model, frame)
    far = np.linalg.norm(P - origin, axis=1) > reach
    if far.any():
        k = int(np.argmax(far))
        raise InvalidParameter(
            f"positions[{k}] = {np.round(P[k], 4).tolist()} m is {np.linalg.norm(P[k] - origin):.4g} m from the "
            f"first joint that carries {frame!r}, beyond the frame's reach from there ({reach:.4g} m, the lengths "
            f"of the links between them summed); give waypoints within it (in metres, in the world frame)")
    if time_scaling not in ("given", "toppra") or path not in ("line", "joint"):
        raise InvalidParameter(f"time_scaling must be 'given' or 'toppra' and path 'line' or 'joint', got "
                               f"{time_scaling!r} and {path!r}")
    m = model.pin_model
    carrying = sum(1 for j in m.supports[m.frames[m.getFrameId(frame)].parentJoint] if j > 0)
    if orientation and carrying < 6:
        raise InvalidParameter(f"orientation: {carrying} joints carry the frame {frame!r}, too few to hold its "
                               f"orientation as well as its position (6 are needed); set orientation = false "
                               f"(the position alone is followed)")
    if time_scaling == "toppra":
        if not (time_factor >= 1.0 and smoothing > 0):
            raise InvalidParameter(f"time_factor must be >= 1 and smoothing > 0 s, got {time_factor!r} and "
                                   f"{smoothing!r}")
        return q0, P, None, _checked_limits(model, *limits)
    if durations is None:
        raise InvalidParameter("durations: required with time_scaling = 'given' (one per segment, s)")
    D = as_vector("durations", durations, P.shape[0])
    if np.any(~(D > 0)):
        raise InvalidParameter(f"durations must all be > 0 s, got {D.tolist()}")
    return q0, P, D, None


def cartesian_trajectory(model: RobotModel, start, positions, *, frame: str | None = None, orientations=None,
                         orientation: bool = True, durations=None, time_scaling: str = "given",
                         path: str = "line", velocity_limits=None, acceleration_limits=None, torque_limits=None,
                         time_factor: float = 1.0, smoothing: float = 0.05, spacing: float = 0.01,
                         path_tolerance: float = 1e-4) -> CartesianTrajectory:
    """The joint trajectory that moves ``frame`` from its pose at ``start`` through ``positions`` (module
    docstring).

    Parameters
    ----------
    model : RobotModel
        The arm (its nominal kinematics and, for TOPP-RA's torque limits, its dynamics).
    start : (n,) array
        The configuration the motion starts from (rad); the frame's pose there is the first waypoint.
    positions : (K, 3) array
        The waypoints after it (m, world).
    frame : str or None
        The frame moved (default: the model's ``tip_frame``).
    orientations, orientation : (K, 4) array or None, bool
        Quaternions ``[w, x, y, z]`` of the frame at each waypoint (``None``: the start's held); with
        ``orientation=False`` it is left free (position-only IK).
    durations, time_scaling : (K,) array or None, {"given", "toppra"}
        Each segment's time (s), with ``"given"``; or TOPP-RA's time-optimal timing made smooth, slowed by
        ``time_factor`` (``>= 1``), the bump ``smoothing`` seconds wide.
    path : {"line", "joint"}
        A straight line of the frame between waypoints, or of the joints.
    velocity_limits, acceleration_limits, torque_limits : (n,) arrays or None
        TOPP-RA's limits (rad/s, rad/s², N·m); the file's velocity and torque limits by default.
    spacing, path_tolerance : float
        The IK samples' largest spacing along a line (m); the largest distance of the joint path's frame from
        the line between samples (m), and of its rotation from the line's (rad, when followed).

    Examples
    --------
    >>> from robosmc.models import load
    >>> arm = load("lkc3")
    >>> traj = cartesian_trajectory(arm, [0.2, 0.3, 0.5], [[0.35, 0.1, 0.2]], durations=[1.0], orientation=False)
    >>> from robosmc.design.tool_tip import ToolFrame
    >>> bool(np.allclose(ToolFrame(arm).position(traj.evaluate(1.0)[0]), [0.35, 0.1, 0.2], atol=1e-8))
    True
    """
    frame = model.tip_frame if frame is None else frame
    q0, P, D, limits = _checked_request(model, frame, start, positions, orientation, durations, time_scaling, path,
                                        (velocity_limits, acceleration_limits, torque_limits), time_factor,
                                        smoothing)
    ik = _IK(model, frame, q0, orientation)
    home = ik.pose()
    poses = _poses(home, P, orientations)
    paths, laws, optimal, q_a = [], [], [], q0
    for k in range(P.shape[0]):
        jp = _segment(ik, poses[k], poses[k + 1], q_a, line=path == "line", spacing=spacing,
                      tolerance=path_tolerance, where=f"positions[{k}]")
        paths.append(jp)
        q_a = jp.q[-1]
        law, best = (TimeLaw(float(D[k])), None) if limits is None else _optimal_law(jp, limits, smoothing,
                                                                                     time_factor)
        laws.append(law)
        optimal += [] if best is None else [best]
    return CartesianTrajectory(tuple(paths), tuple(laws), frame, np.vstack([home.translation, P]),
                               tuple(optimal) if optimal else None, line=path == "line")
