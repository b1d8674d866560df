"""Desired joint trajectories ``q_d(t)`` with their derivatives.

Every trajectory is an immutable value with ``n`` joints and a
``duration``, and is vectorised: ``evaluate(t)`` returns ``(q_d, q̇_d, q̈_d)``,
each of shape ``(n,)`` for a scalar ``t`` and ``(N, n)`` for ``t`` of shape
``(N,)`` (time first). ``jerk(t)`` gives the third derivative. Outside
``[0, duration]`` a stop-to-stop trajectory holds its end points.

Examples
--------
>>> import numpy as np
>>> from robosmc.trajectories import lkc_trajectory
>>> traj = lkc_trajectory()
>>> q, qd, qdd = traj.evaluate(np.array([0.0, 1.0, 2.0]))
>>> q.shape
(3, 3)
>>> bool(np.allclose(q[-1], [-0.1, 0.3, 0.65]))
True
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from .errors import InvalidParameter, as_vector, check_positive

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


def _shape(t, cols: np.ndarray) -> np.ndarray:
    return cols if np.ndim(t) else cols[0]


class Trajectory(ABC):
    """Interface: ``n``, ``duration``, ``evaluate(t)``, ``jerk(t)``.

    Subclasses implement ``_derivs(t)``: the position and its first four
    derivatives, each ``(N, n)`` for ``t`` of shape ``(N,)``.
    """

    n: int
    duration: float

    @abstractmethod
    def _derivs(self, t) -> tuple[np.ndarray, ...]:
        """``q_d`` and its first four derivatives, time-first."""

    def evaluate(self, t) -> Triple:
        """``(q_d, q̇_d, q̈_d)`` at ``t`` (scalar or shape ``(N,)``)."""
        if isinstance(t, float) or not np.ndim(t):
            return self._at(float(t))
        q, qd, qdd = self._derivs(t)[:3]
        return q, qd, qdd

    def _at(self, t: float) -> Triple:
        """``evaluate`` at one time: the scalar fast path (a controller's 1 kHz call). Every trajectory type
        overrides it with the same formula on floats, tested equal to the vectorised form."""
        q, qd, qdd = self._derivs(t)[:3]
        return q[0], qd[0], qdd[0]

    def _derivatives_at(self, t: float) -> np.ndarray:
        """``q_d`` and its first four derivatives at one time, shape ``(5, n)``."""
        return np.array([d[0] for d in self._derivs(t)])

    def jerk(self, t) -> np.ndarray:
        """Third derivative of ``q_d`` at ``t``."""
        return _shape(t, self._derivs(t)[3])

    def snap(self, t) -> np.ndarray:
        """Fourth derivative of ``q_d`` at ``t``."""
        return _shape(t, self._derivs(t)[4])

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """``[q_d, q̇_d, ..., q_d^(order)]`` at a scalar ``t``, shape ``(order + 1, n)``, order <= 4."""
        if not 0 <= order <= 4:
            raise InvalidParameter(f"order must be in 0..4 (derivatives up to the fourth are provided), got "
                                   f"{order}")
        return self._derivatives_at(float(t))[: order + 1]

    def position(self, t) -> np.ndarray:
        return self.evaluate(t)[0]


@dataclass(frozen=True)
class _StopToStop(Trajectory):
    """``q = q_start + (q_end - q_start) σ(t/T)``, σ(0)=0, σ(1)=1, held outside."""

    q_start: tuple[float, ...]
    q_end: tuple[float, ...]
    duration: float
    _a: np.ndarray = field(init=False, repr=False, compare=False)
    _d: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = as_vector("q_start", self.q_start)
        b = as_vector("q_end", self.q_end)
        if a.shape != b.shape:
            raise InvalidParameter(f"q_end has shape {b.shape}, expected {a.shape} like q_start")
        check_positive("duration", self.duration)
        object.__setattr__(self, "q_start", tuple(a))
        object.__setattr__(self, "q_end", tuple(b))
        object.__setattr__(self, "duration", float(self.duration))
        object.__setattr__(self, "_a", a.copy())
        object.__setattr__(self, "_d", b - a)

    @property
    def n(self) -> int:
        return len(self.q_start)

    def _profile(self, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """σ(u) and its first four derivatives with respect to u."""
        raise TypeError("use Cycloidal or Quintic")

    def _at(self, t: float) -> Triple:
        T, a, d = self.duration, self._a, self._d
        u = t / T
        if u <= 0.0 or u >= 1.0:
            z = np.zeros(a.size)
            return (a.copy() if u <= 0.0 else a + d), z, z.copy()
        s0, s1, s2 = self._profile3(u)
        out = np.array((s0, s1 / T, s2 / (T * T)))[:, None] * d
        out[0] += a
        return out[0], out[1], out[2]

    def _profile3(self, u: float) -> tuple[float, float, float]:
        """σ, σ', σ'' at one float ``u`` (the scalar path's profile)."""
        return self._profile(u)[:3]

    def _derivatives_at(self, t: float) -> np.ndarray:
        T, a, d = self.duration, self._a, self._d
        u = min(max(t / T, 0.0), 1.0)
        inside = 1.0 if 0.0 <= t <= T else 0.0
        sig = self._profile(u)
        out = np.outer([sig[0]] + [inside * sig[k] / T**k for k in range(1, 5)], d)
        out[0] += a
        return out

    def _derivs(self, t) -> tuple[np.ndarray, ...]:
        T = self.duration
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        u = np.clip(tt / T, 0.0, 1.0)
        inside = ((tt >= 0) & (tt <= T)).astype(float)
        s0, s1, s2, s3, s4 = self._profile(u)
        a = np.array(self.q_start)
        d = np.array(self.q_end) - a
        q = a + np.outer(s0, d)
        return (q,) + tuple(np.outer(inside * sk / T**k, d) for k, sk in enumerate((s1, s2, s3, s4), start=1))


@dataclass(frozen=True)
class Cycloidal(_StopToStop):
    """Cycloidal stop-to-stop motion of LKC section 4.

    ``q_d(t) = q_i + (q_f - q_i) (t/T - sin(2πt/T)/(2π))``; with ``T = 2 s``
    this is the paper's ``t/2 - sin(πt)/(2π)``. Velocity and acceleration
    are zero at both ends; the jerk is not (it jumps at ``t = 0`` and ``T``).

    Parameters
    ----------
    q_start, q_end : tuple of float
        Rest positions (rad).
    duration : float
        Motion time (s).
    """

    def _profile3(self, u: float) -> tuple[float, float, float]:
        w = 2 * math.pi
        s, c = math.sin(w * u), math.cos(w * u)
        return u - s / w, 1 - c, w * s

    def _profile(self, u):
        w = 2 * np.pi
        return (u - np.sin(w * u) / w, 1 - np.cos(w * u), w * np.sin(w * u), w**2 * np.cos(w * u),
                -(w**3) * np.sin(w * u))


@dataclass(frozen=True)
class Quintic(_StopToStop):
    """Quintic stop-to-stop motion, ``σ = 10u³ - 15u⁴ + 6u⁵``: rest-to-rest with zero end accelerations.

    Parameters
    ----------
    q_start, q_end : tuple of float
        Rest positions (rad).
    duration : float
        Motion time (s).
    """

    def _profile3(self, u: float) -> tuple[float, float, float]:
        u2 = u * u
        return u2 * u * (10.0 + u * (6.0 * u - 15.0)), 30.0 * u2 * (1.0 + u * (u - 2.0)), 60.0 * u * (1.0 + u * (
            2.0 * u - 3.0))

    def _profile(self, u):
        return (
            10 * u**3 - 15 * u**4 + 6 * u**5,
            30 * u**2 - 60 * u**3 + 30 * u**4,
            60 * u - 180 * u**2 + 120 * u**3,
            60 - 360 * u + 360 * u**2,
            -360 + 720 * u,
        )


@dataclass(frozen=True)
class Sinusoid(Trajectory):
    """``q_d(t) = offset + amplitude sin(2π frequency t + phase)``, per joint.

    Parameters
    ----------
    offset, amplitude, phase : sequence of float
        Per joint (rad, rad, rad).
    frequency : sequence of float
        Per joint (Hz), ``>= 0``.
    duration : float
        Nominal length (s) used by simulations.
    period : float or None
        The motion's period (s), when it repeats: every frequency a whole multiple of ``1 / period`` (checked).
        What a cyclic suction table needs (``SuctionController(..., cyclic=True)``).
    """

    offset: tuple[float, ...]
    amplitude: tuple[float, ...]
    frequency: tuple[float, ...]
    phase: tuple[float, ...] | None = None
    duration: float = 1.0
    period: float | None = None
    _o: np.ndarray = field(init=False, repr=False, compare=False)
    _A: np.ndarray = field(init=False, repr=False, compare=False)
    _w: np.ndarray = field(init=False, repr=False, compare=False)
    _p: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        o = as_vector("offset", self.offset)
        n = o.shape[0]
        A = as_vector("amplitude", self.amplitude, n)
        f = as_vector("frequency", self.frequency, n)
        if np.any(f < 0):
            raise InvalidParameter(f"frequency must be >= 0 Hz, got {f.tolist()}")
        p = as_vector("phase", 0.0 if self.phase is None else self.phase, n)
        check_positive("duration", self.duration)
        for k, v in (("offset", o), ("amplitude", A), ("frequency", f), ("phase", p)):
            object.__setattr__(self, k, tuple(v))
        object.__setattr__(self, "duration", float(self.duration))
        if self.period is not None:
            P = check_positive("period", self.period)
            cycles = f * P
            if np.any(np.abs(cycles - np.round(cycles)) > 1e-9 * np.maximum(cycles, 1.0)):
                raise InvalidParameter(f"period {P!r} s: every frequency must make whole cycles in it, got "
                                       f"frequency x period = {cycles.tolist()}")
            object.__setattr__(self, "period", float(P))
        for k, v in (("_o", o), ("_A", A), ("_w", 2 * np.pi * f), ("_p", p)):
            object.__setattr__(self, k, np.array(v, dtype=float))

    @property
    def n(self) -> int:
        return len(self.offset)

    def _at(self, t: float) -> Triple:
        w = self._w
        arg = w * t + self._p
        s, c = np.sin(arg), np.cos(arg)
        Aw = self._A * w
        return self._o + self._A * s, Aw * c, -(Aw * w) * s

    def _derivatives_at(self, t: float) -> np.ndarray:
        return np.array([d[0] for d in self._derivs(t)])

    def _derivs(self, t):
        tt = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        w = 2 * np.pi * np.array(self.frequency)
        A = np.array(self.amplitude)
        arg = w * tt + np.array(self.phase)
        s, c = np.sin(arg), np.cos(arg)
        return np.array(self.offset) + A * s, A * w * c, -A * w**2 * s, -A * w**3 * c, A * w**4 * s


@dataclass(frozen=True)
class Sequence(Trajectory):
    """Stop-to-stop segments through ``waypoints``, one ``durations[k]`` each.

    Each segment is quintic (``profile="quintic"``) or cycloidal; the arm
    rests at every waypoint, so the pieces join with continuous position,
    velocity and acceleration (the jerk jumps there).

    Parameters
    ----------
    waypoints : array_like, shape (K + 1, n)
    durations : array_like, shape (K,)
        Positive segment durations (s). A segment between two equal
        waypoints is a dwell.
    profile : {"quintic", "cycloidal"}
        The stop-to-stop profile of every segment.
    """

    waypoints: tuple[tuple[float, ...], ...]
    durations: tuple[float, ...]
    profile: str = "quintic"
    _segments: tuple = field(init=False, repr=False, compare=False)
    _starts: np.ndarray = field(init=False, repr=False, compare=False)
    _start_list: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        W = np.array(self.waypoints, dtype=float)
        if W.ndim != 2 or W.shape[0] < 2:
            raise InvalidParameter(f"waypoints has shape {W.shape}, expected (K + 1, n) with K >= 1")
        d = as_vector("durations", self.durations, W.shape[0] - 1)
        if np.any(d <= 0):
            raise InvalidParameter(f"durations must all be > 0 s, got {d.tolist()}")
        kinds = {"quintic": Quintic, "cycloidal": Cycloidal}
        if self.profile not in kinds:
            raise InvalidParameter(f"profile must be one of {sorted(kinds)}, got {self.profile!r}")
        segs = tuple(kinds[self.profile](tuple(W[k]), tuple(W[k + 1]), float(d[k])) for k in range(len(d)))
        object.__setattr__(self, "waypoints", tuple(tuple(w) for w in W))
        object.__setattr__(self, "durations", tuple(d))
        object.__setattr__(self, "_segments", segs)
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(d)]))
        object.__setattr__(self, "_start_list", self._starts.tolist())

    @property
    def n(self) -> int:
        return len(self.waypoints[0])

    @property
    def duration(self) -> float:  # type: ignore[override]
        return float(self._starts[-1])

    def _segment(self, t: float) -> int:
        return min(max(bisect_right(self._start_list, t) - 1, 0), len(self._segments) - 1)

    def _at(self, t: float) -> Triple:
        k = self._segment(t)
        return self._segments[k]._at(t - self._start_list[k])

    def _derivatives_at(self, t: float) -> np.ndarray:
        k = self._segment(t)
        return self._segments[k]._derivatives_at(t - self._start_list[k])

    def _derivs(self, t):
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self._starts, tt, side="right") - 1, 0, len(self._segments) - 1)
        out = [np.empty((tt.size, self.n)) for _ in range(5)]
        for i, seg in enumerate(self._segments):
            sel = k == i
            if np.any(sel):
                parts = seg._derivs(tt[sel] - self._starts[i])
                for o, p in zip(out, parts):
                    o[sel] = p
        return out


def lkc_trajectory() -> Cycloidal:
    """The 2-s trajectory of LKC section 4 (docs/theory.md §4).

    ``q_i = [0.4, -0.1, 0.2]``, ``q_f = [-0.1, 0.3, 0.65]`` rad.
    """
    return Cycloidal(q_start=(0.4, -0.1, 0.2), q_end=(-0.1, 0.3, 0.65), duration=2.0)


@dataclass(frozen=True)
class StateTrajectory(Trajectory):
    """The desired state ``X_d = [x_d, ẋ_d, ..., x_d^(n-1)]`` of n-th order channels.

    For systems ``x_j^(n_j) = f_j + b_j u_j + d_j`` (S85 §2) the simulator
    records the whole state; this wraps one single-joint trajectory per
    channel and presents ``X_d`` (length ``Σ n_j``) as positions, so that
    ``q - q_d`` in a result is the error vector ``X̃`` ordered by channel
    and derivative order.

    Parameters
    ----------
    channels : tuple of Trajectory
        One trajectory with ``n == 1`` per channel.
    orders : tuple of int
        ``n_j`` per channel, each in 1..3 (``evaluate`` needs derivatives up
        to ``n_j + 1`` and the trajectories provide four).
    """

    channels: tuple
    orders: tuple[int, ...]

    def __post_init__(self) -> None:
        chans, orders = tuple(self.channels), tuple(int(o) for o in self.orders)
        if len(chans) != len(orders) or not chans:
            raise InvalidParameter(f"channels ({len(chans)}) and orders ({len(orders)}) must have the same, "
                                   "non-zero length")
        for j, (c, o) in enumerate(zip(chans, orders)):
            if not isinstance(c, Trajectory) or c.n != 1:
                raise InvalidParameter(f"channels[{j}] must be a one-joint Trajectory")
            if not 1 <= o <= 3:
                raise InvalidParameter(f"orders[{j}] must be in 1..3, got {o}")
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "orders", orders)

    @property
    def n(self) -> int:
        return sum(self.orders)

    @property
    def duration(self) -> float:  # type: ignore[override]
        return max(c.duration for c in self.channels)

    def _derivs(self, t):
        per = [c._derivs(t) for c in self.channels]  # 5 arrays (N, 1) each
        out = []
        for k in range(3):  # X_d and its first two derivatives
            cols = [per[j][k + i][:, 0] for j, o in enumerate(self.orders) for i in range(o)]
            out.append(np.column_stack(cols))
        return tuple(out)

    def _at(self, t: float) -> Triple:
        per = [c._derivatives_at(t)[:, 0] for c in self.channels]  # (5,) each
        return tuple(np.array([x for d, o in zip(per, self.orders) for x in d[k : k + o]]) for k in range(3))

    def jerk(self, t) -> np.ndarray:
        """Not provided: it would need derivatives of ``x_d`` beyond the fourth."""
        raise InvalidParameter("a StateTrajectory provides X_d and its first two derivatives only")

    snap = jerk
