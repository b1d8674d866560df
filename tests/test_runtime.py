"""The runtime loop (issue 27, item 1 in part): on a simulated plant it writes simulate's torques bit for bit; each
fault gets the fallback within the tick, flagged and counted, never a NaN torque; memory is bounded and nothing is
lost."""

from __future__ import annotations

import gc
import sys

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.runtime import FLAGS, ControlLoop, SafetyLimits
from robosmc.simulation import Plant, SimulatedIO, certified_ticks, simulate
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

ARM, MOTION = load("lkc3"), lkc_trajectory()
TRUE = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=0.02).apply(ARM)


def suction(delay=0.0):
    return SuctionController(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=1e-3,
                             sampling_delay=delay)


def io(plant, **kw):
    q0, qd0, _ = MOTION.evaluate(0.0)
    return SimulatedIO(plant, 1e-3, q0, qd0, **kw)


def estimating_after_write():
    """An estimating controller that learns after the write (its update in ``after_write()``), a 1-ms delay."""
    from robosmc.controllers import EstimatingSuction

    return EstimatingSuction(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=1e-3,
                             sampling_delay=1e-3, acceleration_max=200.0, learn="after_write",
                             redesign_period=0.05)


@pytest.mark.parametrize("make", [lambda: suction(1e-3),
                                  lambda: ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3),
                                  estimating_after_write])
def test_on_a_simulated_plant_the_loop_writes_simulates_torques_bit_for_bit(make):
    plant = Plant(TRUE, viscous_friction=0.01, delay_samples=1, position_noise=1e-5)
    ref = simulate(plant, make(), MOTION, duration=0.3, seed=7)
    loop = ControlLoop(make(), io(plant, seed=7))
    assert loop.run(300) == 300
    rec = loop.recorder.arrays()
    np.testing.assert_array_equal(rec["tau"], ref.tau)
    np.testing.assert_array_equal(rec["t"], ref.t)
    uncertified = rec["flags"] & FLAGS["uncertified"] > 0
    assert np.all(rec["flags"] & ~FLAGS["uncertified"] == 0)  # no fault, nothing but the certificate's state
    mask = certified_ticks(ref)
    if mask is not None:  # the live certificate is the run's, tick for tick (the delay premise settling: 2-4)
        np.testing.assert_array_equal(~uncertified, mask)
        assert uncertified.sum() == 3
    bound = loop.controller.signals().get("precision_bound")
    if bound is not None:
        np.testing.assert_array_equal(bound, ref.signals["precision_bound"])
    for name in ("estimate_lower", "estimate_upper", "guaranteed"):  # the rows after_write() amends: the same too
        if name in ref.signals:
            np.testing.assert_array_equal(loop.controller.signals()[name], ref.signals[name], err_msg=name)


class Faulty:
    """A plant I/O that misbehaves at chosen reads: NaN, a repeated stamp (stale), a position far off."""

    def __init__(self, inner, nan=(), repeat=(), far=()):
        self.inner, self.nan, self.repeat, self.far, self.reads = inner, set(nan), set(repeat), set(far), 0
        self.written = []
        self._last = None

    def read(self):
        k = self.reads
        self.reads += 1
        t, q, qd = self.inner.read()
        if k in self.repeat and self._last is not None:
            return self._last
        self._last = (t, q, qd)
        if k in self.nan:
            return t, np.full_like(q, np.nan), qd
        if k in self.far:
            return t, q + 10.0, qd
        return t, q, qd

    def write(self, tau):
        self.written.append(np.array(tau))
        self.inner.write(tau)


def test_each_fault_gets_the_fallback_in_the_same_tick_flagged_and_nothing_is_a_nan():
    plant = Plant(TRUE)
    faulty = Faulty(io(plant), nan=(50,), repeat=range(100, 104), far=(150,))
    limits = SafetyLimits(position=([-3.0] * 3, [3.0] * 3), stale_after=3)
    loop = ControlLoop(suction(), faulty, limits=limits, fallback="hold")
    loop.run(200)
    flags = loop.recorder.arrays()["flags"]
    assert flags[50] & FLAGS["non_finite"] and flags[50] & FLAGS["fallback"]
    np.testing.assert_array_equal(faulty.written[50], faulty.written[49])  # held: the last torque written
    assert all(flags[k] & FLAGS["stale"] for k in (103,)) and not flags[101] & FLAGS["stale"]  # 3 repeats: stale
    assert flags[150] & FLAGS["position"]
    assert all(np.all(np.isfinite(w)) for w in faulty.written)
    assert loop.counts["fallback"] == int(np.count_nonzero(flags & FLAGS["fallback"])) >= 3
    assert loop.controller.tick == 200  # the controller's own clock kept up through the faults


def test_the_watchdog_replaces_a_late_step_and_the_limits_clip():
    class Slow(ComputedTorque):
        def _step(self, t, q, qd):
            if self.tick == 20:
                import time
                time.sleep(0.01)
            return super()._step(t, q, qd)

    loop = ControlLoop(Slow(ARM, MOTION, bandwidth=20.0, period=1e-3), io(Plant(TRUE)), budget=0.005,
                       fallback="zero", limits=SafetyLimits(torque=0.5, torque_rate=2000.0))
    loop.run(40)
    rec = loop.recorder.arrays()
    assert rec["flags"][20] & FLAGS["watchdog"] and np.all(rec["tau"][20] == 0.0)
    assert np.all(np.abs(rec["tau"]) <= 0.5) and loop.counts["torque_clipped"] > 0
    assert np.all(np.abs(np.diff(rec["tau"], axis=0)) <= 2000.0 * 1e-3 + 1e-12)


class Stalling(ComputedTorque):
    """Computed torque whose step at tick 20 takes 50 ms: waiting (the interpreter given up) or spinning in
    Python (kept, but handed over at each switch interval); it notes when that step returned."""

    def __init__(self, *a, spin=False, **kw):
        super().__init__(*a, **kw)
        self.spin, self.returned = spin, None

    def _step(self, t, q, qd):
        import time

        if self.tick == 20:
            end = time.perf_counter() + 0.05
            if self.spin:
                while time.perf_counter() < end:
                    pass
            else:
                time.sleep(0.05)
            out = super()._step(t, q, qd)
            self.returned = time.perf_counter()
            return out
        return super()._step(t, q, qd)


class Timed:
    """A plant I/O that notes when each torque was written."""

    def __init__(self, inner, fail_at=None):
        self.inner, self.writes, self.fail_at = inner, [], fail_at

    def read(self):
        return self.inner.read()

    def write(self, tau):
        import time

        if self.fail_at is not None and len(self.writes) == self.fail_at:
            raise OSError("the driver refused the write")
        self.writes.append((time.perf_counter(), np.array(tau)))
        self.inner.write(tau)


@pytest.mark.parametrize("where", ["main", "thread"])
@pytest.mark.parametrize("spin", [False, True])
def test_a_preempting_watchdog_writes_the_fallback_while_the_late_step_still_runs(spin, where):
    """``preempt=True``: at the budget (2 ms) after tick 20's step began, the watchdog (the main thread's timer
    signal, or another thread's: the loop run in a thread of its own) writes the fallback (zero, clipped) while
    that 50-ms step still runs, a sleeping one or one spinning in Python (inside ``realtime()``, whose 100-µs
    switch interval hands the interpreter over); the late command is never written (one write per tick), the
    tick is flagged and counted, and the loop runs on. Without ``preempt`` the fallback is written only after
    the step returned (what it did before)."""
    import threading

    from robosmc.watchdog import AlarmWatchdog, Watchdog

    def run(preempt):
        ctrl = Stalling(ARM, MOTION, bandwidth=20.0, period=1e-3, spin=spin)
        plant = Timed(io(Plant(TRUE)))
        loop = ControlLoop(ctrl, plant, budget=0.002, fallback="zero", preempt=preempt,
                           limits=SafetyLimits(torque=50.0))

        def go():
            with loop.realtime():
                assert loop.run(40) == 40
            kinds.append(type(loop._watchdog))
            loop.close()

        if where == "main":
            go()
        else:
            worker = threading.Thread(target=go)
            worker.start()
            worker.join()
        return loop, ctrl, plant

    kinds = []
    loop, ctrl, plant = run(True)
    assert kinds == [AlarmWatchdog if where == "main" else Watchdog]
    assert len(plant.writes) == 40  # one torque per tick: the late command is not written after the fallback
    when, tau = plant.writes[20]
    assert when < ctrl.returned and np.all(tau == 0.0)  # written while the step still ran
    rec = loop.recorder.arrays()
    assert rec["flags"][20] & FLAGS["watchdog"] and rec["flags"][20] & FLAGS["fallback"]
    assert np.all(rec["tau"][20] == 0.0) and np.all(np.isfinite(rec["tau_controller"][20]))  # its command: kept
    tripped = rec["flags"] & FLAGS["watchdog"] > 0  # tick 20, and any other step over 2 ms on a busy machine
    assert loop.counts["watchdog"] == int(tripped.sum()) and np.all(rec["tau"][tripped] == 0.0)
    loop, ctrl, plant = run(False)
    assert len(plant.writes) == 40 and plant.writes[20][0] > ctrl.returned  # after the step: late


def test_preempt_needs_a_budget_and_an_error_in_the_watchdogs_write_reaches_the_loop():
    with pytest.raises(InvalidParameter, match="preempt.*budget"):
        ControlLoop(ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3), io(Plant(TRUE)), preempt=True)
    plant = Timed(io(Plant(TRUE)), fail_at=20)  # the driver fails at the watchdog's write
    loop = ControlLoop(Stalling(ARM, MOTION, bandwidth=20.0, period=1e-3), plant, budget=0.002, preempt=True)
    loop.run(20)
    with pytest.raises(OSError, match="refused the write"):
        loop.tick()
    loop.close()


class Overconfident(ComputedTorque):
    """Computed torque that claims a 20-µrad certificate at every tick and never voids it: a wrong claim the live
    monitor must catch as it happens."""

    def _step(self, t, q, qd):
        self.log.record("precision_bound", np.full(3, 2e-5))
        return super()._step(t, q, qd)


def test_the_monitor_calls_back_at_a_certified_tick_over_its_bound_and_can_stop():
    seen = []
    loop = ControlLoop(Overconfident(ARM, MOTION, bandwidth=20.0, period=1e-3), io(Plant(TRUE)),
                       on_violation=lambda lp, v: seen.append((v.t, np.abs(v.error) - v.bound)) or "stop")
    done = loop.run(2000)
    assert len(seen) == 1 and done < 2000 and loop.stopped
    t, over = seen[0]
    assert np.max(over) > 0 and t == pytest.approx((done - 1) * 1e-3)
    assert loop.recorder.arrays()["flags"][-1] & FLAGS["violation"] and loop.counts["violation"] == 1
    with pytest.raises(Exception, match="stopped by its monitor"):
        loop.tick()
    # "fallback": the loop goes on, every later tick on the fallback torque
    loop = ControlLoop(Overconfident(ARM, MOTION, bandwidth=20.0, period=1e-3), io(Plant(TRUE)), fallback="zero",
                       on_violation=lambda lp, v: "fallback")
    loop.run(400)
    flags = loop.recorder.arrays()["flags"]
    first = int(np.argmax(flags & FLAGS["violation"]))
    assert np.all(flags[first + 1:] & FLAGS["fallback"]) and not np.any(flags[:first + 1] & FLAGS["fallback"])


@pytest.mark.parametrize("payload, faults", [(2.0, {}), (0.02, {"nan": (50,), "repeat": range(100, 104)}),
                                             (0.02, {"far": (120,)})])
def test_the_live_certificate_is_the_runs_tick_for_tick_and_flags_exactly_its_violations(payload, faults):
    """The live monitor follows certified_ticks' rule as it runs: the ticks it holds certified are the ones the
    run's metrics count, on a plant far outside the declared set (2 kg against 0-0.05 kg: voided, never proven
    again), one inside it with faults (NaN, stale; a reading far off: void, then proven again);
    it calls back once per break, saying why, and flags as violations exactly the certified ticks over their
    bound (the run's violations_while_valid)."""
    plant = Plant(Perturbation.uniform(3, payload=payload).apply(ARM))
    events = []
    limits = SafetyLimits(position=([-3.0] * 3, [3.0] * 3))
    loop = ControlLoop(suction(), Faulty(io(plant), **faults), limits=limits,
                       on_violation=lambda lp, v: events.append(v) or "continue")
    loop.run(500)
    run, flags = loop.result(), loop.recorder.arrays()["flags"]
    mask = certified_ticks(run)
    np.testing.assert_array_equal(flags & FLAGS["uncertified"] == 0, mask)
    over = np.any(np.abs(run.e) > run.signals["precision_bound"], axis=1)
    np.testing.assert_array_equal(flags & FLAGS["violation"] > 0, mask & over)
    voids = [v for v in events if v.kind == "certificate_void"]
    breaks = np.flatnonzero(mask[:-1] & ~mask[1:]) + 1
    assert [round(v.t / 1e-3) for v in voids] == breaks.tolist() and all(v.reason for v in voids)
    reasons = " ".join(v.reason for v in voids)
    if payload == 2.0:  # outside the set: voided by the controller's own marks, never proven again
        assert not mask[-1] and "the controller marked it void" in reasons
    elif faults.get("nan"):  # inside the set: the NaN and the repeated reads void it, and it is proven again
        # (a repeat is a period old at once: void from the first, 'old'; stale from the stale_after-th)
        assert mask[-1] and "non_finite" in reasons and "old" in reasons
        assert np.all(flags[100:104] & FLAGS["old"]) and np.all(flags[102:104] & FLAGS["stale"])
    else:
        assert mask[-1] and "position" in reasons


def test_memory_is_bounded_and_every_tick_is_in_a_chunk(tmp_path):
    loop = ControlLoop(ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3), io(Plant(TRUE)), capacity=64,
                       folder=tmp_path)
    loop.run(300)
    chunks = [np.load(p) for p in loop.recorder.chunks]
    t = np.concatenate([c["t"] for c in chunks] + [loop.recorder.arrays()["t"]])
    assert len(chunks) == 4 and loop.recorder.size == 300 - 4 * 64
    np.testing.assert_array_equal(t, np.arange(300) * 1e-3)  # every tick once, in order


def test_the_controllers_own_signals_are_bounded_too_and_the_chunks_hold_the_whole_run(tmp_path):
    """At capacity 64 the controller keeps at most 64 ticks of signals as well; the chunks read back are simulate's
    run: the same torques, the same precision bound at every one of the 300 ticks, the same metrics."""
    from robosmc.runtime import read_record
    from robosmc.simulation import metrics

    plant = Plant(TRUE, viscous_friction=0.01)
    ref = simulate(plant, suction(), MOTION, duration=0.3, seed=3)
    loop = ControlLoop(suction(), io(plant, seed=3), capacity=64, folder=tmp_path)
    kept = []
    for _ in range(300):
        loop.tick()
        kept.append(loop.controller.signals()["s"].shape[0])
    assert max(kept) == 64 and kept[-1] == 300 - 4 * 64
    loop.flush()
    run = read_record(tmp_path, MOTION)
    np.testing.assert_array_equal(run.tau, ref.tau)
    np.testing.assert_array_equal(run.signals["precision_bound"], ref.signals["precision_bound"])
    assert metrics(run, settle_time=0.1).to_dict() == metrics(ref, settle_time=0.1).to_dict()


@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_an_estimating_controller_that_forgets_its_signals_steps_as_one_that_keeps_them(tmp_path, learn):
    """forget() drops records, never state: the estimating controller (its estimator, its redesigns, the restart's
    max |s|) gives the same torques at capacity 50 as with everything kept, and the chunks hold every bound."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.runtime import read_record

    def make():
        return EstimatingSuction(ModelUncertainty.links(ARM, 0.3, payload=0.3), MOTION, bandwidth=20.0,
                                 period=1e-3, acceleration_max=200.0, redesign_period=0.05, learn=learn)

    whole, bounded = ControlLoop(make(), io(Plant(TRUE))), ControlLoop(make(), io(Plant(TRUE)), capacity=50,
                                                                       folder=tmp_path)
    whole.run(250)
    bounded.run(250)
    bounded.flush()
    assert len(whole.controller.designs) > 1  # it redesigned: the forgotten ticks fed a redesign
    run = read_record(tmp_path, MOTION)
    np.testing.assert_array_equal(run.tau, whole.recorder.arrays()["tau_controller"])
    np.testing.assert_array_equal(run.signals["precision_bound"], whole.controller.signals()["precision_bound"])
    np.testing.assert_array_equal(run.signals["estimate_upper"], whole.controller.signals()["estimate_upper"])


def test_the_loop_gives_the_plant_exactly_the_declared_delay_and_refuses_a_slower_plant():
    """A controller that declares 2 ms on a plant with none: the loop holds each torque 2 ticks, which is
    simulate's run on a plant with the 2-tick delay, bit for bit. A plant slower than declared is refused, naming
    what to declare; declaring it works (the loop then adds nothing)."""
    slow = Plant(TRUE, delay_samples=2)
    ref = simulate(slow, suction(2e-3), MOTION, duration=0.2, seed=1)
    loop = ControlLoop(suction(2e-3), io(Plant(TRUE), seed=1), initial_torque=slow.initial_torque)
    assert loop.hold_ticks == 2
    loop.run(200)
    np.testing.assert_array_equal(loop.recorder.arrays()["tau_controller"], ref.tau)
    np.testing.assert_array_equal(loop.controller.signals()["precision_bound"], ref.signals["precision_bound"])
    with pytest.raises(InvalidParameter, match=r"sampling_delay >= 0.002"):
        ControlLoop(suction(1e-3), io(slow))
    assert ControlLoop(suction(2e-3), io(slow)).hold_ticks == 0
    assert ControlLoop(ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3), io(slow)).hold_ticks == 0


def test_realtime_pacing_counts_deadline_misses_on_a_fake_clock():
    now = [0.0]
    slept = []

    def clock():
        return now[0]

    def sleep(dt):
        slept.append(dt)
        now[0] += dt

    inside = []  # (collector on, switch interval) seen by each step

    class Tick(ComputedTorque):
        def _step(self, t, q, qd):
            inside.append((gc.isenabled(), sys.getswitchinterval()))
            now[0] += 0.0015 if self.tick == 3 else 0.0002  # tick 3 takes 1.5 ms of a 1-ms period
            return super()._step(t, q, qd)

    loop = ControlLoop(Tick(ARM, MOTION, bandwidth=20.0, period=1e-3), io(Plant(TRUE)))
    before = (gc.isenabled(), sys.getswitchinterval())
    out = loop.run_realtime(6, clock=clock, sleep=sleep)
    # tick 3 starts on time at 3 ms and ends at 4.5 ms: 0.5 ms past its deadline
    assert out["ticks"] == 6 and out["deadline_misses"] == 1 and out["late_max"] == pytest.approx(0.0005)
    # the collector off and a short switch interval in every step, both given back after
    # (the interpreter keeps the interval in whole µs: 1e-4 reads back as 9.999...e-05)
    assert [on for on, _ in inside] == [False] * 6 and ControlLoop.SWITCH_INTERVAL < before[1]
    np.testing.assert_allclose([i for _, i in inside], ControlLoop.SWITCH_INTERVAL, rtol=1e-9)
    assert (gc.isenabled(), sys.getswitchinterval()) == before


@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_a_contradicted_declaration_calls_back_once(learn):
    """An estimating controller whose declaration the data contradict (a 2-kg payload against 0-0.05 kg): the
    monitor calls back with kind "declaration_contradicted" at that tick, once."""
    from robosmc.controllers import EstimatingSuction

    heavy = Perturbation.uniform(3, payload=2.0).apply(ARM)
    ctrl = EstimatingSuction(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=1e-3,
                             acceleration_max=200.0, learn=learn)
    kinds = []
    loop = ControlLoop(ctrl, io(Plant(heavy)), on_violation=lambda lp, v: kinds.append((v.kind, v.t)) or "continue")
    loop.run(300)
    contradicted = [t for kind, t in kinds if kind == "declaration_contradicted"]
    assert len(contradicted) == 1 and ctrl.contradicted_at == pytest.approx(contradicted[0])
    k = int(round(ctrl.contradicted_at / 1e-3))  # void from the contradicting tick itself, in either mode
    assert loop.recorder.arrays()["flags"][k] & FLAGS["uncertified"] and loop.controller.signals()[
        "certificate_void"][k].all()


@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_a_contradiction_while_the_first_design_runs_on_keeps_its_certified_ticks_in_the_record(learn):
    """Background redesigns: at a contradiction the declared box's design, the first, goes on running,
    provisional from there. The record voids it from the contradicting tick, tick by tick, not the whole design:
    the run's certified ticks (certified_ticks) are the live monitor's, 151 of them before the 2-kg payload's
    strip at 0.151 s. Before, the record voided the first design's every tick, certified ones included (0
    offline against 151 live)."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.simulation import PayloadChange

    heavy = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=2.0).apply(ARM)
    ctrl = EstimatingSuction(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=1e-3,
                             acceleration_max=200.0, redesign="background", learn=learn)
    loop = ControlLoop(ctrl, io(PayloadChange(Plant(TRUE), Plant(heavy), 0.15)), trajectory=MOTION)
    try:
        loop.run(300)
    finally:
        ctrl.close()
    assert ctrl.contradicted_at is not None and len(ctrl.designs) == 1  # the first design ran throughout
    live = loop.recorder.arrays()["flags"] & FLAGS["uncertified"] == 0
    k = int(round(ctrl.contradicted_at / 1e-3))
    assert live[:k].sum() > 100 and not live[k:].any()
    np.testing.assert_array_equal(certified_ticks(loop.result()), live)


def test_the_loops_record_is_a_result_metrics_takes_and_its_numbers_are_simulates():
    plant = Plant(TRUE, viscous_friction=0.01)
    ref = simulate(plant, suction(), MOTION, duration=0.3, seed=3)
    loop = ControlLoop(suction(), io(plant, seed=3))
    loop.run(300)
    from robosmc.simulation import metrics

    ours, theirs = metrics(loop.result(), settle_time=0.1).to_dict(), metrics(ref, settle_time=0.1).to_dict()
    assert ours == theirs


def test_a_dropped_measurement_holds_and_the_controllers_own_torque_limits_apply():
    """A read that raises (a driver's timeout) or returns None: the fallback, flagged "dropped", the loop goes on;
    with no torque limit given, the controller's own (a suction controller's) clips the torque."""

    class Dropping(Faulty):
        def read(self):
            k = self.reads
            if k == 30:
                self.reads += 1
                raise TimeoutError("no state from the driver")
            if k == 31:
                self.reads += 1
                return None
            return super().read()

    faulty = Dropping(io(Plant(TRUE)))
    ctrl = SuctionController(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=1e-3,
                             torque_limits=[0.5, 0.5, 0.5])
    loop = ControlLoop(ctrl, faulty)
    loop.run(60)
    flags = loop.recorder.arrays()["flags"]
    assert flags[30] & FLAGS["dropped"] and flags[31] & FLAGS["dropped"] and loop.counts["dropped"] == 2
    np.testing.assert_array_equal(faulty.written[30], faulty.written[29])
    assert all(np.all(np.abs(w) <= 0.5) for w in faulty.written)


@pytest.mark.parametrize("estimating", [False, "in_step", "after_write"])
def test_a_plant_that_leaves_the_declared_set_mid_run_is_caught_and_the_safe_controller_takes_over(
        estimating, tmp_path):
    """A 2-kg payload picked up at 0.15 s against a declared 0-0.05 kg: before it nothing is flagged; after it the
    monitor calls back (the fixed design's certificate void, a premise failing, or the estimating design's
    declaration contradicted by the data), the callback switches to a safe controller (computed torque) from the
    next tick, every tick after is flagged, and the chunks hold every tick of the run."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.runtime import read_record
    from robosmc.simulation import PayloadChange

    unc = ModelUncertainty.links(ARM, 0.05, payload=0.05)
    heavy = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=2.0).apply(ARM)
    ctrl = (EstimatingSuction(unc, MOTION, bandwidth=20.0, period=1e-3, acceleration_max=200.0, learn=estimating)
            if estimating else suction())
    safe = ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3)
    found = []

    def switch(loop, violation):
        found.append(violation)
        return "fallback"

    loop = ControlLoop(ctrl, io(PayloadChange(Plant(TRUE), Plant(heavy), 0.15)), on_violation=switch,
                       fallback=lambda t, q, qd: safe.step(t, q, qd), capacity=128, folder=tmp_path)
    loop.run(1000)
    loop.flush()
    run = read_record(tmp_path, MOTION)
    flags = np.concatenate([np.load(p)["flags"] for p in loop.recorder.chunks])
    np.testing.assert_array_equal(run.t, np.arange(1000) * 1e-3)  # nothing lost
    assert found, "the plant left the declared set and nothing was flagged"
    first = found[0]
    assert first.kind == ("declaration_contradicted" if estimating else "certificate_void") and first.t >= 0.15
    k = int(round(first.t / 1e-3))
    assert not np.any(flags[:k] & ~FLAGS["uncertified"])  # nothing before the change but the certificate's state
    assert flags[k] & (FLAGS["contradicted"] if estimating else FLAGS["uncertified"])
    assert estimating or first.reason
    assert not np.any(flags & FLAGS["violation"])  # no certified tick was over its bound: that flag says only that
    assert np.all(flags[k + 1:] & FLAGS["fallback"])
    q, qd = run.q[k + 1], run.qd[k + 1]
    np.testing.assert_array_equal(run.tau_applied[k + 1], ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3)
                                  .step(run.t[k + 1], q, qd))


@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_an_estimating_controller_never_learns_from_a_faulty_interval_or_a_torque_it_did_not_command(learn):
    """Dropped, stale and NaN readings and fallback torques on a plant inside the declared set: the loop tells the
    estimating controller (interrupted), which skips those intervals, so its box keeps the truth and the data never
    'contradict' a true declaration; the same run without the word (the hook removed) learns from intervals that
    did not happen and does contradict it."""
    from robosmc.controllers import EstimatingSuction

    def run(tell: bool):
        ctrl = EstimatingSuction(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0,
                                 period=1e-3, acceleration_max=200.0, learn=learn)
        if not tell:
            ctrl.interrupted = lambda tick, kind: None
        faulty = Faulty(io(Plant(TRUE)), nan=(40, 90, 91), repeat=range(60, 66))
        ControlLoop(ctrl, faulty, fallback="zero").run(150)
        return ctrl

    told = run(True)
    assert told.contradicted_at is None and told.estimator.used > 50
    assert run(False).contradicted_at is not None  # without it: a true declaration "contradicted"


def test_a_loop_that_misses_plant_ticks_catches_up_and_its_clock_is_the_plants_again():
    """The plant runs two ticks on its own (the loop was late: it held the last torque) before reads 100 and 101:
    the loop flags the ticks it missed "behind", steps the controller through them (void, recorded), and goes on
    at the plant's time; the certificate, void there, is proven again, and the live mask is the run's."""

    class Skipping(Faulty):
        def read(self):
            if self.reads in (100, 101):
                self.inner.write(self.written[-1])  # a plant tick without the loop
            return super().read()

    skipping = Skipping(io(Plant(TRUE)))
    loop = ControlLoop(suction(), skipping)
    loop.run(200)
    rec = loop.recorder.arrays()
    assert loop.k == 202 and skipping.inner.k == 202  # 200 reads, 2 plant ticks caught up: the same clock
    np.testing.assert_array_equal(rec["t"], np.arange(202) * 1e-3)
    np.testing.assert_array_equal(rec["stamp"][~np.isnan(rec["stamp"])], np.delete(np.arange(202), [100, 102]) * 1e-3)
    behind = np.flatnonzero(rec["flags"] & FLAGS["behind"])
    assert behind.tolist() == [100, 101, 102, 103] and loop.counts["behind"] == 4
    mask = certified_ticks(loop.result())
    np.testing.assert_array_equal(rec["flags"] & FLAGS["uncertified"] == 0, mask)
    assert not mask[100] and mask[-1]  # void where it was missed, proven again after


def test_a_driver_that_calls_back_gets_the_loops_torques_through_callback_io():
    """A driver that calls back every tick with the state and takes the torque from the same call (emulated on
    SimulatedIO): the torques are those of the loop reading and writing the plant itself, bit for bit, with the
    loop holding a declared 1-ms delay the driver does not add."""
    from robosmc.runtime import CallbackIO

    plant = Plant(TRUE)
    direct = ControlLoop(suction(1e-3), io(plant, seed=2))
    direct.run(150)
    driver, port = io(plant, seed=2), CallbackIO()
    loop = ControlLoop(suction(1e-3), port)
    assert loop.hold_ticks == 1
    for _ in range(150):  # the driver's own loop: its state in, the torque back out
        driver.write(port.exchange(loop, *driver.read()))
    np.testing.assert_array_equal(loop.recorder.arrays()["tau"], direct.recorder.arrays()["tau"])
    with pytest.raises(InvalidParameter, match="another object"):
        CallbackIO().exchange(loop, 0.0, np.zeros(3), np.zeros(3))


def test_a_driver_that_calls_back_with_the_rest_of_the_tick_deferred_gets_the_same_ticks():
    """``CallbackIO(defer=True)``: the call returns once the torque is written, the rest of the tick (the
    estimating controller's update after the write, the monitor, the record) runs in its own thread and the next
    call waits for it. 200 ticks of a driver that calls back every millisecond (sleeping between two calls, as a
    binding that releases the GIL does): the torques, flags and recorded signals of the loop reading and writing
    the plant itself, bit for bit, and every update ran outside the driver's thread. An error in the deferred
    part reaches the driver at its next call."""
    import threading
    import time

    from robosmc.controllers import EstimatingSuction
    from robosmc.runtime import CallbackIO

    def make():
        return EstimatingSuction(ModelUncertainty.links(ARM, 0.3, payload=0.3), MOTION, bandwidth=20.0,
                                 period=1e-3, acceleration_max=200.0, redesign_period=0.05, learn="after_write")

    plant = Plant(TRUE)
    direct = ControlLoop(make(), io(plant, seed=2))
    direct.run(200)
    ctrl, threads = make(), []
    update = ctrl.estimator.update
    ctrl.estimator.update = lambda *a: threads.append(threading.get_ident()) or update(*a)
    driver, port = io(plant, seed=2), CallbackIO(defer=True)
    loop = ControlLoop(ctrl, port)
    for _ in range(200):
        driver.write(port.exchange(loop, *driver.read()))
        time.sleep(1e-3)
    port.settle()
    a, b = loop.recorder.arrays(), direct.recorder.arrays()
    for name in ("tau", "flags", "q"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    np.testing.assert_array_equal(ctrl.signals()["estimate_upper"], direct.controller.signals()["estimate_upper"])
    assert len(ctrl.designs) > 1 and len(threads) > 150 and threading.get_ident() not in threads
    port.close()

    def fails(lp, violation):
        raise RuntimeError("the monitor's callback failed")

    port = CallbackIO(defer=True)
    broken = ControlLoop(suction(), port, on_violation=fails, trajectory=MOTION)
    broken.controller.latest = lambda name: np.zeros(3) if name == "precision_bound" else None  # a bound of 0
    driver = io(Plant(TRUE), seed=2)
    calls = 0
    with pytest.raises(RuntimeError, match="callback failed"):
        for calls in range(1, 6):  # the first |e| over 0 at tick 1; the call that ticked it returned its torque
            driver.write(port.exchange(broken, *driver.read()))
    # raised by the next call, before it began its own tick; tick 1 stopped in its monitor, unrecorded, as the
    # same error in a whole tick would stop it
    assert calls == 3 and broken.k == 1
    port.close()


def test_background_redesigns_never_design_in_the_step_and_the_certificate_holds(monkeypatch):
    """redesign="background" (issue 27, item 2): the shrunk sets' designs are made in a worker process while the
    running design goes on; in this process no table is ever built after the first design (its builder is made
    to fail here), and a finished design's controller is built in a thread beside the loop, never in a step's
    thread; the worker's design for a set is the one this process would make (the same tables), the new
    design takes over at a later tick than it was asked for, and every certified tick holds on a plant inside
    the set, as with inline redesigns."""
    import threading

    from robosmc.controllers import EstimatingSuction
    from robosmc.controllers.estimating import _design_job, designed
    from robosmc.controllers.suction import DesiredTable, SuctionDesign
    from robosmc.simulation import metrics

    def make(mode):
        return EstimatingSuction(ModelUncertainty.links(ARM, 0.3, payload=0.3), MOTION, bandwidth=20.0,
                                 period=1e-3, acceleration_max=200.0, redesign_period=0.05, redesign=mode)

    ctrl = make("background")
    unc, est = ctrl.estimator.uncertainty_now(), ctrl.estimator
    try:
        path, halvings = ctrl._background().submit(_design_job, est.lower, est.upper).result()
        design = SuctionDesign.mapped(path)
        here, j, _ = designed(unc, MOTION, ctrl.options)  # this process's design for the same set
        assert halvings == j and np.array_equal(design.table.k_desired, here.table.k_desired)
        asked, built_in, hooks = [], [], []
        original, finished = EstimatingSuction._redesign, EstimatingSuction._finished

        def built(self, *args):
            built_in.append(threading.current_thread())
            hooks.append(getattr(sys.getprofile(), "__self__", None))  # run through the loop's idle windows
            return finished(self, *args)

        def spy(self, t, fallback=False, reopened=False):
            asked.append(self.tick)
            return original(self, t, fallback, reopened)

        monkeypatch.setattr(EstimatingSuction, "_redesign", spy)
        monkeypatch.setattr(EstimatingSuction, "_finished", built)
        monkeypatch.setattr(DesiredTable, "build", classmethod(lambda *a, **k: pytest.fail("designed in the step")))
        loop = ControlLoop(ctrl, io(Plant(TRUE)))
        loop.reset()
        for _ in range(600):
            loop.tick()
            ctrl.wait_for_redesign()  # (a test's pace: the worker and the build may finish a few ticks later)
        taken = [round(t / 1e-3) for t, *_ in ctrl.designs[1:]]
        assert built_in and threading.main_thread() not in built_in  # one build per design taken over
        assert len(built_in) == len(taken) and all(h is ctrl._windows for h in hooks)
        assert [b for _, b in ctrl.builds] == taken and all(a < b for a, b in ctrl.builds)  # begun, then taken
        assert taken and all(k > a for k, a in zip(taken, asked))  # taken over after it was asked for
        m = metrics(loop.result())
        assert m.violations_while_valid == 0 and m.certified_share > 0.9
        monkeypatch.undo()
        inline = make("inline")
        ControlLoop(inline, io(Plant(TRUE))).run(600)
        assert len(inline.designs) == len(ctrl.designs)  # as many redesigns, each one tick later at least
        assert all(b[0] > a[0] and b[3] == a[3] for a, b in zip(inline.designs[1:], ctrl.designs[1:]))
    finally:
        ctrl.close()


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_work_beside_the_loop_parks_inside_a_declared_window_and_only_there():
    """IdleWindows on a fake clock: nothing declared, the work runs; inside ``[start, stop)`` it parks at its next
    function call until the window moves; past ``stop`` (a loop that stopped ticking) it goes on by itself."""
    import threading

    from robosmc.controllers.idle import IdleWindows, checkpoint

    clock = FakeClock()
    windows = IdleWindows(clock)
    done, go = [], threading.Event()

    def work():
        for i in range(3):
            go.wait()  # a function call: the profile hook checks the window here
            done.append(i)
            checkpoint()
        return "built"

    go.set()
    assert windows.run(work) == "built"  # nothing declared: it runs at once
    assert done == [0, 1, 2] and windows.parked == 0
    done.clear()
    clock.now = 5.0
    windows.declare(4.0, 6.0)  # the loop may step now: the work parks at its first call
    out = []
    worker = threading.Thread(target=lambda: out.append(windows.run(work)))
    worker.start()
    worker.join(0.3)
    assert worker.is_alive() and done == [] and windows.parked >= 1
    windows.declare(7.0, 9.0)  # the next window is later: the work runs now
    worker.join(10.0)
    assert not worker.is_alive() and out == ["built"] and done == [0, 1, 2]
    done.clear()
    clock.now = 8.0  # inside the window again
    worker = threading.Thread(target=lambda: out.append(windows.run(work)))
    worker.start()
    worker.join(0.3)
    assert worker.is_alive() and done == []
    clock.now = 9.5  # the window's stop has passed without a new one: the work goes on by itself (the park's
    worker.join(10.0)  # timed wait, stop - now = 1 s of this clock, ends and it looks again)
    assert not worker.is_alive() and done == [0, 1, 2]


def test_the_loop_declares_each_next_tick_to_the_controller_and_a_wrapped_one_gets_it_too():
    """Step 7: after each tick ``idle(start, stop)``, ``start`` ``IDLE_MARGIN`` periods before the next tick is due
    (``T`` after this one began), ``stop`` two periods after it; forwarded to an object with the contract."""
    import time

    class Plain:  # a user's object with the contract's members and an idle
        n, periods, name = 3, (1e-3,), "plain"

        def __init__(self):
            self.windows = []

        def reset(self):
            pass

        def step(self, t, q, qd):
            return np.zeros(3)

        def idle(self, start, stop):
            self.windows.append((start, stop))

    inner = Plain()
    loop = ControlLoop(inner, io(Plant(TRUE)))
    before = time.perf_counter()
    loop.tick()
    after = time.perf_counter()
    (start, stop), = inner.windows
    T, margin = 1e-3, ControlLoop.IDLE_MARGIN
    assert before + (1 - margin) * T <= start <= after + (1 - margin) * T
    assert stop - start == pytest.approx((2 + margin) * T, rel=0, abs=1e-9)  # (the clock's seconds: ~1e5 s,
    # whose doubles differ by ~1e-11 s: a nanosecond is many of their steps)
    loop.run_realtime(3, spin=1e-3)  # paced by the real clock: the window from the schedule itself, once a tick
    assert len(inner.windows) == 1 + 3 and all(b - a == pytest.approx((2 + margin) * T, rel=0, abs=1e-9)
                                               for a, b in inner.windows)
    paced = [w[0] for w in inner.windows[1:]]
    assert np.allclose(np.diff(paced), T, rtol=0, atol=1e-9)  # from the schedule: exactly a period apart


def test_paced_beside_work_the_loop_sleeps_up_to_the_window_and_never_a_negative_time(monkeypatch):
    """While work runs beside the loop (``idle`` returns True), ``run_realtime`` sleeps up to the window's start,
    read once: a clock that passes the start between two readings (here every reading moves it by 0-0.2 ms, at
    random) never asks for a negative sleep."""
    import time

    class Busy:  # a controller with work beside the loop at every tick
        n, periods, name = 3, (1e-3,), "busy"

        def reset(self):
            pass

        def step(self, t, q, qd):
            return np.zeros(3)

        def idle(self, start, stop):
            return True

    now, slept, rng = [0.0], [], np.random.default_rng(3)

    def clock():
        now[0] += rng.uniform(0.0, 2e-4)
        return now[0]

    def sleep(s):
        assert s >= 0.0
        slept.append(s)
        now[0] += s

    monkeypatch.setattr(time, "perf_counter", clock)  # the loop's windows read the same clock as its pacing
    loop = ControlLoop(Busy(), io(Plant(TRUE)))
    out = loop.run_realtime(300, clock=clock, sleep=sleep, spin=1e-3)  # polled: only the work beside sleeps
    assert out["ticks"] == 300 and slept  # it slept for the work beside it, never a negative time


@pytest.mark.long  # 3 s of a 3-DOF run with its redesigns (about 8 s): make test-long
@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_a_background_redesign_meets_a_payload_event_with_the_declared_design_and_the_truth_stays_inside(learn):
    """The estimating test's pick-up (0.1 kg at 1.5 s against 0-0.15 kg declared, friction, disturbance, a 1-ms
    delay) with background redesigns: at the event the declared set's design (the first, at hand) runs from one
    delay ahead, a design for the shrunk set follows from the worker, the truth stays in the box and every
    certified tick holds; learning in the step or after the write."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.estimation import coordinates
    from robosmc.simulation import metrics

    from .test_estimating_suction import MOTION as WAVE, declared, plant_pair

    unc = declared(0.15)
    plant, before, after = plant_pair(picked=0.1, at=1.5)
    ctrl = EstimatingSuction(unc, WAVE, bandwidth=20.0, period=1e-3, sampling_delay=1e-3, acceleration_max=200.0,
                             events=(1.5,), redesign="background", learn=learn)
    q0, qd0, _ = WAVE.evaluate(0.0)
    loop = ControlLoop(ctrl, SimulatedIO(plant, 1e-3, q0, qd0), trajectory=WAVE)
    try:
        for _ in range(3000):
            loop.tick()
            ctrl.wait_for_redesign()
    finally:
        ctrl.close()
    run = loop.result()
    m = metrics(run)
    assert m.violations_while_valid == 0 and m.certified_share > 0.9
    S = run.signals
    truth = np.where(run.t[:, None] < 1.5, coordinates(unc, before), coordinates(unc, after))
    assert np.all(S["estimate_lower"] <= truth + 1e-9) and np.all(truth <= S["estimate_upper"] + 1e-9)
    at_event = [d for d in ctrl.designs if abs(d[0] - (1.5 - 1e-3)) < 1e-9]
    assert at_event and np.all(at_event[0][1] == -1) and np.all(at_event[0][2] == 1)  # the declared box's design
    assert any(d[0] > 1.5 and d[3] for d in ctrl.designs)  # then the worker's, for the set shrunk again


@pytest.mark.parametrize("kind", ["suction", "estimating"])
def test_a_run_past_the_controllers_table_is_said_before_it_starts_and_its_advice_covers_it(kind):
    """Issue 27 ("the table ends at the trajectory's duration unless horizon= is passed"): past its table a
    controller computes each tick's gains on line, several times slower. A loop about to run past it says so
    before its first tick (a warning made an error stops it at tick 0), naming the horizon its ticks need; the
    ticks past it are counted. Following the advice, in either controller, the same run passes no tick on line
    and says nothing. Driven tick by tick (a driver's callback), it says so after the first such tick."""
    import re
    import warnings

    from robosmc.controllers import EstimatingSuction
    from robosmc.trajectories import Quintic

    q0 = tuple(MOTION.evaluate(0.0)[0])
    short = Quintic(q0, tuple(np.add(q0, 0.05)), 0.05)  # a table of 51 ticks: t = 0 to 0.05 s

    def make(**kw):
        unc = ModelUncertainty.links(ARM, 0.05, payload=0.05)
        if kind == "suction":
            return SuctionController(unc, short, bandwidth=20.0, period=1e-3, **kw)
        return EstimatingSuction(unc, short, bandwidth=20.0, period=1e-3, acceleration_max=200.0, **kw)

    ctrl = make()
    assert ctrl.table_ticks == 51
    loop = ControlLoop(ctrl, io(Plant(TRUE)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(UserWarning, match=r"tick 51 \(t = 0\.051 s\) and later are past the controller's "
                                              r"table of 51 ticks .*This run's 80 ticks need horizon=0\.079"):
            loop.run(80)
    assert loop.k == 0  # said before the first tick
    with pytest.warns(UserWarning, match="past the controller's table") as said:
        assert loop.run(80) == 80
    assert len(said) == 1 and loop.beyond_table_ticks == 29
    horizon = float(re.search(r"horizon=([0-9.e-]+)", str(said[0].message)).group(1))
    covered = ControlLoop(make(horizon=horizon), io(Plant(TRUE)))
    assert covered.controller.table_ticks == 80
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert covered.run(80) == 80
    assert covered.beyond_table_ticks == 0
    driven = ControlLoop(make(), io(Plant(TRUE)))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for k in range(60):
            driven.tick()
            assert len(seen) == (k >= 51), k  # after tick 51's write, once
    assert driven.beyond_table_ticks == 9 and "the 52 ticks so far need 0.051" in str(seen[0].message)
