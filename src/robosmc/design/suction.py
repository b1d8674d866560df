"""Suction-control design for manipulators, before any simulation (S85 §3, Appendix).

From a declared :class:`~robosmc.uncertainty.ModelUncertainty`, a desired
trajectory and λ, this computes what the controller will use and what it
guarantees: the gain margins (46)-(48), the gains on the desired trajectory
``k_i(X_d, t)`` (A2)/(A4) with every ``sat`` zero, the boundary layers from
the static or dynamic balance, and the precision certificate per joint over
time (``|e_i| <= 2Φ_i/λ``, ``|ė_i| <= 4Φ_i`` for the integral surface). This
is what a user checks first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter, check_positive
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty, block_diagonal
from .balance import BoundaryLayerBound, dynamic_balance_step


@dataclass(frozen=True)
class GainMargins:
    """The per-joint quantities of S85 (46)-(48) and (A1) at one state."""

    Delta: np.ndarray  # (n, n) Δ_ij, zero diagonal
    dh: np.ndarray  # (n,) bound on |R⁻¹Δh|
    G: np.ndarray  # (47)
    beta: np.ndarray  # (48)
    c: np.ndarray  # 2/(β + 1/β)
    zeta: np.ndarray  # (β - 1/β)/(β + 1/β)
    beta_min: np.ndarray  # (46)


def gain_margins(uncertainty: ModelUncertainty, q, qd, t: float = 0.0, *, method: str = "rigorous",
                 M=None, h=None, M_used=None) -> GainMargins:
    """``Δ_ij``, ``dh``, ``G_i``, ``β_i``, ``c_i``, ``ζ_i``, ``β_i^min`` at ``(q, q̇)``.

    ``M_used``: the controller's simplified inertia matrix, if any (see
    :meth:`ModelUncertainty.closed_loop`).
    """
    b = uncertainty.closed_loop(q, qd, t, method=method, M=M, h=h, M_used=M_used)
    bmin, bmax = b.beta_min, b.beta_max
    beta = np.sqrt(bmax / bmin)
    Delta = b.Q - np.diag(np.diag(b.Q))
    return GainMargins(Delta=Delta, dh=b.dh, G=1.0 / np.sqrt(bmin * bmax), beta=beta,
                       c=2.0 / (beta + 1.0 / beta), zeta=(beta - 1.0 / beta) / (beta + 1.0 / beta), beta_min=bmin)


def perron_root(B: np.ndarray) -> float:
    """Spectral radius of a nonnegative matrix; the max row sum when that is already < 1 (a bound)."""
    rows = float(B.sum(axis=1).max()) if B.size else 0.0
    if rows < 1.0:
        return rows
    return float(np.max(np.abs(np.linalg.eigvals(B))))


def desired_gain(uncertainty: ModelUncertainty, q_d, qd_d, qdd_d, t: float, eta: np.ndarray, *,
                 method: str = "rigorous", structure=None) -> tuple[np.ndarray, GainMargins, float]:
    """``k(X_d, t)`` (A4 with every sat zero), the margins there, and Remark 1's Perron root.

    ``k_i(X_d) = β_i (ζ_i |q̈_di| + dh_i + Σ_{j≠i} G_j Δ_ij c_j |q̈_dj| + η_i)``;
    the Perron root is that of ``β_i Δ_ij G_j`` (sat replaced by 1): below 1,
    the exact gains are admissible at every state near ``q_d`` (Remark 1).
    ``structure``: joint groups of a block-diagonal (decoupled) inertia model.
    """
    model = uncertainty.nominal
    M = model._M(q_d).copy()
    h = model._h(q_d, qd_d).copy()
    M_used = None if structure is None else block_diagonal(M, structure)
    g = gain_margins(uncertainty, q_d, qd_d, t, method=method, M=M, h=h, M_used=M_used)
    a = np.abs(qdd_d)
    kd = g.beta * (g.zeta * a + g.dh + g.Delta @ (g.G * g.c * a) + eta)
    return kd, g, perron_root(g.beta[:, None] * g.Delta * g.G[None, :])


@dataclass(frozen=True)
class PrecisionPrediction:
    """The certificate over time, before simulation (arrays time-first, one column per joint)."""

    t: np.ndarray
    k_desired: np.ndarray
    beta: np.ndarray
    Phi: np.ndarray
    error_bound: np.ndarray
    velocity_bound: np.ndarray
    perron_root: np.ndarray
    bandwidth: np.ndarray
    surface: str
    balance: str

    @property
    def max_error_bound(self) -> np.ndarray:
        """Worst ``|e_i|`` bound over the run (rad), per joint."""
        return self.error_bound.max(axis=0)

    def summary(self) -> str:
        """One line per joint, for the command line."""
        lam = ", ".join(f"{x:g}" for x in np.unique(self.bandwidth))
        lines = [f"lambda = {lam} rad/s, {self.surface} surface, {self.balance} balance:"]
        for i in range(self.Phi.shape[1]):
            lines.append(f"  joint {i + 1}: |e| <= {self.error_bound[:, i].max():.3g} rad (max over the run), "
                         f"mean {self.error_bound[:, i].mean():.3g} rad; k(X_d) in "
                         f"[{self.k_desired[:, i].min():.3g}, {self.k_desired[:, i].max():.3g}]")
        return "\n".join(lines)


def predict_precision(
    uncertainty: ModelUncertainty,
    trajectory: Trajectory,
    *,
    bandwidth: float,
    period: float,
    duration: float | None = None,
    surface: str = "integral",
    balance: str = "dynamic",
    bounds: str = "rigorous",
    eta=0.1,
    scaling: float = 1.0,
    structure=None,
) -> PrecisionPrediction:
    """The precision certificate per joint over time, on the desired trajectory.

    Φ follows the static balance (``Φ_i = max_t β_i k_i(X_d)/λ``) or the
    dynamic balance (27)-(30) evaluated at the desired states, advanced by
    the same exact per-sample update the controller uses; the bounds are
    :class:`~robosmc.design.BoundaryLayerBound` (``2Φ/λ``, ``4Φ`` for a
    constant Φ with the integral surface). While the state stays in the
    layers (which the sliding condition guarantees) the controller's own Φ
    differs from this prediction only through β at the actual state.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> from robosmc.uncertainty import ModelUncertainty
    >>> p = predict_precision(ModelUncertainty.links(load("lkc3"), 0.1), lkc_trajectory(),
    ...                       bandwidth=20.0, period=0.01)
    >>> p.error_bound.shape
    (201, 3)
    """
    lam_j = np.broadcast_to(np.asarray(bandwidth, dtype=float), (uncertainty.n,))
    if np.any(~np.isfinite(lam_j)) or np.any(lam_j <= 0):
        raise InvalidParameter(f"bandwidth must be finite and > 0, got {bandwidth!r}")
    T = check_positive("period", period)
    if surface not in ("integral", "plain"):
        raise InvalidParameter(f"surface must be 'integral' or 'plain', got {surface!r}")
    if balance not in ("static", "dynamic"):
        raise InvalidParameter(f"balance must be 'static' or 'dynamic' for a prediction, got {balance!r}")
    span = check_positive("duration", duration if duration is not None else trajectory.duration)
    N = int(np.floor(span / T + 1e-9)) + 1
    n = uncertainty.n
    eta = np.broadcast_to(np.asarray(eta, dtype=float), (n,))
    t = np.arange(N) * T
    kd, beta, rho = np.empty((N, n)), np.empty((N, n)), np.empty(N)
    for k in range(N):
        q_d, qd_d, qdd_d = trajectory.evaluate(t[k])
        kd[k], g, rho[k] = desired_gain(uncertainty, q_d, qd_d, qdd_d, t[k], eta, method=bounds, structure=structure)
        beta[k] = g.beta
    kd = scaling * kd
    order = 3 if surface == "integral" else 2
    Phi = np.empty((N, n))
    if balance == "static":
        Phi[:] = (beta * kd).max(axis=0) / lam_j
    else:
        Phi[0] = beta[0] * kd[0] / lam_j
        for k in range(1, N):
            Phi[k] = [dynamic_balance_step(p, kk, b, lm, T)
                      for p, kk, b, lm in zip(Phi[k - 1], kd[k - 1], beta[k - 1], lam_j)]
    eb, vb = np.empty((N, n)), np.empty((N, n))
    for i in range(n):
        f = BoundaryLayerBound(order, T)
        f.reset(Phi[0, i], lam_j[i])
        for k in range(N):
            b = f.bound(Phi[k, i], lam_j[i])
            eb[k, i], vb[k, i] = b[-2], b[-1]
            f.step(Phi[k, i], lam_j[i])
    return PrecisionPrediction(t=t, k_desired=kd, beta=beta, Phi=Phi, error_bound=eb, velocity_bound=vb,
                               perron_root=rho, bandwidth=lam_j.copy(), surface=surface, balance=balance)
