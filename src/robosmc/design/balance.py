"""Boundary layers and the balance conditions (S85 §2.3), as plain arithmetic.

Notation (docs/theory.md §2): order ``n``, bandwidth λ (rad/s), gain margin β >= 1,
gain ``k`` (what multiplies ``sat(s/Φ)`` after dividing by ``b̂``),
boundary-layer thickness Φ and width ``ε = Φ / λ^(n-1)``.

- static balance (22)-(23): ``λ Φ = β k_max``, i.e. ``λⁿ ε = β k_max``;
- precision (§2.3.1): ``|x̃^(i)| <= (2λ)^i ε``, i = 0..n-1;
- dynamic balance (28)-(30): ``Φ̇ + λΦ = β k(X_d)`` while ``k(X_d) >= λΦ/β``,
  else ``Φ̇ + λΦ/β² = k(X_d)/β``; ``Φ(0) = β k(X_d(0)) / λ``;
- gain-margin recentring (§2.3.1): from ``β_min <= b̂/b <= β_max``,
  ``β = sqrt(β_max/β_min)`` and ``b̂ <- b̂ / sqrt(β_min β_max)``;
- the bandwidth filter of §2.3.2: λ(t) is λ_desired through
  ``λ̈ + 2λ₀λ̇ + λ₀²λ = λ₀² λ_desired``.

A manipulator's suction controller chooses its balance once, as one of
:data:`BALANCES` (:class:`StaticBalance`, :class:`DynamicBalance`,
:class:`VaryingBandwidth`): each owns its initial Φ, its Φ step and its
``k̄ - k`` shift (compiled functions its compiled tick calls), and the Φ it
gives along a tabulated trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from numba import njit, types

from ..errors import InvalidParameter, check_positive
from .certificate import check_order as _check_order
from .structures import F1, function_type


@dataclass(frozen=True)
class DesignValue:
    """A number and the one-line reason for it (what the CLI prints).

    Attributes
    ----------
    value : float
        The number.
    explanation : str
        One line saying where it comes from.
    """

    value: float
    explanation: str

    def __float__(self) -> float:
        return float(self.value)

    def __str__(self) -> str:
        return self.explanation


def _check_beta(beta: float) -> float:
    b = float(beta)
    if not (np.isfinite(b) and b >= 1.0):
        raise InvalidParameter(f"beta (gain margin) must be finite and >= 1, got {beta!r}")
    return b


def recentre_gain_margin(beta_min: float, beta_max: float) -> tuple[float, float]:
    """``(β, scale)`` from ``β_min <= b̂/b <= β_max``: use ``b̂ · scale`` as the new estimate.

    ``β = sqrt(β_max / β_min)``, ``scale = 1 / sqrt(β_min β_max)`` (S85 §2.3.1),
    so that ``1/β <= (scale b̂)/b <= β``.

    Parameters
    ----------
    beta_min, beta_max : float
        Bounds on ``b̂/b``.

    Examples
    --------
    >>> recentre_gain_margin(0.5, 2.0)
    (2.0, 1.0)
    """
    lo = check_positive("beta_min", beta_min)
    hi = check_positive("beta_max", beta_max)
    if hi < lo:
        raise InvalidParameter(f"beta_max must be >= beta_min, got beta_min={lo}, beta_max={hi}")
    return float(np.sqrt(hi / lo)), float(1.0 / np.sqrt(lo * hi))


@njit(cache=True)
def margin_constants(beta):
    """``(c, ζ)`` of a gain margin β (S85 eq. 10): ``c = 2/(β + 1/β)``, ``ζ = (β - 1/β)/(β + 1/β)``.

    With ``r = b/b̂ ∈ [1/β, β]``, ``|1 - r c| <= ζ``. Arrays or scalars.
    """
    return 2.0 / (beta + 1.0 / beta), (beta - 1.0 / beta) / (beta + 1.0 / beta)


def gain_margin_constants(beta: float) -> tuple[float, float]:
    """``(c, ζ)`` of the switched law: ``c = 2/(β + 1/β)``, ``ζ = (β - 1/β)/(β + 1/β)`` (S85 eq. 10).

    With ``r = b/b̂ ∈ [1/β, β]``: ``|1 - r c| <= ζ``.

    Parameters
    ----------
    beta : float
        The gain margin β >= 1.
    """
    b = _check_beta(beta)
    c, zeta = margin_constants(b)
    return float(c), float(zeta)


def static_boundary_layer(k_max: float, beta: float, bandwidth: float) -> DesignValue:
    """Φ from the static balance condition ``λΦ = β k_max`` (S85 eqs. 22-23).

    Parameters
    ----------
    k_max : float
        The largest gain.
    beta : float
        β.
    bandwidth : float
        λ (rad/s).
    """
    k = check_positive("k_max", k_max)
    b = _check_beta(beta)
    lam = check_positive("bandwidth", bandwidth)
    phi = b * k / lam
    return DesignValue(phi, f"static balance lambda Phi = beta k_max: Phi = {b:g} x {k:.4g} / {lam:g} = {phi:.4g}")


def balance_width(k_max: float, beta: float, bandwidth: float, n: int) -> DesignValue:
    """The best attainable width ``ε = β k_max / λⁿ`` from the balance condition (S85 eq. 23).

    Parameters
    ----------
    k_max : float
        The largest gain.
    beta : float
        The gain margin β >= 1.
    bandwidth : float
        λ (rad/s).
    n : int
        The system's order.

    Examples
    --------
    >>> round(balance_width(5.0, 1.2, 10.0, 2).value, 6)  # the §2.3.1 form ε₁ = β₁ k₁max / λ²
    0.06
    """
    k = check_positive("k_max", k_max)
    b = _check_beta(beta)
    lam = check_positive("bandwidth", bandwidth)
    n = _check_order(n)
    eps = b * k / lam**n
    bounds = ", ".join(f"{x:.3g}" for x in eps * (2 * lam) ** np.arange(n))
    return DesignValue(eps, f"balance lambda^n eps = beta k_max: eps = {b:g} x {k:.4g} / {lam:g}^{n} = {eps:.4g}; "
                            f"|x~^(i)| <= (2 lambda)^i eps = [{bounds}]")


def layer_width(thickness: float, bandwidth: float, n: int) -> float:
    """Boundary-layer width ``ε = Φ / λ^(n-1)`` (S85 eq. 12).

    Parameters
    ----------
    thickness : float
        Φ.
    bandwidth : float
        λ (rad/s).
    n : int
        The system's order.
    """
    phi = check_positive("boundary_layer", thickness)
    return phi / check_positive("bandwidth", bandwidth) ** (_check_order(n) - 1)


def precision_bounds(thickness: float, bandwidth: float, n: int) -> np.ndarray:
    """``(2λ)^i ε`` for ``i = 0..n-1``: guaranteed ``|x̃^(i)|`` inside the layer (S85 §2.3.1).

    Parameters
    ----------
    thickness : float
        Φ.
    bandwidth : float
        λ (rad/s).
    n : int
        The system's order.

    Examples
    --------
    >>> precision_bounds(2.0, 10.0, 2)  # ε = Φ/λ = 0.2; |x̃| <= 0.2, |x̃'| <= 4
    array([0.2, 4. ])
    """
    eps = layer_width(thickness, bandwidth, n)
    lam = float(bandwidth)
    return eps * (2 * lam) ** np.arange(n)


def initial_boundary_layer(k_desired0: float, beta: float, bandwidth: float) -> float:
    """``Φ(0) = β k(X_d(0), 0) / λ(0)`` (S85 eqs. 30, 32).

    Parameters
    ----------
    k_desired0 : float
        ``k(X_d(0))``.
    beta : float
        β.
    bandwidth : float
        λ(0) (rad/s).
    """
    return _check_beta(beta) * check_positive("k(X_d(0))", k_desired0) / check_positive("bandwidth", bandwidth)


def dynamic_balance_rate(thickness: float, k_desired: float, beta: float, bandwidth: float) -> float:
    """Φ̇ from the dynamic balance conditions (S85 eqs. 28-29).

    Parameters
    ----------
    thickness : float
        Φ.
    k_desired : float
        ``k(X_d)``.
    beta : float
        β.
    bandwidth : float
        λ (rad/s).
    """
    phi, k, b, lam = float(thickness), float(k_desired), float(beta), float(bandwidth)
    if k >= lam * phi / b:
        return b * k - lam * phi  # (28)
    return k / b - lam * phi / b**2  # (29)


def dynamic_balance_step(thickness, k_desired, beta, bandwidth, dt: float):
    """Φ after ``dt`` with ``k(X_d)`` and λ held: the exact solution of (28)-(29).

    Both cases relax to the same equilibrium ``Φ* = β k / λ``: (28) applies
    while ``Φ <= Φ*`` (rate λ), (29) while ``Φ >= Φ*`` (rate λ/β²), and an
    exponential approach never crosses ``Φ*``, so one exponential per
    sample is exact for a held ``k`` (:func:`exponential_balance`,
    the controllers' own update). Scalars give a float; arrays (one entry
    per joint) an array.

    Parameters
    ----------
    thickness : float or array
        Φ now.
    k_desired : float or array
        ``k(X_d)``, held.
    beta : float or array
        β.
    bandwidth : float or array
        λ (rad/s), held.
    dt : float
        The sample (s).

    Examples
    --------
    >>> round(dynamic_balance_step(1.0, 2.0, 1.0, 10.0, 0.1), 6)  # Φ* = 0.2, shrinking at rate 10
    0.494304
    """
    args = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (thickness, k_desired, beta, bandwidth)))
    shape = args[0].shape
    flat = [np.ascontiguousarray(a.reshape(-1)) for a in args]
    out = exponential_balance(*flat, float(dt)).reshape(shape)
    return float(out) if out.ndim == 0 else out


@njit(cache=True)
def exponential_balance(phi, k_desired, beta, lam, dt):
    """Φ after ``dt`` with ``k(X_d)`` and λ held: the exact solution of (28)-(29), per joint (arrays).

    Both cases relax to ``Φ* = β k / λ``: (28) while ``Φ <= Φ*`` (rate λ),
    (29) while ``Φ >= Φ*`` (rate λ/β²); an exponential approach never
    crosses ``Φ*``, so one exponential per sample is exact for a held ``k``.
    """
    n = phi.shape[0]
    out = np.empty(n)
    for j in range(n):
        target = beta[j] * k_desired[j] / lam[j]
        rate = lam[j] if phi[j] <= target else lam[j] / beta[j] ** 2
        out[j] = target + (phi[j] - target) * np.exp(-rate * dt)
    return out


@njit(cache=True)
def _layers_along(k_desired, beta, lam, dt):
    """Φ per tick from (30) by :func:`exponential_balance`'s arithmetic, ``k(X_d)`` and β held over each sample
    (compiled: a precision search evaluates it for many λ); (28)'s factor ``exp(-λ dt)``, the same at every
    tick, is computed once per joint, so only (29)'s, whose rate ``λ/β²`` moves with β, costs an exponential a
    tick."""
    Phi = np.empty_like(k_desired)
    Phi[0] = beta[0] * k_desired[0] / lam
    n = k_desired.shape[1]
    rising = np.empty(n)
    for j in range(n):
        rising[j] = np.exp(-lam[j] * dt)
    for k in range(1, k_desired.shape[0]):
        for j in range(n):
            phi, b = Phi[k - 1, j], beta[k - 1, j]
            target = b * k_desired[k - 1, j] / lam[j]
            if phi <= target:
                Phi[k, j] = target + (phi - target) * rising[j]
            else:
                rate = lam[j] / b ** 2
                Phi[k, j] = target + (phi - target) * np.exp(-rate * dt)
    return Phi


class BandwidthFilter:
    """λ(t): λ_desired through ``λ̈ + 2λ₀λ̇ + λ₀²λ = λ₀² λ_desired`` (S85 §2.3.2).

    Critically damped, break frequency λ₀; discretised exactly for a
    λ_desired held over each sample (one matrix exponential, computed once).

    Parameters
    ----------
    break_frequency : float
        λ₀ (rad/s), ``> 0``.
    initial : float
        λ(0) (rad/s), ``> 0``; λ̇(0) = 0.
    dt : float
        Sample period (s).

    Examples
    --------
    >>> f = BandwidthFilter(10.0, initial=5.0, dt=0.01)
    >>> for _ in range(300):
    ...     lam, lam_dot = f.step(8.0)
    >>> round(lam, 6)
    8.0
    """

    def __init__(self, break_frequency: float, *, initial: float, dt: float) -> None:
        w = check_positive("break_frequency", break_frequency)
        self.initial = check_positive("initial bandwidth", initial)
        self.dt = check_positive("dt", dt)
        A = np.array([[0.0, 1.0, 0.0], [-(w**2), -2 * w, w**2], [0.0, 0.0, 0.0]])
        E = expm(A * self.dt)
        self._Ad, self._Bd = E[:2, :2], E[:2, 2]
        self.reset()

    def reset(self) -> None:
        self.state = np.array([self.initial, 0.0])

    @property
    def value(self) -> tuple[float, float]:
        """Current ``(λ, λ̇)``."""
        return float(self.state[0]), float(self.state[1])

    def step(self, desired: float) -> tuple[float, float]:
        """Advance one sample with λ_desired held; return the new ``(λ, λ̇)``."""
        self.state = self._Ad @ self.state + self._Bd * float(desired)
        return self.value

    def next(self, bandwidth: float, rate: float, desired: float) -> tuple[float, float]:
        """``(λ, λ̇)`` one sample after ``(bandwidth, rate)`` with λ_desired held: the same map as :meth:`step`,
        on a state the caller holds (this filter's own is left alone).

        Parameters
        ----------
        bandwidth, rate : float
            λ (rad/s) and λ̇ (rad/s²) now.
        desired : float
            λ_desired over the sample (rad/s).
        """
        x = self._Ad @ np.array([bandwidth, rate], dtype=float) + self._Bd * float(desired)
        return float(x[0]), float(x[1])


# ----- the balance of a manipulator's suction controller, chosen once (S85 (22)-(32)) ----------------------
SHIFT = function_type(F1(F1, F1, F1, F1))  # (λ, Φ, β, k(X_d)) -> k̄ - k
ADVANCE = function_type(types.void(F1, F1, F1, F1, types.float64))  # (Φ, k(X_d), β, λ, dt): Φ one sample on


@njit(cache=True)
def no_shift(lam, phi, beta, k_desired):
    """``k̄ = k``: the static balance's gain."""
    return np.zeros(lam.shape[0])


@njit(cache=True)
def layer_shift(lam, phi, beta, k_desired):
    """``k̄ - k = λΦ/β - k(X_d)`` (27): the dynamic balance's gain."""
    return lam * phi / beta - k_desired


@njit(cache=True)
def hold_thickness(phi, k_desired, beta, lam, dt):
    """Φ constant (the static balance)."""


@njit(cache=True)
def balance_thickness(phi, k_desired, beta, lam, dt):
    """Φ one sample on by (28)-(29), in place (:func:`exponential_balance`)."""
    phi[:] = exponential_balance(phi, k_desired, beta, lam, dt)


class StaticBalance:
    """``Φ_i = max_t ρ β_i k_i(X_d) / λ_i`` (22)-(23), constant; λ constant; ``k̄ = k``.

    Parameters
    ----------
    period : float
        The controller's sampling period (s).
    """

    name = "static"
    shift = staticmethod(no_shift)  # k̄ - k, compiled
    advance = staticmethod(hold_thickness)  # Φ one sample on, compiled

    def __init__(self, period: float) -> None:
        self.period = check_positive("period", period)

    def layers_along(self, k_desired: np.ndarray, beta: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Φ per tick of a table of ``k(X_d)`` and β (ticks, n): ``max_t β k(X_d) / λ``."""
        Phi = np.empty_like(k_desired)
        Phi[:] = (beta * k_desired).max(axis=0) / lam
        return Phi

    def initial_thickness(self, bkd: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Φ(0)."""
        return bkd.max(axis=0) / lam

    def static_thickness(self, bkd: np.ndarray, lam: np.ndarray) -> np.ndarray | None:
        """The constant Φ (``None`` for a balance whose Φ moves)."""
        return self.initial_thickness(bkd, lam)

    def thickness_rate(self, phi, k_desired, beta, lam) -> np.ndarray:
        """Φ̇ at one tick (zero)."""
        return np.zeros(np.shape(phi))

    def cover_feedback(self, beta: np.ndarray, lam: np.ndarray):
        """The layer feedback's gain along the table, ``k(X_d) -> k̄``, for the hold and delay's cover
        (:func:`robosmc.design.delay.cover_delay`): ``None``, the gain itself."""
        return None

    def filters(self, bandwidth: np.ndarray):
        """The per-joint λ filters, maps from one ``(λ, λ̇)`` to the next (none: λ is constant)."""
        return None

    def bandwidth_step(self, lam, lam_dot, t, filters):
        """``(λ, λ̇)`` at the next tick."""
        return lam, lam_dot


class DynamicBalance(StaticBalance):
    """Suction control: Φ from (28)-(29), ``Φ(0) = β k(X_d(0))/λ`` (30), advanced by the exact exponential
    (:func:`exponential_balance`); ``k̄ = k - k(X_d) + λΦ/β`` (27)."""

    name = "dynamic"
    shift = staticmethod(layer_shift)
    advance = staticmethod(balance_thickness)

    def layers_along(self, k_desired: np.ndarray, beta: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Φ per tick along a table of ``k(X_d)`` and β, by the balance's exact update from (30)."""
        def plain(x):
            return np.ascontiguousarray(x, dtype=float)

        return _layers_along(plain(k_desired), plain(beta), plain(np.broadcast_to(lam, k_desired.shape[1:])),
                             float(self.period))

    def initial_thickness(self, bkd: np.ndarray, lam: np.ndarray) -> np.ndarray:
        return bkd[0] / lam  # (30), (32)

    def static_thickness(self, bkd, lam):
        return None

    def thickness_rate(self, phi, k_desired, beta, lam) -> np.ndarray:
        """Φ̇ by (28)-(29), per joint."""
        return np.array([dynamic_balance_rate(p, k, b, lm) for p, k, b, lm in zip(phi, k_desired, beta, lam)])

    def cover_feedback(self, beta: np.ndarray, lam: np.ndarray):
        """``k(X_d) -> λΦ/β`` with Φ the dynamic balance along the table: the layer's feedback lags a falling
        ``k(X_d)``."""
        return lambda k_desired: lam * self.layers_along(k_desired, beta, lam) / beta


class VaryingBandwidth(DynamicBalance):
    """As :class:`DynamicBalance`, with λ(t) = λ_desired through the critically damped filter (§2.3.2).

    Parameters
    ----------
    period : float
        The controller's sampling period (s).
    lambda_desired : callable
        ``t -> λ_desired`` (one value, or one per joint).
    lambda_break : float or None
        λ₀ (rad/s) of the filter; default each joint's initial λ.
    """

    name = "time-varying-lambda"

    def __init__(self, period: float, lambda_desired, lambda_break: float | None = None) -> None:
        super().__init__(period)
        if not callable(lambda_desired):
            raise InvalidParameter("balance 'time-varying-lambda' needs lambda_desired, a callable t -> lambda")
        self.lambda_desired = lambda_desired
        self.lambda_break = None if lambda_break is None else check_positive("lambda_break", lambda_break)

    def filters(self, bandwidth: np.ndarray):
        return [BandwidthFilter(self.lambda_break or lam, initial=lam, dt=self.period) for lam in bandwidth]

    def bandwidth_step(self, lam, lam_dot, t, filters):
        """``(λ, λ̇)`` at the next tick from the controller's own ``(λ, λ̇)`` (the filters hold no state of theirs:
        :meth:`BandwidthFilter.next`)."""
        want = np.broadcast_to(np.asarray(self.lambda_desired(t), dtype=float), (lam.size,))
        new = np.array([f.next(lm, ld, w) for f, lm, ld, w in zip(filters, lam, lam_dot, want)])
        return np.ascontiguousarray(new[:, 0]), np.ascontiguousarray(new[:, 1])


#: the balances a suction controller can use, by name
BALANCES = ("static", "dynamic", "time-varying-lambda")


def balance_named(name: str, period: float, *, lambda_desired=None, lambda_break: float | None = None):
    """The balance called ``name`` (one of :data:`BALANCES`) for a controller of ``period``.

    Parameters
    ----------
    name : {"static", "dynamic", "time-varying-lambda"}
        The balance.
    period : float
        The sampling period (s).
    lambda_desired : callable or None
        ``t -> λ_desired`` (``time-varying-lambda`` only).
    lambda_break : float or None
        λ₀ of the λ filter (``time-varying-lambda`` only).

    Examples
    --------
    >>> balance_named("dynamic", 1e-3).name
    'dynamic'
    """
    if name == "static":
        return StaticBalance(period)
    if name == "dynamic":
        return DynamicBalance(period)
    if name == "time-varying-lambda":
        return VaryingBandwidth(period, lambda_desired, lambda_break)
    raise InvalidParameter(f"balance must be one of {BALANCES}, got {name!r}")
