"""A plant that changes at a known time: a payload picked up (or released) during the run.

:class:`PayloadChange` runs ``before`` until ``time`` and ``after`` from then
on; everything but the integration (measurement, recording, saturation,
delay, disturbance, the divergence check) is ``before``'s, so both must be
the same kind of plant with the same state layout (the same robot with a
different payload, say :meth:`Plant.from_file` of two
:meth:`~robosmc.models.Perturbation.apply` results).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InvalidParameter, check_positive
from .protocol import Integration, Stepper


@dataclass(frozen=True)
class PayloadChange:
    """``before`` over ``[0, time)``, ``after`` over ``[time, ∞)`` (ticks at or after ``time`` integrate
    ``after``).

    Parameters
    ----------
    before, after : Plant
        Same kind, same ``n`` and state size, same delay.
    time : float
        The change (s), ``>= 0``: put it on the tick grid.

    Examples
    --------
    >>> from robosmc.models import Perturbation, load
    >>> from robosmc.simulation import Plant
    >>> arm = load("lkc3")
    >>> p = PayloadChange(Plant(arm), Plant(Perturbation.uniform(3, payload=0.2).apply(arm)), 1.0)
    >>> p.n, p.describe()["change_time"]
    (3, 1.0)
    """

    before: object
    after: object
    time: float

    def __post_init__(self) -> None:
        check_positive("time", self.time, allow_zero=True)
        b, a = self.before, self.after
        if type(a) is not type(b) or a.n != b.n or a.state_size != b.state_size:
            raise InvalidParameter(f"before and after must be plants of one kind and state layout, got "
                                   f"{type(b).__name__} (n={b.n}) and {type(a).__name__} (n={a.n})")
        if a.delay_samples != b.delay_samples:
            raise InvalidParameter(f"before and after must have the same delay, got {b.delay_samples} and "
                                   f"{a.delay_samples} samples")

    def __getattr__(self, name):  # every other member (measure, record, saturate, ...) is before's
        if name in ("before", "after", "time"):
            raise AttributeError(name)
        return getattr(self.before, name)

    def stepper(self, period: float, integration: Integration) -> Stepper:
        """``before``'s step until ``time``, ``after``'s from the tick at ``time`` on."""
        first, second = self.before.stepper(period, integration), self.after.stepper(period, integration)
        # the tick at `time` (within rounding) already integrates after
        switch = float(self.time) - 0.5 * float(period)

        def advance(t, x, tau, d):
            return (second if t >= switch else first)(t, x, tau, d)

        return advance

    def describe(self) -> dict:
        return {**self.before.describe(), "change_time": float(self.time), "after": self.after.describe()}
