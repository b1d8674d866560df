"""Sampled-data timing: the one place where periods become tick indices.

The rules (see ``docs/timing.md`` for the worked example):

- time is an integer tick index ``k`` of the fastest period ``T``;
  ``t_k = k * T`` is computed from ``k``, never by adding ``T`` repeatedly;
- every other period is a whole multiple ``r T`` and its loop runs at the
  ticks with ``k % r == 0``;
- at tick ``k`` a controller sees the plant state just before ``t_k`` and
  its torque is held on ``[t_k, t_{k+1})``; with a delay of ``d`` samples
  the torque computed at tick ``k`` acts on ``[t_{k+d}, t_{k+d+1})``.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidParameter, check_positive

#: relative tolerance when testing that a period is a whole multiple of another
#: (periods written in decimal, e.g. 0.01 / 0.001, are not exact in binary)
RATIO_RTOL = 1e-9

#: the additions a clock may make per tick whose rounding :func:`tick_time` forgives (a simulator that adds a
#: substep several times a tick: MuJoCo's ``data.time``)
CLOCK_ADDITIONS = 16


def whole_ratio(period: float, base: float, *, name: str = "period") -> int:
    """``period / base`` as an integer, or :class:`InvalidParameter`.

    Parameters
    ----------
    period : float
        A period (s).
    base : float
        The fastest period (s).
    name : str
        What ``period`` is, for the message.
    """
    check_positive(name, period)
    check_positive("base period", base)
    r = period / base
    k = int(round(r))
    if k < 1 or abs(r - k) > RATIO_RTOL * max(1.0, r):
        raise InvalidParameter(
            f"{name} {period!r} s is not a whole multiple of the fastest period {base!r} s (ratio {r:.6g})"
        )
    return k


def tick_ratios(periods) -> tuple[int, ...]:
    """Ratio of every period to the fastest one (``periods[0]``).

    Parameters
    ----------
    periods : sequence of float
        The periods (s), the fastest first.

    Examples
    --------
    >>> tick_ratios((0.001, 0.01, 0.05))
    (1, 10, 50)
    """
    periods = tuple(periods)
    if not periods:
        raise InvalidParameter("periods must name at least one sampling period")
    base = check_positive("periods[0]", periods[0])
    if min(periods) < base:
        raise InvalidParameter(f"periods[0] must be the fastest period, got {periods}")
    return tuple(whole_ratio(p, base, name=f"periods[{i}]") for i, p in enumerate(periods))


def n_ticks(duration: float, period: float) -> int:
    """Number of ticks ``N`` with ``N * period == duration`` (a whole number, or an error).

    Parameters
    ----------
    duration : float
        Simulated time (s).
    period : float
        The fastest period (s).
    """
    check_positive("duration", duration)
    return whole_ratio(duration, period, name="duration")


def tick_times(period: float, n: int) -> np.ndarray:
    """``t_k = k * period`` for ``k = 0 .. n-1``, from the integer index.

    Parameters
    ----------
    period : float
        The fastest period (s).
    n : int
        Number of ticks.
    """
    return np.arange(int(n)) * float(period)


def tick_time(t: float, tick: int, period: float) -> float | None:
    """Tick ``tick``'s time ``tick * period`` when ``t`` is that time up to the rounding of a clock that adds the
    period (or up to :data:`CLOCK_ADDITIONS` substeps of it) each tick, else ``None``.

    Such a clock (``t += T``; MuJoCo's ``data.time``) drifts from ``k T`` by at most half an ulp per addition,
    so by at most ``CLOCK_ADDITIONS (k + 1) ulp(k T)``: about 2e-8 s after 10^5 ticks of 1 ms, 2e-6 s after
    10^6 (0.2% of a period). A time further off is off the tick grid.

    Parameters
    ----------
    t : float
        The time a caller gave for the tick (s).
    tick : int
        The tick's index ``k``.
    period : float
        The tick period ``T`` (s).

    Examples
    --------
    >>> t = 0.0
    >>> for _ in range(1000):
    ...     t += 0.001
    >>> t == 1000 * 0.001, tick_time(t, 1000, 0.001), tick_time(1.0 + 1e-6, 1000, 0.001)
    (False, 1.0, None)
    """
    on = tick * period
    if t == on or abs(t - on) <= CLOCK_ADDITIONS * (tick + 1) * math.ulp(max(abs(on), abs(t))):
        return on
    return None


def is_due(tick: int, ratio: int) -> bool:
    """Whether a loop of ``ratio`` fast ticks runs at integer tick ``tick``.

    Parameters
    ----------
    tick : int
        The fast tick index.
    ratio : int
        The slow period in fast ticks.
    """
    return tick % ratio == 0
