"""Slotine–Li adaptive sliding control over a declared uncertainty set (docs/theory.md §5.1).

Slotine & Li (1987, "On the adaptive control of robot manipulators", IJRR
6(3)) combine the sliding surface with on-line estimation of the inertial
parameters. With ``e = q - q_d``, ``s = ė + λe``, the reference velocity
``q̇_r = q̇_d - λe`` and acceleration ``q̈_r = q̈_d - λė``:

    τ = Y(q, q̇, q̇_r, q̈_r) θ̂ + f̂(q̇) - K_D(q) s,      Y θ = R(q) q̈_r + C(q, q̇) q̇_r + g(q)

with ``C`` the Christoffel form (``Ṙ - 2C`` skew) and ``K_D(q) = Λ^½ R̂(q)
Λ^½`` (``s`` then decays at about λ, as under computed torque; a diagonal
``K_D`` let a coupled 12-DOF chain's sampled loop diverge). The estimate lives in the
declared set: ``θ̂ = θ̂_0 + D x`` with the declaration's directions
``D = [w_d φ_d]`` and ``|x_d| <= 1`` (so every estimate is a physically
consistent robot of the set), and

    ẋ = Proj(-Γ Dᵀ Yᵀ s)   while sᵀ K_D(q) s > |s|ᵀ d_max(q, q̇),   ẋ = 0 otherwise (the dead zone),

``Proj`` the projection onto the box (a component at its bound does not
move outwards), ``d_max`` the declared bound on the torque the law does not
model (friction beyond ``f̂``, disturbance). ``V = ½ sᵀ R s + ½ x̃ᵀ Γ⁻¹ x̃``
then has ``V̇ <= -sᵀ K_D s + |s|ᵀ d_max < 0`` at every state where it adapts:
no drift inside the zone, ``s`` is driven into it, ``x`` stays in the box.
A fixed radius (``dead_zone=s_0``: adapt while ``‖s‖ > s_0``) is the
textbook alternative. No precision is certified: the argument is asymptotic.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter, as_vector, check_positive
from ..models import RobotModel
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty
from .base import TrackingController


def slotine_li_regressor(model: RobotModel, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                         qdd_r: np.ndarray) -> np.ndarray:
    """``Y`` (n, 11 n) with ``Y @ model.parameters() = R(q) q̈_r + C(q, q̇) q̇_r + g(q)``, ``C`` the
    Christoffel form.

    From Pinocchio's regressor ``Y_p(q, v, a)`` (``R a + c(v) + g``, ``c``
    quadratic in ``v``): ``R q̈_r + g = Y_p(q, 0, q̈_r)`` and, ``C(q, a) b``
    being the symmetric bilinear form of ``c`` (the Christoffel symbols are
    symmetric), ``C(q, q̇) q̇_r = ¼ [c(q̇ + q̇_r) - c(q̇ - q̇_r)]`` (polarisation;
    gravity cancels). The last ``n`` columns, ``diag(q̈_r)``, multiply the
    armature (as in :meth:`~robosmc.models.RobotModel.regressor`).

    Parameters
    ----------
    model : RobotModel
        The kinematics (its parameters are not used).
    q, qd : (n,) arrays
        The state.
    qd_r, qdd_r : (n,) arrays
        The reference velocity and acceleration.
    """
    pm, data, zero = model.pin_model, model.data, model.zero
    regressor = pin.computeJointTorqueRegressor
    Y = np.array(regressor(pm, data, q, zero, qdd_r))  # copies: a binding may return its workspace's buffer
    plus = np.array(regressor(pm, data, q, qd + qd_r, zero))
    Y += 0.25 * (plus - regressor(pm, data, q, qd - qd_r, zero))
    return np.hstack([Y, np.diag(qdd_r)])


class AdaptiveSliding(TrackingController):
    """Slotine–Li adaptive sliding control, the estimate projected onto the declared set, with a dead zone.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set: its nominal model is the starting estimate
        (``x = 0``), its directions and weights the box the estimate stays
        in, its friction the compensated ``f̂``, its torque bound the dead
        zone's default.
    trajectory : Trajectory
    bandwidth : float or (n,) array
        λ (rad/s), ``> 0``: the surface ``s = ė + λe`` and ``K_D(q) = Λ^½
        R̂(q) Λ^½`` (with the exact model, ``s`` decays at λ: the bandwidth
        of the other controllers).
    period : float
        Sampling period (s); the estimate is integrated by forward Euler at it.
    adaptation_rate : float or None
        ``Γ_dd = rate · mean(K_D) / max(y_d², 0.01 max_d y_d²)``, ``y_d`` the
        largest torque of direction ``d`` per unit ``x_d`` along the motion
        (N·m): each direction's estimate then settles at about ``rate``
        (1/s) when its torque dominates ``s``. Default λ/4 (slower than the
        tracking loop). A direction that exerts no torque on the motion is
        never adapted.
    dead_zone : float or None
        ``s_0`` (rad/s, ``>= 0``): no adaptation while ``‖s‖ <= s_0``.
        Default ``None``: the state's own test, adapt while ``sᵀ K_D(q) s >
        |s|ᵀ d_max(q, q̇)`` (module docstring; the radius
        ``‖d_max‖/λ_min(K_D)`` it implies is far wider where ``K_D``'s small
        eigenvalue, a light wrist's, sets it).
    samples : int
        Desired states the defaults are computed on (``>= 2``).

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> from robosmc.uncertainty import ModelUncertainty
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.2, payload=0.5)
    >>> c = AdaptiveSliding(unc, lkc_trajectory(), bandwidth=20.0, period=1e-3)
    >>> c.step(0.0, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0]).shape
    (3,)
    """

    name = "adaptive"

    def __init__(self, uncertainty: ModelUncertainty, trajectory: Trajectory, *, bandwidth, period: float,
                 adaptation_rate: float | None = None, dead_zone: float | None = None, samples: int = 200) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter(f"uncertainty must be a ModelUncertainty, got {type(uncertainty).__name__}")
        super().__init__(uncertainty.nominal, trajectory, (check_positive("period", period),))
        n = self.n
        self.uncertainty = uncertainty
        self.bandwidth = as_vector("bandwidth", bandwidth, n)  # a scalar is broadcast
        if np.any(self.bandwidth <= 0):
            raise InvalidParameter(f"bandwidth must be > 0 rad/s, got {self.bandwidth.tolist()}")
        if not isinstance(samples, (int, np.integer)) or samples < 2:
            raise InvalidParameter(f"samples must be an integer >= 2, got {samples!r}")
        self.theta0 = uncertainty.theta.copy()
        self.D = uncertainty.directions * uncertainty.weights  # θ = θ̂_0 + D x, |x| <= 1
        self._friction = uncertainty.friction if uncertainty.friction.active else None
        self._root = np.sqrt(self.bandwidth)  # K_D(q) = Λ^½ R̂(q) Λ^½
        times = np.linspace(0.0, trajectory.duration, int(samples))
        X_d = [trajectory.evaluate(t) for t in times]
        y = np.zeros(self.D.shape[1])
        d_bar, k_min, k_mean = 0.0, np.inf, 0.0
        for q_d, qd_d, qdd_d in X_d:
            Yd = slotine_li_regressor(self.model, q_d, qd_d, qd_d, qdd_d) @ self.D  # torque per unit x (N·m)
            y = np.maximum(y, np.linalg.norm(Yd, axis=0))
            d_bar = max(d_bar, float(np.linalg.norm(uncertainty.torque_bound(q_d, qd_d))))
            K = self.damping(q_d)
            k_min, k_mean = min(k_min, float(np.linalg.eigvalsh(K)[0])), k_mean + float(np.trace(K)) / (
                self.n * len(X_d))
        rate = self.bandwidth.min() / 4 if adaptation_rate is None else check_positive("adaptation_rate",
                                                                                        adaptation_rate)
        self.adaptation_rate = float(rate)
        scale = np.zeros_like(y)
        acts = y > 1e-12 * max(y.max(initial=0.0), 1e-300)
        # a direction that barely acts on the motion may act 100x more in a transient: its Γ is capped at 100x the
        # largest direction's (1e-2 of the largest y²), so that no sampled update overshoots (a 12-DOF chain did)
        scale[acts] = 1.0 / np.maximum(y[acts] ** 2, 1e-2 * float(y.max(initial=0.0)) ** 2)
        self.Gamma = self.adaptation_rate * k_mean * scale  # diagonal of Γ
        self.torque_bound_max, self.damping_min = d_bar, k_min
        self.dead_zone = None if dead_zone is None else check_positive("dead_zone", dead_zone, allow_zero=True)
        self._reset()

    def _reset(self) -> None:
        self._x = np.zeros(self.D.shape[1])

    def damping(self, q: np.ndarray) -> np.ndarray:
        """``K_D(q) = Λ^½ R̂(q) Λ^½`` (N·m·s/rad), symmetric positive definite."""
        r = self._root
        return r[:, None] * self.model.M(q) * r[None, :]

    @property
    def estimate(self) -> np.ndarray:
        """``x`` (m,): the estimate's coordinates in the declared box (``|x_d| <= 1``)."""
        return self._x.copy()

    def parameters(self) -> np.ndarray:
        """``θ̂ = θ̂_0 + D x`` (11 n): the estimated inertial parameters (:meth:`RobotModel.parameters` order)."""
        return self.theta0 + self.D @ self._x

    def _step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        lam = self.bandwidth
        e, ed = q - q_d, qd - qd_d
        s = ed + lam * e
        qd_r, qdd_r = qd_d - lam * e, qdd_d - lam * ed
        Y = slotine_li_regressor(self.model, q, qd, qd_r, qdd_r)
        r = self._root
        Ks = r * (self.model.M(q) @ (r * s))  # K_D(q) s
        tau = Y @ (self.theta0 + self.D @ self._x) - Ks
        if self._friction is not None:
            tau = tau + self._friction.torque(qd)
        if self.dead_zone is not None:
            adapting = float(np.linalg.norm(s) > self.dead_zone)
        else:  # V̇ < 0 here while adapting: sᵀ K_D s > |s|ᵀ d_max (with nothing declared: wherever s ≠ 0)
            adapting = float(s @ Ks > np.abs(s) @ self.uncertainty.torque_bound(q, qd, t))
        if adapting:
            x = self._x - self.periods[0] * self.Gamma * (self.D.T @ (Y.T @ s))
            self._x = np.clip(x, -1.0, 1.0)  # the projection onto the box (Γ diagonal)
        self.log.record_owned("s", s)
        self.log.record("estimate", self._x)
        self.log.record("adapting", [adapting])
        return tau

    def describe(self) -> dict:
        return {**super().describe(), "bandwidth": self.bandwidth.tolist(),
                "K_D": "sqrt(lambda) R(q) sqrt(lambda)",
                "K_D_min_eigenvalue": self.damping_min,
                "adaptation_rate": self.adaptation_rate, "Gamma": self.Gamma.tolist(),
                "dead_zone": ("s^T K_D(q) s > |s|^T d_max(q, qd)" if self.dead_zone is None else self.dead_zone),
                "torque_bound_max": self.torque_bound_max,
                "directions": list(self.uncertainty.labels)}
