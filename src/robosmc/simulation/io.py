"""A simulated plant behind the runtime loop's I/O: what a robot driver gives and takes, one tick at a time.

:class:`SimulatedIO` runs a plant of :mod:`robosmc.simulation.protocol` the way
:func:`~robosmc.simulation.simulate` does, one tick per ``write``: ``read()``
gives the measured state just before tick ``k`` (its time ``k T``), ``write(τ)``
applies ``τ`` after the plant's delay and saturation, samples the disturbance and
integrates over ``[t_k, t_{k+1})``. With the same seed the runtime loop on it
gives :func:`simulate`'s torques and states bit for bit.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..errors import InvalidParameter, SimulationDiverged, as_vector
from .protocol import Integration, SimulatedPlant

__all__ = ["SimulatedIO"]


class SimulatedIO:
    """One tick of ``plant`` per :meth:`write` (module docstring).

    Parameters
    ----------
    plant : SimulatedPlant
    period : float
        The control period ``T`` (s).
    q0, qd0 : (n,) arrays
        The initial link state.
    seed : int
        The run's generator (noise, disturbance), as :func:`simulate`'s.
    integration : Integration or None
        Default: RK4, one step per tick.
    """

    def __init__(self, plant: SimulatedPlant, period: float, q0, qd0=None, *, seed: int = 0,
                 integration: Integration | None = None) -> None:
        self.plant, self.period = plant, float(period)
        self.integration = integration or Integration("rk4", 1)
        self._advance = plant.stepper(self.period, self.integration)
        self.x = plant.initial_state(as_vector("q0", q0, plant.n_recorded),
                                     None if qd0 is None else as_vector("qd0", qd0, plant.n_recorded))
        self.rng = np.random.default_rng(seed)
        self._pending = deque([plant.initial_torque.copy() for _ in range(int(plant.delay_samples))])
        self.k = 0
        self.applied = None  # the torque the actuators held over the last tick

    @property
    def delay(self) -> float:
        """The plant's own transport delay (s): what the runtime loop does not add again."""
        return int(self.plant.delay_samples) * self.period

    @property
    def t(self) -> float:
        """The current tick's time ``k T`` (from the integer tick)."""
        return self.k * self.period

    def read(self) -> tuple[float, np.ndarray, np.ndarray]:
        """``(t_k, q, q̇)`` as measured just before tick ``k``."""
        q, qd = self.plant.measure(self.x, self.rng)
        return self.t, q, qd

    def write(self, tau) -> None:
        """Hold ``tau`` (after the plant's delay and saturation) over ``[t_k, t_{k+1})``; raises
        :class:`~robosmc.errors.SimulationDiverged` with the time and state when the plant fails."""
        plant, t = self.plant, self.t
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (plant.n,):
            raise InvalidParameter(f"the torque written must have {plant.n} entries, got shape {tau.shape}")
        if self._pending:
            self._pending.append(np.array(tau, dtype=float))
            tau = self._pending.popleft()
        self.applied = plant.saturate(tau)
        d = (plant.zero_disturbance if plant.disturbance is None else
             as_vector("disturbance", plant.sample_disturbance(t, self.x, self.rng), plant.n))
        self.x = self._advance(t, self.x, self.applied, d)
        self.k += 1
        why = plant.failure(self.x)
        if why is not None:
            raise SimulationDiverged(f"simulation diverged at t = {self.t:.6g} s: {why}", t=self.t, state=self.x)
