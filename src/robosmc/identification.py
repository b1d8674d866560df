"""Declare from data: the smallest declaration that provably encloses logged motions (docs/theory.md §5.4).

A log is what a torque-controlled arm's driver records: times ``t_k``
(s), positions ``q_k`` (rad), velocities ``q̇_k`` (rad/s) and the torque
``τ_k`` (N·m) the actuators held from ``t_k`` to ``t_{k+1}`` (its last row's
torque is not used). Every interval between two samples (or ``window``
samples apart) gives, per joint, the strip the on-line estimator uses
(:mod:`robosmc.estimation`): with the prior declaration ``θ = θ̂_0 + D x``,
``|x_d| <= 1``,

    L_i <= (A x)_i <= U_i,   A x + c = Y(q_m, q̇_m, ā) θ (the midpoint rule),

widened for what the measurement does not know. With ``|q - q_meas| <=
δq``, ``|q̇ - q̇_meas| <= δv`` and ``|τ - τ_meas| <= δτ`` per joint (a
:class:`MeasurementBounds`), each strip is widened by

- ``δτ_i`` (the torque);
- ``Σ_j M⁺_ij 2 δv_j / T``: the mean acceleration ``ā`` is known to
  ``2 δv / T``, and it enters through the mass matrix, whose entries are
  bounded over the whole prior box at ``q_m`` exactly (``M⁺_ij = |c_ij| +
  Σ_d |a_ijd|``, the columns of ``R`` being linear in ``x``);
- ``2 (Σ_j |∂τ_i/∂q_j| δq_j + |∂τ_i/∂q̇_j| δv_j)``: the midpoint's own
  error, to first order at the prior's nominal, doubled (theory §5.4 says
  why a factor 2 and when it does not suffice);

and the velocity hull that encloses the friction grows by ``δv``.

A :class:`FrictionFamily` identifies friction too: per joint, ``b q̇ +
F_c tanh(q̇ / v_s)`` with ``b ∈ [0, b_max]``, ``F_c ∈ [0, F_max]``, two
more directions each. The mean of ``b q̇`` over an interval is exactly
``b (q_1 - q_0) / T``; the Coulomb term's mean lies between ``tanh`` at
the ends of the velocity hull (its middle is used, the rest is slack).

:func:`identify` tightens the prior box by every strip (interval
constraint propagation to a fixed point, then a linear program over the
most informative strips: both are outer bounds, so their intersection is
too) and returns the box of every ``x`` consistent with every log; a
direction that shrinks by less than ``min_shrink`` is not identified and
keeps its prior width. :func:`check` reports whether a declaration encloses
logs, the first contradicted interval and the smallest enlargement per part
that would enclose them.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import InvalidParameter, RobosmcError, as_vector
from .estimation import ROUNDING, interval_load, midpoint_rows, parameter_blocks, shrunk_to, tighten
from .uncertainty import COMPONENTS, PARAMETER_NAMES, ModelUncertainty, NominalFriction

__all__ = ["LOG_SUFFIXES", "Conformance", "FrictionFamily", "Identification", "Log", "LogRefused",
           "MeasurementBounds", "Strips", "check", "identify", "read_log", "strips_of", "windows_for"]

#: the file formats a log can have
LOG_SUFFIXES = (".csv", ".npz", ".parquet")
#: samples per chunk of the sanity checks (a velocity noise averages out over one)
SANITY_CHUNK = 20
#: a direction narrowed by less than this share of its prior width is reported as not identified
MIN_SHRINK = 0.05
#: the windows (samples per interval) a noisy log is read with by default
NOISY_WINDOWS = (2, 5, 10)
#: the strips the linear programs polish the box with (theory §5.4: a subset is still an outer bound)
LP_ROWS = 6000
#: what each linear program's end is widened by (in x, whose prior range is [-1, 1]): HiGHS accepts a strip
#: violated by its feasibility tolerance, 1e-7 N·m, which is ~2e-6 in x on a strip of 0.05 N·m per unit of x
#: (the LKC arm's link 1); 1e-5 keeps its optimum outside that
LP_PAD = 1e-5


class LogRefused(RobosmcError, ValueError):
    """A log that cannot be what it says it is (timing, units, sign), or that contradicts the prior."""


# ----- logs ------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Log:
    """One logged motion (module docstring): ``t`` (N,) s, ``q`` (N, n) rad, ``qd`` (N, n) rad/s, ``tau`` (N, n)
    N·m held from ``t[k]`` to ``t[k + 1]``; immutable.

    Examples
    --------
    >>> log = Log([0.0, 1e-3, 2e-3], [[0.0], [1e-6], [4e-6]], [[0.0], [2e-3], [4e-3]], [[0.1], [0.1], [0.1]])
    >>> log.n, log.duration
    (1, 0.002)
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    name: str = "log"

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise InvalidParameter(f"{self.name}: t must be a 1-D array of at least 2 times (s), got shape "
                                   f"{t.shape}")
        arrays = {"t": t}
        for key in ("q", "qd", "tau"):
            a = np.asarray(getattr(self, key), dtype=float)
            a = a[:, None] if a.ndim == 1 else a
            if a.ndim != 2 or a.shape[0] != t.size:
                raise InvalidParameter(f"{self.name}: {key} must have one row per time ({t.size}), got shape "
                                       f"{a.shape}")
            arrays[key] = a
        if len({arrays[k].shape[1] for k in ("q", "qd", "tau")}) != 1:
            raise InvalidParameter(f"{self.name}: q, qd and tau must have as many columns (joints), got "
                                   f"{[arrays[k].shape[1] for k in ('q', 'qd', 'tau')]}")
        for key, a in arrays.items():
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                row = int(bad[0][0])
                raise LogRefused(f"{self.name}: {key} is not finite at row {row} (t = {t[row]:g} s)")
            a.flags.writeable = False
            object.__setattr__(self, key, a)
        step = np.diff(t)
        if np.any(step <= 0):
            k = int(np.argmax(step <= 0))
            raise LogRefused(f"{self.name}: time must increase from row to row; row {k + 1} has t = "
                             f"{t[k + 1]:g} s after {t[k]:g} s")

    @property
    def n(self) -> int:
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def save(self, path: str | Path) -> Path:
        """Write the log as CSV, NPZ or Parquet (by ``path``'s suffix; :func:`read_log` reads it back)."""
        path = Path(path)
        if path.suffix == ".npz":
            np.savez_compressed(path, t=self.t, q=self.q, qd=self.qd, tau=self.tau)
            return path
        cols = log_columns(self.n)
        data = np.column_stack([self.t, self.q, self.qd, self.tau])
        if path.suffix == ".csv":
            with open(path, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(cols)
                w.writerows(data.tolist())
            return path
        if path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq
            pq.write_table(pa.table({c: data[:, k] for k, c in enumerate(cols)}), path)
            return path
        raise InvalidParameter(f"a log's file must end in one of {LOG_SUFFIXES}, got {path.name!r}")


def log_columns(n: int) -> list[str]:
    """A CSV or Parquet log's columns: ``t`` (s), ``q1..qn`` (rad), ``qd1..qdn`` (rad/s), ``tau1..taun`` (N·m)."""
    return ["t"] + [f"{k}{j + 1}" for k in ("q", "qd", "tau") for j in range(n)]


def read_log(path: str | Path) -> Log:
    """A :class:`Log` from a CSV or Parquet file (columns :func:`log_columns`, any order) or an NPZ file (arrays
    ``t``, ``q``, ``qd``, ``tau``).

    Parameters
    ----------
    path : str or Path
        The file; its suffix says its format (:data:`LOG_SUFFIXES`).
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidParameter(f"log {str(path)!r} does not exist")
    if path.suffix == ".npz":
        with np.load(path) as z:
            missing = [k for k in ("t", "q", "qd", "tau") if k not in z.files]
            if missing:
                raise LogRefused(f"{path.name}: an NPZ log needs the arrays t, q, qd, tau; missing {missing}")
            return Log(z["t"], z["q"], z["qd"], z["tau"], name=path.name)
    if path.suffix == ".csv":
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if len(rows) < 3:
            raise LogRefused(f"{path.name}: a CSV log needs a header and at least 2 rows")
        header = [h.strip() for h in rows[0]]
        try:
            values = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
        except ValueError as exc:
            raise LogRefused(f"{path.name}: every value must be a number ({exc})") from None
        table = {h: values[:, k] for k, h in enumerate(header)}
    elif path.suffix == ".parquet":
        import pyarrow.parquet as pq
        t = pq.read_table(path)
        table = {c: t.column(c).to_numpy().astype(float) for c in t.column_names}
        header = t.column_names
    else:
        raise InvalidParameter(f"a log's file must end in one of {LOG_SUFFIXES}, got {path.name!r}")
    n = sum(1 for h in header if h.startswith("q") and h[1:].isdigit())
    want = log_columns(n)
    missing = [c for c in want if c not in table]
    if n == 0 or missing:
        raise LogRefused(f"{path.name}: a log's columns are {', '.join(log_columns(2))}... (t in s, q in rad, "
                         f"qd in rad/s, tau in N·m); missing {missing or want}")
    stack = [np.column_stack([table[f"{k}{j + 1}"] for j in range(n)]) for k in ("q", "qd", "tau")]
    return Log(table["t"], *stack, name=path.name)


# ----- what the measurement and the friction are declared to be -------------------
@dataclass(frozen=True)
class MeasurementBounds:
    """Bounds on the measurement errors, per joint: ``|q - q_meas| <= position`` (rad: the encoder's
    resolution), ``|q̇ - q̇_meas| <= velocity`` (rad/s), ``|τ - τ_meas| <= torque`` (N·m)."""

    position: np.ndarray | float = 0.0
    velocity: np.ndarray | float = 0.0
    torque: np.ndarray | float = 0.0

    def per_joint(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = []
        for key in ("position", "velocity", "torque"):
            v = as_vector(key, getattr(self, key), n)
            if np.any(v < 0):
                raise InvalidParameter(f"the {key} bound must be >= 0 per joint, got {v.tolist()}")
            out.append(v)
        return tuple(out)


@dataclass(frozen=True)
class FrictionFamily:
    """The friction to identify, per joint: ``b q̇ + F_c tanh(q̇ / v_s)``, ``b ∈ [0, viscous_max]`` (N·m·s/rad),
    ``F_c ∈ [0, coulomb_max]`` (N·m), ``v_s = velocity_scale`` (rad/s)."""

    viscous_max: np.ndarray | float
    coulomb_max: np.ndarray | float
    velocity_scale: float = 0.01

    def per_joint(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        b, F = as_vector("viscous_max", self.viscous_max, n), as_vector("coulomb_max", self.coulomb_max, n)
        if np.any(b < 0) or np.any(F < 0):
            raise InvalidParameter(f"viscous_max and coulomb_max must be >= 0 per joint, got {b.tolist()}, "
                                   f"{F.tolist()}")
        if not (np.isfinite(self.velocity_scale) and self.velocity_scale > 0):
            raise InvalidParameter(f"velocity_scale must be > 0 rad/s, got {self.velocity_scale!r}")
        return b, F

    def labels(self, n: int) -> list[str]:
        return [f"viscous {j + 1}" for j in range(n)] + [f"coulomb {j + 1}" for j in range(n)]


# ----- the strips of logs -----------------------------------------------------
@dataclass(frozen=True, eq=False)
class Strips:
    """``L <= A x <= U``, one row per interval and joint, with where each comes from (``log``, ``time`` of the
    interval's start, ``joint``, 0-based); ``skipped``: intervals whose mean acceleration exceeded the premise."""

    A: np.ndarray
    L: np.ndarray
    U: np.ndarray
    log: np.ndarray
    time: np.ndarray
    joint: np.ndarray
    skipped: int = 0

    def ranges(self, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        """``(min, max)`` of ``A x`` over the box ``[lo, hi]``, per row."""
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        centre, spread = self.A @ mid, np.abs(self.A) @ half
        return centre - spread, centre + spread

    def excess(self, lo, hi) -> np.ndarray:
        """Per row, by how much (N·m) the strip misses every ``A x`` of the box: 0 where they meet (within the
        rounding slack :func:`~robosmc.estimation.tighten` allows its sums)."""
        smin, smax = self.ranges(lo, hi)
        slack = ROUNDING * (np.abs(smin) + np.abs(smax) + np.abs(self.L) + np.abs(self.U)) + 1e-12
        return np.maximum(np.maximum(self.L - smax, smin - self.U) - slack, 0.0)

    def margin(self, lo, hi) -> np.ndarray:
        """Per row, how far (N·m) the strip is from missing the box: ``min(U - min A x, max A x - L)`` (negative:
        by how much it misses)."""
        smin, smax = self.ranges(lo, hi)
        return np.minimum(self.U - smin, smax - self.L)


def _mass_bound(model, blocks, q, n: int, eye: np.ndarray) -> np.ndarray:
    """``M⁺`` (n, n): ``|R_ij(q)|`` bounded over the whole box; column ``j`` of ``R`` is ``(Y(q, 0, e_j) - Y(q, 0,
    0)) θ`` plus the armature's, linear in ``x``."""
    D_links, D_arm, th_links, th_arm = blocks
    pm, data = model.pin_model, model.data
    Yg = pin.computeJointTorqueRegressor(pm, data, q, eye[0] * 0, eye[0] * 0).copy()
    Ys = np.stack([pin.computeJointTorqueRegressor(pm, data, q, eye[0] * 0, eye[j]) for j in range(n)]) - Yg
    c = Ys @ th_links + eye * th_arm[:, None]  # c[j, i] = R_ij at the centre
    a = (Ys.reshape(n * n, -1) @ D_links).reshape(n, n, -1) + eye[:, :, None] * D_arm[:, None, :]
    return (np.abs(c) + np.abs(a).sum(axis=2)).T


def strips_of(prior: ModelUncertainty, log: Log, bounds: MeasurementBounds | None = None,
              friction: FrictionFamily | None = None, *, acceleration_max=None, window: int = 1,
              discretisation=None, index: int = 0) -> Strips:
    """The strips of one log under the prior (module docstring).

    Parameters
    ----------
    prior : ModelUncertainty
        The directions and their prior box; its friction and disturbance bounds are part of every strip.
    log : Log
        With as many joints as the prior.
    bounds : MeasurementBounds or None
        The measurement's error bounds (default: exact).
    friction : FrictionFamily or None
        Identify friction too (the prior must then model none: no file friction, no viscous or Coulomb bound).
    acceleration_max : float, (n,) array or None
        ``a`` (rad/s²): a bound on ``|q̈|`` inside an interval (the tent enclosing the velocities, as the
        on-line estimator's); default twice the largest mean acceleration the log shows, plus its noise.
    window : int
        Samples per interval (``>= 1``): the velocity noise's share of ``ā`` falls as ``1 / window``.
    discretisation : float, (n,) array or None
        ``ε`` (N·m) of the midpoint rule; default the estimator's ``(T / 1 ms)² (1e-3 |τ̄| + 1e-3)``.
    index : int
        The log's number, recorded per row.
    """
    n = prior.n
    if log.n != n:
        raise InvalidParameter(f"{log.name} has {log.n} joints, the declaration {n}")
    if not (isinstance(window, (int, np.integer)) and window >= 1):
        raise InvalidParameter(f"window must be a whole number of samples >= 1, got {window!r}")
    dq, dv, dtau = (bounds or MeasurementBounds()).per_joint(n)
    if friction is not None and (prior.friction.active or np.any(prior.viscous > 0) or np.any(prior.coulomb > 0)):
        raise InvalidParameter("identifying friction needs a prior that models none: file_friction = false and "
                               "viscous = coulomb = 0 (the family's own bounds replace them)")
    ends = np.arange(0, log.t.size, window)
    T = np.diff(log.t[ends])[:, None]
    q0, q1, v0, v1 = log.q[ends[:-1]], log.q[ends[1:]], log.qd[ends[:-1]], log.qd[ends[1:]]
    if acceleration_max is None:
        a = 2 * (np.abs(v1 - v0) / T).max(axis=0) + 4 * dv / T.min() + 1e-9
    else:
        a = as_vector("acceleration_max", acceleration_max, n)
        if np.any(a <= 0):
            raise InvalidParameter(f"acceleration_max must be > 0 rad/s^2 per joint, got {a.tolist()}")
    keep = np.all(np.abs(v1 - v0) <= a * T + 2 * dv, axis=1)
    if not keep.any():
        raise LogRefused(f"{log.name}: no interval meets the premise |q̇1 - q̇0| <= acceleration_max T")
    tau = held_torque(log, ends)
    T, q0, q1, v0, v1, tau = (x[keep] for x in (T, q0, q1, v0, v1, tau))
    K = T.shape[0]
    eps = discretisation if discretisation is not None else (T / 1e-3) ** 2 * (1e-3 * np.abs(tau) + 1e-3)
    A, c, noise = _midpoint_strips(prior, q0, q1, v0, v1, T, dq, dv)
    slack = dtau + eps + noise
    reach = a * T + 2 * dv
    F_lo, F_hi = interval_load.py_func(v0, v1, reach, prior.torque_terms)
    if friction is not None:
        A, c, slack = _with_friction(A, c, slack, friction, q0, q1, v0, v1, T, reach, dq)
    m = A.shape[2]
    return Strips(A.reshape(K * n, m), (tau - c - F_hi - slack).ravel(), (tau - c - F_lo + slack).ravel(),
                  np.full(K * n, index), np.repeat(log.t[ends[:-1]][keep], n), np.tile(np.arange(n), K),
                  int((~keep).sum()))


def held_torque(log: Log, ends: np.ndarray) -> np.ndarray:
    """The torque held over each interval between consecutive sample indices ``ends``: the time-weighted mean of
    the logged torques inside it (exact for a zero-order hold), (len(ends) - 1, n)."""
    held = np.cumsum(np.vstack([np.zeros(log.n), log.tau[:-1] * np.diff(log.t)[:, None]]), axis=0)
    return (held[ends[1:]] - held[ends[:-1]]) / np.diff(log.t[ends])[:, None]


def _midpoint_strips(prior, q0, q1, v0, v1, T, dq, dv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per interval ``(A, c)`` of the midpoint rule (:func:`~robosmc.estimation.midpoint_rows`), and the slack the
    measurement's bounds add (module docstring: ``M⁺ 2δv/T`` and the first-order terms, doubled)."""
    K, n = q0.shape
    model, blocks = prior.nominal.copy(), parameter_blocks(prior)
    A, c, noise = np.empty((K, n, prior.weights.size)), np.empty((K, n)), np.zeros((K, n))
    noisy = bool(np.any(dq > 0) or np.any(dv > 0))
    eye = np.eye(n)
    for k in range(K):
        A[k], c[k] = midpoint_rows(model, blocks, q0[k], v0[k], q1[k], v1[k], T[k, 0])
        if noisy:
            qm = 0.5 * (q0[k] + q1[k])
            dtq, dtv, _ = pin.computeRNEADerivatives(model.pin_model, model.data, qm, 0.5 * (v0[k] + v1[k]),
                                                     (v1[k] - v0[k]) / T[k, 0])
            noise[k] = (_mass_bound(model, blocks, qm, n, eye) @ (2 * dv / T[k, 0])
                        + 2 * (np.abs(dtq) @ dq + np.abs(dtv) @ dv))
    return A, c, noise


def _with_friction(A, c, slack, friction, q0, q1, v0, v1, T, reach, dq):
    """The strips (every interval at once) with the family's ``2 n`` friction directions (``b = b_max (1 + x)/2``,
    ``F_c = F_max (1 + x)/2``): viscous, the interval's exact mean velocity; Coulomb, the middle of ``tanh`` over
    the velocity hull."""
    K, n, _ = A.shape
    b_max, F_max = friction.per_joint(n)
    v_mean = (q1 - q0) / T
    centre, half = 0.5 * (v0 + v1), 0.5 * reach
    v_s = friction.velocity_scale
    s_lo, s_hi = np.tanh((centre - half) / v_s), np.tanh((centre + half) / v_s)
    s_mid = 0.5 * (s_lo + s_hi)
    cols = np.zeros((K, n, 2 * n))
    j = np.arange(n)
    cols[:, j, j] = 0.5 * b_max * v_mean
    cols[:, j, n + j] = 0.5 * F_max * s_mid
    c = c + 0.5 * b_max * v_mean + 0.5 * F_max * s_mid
    slack = slack + b_max * 2 * dq / T + F_max * 0.5 * (s_hi - s_lo)
    return np.concatenate([A, cols], axis=2), c, slack


# ----- identification -------------------------------------------------------------
def _propagate(strips: Strips, lo, hi, passes: int = 200) -> int:
    """Tighten ``[lo, hi]`` in place by every strip until a pass changes nothing; the empty results."""
    A = np.ascontiguousarray(strips.A)
    empty = 0
    for _ in range(passes):
        before = hi - lo
        empty += int(tighten(lo, hi, A, strips.L, strips.U))
        if empty or np.all(before - (hi - lo) <= 1e-9 * np.maximum(before, 1e-12)):
            break
    return empty


def _linear_program(strips: Strips, lo, hi, rows: int = LP_ROWS) -> None:
    """Narrow ``[lo, hi]`` in place to the exact range of each ``x_j`` over ``{x in [lo, hi]: L <= A x <= U}``
    for a working set of ``rows`` strips: for each direction the ones where it weighs most, and as many spread
    evenly;
    every strip when there are at most ``rows`` (the exact box); ``2 m`` linear programs (HiGHS). Fewer strips
    than all: still an outer bound of the set all of them leave."""
    from scipy.optimize import linprog

    K, m = strips.A.shape
    if K <= rows:
        chosen = np.arange(K)
    else:  # per direction, the strips in which it weighs most against the others' spread and the strip's width
        spread = np.abs(strips.A) * (hi - lo)
        ratio = spread / ((strips.U - strips.L)[:, None] + spread.sum(axis=1, keepdims=True) - spread + 1e-12)
        each = rows // (2 * m)
        best = np.argpartition(-ratio, each, axis=0)[:each].ravel()
        chosen = np.union1d(best, np.linspace(0, K - 1, rows // 2).astype(int))
    A = strips.A[chosen]
    A_ub, b_ub = np.vstack([A, -A]), np.concatenate([strips.U[chosen], -strips.L[chosen]])
    for j in range(m):
        for sign in (1.0, -1.0):
            if hi[j] - lo[j] <= 1e-12:
                break
            cost = np.zeros(m)
            cost[j] = sign
            r = linprog(cost, A_ub=A_ub, b_ub=b_ub, bounds=list(zip(lo, hi)), method="highs")
            if r.status != 0:
                return  # infeasible or failed: the propagation's box stands (contradictions are its to report)
            value = r.x[j]
            pad = LP_PAD  # outside the solver's own tolerance
            if sign > 0:
                lo[j] = max(lo[j], min(value - pad, hi[j]))
            else:
                hi[j] = min(hi[j], max(value + pad, lo[j]))


@dataclass(frozen=True, eq=False)
class Identification:
    """What :func:`identify` found: the box ``[lower, upper]`` of every direction (the prior's, then the friction
    family's) consistent with every log, and which directions the logs identified.

    Attributes
    ----------
    prior : ModelUncertainty
    friction : FrictionFamily or None
    labels : tuple of str
    lower, upper : (m,) arrays
    identified : (m,) bool array
        ``False``: narrowed by less than ``MIN_SHRINK`` of its prior width, reported as not identified and left
        at its prior ``[-1, 1]``.
    intervals, skipped : int
        Intervals used, and skipped for the acceleration premise.
    logs : tuple of str
    """

    prior: ModelUncertainty
    friction: FrictionFamily | None
    labels: tuple
    lower: np.ndarray
    upper: np.ndarray
    identified: np.ndarray
    intervals: int
    skipped: int
    logs: tuple
    measurement: MeasurementBounds = field(default_factory=MeasurementBounds)

    @property
    def widths(self) -> np.ndarray:
        """Each direction's width as a share of its prior's (1: not narrowed)."""
        return 0.5 * (self.upper - self.lower)

    def declaration(self) -> ModelUncertainty:
        """The declaration found: the prior re-centred on the box and shrunk to it
        (:func:`~robosmc.estimation.shrunk_to`), with the identified friction as its modelled friction and the
        rest of the friction's interval as its bound beyond the model."""
        m0 = self.prior.weights.size
        unc = shrunk_to(self.prior, self.lower[:m0], self.upper[:m0], word="identified")
        if self.friction is None:
            return unc
        (b_lo, b_hi), (F_lo, F_hi) = self.friction_intervals()
        return replace(unc, friction=NominalFriction(0.5 * (b_lo + b_hi), 0.5 * (F_lo + F_hi), margin=0.0,
                                                     velocity_scale=self.friction.velocity_scale),
                       viscous=0.5 * (b_hi - b_lo), coulomb=0.5 * (F_hi - F_lo))

    def friction_intervals(self) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """``((b_lo, b_hi), (F_lo, F_hi))`` per joint (N·m·s/rad, N·m); raises without a friction family."""
        if self.friction is None:
            raise InvalidParameter("no friction family was identified")
        n, m0 = self.prior.n, self.prior.weights.size
        b_max, F_max = self.friction.per_joint(n)
        xb, xF = slice(m0, m0 + n), slice(m0 + n, m0 + 2 * n)
        return ((0.5 * b_max * (1 + self.lower[xb]), 0.5 * b_max * (1 + self.upper[xb])),
                (0.5 * F_max * (1 + self.lower[xF]), 0.5 * F_max * (1 + self.upper[xF])))

    def true_coordinates(self, truth_theta: np.ndarray, viscous=None, coulomb=None) -> np.ndarray:
        """A robot's coordinates in this box's directions: its parameters ``θ`` (least squares in the prior's
        directions) and, with a friction family, its friction per joint. What a test compares with the box."""
        D = self.prior.directions * self.prior.weights
        x = np.linalg.lstsq(D, truth_theta - self.prior.theta, rcond=None)[0]
        if self.friction is None:
            return x
        b_max, F_max = self.friction.per_joint(self.prior.n)
        with np.errstate(divide="ignore", invalid="ignore"):
            xb = np.where(b_max > 0, 2 * np.asarray(viscous, dtype=float) / b_max - 1, 0.0)
            xF = np.where(F_max > 0, 2 * np.asarray(coulomb, dtype=float) / F_max - 1, 0.0)
        return np.concatenate([x, xb, xF])

    def parameter_shift(self) -> list[dict]:
        """Per inertial parameter the declaration's centre moved: the file's value, the centre's, the change."""
        m0 = self.prior.weights.size
        D = self.prior.directions * self.prior.weights
        centre = self.prior.theta + D @ (0.5 * (self.lower[:m0] + self.upper[:m0]))
        file = self.prior.theta
        n = self.prior.n
        names = [f"link {l + 1} {PARAMETER_NAMES[k]}" for l in range(n) for k in range(10)]
        names += [f"armature {j + 1}" for j in range(n)]
        out = []
        for name, a, b in zip(names, file, centre):
            if abs(b - a) > 1e-12 * max(1.0, abs(a)):
                out.append({"parameter": name, "prior_nominal": float(a), "centre": float(b),
                            "change": float(b - a), "relative": float((b - a) / a) if a != 0 else None})
        return out

    def table(self, prior_table: dict) -> dict:
        """The declaration as a ``[controllers.uncertainty]`` table: the prior's with ``box`` (the found
        ``[lower, upper]`` of each of its directions) and, with a friction family, ``file_friction = false`` and
        the identified friction's upper ends as its ``viscous`` and ``coulomb`` bounds (sound: ``|f| <= b_hi
        |q̇| + F_hi``; the library's :meth:`declaration` keeps the centre)."""
        m0 = self.prior.weights.size
        out = {k: v for k, v in prior_table.items() if v is not None}
        out["box"] = [[float(a), float(b)] for a, b in zip(self.lower[:m0], self.upper[:m0])]
        if self.friction is not None:
            (_, b_hi), (_, F_hi) = self.friction_intervals()
            out.update(file_friction=False, viscous=b_hi.tolist(), coulomb=F_hi.tolist())
        return out

    def describe(self) -> dict:
        return {"logs": list(self.logs), "intervals": self.intervals, "skipped_for_acceleration": self.skipped,
                "directions": [{"label": lab, "lower": float(a), "upper": float(b), "width": float(w),
                                "identified": bool(i)} for lab, a, b, w, i in
                               zip(self.labels, self.lower, self.upper, self.widths, self.identified)],
                "parameter_shift": self.parameter_shift()}


def windows_for(bounds: MeasurementBounds | None, window) -> tuple[int, ...]:
    """The windows whose strips are used: ``window`` (a number or several), or by default one sample per interval
    for an exact measurement and :data:`NOISY_WINDOWS` for a noisy one (every window's strips hold: more of them
    only narrow the set)."""
    if window is None:
        noisy = bounds is not None and any(np.any(np.asarray(getattr(bounds, k)) > 0) for k in ("position",
                                                                                              "velocity"))
        return NOISY_WINDOWS if noisy else (1,)
    return tuple(np.atleast_1d(window).tolist())


def _all_strips(prior, logs, bounds, friction, acceleration_max, window, discretisation) -> Strips:
    if isinstance(logs, Log):
        logs = [logs]
    if not logs:
        raise InvalidParameter("logs must hold at least one Log")
    parts = [strips_of(prior, log, bounds, friction, acceleration_max=acceleration_max, window=w,
                       discretisation=discretisation, index=k) for k, log in enumerate(logs)
             for w in windows_for(bounds, window)]
    fields = ("A", "L", "U", "log", "time", "joint")
    return Strips(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields),
                  skipped=sum(p.skipped for p in parts))


def identify(prior: ModelUncertainty, logs, bounds: MeasurementBounds | None = None,
             friction: FrictionFamily | None = None, *, acceleration_max=None, window=None,
             discretisation=None, linear_program: bool = True, min_shrink: float = MIN_SHRINK,
             start: "Identification | None" = None) -> Identification:
    """The box of every declaration direction consistent with every interval of ``logs`` (module docstring).

    Parameters
    ----------
    prior : ModelUncertainty
        What is known before the logs (the directions to identify, and their widest values).
    logs : Log or sequence of Log
    bounds, friction, acceleration_max, discretisation
        As in :func:`strips_of`.
    window : int, sequence of int or None
        The windows the logs are read with, all their strips used (:func:`windows_for`).
    linear_program : bool
        Polish the propagated box with linear programs over the most informative strips.
    min_shrink : float
        A direction narrowed by less than this share of its prior width is not identified.
    start : Identification or None
        An earlier identification from some of these logs (or others of the same truth) with the same prior: its
        box is where the search starts, so a log added only narrows it (every ``x`` consistent with all the logs
        is consistent with the earlier ones, so it lies in that box).

    Raises
    ------
    LogRefused
        When a log contradicts the prior: no member of it explains the log (the interval, the joint and by how
        much are named; widen the prior or the measurement bounds), or a log looks wrong (:func:`sanity`).
    """
    logs = [logs] if isinstance(logs, Log) else list(logs)
    for log in logs:
        sanity(prior, log)
    strips = _all_strips(prior, logs, bounds, friction, acceleration_max, window, discretisation)
    m = strips.A.shape[1]
    lo, hi = -np.ones(m), np.ones(m)
    first = _first_contradiction(strips, lo, hi)
    labels = tuple(prior.labels) + (tuple(friction.labels(prior.n)) if friction is not None else ())
    if start is not None:
        if start.labels != labels:
            raise InvalidParameter(f"start must be an identification of the same directions {list(labels)}, got "
                                   f"{list(start.labels)}")
        lo, hi = start.lower.copy(), start.upper.copy()
    if first is not None:
        raise LogRefused(f"{logs[first['log']].name} contradicts the prior declaration: {first['text']}; widen "
                         "the prior (or the measurement bounds) until check() finds no contradiction")
    empty = _propagate(strips, lo, hi)
    if empty:
        raise LogRefused("the logs contradict the prior declaration (or start's box) jointly, no single interval "
                         "does: no member of it explains all of them; widen the prior or the measurement bounds")
    if linear_program:  # on a subset, two rounds: the second's strips are chosen for the box the first left
        for _ in range(1 if strips.A.shape[0] <= LP_ROWS else 2):
            _linear_program(strips, lo, hi)
            _propagate(strips, lo, hi)
    identified = (hi - lo) <= 2 * (1 - min_shrink)
    if start is not None:
        identified |= start.identified
    lo, hi = np.where(identified, lo, -1.0), np.where(identified, hi, 1.0)
    return Identification(prior, friction, labels, lo, hi, identified, int(strips.A.shape[0] // prior.n),
                          strips.skipped, tuple(log.name for log in logs), bounds or MeasurementBounds())


def _first_contradiction(strips: Strips, lo, hi) -> dict | None:
    """The earliest row no member of the box satisfies: its log, time, joint and excess (N·m); ``None``."""
    ex = strips.excess(lo, hi)
    bad = np.flatnonzero(ex > 0)
    if bad.size == 0:
        return None
    k = bad[np.lexsort((strips.time[bad], strips.log[bad]))[0]]
    return {"log": int(strips.log[k]), "time": float(strips.time[k]), "joint": int(strips.joint[k]) + 1,
            "excess": float(ex[k]), "count": int(bad.size),
            "text": (f"the interval from t = {strips.time[k]:.6g} s, joint {int(strips.joint[k]) + 1}, misses it "
                     f"by {ex[k]:.3g} N·m ({bad.size} contradicted rows in all)")}


def sanity(prior: ModelUncertainty, log: Log) -> None:
    """Refuse a log whose units, timing or sign cannot be right, with the reason.

    Over chunks of :data:`SANITY_CHUNK` samples (a noise averages out over a chunk, a wrong unit does not):

    - the velocities must integrate to the positions: per joint that moves, the least-squares slope of each
      chunk's ``Δq`` against its ``∫q̇ dt`` (trapezoid) within ``[0.5, 2]`` (seconds against milliseconds: 1000,
      degrees against radians: 57);
    - the torques must be able to move the arm as measured under a declaration within 10x the prior's nominal:
      the best scale ``α`` fitting each chunk's mean torque by ``α`` times the nominal's inverse dynamics at its
      middle (with its mean acceleration) must lie in ``[0.1, 10]`` (negative: a sign flipped).

    Parameters
    ----------
    prior : ModelUncertainty
        Its nominal is the model the torques are compared with.
    log : Log
    """
    w = max(1, min(SANITY_CHUNK, (log.t.size - 1) // 4))
    ends = np.arange(0, log.t.size, w)
    if ends.size < 3:
        return
    dq = np.diff(log.q[ends], axis=0)
    area = np.cumsum(np.vstack([np.zeros(log.n), 0.5 * (log.qd[1:] + log.qd[:-1]) * np.diff(log.t)[:, None]]),
                     axis=0)
    dv = np.diff(area[ends], axis=0)
    scale = np.abs(dv).sum(axis=0)
    for j in np.flatnonzero(scale > max(1e-4, 1e-3 * scale.max())):  # a joint that moves
        slope = float(dq[:, j] @ dv[:, j] / (dv[:, j] @ dv[:, j]))
        if not 0.5 <= slope <= 2:
            raise LogRefused(f"{log.name}: joint {j + 1}'s velocities do not integrate to its positions (the "
                             f"positions move {slope:.4g} times what the velocities integrate to): check the "
                             "units (t in s, q in rad, qd in rad/s) and that qd is the derivative of q")
    T = np.diff(log.t[ends])[:, None]
    tau = held_torque(log, ends)
    acc = np.diff(log.qd[ends], axis=0) / T
    mid = ends[:-1] + (ends[1:] - ends[:-1]) // 2
    pred = np.array([prior.nominal.inverse_dynamics(log.q[k], log.qd[k], a) for k, a in zip(mid, acc)])
    denom = float(np.sum(pred * pred))
    if denom <= 1e-18:
        return
    alpha = float(np.sum(pred * tau) / denom)
    if not 0.1 <= alpha <= 10:
        why = "a sign flipped" if alpha < 0 else "units (N·m)"
        raise LogRefused(f"{log.name}: the logged torques are {alpha:.3g} times what the nominal model needs to "
                         f"move the arm as logged (outside [0.1, 10]): check {why}, and that tau is the torque "
                         "held from each row's time to the next")


# ----- conformance ------------------------------------------------------------------
@dataclass(frozen=True)
class Conformance:
    """What :func:`check` found.

    Attributes
    ----------
    encloses : bool
        Every interval of every log is consistent with the declaration (and all of them jointly).
    first : dict or None
        The earliest contradicted interval: ``log``, ``time`` (s), ``joint`` (1-based), ``excess`` (N·m),
        ``count``.
    margin : float
        The smallest margin over every row (N·m): negative by how much the worst misses.
    enlargement : dict
        Per declared part (``links``, ``payload``, ...), the smallest factor on its bounds that encloses the
        logs (``None``: not within 64x); the ``disturbance`` entry is the per-joint bound that would (N·m).
    intervals : int
    """

    encloses: bool
    first: dict | None
    margin: float
    enlargement: dict
    intervals: int

    def text(self) -> str:
        if self.encloses:
            return (f"encloses the logs: {self.intervals} intervals, every one consistent; smallest margin "
                    f"{self.margin:.3g} N·m")
        lines = [f"does NOT enclose the logs: {self.first['text']}" if self.first else
                 "does NOT enclose the logs: they contradict it jointly (no single interval does)"]
        for part, f in self.enlargement.items():
            if part == "disturbance":
                lines.append(f"  enclosed with disturbance = {np.round(f, 6).tolist()} N·m")
            else:
                lines.append(f"  enclosed with {part} x{f:.3g}" if f is not None else f"  {part}: not within 64x")
        return "\n".join(lines)


def check(declaration: ModelUncertainty, logs, bounds: MeasurementBounds | None = None, *, acceleration_max=None,
          window=None, discretisation=None) -> Conformance:
    """Whether ``declaration`` encloses ``logs`` (module docstring); if not, the first contradicted interval and
    the smallest enlargement per part that would enclose them.

    Parameters
    ----------
    declaration : ModelUncertainty
    logs : Log or sequence of Log
    bounds, acceleration_max, window, discretisation
        As in :func:`identify`.
    """
    logs = [logs] if isinstance(logs, Log) else list(logs)
    kw = dict(acceleration_max=acceleration_max, window=window, discretisation=discretisation)
    strips = _all_strips(declaration, logs, bounds, None, **kw)
    m = strips.A.shape[1]
    one = np.ones(m)
    first = _first_contradiction(strips, -one, one)
    margin = float(strips.margin(-one, one).min())
    encloses = first is None and _propagate(strips, -one.copy(), one.copy()) == 0
    enlargement = {}
    if not encloses:
        need = np.zeros(declaration.n)
        np.maximum.at(need, strips.joint, strips.excess(-one, one))
        enlargement["disturbance"] = declaration.disturbance + need
        for part in _declared_parts(declaration):
            enlargement[part] = _smallest_factor(declaration, part, logs, bounds, kw)
    return Conformance(bool(encloses), first, margin, enlargement, int(strips.A.shape[0] // declaration.n))


def _declared_parts(unc: ModelUncertainty) -> list[str]:
    d = unc.declaration
    parts = {"links": np.any(np.asarray(d.inertia) > 0) or (hasattr(d, "mass") and np.any(d.mass > 0)),
             "payload": unc.payload > 0, "friction": bool(np.any(unc.viscous > 0) or np.any(unc.coulomb > 0)
                                                          or (unc.friction.margin > 0 and unc.friction.active)),
             "armature": bool(getattr(d, "armature", 0) > 0 or np.any(getattr(d, "armature_range", 0) > 0))}
    return [p for p in COMPONENTS if parts.get(p)]


def _encloses(unc, logs, bounds, kw) -> bool:
    s = _all_strips(unc, logs, bounds, None, **kw)
    one = np.ones(s.A.shape[1])
    return _first_contradiction(s, -one, one) is None and _propagate(s, -one.copy(), one.copy()) == 0


def _smallest_factor(unc: ModelUncertainty, part: str, logs, bounds, kw, top: float = 64.0) -> float | None:
    """The smallest factor ``f >= 1`` (to 2%) on ``part``'s bounds whose declaration encloses the logs; ``None``
    when not even ``top`` does (or the scaled declaration is not a valid one, e.g. links beyond ±100%)."""
    def ok(f):
        try:
            return _encloses(unc.scaled(f, part), logs, bounds, kw)
        except (InvalidParameter, ValueError):
            return False
    hi = 2.0
    while not ok(hi):
        hi *= 2
        if hi > top:
            return None
    lo = hi / 2
    while hi / lo > 1.02:
        mid = (lo * hi) ** 0.5
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi
