"""The controller contract every law in robosmc follows.

A controller is sampled (STYLE.md, Drake's timing): the scheduler calls
``step(t, q, qd)`` once per tick of its fastest period ``periods[0]`` with
the measured state just before ``t``; the torque it returns is held until
the next tick. Slower loops (``periods[1:]``, whole multiples of
``periods[0]``) are run by the controller itself from its own integer tick
counter, never from float time. A controller records its internal signals
(s, Φ, k, bounds, ...) into a :class:`SignalLog` as it computes them;
nothing is recomputed after the run. ``reset()`` returns it to its initial
state and clears the log.

A controller that guarantees a tracking precision records it per tick as
the signal ``"precision_bound"`` (shape ``(n,)`` per tick, radians); the
simulator's metrics count the samples where ``|e_i|`` exceeded it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..errors import InvalidParameter, as_vector, check_positive
from ..models import RobotModel
from ..trajectories import Trajectory


class SignalLog:
    """Append-only record of named per-tick signals.

    Examples
    --------
    >>> log = SignalLog()
    >>> log.record("s", [0.1, 0.2])
    >>> log.arrays()["s"].shape
    (1, 2)
    """

    def __init__(self) -> None:
        self._rows: dict[str, list] = {}

    def record(self, name: str, value) -> None:
        """Append one sample of ``name`` (copied)."""
        rows = self._rows.get(name)
        if rows is None:
            rows = self._rows[name] = []
        rows.append(np.array(value, dtype=float))

    def record_owned(self, name: str, value) -> None:
        """Append one sample without copying: the caller promises never to change ``value`` afterwards."""
        rows = self._rows.get(name)
        if rows is None:
            rows = self._rows[name] = []
        rows.append(value)

    def clear(self) -> None:
        self._rows = {}

    def arrays(self) -> dict[str, np.ndarray]:
        """Every signal stacked time-first, shape ``(N, ...)``."""
        return {k: np.array(np.stack(v), dtype=float) for k, v in self._rows.items()}


class Controller(ABC):
    """Base class: ``n``, ``periods``, ``reset()``, ``step(t, q, qd) -> tau``.

    Parameters
    ----------
    n : int
        Number of joints it commands.
    periods : tuple of float
        Its sampling periods (s); ``periods[0]`` is the rate ``step`` is
        called at and must be the fastest.
    """

    name: str = "controller"

    def __init__(self, n: int, periods: tuple[float, ...]) -> None:
        if not periods:
            raise InvalidParameter("periods must name at least one sampling period")
        self.n = int(n)
        self.periods = tuple(check_positive(f"periods[{i}]", p) for i, p in enumerate(periods))
        if min(self.periods) != self.periods[0]:
            raise InvalidParameter(f"periods[0] must be the fastest period, got {self.periods}")
        self.log = SignalLog()
        self.tick = 0

    def reset(self) -> None:
        """Back to the initial state: tick counter, internal states, log."""
        self.tick = 0
        self.log.clear()
        self._reset()

    def _reset(self) -> None:
        """Subclasses clear their own states here."""

    def step(self, t: float, q, qd) -> np.ndarray:
        """Torque (N·m) for tick ``t`` from the measured ``q``, ``qd``; held until the next tick.

        Raises
        ------
        InvalidParameter
            If ``q`` or ``qd`` is not a finite vector of length ``n``.
        """
        return self.advance(float(t), as_vector("q", q, self.n), as_vector("qd", qd, self.n))

    def advance(self, t: float, *measured: np.ndarray) -> np.ndarray:
        """``step`` without the argument checks: what the scheduler calls each tick (its fast path).

        ``measured`` is what the plant's ``measure`` returns: ``(q, qd)`` for
        a manipulator, ``(X,)`` for an n-th order system, finite arrays of
        the right length (unchecked here). The tick counter moves on.

        Parameters
        ----------
        t : float
            The tick's time (s).
        *measured : arrays
            The measured state.
        """
        tau = self._step(t, *measured)
        self.tick += 1
        return tau

    @abstractmethod
    def _step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The law itself; ``self.tick`` is the index of this tick."""

    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals recorded so far, time-first."""
        return self.log.arrays()

    def describe(self) -> dict:
        """Plain-JSON parameters (for ``summary.json``)."""
        return {"name": self.name, "periods": list(self.periods)}


class TrackingController(Controller):
    """A controller that tracks ``trajectory`` with the nominal ``model`` (R̂, ĥ).

    Holds its own copy of the model (its own Pinocchio workspace), so the
    same model object may serve a plant or another controller.

    Parameters
    ----------
    model : RobotModel
        The nominal model (R̂, ĥ).
    trajectory : Trajectory
        The desired motion.
    periods : tuple of float
        Sampling periods (s), the fastest first.
    """

    def __init__(self, model: RobotModel, trajectory: Trajectory, periods: tuple[float, ...]) -> None:
        if trajectory.n != model.n:
            raise InvalidParameter(f"trajectory has {trajectory.n} joints, model {model.name!r} has {model.n}")
        super().__init__(model.n, periods)
        self.model = model.copy()
        self.trajectory = trajectory
