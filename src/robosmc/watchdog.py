"""The loop's watchdog that acts on time: the fallback torque written when a step overruns, while it still runs.

A controller's step that takes longer than its budget would otherwise delay the torque the plant gets until the
step returns. :class:`Watchdog` is a thread that waits, from each step's start, for the budget to pass; if the
step has not returned by then, it runs the loop's action (write the fallback torque) at once, and the late
step's command is never written. The step itself runs on to its end (its controller's state stays whole: it is
told that its command was not the torque written).

Two ways to wait, one interface (:func:`watchdog`):

- in the main thread, :class:`AlarmWatchdog`: a one-shot timer (``signal.setitimer``) per step, whose handler
  the interpreter runs between two bytecodes of the step (a sleep is interrupted for it and resumes). No other
  thread runs: arming and disarming are two system calls. Measured on the Panda's exact step (2·10^4 paced
  ticks, budget 0.8 ms, runs alternated): median 58.7 and 39.4 µs against 51.8 and 34.3 µs without;
- in any other thread (a robot driver's callback thread), :class:`Watchdog`: a thread woken at each step's
  start and end, which needs the interpreter lock to act. That costs the loop more: in the same measurement
  the median went from 48.1 and 53.9 µs to 83.6 and 108.5 µs, the deadline misses from 99 and 667 to 373 and
  2,069 (benchmarks/README.md).

Either acts only between bytecodes: a step that waits (sleep, I/O) or runs Python is written over within the
switch interval (100 µs inside :meth:`robosmc.runtime.ControlLoop.realtime`, 5 ms outside) for the thread, at
once for the timer; a step inside one compiled call (a Numba kernel, a Pinocchio call) only when that call
returns. The watchdog acts on time only when asked (``ControlLoop(..., budget=..., preempt=True)``).
"""

from __future__ import annotations

import signal
import threading
import time
from typing import Callable


def watchdog():
    """The watchdog for the calling thread: :class:`AlarmWatchdog` in the main thread (where the system has
    ``setitimer``), else :class:`Watchdog`."""
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
        return AlarmWatchdog()
    return Watchdog()


class AlarmWatchdog:
    """The main thread's watchdog: a one-shot ``SIGALRM`` timer per step (module docstring). Its handler runs
    the action between two bytecodes of the step; what the action raises is kept and raised by
    :meth:`disarm`, never inside the step."""

    def __init__(self, clock=time.perf_counter) -> None:
        self._clock = clock
        self._action: Callable[[], None] | None = None
        self._fired = False
        self._error: BaseException | None = None
        self._previous = signal.signal(signal.SIGALRM, self._handler)

    def arm(self, due: float, action: Callable[[], None]) -> None:
        """A step starts: run ``action`` at ``due`` (the clock's seconds) unless :meth:`disarm` comes first."""
        self._action, self._fired = action, False
        signal.setitimer(signal.ITIMER_REAL, max(float(due) - self._clock(), 1e-6))

    def disarm(self) -> bool:
        """The step returned: whether the action ran (in this thread: it has finished)."""
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        self._action = None
        error, self._error = self._error, None
        if error is not None:
            raise error
        return self._fired

    def close(self) -> None:
        """The timer off and the previous ``SIGALRM`` handler back (idempotent)."""
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        if self._previous is not None:
            signal.signal(signal.SIGALRM, self._previous)
            self._previous = None

    def _handler(self, signum, frame) -> None:  # noqa: ARG002 - the signal handler's signature
        action, self._action = self._action, None
        if action is None:
            return
        self._fired = True
        try:
            action()
        except BaseException as exc:  # noqa: BLE001 - raised by disarm(), not inside the step
            self._error = exc


class Watchdog:
    """Any thread's watchdog: one thread that runs ``action`` if a step armed at ``due`` is still running then
    (module docstring)."""

    def __init__(self, clock=time.perf_counter) -> None:
        self._clock = clock
        self._cond = threading.Condition()
        self._due: float | None = None
        self._action: Callable[[], None] | None = None
        self._fired = False
        self._closed = False
        self._error: BaseException | None = None  # what the action raised, raised again by disarm()
        self._thread = threading.Thread(target=self._run, name="robosmc-watchdog", daemon=True)
        self._thread.start()

    def arm(self, due: float, action: Callable[[], None]) -> None:
        """A step starts: run ``action`` at ``due`` (the clock's seconds) unless :meth:`disarm` comes first."""
        with self._cond:
            self._due, self._action, self._fired = float(due), action, False
            self._cond.notify()

    def disarm(self) -> bool:
        """The step returned: whether the action ran (it holds the lock while it runs, so it has finished)."""
        with self._cond:
            self._due = self._action = None
            self._cond.notify()
            error, self._error = self._error, None
            if error is not None:
                raise error
            return self._fired

    def close(self) -> None:
        """Stop the thread (a disarmed watchdog; idempotent)."""
        with self._cond:
            self._closed, self._due, self._action = True, None, None
            self._cond.notify()
        self._thread.join()

    def _run(self) -> None:
        with self._cond:
            while not self._closed:
                if self._due is None:
                    self._cond.wait()
                    continue
                left = self._due - self._clock()
                if left > 0.0:
                    self._cond.wait(left)
                    continue
                action, self._due, self._action = self._action, None, None
                self._fired = True
                try:
                    action()  # under the lock: disarm() returns only after the fallback is written
                except BaseException as exc:  # noqa: BLE001 - given to the loop's thread by disarm()
                    self._error = exc
