"""The sliding surface ``s = (d/dt + λ)^(n-1) x̃`` (S85 eq. 3) and its rate, compiled: the one implementation.

The n-th order channels (:mod:`robosmc.controllers.sliding`) and the
manipulator's integral and plain surfaces
(:class:`~robosmc.controllers.SuctionController`, through
:mod:`robosmc.design.suction_core`) all call :func:`surface_terms`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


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
