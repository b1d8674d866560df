"""Slotine and Li's passivity-based tracking law, written against robosmc's controller contract only.

``τ = R̂(q) q̈_r + Ĉ(q, q̇) q̇_r + ĝ(q) - K s`` with ``q̇_r = q̇_d - λ e``, ``s = q̇ - q̇_r``:
no robosmc base class, just what ``robosmc.controllers.ControllerProtocol`` names.
The gain ``K`` is re-scheduled on a slower loop (every ``gain_period``, the
nominal inertia's diagonal at the measured state times ``λ``): a declared
second rate, which the simulator calls as ``update(1, t, q, qd)``.
"""

from __future__ import annotations

import numpy as np


class PassivityBased:
    """The law (module docstring).

    Parameters
    ----------
    model : robosmc.models.RobotModel
        The nominal model (the scenario's robot).
    trajectory : robosmc.trajectories.Trajectory
        The desired motion.
    bandwidth : float
        λ (rad/s).
    period : float
        The control period (s).
    gain_period : float
        The slower loop that re-schedules ``K`` (s, a whole multiple of ``period``).
    """

    recorded = ("s", "K")

    def __init__(self, model, trajectory, bandwidth: float = 10.0, period: float = 1e-3,
                 gain_period: float = 0.01) -> None:
        self.model, self.trajectory, self.lam = model.copy(), trajectory, float(bandwidth)
        self.n, self.name = model.n, "passivity-based"
        self.periods = (float(period), float(gain_period))
        self.reset()

    def reset(self) -> None:
        self._K = self.lam * np.diag(self.model.M(self.trajectory.evaluate(0.0)[0]))
        self._s, self._k = [], []

    def update(self, rate, t, q, qd) -> None:
        """The slower loop: ``K = λ diag(R̂(q))``."""
        self._K = self.lam * np.diag(self.model.M(q))

    def step(self, t, q, qd):
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        e, ed = q - q_d, qd - qd_d
        qd_r, qdd_r = qd_d - self.lam * e, qdd_d - self.lam * ed
        s = qd - qd_r
        self._s.append(s)
        self._k.append(self._K.copy())
        # Ĉ(q, q̇) q̇_r + ĝ(q) = ĥ(q, q̇) - Ĉ(q, q̇) s (Pinocchio's Coriolis matrix, the Christoffel form)
        c_r = self.model.h(q, qd) - self.model.coriolis_matrix(q, qd) @ s
        return self.model.M(q) @ qdd_r + c_r - self._K * s

    def signals(self) -> dict:
        return {"s": np.array(self._s), "K": np.array(self._k)}

    def describe(self) -> dict:
        return {"name": self.name, "periods": list(self.periods), "bandwidth": self.lam}
