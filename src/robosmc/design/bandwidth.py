"""How large the bandwidth λ may be (S85 §2.3.1, its example and Remark 1).

λ (rad/s) is the break frequency of the error filter ``s = (d/dt + λ)^(n-1) x̃``
and, by the balance condition, of the s-dynamics too; it must stay below the
frequencies of what the model leaves out:

- an unmodeled structural mode of frequency ν (Hz): ``λ <= (2π/3) ν``
  (the §2.3.1 example: 5 Hz gives λ = 10 rad/s < 10.47 rad/s);
- sampling at ν_s (Hz) with a processing delay τ (s):
  ``2 (1 + τ ν_s) λ < ν_s`` (Remark 1; a full-period delay gives λ < ν_s / 4).
  The paper writes the sampling rate, in Hz, against λ in rad/s; we keep
  its inequality as printed.
"""

from __future__ import annotations

import numpy as np

from ..errors import check_positive
from .balance import DesignValue


def structural_limit(frequency: float) -> DesignValue:
    """Largest λ (rad/s) for an unmodeled structural mode at ``frequency`` (Hz).

    Parameters
    ----------
    frequency : float
        Lowest unmodeled structural mode (Hz).

    Examples
    --------
    >>> round(structural_limit(5.0).value, 3)
    10.472
    """
    nu = check_positive("frequency", frequency)
    lam = 2 * np.pi / 3 * nu
    return DesignValue(lam, f"structural mode at {nu:g} Hz: lambda <= (2 pi / 3) nu = {lam:.4g} rad/s")


def sampling_limit(sampling_rate: float, delay: float = 0.0) -> DesignValue:
    """Largest λ (rad/s) for sampling at ``sampling_rate`` (Hz) with processing ``delay`` (s).

    Parameters
    ----------
    sampling_rate : float
        Sampling rate (Hz).
    delay : float
        Processing delay (s).

    Examples
    --------
    >>> sampling_limit(1000.0, delay=1e-3).value  # full-period delay: ν_s / 4
    250.0
    """
    nu = check_positive("sampling_rate", sampling_rate)
    tau = check_positive("delay", delay, allow_zero=True)
    lam = nu / (2 * (1 + tau * nu))
    return DesignValue(
        lam,
        f"sampling at {nu:g} Hz with {tau:g} s processing delay: 2 (1 + tau nu) lambda < nu gives "
        f"lambda < {lam:.4g} rad/s",
    )


def bandwidth_limit(
    *, structural_frequency: float | None = None, sampling_rate: float | None = None, delay: float = 0.0
) -> DesignValue:
    """The smaller of the structural and sampling limits that apply.

    Parameters
    ----------
    structural_frequency : float or None
        Lowest unmodeled mode (Hz).
    sampling_rate : float or None
        Sampling rate (Hz).
    delay : float
        Processing delay (s).

    Examples
    --------
    >>> lim = bandwidth_limit(structural_frequency=5.0, sampling_rate=1000.0, delay=1e-3)
    >>> round(lim.value, 3), lim.explanation.startswith("structural")
    (10.472, True)
    """
    limits = []
    if structural_frequency is not None:
        limits.append(structural_limit(structural_frequency))
    if sampling_rate is not None:
        limits.append(sampling_limit(sampling_rate, delay))
    if not limits:
        return DesignValue(float("inf"), "no structural mode or sampling rate given: lambda is not limited")
    return min(limits, key=lambda d: d.value)


def computed_torque_critical_ratio(bandwidth: float, delay: float) -> float:
    """The inertia ratio κ at which computed torque's linearised loop loses stability under a delay.

    With a true inertia ``R`` and the model's ``R̂``, each mode of computed
    torque's error dynamics is ``ë = -κ (2λ ė + λ² e)`` delayed by ``τ``,
    ``κ`` an eigenvalue of ``R⁻¹R̂`` (1 for a perfect model). The loop
    ``L(s) = κ (λ² + 2λ s) e^{-sτ} / s²`` has one gain crossover ``ω_c``
    (``|L|`` falls with ω) and the phase margin ``atan(2ω_c/λ) - ω_c τ``;
    this returns the κ where that margin is 0 (bisection on κ), ``inf``
    without delay. A sampled loop's hold adds half a period to ``τ``.

    Parameters
    ----------
    bandwidth : float
        λ (rad/s), ``> 0``.
    delay : float
        τ (s), ``>= 0``.

    Examples
    --------
    >>> round(computed_torque_critical_ratio(20.0, 0.0025), 2)  # λ = 20 rad/s, 2 samples + half a hold at 1 kHz
    15.55
    """
    lam = check_positive("bandwidth", bandwidth)
    tau = check_positive("delay", delay, allow_zero=True)
    if tau == 0:
        return float("inf")

    def margin(kappa: float) -> float:
        # crossover: κ² (λ⁴ + 4λ²ω²) = ω⁴, a quadratic in ω²
        w2 = (4 * kappa**2 * lam**2 + np.sqrt(16 * kappa**4 * lam**4 + 4 * kappa**2 * lam**4)) / 2
        w = np.sqrt(w2)
        return float(np.arctan(2 * w / lam) - w * tau)

    lo, hi = 1e-9, 1.0
    while margin(hi) > 0:
        lo, hi = hi, hi * 2
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if margin(mid) > 0 else (lo, mid)
    return (lo + hi) / 2
