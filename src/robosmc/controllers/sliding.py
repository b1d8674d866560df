"""Sliding control of n-th order uncertain systems (S85 §2, docs/theory.md §2).

For each channel ``x^(n) = f(X, t) + b(X, t) u + d`` the user declares what
is known: the estimate ``f̂`` with ``|f - f̂| <= F``, the estimate ``b̂`` with
a gain margin ``1/β <= b̂/b <= β`` (or ``β_min <= b̂/b <= β_max``, recentred),
``|d| <= D``, and either ``x_d^(n)`` (from the desired trajectory) or a
bound ``v >= |x_d^(n)|``. With bandwidth λ and margin η the law is

- sliding variable (3): ``s = (d/dt + λ)^(n-1) x̃ = Σ_i C(n-1, i) λ^(n-1-i) x̃^(i)``;
- ``û = -f̂ + x_d^(n) - Σ_{p=1}^{n-1} C(n-1,p) λ^(p-1) (λ x̃^(n-p) + p λ̇ x̃^(n-p-1))``
  (eq. 31; λ̇ = 0 gives eqs. 18-19; ``x_d^(n)`` dropped when only ``v`` is known);
- ``u = (c û - k̄ w(s)) / b̂`` with ``c = 2/(β + 1/β)``, ``ζ = (β - 1/β)/(β + 1/β)``,
  ``k = β (ζ|û| + F + D [+ v] + η)`` (eqs. 7, 10, 17-18 generalised);
- ``w(s) = sgn(s)`` for the ``switched`` law, else ``sat(s/Φ)`` (eq. 19).

Laws (``law=``):

``switched``
    ``k̄ = k``, ``sgn`` (eqs. 7, 10, 18): perfect tracking in continuous time,
    chattering in sampled data.
``static``
    ``k̄ = k``, Φ constant from the static balance ``λΦ = β k_max`` (22)-(23),
    ``k_max`` given or the maximum of ``k(X_d(t), t)`` over the desired
    trajectory sampled at the control period on ``[0, horizon]``.
``dynamic``
    suction control: ``k̄ = k(X) - k(X_d) + λΦ/β`` (27) with Φ from the dynamic
    balance (28)-(29), ``Φ(0) = βk(X_d(0))/λ`` (30). Φ is advanced once per
    sample by the exact solution of (28)-(29) with ``k(X_d)`` held over the
    sample (:func:`robosmc.design.dynamic_balance_step`).
``time-varying-lambda``
    as ``dynamic`` with λ(t) from λ_desired through the critically damped
    filter of break frequency λ₀ (§2.3.2) and the control of eq. (31),
    ``Φ(0) = βk(X_d(0))/λ(0)`` (32).
``quasi-static``
    Remark 3: ``k̄ = k``, ``Φ = βk(X_d, t)/λ(t)``, valid when ``k(X_d)``
    varies slowly with respect to ``λ₀/β²``.

Each tick records, per channel: ``s``, ``Phi``, ``k``, ``kbar``,
``s_over_Phi`` (boundary-layer laws), ``lambda``, ``u``; and, over the
stacked state, ``x_tilde`` and ``precision_bound`` (boundary-layer laws).
The bound is :class:`robosmc.design.BoundaryLayerBound`: ``(2λ)^i Φ/λ^(n-1)``
for a constant Φ and n <= 2 (``2Φ/(eλ)`` and ``2.27Φ`` on the last two
derivatives for n = 3, the exact L1 gains), and a rigorous filtered version
of it while Φ moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Union

import numpy as np

from ..design import (
    BandwidthFilter,
    BoundaryLayerBound,
    dynamic_balance_step,
    gain_margin_constants,
    initial_boundary_layer,
    recentre_gain_margin,
    static_boundary_layer,
)
from ..errors import InvalidParameter, as_vector, check_positive
from ..trajectories import Trajectory
from .base import Controller
from ..design.surface import surface_terms  # noqa: F401  (re-exported: the surface and its rate)

Bound = Union[float, Callable[[np.ndarray, float], float]]
LAWS = ("switched", "static", "dynamic", "time-varying-lambda", "quasi-static")


def sat(y: float) -> float:
    """``y`` if ``|y| <= 1`` else ``sgn(y)`` (S85 eq. 19).

    Parameters
    ----------
    y : float
        The argument.
    """
    return y if -1.0 <= y <= 1.0 else (1.0 if y > 0 else -1.0)


def _bound(name: str, value: Bound) -> Callable[[np.ndarray, float], float]:
    """A bound as a callable of (X, t); constants checked now, callables at every use."""
    if callable(value):
        def checked(X, t, _f=value):
            v = float(_f(X, t))
            if not (np.isfinite(v) and v >= 0):
                raise InvalidParameter(f"{name}(X, t) must return a finite value >= 0, got {v} at t = {t:.6g}")
            return v
        return checked
    v = check_positive(name, value, allow_zero=True)
    return lambda X, t, _v=v: _v


@dataclass(frozen=True)
class SlidingChannel:
    """What is known about one channel ``x^(n) = f(X, t) + b(X, t) u + d``.

    Parameters
    ----------
    order : int
        n >= 1.
    desired : Trajectory
        A one-joint trajectory ``x_d(t)`` (derivatives up to the fourth are
        available, so ``order <= 3``).
    f_hat : callable
        ``f̂(X, t)``: the model of the drift (X is the whole stacked state).
    F : float or callable
        ``F(X, t) >= |f - f̂|`` (S85 eq. 15).
    b_hat : float or callable
        ``b̂(X, t)``, nonzero.
    beta : float
        Gain margin β >= 1: ``1/β <= b̂/b <= β`` (eq. 9). Ignored if
        ``beta_range`` is given.
    beta_range : (float, float) or None
        ``(β_min, β_max)`` with ``β_min <= b̂/b <= β_max``; recentred to
        ``β = sqrt(β_max/β_min)``, ``b̂ <- b̂/sqrt(β_min β_max)``.
    D : float or callable
        ``D(X, t) >= |d|`` (eq. 16).
    v : float, callable or None
        If given, ``x_d^(n)`` is treated as not available and ``v >= |x_d^(n)|``
        enters the gain (eq. 17).
    eta : float
        η > 0 of the sliding condition (4).

    Attributes
    ----------
    resolved : dict
        The bounds as checked callables of ``(X, t)`` (``F``, ``D``, ``v``,
        ``b_hat`` after any recentring) and the constants ``beta``, ``c``,
        ``zeta``, ``eta`` the law uses.
    """

    order: int
    desired: Trajectory
    f_hat: Callable[[np.ndarray, float], float]
    F: Bound = 0.0
    b_hat: Bound = 1.0
    beta: float = 1.0
    beta_range: tuple[float, float] | None = None
    D: Bound = 0.0
    v: Bound | None = None
    eta: float = 0.1
    resolved: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.order, (int, np.integer)) and 1 <= self.order <= 3):
            raise InvalidParameter(f"order must be 1, 2 or 3 (the trajectories give four derivatives), got "
                                   f"{self.order!r}")
        if not isinstance(self.desired, Trajectory) or self.desired.n != 1:
            raise InvalidParameter("desired must be a one-joint Trajectory")
        if not callable(self.f_hat):
            raise InvalidParameter("f_hat must be callable f_hat(X, t)")
        if self.beta_range is not None:
            beta, scale = recentre_gain_margin(*self.beta_range)
        else:
            if not (np.isfinite(float(self.beta)) and float(self.beta) >= 1.0):
                raise InvalidParameter(f"beta (gain margin) must be finite and >= 1, got {self.beta!r}")
            beta, scale = float(self.beta), 1.0
        if callable(self.b_hat):
            def b_hat(X, t, _f=self.b_hat, _s=scale):
                b = float(_f(X, t))
                if not (np.isfinite(b) and b != 0):
                    raise InvalidParameter(f"b_hat(X, t) must be finite and nonzero, got {b} at t = {t:.6g}")
                return _s * b
        else:
            b0 = float(self.b_hat)
            if not (np.isfinite(b0) and b0 != 0):
                raise InvalidParameter(f"b_hat must be finite and nonzero, got {self.b_hat!r}")
            def b_hat(X, t, _b=b0 * scale):
                return _b
        c, zeta = gain_margin_constants(beta)
        fns = {
            "F": _bound("F", self.F),
            "D": _bound("D", self.D),
            "v": None if self.v is None else _bound("v", self.v),
            "b_hat": b_hat,
            "beta": beta,
            "c": c,
            "zeta": zeta,
            "eta": check_positive("eta", self.eta),
        }
        object.__setattr__(self, "resolved", fns)

    @property
    def effective_beta(self) -> float:
        """β after any recentring."""
        return self.resolved["beta"]


@dataclass(frozen=True)
class ChannelLaw:
    """One evaluation of the law on one channel (every quantity it used)."""

    u: float
    s: float
    k: float
    kbar: float
    u_hat: float


def surface(x_tilde: np.ndarray, lam: float) -> float:
    """``s = (d/dt + λ)^(n-1) x̃ = Σ_i C(n-1, i) λ^(n-1-i) x̃^(i)`` (S85 eq. 3) of one channel.

    Parameters
    ----------
    x_tilde : (n,) array
        ``[x̃, x̃', ..., x̃^(n-1)]``.
    lam : float
        λ (rad/s).

    Examples
    --------
    >>> surface(np.array([0.1, 0.2]), 10.0)  # ė + λe
    1.2
    """
    xt = np.ascontiguousarray(np.asarray(x_tilde, dtype=float).reshape(-1, 1))
    return float(surface_terms(xt, np.array([float(lam)]), np.zeros(1))[0][0])


def surface_rate_terms(x_tilde: np.ndarray, lam: float, lam_dot: float) -> float:
    """``Σ_{p=1}^{n-1} C(n-1,p) λ^(p-1) (λ x̃^(n-p) + p λ̇ x̃^(n-p-1))``: ``ṡ - x̃^(n)`` (eq. 31) of one
    channel."""
    xt = np.ascontiguousarray(np.asarray(x_tilde, dtype=float).reshape(-1, 1))
    return float(surface_terms(xt, np.array([float(lam)]), np.array([float(lam_dot)]))[1][0])


def channel_law(
    ch: SlidingChannel,
    X: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    t: float,
    *,
    lam: float,
    lam_dot: float = 0.0,
    thickness: float | None,
    k_desired: float | None = None,
) -> ChannelLaw:
    """The control of one channel at state ``X`` (pure function; S85 eqs. 10, 19, 27, 31).

    Parameters
    ----------
    X : array
        The whole stacked state (what ``f̂``, ``F``, ... receive).
    x : array
        This channel's state ``[x, ..., x^(n-1)]``.
    xd : array
        ``[x_d, ..., x_d^(n)]`` at ``t``.
    thickness : float or None
        Φ; ``None`` for the switched law (``sgn``).
    k_desired : float or None
        ``k(X_d, t)``: given, the gain is the dynamic ``k̄ = k - k(X_d) + λΦ/β`` (27).
    ch : SlidingChannel
        What is known about the channel.
    t : float
        Time (s).
    lam : float
        λ (rad/s).
    lam_dot : float
        λ̇ (rad/s²).
    """
    f = ch.resolved
    n = ch.order
    xt = x - xd[:n]
    s = surface(xt, lam)
    u_hat = -float(ch.f_hat(X, t)) - surface_rate_terms(xt, lam, lam_dot)
    extra = 0.0
    if f["v"] is None:
        u_hat += xd[n]
    else:
        extra = f["v"](X, t)
    beta = f["beta"]
    k = beta * (f["zeta"] * abs(u_hat) + f["F"](X, t) + f["D"](X, t) + extra + f["eta"])
    kbar = k if k_desired is None else k - k_desired + lam * thickness / beta
    w = np.sign(s) if thickness is None else sat(s / thickness)
    u = (f["c"] * u_hat - kbar * w) / f["b_hat"](X, t)
    return ChannelLaw(u=float(u), s=s, k=float(k), kbar=float(kbar), u_hat=float(u_hat))


def channel_desired_gain(ch: SlidingChannel, Xd: np.ndarray, xd: np.ndarray, t: float, lam: float) -> float:
    """``k(X_d, t)``: the gain on the desired trajectory (x̃ = 0, so λ does not enter).

    Parameters
    ----------
    ch : SlidingChannel
        What is known about the channel.
    Xd : array
        The desired stacked state.
    xd : array
        ``[x_d, ..., x_d^(n)]`` of the channel.
    t : float
        Time (s).
    lam : float
        λ (rad/s).
    """
    n = ch.order
    return channel_law(ch, Xd, xd[:n], xd, t, lam=lam, thickness=None).k


# ----- the laws, chosen once (S85 §2.3) -----------------------------------------------------------
class SwitchedLaw:
    """``k̄ = k`` with ``sgn(s)`` (eqs. 7, 10, 18): no boundary layer."""

    name = "switched"
    layers = False  # a boundary layer, and so a precision bound
    static_balance = False  # Φ from the static balance over the desired trajectory (k_max)
    desired_gain = False  # whether the law needs k(X_d) each tick
    follows_lambda_desired = False  # whether λ follows λ_desired through the filter

    def initial_thickness(self, ctrl: "SlidingController") -> np.ndarray:
        """Φ(0) per channel."""
        return np.zeros(len(ctrl.channels))

    def thickness(self, phi: float, k_desired, beta: float, lam: float) -> float:
        """Φ of this tick, before the law."""
        return phi

    def layer(self, phi: float):
        """What the law's ``thickness`` is (``None``: ``sgn``)."""
        return None

    def balanced_gain(self, k_desired):
        """``k(X_d)`` for the dynamic balance's ``k̄`` (27), or ``None`` for ``k̄ = k``."""
        return None

    def next_thickness(self, phi: float, k_desired: float, beta: float, lam: float, dt: float) -> float:
        """Φ one sample on."""
        return phi


class StaticLaw(SwitchedLaw):
    """``k̄ = k``, Φ constant from the static balance ``λΦ = β k_max`` (22)-(23)."""

    name = "static"
    layers = True
    static_balance = True

    def initial_thickness(self, ctrl):
        return ctrl.static_thickness.copy()

    def layer(self, phi: float):
        return phi


class DynamicLaw(StaticLaw):
    """Suction control: ``k̄ = k - k(X_d) + λΦ/β`` (27), Φ by (28)-(29) from ``Φ(0) = βk(X_d(0))/λ`` (30)."""

    name = "dynamic"
    desired_gain = True
    static_balance = False

    def initial_thickness(self, ctrl):
        kd0 = ctrl.desired_gains(0.0)
        return np.array([initial_boundary_layer(k, c.effective_beta, l)
                         for k, c, l in zip(kd0, ctrl.channels, ctrl.bandwidth)])

    def balanced_gain(self, k_desired):
        return k_desired

    def next_thickness(self, phi, k_desired, beta, lam, dt):
        return dynamic_balance_step(phi, k_desired, beta, lam, dt)


class VaryingBandwidthLaw(DynamicLaw):
    """As :class:`DynamicLaw`, with λ(t) from λ_desired through the critically damped filter (§2.3.2, eq. 31)."""

    name = "time-varying-lambda"
    follows_lambda_desired = True


class QuasiStaticLaw(DynamicLaw):
    """Remark 3: ``k̄ = k``, ``Φ = βk(X_d, t)/λ(t)`` each tick."""

    name = "quasi-static"
    follows_lambda_desired = True

    def thickness(self, phi, k_desired, beta, lam):
        return beta * k_desired / lam

    def balanced_gain(self, k_desired):
        return None

    def next_thickness(self, phi, k_desired, beta, lam, dt):
        return phi


_LAWS = {law.name: law for law in (SwitchedLaw(), StaticLaw(), DynamicLaw(), VaryingBandwidthLaw(),
                                   QuasiStaticLaw())}


class SlidingController(Controller):
    """Sliding controller for decoupled n-th order channels (S85 §2).

    ``step(t, X) -> u`` takes the whole stacked state (the measurement an
    :class:`~robosmc.simulation.NthOrderPlant` gives).

    Parameters
    ----------
    channels : sequence of SlidingChannel
    bandwidth : float or sequence of float
        λ (rad/s) per channel (the initial λ for ``time-varying-lambda``).
    period : float
        Sampling period (s).
    law : {"switched", "static", "dynamic", "time-varying-lambda", "quasi-static"}
    k_max : sequence of float or None
        For ``static``: the gain bound per channel; ``None`` computes it over
        the desired trajectory on ``[0, horizon]``.
    horizon : float or None
        Span (s) of that search; default each desired trajectory's duration.
    lambda_desired : callable or None
        ``t -> λ_desired`` (one value or one per channel) for
        ``time-varying-lambda`` (and optionally ``quasi-static``).
    lambda_break : float or None
        λ₀ (rad/s) of the bandwidth filter; default the initial λ.

    Examples
    --------
    >>> from robosmc.trajectories import Sinusoid
    >>> ch = SlidingChannel(order=2, desired=Sinusoid((0.0,), (1.0,), (0.5,)), f_hat=lambda X, t: 0.0, F=1.0)
    >>> ctrl = SlidingController([ch], bandwidth=10.0, period=1e-3, law="dynamic")
    >>> ctrl.step(0.0, [0.0, 0.0]).shape
    (1,)
    """

    name = "sliding"

    def __init__(
        self,
        channels,
        *,
        bandwidth,
        period: float,
        law: str = "dynamic",
        k_max=None,
        horizon: float | None = None,
        lambda_desired: Callable[[float], object] | None = None,
        lambda_break: float | None = None,
    ) -> None:
        chans = tuple(channels)
        if not chans or not all(isinstance(c, SlidingChannel) for c in chans):
            raise InvalidParameter("channels must be a non-empty sequence of SlidingChannel")
        super().__init__(len(chans), (period,))
        if law not in LAWS:
            raise InvalidParameter(f"law must be one of {LAWS}, got {law!r}")
        self.channels, self.law = chans, law
        self._law = _LAWS[law]
        m = len(chans)
        lam = as_vector("bandwidth", bandwidth, m)
        if np.any(lam <= 0):
            raise InvalidParameter(f"bandwidth must be > 0 rad/s, got {lam.tolist()}")
        self.bandwidth = lam
        self.orders = tuple(c.order for c in chans)
        self._slices = [slice(a, a + n) for a, n in zip(np.cumsum((0,) + self.orders[:-1]), self.orders)]
        self.N = int(sum(self.orders))
        if law == "time-varying-lambda" and lambda_desired is None:
            raise InvalidParameter("law 'time-varying-lambda' needs lambda_desired (a callable t -> lambda)")
        if lambda_desired is not None and not callable(lambda_desired):
            raise InvalidParameter("lambda_desired must be callable t -> lambda_desired")
        self.lambda_desired = lambda_desired
        self.lambda_break = None if lambda_break is None else as_vector("lambda_break", lambda_break, m)
        if self.lambda_break is not None and np.any(self.lambda_break <= 0):
            raise InvalidParameter(f"lambda_break must be > 0 rad/s, got {self.lambda_break.tolist()}")
        self.k_max = None
        self.static_thickness = None
        if self._law.static_balance:  # Φ from k_max over the desired trajectory
            if k_max is None:
                k_max = self.search_k_max(horizon)
            self.k_max = as_vector("k_max", k_max, m)
            if np.any(self.k_max <= 0):
                raise InvalidParameter(f"k_max must be > 0, got {self.k_max.tolist()}")
            self.static_thickness = np.array([
                static_boundary_layer(k, c.effective_beta, lam_j).value
                for k, c, lam_j in zip(self.k_max, chans, lam)])
        self._reset()

    # ----- design quantities ------------------------------------------
    def _desired(self, t: float) -> tuple[np.ndarray, list[np.ndarray]]:
        per = [c.desired.derivatives(t, c.order)[:, 0] for c in self.channels]
        Xd = np.concatenate([p[: c.order] for p, c in zip(per, self.channels)])
        return Xd, per

    def desired_gains(self, t: float) -> np.ndarray:
        """``k_j(X_d(t), t)`` per channel."""
        Xd, per = self._desired(t)
        return np.array([channel_desired_gain(c, Xd, p, t, lam)
                         for c, p, lam in zip(self.channels, per, self.bandwidth)])

    def search_k_max(self, horizon: float | None = None) -> np.ndarray:
        """Max of ``k(X_d(t), t)`` over ``t = 0, T, 2T, ... <= horizon`` (the stated domain of ``static``)."""
        span = horizon if horizon is not None else max(c.desired.duration for c in self.channels)
        span = check_positive("horizon", span)
        ticks = int(np.floor(span / self.periods[0] + 1e-9)) + 1
        return np.max([self.desired_gains(k * self.periods[0]) for k in range(ticks)], axis=0)

    # ----- state -------------------------------------------------------
    def _reset(self) -> None:
        T = self.periods[0]
        m = len(self.channels)
        lam0 = self.bandwidth.copy()
        self._filters = None
        if self.lambda_desired is not None and self._law.follows_lambda_desired:
            brk = self.lambda_break if self.lambda_break is not None else lam0
            self._filters = [BandwidthFilter(brk[j], initial=lam0[j], dt=T) for j in range(m)]
        self._lam = lam0
        self._lam_dot = np.zeros(m)
        self._phi = self._law.initial_thickness(self)
        self._bounds = [BoundaryLayerBound(c.order, T) for c in self.channels]
        if self._law.layers:
            for b, p, l in zip(self._bounds, self._phi, lam0):
                b.reset(p, l)

    def step(self, t: float, X) -> np.ndarray:  # type: ignore[override]
        """Control ``u`` (one per channel) at tick ``t`` from the measured stacked state ``X``."""
        return self.advance(float(t), as_vector("X", X, self.N))

    def _step(self, t: float, X: np.ndarray) -> np.ndarray:  # type: ignore[override]
        law = self._law
        Xd, per = self._desired(t)
        m = len(self.channels)
        u, s, k, kbar, kd_all = (np.empty(m) for _ in range(5))
        for j, ch in enumerate(self.channels):
            lam, lam_dot = self._lam[j], self._lam_dot[j]
            k_desired = channel_desired_gain(ch, Xd, per[j], t, lam) if law.desired_gain else None
            self._phi[j] = law.thickness(self._phi[j], k_desired, ch.effective_beta, lam)
            r = channel_law(ch, X, X[self._slices[j]], per[j], t, lam=lam, lam_dot=lam_dot,
                            thickness=law.layer(self._phi[j]), k_desired=law.balanced_gain(k_desired))
            u[j], s[j], k[j], kbar[j] = r.u, r.s, r.k, r.kbar
            kd_all[j] = np.nan if k_desired is None else k_desired
        log = self.log
        log.record("s", s)
        log.record("Phi", self._phi)
        log.record("k", k)
        log.record("kbar", kbar)
        log.record("lambda", self._lam)
        log.record("u", u)
        log.record("x_tilde", X - Xd)
        if law.layers:
            log.record("s_over_Phi", s / self._phi)
            log.record("k_desired", kd_all)
            log.record("precision_bound", np.concatenate(
                [b.bound(p, l) for b, p, l in zip(self._bounds, self._phi, self._lam)]))
        self._advance_state(t, kd_all)
        return u

    def _advance_state(self, t: float, k_desired: np.ndarray) -> None:
        """Φ, λ and the bound filters to the next tick (each held over the sample)."""
        T, law = self.periods[0], self._law
        if not law.layers:
            return
        phi_now = self._phi.copy()
        lam_now = self._lam.copy()
        self._phi = np.array([law.next_thickness(p, k, c.effective_beta, l, T)
                              for p, k, c, l in zip(phi_now, k_desired, self.channels, lam_now)])
        for b, p, l in zip(self._bounds, phi_now, lam_now):
            b.step(p, l)
        if self._filters is not None:
            want = np.broadcast_to(np.asarray(self.lambda_desired(t), dtype=float), (len(self.channels),))
            for j, flt in enumerate(self._filters):
                self._lam[j], self._lam_dot[j] = flt.step(want[j])

    def describe(self) -> dict:
        return {
            **super().describe(),
            "law": self.law,
            "bandwidth": self.bandwidth.tolist(),
            "orders": list(self.orders),
            "beta": [c.effective_beta for c in self.channels],
            "eta": [c.eta for c in self.channels],
            "k_max": None if self.k_max is None else self.k_max.tolist(),
            "static_boundary_layer": None if self.static_thickness is None else self.static_thickness.tolist(),
            "lambda_break": None if self.lambda_break is None else self.lambda_break.tolist(),
        }
