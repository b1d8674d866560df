"""Suction control of manipulators (S85 §3 and Appendix; docs/theory.md §3).

``τ = R̂ u + ĥ`` (35) with, per joint i (general case, eq. 49),

    u_i = -G_i [c_i u_i0 + k̄_i sat(s_i/Φ_i)],   c_i = 2/(β_i + 1/β_i),

where, for the integral surface (37) ``s_i = ė_i + 2λe_i + λ²∫e_i``
(``x = ∫e``, order 3) or the plain one ``s_i = ė_i + λe_i`` (``x = e``,
order 2), ``u_i0 = -q̈_di + Σ_{p>=1} C(n-1,p) λ^(p-1)(λ x^(n-p) + p λ̇ x^(n-p-1))``
(static λ: ``-q̈_di + 2λė_i + λ²e_i``, (A2)), so that ``ṡ_i = q̈_i + u_i0``.

The uncertainty quantities come from a
:class:`~robosmc.uncertainty.ModelUncertainty` at the current state:
``β_i^min = 1 - Q_ii``, ``β_i^max = 1 + Q_ii`` (46), ``Δ_ij = Q_ij`` (A1),
``G_i = (β_i^min β_i^max)^(-1/2)`` (47), ``β_i = (β_i^max/β_i^min)^(1/2)`` (48),
``ζ_i = (β_i - 1/β_i)/(β_i + 1/β_i)``, and ``dh_i >= |R⁻¹Δh|_i``.

Gains (``gains=``):

``"exact"`` (Appendix)
    ``k = A⁻¹ k'`` (A5) with
    ``k'_i = β_i(ζ_i|u_i0| + dh_i + Σ_{j≠i} G_j Δ_ij |c_j u_j0 + (λΦ_j/β_j - k_j(X_d)) sat_j| + η_i)`` (A4)
    and ``A_ii = 1``, ``A_ij = -β_i G_j Δ_ij |sat_j|``; ``k`` is admissible iff
    the spectral radius of ``I - A`` is below 1 (A's real eigenvalues
    positive, the Metzler argument). With the static balance the
    ``λΦ_j/β_j - k_j(X_d)`` term is zero (``k̄ = k``).
``"simplified"``
    (A2) on the desired trajectory, the corrected (50) of docs/theory.md §3:
    ``k_i = β_i(ζ_i|q̈_di| + dh_i + Σ_{j≠i} Δ_ij G_j c_j |q̈_dj| + η_i)`` (plus
    ``ζ_i`` times the λ̇ terms when λ varies), with every margin (Δ, dh,
    G, β) taken at the desired state, tabulated off line: the paper's
    "off-line worst-case analysis" practice. No bound is evaluated at the
    measured state, so the step costs little more than computed torque;
    nothing is guaranteed off the trajectory (the paper found it adequate
    in practice; ``s85-manipulator`` measures how often (26) fails).

On the desired trajectory every ``sat`` vanishes, so both give
``k_i(X_d) = β_i(ζ_i|q̈_di| + dh_i + Σ_{j≠i} G_j Δ_ij c_j |q̈_dj| + η_i)`` at
``(q_d, q̇_d)``; it is tabulated once per tick of the desired trajectory
(``horizon``) and drives the boundary layers (``balance=``): ``"static"``
``Φ_i = max_t β_i k_i(X_d) / λ``; ``"dynamic"`` (27)-(30), the exact
exponential update of :func:`robosmc.design.dynamic_balance_step`;
``"time-varying-lambda"``: λ(t) through the critically damped filter and
the λ̇ terms in ``u_i0`` (which also enter ``ζ_i|u_i0|``, the gain increase
of §3.3 Remark 2).

Remark 2 of the Appendix (``scaling``): if ``ρ₁``, the Perron root of
``B̄_ij = β_i Δ_ij G_j`` (i ≠ j) over the trajectory, reaches 1, the
controller multiplies ``k'`` and ``k(X_d)`` by ``ρ = 1.1 max ρ₁`` (so every
Φ by ρ) and uses ``ρ⁻¹ sat(ρ s_j/Φ_j)`` in ``A``, which makes ``A``
admissible; the coupling bound for joint i then holds while every other
``|s_j| <= Φ_j/ρ``, which is recorded per joint (``scaling_premise``). The certificate uses the thick Φ.

The choices are made once, at construction, as small objects: the gains
(:class:`ExactGains` or :class:`SimplifiedGains`), the balance
(:class:`StaticBalance`, :class:`DynamicBalance`, :class:`VaryingBandwidth`)
and the structure (:class:`Structure`, full or decoupled), so that the
step reads as (35)-(37): surface, gains, torque, certificate, layers. Every
equation they evaluate is one function of :mod:`robosmc.design.suction_core`.

Recorded per tick: ``s``, ``Phi``, ``s_over_Phi``, ``k``, ``kbar``,
``k_desired``, ``beta``, ``G``, ``beta_min``, ``lambda``, ``perron_root``
(an upper bound of the Perron root of ``I - A``, exact when >= 1:
:func:`robosmc.design.suction_core.perron_bound`; nan for the simplified
gains, which do not form ``A``), ``delay_premise_ratio`` (``|R̂⁻¹(τ_k - τ_{k-w})|/δ̄_k`` per joint, the
premise of the sampling and delay's cover, docs/theory.md §3.3: it holds
where <= 1), ``certificate_void`` (1 where that premise fails, where the command exceeds ``torque_limits``, where the declared set cannot be
bounded at the measured state, so the margins of the desired state were
used, or where ``A`` is not admissible there and was scaled at that state
alone: nothing is guaranteed at such a tick), ``precision_bound`` (``|e_i|``) and ``velocity_bound``
(``|ė_i|``): ``2Φ_i/(eλ)`` and ``(2 + 2e⁻²)Φ_i`` for the integral surface
(the exact L1 gains; the paper's ``2Φ_i/λ`` and ``4Φ_i``, docs/theory.md
§2.3), ``Φ_i/λ`` and ``2Φ_i`` for the plain one, for a constant Φ (the
exact filter of :class:`~robosmc.design.BoundaryLayerBound` while Φ moves).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np

from ..design import BandwidthFilter, BoundaryLayerBound, bandwidth_limit, desired_gain, dynamic_balance_rate
from ..design import suction_core as core
from ..design.bounds import METHODS, JacobianWorkspace, block_diagonal, closed_loop
from ..design.delay import DelayAcceleration, delay_window
from ..design.suction import covered_gains, desired_rows, resolved_friction
from ..design.tick_state import no_rigorous, retune, tick_state
from ..errors import InvalidParameter, as_vector, check_positive
from ..models import file_torque_limits
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from .base import RowLog, TrackingController
from ..design.surface import surface_terms

SURFACES = ("integral", "plain")
GAINS = ("exact", "simplified")
BALANCES = ("static", "dynamic", "time-varying-lambda")
SCALINGS = ("auto", "off")


# ----- the structure: which inertia matrix the law uses (S85 §3.1) -------------------------------
@dataclass(frozen=True)
class Structure:
    """The full model (``groups is None``) or a decoupled, block-diagonal one over ``groups``."""

    groups: tuple | None = None

    def inertia(self, M: np.ndarray) -> np.ndarray:
        """The inertia matrix the law multiplies ``u`` by: ``R̂`` or its block-diagonal part."""
        return M if self.groups is None else block_diagonal(M, self.groups)


# ----- the desired trajectory, tabulated once ------------------------------------------------------
@dataclass(frozen=True)
class DesiredTable:
    """Per tick of the desired trajectory: ``k(X_d)``, its margins, and the desired state (off line).

    Rows ``k`` are the tick times ``k T``; later ticks are computed on line.
    ``sens``, ``inverse``, ``tau_d``: :func:`robosmc.design.delay.delay_terms`
    per tick; ``dbar``: the delay's acceleration bound once covered (:meth:`covered`).
    """

    kd: np.ndarray  # (ticks, n) k(X_d), times ρ
    bkd: np.ndarray  # (ticks, n) β k(X_d), times ρ
    G: np.ndarray
    beta: np.ndarray
    c: np.ndarray
    zeta: np.ndarray
    beta_min: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    qdd_d: np.ndarray
    perron_root_max: float  # Remark 1 over the table, before any scaling
    sens: np.ndarray  # (ticks, n, n) ∂k(X_d)/∂(acceleration bound), before ρ
    inverse: np.ndarray  # (ticks, n, n) R̂⁻¹ of the inertia the law multiplies u by
    tau_d: np.ndarray  # (ticks, n) the nominal feedforward on the desired trajectory
    dbar: np.ndarray | None = None  # (ticks, n) the sampling and delay's acceleration bound (rad/s²)

    @classmethod
    def build(cls, unc: ModelUncertainty, trajectory: Trajectory, eta, *, period: float, ticks: int, method: str,
              groups) -> "DesiredTable":
        t = np.arange(ticks) * period
        rows = desired_rows(unc, trajectory, t, eta, method, groups)
        rho = rows.pop("rho")
        desired = tuple(np.ascontiguousarray(a) for a in trajectory.evaluate(t))
        rows["qdd_d"] = desired[2]
        return cls(bkd=rows["beta"] * rows["kd"], q_d=desired[0], qd_d=desired[1],
                   perron_root_max=float(rho.max()), **rows)

    def covered(self, rho: float, lam: np.ndarray, period: float, delay: float, balance: str,
                friction) -> "DesiredTable":
        """The table with ``k(X_d)`` times ρ (Remark 2) and the sampling and delay covered (theory §3.3)."""
        kd, dbar = covered_gains(vars(self), rho, lam, period, delay, balance, friction)
        return DesiredTable(**{**vars(self), "kd": kd, "bkd": self.beta * kd, "dbar": dbar})

    @property
    def ticks(self) -> int:
        return self.kd.shape[0]


@dataclass(frozen=True)
class SuctionDesign:
    """The off-line part of a suction controller: the covered desired-trajectory table and Remark 2's ρ.

    It depends on the declaration, the motion, λ, the period, the declared
    delay, the bounds, the balance, η, the structure and the horizon, never
    on the plant: one design serves every plant of a Monte Carlo. Pass it as
    ``SuctionController(..., design=other.design)`` with the same
    arguments (only its shape is checked; the sweep's cache keys designs by
    a fingerprint of everything they depend on,
    :class:`robosmc.experiments.designs.DesignCache`).

    Attributes
    ----------
    table : DesiredTable
        Per tick: ``k(X_d)`` (times ρ, delay covered), its margins, the desired state.
    rho : float
        Remark 2's ρ (1 when the gains are admissible as they are).
    """

    table: DesiredTable
    rho: float

    def save(self, path) -> None:
        """Write to ``path``: every table array and ρ.

        Parameters
        ----------
        path : path or file
            Where to write (NumPy's ``.npz``; a path without the suffix gets it).
        """
        arrays = {k: v for k, v in vars(self.table).items() if isinstance(v, np.ndarray)}
        np.savez(path, rho=self.rho, perron_root_max=self.table.perron_root_max, **arrays)

    @classmethod
    def load(cls, path) -> "SuctionDesign":
        """Read what :meth:`save` wrote.

        Parameters
        ----------
        path : path or file
            The ``.npz`` file.
        """
        with np.load(path) as f:
            arrays = {k: f[k] for k in f.files}
        rho, perron = float(arrays.pop("rho")), float(arrays.pop("perron_root_max"))
        return cls(DesiredTable(perron_root_max=perron, **arrays), rho)


# ----- the gains: exact (Appendix) or simplified (corrected (50)) ---------------------------------
_DONE, _SCALED = core.DONE, core.SCALED  # the statuses of a finished tick


def _inadmissible(t: float, q: np.ndarray, perron: float) -> UncertaintyTooLarge:
    """The refusal when (A5) is not admissible at the measured state and scaling is off."""
    return UncertaintyTooLarge(f"at t = {t:.6g} s the gain system A k = k' (A5) is not admissible: Perron root of "
                               f"I - A is {perron:.3g} >= 1 (q = {np.round(q, 4).tolist()}) and scaling is off",
                               term="A5")


class ExactGains:
    """The exact gains (A5) from the bounds at the measured state (rigorous, first-order or paper).

    Where the declared set cannot be bounded at the measured state (far
    from the trajectory) the bounds of the desired state are used and the
    tick's certificate is void; where (A5) is not admissible there, Remark
    2 is applied at that state alone (void too), or, with ``scaling="off"``,
    :class:`~robosmc.uncertainty.UncertaintyTooLarge` is raised.
    """

    name = "exact"

    def __init__(self, unc: ModelUncertainty, model, *, method: str, scaling: str, eta: np.ndarray, rho: float,
                 dynamic: bool, structure: Structure) -> None:
        self.unc, self.model, self.method, self.structure = unc, model, method, structure
        self.constants = (eta, rho, dynamic, scaling == "auto")
        self.jacobians = method == "rigorous" and unc.spatial is not None  # R_d from the Jacobians, in the kernel
        if self.jacobians:  # the bodies the directions live on, and the declared set as the compiled tick reads it
            n = unc.n
            self._bodies = tuple(sorted(set(unc.spatial[0].tolist())))
            # Pinocchio's workspace of the nominal model (one model, one thread), where the tick reads the Jacobians
            self._workspace = ws = JacobianWorkspace(unc.nominal, [j + 1 for j in self._bodies])
            # the hold and delay's acceleration bound per tick (the last row beyond the table), or zeros
            acc = unc.extra_acceleration.dbar if isinstance(unc.extra_acceleration, DelayAcceleration) else np.zeros(
                (1, n))
            bodies, I6 = unc.spatial
            T, margin = unc.torque_terms
            self.kernel_constants = dict(
                J=np.zeros((n, 6, n)), Jw=ws.world, rotations=ws.rotation_list, translations=ws.translation_list,
                joints=np.array(self._bodies, dtype=np.int64), support=ws.support, I6=I6, bodies=bodies,
                arm=unc.armature_matrices, links=unc.link_directions, theta=unc.theta[:10 * n], w=unc.weights,
                terms=T, margin=margin, acc=acc, eta=eta, scale=scaling == "auto")
        else:
            self.kernel_constants = no_rigorous(unc.n)

    def tick(self, t, q, qd, r, tick, count, st, running) -> np.ndarray:
        """One tick; returns ``τ`` and updates the controller's state ``st`` in place.

        ``r``: this tick's row of the desired tables, or -1 for the row the
        controller computed off the tick grid
        (:func:`~robosmc.design.suction_core.desired`); ``count``: the
        record's row to write; ``st``: the controller's
        :class:`~robosmc.design.tick_state.TickState`; ``running``: what it
        holds, as the controller's own objects (``SuctionController._running``),
        for the path below. The rigorous bounds from the body Jacobians are one
        compiled call (``ĥ`` from the same regressor); the other bounds, and
        the states where the declared set cannot be bounded, take the path
        below.
        """
        unc = self.unc
        M = self.model.M(q)
        if self.jacobians:
            Y = self._workspace.update(q, qd)  # and the world Jacobian and the placements the compiled tick reads
            if unc.extra_torque is not None:
                running.extra[:] = unc.extra_torque_bound(q, qd, t)
            tau = core.rigorous_tick(q, qd, M, Y, r, tick, count, st)
            status = running.status[0]
            if status == _DONE or status == _SCALED:
                return tau
            if status == core.INADMISSIBLE:
                raise _inadmissible(t, q, running.status[1])
            # else: the measured state cannot be bounded: the fallback below
        eta, rho, dynamic, scale = self.constants
        int_e, lam, lam_dot, phi, fr, order = (running.int_e, running.lam, running.lam_dot, running.phi, running.fr,
                                               running.order)
        D, r = (running.tables, r) if r >= 0 else (running.offgrid, 0)
        M_used = self.structure.inertia(M)
        h = self.model.h(q, qd)
        e, ed, qdd_d, h = core.tick_desired(q, qd, D[0], D[1], D[2], r, fr[0], fr[1], fr[2], h)
        q_d, qd_d, kd = D[0][r], D[1][r], D[3][r]
        s, u0, _ = core.tick_surface(int_e, e, ed, lam, lam_dot, qdd_d, order)
        args = (u0, s, phi, kd, lam, eta, rho, dynamic, scale)
        # with the Jacobians we are here only because the measured state could not be bounded
        out = None if self.jacobians else self._from_bounds(q, qd, t, M, h, M_used, args)
        void = 0.0
        if out is None or out[0] in (core.UNBOUNDED, core.BETA_MIN):
            # the declared set cannot be bounded at this state: control with the bounds of the desired state
            Md = self.model.M(q_d)
            b = closed_loop(unc, q_d, qd_d, t, method=self.method, M=Md,
                            M_used=None if self.structure.groups is None else self.structure.inertia(Md))
            out = core.exact_law(M_used, h, b.Q, b.dh, *args)
            void = 1.0
        status, tau, k, kbar, beta, G, bmin, perron = out
        if status == core.INADMISSIBLE:
            raise _inadmissible(t, q, perron)
        if status == core.SCALED:
            void = 1.0  # Remark 2 applied at this state only: no guarantee here
        core.tick_finish(tau, k, kbar, kd, beta, G, bmin, perron, void, s, e, M_used, tick, running.rows[count], st)
        return tau

    def _from_bounds(self, q, qd, t, M, h, M_used, args):
        """The law from :func:`~robosmc.design.bounds.closed_loop` (first-order, paper, or general directions)."""
        try:
            b = closed_loop(self.unc, q, qd, t, method=self.method, M=M, h=h,
                            M_used=None if self.structure.groups is None else M_used)
        except UncertaintyTooLarge:
            z = np.zeros(M.shape[0])
            return core.UNBOUNDED, z, z, z, z, z, z, np.nan
        return core.exact_law(M_used, h, b.Q, b.dh, *args)


class SimplifiedGains:
    """(A2) on the desired trajectory with the margins of the desired state (the paper's off-line practice).

    No bound is evaluated at the measured state; nothing is guaranteed off
    the trajectory (``s85-manipulator`` measures how often (26) fails).
    """

    name = "simplified"

    def __init__(self, model, *, rho: float, dynamic: bool) -> None:
        self.model, self.rho, self.dynamic = model, rho, dynamic
        self.kernel_constants = no_rigorous(model.n)  # the simplified law reads no declared set at the state

    def tick(self, t, q, qd, r, tick, count, st, running) -> np.ndarray:
        """One tick in one compiled call (:func:`~robosmc.design.suction_core.simplified_tick`); as
        :meth:`ExactGains.tick`."""
        return core.simplified_tick(q, qd, self.model.M(q), self.model.h(q, qd), r, tick, count, st)


# ----- the balance: how Φ (and λ) move (S85 (22)-(32)) -----------------------------------------------
class StaticBalance:
    """``Φ_i = max_t ρ β_i k_i(X_d) / λ_i`` (22)-(23), constant; λ constant."""

    name = "static"
    dynamic = False

    def __init__(self, period: float) -> None:
        self.period = period

    def filters(self, bandwidth: np.ndarray):
        """The per-joint λ filters (none: λ is constant)."""
        return None

    def bandwidth_step(self, lam, lam_dot, t, filters):
        """``(λ, λ̇)`` at the next tick (Φ moves in the compiled tick: constant here, (28)-(29) when
        ``dynamic``)."""
        return lam, lam_dot


class DynamicBalance(StaticBalance):
    """Suction control: Φ from (28)-(29), ``Φ(0) = β k(X_d(0))/λ`` (30), advanced by the exact exponential
    (:func:`~robosmc.design.suction_core.dynamic_balance_step`, in the compiled tick)."""

    name = "dynamic"
    dynamic = True


class VaryingBandwidth(DynamicBalance):
    """As :class:`DynamicBalance`, with λ(t) = λ_desired through the critically damped filter (§2.3.2)."""

    name = "time-varying-lambda"

    def __init__(self, period: float, lambda_desired, lambda_break: float | None) -> None:
        super().__init__(period)
        self.lambda_desired, self.lambda_break = lambda_desired, lambda_break

    def filters(self, bandwidth: np.ndarray):
        return [BandwidthFilter(self.lambda_break or lam, initial=lam, dt=self.period) for lam in bandwidth]

    def bandwidth_step(self, lam, lam_dot, t, filters):
        want = np.broadcast_to(np.asarray(self.lambda_desired(t), dtype=float), (lam.size,))
        new = np.array([f.step(w) for f, w in zip(filters, want)])
        return np.ascontiguousarray(new[:, 0]), np.ascontiguousarray(new[:, 1])


class SuctionController(TrackingController):
    """Suction control with gains and boundary layers computed from declared uncertainty.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        What is known; its ``nominal`` model is the controller's ``R̂, ĥ``.
    trajectory : Trajectory
        The desired motion.
    bandwidth : float or (n,) array
        λ (rad/s), one for all joints or one per joint (a decoupled wrist
        may be faster than the arm); the initial λ for
        ``balance="time-varying-lambda"``.
    period : float
        Sampling period (s).
    surface : {"integral", "plain"}
        ``s = ė + 2λe + λ²∫e`` (37) or ``s = ė + λe``.
    gains : {"exact", "simplified"}
        The Appendix's (A5) at the measured state, or (A2) on the desired trajectory.
    bounds : {"rigorous", "first-order", "paper"}
        How ``R⁻¹`` is handled (:func:`robosmc.design.bounds.closed_loop`).
    balance : {"static", "dynamic", "time-varying-lambda"}
        How Φ moves (22)-(23), (27)-(30), (31)-(32).
    eta : float or (n,) array
        η_i > 0 of the sliding condition.
    scaling : {"auto", "off"}
        Remark 2 ρ-scaling when the state-independent test fails; ``"off"``
        raises :class:`~robosmc.uncertainty.UncertaintyTooLarge` instead.
    horizon : float or None
        Span (s) over which ``k(X_d)`` is tabulated (default: the trajectory's
        duration); later ticks compute it on line.
    lambda_desired : callable or None
        ``t -> λ_desired`` for ``time-varying-lambda``.
    lambda_break : float or None
        λ₀ (rad/s) of the λ filter; default the initial λ.
    structure : sequence of joint-index groups, or None
        Decoupled design (S85 §3.1): the controller uses the block-diagonal
        part of ``R̂`` over these groups (e.g. ``[(0, 1, 2), (3, 4, 5)]``, arm
        and wrist), ``τ = blockdiag(R̂) u + ĥ``. The neglected blocks are a
        known ``N = blockdiag(R̂) - R̂`` that joins ``ΔR``
        (:func:`robosmc.design.bounds.closed_loop`), so each subsystem's
        coupling to the other's motion appears in the closed loop (38) as
        ``(R⁻¹ΔR)_SO u_O`` and is bounded by ``Σ_j Δ_ij |u_j|`` in (A2).
    structural_frequency : float or None
        Declared lowest structural mode (Hz).
    sampling_delay : float
        Declared processing delay (s) beyond the hold. The certificate
        covers the hold and this delay, ``θ = T + D`` (docs/theory.md §3.3:
        the delayed command as a bounded error, its premise checked every
        tick); with it or ``structural_frequency``, λ is also checked against
        :func:`robosmc.design.bandwidth_limit`: a warning naming the numbers,
        or an error with ``strict=True``.
    strict : bool
        Raise instead of warning when λ exceeds the bandwidth limit.
    vacuous_tolerance : float
        A joint's certificate above this (rad) is *vacuous*: it guarantees
        nothing a user would call tracking. Reported wherever the certificate
        is shown, and never counted as a success. Default 0.1 rad.
    torque_limits : "file", (n,) array or None
        The actuators' limits (N·m): ``"file"`` (default) those of the robot
        file (:func:`robosmc.models.file_torque_limits`; none where it gives
        none), ``None`` for none. A command beyond them will be clipped, so
        that tick voids the certificate (``certificate_void``); the command
        itself is not clipped here.
    design : SuctionDesign or None
        The off-line design of a controller built with the same arguments
        (``other.design``): skips tabulating it again (a Monte Carlo over
        plants). Only its shape is checked.

    Notes
    -----
    The per-tick arithmetic is :mod:`robosmc.design.suction_core` (Numba);
    with the environment variable ``NUMBA_DISABLE_JIT=1`` the same functions
    run as plain Python (the readable reference; a test checks both agree).

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> from robosmc.uncertainty import ModelUncertainty
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    >>> ctrl = SuctionController(unc, lkc_trajectory(), bandwidth=20.0, period=1e-3)
    >>> ctrl.step(0.0, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0]).shape
    (3,)
    """

    name = "suction"

    def __init__(
        self,
        uncertainty: ModelUncertainty,
        trajectory: Trajectory,
        *,
        bandwidth: float,
        period: float,
        surface: str = "integral",
        gains: str = "exact",
        bounds: str = "rigorous",
        balance: str = "dynamic",
        eta=0.1,
        scaling: str = "auto",
        horizon: float | None = None,
        lambda_desired=None,
        lambda_break: float | None = None,
        structure=None,
        structural_frequency: float | None = None,
        sampling_delay: float = 0.0,
        strict: bool = False,
        vacuous_tolerance: float = 0.1,
        torque_limits="file",
        design: SuctionDesign | None = None,
    ) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter("uncertainty must be a ModelUncertainty (ModelUncertainty.links or .intervals)")
        super().__init__(uncertainty.nominal, trajectory, (period,))
        for name, value, allowed in (("surface", surface, SURFACES), ("gains", gains, GAINS),
                                     ("bounds", bounds, METHODS), ("balance", balance, BALANCES),
                                     ("scaling", scaling, SCALINGS)):
            if value not in allowed:
                raise InvalidParameter(f"{name} must be one of {allowed}, got {value!r}")
        self.uncertainty = resolved_friction(uncertainty, trajectory, check_positive("period", period) +
                                             check_positive("sampling_delay", sampling_delay, allow_zero=True))
        self.vacuous_tolerance = check_positive("vacuous_tolerance", vacuous_tolerance)
        self.torque_limits = self._check_limits(torque_limits)
        self.surface, self.gains, self.bounds, self.balance, self.scaling = surface, gains, bounds, balance, scaling
        self.bandwidth = self._positive("bandwidth", bandwidth)
        self.structure = self._check_structure(structure)  # the joint groups, or None
        self._structure = Structure(self.structure)
        self._friction = self.uncertainty.friction if self.uncertainty.friction.active else None
        self.eta = self._positive("eta", eta)
        self.order = 3 if surface == "integral" else 2
        if balance == "time-varying-lambda" and not callable(lambda_desired):
            raise InvalidParameter("balance 'time-varying-lambda' needs lambda_desired, a callable t -> lambda")
        self.lambda_desired = lambda_desired
        self.lambda_break = check_positive("lambda_break", lambda_break) if lambda_break is not None else None
        self.structural_frequency = None if structural_frequency is None else check_positive(
            "structural_frequency", structural_frequency)
        self.sampling_delay = check_positive("sampling_delay", sampling_delay, allow_zero=True)
        self._check_bandwidth(structural_frequency, sampling_delay, strict)
        self._design(horizon, design)
        T, dynamic = self.periods[0], balance != "static"
        self._balance = {"static": StaticBalance(T), "dynamic": DynamicBalance(T),
                         "time-varying-lambda": VaryingBandwidth(T, lambda_desired, self.lambda_break)}[balance]
        self._gains = (ExactGains(self._unc_run, self.model, method=bounds, scaling=scaling, eta=self.eta,
                                  rho=self.rho, dynamic=dynamic, structure=self._structure) if gains == "exact"
                       else SimplifiedGains(self.model, rho=self.rho, dynamic=dynamic))
        self._reset()

    # ----- design, off line ----------------------------------------------
    def _design(self, horizon: float | None, design: SuctionDesign | None) -> None:
        """The desired-trajectory table, Remark 1's test and Remark 2's ρ, the static layers (or ``design``'s)."""
        T = self.periods[0]
        span = check_positive("horizon", horizon if horizon is not None else self.trajectory.duration)
        ticks = int(np.floor(span / T + 1e-9)) + 1
        if design is not None and (not isinstance(design, SuctionDesign) or design.table.kd.shape != (ticks, self.n)):
            got = design.table.kd.shape if isinstance(design, SuctionDesign) else type(design).__name__
            raise InvalidParameter(f"design must be the SuctionDesign of a controller with the same arguments: "
                                   f"{ticks} ticks of {self.n} joints, got {got}")
        table = design.table if design is not None else DesiredTable.build(
            self.uncertainty, self.trajectory, self.eta, period=T, ticks=ticks, method=self.bounds,
            groups=self.structure)
        self.perron_root_max = rho1 = table.perron_root_max
        self.rho = 1.0
        if rho1 >= 1.0:
            if self.scaling == "off":
                raise UncertaintyTooLarge(
                    f"the exact gains are not guaranteed admissible: the Perron root of beta_i Delta_ij G_j "
                    f"reaches {rho1:.3g} >= 1 on the trajectory (Remark 1 test); enable scaling='auto' (Remark 2)",
                    term="remark1")
            self.rho = 1.1 * rho1
        self.covered_delay = T + self.sampling_delay  # θ: one hold plus the declared delay (theory §3.3)
        self.delay_window = delay_window(T, self.sampling_delay)
        self.table = table if design is not None else table.covered(
            self.rho, self.bandwidth, T, self.sampling_delay, self.balance, self.uncertainty.friction)
        # the bounds at the measured state carry the same torque δ̄ (a time table) as k(X_d) does
        self._unc_run = replace(self.uncertainty, extra_acceleration=DelayAcceleration(self.table.dbar, T))
        self._dbar = np.ascontiguousarray(self.table.dbar)
        self.static_thickness = self.table.bkd.max(axis=0) / self.bandwidth if self.balance == "static" else None

    @property
    def design(self) -> SuctionDesign:
        """The off-line design (table and ρ), to share with controllers of other plants (:class:`SuctionDesign`)."""
        return SuctionDesign(self.table, self.rho)

    def _positive(self, name: str, value) -> np.ndarray:
        v = np.ascontiguousarray(as_vector(name, value, self.n))
        if np.any(v <= 0):
            raise InvalidParameter(f"{name} must be finite and > 0 per joint, got {v.tolist()}")
        return v

    def _check_limits(self, limits) -> np.ndarray | None:
        if isinstance(limits, str) and limits == "file":
            return file_torque_limits(self.uncertainty.nominal)
        return None if limits is None else self._positive("torque_limits", limits)

    def _check_structure(self, structure):
        if structure is None:
            return None
        groups = tuple(tuple(int(i) for i in g) for g in structure)
        flat = sorted(i for g in groups for i in g)
        if flat != list(range(self.n)):
            raise InvalidParameter(f"structure must split the joints 0..{self.n - 1} into disjoint groups, "
                                   f"got {structure!r}")
        return groups

    def _check_bandwidth(self, frequency, delay, strict) -> None:
        if frequency is None and not delay:
            return
        lim = bandwidth_limit(structural_frequency=frequency, sampling_rate=1 / self.periods[0], delay=delay)
        lam_max = float(self.bandwidth.max())
        if self.lambda_desired is not None:
            lam_max = max(lam_max, float(np.max(self.lambda_desired(0.0))))
        if lam_max > lim.value:
            msg = f"bandwidth {lam_max:g} rad/s exceeds the admissible {lim.value:.4g} rad/s ({lim.explanation})"
            if strict:
                raise InvalidParameter(msg)
            warnings.warn(msg, stacklevel=3)

    def _desired_at(self, t: float):
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        return desired_gain(self._unc_run, q_d, qd_d, qdd_d, t, self.eta, method=self.bounds,
                            structure=self.structure)

    def desired_margins(self, tick: int, t: float):
        """``(G, β, c, ζ, β_min)`` at the desired state of ``tick`` (table or on line)."""
        tb = self.table
        if tick < tb.ticks:
            return tb.G[tick], tb.beta[tick], tb.c[tick], tb.zeta[tick], tb.beta_min[tick]
        _, g, _ = self._desired_at(t)
        return g.G, g.beta, g.c, g.zeta, g.beta_min

    def desired_gains(self, tick: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(ρ k(X_d), ρ β k(X_d))`` at integer ``tick`` (table or on line)."""
        tb = self.table
        if tick < tb.ticks:
            return tb.kd[tick], tb.bkd[tick]
        kd, g, _ = self._desired_at(t)
        return self.rho * kd, self.rho * g.beta * kd

    # ----- state -------------------------------------------------------------
    @property
    def thickness(self) -> np.ndarray:
        """The current boundary-layer thickness Φ per joint."""
        return self._phi.copy()

    def _reset(self) -> None:
        n = self.n
        self._int_e = np.zeros(n)
        self._lam, self._lam_dot = self.bandwidth.copy(), np.zeros(n)
        self._filters = self._balance.filters(self.bandwidth)
        if self.balance == "static":
            self._phi = self.static_thickness.copy()
        else:
            self._phi = self.desired_gains(0, 0.0)[1] / self.bandwidth  # Φ(0) = β k(X_d(0)) / λ(0)  (30), (32)
        self._layers = BoundaryLayerBound(self.order, self.periods[0], channels=n)
        self._layers.reset(self._phi, self.bandwidth)
        self._layers_lam = None  # the λ array the layers were last advanced with
        self._commands = np.zeros((self.delay_window + 1, n))  # the last w + 1 commands (theory §3.3)
        self._command_ticks = np.full(self.delay_window + 1, -1, dtype=np.int64)  # and their ticks
        # one row per tick (core.ROW_SIGNALS), written by the compiled tick
        self._rows = RowLog(((name, n if w == "n" else w) for name, w in core.ROW_SIGNALS), self.table.ticks + 1)
        self._limits = np.zeros(0) if self.torque_limits is None else np.ascontiguousarray(self.torque_limits)
        tb, fr = self.table, self._friction
        self._tables = np.array([tb.q_d, tb.qd_d, tb.qdd_d, tb.kd, tb.G, tb.beta, tb.c, tb.zeta, tb.beta_min],
                                dtype=float)  # (9, ticks, n): core.DESIRED_ROWS
        self._fr = np.array([np.zeros(n), np.zeros(n), np.ones(n)] if fr is None else [fr.viscous, fr.coulomb,
                                                                                     fr._scale], dtype=float)
        self._table_ticks, self._period = tb.ticks, self.periods[0]
        self._mask = np.ones((n, n)) if self.structure is None else block_diagonal(np.ones((n, n)), self.structure)
        self._status = np.zeros(2)  # the exact tick's (status, number), written by the compiled tick
        self._offgrid = np.zeros((len(core.DESIRED_ROWS), 1, n))  # the desired rows of a time off the tick grid
        self._extra = np.zeros(n)  # ModelUncertainty.extra_torque's bound at the measured state, when declared
        self._state = None
        self._bind()

    def _sync_layers(self) -> None:
        """Give the layers' filter back the progress the compiled ticks made on it (states, ring head)."""
        if self._state is not None:
            self._layers.kernel_done(self._cst, int(self._head[0]))

    def _bind(self) -> None:
        """(Re)build the compiled tick's state over this controller's arrays (after any of them was replaced):
        :func:`~robosmc.design.tick_state.tick_state`. The ticks then write ``∫e``, Φ, the filter and the rings
        in place."""
        self._sync_layers()
        self._int_e, self._phi = (np.ascontiguousarray(a, dtype=float) for a in (self._int_e, self._phi))
        lam = self._lam
        W, V, cst, hist, head, lags, Ad, Bd = self._layers.kernel_state(lam, same_bandwidth=lam is self._layers_lam)
        self._layers_lam = lam
        self._cst, self._head = np.ascontiguousarray(cst, dtype=float), np.array([head], dtype=np.int64)
        self._layers.kernel_done(self._cst, head)  # the layers hold the very array the ticks write
        self._state = tick_state(
            int_e=self._int_e, lam=lam, lam_dot=self._lam_dot, phi=self._phi, W=W, V=V, cst=self._cst, hist=hist,
            head=self._head, lags=lags, Ad=Ad, Bd=Bd, commands=self._commands, cticks=self._command_ticks,
            fr=self._fr, dbar=self._dbar, limits=self._limits, mask=self._mask, status=self._status,
            tables=self._tables, offgrid=self._offgrid, extra=self._extra, rows=self._rows.buffer,
            period=self.periods[0], order=self.order, dynamic=self._balance.dynamic,
            decoupled=self.structure is not None, rho=self.rho, **self._gains.kernel_constants)
        self._running = SimpleNamespace(int_e=self._int_e, lam=lam, lam_dot=self._lam_dot, phi=self._phi,
                                       fr=self._fr, order=self.order, status=self._status, tables=self._tables,
                                       offgrid=self._offgrid, extra=self._extra, rows=self._rows.buffer)

    def set_state(self, *, tick: int | None = None, integral_error=None, thickness=None,
                  bandwidth=None, bandwidth_rate=None) -> None:
        """Put the controller in a given internal state (analysis and tests: evaluate the law anywhere).

        Parameters
        ----------
        tick : int
            Index of the next tick (selects ``k(X_d)`` from the table).
        integral_error : (n,) array
            ``∫e`` (integral surface).
        thickness : (n,) array
            Φ, ``> 0``.
        bandwidth : float or (n,) array
            λ, ``> 0``.
        bandwidth_rate : float or (n,) array
            λ̇.
        """
        if tick is not None:
            self.tick = int(tick)
        # copies: the ticks write ∫e and Φ in place, never into the caller's arrays
        if integral_error is not None:
            self._int_e = np.array(as_vector("integral_error", integral_error, self.n), dtype=float)
        if thickness is not None:
            self._phi = self._positive("thickness", thickness).copy()
        if bandwidth is not None:
            self._lam = self._positive("bandwidth", bandwidth).copy()
        if bandwidth_rate is not None:
            self._lam_dot = np.array(as_vector("bandwidth_rate", bandwidth_rate, self.n), dtype=float)
        self._bind()

    def continue_from(self, other: "SuctionController", *, restart=None) -> None:
        """Take over ``other``'s running state: a redesign in mid-run (docs/theory.md §5.3).

        The tick, ``∫e``, λ and λ̇ (and their filters), Φ, the certificate
        filter of the layers and the ring of the last commands carry over, so
        that Φ and the precision bound stay continuous and the delay's
        premise keeps its history; only the design (the declared set, its
        table and gains) is this controller's. Both must share the period,
        the surface, the balance and the declared delay.

        Parameters
        ----------
        other : SuctionController
            The running controller.
        restart : (n,) array or None
            Restart the certificate instead: Φ becomes ``max(Φ, restart)`` and
            the layers' filter starts in steady state for it, which is
            rigorous when ``|s_i| <= restart_i`` held over the whole run so far
            (the filter's premise, :class:`~robosmc.design.BoundaryLayerBound`).
            For a switch from a design whose set did not contain the truth.
        """
        if not isinstance(other, SuctionController):
            raise InvalidParameter(f"other must be a SuctionController, got {type(other).__name__}")
        for name in ("periods", "surface", "balance", "delay_window", "n"):
            if getattr(self, name) != getattr(other, name):
                raise InvalidParameter(f"continue_from needs the same {name}: {getattr(self, name)!r} here, "
                                       f"{getattr(other, name)!r} in the running controller")
        restart = None if restart is None else self._positive("restart", restart)
        other._sync_layers()  # the layers' filter as the running controller's ticks left it
        self.tick = other.tick
        self._int_e, self._phi = other._int_e.copy(), other._phi.copy()
        self._lam, self._lam_dot, self._filters = other._lam, other._lam_dot, other._filters
        self._layers, self._layers_lam = other._layers, other._layers_lam
        self._commands, self._command_ticks = other._commands.copy(), other._command_ticks.copy()
        if restart is not None:
            self._phi = np.maximum(self._phi, restart)
            self._layers = BoundaryLayerBound(self.order, self.periods[0], channels=self.n)
            self._layers.reset(self._phi, self._lam)
            self._layers_lam = None
        self._state = None  # this controller's old state: its layers are not the ones taken over
        self._bind()

    # ----- the law, every tick -------------------------------------------------
    def _offgrid_rows(self, t: float) -> int:
        """The desired state, ``ρ k(X_d)`` and the margins ``(G, β, c, ζ, β_min)`` at a time off the tick grid or
        beyond the table, written into the off-grid rows (:data:`~robosmc.design.suction_core.DESIRED_ROWS`);
        returns -1, the row index that selects them."""
        k, tb = self.tick, self.table
        if k < tb.ticks:
            rows = self.trajectory.evaluate(t) + tuple(self._tables[3:, k])
        else:
            kd, g, _ = self._desired_at(t)
            rows = self.trajectory.evaluate(t) + (self.rho * kd, g.G, g.beta, g.c, g.zeta, g.beta_min)
        self._offgrid[:, 0] = rows
        return -1

    def _step(self, t, q, qd):
        k = self.tick
        # this tick's row of the tables when tabulated at this exact time, else the off-grid rows
        r = k if k < self._table_ticks and t == k * self._period else self._offgrid_rows(t)
        rows = self._rows
        if rows.reserve():  # the record grew: a new buffer to bind
            self._bind()
        # the law (with the compensated friction in ĥ), the certificate filter, the hold and delay's premise, the
        # limits, the record, ∫e and Φ: one compiled call on the bound state
        tau = self._gains.tick(t, q, qd, r, k, rows.count, self._state, self._running)
        rows.commit()
        if self._filters is not None:  # λ moves: new λ arrays, and the layers re-discretised for them
            lam, lam_dot = self._balance.bandwidth_step(self._lam, self._lam_dot, t, self._filters)
            self._lam, self._lam_dot = (np.ascontiguousarray(a, dtype=float) for a in (lam, lam_dot))
            self._retune()
        return tau

    def _retune(self) -> None:
        """Bind the new λ, λ̇ and the layers' filter for them into the tick's state (a rebind when the filter's
        states were replaced)."""
        self._sync_layers()
        lam = self._lam
        W, V, cst, hist, head, lags, Ad, Bd = self._layers.kernel_state(lam, same_bandwidth=lam is self._layers_lam)
        if cst is not self._cst:
            self._bind()
            return
        self._layers_lam = lam
        self._head[0] = head
        retune(self._state, lam, self._lam_dot, W, V, hist, lags, Ad, Bd)
        self._running.lam, self._running.lam_dot = lam, self._lam_dot

    def signals(self) -> dict[str, np.ndarray]:
        """The recorded signals and two derived from them after the run (not per tick): ``s_over_Phi`` and
        ``scaling_premise`` (1 where every other joint's ``|s_j| <= Φ_j/ρ``, Remark 2; all 1 when ρ = 1)."""
        out = {**super().signals(), **self._rows.arrays()}
        if self._rows.count:
            s, phi = out["s"], out["Phi"]
            out["s_over_Phi"] = s / phi
            if self.rho > 1:
                within = np.abs(s) <= phi / self.rho
                out["scaling_premise"] = (within.sum(axis=1, keepdims=True) - within >= self.n - 1).astype(float)
            else:
                out["scaling_premise"] = np.ones_like(s)
        return out

    def sliding_margins(self, true_model, t: float, q, qd, *, friction=None) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate the sliding condition (26) for a given true robot at one state.

        Runs one step of the law from the controller's current internal state
        (see :meth:`set_state`), computes ``ṡ_i`` from ``true_model``'s
        dynamics (with an optional friction torque), and returns
        ``(margin, outside)``: ``margin_i = s_i ṡ_i - (Φ̇_i - η_i)|s_i|`` (the
        condition holds where it is <= 0) and the mask of joints outside
        their layers, where it is required.

        Parameters
        ----------
        true_model : RobotModel
            The true robot.
        t : float
            Tick time (s).
        q, qd : (n,) arrays
            The state.
        friction : (n,) array or None
            A friction torque the true robot has (N·m).
        """
        q = as_vector("q", q, self.n)
        qd = as_vector("qd", qd, self.n)
        e_int, lam, lam_dot = self._int_e.copy(), self._lam.copy(), self._lam_dot.copy()
        tau = self.step(t, q, qd)
        sig = {k: v[-1] for k, v in self.signals().items()}
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        fr = np.zeros(self.n) if friction is None else as_vector("friction", friction, self.n)
        qdd = true_model.forward_dynamics(q, qd, tau - fr)
        xt = np.array((e_int, q - q_d, qd - qd_d) if self.order == 3 else (q - q_d, qd - qd_d))
        s_dot = qdd - qdd_d + surface_terms(xt, lam, lam_dot)[1]
        s, Phi = sig["s"], sig["Phi"]
        if self.balance == "static":
            phi_dot = np.zeros(self.n)
        else:
            phi_dot = np.array([dynamic_balance_rate(p, k, b, lm)
                                for p, k, b, lm in zip(Phi, sig["k_desired"], sig["beta"], lam)])
        return s * s_dot - (phi_dot - self.eta) * np.abs(s), np.abs(s) > Phi

    def describe(self) -> dict:
        return {
            **super().describe(),
            "bandwidth": self.bandwidth.tolist(),
            "structure": None if self.structure is None else [list(g) for g in self.structure],
            "surface": self.surface,
            "gains": self.gains,
            "bounds": self.bounds,
            "balance": self.balance,
            "eta": self.eta.tolist(),
            "scaling_rho": self.rho,
            "perron_root_max_on_trajectory": self.perron_root_max,
            "static_boundary_layer": None if self.static_thickness is None else self.static_thickness.tolist(),
            "vacuous_tolerance": self.vacuous_tolerance,
            "structural_frequency": self.structural_frequency,
            "sampling_delay": self.sampling_delay,
            "covered_delay": self.covered_delay,
            "torque_limits": None if self.torque_limits is None else self.torque_limits.tolist(),
            "uncertainty": self.uncertainty.describe(),
        }
