"""The sliding surface ``s = (d/dt + λ)^(n-1) x̃`` (S85 eq. 3) and its rate, compiled: the one implementation.

The n-th order channels (:mod:`robosmc.controllers.sliding`) and the
manipulator's integral and plain surfaces
(:class:`~robosmc.controllers.SuctionController`, through
:mod:`robosmc.design.suction_core`) all call :func:`surface_terms`. The
manipulator's two surfaces are :class:`Surface` values (:data:`SURFACES`),
each with its order and the compiled functions of its state, chosen once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit, types

from ..errors import InvalidParameter
from .structures import F1, F2, function_type


@njit(cache=True)
def _binomial(n, k):
    out = 1.0
    for i in range(k):
        out = out * (n - i) / (i + 1)
    return out


@njit(cache=True)
def surface_terms(x_tilde, lam, lam_dot):
    """``(s, ṡ - x̃^(n), its λ̇ part)`` per channel, for ``x_tilde`` of shape ``(n, channels)`` (S85 eqs. 3, 31).

    ``s = (d/dt + λ)^(n-1) x̃ = Σ_i C(n-1, i) λ^(n-1-i) x̃^(i)`` and, with λ(t),
    ``ṡ - x̃^(n) = Σ_{p=1}^{n-1} C(n-1,p) λ^(p-1) (λ x̃^(n-p) + p λ̇ x̃^(n-p-1))``;
    the λ̇ part ``Σ_p C(n-1,p) p λ^(p-1) λ̇ x̃^(n-p-1)`` is what §3.3 Remark 2
    raises the gains by. ``lam``, ``lam_dot``: one per channel. The one
    implementation of the surface: the n-th order channels and the
    manipulator's integral (``x = ∫e``, n = 3) and plain (``x = e``, n = 2)
    surfaces all call it.
    """
    n, m = x_tilde.shape
    s = np.empty(m)
    rate = np.empty(m)
    rate_lam_dot = np.empty(m)
    for j in range(m):
        lm, ld = lam[j], lam_dot[j]
        acc = 0.0
        for i in range(n):
            acc += _binomial(n - 1, i) * lm ** (n - 1 - i) * x_tilde[i, j]
        s[j] = acc
        r = 0.0
        rf = 0.0
        for p in range(1, n):
            c = _binomial(n - 1, p)
            r += c * lm ** (p - 1) * (lm * x_tilde[n - p, j] + p * ld * x_tilde[n - p - 1, j])
            rf += c * p * lm ** (p - 1) * ld * x_tilde[n - p - 1, j]
        rate[j] = r
        rate_lam_dot[j] = rf
    return s, rate, rate_lam_dot


# ----- the manipulator's two surfaces, chosen once (a controller's strategy) -----------------------
STATES = function_type(F2(F1, F1, F1))  # (∫e, e, ė) -> x̃ = [∫e,] e, ė, shape (order, n)
INTEGRATE = function_type(types.void(F1, F1, types.float64))  # (∫e, e, dt): ∫e one sample on, in place


@njit(cache=True)
def integral_states(int_e, e, ed):
    """``x̃ = [∫e, e, ė]`` of the integral surface (37), ``x = ∫e``, order 3."""
    xt = np.empty((3, e.shape[0]))
    xt[0] = int_e
    xt[1] = e
    xt[2] = ed
    return xt


@njit(cache=True)
def plain_states(int_e, e, ed):
    """``x̃ = [e, ė]`` of the plain surface ``ė + λe``, order 2 (``∫e`` unused)."""
    xt = np.empty((2, e.shape[0]))
    xt[0] = e
    xt[1] = ed
    return xt


@njit(cache=True)
def integrate_error(int_e, e, dt):
    """``∫e`` one sample on (rectangle rule, ``e`` held): the integral surface's extra state."""
    int_e[:] = int_e + e * dt


@njit(cache=True)
def no_integral(int_e, e, dt):
    """The plain surface keeps no integral."""


@dataclass(frozen=True)
class Surface:
    """A manipulator's sliding surface, chosen once: its order and the compiled functions of its state.

    Attributes
    ----------
    name : str
        ``"integral"`` or ``"plain"``.
    order : int
        n of ``(d/dt + λ)^(n-1) x̃``: 3 for ``x = ∫e``, 2 for ``x = e``.
    states : compiled function
        ``(∫e, e, ė) -> x̃`` (order, n).
    integrate : compiled function
        ``(∫e, e, dt)``: the surface's integral one sample on, in place.
    """

    name: str
    order: int
    states: object = field(repr=False)
    integrate: object = field(repr=False)


#: ``s = ė + 2λe + λ²∫e`` (S85 eq. 37) and ``s = ė + λe``
SURFACES = {"integral": Surface("integral", 3, integral_states, integrate_error),
            "plain": Surface("plain", 2, plain_states, no_integral)}


def surface_named(name: str) -> Surface:
    """The :class:`Surface` called ``name``, or :class:`~robosmc.errors.InvalidParameter` naming the choices.

    Parameters
    ----------
    name : {"integral", "plain"}
        The surface.

    Examples
    --------
    >>> surface_named("integral").order
    3
    """
    if name not in SURFACES:
        raise InvalidParameter(f"surface must be one of {tuple(SURFACES)}, got {name!r}")
    return SURFACES[name]
