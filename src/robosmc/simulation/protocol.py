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
from dataclasses import dataclass, replace
from typing import Callable, Optional, Protocol, runtime_checkable

import numpy as np

from ..errors import InvalidParameter
from .integrators import rk4, solve_ivp_interval

INTEGRATORS = ("rk4", "solve_ivp")
#: :meth:`ODEPlant.integration_error`'s reference: this many times the RK4 substeps
FINE = 20
#: and ``solve_ivp`` at tolerances this many times tighter
FINE_TOLERANCE = 1e3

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

    @classmethod
    def from_options(cls, options: dict) -> "Integration":
        """From :func:`~robosmc.simulation.simulate`'s keywords, the others at their defaults.

        Parameters
        ----------
        options : dict
            ``integrator``, ``substeps``, ``ivp_method``, ``ivp_rtol``, ``ivp_atol`` (a result's ``meta`` has
            them: the last three only for ``solve_ivp``); other keys are ignored.

        Examples
        --------
        >>> Integration.from_options({"integrator": "rk4", "substeps": 2, "seed": 0})
        Integration(method='rk4', substeps=2, ivp_method='DOP853', rtol=1e-10, atol=1e-12)
        """
        d = cls()
        return cls(options.get("integrator", d.method), int(options.get("substeps", d.substeps)),
                   options.get("ivp_method", d.ivp_method), float(options.get("ivp_rtol", d.rtol)),
                   float(options.get("ivp_atol", d.atol)))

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

    def integration_error(self, q, qd, tau, period: float, integration: Integration = Integration()) -> np.ndarray:
        """``(n,)`` rad/s²: how far one tick of ``integration`` (the torque ``tau`` held, from the state
        ``(q, q̇)`` at rest in its other coordinates, :meth:`initial_state`) moves the recorded velocity from a
        finer integration of the same tick, ``|Δq̇| / T``: RK4 at :data:`FINE` times the substeps, or
        ``solve_ivp``'s method at tolerances :data:`FINE_TOLERANCE` times tighter. What
        :func:`~robosmc.simulation.undeclared` compares with a controller's margin η: a step beyond RK4's
        stability for a stiff term (the smoothed Coulomb law near rest, a stiff structural mode) shows here as a
        large error, not as a diverged run."""
        own = self.stepper(period, integration)
        fine = self.stepper(period, replace(integration, substeps=integration.substeps * FINE,
                                            rtol=integration.rtol / FINE_TOLERANCE,
                                            atol=integration.atol / FINE_TOLERANCE))
        x0 = self.initial_state(q, qd)
        d = getattr(self, "zero_disturbance", None)
        d = np.zeros(self.n) if d is None else d
        tau = np.asarray(tau, dtype=float)
        with np.errstate(all="ignore"):  # an unstable step overflows: an infinite error, reported as such
            try:
                v1, v2 = (self.record(period, step(0.0, x0, tau, d), tau, d)[1] for step in (own, fine))
            except (ArithmeticError, ValueError, np.linalg.LinAlgError):  # solve_ivp gave up on non-finite numbers
                return np.full(self.n, np.inf)
            err = np.abs(v1 - v2) / period
        return np.where(np.isfinite(err), err, np.inf)

    def stepper(self, period: float, integration: Integration) -> Stepper:
        """RK4 (``integration.substeps`` per tick) or ``solve_ivp`` over one tick of ``period``."""
        rhs, h = self.rhs, float(period)
        if integration.method == "rk4":
            n_sub = int(integration.substeps)
            return lambda t, x, tau, d: rk4(rhs, t, x, h, n_sub, (tau, d))
        kw = dict(method=integration.ivp_method, rtol=integration.rtol, atol=integration.atol)
        return lambda t, x, tau, d: solve_ivp_interval(rhs, t, x, h, args=(tau, d), **kw)
