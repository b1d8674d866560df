"""Baselines every sliding controller is compared against: PD and computed torque.

Both take their gains from one bandwidth λ (rad/s), so that a comparison
with a sliding controller of the same λ is at equal bandwidth:

- PD: ``τ = -D (λ² e + 2λ ė) [+ ĝ(q)]`` with ``D = diag R̂(q_d(0))``, each
  joint a critically damped double pole at ``-λ`` for the start pose's
  decoupled inertia;
- computed torque: ``τ = R̂(q) v + ĥ(q, q̇)`` with
  ``v = q̈_d - 2λ ė - λ² e`` (closed loop ``(p + λ)² e = 0`` for an exact
  model), or with integral action
  ``v = q̈_d - 3λ ė - 3λ² e - λ³ ∫e`` (``(p + λ)³ ∫e = 0``).

``e = q - q_d`` (docs/theory.md §1).
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidParameter, as_matrix, check_positive
from ..models import RobotModel
from ..trajectories import Trajectory
from ..uncertainty import NominalFriction
from .base import TrackingController


class PD(TrackingController):
    """Decoupled PD at bandwidth λ, optionally with gravity compensation.

    Parameters
    ----------
    model : RobotModel
        The controller's (nominal) model: sets ``D`` and ``ĝ``.
    trajectory : Trajectory
    bandwidth : float
        λ (rad/s), ``> 0``.
    period : float
        Sampling period (s), ``> 0``.
    gravity_compensation : bool
        Add ``ĝ(q)``.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> pd = PD(load("lkc3"), lkc_trajectory(), bandwidth=20.0, period=1e-3)
    >>> pd.step(0.0, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0]).shape
    (3,)
    """

    name = "pd"

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        bandwidth: float,
        period: float,
        gravity_compensation: bool = True,
    ) -> None:
        super().__init__(model, trajectory, (period,))
        self.bandwidth = check_positive("bandwidth", bandwidth)
        self.gravity_compensation = bool(gravity_compensation)
        D = np.diag(self.model.mass_matrix(trajectory.position(0.0)))
        self._Kp = self.bandwidth**2 * D
        self._Kd = 2 * self.bandwidth * D

    def _step(self, t, q, qd):
        q_d, qd_d, _ = self.trajectory.evaluate(t)
        tau = -self._Kp * (q - q_d) - self._Kd * (qd - qd_d)
        if self.gravity_compensation:
            tau = tau + self.model.h(q, 0.0 * qd)
        return tau

    def rehearse(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        """The law at ``(t, q, q̇)``, dropped (the contract's optional ``rehearse``; PD holds no state)."""
        self._step(t, q, qd)

    def describe(self) -> dict:
        return {**super().describe(), "bandwidth": self.bandwidth,
                "gravity_compensation": self.gravity_compensation}


class ComputedTorque(TrackingController):
    """Computed torque ``τ = R̂(q) v + ĥ(q, q̇)`` at bandwidth λ.

    Parameters
    ----------
    model : RobotModel
        The controller's (nominal) model ``R̂, ĥ``.
    trajectory : Trajectory
    bandwidth : float or None
        λ (rad/s), ``> 0``; or ``None`` with explicit ``Kv``, ``Kp``.
    period : float
        Sampling period (s), ``> 0``.
    integral : bool
        Use ``v = q̈_d - 3λė - 3λ²e - λ³∫e`` (the integral is updated by a
        forward-Euler sum at the sampling period after ``τ`` is computed).
    Kv, Kp : float, (n,) or (n, n) array, optional
        Explicit gains instead of λ: ``v = q̈_d - K_v ė - K_p e`` (to compare
        with LKC at its own gains).
    Ki : float, (n,) or (n, n) array, optional
        With ``Kv``, ``Kp``: integral action ``v = q̈_d - K_v ė - K_p e - K_i ∫e``
        (e.g. at the LKC law's effective feedback gains, a fair baseline).
    friction : NominalFriction or None
        The joint friction the model knows, compensated: ``τ = R̂ v + ĥ + f̂(q̇)``
        (the paper's computed torque uses the full ``h``, friction included;
        ``NominalFriction.of_file(model)`` is the robot file's). ``None``: none.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> ct = ComputedTorque(load("lkc3"), lkc_trajectory(), bandwidth=20.0, period=1e-3)
    >>> ct.step(0.0, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0]).shape
    (3,)
    """

    name = "computed-torque"

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        bandwidth: float | None = None,
        period: float,
        integral: bool = False,
        Kv=None,
        Kp=None,
        Ki=None,
        friction: NominalFriction | None = None,
    ) -> None:
        super().__init__(model, trajectory, (period,))
        if (bandwidth is None) == (Kv is None or Kp is None):
            raise InvalidParameter("give either bandwidth or both Kv and Kp")
        if Ki is not None and Kv is None:
            raise InvalidParameter("Ki is given with Kv and Kp (the explicit-gain form)")
        self.bandwidth = None if bandwidth is None else check_positive("bandwidth", bandwidth)
        if self.bandwidth is None and integral:
            raise InvalidParameter("integral action is defined for the bandwidth form only")
        n = self.n
        self._gains = None if Kv is None else (_gain_matrix("Kv", Kv, n), _gain_matrix("Kp", Kp, n))
        self._Ki = None if Ki is None else _gain_matrix("Ki", Ki, n)
        if friction is not None and friction.viscous.shape != (n,):
            raise InvalidParameter(f"friction is for {friction.viscous.shape[0]} joints, the model has {n}")
        self.friction = friction
        self.integral = bool(integral)
        self._int_e = np.zeros(self.n)

    def _reset(self) -> None:
        self._int_e = np.zeros(self.n)

    def _step(self, t, q, qd):
        lam = self.bandwidth
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        e = q - q_d
        ed = qd - qd_d
        if self._gains is not None:
            Kv, Kp = self._gains
            v = qdd_d - Kv @ ed - Kp @ e
            if self._Ki is not None:
                v = v - self._Ki @ self._int_e
                self._int_e = self._int_e + e * self.periods[0]
        elif self.integral:
            v = qdd_d - 3 * lam * ed - 3 * lam**2 * e - lam**3 * self._int_e
            self._int_e = self._int_e + e * self.periods[0]
        else:
            v = qdd_d - 2 * lam * ed - lam**2 * e
        tau = self.model.rnea(q, qd, v)  # R̂(q) v + ĥ(q, q̇) in one Newton-Euler pass (a new array)
        return tau if self.friction is None else tau + self.friction.torque(qd)

    def rehearse(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        """The law at ``(t, q, q̇)``, dropped: ``∫e`` is left as it was (the contract's optional ``rehearse``)."""
        int_e = self._int_e  # the step rebinds it (never writes into it): putting it back undoes the step
        try:
            self._step(t, q, qd)
        finally:
            self._int_e = int_e

    def describe(self) -> dict:
        gains = None if self._gains is None else {"Kv": self._gains[0].tolist(), "Kp": self._gains[1].tolist(),
                                                  "Ki": None if self._Ki is None else self._Ki.tolist()}
        return {**super().describe(), "bandwidth": self.bandwidth,
                "integral": self.integral or self._Ki is not None,
                "gains": gains, "friction": None if self.friction is None else self.friction.describe()}


def _gain_matrix(name: str, value, n: int) -> np.ndarray:
    """A gain given as a scalar, a diagonal (n,) or a full (n, n) matrix, as an (n, n) matrix."""
    a = np.array(value, dtype=float)
    if a.ndim == 0:
        a = a * np.eye(n)
    elif a.ndim == 1:
        if a.shape != (n,):
            raise InvalidParameter(f"{name} has shape {a.shape}, expected a scalar, ({n},) or ({n}, {n})")
        a = np.diag(a)
    return as_matrix(name, a, (n, n))
