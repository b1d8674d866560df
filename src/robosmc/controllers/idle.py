"""The loop's idle windows: work a controller does beside a real-time loop, in the loop's own process, keeps out
of the loop's ticks.

CPython runs one thread's bytecode at a time. A thread beside the loop that calls many short functions which
give the interpreter up and take it again (NumPy's linear algebra, file reads) can keep the loop's thread
waiting for milliseconds: the waiting thread asks for the interpreter only after a whole switch interval
without a hand-over, and every hand-over starts that wait again. Measured here, switch interval 100 µs: beside
a thread inverting 7x7 matrices in a loop, a spinning thread's waits over 200 µs were 5.1 ms at the 99th
percentile and 8.1 ms at most; beside the build of a finished design's controller, up to 11.5 ms. The loop's
steps of those ticks took 0.8-4.5 ms.

So that work runs only in the windows the loop declares idle. After each tick the loop declares when its next
tick may begin (:meth:`IdleWindows.declare`: from ``start`` to ``stop`` the loop may need the interpreter; a
margin before the next tick's earliest start). The work runs through :meth:`IdleWindows.run`: at each
function call and return of its thread (a profile hook, that thread's only) it checks the clock and, inside
``[start, stop)``, parks on an event (the interpreter given up) until the loop declares the next window or
``stop`` passes (a loop that stopped ticking never holds the work for good). Nothing is declared outside a
loop: the work then runs as it would without this.
"""

from __future__ import annotations

import math
import sys
import threading
import time


class IdleWindows:
    """When work beside the loop may run (module docstring).

    Parameters
    ----------
    clock : callable
        The loop's clock (s); ``time.perf_counter``.
    """

    def __init__(self, clock=time.perf_counter) -> None:
        self._clock = clock
        self._start = self._stop = math.inf  # nothing declared: the work may always run
        self._event = threading.Event()
        self._waiting = False  # work is parked: a new window must wake it (else declare sets nothing)
        self.parked = 0  # how many times the work parked (what a test and the benchmark read)

    def declare(self, start: float, stop: float) -> None:
        """From ``start`` to ``stop`` (the clock's seconds) the loop may need the interpreter: work beside it
        parks there. A later call replaces the window (and wakes parked work)."""
        self._start, self._stop = float(start), float(stop)
        if self._waiting:  # read after the window is written; the parked side clears before it reads the window
            self._event.set()

    def release(self) -> None:
        """No window: the work runs at once (a caller waiting for it, the loop stopped)."""
        self.declare(math.inf, math.inf)

    def busy(self) -> bool:
        """Whether now is inside the declared window."""
        return self._start <= self._clock() < self._stop

    def run(self, work, *args):
        """``work(*args)`` in the calling thread, parked inside every declared window; returns its result."""
        sys.setprofile(self._hook)
        try:
            return work(*args)
        finally:
            sys.setprofile(None)

    def _hook(self, frame, event, arg) -> None:  # noqa: ARG002 - the profile hook's signature
        if self._start <= self._clock() < self._stop:
            self._park()

    def _park(self) -> None:
        self.parked += 1
        self._waiting = True
        try:
            while True:
                self._event.clear()
                now = self._clock()
                if not self._start <= now < self._stop:
                    return
                self._event.wait(self._stop - now)
        finally:
            self._waiting = False


def checkpoint() -> None:
    """A point where work beside the loop may park: a function call, which the profile hook of
    :meth:`IdleWindows.run` sees. Long loops of array slices (no function call of their own) call it once per
    chunk."""
