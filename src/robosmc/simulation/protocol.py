"""The plant contract the scheduler runs: one method set, one argument order (time first).

Every plant (:class:`~robosmc.simulation.Plant`,
:class:`~robosmc.simulation.NthOrderPlant`,
:class:`~robosmc.simulation.MujocoPlant`) implements :class:`SimulatedPlant`;
:func:`~robosmc.simulation.simulate` is typed against it and calls nothing
else. Plants whose dynamics are an ODE ``ẋ = rhs(t, x, τ, d)`` inherit
:class:`ODEPlant`, which integrates it between ticks (RK4 or SciPy's
``solve_ivp``); a plant that integrates itself (MuJoCo) provides its own
:meth:`SimulatedPlant.stepper`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable, Optional, Protocol, runtime_checkable

import numpy as np

from ..errors import InvalidParameter
from .integrators import rk4, solve_ivp_interval

INTEGRATORS = ("rk4", "solve_ivp")

#: ``(t, x, tau, d) -> x`` one tick later, with ``tau`` and ``d`` held.
Stepper = Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Integration:
    """How an ODE plant is integrated over one tick.

    Parameters
    ----------
    method : {"rk4", "solve_ivp"}
        Fixed-step RK4 or SciPy's adaptive ``solve_ivp`` (reference runs).
    substeps : int
        RK4 steps per tick, ``>= 1``.
    ivp_method : str
        ``solve_ivp``'s method.
    rtol, atol : float
        ``solve_ivp``'s tolerances.
    """

    method: str = "rk4"
    substeps: int = 1
    ivp_method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-12

    def __post_init__(self) -> None:
        if self.method not in INTEGRATORS:
            raise InvalidParameter(f"integrator must be one of {INTEGRATORS}, got {self.method!r}")
        if not (isinstance(self.substeps, (int, np.integer)) and self.substeps >= 1):
            raise InvalidParameter(f"substeps must be a whole number >= 1, got {self.substeps!r}")


@runtime_checkable
class SimulatedPlant(Protocol):
    """What the scheduler needs of a plant (every method time-first where time enters)."""

    delay_samples: int
    initial_torque: np.ndarray
    disturbance: Optional[Callable]
    # : True when :meth:`record` is always ``(x[:n_recorded], x[n_recorded:2 n_recorded])``: the simulator
    # then copies
    #: that slice of ``x`` itself (one row per tick)
    records_state: bool

    @property
    def n(self) -> int:
        """Number of inputs (torques)."""

    @property
    def n_recorded(self) -> int:
        """Width of the recorded ``q``."""

    def initial_state(self, q0, qd0=None) -> np.ndarray:
        """The full state at ``t = 0``."""

    def measure(self, x: np.ndarray, rng: np.random.Generator) -> tuple:
        """What the controller's ``step(t, *measured)`` receives."""

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators can apply."""

    def sample_disturbance(self, t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The disturbance held over the tick at ``t``."""

    @property
    def zero_disturbance(self) -> np.ndarray:
        """The disturbance the simulator passes when the plant has none: read-only zeros, which the plant may
        recognise (by identity) to skip adding them."""

    def record(self, t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q, q̇)`` stored in the result for state ``x`` (see :attr:`records_state`)."""

    def failure(self, x: np.ndarray) -> str | None:
        """``None`` while ``x`` is admissible, else why not."""

    def stepper(self, period: float, integration: Integration) -> Stepper:
        """The one-tick map ``(t, x, tau, d) -> x``; raises now if ``period`` does not fit the plant."""

    def describe(self) -> dict:
        """Plain-JSON description."""


class ODEPlant(ABC):
    """A plant ``ẋ = rhs(t, x, τ, d)`` integrated between ticks (subclasses define ``rhs``)."""

    @abstractmethod
    def rhs(self, t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``ẋ`` for the held input ``tau`` and disturbance ``d``."""

    def stepper(self, period: float, integration: Integration) -> Stepper:
        """RK4 (``integration.substeps`` per tick) or ``solve_ivp`` over one tick of ``period``."""
        rhs, h = self.rhs, float(period)
        if integration.method == "rk4":
            n_sub = int(integration.substeps)
            return lambda t, x, tau, d: rk4(rhs, t, x, h, n_sub, (tau, d))
        kw = dict(method=integration.ivp_method, rtol=integration.rtol, atol=integration.atol)
        return lambda t, x, tau, d: solve_ivp_interval(rhs, t, x, h, args=(tau, d), **kw)
