"""Super-twisting (Levant's second-order sliding mode) on the manipulator's sliding surfaces (docs/theory.md §5.2).

Levant (1993, "Sliding order and sliding accuracy in sliding mode control",
Int. J. Control 58(6)): for ``ṡ = w + ρ(t)`` with ``|ρ̇| <= L``,

    w = -k_1 |s|^½ sgn(s) + v,      v̇ = -k_2 sgn(s)

brings ``s`` and ``ṡ`` to zero in finite time, with a control that is
continuous (the discontinuity sits in ``v̇``), and ``v → -ρ``: the integral
term reconstructs the perturbation. The gains are the ones the literature
recommends for a Lipschitz perturbation, ``k_1 = 1.5 √L``, ``k_2 = 1.1 L``
(Levant 1998, "Robust exact differentiation via sliding mode technique",
Automatica 34(3); Shtessel, Edwards, Fridman & Levant 2014, *Sliding Mode
Control and Observation*, §4.3). Sampled at period ``T`` (explicit Euler on
``v``), the accuracy is ``|s| = O(T²)``, ``|v + ρ| = O(T)`` (Levant 1993).

On a manipulator (same surface ``s = ė + λe`` and ``λ`` as the other
controllers): ``τ = R̂(q)(q̈_d - λė + w) + ĥ(q, q̇) + f̂(q̇)``, so ``ṡ = w + ρ``
with ``ρ = (R⁻¹R̂ - I)(q̈_d - λė + w) + R⁻¹(ĥ + f̂ - h - f - d)``. ``L`` per
joint is estimated (:func:`perturbation_rate`), not bounded: ``ρ̇`` along
the desired motion, for plants of the declared set (its vertices and
random draws), with a safety factor. ``ρ`` depends on ``w`` through
``R⁻¹R̂ - I``, which the scalar theory does not cover, so nothing is
certified.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..errors import InvalidParameter, as_vector, check_positive
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty
from .base import TrackingController


def super_twisting_gains(L) -> tuple[np.ndarray, np.ndarray]:
    """``(k_1, k_2) = (1.5 √L, 1.1 L)`` for ``|ρ̇| <= L`` (Levant 1998; Shtessel et al. 2014, §4.3).

    Parameters
    ----------
    L : float or array
        The bound on the perturbation's rate ``|ρ̇|`` (units of ``s`` per s², ``>= 0``), per channel.
    """
    L = np.asarray(L, dtype=float)
    if np.any(~np.isfinite(L)) or np.any(L < 0):
        raise InvalidParameter(f"L must be finite and >= 0, got {L.tolist()}")
    return 1.5 * np.sqrt(L), 1.1 * L


def super_twisting_step(s: np.ndarray, v: np.ndarray, k1: np.ndarray, k2: np.ndarray,
                        period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(w, v⁺)``: the law ``w = -k_1 |s|^½ sgn(s) + v`` now and ``v`` one period on (``v̇ = -k_2 sgn(s)``,
    Euler).

    Parameters
    ----------
    s : array
        The sliding variable now.
    v : array
        The integral state.
    k1, k2 : arrays
        The gains (:func:`super_twisting_gains`).
    period : float
        The sampling period (s).
    """
    sign = np.sign(s)
    return -k1 * np.sqrt(np.abs(s)) * sign + v, v - period * k2 * sign


def perturbation_rate(unc: ModelUncertainty, trajectory: Trajectory, *, samples: int = 200, plants: int = 8,
                      safety: float = 1.5, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Estimates of ``L_i = max |ρ̇_i|`` (rad/s³) and of ``max |ρ_i(0)|`` (rad/s²) for super-twisting on the
    manipulator (module docstring).

    ``ρ`` on the desired motion (``e = ė = 0``, ``w = 0``): ``ρ = (R⁻¹R̂ - I)
    q̈_d + R⁻¹(ĥ - h + f̂ - f)``, with the friction error at the corners of
    its declared spread, ``f - f̂ = ±b̄ q̇ ± F̄ tanh(q̇/v_s)`` (``b̄ = b_max + m
    b̂``, ``F̄ = F_c,max + m F̂_c``: ``ModelUncertainty.torque_terms``); ``ρ̇``
    by central differences on ``samples`` instants; the largest over the
    nominal and ``plants`` random plants of the set, times ``safety``. The
    declared disturbance is taken as slowly varying (it adds nothing). An
    estimate, never a bound.

    Parameters
    ----------
    unc : ModelUncertainty
        The declared set.
    trajectory : Trajectory
        The desired motion.
    samples : int
        Instants on the motion (``>= 3``).
    plants : int
        Random plants of the set besides the nominal (``>= 0``).
    safety : float
        The factor on the largest rate found (``>= 1``).
    seed : int
        Seeds the plants' draw.
    """
    if not safety >= 1:
        raise InvalidParameter(f"safety must be >= 1, got {safety}")
    if int(samples) < 3 or int(plants) < 0:
        raise InvalidParameter(f"samples must be >= 3 and plants >= 0, got {samples}, {plants}")
    terms = unc.torque_terms
    b_bar = terms.viscous_max + terms.margin * terms.viscous
    F_bar = terms.coulomb_max + terms.margin * terms.coulomb
    v_s = terms.velocity_scale
    times = np.linspace(0.0, trajectory.duration, int(samples))
    rng = np.random.default_rng(seed)
    nominal = unc.nominal
    X_d = [trajectory.evaluate(t) for t in times]
    base = [(nominal.mass_matrix(q_d), nominal.bias(q_d, qd_d)) for q_d, qd_d, _ in X_d]
    L, rho0 = np.zeros(unc.n), np.zeros(unc.n)
    for model in [nominal] + [unc.sample(rng) for _ in range(int(plants))]:
        true = [(model.mass_matrix(q_d), model.bias(q_d, qd_d)) for q_d, qd_d, _ in X_d]
        for sb, sc in itertools.product((-1.0, 1.0), repeat=2):
            rho = np.array([np.linalg.solve(R, R_hat @ qdd_d + h_hat - h - sb * b_bar * qd_d
                                            - sc * F_bar * np.tanh(qd_d / v_s)) - qdd_d
                            for (q_d, qd_d, qdd_d), (R_hat, h_hat), (R, h) in zip(X_d, base, true)])
            L = np.maximum(L, np.abs(np.gradient(rho, times, axis=0)).max(axis=0))
            rho0 = np.maximum(rho0, np.abs(rho[0]))
    return safety * L, safety * rho0


class SuperTwisting(TrackingController):
    """Super-twisting control per joint on ``s = ė + λe``, around the nominal model's computed torque.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set: the nominal model (``R̂``, ``ĥ``), its friction
        (``f̂``), and the set ``L`` is estimated over.
    trajectory : Trajectory
    bandwidth : float or (n,) array
        λ (rad/s), ``> 0``.
    period : float
        Sampling period (s).
    L : float, (n,) array or None
        ``|ρ̇_i| <= L_i`` (rad/s³); ``None``: :func:`perturbation_rate`.
    k1, k2 : float, (n,) array or None
        The gains; default :func:`super_twisting_gains` of ``L``.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> from robosmc.uncertainty import ModelUncertainty
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.1)
    >>> c = SuperTwisting(unc, lkc_trajectory(), bandwidth=20.0, period=1e-3, L=50.0)
    >>> c.k1.round(2).tolist(), c.k2.round(1).tolist()
    ([10.61, 10.61, 10.61], [55.0, 55.0, 55.0])
    """

    name = "super-twisting"

    def __init__(self, uncertainty: ModelUncertainty, trajectory: Trajectory, *, bandwidth, period: float,
                 L=None, k1=None, k2=None) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter(f"uncertainty must be a ModelUncertainty, got {type(uncertainty).__name__}")
        super().__init__(uncertainty.nominal, trajectory, (check_positive("period", period),))
        n = self.n
        self.uncertainty = uncertainty
        self.bandwidth = self._vec("bandwidth", bandwidth, positive=True)
        if L is None:
            # the rate of ρ along the motion, or, if larger, the rate at which v must absorb ρ(0) (it starts at 0)
            # within about 2/λ: the plant's ρ jumps from nothing to ρ(0) when the loop closes
            rate, rho0 = perturbation_rate(uncertainty, trajectory)
            self.L = np.maximum(rate, self.bandwidth * rho0 / 2)
        else:
            self.L = self._vec("L", L)
        g1, g2 = super_twisting_gains(self.L)
        self.k1 = g1 if k1 is None else self._vec("k1", k1)
        self.k2 = g2 if k2 is None else self._vec("k2", k2)
        self._friction = uncertainty.friction if uncertainty.friction.active else None
        self._v = np.zeros(n)

    def _vec(self, name: str, value, *, positive: bool = False) -> np.ndarray:
        v = as_vector(name, value, self.n)  # a scalar is broadcast
        if np.any(v <= 0) if positive else np.any(v < 0):
            raise InvalidParameter(f"{name} must be {'> 0' if positive else '>= 0'}, got {v.tolist()}")
        return v

    def _reset(self) -> None:
        self._v = np.zeros(self.n)

    def _step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        lam = self.bandwidth
        e, ed = q - q_d, qd - qd_d
        s = ed + lam * e
        w, self._v = super_twisting_step(s, self._v, self.k1, self.k2, self.periods[0])
        tau = self.model.rnea(q, qd, qdd_d - lam * ed + w)  # R̂ (q̈_d - λė + w) + ĥ in one pass
        if self._friction is not None:
            tau = tau + self._friction.torque(qd)
        self.log.record_owned("s", s)
        self.log.record("v", self._v)
        return tau

    def describe(self) -> dict:
        return {**super().describe(), "bandwidth": self.bandwidth.tolist(), "L": self.L.tolist(),
                "k1": self.k1.tolist(), "k2": self.k2.tolist()}
