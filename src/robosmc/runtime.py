"""The designed controller in a real control loop: any plant that gives a state and takes a torque.

:class:`ControlLoop` calls a controller (the contract of
:class:`~robosmc.controllers.ControllerProtocol`) once per tick of its period
``T`` on a plant behind a :class:`PlantIO` (``read() -> (t, q, q̇)``,
``write(τ)``): a robot driver's callback, another simulator, or
:class:`~robosmc.simulation.io.SimulatedIO`. Per tick, in this order:

1. the tick's time is ``t_k = k T`` from its own integer counter (never a sum of
   periods, so a suction controller's tabulated gains are always on the grid);
2. the measurement is read and checked: there at all (a ``read`` that raises,
   or returns ``None`` or anything but three values, is a dropped measurement),
   real numbers (no text, no complex), finite, of the right size, not old
   (a stamp a period or more behind the loop's clock, relative to the first:
   the tick is void, its state not the tick's) nor stale (a measurement time
   that has not advanced for ``stale_after`` reads, or ``stale_after`` ticks
   behind the loop's clock: a loop that ticks faster than its plant), not
   ahead of the loop's own clock by more than half a period (``behind``: the
   loop missed ticks of the plant, whose time stamps are read relative to the
   first one; it catches up, each missed tick stepped, recorded and void, so
   its clock is the plant's again), inside the position and velocity guards.
   A time stamp the loop cannot place is a ``clock`` fault, never caught up:
   not a finite number, earlier than the last good one (a driver's clock that
   restarted), or more than ``catch_up`` ticks ahead (a glitch, or a stall too
   long to step through: a stamp 10^7 s ahead would be 10^10 steps). A stamp
   more than ``confirm_leap`` ticks ahead is caught up only once the next
   stamp confirms it (at or after it); until then its tick is a ``clock``
   fault, and a next stamp before it shows a glitch (``clock_glitches``): the
   loop runs on at its own clock, one tick faulted;
3. the controller steps (on a bad measurement: with the last good one, so its
   own clock and tables stay aligned) and its step is timed: over ``budget``
   seconds is a watchdog trip (with ``preempt``, acted on at the budget while
   the step still runs: :mod:`robosmc.watchdog`). A controller that learns from the plant is
   told (``interrupted(tick, kind)``, the contract's optional member) of every
   interval that was not one period of its own commands and of every torque
   written that was not its command, so it never learns from them;
4. the torque written is the controller's, or the **fallback** (``"hold"``: the
   last torque written; ``"zero"``; or a callable ``(t, q, q̇) -> τ``) on any of
   the above or a non-finite torque; then clipped to the torque limits and the
   torque-rate limit. A NaN torque is never written. A write that raises
   flags the tick ``unwritten`` (void), which is recorded before :meth:`ControlLoop.tick`
   raises the error, so the loop's clock and the controller's stay together. Then the controller's
   ``after_write()`` (the contract's optional member: the part of its tick
   that need not delay the torque) is called and timed
   (``after_write_seconds_last``);
5. the **live monitor** follows the certificate as
   :func:`~robosmc.simulation.certified_ticks` does, tick by tick (it begins at
   the first tick and at the controller's ``certificate_restart``; a failed
   premise breaks it: the controller's ``certificate_void``, a layer exit, a
   loop fault, clip or catch-up; it is proven again after ``w + 1`` clean
   ticks if no layer exit happened since it began): an uncovered tick is
   flagged ``uncertified``, and ``on_violation(loop, violation)`` (a
   :class:`Violation`) is called at a covered tick whose ``|q - q_d|`` exceeds
   the bound (kind ``"bound"``), where the certificate breaks (kind
   ``"certificate_void"``, with the premise that failed) and at the first tick
   an estimating controller finds its declaration contradicted by the data
   (kind ``"declaration_contradicted"``). It returns ``"continue"``,
   ``"fallback"`` (the fallback from the next tick on) or ``"stop"``;
6. the tick is recorded in a ring buffer of ``capacity`` ticks; with a
   ``folder`` each full buffer is written as a numbered NPZ chunk first, with
   the controller's signals over the same ticks, which it then forgets
   (``forget()``), so memory stays flat however long the loop runs and
   nothing is lost (:func:`read_record` reads the run back);
7. the controller is told when the loop may step again (``idle(start, stop)``,
   the contract's optional member: from ``IDLE_MARGIN`` periods before the
   next tick is due), so work it runs beside the loop in this process (the
   estimating controller's build of a finished design) keeps out of the
   loop's ticks (:mod:`robosmc.controllers.idle`).

A controller that declares a delay (``sampling_delay``) gets exactly it: each
torque waits in the loop for what the plant does not add itself (``io_delay``)
and is written at the start of its tick. A controller whose table of gains
ends (``table_ticks``: a suction controller's ``horizon``) computes later
ticks' gains on line, several times slower: the loop warns before a run that
will pass it, naming the horizon that covers the run (a loop driven tick by
tick, after the first such tick), and counts those ticks
(``beyond_table_ticks``). docs/runtime.md is the whole account, with the
MuJoCo integrations and the adapter pattern for a robot driver.

Every tick that was not the controller's own torque is flagged (:data:`FLAGS`)
and counted. A tick at which a premise of the certificate failed in the loop
(:data:`VOIDING`: a fault and its fallback, or a loop that fell behind the
plant, whose torque was then held longer than ``T``) is void: the monitor
skips it and the record marks it in ``certificate_void``, so
:func:`~robosmc.simulation.certified_ticks` certifies it only where its rule
proves the certificate again (never silently: no metric reads a void tick as
certified). On a simulated plant with no limits and no faults the loop writes
:func:`~robosmc.simulation.simulate`'s torques bit for bit (tests/test_runtime.py).
"""

from __future__ import annotations

import gc
import json
import sys
import threading
import time
import warnings
from contextlib import contextmanager
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from .controllers import as_controller
from .errors import InvalidParameter, as_vector, check_positive, check_whole
from .watchdog import watchdog
from .simulation.certified import LAYER_TOLERANCE

__all__ = ["FAULTS", "FLAGS", "VOIDING", "CallbackIO", "ControlLoop", "PlantIO", "Recorder", "RehearsalLead",
           "SafetyLimits", "Violation", "read_record"]

#: what a tick's flags mean (a bit each)
FLAGS = {"watchdog": 1, "non_finite": 2, "stale": 4, "position": 8, "velocity": 16, "torque_clipped": 32,
         "rate_limited": 64, "violation": 128, "fallback": 256, "dropped": 512, "behind": 1024,
         "uncertified": 2048, "clock": 4096, "unwritten": 8192, "contradicted": 16384, "old": 32768}
#: the flags that put the fallback in the controller's place (the measurement or the step failed)
FAULTS = sum(FLAGS[k] for k in ("watchdog", "non_finite", "stale", "position", "velocity", "dropped", "clock"))
#: the flags that void a tick's certificate (a premise of it failed there): merged into ``certificate_void``
VOIDING = FAULTS | FLAGS["fallback"] | FLAGS["behind"] | FLAGS["unwritten"] | FLAGS["old"]
_NOT_FRESH = FLAGS["behind"] | FLAGS["old"]  # a measurement that does not end one period of the last command


class PlantIO(Protocol):
    """What the loop needs of a plant: a measurement and a torque, one tick at a time."""

    def read(self) -> tuple[float, np.ndarray, np.ndarray]:
        """``(t, q, q̇)``: the measurement and its own time stamp (s, rad, rad/s)."""

    def write(self, tau: np.ndarray) -> None:
        """Send the torque (N·m) held until the next write."""


@dataclass(frozen=True)
class Violation:
    """What the live monitor found (module docstring, step 5).

    Attributes
    ----------
    t : float
        The tick's time (s).
    kind : str
        ``"bound"`` (a certified tick over its bound), ``"certificate_void"`` (a premise failed: the certificate
        is void from this tick until proven again) or ``"declaration_contradicted"``.
    error : (n,) array or None
        ``q - q_d`` at the tick (rad).
    bound : (n,) array or None
        The certificate the controller stated for it (rad).
    reason : str
        For ``"certificate_void"``: which premise failed.
    """

    t: float
    kind: str
    error: np.ndarray | None = None
    bound: np.ndarray | None = None
    reason: str = ""


@dataclass(frozen=True)
class SafetyLimits:
    """The safety layer's limits, each per joint or one for all (``None``: none).

    Attributes
    ----------
    torque : float or (n,) array
        ``|τ_i| <=`` this (N·m): the torque written is clipped. Default: the controller's own
        ``torque_limits`` when it has them (a suction controller knows its file's).
    torque_rate : float or (n,) array
        ``|τ_i(k) - τ_i(k-1)| / T <=`` this (N·m/s).
    position : (lower, upper) or None
        A measured ``q`` outside it is a guard trip (rad).
    velocity : float or (n,) array
        ``|q̇_i| <=`` this, else a guard trip (rad/s).
    stale_after : int
        This many consecutive reads with the same time stamp make the measurement stale (1 or more).
    catch_up : int
        The most plant ticks the loop steps through to catch up (``behind``, one tick's work each: 1,000 ticks
        of a 50-µs step hold the loop 50 ms). A time stamp further ahead of the loop's clock is a ``clock``
        fault, as are one that is not a finite number and one earlier than the last good stamp: the
        measurement is not used and the loop's clock does not move.
    confirm_leap : int
        A stamp more than this many ticks ahead of the loop's clock (and at most ``catch_up``) is stepped
        through only once the next stamp confirms it, at or after it: a stall of the loop does, one glitched
        stamp does not. Until then the tick is a ``clock`` fault (the fallback, void); a next stamp before it
        makes the leap a glitch (counted in ``ControlLoop.clock_glitches``, the first explained in a warning),
        and the loop runs on at its own clock. A real stall is caught up one tick later. ``confirm_leap >=
        catch_up`` steps through every leap at once.
    """

    torque: object = None
    torque_rate: object = None
    position: tuple | None = None
    velocity: object = None
    stale_after: int = 3
    catch_up: int = 1000
    confirm_leap: int = 10


class Recorder:
    """A ring buffer of the last ``capacity`` ticks; with a ``folder``, each full buffer is first written as
    ``chunk-00000.npz``, ``chunk-00001.npz``, ... (nothing is lost, memory stays flat).

    Parameters
    ----------
    n : int
        Joints.
    capacity : int
        Ticks kept in memory.
    folder : str, Path or None
        Where full buffers go.
    """

    FIELDS = ("t", "stamp", "q", "qd", "tau_controller", "tau", "flags")

    def __init__(self, n: int, capacity: int = 100_000, folder=None) -> None:
        if not (isinstance(capacity, int) and capacity >= 1):
            raise InvalidParameter(f"capacity must be a whole number of ticks >= 1, got {capacity!r}")
        self.capacity, self.folder = capacity, None if folder is None else Path(folder)
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
        # filled, not empty (nor zeros: calloc maps pages lazily): the memory is committed now, not as the ring
        # first fills
        self._t, self._stamp = np.full(capacity, 0.0), np.full(capacity, 0.0)
        self._q, self._qd = np.full((capacity, n), 0.0), np.full((capacity, n), 0.0)
        self._tc, self._tau = np.full((capacity, n), 0.0), np.full((capacity, n), 0.0)
        self._flags = np.zeros(capacity, dtype=np.int64)
        self.size, self.chunks = 0, []

    def full(self) -> bool:
        """The buffer holds ``capacity`` ticks: the next :meth:`add` writes (or drops) them first."""
        return self.size == self.capacity

    def add(self, t, stamp, q, qd, tau_controller, tau, flags) -> None:
        """Keep one tick (a full buffer is flushed first: :meth:`flush`): the loop's time, the measurement's own
        time stamp (``nan`` when dropped), the state used, the controller's and the written torque, the flags."""
        if self.size == self.capacity:
            self.flush()
        i = self.size
        self._t[i], self._stamp[i], self._q[i], self._qd[i] = t, stamp, q, qd
        self._tc[i], self._tau[i], self._flags[i] = tau_controller, tau, flags
        self.size += 1

    def flush(self, signals: dict | None = None) -> None:
        """Write the ticks in memory as the next chunk (with ``signals``, the controller's over the same ticks,
        under ``signal/<name>``) when there is a folder, then empty the buffer."""
        if self.folder is not None and self.size:
            path = self.folder / f"chunk-{len(self.chunks):05d}.npz"
            extra = {f"signal/{k}": v for k, v in (signals or {}).items()}
            np.savez(path, **self.arrays(), **extra)
            self.chunks.append(path)
        self.size = 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The ticks in memory (copies), time-first."""
        k = self.size
        return {"t": self._t[:k].copy(), "stamp": self._stamp[:k].copy(), "q": self._q[:k].copy(),
                "qd": self._qd[:k].copy(), "tau_controller": self._tc[:k].copy(), "tau": self._tau[:k].copy(),
                "flags": self._flags[:k].copy()}


def _real_stamp(stamp) -> float:
    """A reading's time stamp as a float, ``nan`` where it is none (text, ``None``, a complex number, inf)."""
    try:
        s = float(stamp)
    except (TypeError, ValueError, OverflowError):
        return np.nan
    return s if s - s == 0.0 else np.nan


def _reals(x) -> np.ndarray | None:
    """A reading's ``q`` or ``q̇`` as a float array, ``None`` where it is not real numbers (text, complex,
    objects); its size and finiteness are :meth:`ControlLoop._check`'s."""
    try:
        a = np.asarray(x)
    except Exception:  # noqa: BLE001 - whatever a driver handed back: not a measurement
        return None
    if a.dtype.kind not in "fiu":
        return None
    return a if a.dtype == np.float64 else a.astype(float)


def _positive_per_joint(name: str, v, n: int) -> np.ndarray | None:
    """``v`` as ``n`` values ``> 0`` (one broadcast to all), ``None`` for none, or an error naming ``name``."""
    if v is None:
        return None
    a = as_vector(name, v, n)
    if np.any(a <= 0):
        raise InvalidParameter(f"{name} must be > 0 per joint, got {a.tolist()}")
    return a


def _declared(controller, name: str):
    """What ``controller`` declares as ``name`` (its limits, delay, table), else what the controller it wraps
    does (an object with the contract, wrapped: ``inner``), else ``None``."""
    own = getattr(controller, name, None)
    if own is None and hasattr(controller, "inner"):
        own = getattr(controller.inner, name, None)
    return own


class ControlLoop:
    """The loop (module docstring).

    Parameters
    ----------
    controller : Controller or an object with the contract
        Called at its ``periods[0]``; its slower loops as it declares them.
    io : PlantIO
    limits : SafetyLimits or None
    fallback : {"hold", "zero"} or callable
        The torque written on a trip (``callable(t, q, q̇) -> τ``, given the last good measurement).
    budget : float or None
        The watchdog: a step that takes longer (s, wall clock) is replaced by the fallback.
    preempt : bool
        The watchdog acts on time (:mod:`robosmc.watchdog`): at ``budget`` after a step began, if it has not
        returned, the fallback (clipped) is written and the late command never is; by default it is replaced
        once it returns. It needs a ``budget``, and acts only where the torque is written after the step (no
        held torques: with a declared delay the tick's torque is written before its step). The write then
        comes from a timer signal's handler (the main thread) or the watchdog's thread, never while another
        ``io`` call runs.
    on_violation : callable or None
        ``(loop, violation) -> "continue" | "fallback" | "stop"`` (:class:`Violation`; default "continue").
    capacity : int
        Ticks recorded in memory (:class:`Recorder`); ``folder``: where full records are written.
    trajectory : Trajectory or None
        For the monitor's ``q_d(t)`` (default: the controller's own ``trajectory``, if it has one).
    io_delay : float or None
        The transport delay (s) the plant adds on its own (driver, bus), default ``io.delay`` if it has one, else
        0. A controller that declares a delay (``sampling_delay``, the suction laws) gets exactly it: the loop
        holds each torque ``floor((declared - io_delay) / T)`` ticks before writing it (written at the start of
        that tick, before the step: the step's own time never adds to it); a plant slower than declared is
        refused (its certificate would not cover it).
    initial_torque : (n,) array or None
        What the loop writes while its first held torques are due (default zeros).
    """

    #: the interpreter's switch interval inside :meth:`realtime` (s)
    SWITCH_INTERVAL = 1e-4
    #: work beside the loop parks this many periods before the next tick is due (step 7): the time it may still
    #: hold the interpreter once it should park, until its next function call (the build of a design's
    #: controller, measured here: up to 0.4 ms between two calls, once 4 ms while opening a mapped file)
    IDLE_MARGIN = 0.25

    def __init__(self, controller, io: PlantIO, *, limits: SafetyLimits | None = None, fallback="hold",
                 budget: float | None = None, on_violation: Callable | None = None, capacity: int = 100_000,
                 folder=None, trajectory=None, io_delay: float | None = None, initial_torque=None,
                 preempt: bool = False) -> None:
        self.controller = as_controller(controller)
        self.io, self.n, self.T = io, self.controller.n, self.controller.periods[0]
        self.limits = limits or SafetyLimits()
        n = self.n
        own = _declared(self.controller, "torque_limits")
        torque = self.limits.torque if self.limits.torque is not None else own
        self._tau_max = _positive_per_joint("limits.torque", torque, n)
        self._rate_max = _positive_per_joint("limits.torque_rate", self.limits.torque_rate, n)
        self._v_max = _positive_per_joint("limits.velocity", self.limits.velocity, n)
        self._q_box = None if self.limits.position is None else tuple(
            as_vector(f"limits.position[{i}]", b, n) for i, b in enumerate(self.limits.position))
        check_whole("limits.stale_after", self.limits.stale_after, 1)
        check_whole("limits.catch_up", self.limits.catch_up, 0)
        check_whole("limits.confirm_leap", self.limits.confirm_leap, 0)
        if not (fallback in ("hold", "zero") or callable(fallback)):
            raise InvalidParameter(f"fallback must be 'hold', 'zero' or a callable (t, q, qd) -> tau, got "
                                   f"{fallback!r}")
        self.fallback = fallback
        self.budget = None if budget is None else check_positive("budget", budget)
        if preempt and self.budget is None:
            raise InvalidParameter("preempt: the watchdog acts at the step's budget; give budget (s, e.g. 0.0008 "
                                   "for a 1-kHz loop)")
        self.preempt = bool(preempt)
        self._watchdog = None  # made at the first step, for the thread that steps (robosmc.watchdog.watchdog)
        self._preempted = None  # (torque, flags) the watchdog wrote at this tick
        self.on_violation = on_violation
        self.trajectory = trajectory if trajectory is not None else getattr(controller, "trajectory", None)
        self.recorder = Recorder(n, capacity, folder)
        self.controller.reserve(capacity + 1)  # its record never grows inside a step: it forgets at each flush
        self.hold_ticks = self._hold_ticks(io_delay)
        self._initial = np.zeros(n) if initial_torque is None else as_vector("initial_torque", initial_torque, n)
        table = _declared(self.controller, "table_ticks")
        self._table_end = sys.maxsize if table is None else int(table)  # the first tick past the table, if any
        self.reset()

    def _hold_ticks(self, io_delay) -> int:
        """The ticks each torque waits so the plant sees the controller's declared delay (``io_delay``)."""
        own = _declared(self.controller, "sampling_delay")
        plant = getattr(self.io, "delay", 0.0) if io_delay is None else io_delay
        plant = check_positive("io_delay", plant, allow_zero=True)
        if own is None:  # a controller that declares no delay (PD, computed torque) is given none
            return 0
        if plant > own + 1e-9 * self.T:
            raise InvalidParameter(f"the plant's delay io_delay = {plant:g} s exceeds the {own:g} s the "
                                   f"controller declared (its certificate covers the hold and the declared delay "
                                   f"only): "
                                   f"design it with sampling_delay >= {plant:g} s (the controller's argument, a "
                                   f"suction controller's scenario key), or remove the plant's delay")
        return int(np.floor((own - plant) / self.T + 1e-9))

    def reset(self) -> None:
        """Tick 0, the controller reset, the counts cleared (the recorder keeps its chunks)."""
        self.controller.reset()
        self.k, self.stopped, self.in_fallback = 0, False, False
        self._contradiction_seen = False
        self._certificate = _LiveCertificate(int(getattr(self.controller, "delay_window", None)
                                                 or getattr(getattr(self.controller, "inner", None),
                                                            "delay_window", 1) or 1))
        self.certified = False  # the live certificate at the last tick (a controller that states a bound)
        self._last_tau = np.zeros(self.n)
        self._good = None  # the last good measurement (q, q̇)
        self._fresh = True  # the last tick's measurement was good and on time
        self._last_stamp, self._same, self._origin, self._missed = None, 0, None, 0
        self._clock_said = False  # the first clock fault is explained once (_clock_fault)
        self._leap = None  # a stamp more than confirm_leap ticks ahead, waiting for the next one (_check)
        self.ahead_ticks = 0  # how far the loop's clock was ahead of an advancing stamp at the last read (_check)
        self._slip_said = False  # a loop ticking faster than its plant is explained once (_old)
        self.clock_glitches, self._glitch_said = 0, False  # leaps the next stamp did not confirm (_resolve_leap)
        self._write_error = None  # io.write's error at this tick, raised by tick() once it is recorded
        self.counts = {name: 0 for name in FLAGS}
        self.rehearsals_failed = 0  # rehearsals that raised (rehearse)
        self.beyond_table_ticks, self._table_said = 0, False  # ticks past the controller's table (_past_table)
        self.step_seconds_max = self.step_seconds_last = 0.0  # the controller's step (s, wall clock)
        self.after_write_seconds_max = self.after_write_seconds_last = 0.0  # its after_write() (s, wall clock)
        self._due = None  # the next tick's time as run_realtime's schedule gives it (else T after this one began)
        self.beside = None  # the last tick's step 7: where work beside the loop parks from, if any runs
        self._held = deque(self._initial.copy() for _ in range(self.hold_ticks))

    # ----- one tick ------------------------------------------------------------
    def tick(self) -> np.ndarray:
        """One tick (module docstring, steps 1-7); the torque written. An error of ``io.write`` is raised once the
        tick is recorded (flag ``unwritten``), so the loop's clock and the controller's stay together."""
        written = self._until_written()
        self._finish(written)
        if self._write_error is not None:
            error, self._write_error = self._write_error, None
            raise error
        return written[6]

    def _write(self, tau: np.ndarray) -> bool:
        """``io.write(tau)``; ``False``, the error kept for :meth:`tick` to raise, when it raised."""
        try:
            self.io.write(tau)
        except Exception as exc:  # noqa: BLE001 - raised again by tick(), after the tick is recorded
            self._write_error = exc
            return False
        return True

    def _until_written(self) -> tuple:
        """Steps 1-4 of a tick, up to the torque written: ``(began, t, stamp, q, q̇, command, torque, flags)``
        for :meth:`_finish`."""
        if self.stopped:
            raise InvalidParameter("the loop was stopped by its monitor: reset() to run again")
        began = time.perf_counter()
        if self.recorder.full():
            self.flush()
        stamp, q, qd, flags = self._measure()
        ok = flags & FAULTS == 0  # behind: the measurement itself is good
        if flags & FLAGS["behind"] and ok:
            self._catch_up(q, qd)
        t = self.k * self.T
        if self.hold_ticks and not self._write(self._held.popleft()):  # the torque due now, before the step
            flags |= FLAGS["unwritten"]  # (its time never adds to the delay)
        fresh = ok and not flags & _NOT_FRESH and self._same == 0  # a repeated or old stamp: no new interval
        if self.k and not (fresh and self._fresh):  # the interval ending now is not one period of its commands
            self.controller.interrupted(self.k, "interval")
        self._fresh = fresh
        tau_c, tau, flags, written = self._step(t, q, qd, flags)
        if tau_c.shape != tau.shape or not np.array_equal(tau, tau_c):  # what the plant gets is not its command
            self.controller.interrupted(self.k, "torque")
        if self.hold_ticks:
            self._held.append(tau)
        elif not written and not self._write(tau):
            flags |= FLAGS["unwritten"]
        if flags & FLAGS["unwritten"]:  # the plant holds an earlier torque over this interval
            self.controller.interrupted(self.k, "torque")
        return began, t, stamp, q, qd, tau_c, tau, flags

    def _finish(self, written: tuple) -> None:
        """The rest of a tick after its write (step 4's ``after_write()``, steps 5-7): the next tick begins after
        it (:class:`CallbackIO` with ``defer`` runs it after its call has returned)."""
        began, t, stamp, q, qd, tau_c, tau, flags = written
        self._after_write()
        flags = self._monitor(t, q, flags)
        commanded = np.where(np.isfinite(tau_c), tau_c, np.nan) if tau_c.shape == (self.n,) else np.full(self.n,
                                                                                                        np.nan)
        self._record(t, stamp, q, qd, commanded, tau, flags)
        self.beside = self._declare_idle(began + self.T if self._due is None else self._due)

    def _step(self, t, q, qd, flags):
        """Steps 3-4: ``(command, torque, flags, written)``, the torque the fallback where a fault or the watchdog
        says so, clipped; ``written``: the watchdog wrote it already, on time, while the step ran on
        (``preempt``; :mod:`robosmc.watchdog`)."""
        armed = self.preempt and not self.hold_ticks  # (held: the tick's write came before its step)
        if armed and self._watchdog is None:
            self._watchdog = watchdog()
        start = time.perf_counter()
        if armed:
            self._watchdog.arm(start + self.budget, lambda: self._preempt(t, q, qd, flags))
        try:
            tau_c = np.asarray(self.controller.advance(t, q, qd), dtype=float)
        finally:  # a step that raises leaves no timer behind
            spent = time.perf_counter() - start
            written = armed and self._watchdog.disarm()
        self.step_seconds_last, self.step_seconds_max = spent, max(self.step_seconds_max, spent)
        if written:
            tau, flags = self._preempted
            return tau_c, tau, flags, True
        if self.budget is not None and spent > self.budget:
            flags |= FLAGS["watchdog"]
        if tau_c.shape != (self.n,) or not np.all(np.isfinite(tau_c)):
            flags |= FLAGS["non_finite"]
        use_fallback = bool(flags & FAULTS) or self.in_fallback
        tau = self._fallback(t, q, qd) if use_fallback else tau_c
        if use_fallback:
            flags |= FLAGS["fallback"]
        tau, flags = self._safety(tau, flags)
        return tau_c, tau, flags, False

    def _after_write(self) -> None:
        """Step 4b: the controller's ``after_write()``, the part of its tick after the write (the estimating
        controller's update with ``learn="after_write"``), timed (``after_write_seconds_last``, ``_max``)."""
        start = time.perf_counter()
        self.controller.after_write()
        self.after_write_seconds_last = spent = time.perf_counter() - start
        self.after_write_seconds_max = max(self.after_write_seconds_max, spent)

    def _preempt(self, t, q, qd, flags) -> None:
        """The watchdog's action (a signal handler or its thread) at the budget while the step still runs: the
        fallback, clipped, written; kept for the tick (``_preempted``). It reads only the loop's state as it was
        before the step."""
        tau, flags = self._safety(self._fallback(t, q, qd), flags | FLAGS["watchdog"] | FLAGS["fallback"])
        if not self._write(tau):  # never raised into the step it interrupts
            flags |= FLAGS["unwritten"]
        self._preempted = (tau, flags)

    def _declare_idle(self, due: float) -> float | None:
        """Step 7: the loop may step from ``IDLE_MARGIN`` periods before ``due`` (``time.perf_counter``), its next
        tick's time, until two periods after it (a loop that stopped ticking holds nothing back for long).
        Returns that start if the controller runs work beside the loop now, else ``None`` (kept as ``beside``).
        :meth:`run_realtime` sets ``_due`` to its schedule's deadline, so a paced tick declares once, exactly."""
        start = due - self.IDLE_MARGIN * self.T
        return start if self.controller.idle(start, due + 2.0 * self.T) else None

    def _measure(self):
        """``(stamp, q, q̇, flags)``: the measurement, checked (step 2); on a fault, the last good one (zeros
        before any), so the controller's clock and tables stay aligned."""
        self.ahead_ticks = 0
        try:
            stamp, q, qd = self.io.read()  # None, or anything but three values: no measurement
        except Exception:  # noqa: BLE001 - a driver's timeout or error: this tick has no measurement
            stamp, q, qd, flags = None, None, None, FLAGS["dropped"]
        else:
            stamp, q, qd = _real_stamp(stamp), _reals(q), _reals(qd)
            flags = self._check(stamp, q, qd)
        if flags & FAULTS == 0:
            self._good = (q, qd)
        elif self._good is None:  # nothing good yet to hold the controller's clock with: its first tick waits
            q = qd = np.zeros(self.n)
        else:
            q, qd = self._good
        return stamp, q, qd, flags

    def _record(self, t, stamp, q, qd, commanded, tau, flags) -> None:
        """The tick into the recorder and the counts; the clock moves on."""
        self.recorder.add(t, np.nan if stamp is None else stamp, q, qd, commanded, tau, flags)
        self._count(flags)
        if self.hold_ticks or not flags & FLAGS["unwritten"]:  # else the plant still holds the last one written
            self._last_tau = tau
        if self.k >= self._table_end:
            self.beyond_table_ticks += 1
            if not self._table_said:
                self._past_table(self.k + 1)
        self.k += 1

    def _count(self, flags: int) -> None:
        """A recorded tick's flags into :attr:`counts`."""
        if flags:
            for name, bit in FLAGS.items():
                if flags & bit:
                    self.counts[name] += 1

    def _past_table(self, ticks: int, foreseen: bool = False) -> None:
        """Say (once) that ticks from the controller's ``table_ticks`` on are past its table, naming the horizon
        that covers ``ticks`` ticks: before a run that will pass it (``foreseen``, :meth:`run` and
        :meth:`run_realtime`), else after the first such tick's write."""
        end, T = self._table_end, self.T
        run = (f"this run's {ticks} ticks need horizon={(ticks - 1) * T!r} (s) or more" if foreseen else
               f"give it a horizon covering the whole run (the {ticks} ticks so far need {(ticks - 1) * T!r} s)")
        warnings.warn(f"{getattr(self.controller, 'name', 'the controller')}: tick {end} (t = {end * T:.6g} s) "
                      f"and later are past the controller's table of {end} ticks (t = 0 to {(end - 1) * T:.6g} "
                      f"s): their gains are computed on line, several times a tabulated step (the same "
                      f"certificate). {run[0].upper() + run[1:]} (SuctionController and EstimatingSuction take "
                      f"horizon), or use cyclic=True for a periodic motion; beyond_table_ticks counts them",
                      stacklevel=4 if foreseen else 5)
        self._table_said = True

    def _catch_up(self, q: np.ndarray, qd: np.ndarray) -> None:
        """The plant's ticks the loop missed (``behind``), each as a tick of its own: the controller steps at its
        time with the newest measurement (told the interval and the torque were not its own: nothing was
        written), the tick is recorded as behind and void, the live certificate counts it. After it the loop's
        clock is the plant's again: no time slip between the motion and the arm."""
        for _ in range(max(self._missed, 0)):
            if self.recorder.full():
                self.flush()
            t = self.k * self.T
            self.controller.interrupted(self.k, "interval")
            tau_c = np.asarray(self.controller.advance(t, q, qd), dtype=float)
            self.controller.interrupted(self.k, "torque")
            self._after_write()
            flags = self._monitor(t, q, FLAGS["behind"])
            self.recorder.add(t, np.nan, q, qd, tau_c, self._last_tau, flags)
            self._count(flags)  # behind, and the certificate's state (uncertified) as any tick's
            if self.k >= self._table_end:
                self.beyond_table_ticks += 1
                if not self._table_said:
                    self._past_table(self.k + 1)
            self.k += 1
        self._missed = 0

    def _check(self, stamp: float, q, qd) -> int:
        """The flags of one reading (``q`` and ``q̇`` as :func:`_reals` gives them, ``stamp``
        :func:`_real_stamp`'s)."""
        flags = 0
        if q is None or qd is None or q.shape != (self.n,) or qd.shape != (self.n,) or not (
                np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return FLAGS["non_finite"]
        if stamp != stamp:
            return self._clock_fault(stamp, "is not a finite number")
        confirmed = self._leap is not None and self._resolve_leap(stamp)  # (no call while none waits)
        if self._last_stamp is not None and stamp < self._last_stamp:
            return self._clock_fault(stamp, f"is earlier than the last good one ({self._last_stamp!r} s)")
        if self._origin is None:  # the plant's clock at the loop's first tick (a driver's time since boot, say)
            self._origin = stamp - self.k * self.T
        elif stamp - self._origin > (self.k + 0.5) * self.T:  # the plant is ticks ahead: the loop missed
            missed = int(round((stamp - self._origin) / self.T)) - self.k
            if missed > self.limits.catch_up:
                return self._clock_fault(stamp, f"is {missed} ticks ahead of the loop's clock, more than "
                                                f"limits.catch_up = {self.limits.catch_up}")
            if missed > self.limits.confirm_leap and not confirmed:  # a stall or a glitch: the next stamp says
                self._leap = (stamp, missed)
                return FLAGS["clock"]
            flags |= FLAGS["behind"]  # a torque was held longer than T: void; the loop catches up (_catch_up)
            self._missed = missed
        elif stamp - self._origin < (self.k - 0.5) * self.T:  # older than its tick: the state is not the tick's
            age = int(round(self.k - (stamp - self._origin) / self.T))
            flags |= self._old(stamp, age)
            if stamp != self._last_stamp:  # it advanced: a plant slower than the loop (run_realtime waits for it)
                self.ahead_ticks = age
        self._same = self._same + 1 if stamp == self._last_stamp else 0
        self._last_stamp = stamp
        if self._same >= self.limits.stale_after:
            flags |= FLAGS["stale"]
        if self._q_box is not None and (np.any(q < self._q_box[0]) or np.any(q > self._q_box[1])):
            flags |= FLAGS["position"]
        if self._v_max is not None and np.any(np.abs(qd) > self._v_max):
            flags |= FLAGS["velocity"]
        return flags

    def _old(self, stamp: float, age: int) -> int:
        """The flags of a measurement ``age`` ticks older than its tick: ``old`` (void), and ``stale`` (the
        fallback) from ``stale_after`` ticks. One whose stamp did advance is a loop ticking faster than its plant
        (its clock ahead of the plant's: the motion ahead of the arm): the first is explained."""
        if age < self.limits.stale_after:
            return FLAGS["old"]
        if stamp != self._last_stamp and not self._slip_said:
            self._slip_said = True
            now = self._origin + self.k * self.T
            warnings.warn(f"tick {self.k}: the measurement's time stamp {stamp!r} s is {age} ticks behind the "
                          f"loop's clock ({now!r} s), though it advanced: the loop ticks "
                          f"faster than the plant updates, and its clock (the motion) runs ahead of the arm. Such "
                          f"a tick is stale (the fallback, flag 'stale', the certificate void) from stale_after = "
                          f"{self.limits.stale_after} ticks behind, and void (flag 'old') below. Pace the loop by "
                          f"the plant (its driver's callback, CallbackIO, or a read that waits for a new "
                          f"measurement) and reset() it", stacklevel=6)
        return FLAGS["old"] | FLAGS["stale"]

    def _resolve_leap(self, stamp: float) -> bool:
        """Whether ``stamp`` confirms the leap that waits (at or after it: the loop stalled, it catches up now);
        one before it makes that leap a glitch, counted (the first explained), and the loop's clock stays."""
        waiting, self._leap = self._leap, None
        if waiting is None or stamp >= waiting[0]:
            return waiting is not None
        self.clock_glitches += 1
        if not self._glitch_said:
            self._glitch_said = True
            leap, missed = waiting
            warnings.warn(f"a measurement's time stamp {leap!r} s was {missed} ticks ahead of the loop's clock "
                          f"(more than limits.confirm_leap = {self.limits.confirm_leap}), and the next one "
                          f"({stamp!r} s) did not confirm it: a "
                          f"glitch of the driver's clock. Its tick got the fallback (flag 'clock', the "
                          f"certificate void) and the loop ran on at its own clock (clock_glitches counts them). "
                          f"A stall of the loop is confirmed by the next stamp and caught up; raise "
                          f"SafetyLimits.confirm_leap to catch up such leaps at once", stacklevel=6)
        return False

    def _clock_fault(self, stamp: float, why: str) -> int:
        """A time stamp the loop cannot place (:class:`SafetyLimits`' ``catch_up``): flag ``clock``; the first is
        explained in a warning (``why``), with what to do."""
        if not self._clock_said:
            self._clock_said = True
            expected = "" if self._origin is None else f" (the loop's clock: {self._origin + self.k * self.T!r} s)"
            warnings.warn(f"tick {self.k}: the measurement's time stamp {stamp!r} s {why}{expected}: the tick "
                          f"gets the fallback (flag 'clock', the certificate void), and so does every tick until "
                          f"the stamps are the plant's clock again. A driver whose clock restarted, or a stall of "
                          f"the loop longer than catch_up ticks: reset() the loop (its motion starts again); "
                          f"raise SafetyLimits.catch_up to step through longer stalls", stacklevel=6)
        return FLAGS["clock"]

    def _fallback(self, t, q, qd) -> np.ndarray:
        if self.fallback == "hold":
            return self._last_tau.copy()
        if self.fallback == "zero":
            return np.zeros(self.n)
        tau = np.asarray(self.fallback(t, q, qd), dtype=float)
        return tau if tau.shape == (self.n,) and np.all(np.isfinite(tau)) else np.zeros(self.n)

    def _safety(self, tau, flags) -> tuple[np.ndarray, int]:
        if self._tau_max is not None:
            clipped = np.clip(tau, -self._tau_max, self._tau_max)
            if np.any(clipped != tau):
                flags |= FLAGS["torque_clipped"]
            tau = clipped
        if self._rate_max is not None:
            step = self._rate_max * self.T
            limited = np.clip(tau, self._last_tau - step, self._last_tau + step)
            if np.any(limited != tau):
                flags |= FLAGS["rate_limited"]
            tau = limited
        return tau, flags

    def _monitor(self, t, q, flags) -> int:
        """The live certificate check (module docstring, step 5)."""
        found = None
        ctrl = self.controller
        contradicted = ctrl.latest("declaration_contradicted")
        if contradicted is not None and np.any(np.asarray(contradicted) > 0) and not self._contradiction_seen:
            self._contradiction_seen = True
            found = Violation(float(t), "declaration_contradicted")
        bound = ctrl.latest("precision_bound")
        if bound is not None:
            void, s, phi, restart = (ctrl.latest(name) for name in ("certificate_void", "s", "Phi",
                                                                    "certificate_restart"))
            layer_exit = s is not None and phi is not None and bool(
                np.any(np.abs(s) > np.asarray(phi) * (1 + LAYER_TOLERANCE)))
            marked = void is not None and bool(np.any(np.asarray(void) > 0))
            broken = bool(flags & _BREAKING) or layer_exit or marked
            was = self.certified
            self.certified = self._certificate.step(broken, layer_exit, restart is not None and
                                                    bool(np.any(np.asarray(restart) > 0)))
            if not self.certified:
                flags |= FLAGS["uncertified"]
                if was and found is None:  # a premise failed at run time: void from this tick, and why
                    found = Violation(float(t), "certificate_void", reason=_why_broken(flags, layer_exit, marked))
            elif found is None and self.trajectory is not None:
                e = q - self.trajectory.evaluate(t)[0]
                if np.any(np.abs(e) > np.asarray(bound)):
                    found = Violation(float(t), "bound", e, np.array(bound, dtype=float))
        if found is None:
            return flags
        if found.kind == "bound":  # exactly the certified ticks over their bound (a void is "uncertified" already)
            flags |= FLAGS["violation"]
        elif found.kind == "declaration_contradicted":
            flags |= FLAGS["contradicted"]
        action = "continue" if self.on_violation is None else self.on_violation(self, found)
        if action == "fallback":
            self.in_fallback = True
        elif action == "stop":
            self.stopped = True
        elif action != "continue":
            raise InvalidParameter(f"on_violation must return 'continue', 'fallback' or 'stop', got {action!r}")
        return flags

    def flush(self) -> None:
        """Write the ticks in memory (with the controller's signals over them) as the next chunk, empty the
        buffer, and let the controller :meth:`~robosmc.controllers.Controller.forget` its signals: called when
        the buffer is full, and by the user at the end of a run (then :func:`read_record` reads it all)."""
        k = self.recorder.size
        signals = {name: v[v.shape[0] - k:] for name, v in self.controller.signals().items()
                   if v.shape[0] >= k} if self.recorder.folder is not None else None  # nowhere to go: not stacked
        self.recorder.flush(signals)
        self.controller.forget()
        if self.recorder.folder is not None:  # what read_record needs besides the ticks, current to this chunk
            (self.recorder.folder / "meta.json").write_text(json.dumps(self._meta(), default=_plain))

    def _meta(self) -> dict:
        return {"period": self.T, "periods": list(self.controller.periods),
                "controller": self.controller.describe(), "loop_counts": dict(self.counts),
                "hold_ticks": self.hold_ticks, "beyond_table_ticks": self.beyond_table_ticks,
                "clock_glitches": self.clock_glitches}

    def result(self):
        """The ticks in memory (since the last chunk) as a :class:`~robosmc.simulation.SimulationResult`, which
        :func:`~robosmc.simulation.metrics` and the certificate checks take: ``q_d`` from the trajectory, the
        written torque as applied, the controller's signals over the same ticks (their last rows)."""
        if self.trajectory is None:
            raise InvalidParameter("result() needs the trajectory (pass trajectory=, or a controller that has "
                                   "one)")
        rec = self.recorder.arrays()
        k = rec["t"].size
        signals = {name: v[v.shape[0] - k:] for name, v in self.controller.signals().items() if v.shape[0] >= k}
        return _as_result(rec, signals, self.trajectory, not self.stopped,
                          "stopped by the monitor" if self.stopped else "",
                          self._meta())

    def close(self) -> None:
        """Stop the watchdog (``preempt``: its timer and the previous ``SIGALRM`` handler back, or its thread);
        a later step makes a new one."""
        if self._watchdog is not None:
            self._watchdog.close()
            self._watchdog = None

    # ----- running -------------------------------------------------------------
    def run(self, ticks: int) -> int:
        """``ticks`` ticks as fast as the plant allows (a simulated one); fewer if the monitor stops it. Returns
        the ticks done."""
        done = 0
        self._foresee(int(ticks))
        for _ in range(int(ticks)):
            if self.stopped:
                break
            self.tick()
            done += 1
        return done

    def _foresee(self, ticks: int) -> None:
        """Before a run of ``ticks`` more: said (once) if it will pass the controller's table, naming the horizon
        that covers it, so that no warning is formatted inside a tick of a real-time run."""
        if self.k + ticks > self._table_end and not self._table_said:
            self._past_table(self.k + ticks, foreseen=True)

    def warm_up(self, q, qd, ticks: int = 3) -> None:
        """Run ``ticks`` whole ticks on a plant that stands still at ``(q, q̇)`` (nothing reaches ``io``), then
        :meth:`reset` and forget them: the first real tick then pays no first-call cost (compiled code, caches,
        the monitor's and the recorder's first calls), which can be 100 ms.

        Parameters
        ----------
        q, qd : (n,) arrays
            A state to tick at (the motion's start, say).
        """
        q, qd = as_vector("q", q, self.n), as_vector("qd", qd, self.n)
        io, callback = self.io, self.on_violation
        self.io, self.on_violation = _StandingStill(self, q, qd), None
        try:
            for _ in range(int(ticks)):
                self.tick()
        finally:
            self.io, self.on_violation = io, callback
            self.recorder.size = 0
            self.reset()

    @contextmanager
    def realtime(self):
        """While open, the garbage collector is off and every object alive is frozen out of its reach
        (``gc.freeze``): a collection's pause (ms on a large heap) never lands in a tick. On exit it is put
        back and one collection runs, between ticks. What a tick leaves behind makes no reference cycles (it is
        freed as it goes), so nothing accumulates while the collector is off.

        The interpreter's switch interval is 100 µs meanwhile (``sys.setswitchinterval``; 5 ms by default): a
        thread of this process that runs beside the loop (an estimating controller builds a finished redesign in
        one) gives the interpreter back to the loop's thread within 100 µs of its asking, not 5 ms."""
        was, interval = gc.isenabled(), sys.getswitchinterval()
        gc.collect()
        gc.freeze()
        gc.disable()
        sys.setswitchinterval(self.SWITCH_INTERVAL)
        try:
            yield self
        finally:
            sys.setswitchinterval(interval)
            gc.unfreeze()
            if was:
                gc.enable()
            gc.collect()

    def rehearse(self) -> float:
        """The controller's rehearsal of the next tick (the contract's optional ``rehearse``): its step at the
        next tick's time on the last good measurement, computed and dropped; nothing of the loop or the
        controller changes. Called shortly before a tick is due, it puts the step's code and data in the caches:
        on this machine a step that followed a sleep of most of the period took 2-4x as long as one that
        followed its rehearsal (docs/runtime.md). :meth:`run_realtime` calls it (``rehearse``); a driver's loop
        that knows when its next callback comes may call it itself. Returns the seconds it took (0 when there is
        nothing to rehearse: no good measurement yet, or a stopped loop). A rehearsal that raises is counted in
        :attr:`rehearsals_failed` and changes nothing either: the tick's own step meets the same state.
        """
        if self._good is None or self.stopped:
            return 0.0
        start = time.perf_counter()
        try:
            self.controller.rehearse(self.k * self.T, *self._good)
        except Exception:  # noqa: BLE001 - its result is dropped; the step itself reports what is wrong
            self.rehearsals_failed += 1
        return time.perf_counter() - start

    def run_realtime(self, ticks: int, *, clock=time.perf_counter, sleep=time.sleep, spin: float = 0.0,
                     rehearse: float | str = 0.0, timings: np.ndarray | None = None) -> dict:
        """``ticks`` ticks (the loop's, a catch-up's included) paced by ``clock``: read ``r`` starts at
        ``start + r T`` (never accumulated); a tick that ends after the next one's start is a deadline miss. The
        schedule follows the plant's clock (:meth:`_follow_plant`: it skips the periods a stall lost, and waits
        for a plant slower than ``clock``). The collector is handled (:meth:`realtime`).

        Parameters
        ----------
        ticks : int
        clock, sleep : callables
            The wall clock (s) and how to wait (a fake pair in tests).
        spin : float
            The last ``spin`` seconds before each tick are waited by polling the clock, not sleeping: the core
            stays awake and the next tick starts on time (an OS sleep wakes late by tens of µs).
        rehearse : float or "auto"
            In ``[0, T)``: this long before each tick (0: never) the controller rehearses it (:meth:`rehearse`),
            the clock polled from then on; one that ends after the tick was due is counted (``rehearsals_late``).
            ``"auto"``: a lead that follows the rehearsals' own times (:class:`RehearsalLead`).
        timings : (ticks, 2) to (ticks, 5) array or None
            Filled per read of the plant (row ``i``: the ``i``-th; a catch-up's ticks read nothing, so after one
            the last rows stay as they were) with the controller's step and the whole tick (read to record); in a
            third column the rehearsal before it, in a fourth how late the tick began (after ``start + k T``), in
            a fifth the controller's ``after_write()`` after the write, seconds.

        Returns
        -------
        dict
            ``{"ticks", "reads", "deadline_misses", "late_max", "rehearsals_late", "periods_skipped",
            "periods_waited"}`` (s): ``ticks`` is the loop's tick counter at the end, ``reads`` the plant's reads
            of this run, and the last two how far the schedule moved to follow the plant's clock (periods).
        """
        spin = check_positive("spin", spin, allow_zero=True)
        ahead = RehearsalLead(rehearse, self.T)
        self._foresee(int(ticks))
        with self.realtime():
            start, first, reads = clock(), self.k, 0
            out = {"deadline_misses": 0, "late_max": 0.0, "rehearsals_late": 0, "periods_skipped": 0,
                   "periods_waited": 0}
            while self.k - first < int(ticks) and not self.stopped:
                k, began = reads, clock()
                deadline = start + (k + 1) * self.T
                self._due = deadline if clock is time.perf_counter else None  # step 7 from the schedule (exact)
                try:
                    self.tick()
                finally:
                    self._due = None
                reads += 1
                beside = self.beside if clock is time.perf_counter else None
                now = clock()
                if timings is not None:
                    self._timed(timings[k], now - began, began - (deadline - self.T))
                shift = self._follow_plant(now, deadline, out)
                start += shift * self.T
                rehearsal = (ahead, timings, k + 1) if ahead.seconds > 0.0 and self.k - first < ticks else None
                out["rehearsals_late"] += self._wait_until(deadline + shift * self.T, now, beside,
                                                           max(spin, ahead.seconds), clock, sleep, rehearsal)
        return {"ticks": self.k, "reads": reads, **out}

    def _follow_plant(self, now: float, deadline: float, out: dict) -> int:
        """The periods :meth:`run_realtime`'s schedule moves after a tick due by ``deadline`` that ended at
        ``now``, to follow the plant's clock (counted in ``out``): a late tick is a deadline miss and skips the
        periods the process lost, to the next one that starts after ``now`` (the plant moved on: the catch-up
        steps its ticks; the reads stay in the plant's phase); a reading whose advancing stamp was ``d`` ticks
        behind the loop's clock (a plant slower than this clock) waits ``d``."""
        if now > deadline:
            out["deadline_misses"] += 1
            out["late_max"] = max(out["late_max"], now - deadline)
            skip = int((now - deadline) // self.T) + 1
            out["periods_skipped"] += skip
            return skip
        out["periods_waited"] += self.ahead_ticks
        return self.ahead_ticks

    def _wait_until(self, deadline: float, now: float, beside, lead: float, clock, sleep, rehearsal) -> bool:
        """:meth:`run_realtime` after a tick that ended at ``now``, before ``deadline`` (the next one's start):
        sleep to ``lead`` before it, park the interpreter for the work beside the loop (step 7, from ``beside``)
        up to its window, rehearse the next tick (``rehearsal``: ``(ahead, timings, row)`` for
        :meth:`_rehearse_at`, or ``None``), then poll the clock to the deadline. Whether the rehearsal ended
        late."""
        if deadline - now > lead:
            sleep(deadline - now - lead)
        wait = 0.0 if beside is None else beside - clock()  # (one reading: the clock moves between two)
        if wait > 0.0:  # the interpreter to the work beside the loop (step 7), up to its window: it parks
            sleep(wait)  # there, and the tick is on time
        late = False
        if rehearsal is not None:
            ahead, timings, row = rehearsal
            late = self._rehearse_at(ahead, deadline, clock, timings, row)
        while clock() < deadline:
            pass
        return late

    def _timed(self, row: np.ndarray, tick: float, late: float) -> None:
        """:meth:`run_realtime`'s ``timings`` row of a tick: its step, the whole tick, (the rehearsal's column
        left as filled), how late it began, its ``after_write()``; as many as the row has."""
        row[:2] = self.step_seconds_last, tick
        row[3:4] = late
        row[4:] = self.after_write_seconds_last

    def _rehearse_at(self, ahead, deadline: float, clock, timings, k: int) -> bool:
        """The clock polled up to ``ahead.seconds`` before ``deadline`` (tick ``k``'s), then :meth:`rehearse`,
        timed by ``clock`` (into ``ahead`` and ``timings[k, 2]``, if there); whether it ended after
        ``deadline``."""
        while clock() < deadline - ahead.seconds:
            pass
        began = clock()
        self.rehearse()
        ended = clock()
        ahead.took(ended - began)
        if timings is not None and timings.shape[1] > 2 and k < timings.shape[0]:
            timings[k, 2] = ended - began
        return ended > deadline


class RehearsalLead:
    """How long before each tick :meth:`ControlLoop.run_realtime` rehearses it: a fixed lead (s, in ``[0, T)``;
    0: never), or ``"auto"``: three times the median of the last :attr:`WINDOW` rehearsals (a rehearsal runs
    cold: the lead that covers it depends on the controller and the machine), within ``[0.05 T, 0.5 T]``,
    starting at ``0.2 T``.

    Parameters
    ----------
    rehearse : float or "auto"
    T : float
        The loop's period (s).
    """

    #: the rehearsals an automatic lead is the median of, and how often (in rehearsals) it is set again
    WINDOW = 64

    def __init__(self, rehearse, T: float) -> None:
        self.auto = isinstance(rehearse, str) and rehearse == "auto"
        if isinstance(rehearse, str) and not self.auto:
            raise InvalidParameter(f"rehearse must be a lead in [0, T) = [0, {T:g}) s or 'auto', got {rehearse!r}")
        if not self.auto:
            rehearse = check_positive("rehearse", rehearse, allow_zero=True)
            if rehearse >= T:
                raise InvalidParameter(f"rehearse must lie in [0, T) = [0, {T:g}) s, or be 'auto': the rehearsal "
                                       f"of a tick comes after the tick before it; got {rehearse!r}")
        self.T = T
        self.seconds = 0.2 * T if self.auto else float(rehearse)  # the lead now
        self._times, self._count = np.zeros(self.WINDOW), 0

    def took(self, seconds: float) -> None:
        """One rehearsal's time (s); an automatic lead is set again every :attr:`WINDOW` of them."""
        if not self.auto:
            return
        self._times[self._count % self.WINDOW] = seconds
        self._count += 1
        if self._count % self.WINDOW == 0:
            self.seconds = min(max(3.0 * float(np.median(self._times)), 0.05 * self.T), 0.5 * self.T)


#: the loop's flags that break a certificate (its premises that failed in the loop)
_BREAKING = VOIDING | FLAGS["torque_clipped"] | FLAGS["rate_limited"]


def _why_broken(flags: int, layer_exit: bool, marked: bool) -> str:
    """Which premise of the certificate failed at this tick ("" when none)."""
    why = [name for name in FLAGS if flags & FLAGS[name] & _BREAKING]
    if layer_exit:
        why.append("layer exit (|s| > Φ measured)")
    if marked:
        why.append("the controller marked it void (certificate_void: its limits, the delay premise, a provisional "
                   "design or a contradicted declaration)")
    return "; ".join(why)


class CallbackIO:
    """The plant I/O for a driver that calls you (a torque-controlled arm's 1-kHz callback hands in the state and
    takes the torque back from the same call): :meth:`exchange` puts the state in, runs one tick of ``loop``
    and returns the torque it wrote. A tick without a state handed in is a dropped measurement.

    Parameters
    ----------
    defer : bool
        Return the torque as soon as it is written: the rest of the tick (the controller's ``after_write()``,
        such as the estimating controller's update with ``learn="after_write"``, the live monitor, the record)
        then runs in a thread of its own after the call has returned, and the next :meth:`exchange` first
        waits for it (:meth:`settle`), so ticks never overlap. It runs beside the driver while the driver's own
        code, between two calls, does not hold Python's lock (a binding that releases the GIL while it waits
        for the next period); an error in it, or the monitor's callback (which then runs in that thread), is
        raised by the next :meth:`exchange` or :meth:`settle`. Default ``False``: the whole tick in the call.

    Examples
    --------
    >>> # def callback(state):                                  # the driver's, every millisecond
    >>> #     return io.exchange(loop, state.time, state.q, state.dq)
    """

    def __init__(self, defer: bool = False) -> None:
        self._state = None
        self.command = None  # the torque the last tick wrote
        self.defer = bool(defer)
        self._beside = None  # the deferring thread, made at the first deferred call

    def read(self):
        state, self._state = self._state, None
        return state

    def write(self, tau) -> None:
        self.command = np.asarray(tau, dtype=float)

    def exchange(self, loop: ControlLoop, t: float, q, qd) -> np.ndarray:
        """One tick of ``loop`` (whose ``io`` is this) on the state ``(t, q, q̇)``; the torque to send back."""
        if loop.io is not self:
            raise InvalidParameter("exchange: the loop's io is another object; build it with ControlLoop(ctrl, "
                                   "this CallbackIO)")
        self.settle()
        self._state = (t, q, qd)
        if not self.defer:
            loop.tick()
            return self.command
        if self._beside is None:
            self._beside = _Beside()
        written = loop._until_written()
        self._beside.hand(lambda: loop._finish(written))
        return self.command

    def settle(self) -> None:
        """With ``defer``: wait until the last tick's rest has run (after the last call, before reading the loop's
        record); raise its error, if it had one. Otherwise nothing to wait for."""
        if self._beside is not None:
            self._beside.wait()

    def close(self) -> None:
        """End the deferring thread, after the last tick's rest (a later :meth:`exchange` starts a new one)."""
        if self._beside is not None:
            beside, self._beside = self._beside, None
            beside.close()


class _Beside:
    """One thread that runs the work handed to it, one piece at a time (:class:`CallbackIO` with ``defer``)."""

    def __init__(self) -> None:
        self._work, self._error = None, None
        self._go, self._done = threading.Event(), threading.Event()
        self._done.set()
        self._thread = threading.Thread(target=self._run, name="robosmc-tick-rest", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            self._go.wait()
            self._go.clear()
            work, self._work = self._work, None
            if work is None:  # closed
                self._done.set()
                return
            try:
                work()
            except BaseException as exc:  # noqa: BLE001 - handed back to the caller by wait()
                self._error = exc
            self._done.set()

    def hand(self, work) -> None:
        """Run ``work()`` in the thread (the one handed before must be done: :meth:`wait`)."""
        self._done.clear()
        self._work = work
        self._go.set()

    def wait(self) -> None:
        """Until the work handed is done; its error raised here."""
        self._done.wait()
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def close(self) -> None:
        """After the work handed (its error raised), the thread ends."""
        try:
            self.wait()
        finally:
            self._go.set()  # no work handed: the thread returns
            self._thread.join()


class _LiveCertificate:
    """:func:`~robosmc.simulation.certified_ticks`' rule, one tick at a time (that module's docstring): a
    certificate begins at the first tick and at a restart; a premise that fails breaks it; it is proven again
    after ``w + 1`` ticks with none failing if no layer exit happened since it began; a layer exit voids it to
    the next restart. The loop's monitor checks the bound only where this says certified, so it flags exactly
    the ticks the run's metrics count as certified violations (tests/test_runtime.py)."""

    def __init__(self, window: int) -> None:
        self.w = max(int(window), 1)
        self.alive, self.exited, self.clean, self.open, self.started = False, False, 0, False, False

    def step(self, broken: bool, layer_exit: bool, restart: bool) -> bool:
        """This tick's state: certified or not."""
        if restart or not self.started:
            self.alive, self.exited, self.clean, self.started = True, False, self.w + 1, True
        self.exited = self.exited or layer_exit
        if broken:
            self.open = self.open or self.alive
            self.alive, self.clean = False, 0
            return False
        self.clean += 1
        if not self.alive and not self.exited and self.clean > self.w and self.open:
            self.alive, self.open = True, False
        return self.alive


class _StandingStill:
    """:meth:`ControlLoop.warm_up`'s plant: the same state at every tick, torques dropped."""

    def __init__(self, loop: ControlLoop, q: np.ndarray, qd: np.ndarray) -> None:
        self.loop, self.q, self.qd = loop, q, qd

    def read(self):
        return self.loop.k * self.loop.T, self.q, self.qd

    def write(self, tau) -> None:
        pass


def _as_result(rec: dict, signals: dict, trajectory, success: bool, message: str, meta: dict):
    """A :class:`~robosmc.simulation.SimulationResult` of recorded ticks: ``q_d`` from the trajectory, the
    written torque as applied, torque clipping or rate limiting as saturation."""
    from .simulation import SimulationResult

    q_d, qd_d, _ = trajectory.evaluate(rec["t"])
    void = ((rec["flags"] & VOIDING) > 0).astype(float)[:, None]
    if "precision_bound" in signals and np.any(void):  # the loop's failed premises void the stated certificate
        own = signals.get("certificate_void", np.zeros_like(void))
        signals = {**signals, "certificate_void": np.maximum(own, void)}
    saturated = ((rec["flags"] & (FLAGS["torque_clipped"] | FLAGS["rate_limited"])) > 0).astype(float)
    return SimulationResult(t=rec["t"], q=rec["q"], qd=rec["qd"], q_d=q_d, qd_d=qd_d, tau=rec["tau_controller"],
                            tau_applied=rec["tau"], signals=signals, success=success, message=message, meta=meta,
                            saturated=saturated)


def read_record(folder, trajectory, *, period: float | None = None):
    """Every chunk a loop wrote to ``folder`` (in order, after :meth:`ControlLoop.flush`) as one
    :class:`~robosmc.simulation.SimulationResult`: what :func:`~robosmc.simulation.metrics` and
    :func:`~robosmc.simulation.certified_ticks` take, over the whole run however long it was.

    Parameters
    ----------
    folder : path
        The loop's ``folder``.
    trajectory : Trajectory
        The desired motion (for ``q_d``).
    period : float or None
        The loop's period (s); default: read from the time stamps.
    """
    paths = sorted(Path(folder).glob("chunk-*.npz"))
    if not paths:
        raise InvalidParameter(f"no chunk-*.npz in {folder}: a loop writes them when given folder= (call "
                               f"loop.flush() at the end of a run for the last ticks)")
    parts = []
    for path in paths:
        with np.load(path) as f:
            parts.append({k: f[k] for k in f.files})
    names = set(parts[0]).intersection(*parts[1:])
    rec = {k: np.concatenate([p[k] for p in parts]) for k in Recorder.FIELDS}
    signals = {k.split("/", 1)[1]: np.concatenate([p[k] for p in parts]) for k in sorted(names)
               if k.startswith("signal/")}
    meta_file = Path(folder) / "meta.json"
    meta = json.loads(meta_file.read_text()) if meta_file.exists() else {}
    if period is None:
        period = meta.get("period") or (float(np.median(np.diff(rec["t"]))) if rec["t"].size > 1 else 1.0)
    meta = {**meta, "period": float(period), "periods": meta.get("periods", [float(period)]), "chunks": len(paths)}
    return _as_result(rec, signals, trajectory, True, "", meta)


def _plain(value):
    """JSON for what ``describe()`` may hold besides plain values (arrays, NumPy scalars)."""
    return value.tolist() if hasattr(value, "tolist") else str(value)
