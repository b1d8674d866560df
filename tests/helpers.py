"""Small controllers used by the tests: open-loop torques and call counters."""

from __future__ import annotations

import numpy as np

from robosmc.controllers import Controller
from robosmc.simulation import is_due, tick_ratios


class OpenLoop(Controller):
    """``τ(t) = f(t)``: ignores the state."""

    name = "open-loop"

    def __init__(self, n, period, f=None):
        super().__init__(n, (period,))
        self.f = f or (lambda t: np.zeros(n))

    def _step(self, t, q, qd):
        return np.asarray(self.f(t), dtype=float)


class TwoRate(Controller):
    """Records the tick times of a fast and a slow loop; zero torque."""

    name = "two-rate"

    def __init__(self, n, fast, slow):
        super().__init__(n, (fast, slow))
        self.ratio = tick_ratios(self.periods)[1]
        self._reset()

    def _reset(self):
        self.fast_times, self.slow_times = [], []

    def _step(self, t, q, qd):
        self.fast_times.append(t)
        if is_due(self.tick, self.ratio):
            self.slow_times.append(t)
        self.log.record("tick", [self.tick])
        return np.zeros(self.n)
