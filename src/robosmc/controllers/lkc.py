"""The hybrid multirate controller of Lee, Kwon and Choi (LKC, docs/theory.md §4).

``τ = τ_f + τ_c`` (24) with

- a slow feedforward from the desired trajectory alone, every ``T_β``:
  ``τ_f = D̂(q̄_d) q̄̈_d + ĥ(q̄_d, q̄̇_d)`` (25), where the overbar is the
  desired trajectory sampled at the slow ticks and held; ``D̂(q̄_d)`` is held
  with it;
- a fast modified sliding-mode feedback, every ``T_α``:
  ``τ_c = D̂(q̄_d) u_c`` (26),
  ``u_c = -K_v ė - K_p e - k_s s - k_o s / (‖s‖ + Δ)`` (27),
  ``s = ė + K_v e + K_p ∫e`` (4), ``e = q - q_d(t)`` at the fast tick.

``τ_f`` and ``D̂(q̄_d)`` depend on the desired trajectory only, so they may
be computed off line for the whole trajectory (``precompute=True``): the
results are identical, which a test checks. The integral ``∫e`` is a
forward-Euler sum at ``T_α`` (updated after the command is computed).

Recorded per fast tick: ``s``, ``s_norm``, ``e``, ``tau_f``, ``tau_c``.
"""

from __future__ import annotations

import numpy as np

from ..errors import check_positive
from ..models import RobotModel
from ..timing import tick_ratios
from ..trajectories import Trajectory
from .base import TrackingController
from .baselines import _gain_matrix as _gain


def hybrid_feedback(e, ed, int_e, Kv, Kp, ks: float, ko: float, Delta: float, D, T: float):
    """The fast feedback of the hybrid law (LKC eqs. 3, 10-11): ``(s, ‖s‖, τ_c, ∫e after the tick)``.

    ``s = ė + K_v e + K_p ∫e``; ``u = -K_v ė - K_p e - k_s s - k_o s / (‖s‖ + Δ)``;
    ``τ_c = D̂(q̄_d) u``; ``∫e`` advances by forward Euler, ``e T``. Its
    arithmetic, counted operation by operation, is :func:`feedback_operations`.
    """
    s = ed + Kv @ e + Kp @ int_e
    ns = np.sqrt(s @ s)
    u = -(Kv @ ed) - Kp @ e - ks * s - (ko / (ns + Delta)) * s
    return s, float(ns), D @ u, int_e + e * T


def feedback_operations(n: int) -> dict:
    """Multiplications, additions (and subtractions), divisions and roots of one :func:`hybrid_feedback` with
    full ``D̂`` and gain matrices, and of the error ``e, ė`` itself (diagonal gains, as LKC suggest, would
    save ``4 n (n - 1)`` multiplications and as many additions).

    The paper's count for ``τ_c`` is ``2n + 6`` multiplications, ``2n + 5``
    additions and one root; it leaves out ``D̂ u`` (``n²`` multiplications).
    Its feedforward (the recursive Newton-Euler algorithm) is ``132 n``
    multiplications and ``111 n - 4`` additions: :data:`PAPER_COST`.

    Examples
    --------
    >>> feedback_operations(3)
    {'multiplications': 57, 'additions': 57, 'divisions': 1, 'roots': 1}
    """
    mul = 4 * n * n + n + n + n + n * n + n  # Kv e, Kp ∫e, Kv ė, Kp e; s·s; k_s s; c s; D u; e T
    add = 4 * n * (n - 1) + 2 * n + 2 * n + (n - 1) + 1 + 3 * n + n * (n - 1) + n
    # (products) + e, ė + s's two sums + s·s + (‖s‖ + Δ) + u's three + D u + ∫e
    return {"multiplications": mul, "additions": add, "divisions": 1, "roots": 1}


#: LKC's operation counts: the feedforward by recursive Newton-Euler, the feedback τ_c (§3), per n joints
PAPER_COST = {"feedforward": {"multiplications": "132 n", "additions": "111 n - 4"},
              "feedback": {"multiplications": "2 n + 6", "additions": "2 n + 5", "roots": 1},
              "rate_ratio": "up to 40"}


class LKCController(TrackingController):
    """Hybrid multirate modified sliding-mode controller (LKC eqs. 24-27).

    Parameters
    ----------
    model : RobotModel
        The controller's model ``D̂, ĥ``.
    trajectory : Trajectory
    fast_period : float
        ``T_α`` (s), the feedback period (the scheduler's tick).
    slow_period : float
        ``T_β`` (s), the feedforward period, a whole multiple of ``T_α``.
    Kv, Kp : float, (n,) or (n, n) array
        Surface and feedback gains ``K_v``, ``K_p``.
    ks, ko : float
        ``k_s >= 0`` and ``k_o >= 0`` (the paper has ``k_s > 0``; zero is for ablations).
    Delta : float
        ``Δ > 0`` of the smoothed switching term (not given in the paper; 0.01 by docs/theory.md §4).
    gamma : float
        γ, the target bound on ``‖s‖`` (recorded for the report; not used by the law).
    precompute : bool
        Tabulate ``τ_f`` and ``D̂(q̄_d)`` for every slow tick up to ``horizon`` at construction.
    horizon : float or None
        Span of that table (default the trajectory's duration); later ticks compute on line.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> c = LKCController(load("lkc3"), lkc_trajectory(), fast_period=1e-3, slow_period=1e-2)
    >>> c.periods
    (0.001, 0.01)
    """

    name = "lkc-hybrid"

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        fast_period: float,
        slow_period: float,
        Kv=50.0,
        Kp=100.0,
        ks: float = 100.0,
        ko: float = 20.0,
        Delta: float = 0.01,
        gamma: float = 0.1,
        precompute: bool = False,
        horizon: float | None = None,
    ) -> None:
        super().__init__(model, trajectory, (fast_period, slow_period))
        n = self.n
        self.ratio = tick_ratios(self.periods)[1]
        self.Kv, self.Kp = _gain("Kv", Kv, n), _gain("Kp", Kp, n)
        self.ks = check_positive("ks", ks, allow_zero=True)
        self.ko = check_positive("ko", ko, allow_zero=True)
        self.Delta = check_positive("Delta", Delta)
        self.gamma = check_positive("gamma", gamma)
        self.precompute = bool(precompute)
        self._table = None
        if self.precompute:
            span = check_positive("horizon", horizon if horizon is not None else trajectory.duration)
            slow = int(np.floor(span / self.periods[1] + 1e-9)) + 1
            self._table = [self._feedforward(j) for j in range(slow)]
        self._reset()

    def _feedforward(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """``(τ_f, D̂(q̄_d))`` for slow tick ``j`` (``t = j T_β``), from the desired trajectory only."""
        q, qd, qdd = self.trajectory.evaluate(j * self.periods[1])
        D = self.model.M(q)
        return D @ qdd + self.model.h(q, qd), D

    def _reset(self) -> None:
        self._int_e = np.zeros(self.n)
        self._tau_f = np.zeros(self.n)
        self._D = np.eye(self.n)

    def update(self, rate, t, q, qd):
        """The slow loop (rate 1, every ``T_β``): the held feedforward and ``D̂(q̄_d)`` of slow tick ``j``."""
        j = self.tick // self.ratio
        table = self._table
        self._tau_f, self._D = table[j] if table is not None and j < len(table) else self._feedforward(j)

    def _step(self, t, q, qd):
        q_d, qd_d, _ = self.trajectory.evaluate(t)
        e = q - q_d
        s, ns, tau_c, self._int_e = hybrid_feedback(e, qd - qd_d, self._int_e, self.Kv, self.Kp, self.ks, self.ko,
                                                    self.Delta, self._D, self.periods[0])
        log = self.log
        log.record("s", s)
        log.record("s_norm", [ns])
        log.record("e", e)
        log.record("tau_f", self._tau_f)
        log.record("tau_c", tau_c)
        return self._tau_f + tau_c

    recorded = ("s", "s_norm", "e", "tau_f", "tau_c")

    def describe(self) -> dict:
        return {**super().describe(), "Kv": self.Kv.tolist(), "Kp": self.Kp.tolist(), "ks": self.ks, "ko": self.ko,
                "Delta": self.Delta, "gamma": self.gamma, "precompute": self.precompute}
