"""The loop's watchdog that acts on time: the fallback torque written when a step overruns, while it still runs.

A controller's step that takes longer than its budget would otherwise delay the torque the plant gets until the
step returns. :class:`Watchdog` is a thread that waits, from each step's start, for the budget to pass; if the
step has not returned by then, it runs the loop's action (write the fallback torque) at once, and the late
step's command is never written. The step itself runs on to its end (its controller's state stays whole: it is
told that its command was not the torque written).

What bounds how late it acts is CPython's interpreter lock: the watchdog's thread needs it to act. A step that
waits (sleep, I/O, a lock) or runs Python gives it up within the switch interval (100 µs inside
:meth:`robosmc.runtime.ControlLoop.realtime`, 5 ms outside); a step inside one compiled call that keeps it
(a Numba kernel, a Pinocchio call) is written over only when that call returns. Each armed step wakes the
thread twice (its start, its end): that costs the loop a few µs a tick, so the watchdog acts on time only when
asked (``ControlLoop(..., budget=..., preempt=True)``).
"""

from __future__ import annotations

import threading
import time
from typing import Callable


class Watchdog:
    """One thread that runs ``action`` if a step armed at ``due`` is still running then (module docstring)."""

    def __init__(self, clock=time.perf_counter) -> None:
        self._clock = clock
        self._cond = threading.Condition()
        self._due: float | None = None
        self._action: Callable[[], None] | None = None
        self._fired = False
        self._closed = False
        self._error: BaseException | None = None  # what the action raised, raised again by disarm()
        self.fired_count = 0  # how many steps it wrote over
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
                self.fired_count += 1
                try:
                    action()  # under the lock: disarm() returns only after the fallback is written
                except BaseException as exc:  # noqa: BLE001 - given to the loop's thread by disarm()
                    self._error = exc
