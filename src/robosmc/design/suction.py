"""Suction-control design for manipulators, before any simulation (S85 §3, Appendix).

From a declared :class:`~robosmc.uncertainty.ModelUncertainty`, a desired
trajectory and λ, this computes what the controller will use and what it
guarantees: the gain margins (46)-(48), the gains on the desired trajectory
``k_i(X_d, t)`` (A2)/(A4) with every ``sat`` zero, the boundary layers from
the static or dynamic balance, and the precision certificate per joint over
time (``|e_i| <= 2Φ_i/(eλ)``, ``|ė_i| <= 2.27Φ_i`` for the integral surface). This
is what a user checks first.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidParameter, check_positive
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty, NominalFriction, UncertaintyTooLarge
from . import suction_core as core
from .balance import balance_named
from .bandwidth import bandwidth_limit
from .certificate import BoundaryLayerBound, layer_along
from .bounds import block_diagonal, closed_loop, condition_45
from .delay import cover_delay, delay_terms, delay_window, feedforward_change, jump_change, jump_torque
from .surface import surface_named


@dataclass(frozen=True)
class GainMargins:
    """The per-joint quantities of S85 (46)-(48) and (A1) at one state, with the bounds they come from.

    Attributes
    ----------
    Q : (n, n) array
        ``|R⁻¹R̂ - I| <= Q``; off-diagonal Δ_ij (A1).
    dh : (n,) array
        Bound on ``|R⁻¹Δh|``.
    G : (n,) array
        (47).
    beta : (n,) array
        (48).
    c : (n,) array
        ``2/(β + 1/β)``.
    zeta : (n,) array
        ``(β - 1/β)/(β + 1/β)``.
    beta_min : (n,) array
        (46).
    """

    Q: np.ndarray  # (n, n) |R⁻¹R̂ - I| <= Q; off-diagonal Δ_ij (A1)
    dh: np.ndarray  # (n,) bound on |R⁻¹Δh|
    G: np.ndarray  # (47)
    beta: np.ndarray  # (48)
    c: np.ndarray  # 2/(β + 1/β)
    zeta: np.ndarray  # (β - 1/β)/(β + 1/β)
    beta_min: np.ndarray  # (46)

    @property
    def Delta(self) -> np.ndarray:
        """``Δ_ij`` (A1): ``Q`` with a zero diagonal."""
        return self.Q - np.diag(np.diag(self.Q))


def margins_from_bounds(Q: np.ndarray, dh: np.ndarray, *, one_sided: bool = False,
                        beta_range: np.ndarray | None = None) -> GainMargins:
    """:class:`GainMargins` from the bounds ``Q``, ``dh`` (46)-(48); raises if some ``β_min <= 0``.

    Parameters
    ----------
    Q : (n, n) array
        ``|R⁻¹R̂ - I| <= Q``.
    dh : (n,) array
        ``|R⁻¹Δh| <= dh``.
    one_sided : bool
        ``Q`` is the rigorous Neumann bound (:attr:`~robosmc.design.bounds.ClosedLoopBounds.one_sided`): the
        one-sided ``β_min = (1 + Q_ii)/(1 + 2Q_ii)``. False (``1 - Q_ii``, (46)) holds for any ``Q``.
    beta_range : (2, n) array or None
        ``[β^min, β^max]`` where the bounds give it apart from ``Q`` (a payload in pieces,
        :attr:`~robosmc.design.bounds.ClosedLoopBounds.beta_range`); ``None``: from ``Q``.
    """
    Q = np.ascontiguousarray(Q)
    m = core.margins(Q, bool(one_sided)) if beta_range is None else core.margins_between(
        np.ascontiguousarray(beta_range, dtype=float))
    if m.status != core.DONE:
        raise condition_45(m.beta_min)
    return GainMargins(Q=Q, dh=dh, G=m.G, beta=m.beta, c=m.c, zeta=m.zeta, beta_min=m.beta_min)


def gain_margins(uncertainty: ModelUncertainty, q, qd, t: float = 0.0, *, method: str = "rigorous",
                 M=None, h=None, M_used=None) -> GainMargins:
    """``Δ_ij``, ``dh``, ``G_i``, ``β_i``, ``c_i``, ``ζ_i``, ``β_i^min`` at ``(q, q̇)``.

    ``M_used``: the controller's simplified inertia matrix, if any (see
    :func:`robosmc.design.bounds.closed_loop`).

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set.
    q, qd : (n,) arrays
        The state.
    t : float
        Time (s).
    method : {"rigorous", "first-order", "paper"}
        How R⁻¹ is bounded.
    M, h : arrays or None
        ``R̂(q)``, ``ĥ(q, q̇)`` if already computed.
    M_used : array or None
        The controller's simplified inertia matrix.
    """
    b = closed_loop(uncertainty, q, qd, t, method=method, M=M, h=h, M_used=M_used)
    return margins_from_bounds(b.Q, b.dh, one_sided=b.one_sided, beta_range=b.pieces_range)


def perron_root(B: np.ndarray) -> float:
    """The spectral radius of a square matrix (the Perron root of a nonnegative one), from its eigenvalues.

    Parameters
    ----------
    B : (n, n) array
        The matrix.

    Examples
    --------
    >>> round(perron_root(np.array([[0.0, 0.5], [0.5, 0.0]])), 12)
    0.5
    """
    return float(np.max(np.abs(np.linalg.eigvals(B)))) if B.size else 0.0


def desired_gain(uncertainty: ModelUncertainty, q_d, qd_d, qdd_d, t: float, eta: np.ndarray, *,
                 method: str = "rigorous", structure=None) -> tuple[np.ndarray, GainMargins, float]:
    """``k(X_d, t)`` (A4 with every sat zero: the corrected (50)), the margins there, and Remark 1's Perron root.

    ``k_i(X_d) = β_i (ζ_i |q̈_di| + dh_i + Σ_{j≠i} G_j Δ_ij c_j |q̈_dj| + η_i)``;
    the Perron root is the spectral radius of ``β_i Δ_ij G_j`` (sat replaced
    by 1): below 1, the exact gains are admissible at every state near
    ``q_d`` (Remark 1). ``structure``: joint groups of a block-diagonal
    (decoupled) inertia model.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set.
    q_d, qd_d, qdd_d : (n,) arrays
        The desired state and acceleration.
    t : float
        Time (s).
    eta : float or (n,) array
        η_i.
    method : {"rigorous", "first-order", "paper"}
        How R⁻¹ is bounded.
    structure : sequence of joint groups or None
        A decoupled design.

    Examples
    --------
    >>> from robosmc.models import load
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.05)
    >>> k_desired, g, rho = desired_gain(unc, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0,
    ...                                  np.full(3, 0.1))
    >>> bool(k_desired[0] > 0.05 * 1.0 and rho < 1)
    True
    """
    k_desired, g, remark1 = _desired_parts(uncertainty, q_d, qd_d, qdd_d, t, eta, method, structure)
    return k_desired, g, perron_root(remark1)


def _desired_parts(uncertainty, q_d, qd_d, qdd_d, t, eta, method, structure):
    """:func:`desired_gain` with Remark 1's matrix ``β_i Δ_ij G_j`` in place of its Perron root (a table takes
    all its roots in one call)."""
    model = uncertainty.nominal
    q_d, qd_d, qdd_d = (np.asarray(x, dtype=float) for x in (q_d, qd_d, qdd_d))
    M = model.M(q_d)
    h = model.h(q_d, qd_d)
    M_used = None if structure is None else block_diagonal(M, structure)
    g = gain_margins(uncertainty, q_d, qd_d, t, method=method, M=M, h=h, M_used=M_used)
    n = model.n
    zero = np.zeros(n)
    eta = np.ascontiguousarray(np.broadcast_to(np.asarray(eta, dtype=float), (n,)))
    m = core.Margins(core.DONE, g.beta_min, g.beta, g.G, g.c, g.zeta)
    k_desired = core.gain_numerator(g.Q, g.dh, m, -qdd_d, zero, zero, eta, 1.0)
    return k_desired, g, core.gain_matrix(g.Q, g.beta, g.G, np.ones(n))


def _check_prediction(n: int, bandwidth, period, surface: str, balance: str):
    """λ per joint, the period, the surface and the balance, checked."""
    lam_j = np.ascontiguousarray(np.broadcast_to(np.asarray(bandwidth, dtype=float), (n,)))
    if np.any(~np.isfinite(lam_j)) or np.any(lam_j <= 0):
        raise InvalidParameter(f"bandwidth must be finite and > 0, got {bandwidth!r}")
    surface = surface_named(surface)
    if balance not in ("static", "dynamic"):
        raise InvalidParameter(f"balance must be 'static' or 'dynamic' for a prediction, got {balance!r}")
    T = check_positive("period", period)
    return lam_j, T, surface, balance_named(balance, T)


def desired_rows(unc: ModelUncertainty, trajectory: Trajectory, t: np.ndarray, eta, bounds: str,
                 structure) -> dict:
    """Per time of ``t``: ``k(X_d)`` and its margins (G, β, c, ζ, β_min), Remark 1's spectral radius, and the
    terms of the delay's cover (:func:`robosmc.design.delay.delay_terms`: ``sens``, ``inverse``, ``tau_d``)."""
    n = unc.n
    eta = np.broadcast_to(np.asarray(eta, dtype=float), (n,))
    rows = {k: np.empty((t.size, n)) for k in ("k_desired", "G", "beta", "c", "zeta", "beta_min", "tau_d")}
    rows.update(rho=np.empty(t.size), sens=np.empty((t.size, n, n)), inverse=np.empty((t.size, n, n)),
                qdd_d=np.empty((t.size, n)))
    friction = unc.friction if unc.friction.active else None
    remark1 = np.empty((t.size, n, n))
    for k in range(t.size):
        q_d, qd_d, qdd_d = trajectory.evaluate(t[k])
        rows["k_desired"][k], g, remark1[k] = _desired_parts(unc, q_d, qd_d, qdd_d, t[k], eta, bounds, structure)
        for key in ("G", "beta", "c", "zeta", "beta_min"):
            rows[key][k] = getattr(g, key)
        rows["qdd_d"][k] = qdd_d
        M = unc.nominal.M(q_d)
        h = unc.nominal.h(q_d, qd_d) + (0.0 if friction is None else friction.torque(qd_d))
        rows["sens"][k], rows["inverse"][k], rows["tau_d"][k] = delay_terms(
            q_d, qd_d, qdd_d, g, bounds, M if structure is None else block_diagonal(M, structure), h)
    rows["rho"][:] = np.abs(np.linalg.eigvals(remark1)).max(axis=1) if t.size else 0.0  # perron_root, per row
    return rows


def resolved_friction(unc: ModelUncertainty, trajectory: Trajectory, window: float) -> ModelUncertainty:
    """``unc`` with its modelled friction's ``v_s`` resolved by the hold and delay ``window`` (θ = T + D, s):
    :meth:`~robosmc.uncertainty.NominalFriction.for_sampling`, from ``max_i |R̂⁻¹|_ij`` at 50 times."""
    if not unc.friction.active:
        return unc
    q = trajectory.evaluate(np.linspace(0.0, trajectory.duration, 50))[0]
    mobility = np.max([np.abs(np.linalg.inv(unc.nominal.M(qk))).max(axis=0) for qk in q], axis=0)
    fr = unc.friction.for_sampling(window, mobility)
    # a viscous compensation the sampling cannot resolve (its loop gain 4 n θ b̂_j m_j above 1/8) is not made:
    # that joint's b̂ becomes a bound, (1 + m) b̂ |q̇|, beside the others
    drop = 4.0 * unc.n * window * fr.viscous * mobility > 0.125
    if not drop.any():
        return replace(unc, friction=fr)
    kept = NominalFriction(np.where(drop, 0.0, fr.viscous), fr.coulomb, fr.margin, fr.velocity_scale)
    return replace(unc, friction=kept, viscous=unc.viscous + np.where(drop, (1 + fr.margin) * fr.viscous, 0.0))


def covered_gains(rows: dict, rho: float, lam: np.ndarray, period: float, delay: float, balance, friction=None,
                  order: int = 3, jump=None):
    """``(k(X_d), δ̄)`` per row: times ρ (Remark 2), the sampling and the delay covered (theory §3.3).

    The layer feedback's gain is the balance's (:mod:`robosmc.design.balance`: ``k̄ = λΦ/β`` with the dynamic
    balance, whose Φ lags a falling ``k(X_d)``; ``k`` with the static one); ``friction``: the compensated
    :class:`~robosmc.uncertainty.NominalFriction` (its change over θ joins the bound); ``order`` and ``jump``:
    the surface's order and the torque jump the declaration admits (its ``u₀`` follows ``ṡ``,
    :func:`~robosmc.design.delay.jump_change`; none with ``jump=None``).
    """
    theta = period + delay
    a = feedforward_change(rows["tau_d"], rows["inverse"], delay_window(period, delay))
    beta = rows["beta"]
    if jump is not None:
        a = a + jump_change(jump, rows["sens"], beta, rows["inverse"], lam, theta, order)
    comp = None if friction is None or not friction.active else (
        np.abs(rows["inverse"]), theta * np.broadcast_to(friction.slope(), (beta.shape[1],
                                                                            )), np.abs(rows["qdd_d"]))
    return cover_delay(rows["k_desired"], rows["sens"], rows["G"], a, lam, theta, rho,
                       feedback=balance.cover_feedback(beta, lam), friction=comp)


def _certificate_along(Phi: np.ndarray, lam: np.ndarray, T: float, order: int):
    """The certificate on ``|e|`` and ``|ė|`` per sample (:class:`BoundaryLayerBound`)."""
    f = BoundaryLayerBound(order, T, channels=Phi.shape[1])
    f.reset(Phi[0], lam)  # discretised for λ, which stays: then each tick's bound, and one sample on
    return layer_along(f.state, np.ascontiguousarray(Phi, dtype=float))


@dataclass(frozen=True)
class PrecisionPrediction:
    """The certificate over time, before simulation (arrays time-first, one column per joint).

    Attributes
    ----------
    t : (N,) array
        Tick times (s).
    k_desired : (N, n) array
        ``k(X_d)``.
    beta : (N, n) array
        β on the trajectory.
    Phi : (N, n) array
        The boundary layers.
    error_bound, velocity_bound : (N, n) arrays
        The certificate on ``|e_i|`` (rad) and ``|ė_i|`` (rad/s).
    perron_root : (N,) array
        Remark 1's spectral radius per tick.
    bandwidth : (n,) array
        λ.
    surface, balance : str
        As designed.
    """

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


def predict_precision(uncertainty: ModelUncertainty, trajectory: Trajectory, *, bandwidth: float, period: float,
                      duration: float | None = None, surface: str = "integral", balance: str = "dynamic",
                      bounds: str = "rigorous", eta=0.1, gain_scale: float = 1.0, structure=None,
                      delay: float = 0.0) -> PrecisionPrediction:
    """The precision certificate per joint over time, on the desired trajectory.

    Φ follows the static balance (``Φ_i = max_t β_i k_i(X_d)/λ``) or the
    dynamic balance (27)-(30) evaluated at the desired states, advanced by
    the same exact per-sample update the controller uses; the bounds are
    :class:`~robosmc.design.BoundaryLayerBound` (``2Φ/(eλ)``, ``2.27Φ`` for a
    constant Φ with the integral surface). The controller's own Φ differs
    only through β at the actual state.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set.
    trajectory : Trajectory
        The desired motion.
    bandwidth : float or (n,) array
        λ (rad/s), per joint or one for all.
    period : float
        Sampling period (s): the prediction's time step.
    duration : float or None
        Span (s); default the trajectory's duration.
    surface : {"integral", "plain"}
        ``s = ė + 2λe + λ²∫e`` (37) or ``s = ė + λe``.
    balance : {"static", "dynamic"}
        Static (22)-(23) or dynamic (27)-(30) balance.
    bounds : {"rigorous", "first-order", "paper"}
        How ``R⁻¹`` is bounded (:func:`robosmc.design.bounds.closed_loop`).
    eta : float or (n,) array
        η_i > 0 of the sliding condition.
    gain_scale : float
        ρ of Remark 2 (the controller's ``rho``): every ``k(X_d)`` times it.
    structure : sequence of joint groups or None
        A decoupled (block-diagonal) design.
    delay : float
        Declared delay (s) beyond the hold, covered with it (theory §3.3).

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
    lam_j, T, surf, bal = _check_prediction(uncertainty.n, bandwidth, period, surface, balance)
    span = check_positive("duration", duration if duration is not None else trajectory.duration)
    t = tick_times(span, T)
    D = check_positive("delay", delay, allow_zero=True)
    unc = resolved_friction(uncertainty, trajectory, T + D)  # as the controller resolves it
    rows = desired_rows(unc, trajectory, t, eta, bounds, structure)
    k_desired, Phi, eb, vb = _along(rows, unc, lam_j, T, D, bal, surf, gain_scale)
    return PrecisionPrediction(t=t, k_desired=k_desired, beta=rows["beta"], Phi=Phi, error_bound=eb,
                               velocity_bound=vb, perron_root=rows["rho"], bandwidth=lam_j.copy(), surface=surface,
                               balance=balance)


def tick_times(span: float, period: float) -> np.ndarray:
    """The tick times ``k T`` of ``[0, span]`` (``span`` a whole number of periods, to rounding)."""
    return np.arange(int(np.floor(span / period + 1e-9)) + 1) * period


def _along(rows: dict, unc: ModelUncertainty, lam: np.ndarray, T: float, delay: float, balance, surface,
           rho: float = 1.0):
    """``(k(X_d), Φ, |e| bound, |ė| bound)`` per tick of the desired ``rows``: the gains covered
    (:func:`covered_gains`), the balance's Φ along them, the certificate of the layers."""
    k_desired, _ = covered_gains(rows, rho, lam, T, delay, balance, unc.friction, surface.order, jump_torque(unc))
    Phi = balance.layers_along(k_desired, rows["beta"], lam)
    eb, vb = _certificate_along(Phi, lam, T, surface.order)
    return k_desired, Phi, eb, vb


@dataclass(frozen=True)
class PrecisionDesign:
    """The bandwidth per joint that achieves a required precision, or why none does.

    Attributes
    ----------
    required : (n,) array
        The precision asked for (rad), per joint.
    bandwidth : (n,) array
        The smallest λ_j (rad/s) whose certificate meets it, or the limit where none does.
    certificate : (n,) array
        The certificate's maximum over the motion at that λ (rad).
    feasible : (n,) bool array
        Whether the joint's requirement is met within the limit.
    limit : DesignValue
        The largest admissible λ (structural mode, sampling, delay: Remark 1).
    """

    required: np.ndarray
    bandwidth: np.ndarray
    certificate: np.ndarray
    feasible: np.ndarray
    limit: object

    def summary(self) -> str:
        """One line per joint, for the command line."""
        limit = float(self.limit)
        lines = [f"precision-first design (lambda <= {limit:.4g} rad/s: {self.limit.explanation}):"]
        for j, (r, lam, c, ok) in enumerate(zip(self.required, self.bandwidth, self.certificate, self.feasible)):
            why = ("at the limit" if lam >= limit * (1 - 1e-6) else
                   "its smallest below the limit: a larger lambda makes the covered hold and delay grow k(X_d)")
            lines.append(f"  joint {j + 1}: |e| <= {r:.3g} rad " + (
                f"needs lambda = {lam:.4g} rad/s (certificate {c:.3g} rad)" if ok else
                f"IMPOSSIBLE within the limit {limit:.4g} rad/s: the certificate is {c:.3g} rad at lambda = "
                f"{lam:.4g} rad/s ({why}); a faster sampling, a slower motion or a smaller declaration may meet "
                f"it (robosmc design --precision with --rates and --slower searches them)"))
        return "\n".join(lines)


def bandwidth_for_precision(uncertainty: ModelUncertainty, trajectory: Trajectory, precision, *, period: float,
                            structural_frequency: float | None = None, delay: float = 0.0,
                            surface: str = "integral", balance: str = "dynamic", bounds: str = "rigorous", eta=0.1,
                            structure=None, scaling: str = "auto", tolerance: float = 1e-3,
                            duration: float | None = None) -> PrecisionDesign:
    """The per-joint λ (and so the boundary layers) that achieve ``precision``, within the bandwidth limits.

    Each joint's certificate (:func:`predict_precision`, ``0.74Φ/λ`` with ``Φ`` about ``βk/λ``) falls as λ
    rises until the covered hold and delay make ``k(X_d)`` grow (theory §3.3); below the λ of its smallest
    certificate (within Remark 1's limit, :func:`~robosmc.design.bandwidth_limit`) a bisection per joint finds
    the smallest λ_j that meets the requirement, to ``tolerance`` relative; where none does, the joint is
    infeasible and its smallest certificate is the precision achievable.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set.
    trajectory : Trajectory
        The desired motion.
    precision : float or (n,) array
        Required ``|e_i|`` (rad), per joint or one for all.
    period : float
        Sampling period (s).
    structural_frequency, delay : float or None, float
        Lowest unmodeled structural mode (Hz); processing delay (s), covered with the hold.
    surface, balance, bounds, eta, structure, scaling
        As in :func:`predict_precision`; ``scaling`` (``"auto"``, ``"off"``): Remark 2's (:func:`remark2_scale`).
    tolerance : float
        Relative accuracy of each λ_j.
    duration : float or None
        The span the certificate holds over (s; default the motion's): a run past the motion holds its end,
        where a slow joint's certificate may still grow.

    Raises
    ------
    UncertaintyTooLarge
        Where the controller would refuse the declaration whatever λ (``ρ(P) >= 1``, ``β_min <= 0``, the
        Remark 1 test with ``scaling="off"``).

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.03)
    >>> d = bandwidth_for_precision(unc, lkc_trajectory(), 0.01, period=0.002)
    >>> bool(d.feasible.all() and np.all(d.certificate <= 0.01))
    True
    """
    n = uncertainty.n
    need = np.broadcast_to(np.asarray(precision, dtype=float), (n,)).copy()
    if np.any(~np.isfinite(need)) or np.any(need <= 0):
        raise InvalidParameter(f"precision must be finite and > 0 rad per joint, got {precision!r}")
    _, T, surf, bal = _check_prediction(n, 1.0, period, surface, balance)
    limit = bandwidth_limit(structural_frequency=structural_frequency, sampling_rate=1 / T, delay=delay)
    span = trajectory.duration if duration is None else check_positive("duration", duration)
    certificate = _certificate_of(uncertainty, trajectory, T, delay, surf, bal, bounds, eta, structure, scaling,
                                  span)
    hi, feasible = _smallest_bandwidth(certificate, need, _best_bandwidth(certificate, limit.value, n), tolerance)
    return PrecisionDesign(required=need, bandwidth=hi, certificate=certificate(hi), feasible=feasible,
                           limit=limit)


def _certificate_of(uncertainty, trajectory, T: float, delay: float, surf, bal, bounds, eta, structure, scaling,
                    span: float):
    """``λ -> max over [0, span] of the certificate per joint`` (inf where the delay's loop gain reaches 1,
    theory §3.3), the desired rows computed once, Remark 2's ρ as the controller applies it."""
    unc = resolved_friction(uncertainty, trajectory, T + delay)
    rows = _span_rows(unc, trajectory, tick_times(span, T), eta, bounds, structure)
    rho = remark2_scale(float(rows["rho"].max()), scaling)

    def certificate(lam):
        try:
            return _along(rows, unc, lam, T, delay, bal, surf, rho)[2].max(axis=0)
        except UncertaintyTooLarge:  # no certificate
            return np.full(uncertainty.n, np.inf)

    return certificate


def _span_rows(unc: ModelUncertainty, trajectory: Trajectory, t: np.ndarray, eta, bounds: str, structure) -> dict:
    """:func:`desired_rows` at the times ``t``, which may go on past the motion's end (its end state held): there
    the first two rows are computed and, where they are equal, repeated; else every row is. A row is a function of
    the desired state alone unless the declaration has a time-dependent bound (``extra_torque``,
    ``extra_acceleration``, functions of ``t``): then every row is computed."""
    moving = int(np.searchsorted(t, trajectory.duration, side="right"))  # the ticks up to the motion's end
    timed = unc.extra_torque is not None or unc.extra_acceleration is not None
    if timed or moving + 2 >= t.size:
        return desired_rows(unc, trajectory, t, eta, bounds, structure)
    head = desired_rows(unc, trajectory, t[:moving + 2], eta, bounds, structure)
    if not all(np.array_equal(v[-1], v[-2]) for v in head.values()):
        return desired_rows(unc, trajectory, t, eta, bounds, structure)
    rest = t.size - (moving + 2)
    return {k: np.concatenate([v, np.repeat(v[-1:], rest, axis=0)]) for k, v in head.items()}


def remark2_scale(perron_root: float, scaling: str = "auto") -> float:
    """The controller's Remark 2 factor ``ρ``: 1 below a Perron root of 1, ``1.1 ρ₁`` from it (``"auto"``); with
    ``scaling="off"`` a Perron root of 1 or more is a refusal (S85 Remark 1)."""
    if perron_root < 1.0:
        return 1.0
    if scaling == "off":
        raise UncertaintyTooLarge(f"the exact gains are not guaranteed admissible: the Perron root of beta_i "
                                  f"Delta_ij G_j reaches {perron_root:.3g} >= 1 on the trajectory (Remark 1 test) "
                                  f"and scaling is off; enable scaling='auto' (Remark 2)", term="remark1")
    return 1.1 * perron_root


def _best_bandwidth(certificate, limit: float, n: int) -> np.ndarray:
    """Per joint, the λ within the limit where the certificate is smallest (a grid of one λ for all joints).

    With the hold and delay covered, Φ ~ k0 / (λ (1 - c λθ)) falls with λ, then grows again (theory §3.3).
    """
    grid = float(limit) * (1 - 1e-9) * np.logspace(-2, 0, 25)
    scan = np.array([certificate(np.full(n, lm)) for lm in grid])
    return grid[np.argmin(scan, axis=0)]


def _smallest_bandwidth(certificate, need: np.ndarray, lam_max: np.ndarray, tolerance: float):
    """Per joint, the smallest λ in ``(0, lam_max_j]`` with ``certificate(λ) <= need`` (bisection, all joints at
    once, the infeasible ones held at ``lam_max_j``); ``(λ, feasible)``, λ = ``lam_max_j`` where even that
    does not meet the need. The joints couple (the delay's cover, theory §3.3), so the result is checked as
    a whole and any joint it fails is raised towards ``lam_max_j`` until it passes."""
    n = need.size
    cap = np.array(lam_max, dtype=float)
    hi = cap.copy()
    feasible = certificate(hi) <= need
    lo = np.full(n, 1e-3) * cap
    while np.any(feasible & (hi - lo > tolerance * hi)):
        mid = np.where(feasible, 0.5 * (lo + hi), hi)
        ok = certificate(mid) <= need
        hi = np.where(feasible & ok, mid, hi)
        lo = np.where(feasible & ~ok, mid, lo)
    failing = feasible & (certificate(hi) > need)
    while failing.any():
        hi = np.where(failing, np.minimum(hi * (1 + tolerance), cap), hi)
        feasible = feasible & ~(failing & (hi >= cap))
        failing = feasible & (certificate(hi) > need)
    # the joints couple: one lowered λ can bring another joint's certificate within its need, so feasibility is
    # read off the λ returned, never from the first look at the caps
    return hi, certificate(hi) <= need


@dataclass(frozen=True)
class AppendixConditions:
    """The Appendix's admissibility and compatibility conditions at one state and one true robot (S85 A7-A10).

    Attributes
    ----------
    a7_minors : (n,) array
        Leading principal minors of ``A₀' = diag(β_min) - Δ`` (the worst case ``χ_j = 1`` of (A7)): all
        positive makes ``-A₀'`` a Metzler matrix with an M-matrix negative, i.e. (A7) for every
        ``0 <= χ_j <= 1``, and every gain vector of (A5) admissible.
    a8_det : float
        ``det R̂`` (A8).
    a10_det : float
        ``det(R⁻¹R̂)`` of the true robot (A9)/(A10).
    compatible : bool
        The true ``R⁻¹R̂`` lies inside the bounds the design uses: diagonal ``>= β_min``, off-diagonal
        magnitudes ``<= Δ_ij``; then (A7) implies (A10) (a matrix whose comparison matrix is an M-matrix has
        a determinant of the sign of its diagonal's product).
    """

    a7_minors: np.ndarray
    a8_det: float
    a10_det: float
    compatible: bool

    @property
    def a7(self) -> bool:
        return bool(np.all(self.a7_minors > 0))


def appendix_conditions(uncertainty: ModelUncertainty, true_model, q, qd, t: float = 0.0) -> AppendixConditions:
    """(A7)-(A10) at ``(q, q̇)`` for the declared set and one true robot drawn from it.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declared set (its nominal model is ``R̂``).
    true_model : RobotModel
        A true robot (its ``R``).
    q, qd : (n,) arrays
        The state.
    t : float
        Time (s).
    """
    m = gain_margins(uncertainty, q, qd, t)
    A0 = np.diag(m.beta_min) - m.Delta
    minors = np.array([np.linalg.det(A0[:k, :k]) for k in range(1, A0.shape[0] + 1)])
    R_hat, R = uncertainty.nominal.mass_matrix(q), true_model.mass_matrix(q)
    E = np.linalg.solve(R, R_hat)  # R⁻¹R̂: its rows are L_iᵀ R̂_j
    off = np.abs(E - np.diag(np.diag(E)))
    tol = 1e-12 * (1 + np.abs(E).max())
    compatible = bool(np.all(np.diag(E) >= m.beta_min - tol) and np.all(off <= m.Delta + tol))
    return AppendixConditions(a7_minors=minors, a8_det=float(np.linalg.det(R_hat)),
                              a10_det=float(np.linalg.det(E)),
                              compatible=compatible)
