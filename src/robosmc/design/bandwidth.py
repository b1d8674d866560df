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
