"""Suction control of manipulators (S85 §3 and Appendix; SPEC §3).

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
    (A2) on the desired trajectory, the corrected (50) of SPEC §3:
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

Recorded per tick: ``s``, ``Phi``, ``s_over_Phi``, ``k``, ``kbar``,
``k_desired``, ``beta``, ``G``, ``beta_min``, ``lambda``, ``perron_root``
(of ``I - A``), ``certificate_void`` (1 where the declared set cannot be
bounded at the measured state, so the margins of the desired state were
used, or where ``A`` is not admissible there and was scaled at that state
alone: nothing is guaranteed at such a tick), ``precision_bound`` (``|e_i|``) and ``velocity_bound``
(``|ė_i|``): ``2Φ_i/λ`` and ``4Φ_i`` for the integral surface, ``Φ_i/λ`` and
``2Φ_i`` for the plain one, for a constant Φ (the filtered, rigorous
version of :class:`~robosmc.design.BoundaryLayerBound` while Φ moves).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..design import (
    BandwidthFilter,
    BoundaryLayerBound,
    bandwidth_limit,
    desired_gain,
    dynamic_balance_rate,
    dynamic_balance_step,
    gain_margins,
    perron_root,
)
from ..errors import InvalidParameter, as_vector, check_positive
from ..trajectories import Trajectory
from ..uncertainty import METHODS, ModelUncertainty, UncertaintyTooLarge, block_diagonal
from .base import TrackingController
from .suction_kernel import layers_tick, simplified_law, suction_law, suction_law_jacobians

SURFACES = ("integral", "plain")
GAINS = ("exact", "simplified")
BALANCES = ("static", "dynamic", "time-varying-lambda")


class SuctionController(TrackingController):
    """Suction control with gains and boundary layers computed from declared uncertainty.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        What is known; its ``nominal`` model is the controller's ``R̂, ĥ``.
    trajectory : Trajectory
    bandwidth : float or (n,) array
        λ (rad/s), one for all joints or one per joint (a decoupled wrist
        may be faster than the arm); the initial λ for
        ``balance="time-varying-lambda"``.
    period : float
        Sampling period (s).
    surface : {"integral", "plain"}
    gains : {"exact", "simplified"}
    bounds : {"rigorous", "first-order", "paper"}
        How ``R⁻¹`` is handled (:meth:`ModelUncertainty.closed_loop`).
    balance : {"static", "dynamic", "time-varying-lambda"}
    eta : float or (n,) array
        η_i > 0 of the sliding condition.
    scaling : {"auto", "off"}
        Remark 2 ρ-scaling when the state-independent test fails; ``"off"``
        raises :class:`~robosmc.uncertainty.UncertaintyTooLarge` instead.
    horizon : float or None
        Span (s) over which ``k(X_d)`` is tabulated (default: the trajectory's
        duration); later ticks compute it on line.
    lambda_desired : callable or None
        ``t -> λ_desired`` for ``time-varying-lambda``; ``lambda_break`` is λ₀.
    structure : sequence of joint-index groups, or None
        Decoupled design (S85 §3.1): the controller uses the block-diagonal
        part of ``R̂`` over these groups (e.g. ``[(0, 1, 2), (3, 4, 5)]``, arm
        and wrist), ``τ = blockdiag(R̂) u + ĥ``. The neglected blocks are a
        known ``N = blockdiag(R̂) - R̂`` that joins ``ΔR`` (see
        :meth:`ModelUncertainty.closed_loop`), so each subsystem's coupling to
        the other's motion, ``R_SO q̈_O``, appears in the closed loop (38) as
        ``(R⁻¹ΔR)_SO u_O`` and is bounded by ``Σ_j Δ_ij |u_j|`` in (A2): the
        other subsystem's commanded motion as a bounded disturbance.
    compiled : bool
        Use the Numba kernel (:mod:`robosmc.controllers.suction_kernel`) for
        the per-tick arithmetic; ``False`` runs the NumPy reference only.
    structural_frequency, sampling_delay : float or None
        Declared lowest structural mode (Hz) and processing delay (s): λ is
        checked against :func:`robosmc.design.bandwidth_limit`, a warning
        (or an error with ``strict=True``) naming the numbers.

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
        compiled: bool = True,
    ) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter("uncertainty must be a ModelUncertainty (ModelUncertainty.links or .intervals)")
        super().__init__(uncertainty.nominal, trajectory, (period,))
        for name, value, allowed in (("surface", surface, SURFACES), ("gains", gains, GAINS),
                                     ("bounds", bounds, METHODS), ("balance", balance, BALANCES),
                                     ("scaling", scaling, ("auto", "off"))):
            if value not in allowed:
                raise InvalidParameter(f"{name} must be one of {allowed}, got {value!r}")
        self.uncertainty = uncertainty
        self.compiled = bool(compiled)
        self.surface, self.gains, self.bounds, self.balance, self.scaling = surface, gains, bounds, balance, scaling
        lam = as_vector("bandwidth", bandwidth, self.n)
        if np.any(lam <= 0):
            raise InvalidParameter(f"bandwidth must be finite and > 0, got {bandwidth!r}")
        self.bandwidth = lam
        self.structure = self._check_structure(structure)
        eta = as_vector("eta", eta, self.n)
        if np.any(eta <= 0):
            raise InvalidParameter(f"eta must be > 0 per joint, got {eta.tolist()}")
        self.eta = eta
        self.order = 3 if surface == "integral" else 2
        if balance == "time-varying-lambda" and not callable(lambda_desired):
            raise InvalidParameter("balance 'time-varying-lambda' needs lambda_desired, a callable t -> lambda")
        self.lambda_desired = lambda_desired
        self.lambda_break = check_positive("lambda_break", lambda_break) if lambda_break is not None else None
        self._check_bandwidth(structural_frequency, sampling_delay, strict)
        T = self.periods[0]
        span = check_positive("horizon", horizon if horizon is not None else trajectory.duration)
        ticks = int(np.floor(span / T + 1e-9)) + 1
        self._table_kd, self._table_bkd, rho1 = self._tabulate(ticks)
        t_grid = np.arange(ticks) * T  # the desired state at every tick, for the 1 kHz path
        self._table_desired = tuple(np.ascontiguousarray(a) for a in trajectory.evaluate(t_grid))
        self._scaled = None
        self.rho = 1.0
        if rho1 >= 1.0:
            if scaling == "off":
                raise UncertaintyTooLarge(
                    f"the exact gains are not guaranteed admissible: the Perron root of beta_i Delta_ij G_j "
                    f"reaches {rho1:.3g} >= 1 on the trajectory (Remark 1 test); enable scaling='auto' (Remark 2)")
            self.rho = 1.1 * rho1
        self.perron_root_max = rho1
        self.static_thickness = None
        if balance == "static":
            self.static_thickness = self.rho * self._table_bkd.max(axis=0) / self.bandwidth
        self._reset()

    # ----- design, off line ----------------------------------------------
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

    def _tabulate(self, ticks: int):
        T = self.periods[0]
        kd, bkd, rho1 = np.empty((ticks, self.n)), np.empty((ticks, self.n)), 0.0
        self._table_margins = []  # (G, beta, c, zeta, beta_min) at the desired state: the simplified gains' margins
        for k in range(ticks):
            t = k * T
            q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
            kd[k], g, r = desired_gain(self.uncertainty, q_d, qd_d, qdd_d, t, self.eta, method=self.bounds,
                                       structure=self.structure)
            bkd[k] = g.beta * kd[k]
            self._table_margins.append((g.G, g.beta, g.c, g.zeta, g.beta_min))
            rho1 = max(rho1, r)
        return kd, bkd, rho1

    def _desired_margins(self, tick: int, t: float):
        """``(G, β, c, ζ, β_min)`` at the desired state of ``tick`` (table or on line)."""
        if tick < len(self._table_margins):
            return self._table_margins[tick]
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        _, g, _ = desired_gain(self.uncertainty, q_d, qd_d, qdd_d, t, self.eta, method=self.bounds,
                               structure=self.structure)
        return g.G, g.beta, g.c, g.zeta, g.beta_min

    def desired_gains(self, tick: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(ρ k(X_d), ρ β k(X_d))`` at integer ``tick`` (table or on line)."""
        if tick < self._table_kd.shape[0]:
            if self._scaled is None:  # scale the tables once
                self._scaled = (self.rho * self._table_kd, self.rho * self._table_bkd)
            return self._scaled[0][tick], self._scaled[1][tick]
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        kd, g, _ = desired_gain(self.uncertainty, q_d, qd_d, qdd_d, t, self.eta, method=self.bounds,
                                structure=self.structure)
        return self.rho * kd, self.rho * g.beta * kd

    # ----- state -------------------------------------------------------------
    def _reset(self) -> None:
        n, T = self.n, self.periods[0]
        self._ones = np.ones(n)
        self._arm = None  # the armature part of every R_d, broadcast once for the kernel
        self._int_e = np.zeros(n)
        self._lam, self._lam_dot = self.bandwidth.copy(), np.zeros(n)
        self._filter = None
        if self.balance == "time-varying-lambda":
            self._filter = [BandwidthFilter(self.lambda_break or lam, initial=lam, dt=T) for lam in self.bandwidth]
        if self.balance == "static":
            self._phi = self.static_thickness.copy()
        else:
            _, bkd0 = self.desired_gains(0, 0.0)
            self._phi = bkd0 / self.bandwidth  # Φ(0) = β k(X_d(0)) / λ(0)  (30), (32)
        self._bound = BoundaryLayerBound(self.order, T, channels=n)
        self._bound.reset(self._phi, self.bandwidth)

    def set_state(self, *, tick: int | None = None, integral_error=None, thickness=None,
                  bandwidth: float | None = None, bandwidth_rate: float | None = None) -> None:
        """Put the controller in a given internal state (analysis and tests: evaluate the law anywhere).

        Parameters
        ----------
        tick : int
            Index of the next tick (selects ``k(X_d)`` from the table).
        integral_error : (n,) array
            ``∫e`` (integral surface).
        thickness : (n,) array
            Φ, ``> 0``.
        bandwidth, bandwidth_rate : float or (n,) array
            λ and λ̇.
        """
        if tick is not None:
            self.tick = int(tick)
        if integral_error is not None:
            self._int_e = as_vector("integral_error", integral_error, self.n)
        if thickness is not None:
            phi = as_vector("thickness", thickness, self.n)
            if np.any(phi <= 0):
                raise InvalidParameter(f"thickness must be > 0, got {phi.tolist()}")
            self._phi = phi
        if bandwidth is not None:
            lam = as_vector("bandwidth", bandwidth, self.n)
            if np.any(lam <= 0):
                raise InvalidParameter(f"bandwidth must be > 0, got {lam.tolist()}")
            self._lam = lam
        if bandwidth_rate is not None:
            self._lam_dot = as_vector("bandwidth_rate", bandwidth_rate, self.n)

    def _step(self, t, q, qd):
        n, lam, lam_dot = self.n, self._lam, self._lam_dot
        k_tick = self.tick
        if k_tick < self._table_desired[0].shape[0] and t == k_tick * self.periods[0]:
            q_d, qd_d, qdd_d = (a[k_tick] for a in self._table_desired)  # tabulated at this exact tick time
        else:
            q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        e, ed = q - q_d, qd - qd_d
        if self.surface == "integral":
            ie = self._int_e
            s = ed + 2 * lam * e + lam**2 * ie
            rate_fb = 2 * lam_dot * (e + lam * ie)  # the λ̇ terms (§3.3 Remark 2)
            rate = 2 * lam * ed + lam**2 * e + rate_fb
        else:
            s = ed + lam * e
            rate_fb = lam_dot * e
            rate = lam * ed + rate_fb
        u0 = -qdd_d + rate  # ṡ = q̈ + u0
        M = self.model._M(q).copy()
        h = self.model._h(q, qd).copy()
        M_used = M if self.structure is None else block_diagonal(M, self.structure)
        kd, _ = self.desired_gains(self.tick, t)
        phi = self._phi
        status = -1
        if self.gains == "simplified":
            # (A2) on the desired trajectory with the margins of the desired state (the paper's off-line
            # worst-case practice): k = k(X_d) [+ ζ|λ̇ terms|], no bound evaluated at the measured state
            G, beta, c, zeta, bmin = self._desired_margins(self.tick, t)
            if self.compiled:
                tau, k, kbar = simplified_law(M_used, h, u0, s, phi, kd, lam, G, beta, c, zeta, rate_fb, self.rho,
                                              self.balance != "static")
            else:
                k = kd + self.rho * beta * zeta * np.abs(rate_fb)
                shift = (lam * phi / beta - kd) if self.balance != "static" else 0.0
                kbar = k + shift
                u = -G * (c * u0 + kbar * np.clip(s / phi, -1.0, 1.0))
                tau = M_used @ u + h
            perron, void, status = float("nan"), 0.0, 0
        elif self.compiled and self.bounds != "paper":
            unc = self.uncertainty
            args = (unc.weights, unc.torque_bound(q, qd, t), self.bounds == "first-order", u0, s, phi, kd, lam,
                    self.eta, self.rho, self.balance != "static")
            if unc._spatial is not None:  # one body per direction: R_d from the Jacobians, inside the kernel
                J, h_d = unc.jacobian_terms(q, qd)
                if self._arm is None:
                    self._arm = np.ascontiguousarray(np.broadcast_to(unc._split[1], (unc.weights.size, n, n)))
                status, tau, k, kbar, beta, G, bmin, perron = suction_law_jacobians(
                    M, M_used, h, J, unc._spatial[1], unc._spatial[0], self._arm, h_d, *args)
            else:
                R_d, h_d = unc.direction_terms(q, qd)
                status, tau, k, kbar, beta, G, bmin, perron = suction_law(M, M_used, h, R_d, h_d, *args)
            void = 0.0
        if status != 0:  # the reference NumPy path: also the one that handles the hard cases
            tau, k, kbar, beta, G, bmin, perron, void = self._law(t, q, qd, q_d, qd_d, u0, s, M, h, M_used, kd)
        fast = self.compiled and self._filter is None and self.order > 1  # λ constant: one compiled update
        if fast:
            b = self._bound
            b._ensure(lam)
            bounds, new_c, new_phi = layers_tick(b._c, b._Ad, b._Bd, b._W, phi, kd, beta, lam, self.periods[0],
                                                 self.balance != "static")
        else:
            bounds = self._bound.bound(phi, lam)  # (n, order): bounds on [∫e,] e, ė
        r = self.rho
        rec = self.log.record_owned  # every array here is new this tick or never mutated (Φ, λ, table rows)
        rec("s", s)
        rec("Phi", phi)
        rec("s_over_Phi", s / phi)
        rec("k", k)
        rec("kbar", kbar)
        rec("k_desired", kd)
        rec("beta", beta)
        rec("G", G)
        rec("beta_min", bmin)
        rec("lambda", lam)
        rec("perron_root", (perron,))
        if r > 1:
            within = np.abs(s) <= phi / r
            rec("scaling_premise", (within.sum() - within >= n - 1).astype(float))  # every other j within Φ_j/ρ
        else:
            rec("scaling_premise", self._ones)  # ρ = 1: no premise
        rec("certificate_void", (void,))
        rec("precision_bound", bounds[:, -2])
        rec("velocity_bound", bounds[:, -1])
        if self.surface == "integral":
            self._int_e = self._int_e + e * self.periods[0]
        if fast:
            self._bound._c, self._phi = new_c, new_phi
        else:
            self._advance_state(t, kd, beta)
        return tau

    def _law(self, t, q, qd, q_d, qd_d, u0, s, M, h, M_used, kd):
        """The exact law in NumPy: the reference for :func:`suction_law`, and the fallback for hard states."""
        n, lam, phi, r = self.n, self._lam, self._phi, self.rho
        try:
            g = gain_margins(self.uncertainty, q, qd, t, method=self.bounds, M=M, h=h,
                             M_used=None if self.structure is None else M_used)
            void = 0.0
        except UncertaintyTooLarge:
            # the declared set cannot be bounded at this state (far from the trajectory): keep
            # controlling with the margins of the desired state, and say the certificate is void
            Md = self.model._M(q_d).copy()
            g = gain_margins(self.uncertainty, q_d, qd_d, t, method=self.bounds, M=Md,
                             M_used=None if self.structure is None else block_diagonal(Md, self.structure))
            void = 1.0
        Delta, dh, G, beta, c, zeta, bmin = g.Delta, g.dh, g.G, g.beta, g.c, g.zeta, g.beta_min
        w = np.clip(s / phi, -1.0, 1.0)  # sat(s/Φ)
        dynamic = self.balance != "static"
        shift = (lam * phi / beta - kd) if dynamic else np.zeros(n)  # k̄ - k
        inner = np.abs(c * u0 + shift * w)
        kp = r * beta * (zeta * np.abs(u0) + dh + Delta @ (G * inner) + self.eta)
        w_A = np.clip(r * s / phi, -1.0, 1.0) / r  # ρ⁻¹ sat(ρ s/Φ) (Remark 2); = sat when ρ = 1
        B = beta[:, None] * Delta * (G * np.abs(w_A))[None, :]
        perron = perron_root(B)
        if perron >= 1.0:
            if self.scaling == "off":
                raise UncertaintyTooLarge(
                    f"at t = {t:.6g} s the gain system A k = k' (A5) is not admissible: Perron root of I - A "
                    f"is {perron:.3g} >= 1 (q = {np.round(q, 4).tolist()}) and scaling is off")
            B = B / (1.1 * perron)  # Remark 2 applied at this state only: no guarantee here
            void = 1.0
        k = np.linalg.solve(np.eye(n) - B, kp)
        kbar = k + shift
        u = -G * (c * u0 + kbar * w)
        tau = M_used @ u + h
        return tau, k, kbar, beta, G, bmin, perron, void

    def _advance_state(self, t, kd, beta) -> None:
        """The certificate filter, Φ and λ one sample on, in NumPy (λ varying, or the reference path)."""
        T = self.periods[0]
        lam = self._lam
        self._bound.step(self._phi, lam)
        if self.balance != "static":
            self._phi = dynamic_balance_step(self._phi, kd, beta, lam, T)
        if self._filter is not None:
            want = np.broadcast_to(np.asarray(self.lambda_desired(t), dtype=float), (self.n,))
            new = np.array([f.step(w) for f, w in zip(self._filter, want)])
            self._lam, self._lam_dot = new[:, 0], new[:, 1]

    def sliding_margins(self, true_model, t: float, q, qd, *, friction=None) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate the sliding condition (26) for a given true robot at one state.

        Runs one step of the law from the controller's current internal state
        (see :meth:`set_state`), computes ``ṡ_i`` from ``true_model``'s
        dynamics (with an optional friction torque), and returns
        ``(margin, outside)``: ``margin_i = s_i ṡ_i - (Φ̇_i - η_i)|s_i|`` (the
        condition holds where it is <= 0) and the mask of joints outside
        their layers, where it is required.
        """
        q = as_vector("q", q, self.n)
        qd = as_vector("qd", qd, self.n)
        e_int, lam, lam_dot = self._int_e.copy(), self._lam.copy(), self._lam_dot.copy()
        tau = self.step(t, q, qd)
        sig = {k: v[-1] for k, v in self.signals().items()}
        q_d, qd_d, qdd_d = self.trajectory.evaluate(t)
        e, ed = q - q_d, qd - qd_d
        fr = np.zeros(self.n) if friction is None else as_vector("friction", friction, self.n)
        qdd = true_model.forward_dynamics(q, qd, tau - fr)
        if self.surface == "integral":
            s_dot = qdd - qdd_d + 2 * lam * ed + lam**2 * e + 2 * lam_dot * (e + lam * e_int)
        else:
            s_dot = qdd - qdd_d + lam * ed + lam_dot * e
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
            "uncertainty": self.uncertainty.describe(),
        }
