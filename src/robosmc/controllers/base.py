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

**The contract** (:class:`ControllerProtocol`) is what the simulator and a
runtime loop call, and all they call: ``n``, ``periods``, ``name``,
``reset()``, ``step(t, q, qd)``, ``signals()``, ``describe()``; optionally
``update(rate, t, q, qd)``, called at every tick of ``periods[rate]``
(``rate >= 1``) just before that tick's ``step`` (Drake's declared periodic
updates: a multi-rate controller declares its rates and is called at them,
it counts no ticks itself), and ``recorded``, the names of the signals it
promises to record (the simulator checks them), and ``forget()``, which drops
the signals recorded so far and keeps every state the law needs (a runtime
loop that has written them to disk calls it, so a long run's memory stays
flat), ``reserve(ticks)``, which makes room for that many ticks of signals
at once (so no array grows inside a step), and ``interrupted(tick, kind)``, which a runtime loop calls when the
plant did not see the controller's own tick: ``"interval"`` before the step
of ``tick`` when the interval ending there was not one period of its
commands (a dropped, stale or late measurement), ``"torque"`` after it when
the torque written was not its command (a fallback, a clip); a controller
that learns from the plant (the estimating one) must not learn from those;
and ``idle(start, stop) -> bool``, which a runtime loop calls after each
tick: from ``start`` to ``stop`` (``time.perf_counter`` seconds) the loop may
step again, so work the controller does beside the loop in its process keeps
out of that window (:mod:`robosmc.controllers.idle`); it returns whether such
work is running; and ``rehearse(t, q, qd)``, which a runtime loop may call
shortly before a tick is due: the controller computes what its next step
would at ``t`` from that state and drops it, changing nothing (no tick
counted, nothing recorded, no state moved), so that the step itself then
runs with its code and data in the caches (:mod:`robosmc.runtime`); and
``after_write()``, which a runtime loop and the simulator call after each
tick's torque is written: the controller does then the part of its tick
that need not delay the torque (the estimating controller's update from the
interval that ended at that tick, ``EstimatingSuction(learn="after_write")``);
its next step first does any of it left undone, so a loop that never calls
it computes the same torques, with that work inside the steps.
:class:`Controller`
implements it for the built-ins and for a subclass; :func:`as_controller`
runs any object that has the contract's members through the same path.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import InvalidParameter, as_vector, check_positive
from ..models import RobotModel
from ..timing import tick_ratios
from ..trajectories import Trajectory


@runtime_checkable
class ControllerProtocol(Protocol):
    """What the simulator and a runtime loop call (module docstring); ``update`` and ``recorded`` are optional.

    Attributes
    ----------
    n : int
        The joints it commands.
    periods : tuple of float
        Its sampling periods (s): ``periods[0]`` the fastest, the rate of ``step``; the others whole multiples
        of it, the rates of ``update``.
    name : str
        A label.
    """

    n: int
    periods: tuple
    name: str

    def reset(self) -> None:
        """Back to the initial state (called before every run)."""

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The torque (N·m) for the tick at ``t`` from the measured state; held until the next tick."""

    def signals(self) -> dict:
        """Its recorded signals, time-first arrays by name."""

    def describe(self) -> dict:
        """Plain-JSON parameters."""


class SignalLog:
    """Append-only record of named per-tick signals, each in one growing array (a row per sample).

    Clearing keeps the arrays' room: a log that is cleared every ``k`` ticks (a runtime loop's flush) allocates
    nothing after its first ``k`` ticks, or none at all once :meth:`reserve` has made the room, and frees nothing
    inside a tick (freeing ten thousand small arrays at once took 15 ms).

    Examples
    --------
    >>> log = SignalLog()
    >>> log.record("s", [0.1, 0.2])
    >>> log.arrays()["s"].shape
    (1, 2)
    """

    def __init__(self) -> None:
        self._rows: dict[str, np.ndarray] = {}  # each signal's room, shape (capacity, ...)
        self._count: dict[str, int] = {}  # its samples recorded since the last clear
        self._reserved = 16

    def record(self, name: str, value) -> None:
        """Append one sample of ``name`` (copied into the signal's room; every sample of a name has one shape)."""
        value = np.asarray(value, dtype=float)
        rows, k = self._rows.get(name), self._count.get(name, 0)
        if rows is None or k == rows.shape[0]:
            rows = self._grow(name, value.shape, k)
        elif rows.shape[1:] != value.shape:
            raise InvalidParameter(f"signal {name!r}: a sample of shape {value.shape}, the others "
                                   f"{rows.shape[1:]}")
        rows[k] = value
        self._count[name] = k + 1

    #: the same as :meth:`record` (a sample is always copied into the signal's room)
    record_owned = record

    def record_scalar(self, name: str, value: float) -> None:
        """Append one sample of shape ``(1,)``: :meth:`record` of ``[value]`` without forming an array (a flag
        a step records every tick)."""
        rows, k = self._rows.get(name), self._count.get(name, 0)
        if rows is None or k == rows.shape[0] or rows.shape[1:] != (1,):
            self.record(name, [value])
            return
        rows[k, 0] = value
        self._count[name] = k + 1

    def amend(self, name: str, value) -> None:
        """Overwrite the last sample of ``name`` (a controller that learns after its torque is written corrects
        the row its step recorded: :meth:`Controller.after_write`).

        Raises
        ------
        InvalidParameter
            If ``name`` has no sample since the last clear, or ``value`` is not of its samples' shape.
        """
        k = self._count.get(name, 0)
        if not k:
            raise InvalidParameter(f"signal {name!r}: no sample to amend since the last clear")
        rows = self._rows[name]
        value = np.asarray(value, dtype=float)
        if rows.shape[1:] != value.shape:
            raise InvalidParameter(f"signal {name!r}: a sample of shape {value.shape}, the others "
                                   f"{rows.shape[1:]}")
        rows[k - 1] = value

    def _grow(self, name: str, shape: tuple, k: int) -> np.ndarray:
        """The room of ``name`` made (at least the reserved rows) or doubled, its ``k`` rows kept."""
        old = self._rows.get(name)
        rows = np.zeros((max(self._reserved, 2 * k), *shape))
        if old is not None:
            rows[:k] = old[:k]
        self._rows[name] = rows
        return rows

    def reserve(self, ticks: int) -> None:
        """Room for ``ticks`` samples of every signal, made now for those recorded so far (committed: their pages
        mapped) and at the first sample of the others."""
        self._reserved = max(int(ticks), 1)
        for name, rows in self._rows.items():
            if rows.shape[0] < self._reserved:
                k = self._count.get(name, 0)
                grown = np.full((self._reserved, *rows.shape[1:]), 0.0)
                grown[:k] = rows[:k]
                self._rows[name] = grown

    def clear(self) -> None:
        """Drop every sample; the room stays."""
        self._count = dict.fromkeys(self._count, 0)

    def last(self, name: str):
        """The last sample of ``name`` (a view of its row, not a copy), or ``None`` when none was recorded since
        the last clear: what a live monitor reads each tick without stacking the whole log."""
        k = self._count.get(name, 0)
        return self._rows[name][k - 1] if k else None

    def arrays(self) -> dict[str, np.ndarray]:
        """Every signal recorded since the last clear, time-first, shape ``(N, ...)`` (copies)."""
        return {name: self._rows[name][:k].copy() for name, k in self._count.items() if k}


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
        # the declared slower loops (rate index, ticks per update): only when the subclass implements update
        overridden = type(self).update is not Controller.update
        self._updates = tuple((r, k) for r, k in enumerate(tick_ratios(self.periods)) if r) if overridden else ()

    #: the signals it promises to record (checked by the simulator); empty: none promised
    recorded: tuple[str, ...] = ()

    def update(self, rate: int, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        """A slower loop: called at every tick of ``periods[rate]`` (``rate >= 1``), just before that tick's
        step, with the same measured state; ``self.tick`` is the fast tick's index. Default: none.

        Parameters
        ----------
        rate : int
            The index of the period in :attr:`periods`.
        t : float
            The tick's time (s).
        q, qd : (n,) arrays
            The measured state.
        """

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
        for rate, every in self._updates:  # the declared slower loops first, from the integer tick counter
            if self.tick % every == 0:
                self.update(rate, t, *measured)
        tau = self._step(t, *measured)
        self.tick += 1
        return tau

    @abstractmethod
    def _step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The law itself; ``self.tick`` is the index of this tick."""

    def rehearse(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        """Compute the next step at ``(t, q, q̇)`` and drop it, changing nothing (the contract's optional
        ``rehearse``, module docstring): a runtime loop calls it shortly before a tick is due, so that the step
        then runs with warm caches. Default: nothing (a law that does not implement it is stepped cold).

        Parameters
        ----------
        t : float
            The next tick's time (s).
        q, qd : (n,) arrays
            A measured state (the last one, say).
        """

    def after_write(self) -> None:
        """The part of the last tick that need not delay its torque, done after the torque is written (the
        contract's optional ``after_write``, module docstring): a runtime loop and the simulator call it after
        each step. Default: nothing (a law whose whole tick is its step)."""

    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals recorded so far, time-first."""
        return self.log.arrays()

    def interrupted(self, tick: int, kind: str) -> None:
        """A runtime loop's word that the plant did not see this controller's own tick (module docstring);
        default: nothing to do (a law that does not learn from the plant).

        Parameters
        ----------
        tick : int
            The tick concerned.
        kind : {"interval", "torque"}
        """

    def idle(self, start: float, stop: float) -> bool:
        """A runtime loop's word, after each tick, that from ``start`` to ``stop`` (``time.perf_counter``
        seconds) it may step again (module docstring); returns whether work of this controller runs beside the
        loop now (the loop then gives it the interpreter until ``start``). Default: nothing runs beside it.

        Parameters
        ----------
        start, stop : float
        """
        return False

    def reserve(self, ticks: int) -> None:
        """Make room for ``ticks`` ticks of signals now, so recording never grows an array inside a step (a
        runtime loop that flushes every ``ticks`` ticks calls it); default: nothing to reserve.

        Parameters
        ----------
        ticks : int
            Ticks of signals to hold without growing.
        """
        self.log.reserve(ticks)

    def forget(self) -> None:
        """Drop the signals recorded so far (:meth:`signals` starts again from the next tick); every state the
        law needs stays. What a runtime loop calls once it has written them, so memory stays flat."""
        self.log.clear()

    def latest(self, name: str):
        """The last tick's value of signal ``name`` (``None`` if it records none): what a live monitor reads each
        tick, without stacking the whole record.

        Parameters
        ----------
        name : str
            A signal :meth:`signals` would return.
        """
        return self.log.last(name)

    def describe(self) -> dict:
        """Plain-JSON parameters (for ``summary.json``)."""
        return {"name": self.name, "periods": list(self.periods)}


class Scheduled(Controller):
    """An object with the contract (:class:`ControllerProtocol`) that is not a :class:`Controller`, run through the
    same path: its ``update(rate, t, q, qd)`` (if it has one) at its declared rates, then its ``step``.

    Parameters
    ----------
    inner : object
        ``n``, ``periods``, ``reset()``, ``step(t, q, qd)``; optionally ``name``, ``signals()``, ``describe()``,
        ``update(rate, t, q, qd)``, ``recorded``.
    """

    def __init__(self, inner) -> None:
        missing = [m for m in ("n", "periods", "reset", "step") if not hasattr(inner, m)]
        if missing:
            raise InvalidParameter(f"a controller needs n, periods, reset() and step(t, q, qd) "
                                   f"(robosmc.controllers.ControllerProtocol); {type(inner).__name__} has no "
                                   f"{', '.join(missing)}")
        self.inner = inner
        self.name = str(getattr(inner, "name", type(inner).__name__))
        self.recorded = tuple(getattr(inner, "recorded", ()))
        super().__init__(int(inner.n), tuple(float(p) for p in inner.periods))
        if not callable(getattr(inner, "update", None)):
            self._updates = ()

    def update(self, rate, t, q, qd):
        self.inner.update(rate, t, q, qd)

    def _reset(self) -> None:
        self.inner.reset()

    def _step(self, t, q, qd):
        return self.inner.step(t, q, qd)

    def signals(self) -> dict[str, np.ndarray]:
        own = getattr(self.inner, "signals", None)
        return {k: np.asarray(v, dtype=float) for k, v in own().items()} if callable(own) else {}

    def latest(self, name: str):
        own = getattr(self.inner, "latest", None)
        return own(name) if callable(own) else None

    def forget(self) -> None:
        own = getattr(self.inner, "forget", None)
        if callable(own):
            own()

    def reserve(self, ticks: int) -> None:
        own = getattr(self.inner, "reserve", None)
        if callable(own):
            own(ticks)

    def interrupted(self, tick: int, kind: str) -> None:
        own = getattr(self.inner, "interrupted", None)
        if callable(own):
            own(tick, kind)

    def idle(self, start: float, stop: float) -> bool:
        own = getattr(self.inner, "idle", None)
        return bool(own(start, stop)) if callable(own) else False

    def rehearse(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        own = getattr(self.inner, "rehearse", None)
        if callable(own):
            own(t, q, qd)

    def after_write(self) -> None:
        own = getattr(self.inner, "after_write", None)
        if callable(own):
            own()

    def describe(self) -> dict:
        own = getattr(self.inner, "describe", None)
        return own() if callable(own) else {"name": self.name, "periods": list(self.periods)}


def as_controller(controller) -> Controller:
    """``controller`` itself when it is a :class:`Controller`, else wrapped in :class:`Scheduled` (refused, naming
    what is missing, when it lacks a member of the contract).

    Parameters
    ----------
    controller : object
        A :class:`Controller`, or any object with :class:`ControllerProtocol`'s members.
    """
    return controller if isinstance(controller, Controller) else Scheduled(controller)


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
