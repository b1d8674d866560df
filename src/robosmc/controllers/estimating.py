"""Suction control on a declared set that shrinks during the run (docs/theory.md §5.3).

At every tick a :class:`~robosmc.estimation.SetMembershipEstimator` uses the
last sampling interval (the measured states at both ends and the torque the
actuators held over it, known from the controller's own commands, the
declared delay and the torque limits) to tighten the box of parameters
consistent with every measurement. When some direction's half-width has
fallen to ``shrink`` times the one the running design assumed (and at most
once per ``redesign_period``), a new :class:`SuctionController` is designed
for the re-centred, shrunk declaration
(:meth:`~robosmc.estimation.SetMembershipEstimator.uncertainty_now`) and
takes over the running one's state (:meth:`SuctionController.continue_from`:
Φ, ∫e, the certificate filter and the command ring stay continuous). The
gains, the boundary layers and the certificate of every tick are then those
of a suction controller whose declared set contains the truth, the set
known at that tick: the certificate holds tick by tick, and it tightens as
the set does.

A set too wide to certify (the declaration, or the set just after a
payload change) is not refused: the controller runs a *provisional* design,
the estimate's centre with every half-width halved until a design is
accepted (at most 1/64), and records those ticks as void (no guarantee: the
truth may lie outside that set). The first accepted design for the
estimated set restarts the certificate
(:meth:`SuctionController.continue_from` with ``restart``): Φ is raised to
1.5x the largest ``|s_i|`` recorded so far, so the filter's premise (``|s|
<= Φ`` over the whole past) holds.

A parameter known to change at a known time (``events``: a payload picked
up or released by the same controller's gripper) is reopened to its
declared range one delay window before the change (the first command that
acts on the new plant already assumes the whole range), and the intervals
that precede the change are not used for it afterwards.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
from dataclasses import replace

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import InvalidParameter, check_positive
from ..estimation import SetMembershipEstimator, shrunk_to
from ..timing import tick_time
from ..trajectories import Trajectory
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from .base import TrackingController
from .idle import IdleWindows
from .suction import SuctionController, SuctionDesign, SuctionOptions


class EstimatingSuction(TrackingController):
    """Suction control whose declared set is the on-line set-membership estimate (module docstring).

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declaration before any measurement (the first design's).
    trajectory : Trajectory
    bandwidth : float or (n,) array
        λ (rad/s), as :class:`SuctionController`.
    period : float
        Sampling period (s).
    acceleration_max : float or (n,) array
        The estimator's bound on ``|q̈|`` inside an interval (rad/s²,
        :class:`~robosmc.estimation.SetMembershipEstimator`).
    discretisation : float, (n,) array or None
        Its bound on the midpoint rule's residual (N·m); default as there.
    shrink : float
        Redesign when a direction's half-width is at most this fraction of
        the running design's (in ``(0, 1)``; default 0.7).
    redesign_period : float
        At least this long (s) between two redesigns (default 0.1 s; the
        LKC scheme's ``T_β`` is the natural choice). A reopening event
        redesigns at once.
    events : sequence of float
        Times (s, on the tick grid) at which the ``reopen`` directions change
        (a payload picked up or released).
    reopen : str or sequence
        The directions an event reopens: label words or indices (default
        ``"payload"``).
    sampling_delay : float
        The declared delay (s) beyond the hold: a whole number of periods
        here (the estimator must know which command the actuators held).
    redesign : {"inline", "background"}
        Where a shrunk set's design is computed: in the step that asks for
        it (deterministic: what :func:`~robosmc.simulation.simulate` uses),
        or in a worker process while the running design goes on (a real-time
        loop: the step never waits for a design; the new one takes over at
        the first tick after it is finished; :meth:`close` ends the worker;
        where the worker is spawned rather than forked, the main script
        must be guarded by ``if __name__ == "__main__":``).
    learn : {"in_step", "after_write"}
        When the estimator uses the interval that ends at a tick: in that
        tick's step, before its torque (the default), or after the torque is
        written (:meth:`after_write`, which a runtime loop and the simulator call):
        the step then costs the running design's alone. What it learns acts
        one tick later (a redesign it asks for, a contradiction's fallback
        design); a contradiction found after the write still voids the
        certificate from that tick (its row is amended: ``guaranteed`` 0,
        ``declaration_contradicted`` 1, ``certificate_void`` 1). A step
        first does any learning its previous tick left undone, so the
        torques are the same whether or not :meth:`after_write` is called.
    **suction
        Every other :class:`SuctionController` argument (``surface``,
        ``gains``, ``bounds``, ``balance``, ``eta``, ``torque_limits``,
        ``horizon``, ...), given to each design; ``design`` is the
        controller's own. Each redesign tabulates the whole ``horizon``
        (its cost grows with it); past it a tick's gains are computed on
        line (:attr:`table_ticks`).

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.05, payload=0.05)
    >>> c = EstimatingSuction(unc, lkc_trajectory(), bandwidth=20.0, period=1e-3, acceleration_max=200.0)
    >>> c.step(0.0, [0.4, -0.1, 0.2], [0.0, 0.0, 0.0]).shape
    (3,)
    """

    name = "suction-estimating"

    def __init__(self, uncertainty: ModelUncertainty, trajectory: Trajectory, *, bandwidth, period: float,
                 acceleration_max, discretisation=None, shrink: float = 0.7, redesign_period: float = 0.1,
                 events=(), reopen="payload", sampling_delay: float = 0.0, redesign: str = "inline",
                 learn: str = "in_step", **suction) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter(f"uncertainty must be a ModelUncertainty, got {type(uncertainty).__name__}")
        T = check_positive("period", period)
        super().__init__(uncertainty.nominal, trajectory, (T,))
        if "design" in suction:
            raise InvalidParameter("'design' is the estimating controller's own (one design per set)")
        if not (0 < shrink < 1):
            raise InvalidParameter(f"shrink must lie in (0, 1), got {shrink!r}")
        if redesign not in ("inline", "background"):
            raise InvalidParameter(f"redesign must be 'inline' or 'background', got {redesign!r}")
        self.redesign_mode = redesign
        if learn not in ("in_step", "after_write"):
            raise InvalidParameter(f"learn must be 'in_step' or 'after_write', got {learn!r}")
        self.learn_mode = learn
        self._worker = None  # the background redesigns' process (made when first needed)
        self._reserved = 0  # the record's room each design gets (reserve)
        self._windows = IdleWindows()  # when a runtime loop may step: a build beside it keeps out (idle)
        self.shrink = float(shrink)
        self.redesign_period = check_positive("redesign_period", redesign_period)
        delay = check_positive("sampling_delay", sampling_delay, allow_zero=True)
        d = round(delay / T)
        if abs(d * T - delay) > 1e-9 * T:
            raise InvalidParameter(f"sampling_delay must be a whole number of periods ({T:g} s) for the estimator "
                                   f"to know the held torque, got {delay!r} s")
        self.delay_samples = int(d)
        self.sampling_delay = delay
        self.structural_frequency = suction.get("structural_frequency")
        self._ticks_between = max(1, int(round(self.redesign_period / T)))
        ev = np.atleast_1d(np.asarray(events, dtype=float))
        if ev.size and (np.any(~np.isfinite(ev)) or np.any(ev < 0)
                        or np.any(np.abs(ev / T - np.round(ev / T)) > 1e-9)):
            raise InvalidParameter(f"events must be times >= 0 s on the tick grid (multiples of {T:g} s), got "
                                   f"{ev.tolist()}")
        self.events = tuple(float(e) for e in np.sort(ev))
        self._event_ticks = tuple(int(round(e / T)) for e in self.events)
        self.estimator = SetMembershipEstimator(uncertainty, T, acceleration_max=acceleration_max,
                                                discretisation=discretisation)
        self._reopen = self.estimator._indices(reopen) if self.events else []
        self.uncertainty = uncertainty
        try:
            self.options = SuctionOptions(bandwidth=bandwidth, period=T, sampling_delay=delay, **suction)
        except TypeError as exc:  # a keyword SuctionController does not take
            raise InvalidParameter(f"EstimatingSuction: {exc}") from exc
        # a refusal of the declaration surfaces here (a provisional design is tried, else it is raised)
        self._first, halvings, self.first_refusal = designed(uncertainty, trajectory, self.options,
                                                             self.PROVISIONAL_HALVINGS)
        if redesign == "background":
            self._background()  # the worker starts with the controller, never in a step
            self._rehearse(halvings)
        self._first_guaranteed = halvings == 0
        self.torque_limits = self._first.torque_limits
        self.eta = self._first.eta  # every design's sliding margin η (rad/s²): the options fix it
        self._reset()

    def _reset(self) -> None:
        self.estimator.reset()
        self._first.reset()
        self._inner = self._first
        self._half = np.ones(self.estimator.lower.size)  # the running design's half-widths (in x)
        self._segments: list = []  # the designs replaced: each controller, or its signals once read (_read)
        self._s_max = np.zeros(self.n)  # max |s_i| over the run so far (every tick's, forgotten ones too)
        self._restart_from = None  # the tick of a redesign that may restart the certificate (_restart_now)
        self._pending_design = None  # (future, uncertainty, box) of a background redesign not yet taken over
        self._building = None  # its controller being built beside the loop (_Build)
        self.builds: list[tuple[int, int]] = []  # (tick a build began, tick its design took over), in order
        self._windows.release()  # no loop's tick is due: nothing holds a build back
        self._foreign: set[int] = set()  # ticks whose command was not the torque written (interrupted)
        self._last_design = 0
        self._previous = None  # (q, q̇) of the last tick
        self._blind_until = -1  # intervals starting before this tick are not used (an event's old plant)
        self._pending = list(self._event_ticks)
        self._guaranteed = self._first_guaranteed
        self.designs = [(0.0, self.estimator.lower, self.estimator.upper, self._guaranteed)]
        self.contradicted_at: float | None = None  # when the data falsified the declaration (s)
        self._unlearned = None  # (tick, t, q, q̇) of a step whose interval is not yet learnt ("after_write")
        self._fallback_due = False  # a contradiction found after the write: the next step runs the fallback
        self._shrunk = False  # "after_write": whether the box after the last update asks for a redesign

    #: a provisional design halves every half-width at most this many times
    PROVISIONAL_HALVINGS = 6

    def _design_for(self, unc: ModelUncertainty) -> tuple[SuctionController, bool]:
        """``(controller, guaranteed)``: the design for ``unc``, or a provisional one (module docstring)."""
        ctrl, halvings, _ = designed(unc, self.trajectory, self.options, self.PROVISIONAL_HALVINGS)
        if self._reserved:
            ctrl.reserve(self._reserved)
        return ctrl, halvings == 0

    @property
    def inner(self) -> SuctionController:
        """The suction controller running now (its design is the set known at its start)."""
        return self._inner

    @property
    def table_ticks(self) -> int | None:
        """The ticks the running design's table holds (:attr:`SuctionController.table_ticks`: every design's
        spans the same ``horizon``)."""
        return self._inner.table_ticks

    @property
    def off_grid_ticks(self) -> int:
        """The steps given a time off the tick grid (:meth:`SuctionController._on_grid`; carried over every
        redesign)."""
        return self._inner.off_grid_ticks

    def idle(self, start: float, stop: float) -> bool:
        """A runtime loop's next window (the contract's optional ``idle``): a design's controller built beside the
        loop (:class:`_Build`) parks from ``start`` to ``stop``, so that it never keeps the loop's step waiting
        for the interpreter (:mod:`~robosmc.controllers.idle`). Returns whether one is being built.

        Parameters
        ----------
        start, stop : float
            ``time.perf_counter`` seconds.
        """
        self._windows.declare(start, stop)
        return self._building is not None

    def interrupted(self, tick: int, kind: str) -> None:
        """What a runtime loop tells it (the contract's optional ``interrupted``): ``"interval"``, called before
        the step of ``tick``: the interval that ends there is not one period of its own commands (a dropped,
        stale or late measurement); ``"torque"``: the torque written at ``tick`` was not its command (a
        fallback, a clip). Either way the estimator does not learn from the intervals concerned: a strip built on
        a torque or an interval that did not happen could exclude the truth.

        Parameters
        ----------
        tick : int
            The loop's tick (this controller's own tick index).
        kind : {"interval", "torque"}
        """
        if kind == "interval":
            self.after_write()  # the tick before it learns first: its own interval was one period of its commands
            self._previous = None
        elif kind == "torque":
            self._foreign = {k for k in self._foreign if k >= tick - self.delay_samples - 2} | {int(tick)}
        else:
            raise InvalidParameter(f"interrupted: kind must be 'interval' or 'torque', got {kind!r}")

    def _held(self, j: int) -> np.ndarray | None:
        """The torque the actuators held over the interval that starts at tick ``j``, or ``None`` if unknown."""
        if j - self.delay_samples in self._foreign:
            return None
        tau = self._inner.held_command(j - self.delay_samples)
        if tau is None:
            return None
        return tau if self.torque_limits is None else np.clip(tau, -self.torque_limits, self.torque_limits)

    def _redesign(self, t: float, fallback: bool = False, reopened: bool = False) -> None:
        """The design for the set known now (``fallback``: the declared box, never certified). In the background
        mode a shrunk set's design is asked of the worker (:meth:`_take_over` switches to it once finished); the
        declared box's is the first design, which is at hand."""
        if self.redesign_mode == "background":
            if fallback or reopened:  # the declared set (a contradiction, or an event's reopened range)
                self._pending_design = self._building = None  # a design for an older set no longer applies
                whole = (-np.ones_like(self._half), np.ones_like(self._half))
                if self._inner is not self._first:
                    self._switch(self._first, self._first_guaranteed and not fallback, t, whole)
                else:
                    self._guaranteed = self._guaranteed and not fallback
                return
            if self._pending_design is None:  # only the box travels: the worker holds the rest from its start
                est = self.estimator
                job = self._background().submit(_design_job, est.lower, est.upper)
                self._pending_design = (job, None, (est.lower, est.upper))
            return
        if fallback:
            new, guaranteed = self._design_for(self.uncertainty)[0], False
        else:
            new, guaranteed = self._design_for(self.estimator.uncertainty_now())
        self._switch(new, guaranteed, t)

    def _background(self):
        """The worker process, started once: forked where the system can (it starts with this process's compiled
        code and imports nothing), else spawned (it then imports the main script again: guard it with
        ``if __name__ == "__main__":``)."""
        if self._worker is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self._folder = tempfile.mkdtemp(prefix="robosmc-redesigns-")
            self._worker = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context(method),
                                               initializer=_worker_context,
                                               initargs=(self.uncertainty, self.trajectory, self.options,
                                                         self._folder))
            self._worker.submit(_worker_ready).result()  # started now, not in the first step that needs it
        return self._worker

    def _take_over(self, t: float) -> None:
        """Once the worker's design is finished, its controller is built beside the loop (:class:`_Build`, a
        thread: reading the tables, the construction and its record's room, tens of ms); once built, it takes
        over (else nothing: the running design goes on)."""
        build = self._building
        if build is None:
            future, _, box = self._pending_design
            if future.done():
                self._building = _Build(self, *future.result(), box, self._windows)
                self._building.began = self.tick
            return
        built = build.result()
        if built is None:
            return
        self._pending_design = self._building = None
        self.builds.append((build.began, self.tick))
        self._switch(built, build.halvings == 0, t, build.box)

    def wait_for_redesign(self) -> None:
        """Until the background redesign asked for, if any, is designed by the worker, and its controller built if
        a step has begun building it: called after every step, each design is taken over two steps after it was
        asked for (the first begins the build, the second takes it over), as a batch run or a test wants; a
        real-time loop never calls it."""
        if self._pending_design is not None:
            self._pending_design[0].result()
        if self._building is not None:
            self._windows.release()  # the caller waits: the build need not keep out of a tick
            self._building.wait()

    def _finished(self, path: str, halvings: int, box) -> SuctionController:
        """The controller of a worker's finished design (:func:`_design_job`): its tables read from ``path`` (in
        this process: never through the worker's pipe), its set the declaration shrunk to ``box`` (the same
        function of the box as in the worker), halved ``halvings`` times, its record's room reserved."""
        design = SuctionDesign.mapped(path)
        shutil.rmtree(path)
        unc = shrunk_to(self.uncertainty, *box)
        used = unc if halvings == 0 else replace(unc, weights=unc.weights * 0.5 ** halvings)
        ctrl = SuctionController.from_options(used, self.trajectory, self.options, design=design)
        if self._reserved:
            ctrl.reserve(self._reserved)
        return ctrl

    def _rehearse(self, halvings: int) -> None:
        """The take-over's path run once at the start, on throwaway controllers of the first design (saved and
        read back as a worker's would be): the compiled functions it calls first (field getters, the layers'
        copy: about 20 loaded from Numba's cache, 0.2 s) are loaded now, never in the step that takes a design
        over. Nothing of this controller's state is touched."""
        box = (self.estimator.lower, self.estimator.upper)
        path = os.path.join(self._folder, "rehearsal")

        def built() -> SuctionController:
            self._first.design.write(path)
            return self._finished(path, halvings, box)

        donor, spare = built(), built()
        q, qd, _ = self.trajectory.evaluate(0.0)
        donor.reserve(2)
        spare.reserve(2)
        donor.step(0.0, q, qd)
        spare.continue_from(donor, restart=np.maximum(1.5 * np.abs(donor.latest("s")), 1e-12), keep_record=True)
        spare.step(self.periods[0], q, qd)
        spare.signals(), donor.signals(), spare.latest("s"), donor.held_command(0), spare.held_command(1)

    def close(self) -> None:
        """End the background worker (a background redesign asked for later starts a new one)."""
        if self._worker is not None:
            self._worker.shutdown(wait=False, cancel_futures=True)
            self._worker = None
            shutil.rmtree(self._folder, ignore_errors=True)

    def _switch(self, new: SuctionController, guaranteed: bool, t: float, box=None) -> None:
        """``new`` takes over the running design's state (:meth:`SuctionController.continue_from`), recording
        into its own room; ``old`` keeps its rows, read only when the signals are (a segment). ``box``: the
        ``(lower, upper)`` ``new`` was designed for (default the estimate now)."""
        lower, upper = box if box is not None else (self.estimator.lower, self.estimator.upper)
        old = self._inner
        # a design that runs again (the first) has its earlier rows read now, before its room is emptied
        self._segments = [self._read(seg) if seg is new else seg for seg in self._segments]
        restart = None
        if guaranteed and not self._guaranteed:  # the certificate starts again: |s| <= Φ over the whole past
            restart = np.maximum(1.5 * self._s_max, 1e-12)
        new.continue_from(old, restart=restart, keep_record=True)
        self._restart_from = self.tick if restart is not None else None
        self._segments.append(old)
        self._inner, self._guaranteed = new, guaranteed
        self._half = 0.5 * (upper - lower)
        self._last_design = self.tick
        self.designs.append((t, lower, upper, guaranteed))

    @staticmethod
    def _read(segment) -> dict:
        """A replaced design's signals: its controller's rows until then, or the signals already read."""
        return segment if isinstance(segment, dict) else segment.signals()

    def reserve(self, ticks: int) -> None:
        """Room for ``ticks`` ticks of signals: its own, the running design's and every later one's."""
        super().reserve(ticks)
        self._reserved = int(ticks)
        self._inner.reserve(ticks)

    def forget(self) -> None:
        """Drop the recorded signals (this controller's and its designs'). A certificate restart's premise, the
        largest ``|s|`` so far, is kept tick by tick (:meth:`_kept`), and the restart itself is decided
        tick by tick (:meth:`_restart_now`), so a drop loses neither. A pending :meth:`after_write` is done first
        (its row is completed before it is dropped)."""
        self.after_write()
        self._segments = []
        self._inner.forget()
        super().forget()

    def _learnt(self, k: int, q: np.ndarray, qd: np.ndarray) -> bool:
        """The interval from tick ``k - 1`` to ``k`` into the estimator (unless it may not be used: a
        contradiction, an interruption, an event's old plant, a torque not its own); whether its data contradict
        the declared set. ``(q, q̇)`` becomes the next interval's start."""
        found = False
        if self.contradicted_at is None and self._previous is not None and k - 1 >= self._blind_until:
            tau = self._held(k - 1)
            if tau is not None:
                est = self.estimator
                before = est.contradictions
                est.update(*self._previous, q, qd, tau)
                found = est.contradictions > before
        self._previous = (q, qd)
        return found

    def after_write(self) -> None:
        """``learn="after_write"``: the last step's interval into the estimator, after its torque was written
        (the contract's optional ``after_write``). It completes the step's row of signals: the box after the update
        (``estimate_lower``, ``estimate_upper``) and, where the data contradict the declared set, the certificate
        void from that tick (the step's ``guaranteed`` amended to 0, ``declaration_contradicted`` to 1); the
        next step then runs the declared box's provisional design, as ``"in_step"`` does at the contradicting tick
        itself. It also keeps ``max |s|`` and whether the box asks for a redesign, for the next step. Nothing to
        do in ``"in_step"`` or when it was done already. Until it runs, ``latest`` gives the tick before's box."""
        pending, self._unlearned = self._unlearned, None
        if pending is None:
            return
        k, t, q, qd = pending
        est = self.estimator
        if self._learnt(k, q, qd):
            self.contradicted_at = float(t)
            est.reset()
            self._fallback_due = True
            for name, value in (("declaration_contradicted", 1.0), ("guaranteed", 0.0),
                                ("certificate_restart", 0.0)):
                self.log.amend(name, [value])
        self._kept()
        self._shrunk = self._box_shrunk()  # for the next step

    def _step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        k = self.tick
        if t != k * self.periods[0]:  # a clock that adds the period: the tick's own time, as its design takes it
            on = tick_time(t, k, self.periods[0])
            t = t if on is None else on
        if self._unlearned is not None:  # the tick before was not followed by after_write(): it learns now
            self.after_write()
        if self.learn_mode == "after_write":
            self._unlearned = (k, t, q.copy(), qd.copy())  # copies: a driver's buffer may change after the write
            if self._fallback_due:  # the data of the tick before contradicted the declared set
                self._fallback_due = False
                self._redesign(t, fallback=True)
                return self._advance_inner(t, q, qd, True)
        elif self._learnt(k, q.copy(), qd.copy()):
            return self._contradicted(t, q, qd)
        if self.contradicted_at is not None:
            return self._advance_inner(t, q, qd, False)
        redesign = reopened = False
        # an event at tick e: the command of tick e - d is the first to act on the changed plant
        while self._pending and k >= self._pending[0] - self.delay_samples:
            e = self._pending.pop(0)
            self.estimator.reopen(self._reopen)
            self._blind_until = e
            redesign = reopened = True
        if self._pending_design is not None and not reopened:  # a background design finished: it takes over
            self._take_over(t)
            redesign = self._pending_design is None and self._last_design == k
        if not redesign and self._pending_design is None and k - self._last_design >= self._ticks_between:
            # "after_write": whether the box asks for it was found after the last write
            redesign = self._shrunk if self.learn_mode == "after_write" else self._box_shrunk()
            if redesign:
                self._redesign(t)
                redesign = self._last_design == k  # in the background: asked for, not yet running
        elif reopened:
            self._redesign(t, reopened=True)
        return self._advance_inner(t, q, qd, redesign)

    def rehearse(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        """The next tick's estimator update and the running design's step at ``(t, q, q̇)``, computed and dropped
        (the contract's optional ``rehearse``; :meth:`SuctionController.rehearse`): the update on the last
        interval's start and ``(q, q̇)``, on copies of the box (:meth:`~robosmc.estimation.SetMembershipEstimator.
        rehearse`; with ``learn="after_write"`` the update is not part of the step, and only the running design's
        tick is rehearsed). Nothing of this controller changes: no tick, no record, no redesign asked or taken
        over."""
        if self.learn_mode == "in_step" and self.contradicted_at is None and self._previous is not None:
            tau = self._held(self.tick - 1)
            if tau is not None:
                self.estimator.rehearse(*self._previous, q, qd, tau)
        self._inner.rehearse(t, q, qd)

    def _advance_inner(self, t: float, q: np.ndarray, qd: np.ndarray, redesign: bool) -> np.ndarray:
        """The running design's tick, and this controller's own row of signals (``"after_write"``: the box and
        ``max |s|`` are kept by :meth:`after_write`, after the write)."""
        tau = self._inner.advance(t, q, qd)
        log = self.log
        if self.learn_mode == "in_step":
            self._kept()
        log.record_scalar("certificate_restart", float(self._restart_now()))
        log.record_scalar("redesign", float(redesign))
        log.record_scalar("guaranteed", float(self._guaranteed))
        log.record_scalar("declaration_contradicted", float(self.contradicted_at is not None))
        return tau

    def _box_shrunk(self) -> bool:
        """Whether the box has shrunk enough to ask for a redesign: some half-width at most ``shrink`` times the
        running design's."""
        est = self.estimator
        return bool(np.any(0.5 * (est._hi - est._lo) <= self.shrink * self._half))

    def _kept(self) -> None:
        """What a tick keeps once its interval is learnt: ``max |s|`` (a restart's premise, :meth:`_switch`) and
        the box's row."""
        np.maximum(self._s_max, np.abs(self._inner.latest("s")), out=self._s_max)
        self.log.record("estimate_lower", self.estimator._lo)  # record copies
        self.log.record("estimate_upper", self.estimator._hi)

    def _contradicted(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """A strip the declared set cannot satisfy: the declaration (or a premise of the estimator:
        ``acceleration_max``, the friction and disturbance bounds, an exact plant) is falsified by the data. From
        this tick on nothing is certified (``declaration_contradicted``, ``guaranteed`` 0: the run's certificate
        is void to its end, never restarted), the estimate is dropped (a box the data contradict may exclude the
        truth) and the controller runs a provisional design of the declared box, never a collapsed set."""
        self.contradicted_at = float(t)
        self.estimator.reset()
        self._redesign(t, fallback=True)
        return self._advance_inner(t, q, qd, True)

    def latest(self, name: str):
        """The last tick's ``name``: its own record, else the running design's; ``certificate_void`` is 1 while a
        provisional design runs (as :meth:`signals` marks it)."""
        own = super().latest(name)
        if own is not None:
            return own
        value = self._inner.latest(name)
        if name == "certificate_void" and value is not None:
            guaranteed = self.log.last("guaranteed")  # amended after the write where the data contradict the set
            if not self._guaranteed or (guaranteed is not None and guaranteed[0] == 0):
                return np.ones_like(value)
        return value

    def signals(self) -> dict[str, np.ndarray]:
        """The running designs' signals end to end (every :class:`SuctionController` signal), with
        ``estimate_lower``/``estimate_upper`` (the box in ``x`` after each tick's update), ``redesign``,
        ``guaranteed`` (0 where a provisional design ran: ``certificate_void`` is 1 there) and
        ``certificate_restart`` (1 where the first certified design after a provisional one begins a new
        certificate, :meth:`_restart_now`; :func:`~robosmc.simulation.certified.certified_ticks`). A pending
        :meth:`after_write` is done first. ``certificate_void`` is 1 at every tick whose ``guaranteed`` is 0,
        tick by tick: a design that was certified until the data contradicted the declaration (whose provisional
        design may be that same first design, running on) keeps its certified ticks before that."""
        self.after_write()
        parts = [self._read(seg) for seg in self._segments] + [self._inner.signals()]
        keys = set(parts[0]).intersection(*parts[1:])
        out = {key: np.concatenate([p[key] for p in parts]) for key in keys}
        own = super().signals()
        void, guaranteed = out.get("certificate_void"), own.get("guaranteed")
        if void is not None:
            rows = 0 if guaranteed is None else guaranteed.shape[0]
            if rows != void.shape[0]:  # never: one row of each per tick
                raise RuntimeError(f"the estimating controller's record is misaligned: {void.shape[0]} rows of "
                                   f"its designs against {rows} of its own")
            void[guaranteed[:, 0] == 0] = 1.0
        return {**out, **own}

    def _restart_now(self) -> bool:
        """Whether the certificate begins again at this tick (recorded as ``certificate_restart``, tick by tick,
        so a live monitor reads it as it happens). After a provisional design the first accepted one restarts it
        (:meth:`_redesign`: Φ raised to cover every ``|s|`` so far, the filter in steady state for it), at the
        first tick ``k`` at least ``w`` ticks after that redesign (the hold and the delay: before, the commands
        acting are the old design's) at which no premise failed (the delay premise settles as the new design's
        commands do), provided the measured ``|s| <= Φ`` held at every tick from the redesign to ``k``: the
        restart's own premise, checked on the data. A redesign from one certified set to the next continues the
        same certificate (Φ and the filter carried over): no restart."""
        r = self._restart_from
        if r is None:
            return False
        inner = self._inner
        s, phi, void = inner.latest("s"), inner.latest("Phi"), inner.latest("certificate_void")
        if not self._guaranteed or np.any(np.abs(s) > phi * (1 + 1e-9)):
            self._restart_from = None  # its premise failed before it was proven: no restart from this redesign
            return False
        if self.tick >= r + 1 + self.delay_samples and not np.any(void > 0):
            self._restart_from = None
            return True
        return False

    def describe(self) -> dict:
        return {**self._first.describe(), "name": self.name, "estimator": self.estimator.describe(),
                "shrink": self.shrink, "redesign_period": self.redesign_period, "events": list(self.events),
                "redesign": self.redesign_mode, "learn": self.learn_mode,
                "redesigns": len(self.designs) - 1, "first_refusal": self.first_refusal,
                "contradicted_at": self.contradicted_at,
                "designs": [{"t": t, "lower": lo.tolist(), "upper": hi.tolist(), "guaranteed": g}
                            for t, lo, hi, g in self.designs]}


def designed(unc: ModelUncertainty, trajectory: Trajectory, options: SuctionOptions,
             halvings: int = EstimatingSuction.PROVISIONAL_HALVINGS) -> tuple[SuctionController, int, str | None]:
    """``(controller, halvings, refusal)``: the suction design for ``unc`` (``halvings`` 0), else the provisional
    one of its centre with every half-width halved ``halvings`` times (at most the given number; ``refusal``: why
    ``unc`` itself was refused), else :class:`UncertaintyTooLarge`."""
    try:
        return SuctionController.from_options(unc, trajectory, options), 0, None
    except UncertaintyTooLarge as exc:
        refusal = str(exc)
    last = None
    for j in range(1, halvings + 1):
        try:
            return SuctionController.from_options(replace(unc, weights=unc.weights * 0.5 ** j), trajectory,
                                                  options), j, refusal
        except UncertaintyTooLarge as exc:
            last = exc
    # what is left at the centre is what the halvings do not shrink (friction, disturbance, the hold and delay at
    # this λ): that design's own refusal says what would work
    raise UncertaintyTooLarge(f"{refusal}; not even the set's centre with every half-width divided by "
                              f"{2 ** halvings} certifies, so no provisional design either; that design's own "
                              f"refusal: {last}", term="provisional")


#: a background worker's own context (its process only: :func:`_worker_context` sets it when the worker starts)
_WORKER: dict = {}


def _worker_context(declared: ModelUncertainty, trajectory: Trajectory, options: SuctionOptions,
                    folder: str) -> None:
    """The worker's start: what every design needs but the box (forked, nothing is pickled), and where its
    designs go. It yields the cores to the loop: one BLAS thread (OpenBLAS starts one per core: a third runnable
    thread on a 2-core machine takes the loop's core for a scheduler slice, milliseconds) and the lowest
    scheduling priority: ``SCHED_IDLE`` where the system has it (Linux: it runs only on a core nothing else
    wants, and gives it up at once, so it never holds up the thread that builds its designs' controllers
    while that thread holds the interpreter), else ``os.nice(19)``."""
    _WORKER.update(declared=declared, trajectory=trajectory, options=options, folder=folder, count=0,
                   threads=threadpool_limits(limits=1, user_api="blas"))
    if hasattr(os, "nice"):
        os.nice(19)
    if hasattr(os, "SCHED_IDLE"):
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except OSError:  # a system that refuses it: nice 19 stays
            pass


def _worker_ready() -> bool:
    """The worker's first job: it has started (and holds its context)."""
    return bool(_WORKER)


def _design_job(lower: np.ndarray, upper: np.ndarray):
    """A background redesign, in the worker: ``(path, halvings)``, the folder of the
    :class:`~robosmc.controllers.suction.SuctionDesign` for the declaration shrunk to the box
    (:func:`~robosmc.estimation.shrunk_to`; :meth:`~robosmc.controllers.suction.SuctionDesign.write`). The
    tables (megabytes) go through files that the loop's process maps (:class:`_Build`), not back through the
    pool's pipe, which a thread of the loop's process would read and unpickle while the loop runs; the
    controller, whose compiled state does not pickle, does not travel."""
    unc = shrunk_to(_WORKER["declared"], lower, upper)
    ctrl, halvings, _ = designed(unc, _WORKER["trajectory"], _WORKER["options"])
    _WORKER["count"] += 1
    path = os.path.join(_WORKER["folder"], f"design-{os.getpid()}-{_WORKER['count']}")
    ctrl.design.write(path)
    return path, halvings


class _Build:
    """A finished background design's controller, built in a thread of this process beside the running loop
    (:meth:`EstimatingSuction._finished`): the step only asks whether it is done. The thread runs in the windows
    a runtime loop leaves idle and parks in the others (``windows``, :mod:`~robosmc.controllers.idle`): beside a
    tick it would keep the loop's thread waiting for the interpreter for milliseconds."""

    def __init__(self, owner: EstimatingSuction, path: str, halvings: int, box, windows: IdleWindows) -> None:
        self.halvings, self.box = int(halvings), box
        self.began = -1  # the tick the build began (set by the step that began it)
        self._windows = windows
        self._built: list = []
        self._thread = threading.Thread(target=self._run, args=(owner, path), daemon=True,
                                        name="robosmc-take-over")
        self._thread.start()

    def _run(self, owner: EstimatingSuction, path: str) -> None:
        try:
            self._built.append(self._windows.run(owner._finished, path, self.halvings, self.box))
        except BaseException as exc:  # raised in the step that asks (never lost in the thread)
            self._built.append(exc)

    def wait(self) -> None:
        """Until the build has finished (a test's or a batch run's pace; a loop never waits)."""
        self._thread.join()

    def result(self) -> SuctionController | None:
        """The built controller, ``None`` while it is being built; an error of the build is raised here."""
        if not self._built:
            return None
        built = self._built[0]
        if isinstance(built, BaseException):
            raise built
        return built
