"""The runtime loop under random faults (issue 27, item 5): whatever a plant's I/O hands back, at any tick, the
loop never raises, never writes a NaN torque or one past its limits, gives each faulty reading the fallback in
its own tick and flags it with its cause, loses no tick from its record, keeps its clock the plant's, and its
live certificate is the one the run's metrics count. The plant is inside the declared set: no certified tick is
over its bound, and the estimating controller, which learns from the plant, never finds its (true) declaration
contradicted, so it never learnt from a faulty interval.

A fault is drawn per read (hypothesis): no measurement (the read raises, returns ``None`` or two values), a
state that is not a number (NaN, inf, text, complex, the wrong size), a stale reading, a position or velocity
past the guard, plant ticks the loop missed, and time stamps the loop cannot place (NaN, inf, text, earlier than
the last, a leap forward past ``catch_up``, one stamp ahead within it that the next does not confirm). Each run
is checked against what its own schedule says."""

from __future__ import annotations

import os
import warnings
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.runtime import FAULTS, FLAGS, ControlLoop, SafetyLimits
from robosmc.simulation import Plant, SimulatedIO, certified_ticks, metrics
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

ARM, MOTION = load("lkc3"), lkc_trajectory()
TRUE = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=0.02).apply(ARM)
T, TICKS, CATCH_UP, CONFIRM = 1e-3, 120, 50, 10
#: per fault kind, the flag its tick must carry (``None``: decided by the run, see ``test_...``)
EXPECTED = {"raise": "dropped", "none": "dropped", "pair": "dropped", "nan_q": "non_finite",
            "inf_qd": "non_finite",
            "short_q": "non_finite", "text_q": "non_finite", "complex_q": "non_finite", "far": "position",
            "fast": "velocity", "nan_stamp": "clock", "inf_stamp": "clock", "text_stamp": "clock",
            "earlier_stamp": "clock", "leap_stamp": "clock", "glitch_stamp": "clock", "stale": None,
            "missed": "behind",
            "missed_many": "behind", "unwritten": "unwritten"}
#: readings that are good in another form than float64 arrays: no fault
GOOD = ("ok", "list_state", "float32_state", "numpy_stamp")
KINDS = ("ok",) * 6 + GOOD[1:] + tuple(EXPECTED)
#: the reads whose stamp the loop judges (the state is numbers of the right size, the stamp a finite number)
JUDGED = GOOD + ("far", "fast", "stale", "earlier_stamp", "leap_stamp", "missed", "missed_many", "unwritten")
#: examples per run: ``make fuzz`` runs 2,000
EXAMPLES = int(os.environ.get("ROBOSMC_FAULT_EXAMPLES", "60"))


@lru_cache(maxsize=None)
def controller(kind: str):
    """One controller per kind, reset by each loop (a design takes longer than a run)."""
    if kind == "computed torque":
        return ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T)
    if kind == "estimating":  # learns from the plant: a faulty interval learnt from would contradict its set
        from robosmc.controllers import EstimatingSuction

        return EstimatingSuction(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0,
                                 period=T, acceleration_max=200.0, learn="after_write", redesign_period=0.05)
    return SuctionController(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=T)


class Hostile:
    """The plant's I/O, one fault a read from ``schedule`` (a read past its end is good); what was written."""

    def __init__(self, schedule):
        q0, qd0, _ = MOTION.evaluate(0.0)
        self.inner = SimulatedIO(Plant(TRUE), T, q0, qd0)
        self.schedule, self.reads, self.written, self.kinds = list(schedule), 0, [], []
        self._last, self._glitched = None, False

    def read(self):
        kind = self.schedule[self.reads] if self.reads < len(self.schedule) else "ok"
        self.reads += 1
        if kind in ("stale", "earlier_stamp", "leap_stamp", "glitch_stamp", "missed", "missed_many") and (
                self._last is None):
            kind = "ok"  # nothing to repeat; the first stamp the loop takes is the plant's clock, whatever it is
        if kind == "glitch_stamp" and self._glitched:
            kind = "ok"  # two leaps, the second confirming the first, are what a stall looks like: a glitch is one
        if kind in JUDGED:  # the loop judged this read's stamp: a glitch before it was resolved
            self._glitched = False
        self._glitched |= kind == "glitch_stamp"
        if kind in ("missed", "missed_many"):  # the plant runs on without the loop, holding the last torque
            for _ in range(1 if kind == "missed" else 7):
                self.inner.write(self.written[-1])
        self.kinds.append(kind)
        if kind == "stale":
            return self._last
        t, q, qd = self.inner.read()
        good = (t, q, qd)
        if kind in GOOD + ("far", "fast", "missed", "missed_many", "unwritten"):  # a stamp the loop takes
            self._last = good
        faulty = {"raise": None, "none": None, "pair": (t, q), "nan_q": (t, q * np.nan, qd),
                  "inf_qd": (t, q, qd + np.inf), "short_q": (t, q[:2], qd), "text_q": (t, ["q"] * 3, qd),
                  "complex_q": (t, q + 1j, qd), "far": (t, q + 10.0, qd), "fast": (t, q, qd + 50.0),
                  "nan_stamp": (np.nan, q, qd), "inf_stamp": (np.inf, q, qd), "text_stamp": ("now", q, qd),
                  "earlier_stamp": (self._last[0] - T if self._last else t, q, qd),
                  "leap_stamp": (t + (CATCH_UP + 5) * T, q, qd),
                  "glitch_stamp": (t + (CONFIRM + 20) * T, q, qd),  # within catch_up: stepped through, once
                  "list_state": (t, q.tolist(), qd.tolist()), "float32_state": (t, q.astype(np.float32), qd),
                  "numpy_stamp": (np.float64(t), q, qd)}
        if kind == "raise":
            raise TimeoutError("the driver timed out")
        return faulty.get(kind, good)

    def write(self, tau):
        if self.kinds and self.kinds[-1] == "unwritten" and len(self.written) < self.reads:
            applied = self.written[-1] if self.written else np.zeros(3)  # the actuators hold the last torque
            self.written.append(applied)
            self.inner.write(applied)
            raise OSError("the driver's bus refused the command")
        tau = np.array(tau, dtype=float)
        self.written.append(tau)
        self.inner.write(tau)


def flag_names(flags: int) -> list[str]:
    return [name for name, bit in FLAGS.items() if flags & bit]


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(schedule=st.lists(st.sampled_from(KINDS), min_size=TICKS, max_size=TICKS),
       kind=st.sampled_from(("suction", "computed torque", "estimating")),
       fallback=st.sampled_from(("hold", "zero", "function")), torque=st.sampled_from((None, 5.0)),
       rate=st.sampled_from((None, 2e3)), stale_after=st.integers(1, 3))
def test_any_fault_at_any_tick_gets_the_fallback_flagged_and_nothing_is_lost(schedule, kind, fallback, torque,
                                                                            rate, stale_after):
    io = Hostile(schedule)
    limits = SafetyLimits(torque=torque, torque_rate=rate, position=([-3.0] * 3, [3.0] * 3), velocity=20.0,
                          stale_after=stale_after, catch_up=CATCH_UP, confirm_leap=CONFIRM)
    chosen = (lambda t, q, qd: -0.5 * np.asarray(qd)) if fallback == "function" else fallback
    loop = ControlLoop(controller(kind), io, limits=limits, fallback=chosen)
    refused = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the clock fault's explanation: tested below
        for _ in range(TICKS):
            try:
                loop.tick()
            except OSError:  # a write the driver refused: raised once its tick is recorded
                refused += 1
    assert refused == io.kinds.count("unwritten")
    rec = loop.recorder.arrays()
    flags = rec["flags"]
    # nothing lost: a row per tick, the loop's ticks and the plant's the same clock (the missed ones caught up)
    missed = sum(1 if k == "missed" else 7 for k in io.kinds if k in ("missed", "missed_many"))
    caught = int(np.count_nonzero(np.isnan(rec["stamp"]) & (flags & FLAGS["behind"] > 0)))
    assert loop.k == io.inner.k == TICKS + missed == flags.size and caught == missed
    np.testing.assert_array_equal(rec["t"], np.arange(loop.k) * T)
    assert loop.controller.tick == loop.k
    # every torque written is finite, within the limits, and is the one recorded
    written = np.array(io.written)
    assert written.shape == (TICKS, 3) and np.all(np.isfinite(written))
    read = ~np.isnan(rec["stamp"]) | (flags & FLAGS["behind"] == 0)
    sent = flags[read] & FLAGS["unwritten"] == 0
    np.testing.assert_array_equal(written[sent], rec["tau"][read][sent])
    # a refused write: the actuators held the last torque written, and the fallback holds it too
    held = np.flatnonzero(~sent)
    np.testing.assert_array_equal(written[held], written[np.maximum(held - 1, 0)] * (held > 0)[:, None])
    if torque is not None:
        assert np.all(np.abs(written) <= torque)
    if rate is not None:  # consecutive writes (the caught-up ticks write nothing)
        assert np.all(np.abs(np.diff(written, axis=0)) <= rate * T * (1 + 1e-12))
    # each read's fault: its flag, the fallback, the certificate void, in that read's own tick
    read_rows = np.flatnonzero(~(np.isnan(rec["stamp"]) & (flags & FLAGS["behind"] > 0)))
    assert read_rows.size == TICKS
    void = 0 if kind == "computed torque" else FLAGS["uncertified"]  # computed torque states no certificate
    for j, (kind_read, row) in enumerate(zip(io.kinds, read_rows)):
        f = int(flags[row])
        want = EXPECTED.get(kind_read)
        if want in ("behind", "unwritten"):  # found after the step: void, no fallback in its own tick
            assert f & FLAGS[want] and f & void == void, (kind_read, row, flag_names(f))
        elif want is not None:
            assert f & FLAGS[want] and f & FLAGS["fallback"] and f & void == void, (kind_read, row, flag_names(f))
        elif kind_read in GOOD:
            assert f & FAULTS == 0, (kind_read, row, flag_names(f))
        if f & FAULTS:
            assert f & FLAGS["fallback"] and f & void == void
            if fallback == "hold" and torque is None and rate is None and j > 0:  # what the plant last got
                np.testing.assert_array_equal(rec["tau"][row], written[j - 1])
    stale = flags & FLAGS["stale"] > 0
    assert all(io.kinds[i] == "stale" for i in np.flatnonzero(stale[read_rows]))  # only a repeat is stale
    # a repeat is a period old or more: void at once ('old'), whatever stale_after says; nothing else is old
    old = flags[read_rows] & FLAGS["old"] > 0
    np.testing.assert_array_equal(old, np.array(io.kinds) == "stale")
    # the counts are the flags', and the live certificate is the one the run's metrics count
    assert all(loop.counts[name] == int(np.count_nonzero(flags & bit)) for name, bit in FLAGS.items())
    if kind == "estimating":  # it never learnt from a faulty interval: the true set is never contradicted
        assert loop.controller.contradicted_at is None, loop.controller.contradicted_at
    run = loop.result()
    mask = certified_ticks(run)
    if mask is not None:
        np.testing.assert_array_equal(flags & FLAGS["uncertified"] == 0, mask)
        over = np.any(np.abs(run.e) > run.signals["precision_bound"], axis=1)
        np.testing.assert_array_equal(flags & FLAGS["violation"] > 0, mask & over)
        assert not np.any(mask & (flags & (FAULTS | FLAGS["old"]) > 0))
        # the plant is inside the declared set: no certified tick is over its bound, whatever the faults
        assert not np.any(mask & over), np.flatnonzero(mask & over)[:5]
    m = metrics(run)
    assert np.isfinite(m.max_abs_error).all() if hasattr(m, "max_abs_error") else m is not None


def test_a_time_stamp_the_loop_cannot_place_is_a_clock_fault_explained_once_and_the_next_good_one_runs_on():
    """A stamp a driver glitched (a leap of 10^7 s, which the loop once stepped through: 10^10 ticks) is a fault
    of its tick alone: the loop's clock does not move, the next reading is on time, nothing else is void; the
    first such fault is explained, naming what to do."""
    io = Hostile(["ok"] * 20 + ["leap_stamp"] + ["ok"] * 20)
    io_leap = Hostile.read

    def read(self):
        got = io_leap(self)
        return (got[0] + 1e7, got[1], got[2]) if self.kinds[-1] == "leap_stamp" else got

    io.read = read.__get__(io)
    loop = ControlLoop(controller("suction"), io)
    with pytest.warns(UserWarning, match=r"tick 20: the measurement's time stamp 10000000\.07\d* s is 10000000055 "
                                        r"ticks ahead of the loop's clock, more than limits\.catch_up = 1000 .* "
                                        r"reset\(\) the loop"):
        loop.run(40)
    flags = loop.recorder.arrays()["flags"]
    assert loop.k == 40 and flag_names(int(flags[20])) == ["fallback", "uncertified", "clock"]
    assert not np.any(flags[21:] & FAULTS) and not np.any(flags[21:] & FLAGS["behind"])
    assert loop.counts["clock"] == 1


class Leaping(Hostile):
    """Reads whose stamp leaps 30 ticks ahead at read 20: once (a glitch), or from then on (a real stall of 30
    ticks: the plant ran on without the loop, holding its last torque)."""

    def __init__(self, reads: int, *, stall: bool):
        super().__init__(["ok"] * reads)
        self.stall = stall

    def read(self):
        if self.reads == 20 and self.stall:
            for _ in range(30):
                self.inner.write(self.written[-1])
        got = super().read()
        return (got[0] + 30 * T, got[1], got[2]) if self.reads == 21 and not self.stall else got


def test_one_glitched_stamp_within_catch_up_faults_its_tick_alone_and_the_loop_runs_on_at_its_own_clock():
    """A stamp 30 ticks ahead, within catch_up (1,000) but past confirm_leap (10), and the next on time: before,
    the loop stepped 30 ticks to catch up, ran 30 ms ahead of the arm, and faulted every later tick (the stamps
    then "earlier"); now the leap waits for the next stamp, which does not confirm it: its tick alone is a clock
    fault, explained once, the loop's clock and the plant's stay together, and nothing after it is void."""
    io = Leaping(40, stall=False)
    loop = ControlLoop(controller("suction"), io)
    with pytest.warns(UserWarning, match=r"time stamp 0\.05\d* s was 30 ticks ahead of the loop's clock \(more "
                                        r"than limits\.confirm_leap = 10\), and the next one \(0\.021\d* s\) did "
                                        r"not confirm it: a glitch"):
        loop.run(40)
    flags = loop.recorder.arrays()["flags"]
    assert loop.k == io.inner.k == 40 and loop.clock_glitches == 1
    assert flag_names(int(flags[20])) == ["fallback", "uncertified", "clock"]
    assert not np.any(flags[21:] & (FAULTS | FLAGS["behind"])) and loop.counts["clock"] == 1
    assert loop._meta()["clock_glitches"] == 1


def test_a_real_stall_is_confirmed_by_the_next_stamp_and_caught_up_one_tick_later():
    """The plant ran 30 ticks without the loop: the first stamp after it waits (a clock fault), the next confirms
    it, and the loop steps the 30 missed ticks (behind, void), its clock the plant's again; no glitch counted.
    With confirm_leap at catch_up (the warning's advice for a plant whose clock does leap), the same stall is
    caught up at once, with no clock fault."""
    for confirm, first in ((10, 21), (1000, 20)):
        io = Leaping(40, stall=True)
        loop = ControlLoop(controller("suction"), io, limits=SafetyLimits(confirm_leap=confirm))
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loop.run(40)
        rec = loop.recorder.arrays()
        caught = np.flatnonzero(np.isnan(rec["stamp"]))
        assert loop.k == io.inner.k == 70 and loop.clock_glitches == 0
        np.testing.assert_array_equal(caught, np.arange(first, first + 30))
        assert np.all(rec["flags"][caught] & FLAGS["behind"])
        assert loop.counts["clock"] == (1 if confirm == 10 else 0)
        assert not np.any(rec["flags"][first + 31:] & (FAULTS | FLAGS["behind"]))


class FakeWall:
    """A wall clock that moves a microsecond per reading and as far as each sleep asks."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 1e-6
        return self.t

    def sleep(self, seconds):
        self.t += max(seconds, 0.0)


class WallPlant:
    """A plant that ticks on the wall clock (a driver, another process): each read gives its own tick's time and
    the motion's state there; before read ``stall_at`` the loop's process stalls 50 ms."""

    def __init__(self, clock, stall_at: int = 20):
        self.clock, self.reads, self.stall_at = clock, 0, stall_at

    def read(self):
        self.reads += 1
        if self.reads == self.stall_at:
            self.clock.t += 0.050
        k = int(self.clock.t / T)
        q, qd, _ = MOTION.evaluate(k * T)
        return k * T, q, qd

    def write(self, tau):
        pass


def test_after_a_stall_the_paced_loop_is_on_the_plants_clock_again_not_ahead_of_it():
    """run_realtime's schedule made up the reads a stall cost: after a 50-ms stall the loop caught up 50 ticks,
    then ran the 50 reads it had "missed" back to back, faster than the plant ticked: 47 stale ticks with the
    fallback, and from then on its clock 49 ms ahead of the arm's with no flag (loop.k 249 against the plant's
    200). Now a tick that ends whole periods late skips them: one deadline miss, the stall's ticks caught up,
    and every later tick on the plant's clock, none faulted."""
    clock = FakeWall()
    io = WallPlant(clock)
    loop = ControlLoop(controller("computed torque"), io)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the leap waits for the next stamp (tested above)
        out = loop.run_realtime(200, clock=clock, sleep=clock.sleep)
    rec = loop.recorder.arrays()
    read = ~np.isnan(rec["stamp"])
    assert loop.k == out["ticks"] == int(clock.t / T) == 200 and out["reads"] == 150
    # the stalled read waits for the next stamp (a clock fault), which confirms it at the next period's start
    # after the stall: 50 periods skipped, 50 ticks caught up then
    assert out["deadline_misses"] == 1 and loop.counts["stale"] == 0 and loop.counts["clock"] == 1
    assert out["periods_skipped"] == 50 and out["periods_waited"] == 0
    assert int(np.count_nonzero(~read & (rec["flags"] & FLAGS["behind"] > 0))) == 50
    after = np.flatnonzero(read)[read.sum() - 100:]  # the last 100 reads: on the plant's clock, none faulted
    np.testing.assert_allclose(rec["t"][after], rec["stamp"][after] - rec["stamp"][0], rtol=0, atol=1e-12)
    assert not np.any(rec["flags"][after] & (FAULTS | FLAGS["behind"]))


class HalfRate(Hostile):
    """A plant that updates once every two of the loop's ticks (a loop on its own timer, at twice the plant's
    rate): each reading twice, the torque of every second tick applied."""

    def read(self):
        if self.reads % 2 == 0 or self._last is None:
            self._last = self.inner.read()
        self.reads += 1
        self.kinds.append("ok")
        return self._last

    def write(self, tau):
        self.written.append(np.array(tau, dtype=float))
        if self.reads % 2 == 0:
            self.inner.write(tau)


def test_a_loop_that_ticks_faster_than_its_plant_is_flagged_not_silently_ahead_of_the_arm():
    """Before, 400 ticks on a plant updating every second tick ended with the loop's clock (the motion) 200 ms
    ahead of the arm, with no flag but the controller's own 'uncertified' and no warning. Now a measurement a
    period behind the loop's clock is 'old' (void), and stale_after periods behind it is stale (the fallback),
    the first explained, naming what to do; the certificate never stands on such a tick."""
    io = HalfRate([])
    loop = ControlLoop(controller("suction"), io)
    with pytest.warns(UserWarning, match=r"tick 6: the measurement's time stamp 0\.003 s is 3 ticks behind the "
                                        r"loop's clock \(0\.006 s\), though it advanced: the loop ticks faster "
                                        r"than the plant .* Pace the loop by the plant"):
        loop.run(400)
    flags = loop.recorder.arrays()["flags"]
    # tick k reads the plant's tick k // 2 (+ 1 from tick 2 on): a period behind from tick 1, three from tick 5
    assert not flags[0] & FLAGS["old"] and np.all(flags[1:] & FLAGS["old"])
    assert not np.any(flags[:5] & FAULTS)
    assert np.all(flags[5:] & FLAGS["stale"]) and np.all(flags[5:] & FLAGS["fallback"])
    np.testing.assert_array_equal(certified_ticks(loop.result()), np.arange(flags.size) == 0)  # tick 0 alone


class DriftingPlant:
    """A plant on its own clock, ``ppm`` slower (> 0) or faster (< 0) than the loop's wall clock (two crystals:
    tens of ppm apart is common)."""

    def __init__(self, clock, ppm: float):
        self.clock, self.period = clock, T * (1.0 + 1e-6 * ppm)

    def read(self):
        k = int(self.clock.t / self.period)
        q, qd, _ = MOTION.evaluate(min(k * T, MOTION.duration))
        return k * T, q, qd

    def write(self, tau):
        pass


@pytest.mark.parametrize("ppm", [100.0, -100.0])
def test_a_plant_whose_clock_drifts_from_the_loops_stays_in_step_with_it(ppm):
    """30 s at 1 kHz on a plant 100 ppm slower or faster than the loop's clock: the plant gains or loses a tick
    every 10 s. Counting reads alone, the loop on the slower plant ran ahead of the arm (its measurement 3 ticks
    old by the end, stale from 20 s: the fallback); following its own tick counter instead, the loop on the
    faster one caught up at every tick after the first crossing (20,033 ticks behind). Now each crossing costs a
    tick or two (old: the schedule waits a period for the slower plant; behind: one tick caught up for the
    faster), nothing is stale or falls back, and the loop's clock ends within a tick of the plant's."""
    clock = FakeWall()
    loop = ControlLoop(controller("computed torque"), DriftingPlant(clock, ppm), capacity=40_000)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = loop.run_realtime(30_000, clock=clock, sleep=clock.sleep)
    rec = loop.recorder.arrays()
    marked = "old" if ppm > 0 else "behind"
    assert 0 < loop.counts[marked] <= 8 and loop.counts["stale"] == loop.counts["fallback"] == 0
    # the slower plant: a crossing reads the same stamp once (old, a repeat), then one that advanced but is still a
    # tick behind (old): the schedule waits a period there; the faster one: no wait, and the process never stalled
    if ppm > 0:
        assert 0 < out["periods_waited"] <= loop.counts["old"] / 2 and out["periods_skipped"] == 0
    else:
        assert out["periods_waited"] == out["periods_skipped"] == 0
    read = ~np.isnan(rec["stamp"])
    slip = rec["t"][read][-1] - (rec["stamp"][read][-1] - rec["stamp"][0])
    assert abs(slip) <= T * (1 + 1e-9)


class WallClockPlant:
    """A plant on its own clock (``ppm`` off the loop's), whose read takes ``latency`` seconds of the wall clock,
    and before the reads in ``stalls`` the loop's process stalls (read index -> seconds)."""

    def __init__(self, clock, ppm: float, latency: float, stalls: dict):
        self.clock, self.period, self.latency, self.stalls, self.reads = clock, T * (1 + 1e-6 * ppm), latency, \
            stalls, 0

    def read(self):
        self.clock.t += self.stalls.get(self.reads, 0.0) + self.latency
        self.reads += 1
        k = int(self.clock.t / self.period)
        q, qd, _ = MOTION.evaluate(min(k * T, MOTION.duration))
        return k * T, q, qd

    def write(self, tau):
        pass


WALL_EXAMPLES = max(EXAMPLES // 6, 10)  # 3,000 paced ticks each: 10 in the default suite, 333 in make fuzz


@settings(max_examples=WALL_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ppm=st.floats(-300.0, 300.0), latency=st.floats(0.0, 4e-4),
       stalls=st.dictionaries(st.integers(1, 2900), st.floats(2e-4, 0.03), max_size=3))
def test_a_paced_loop_on_a_plant_with_its_own_clock_ends_on_the_plants_clock(ppm, latency, stalls):
    """3,000 ticks paced by a fake wall clock on a plant with a clock of its own (up to 300 ppm off), a read
    latency up to 0.4 T, and up to three stalls of the loop's process (0.2-30 ms): the loop never falls back but
    for a stall's leap past confirm_leap, is never stale, ends within a tick of the plant's clock, misses one
    deadline per stall at most, and marks only a bounded number of ticks old or behind (two per clock crossing,
    a stall's missed ticks)."""
    clock = FakeWall()
    loop = ControlLoop(controller("computed torque"), WallClockPlant(clock, ppm, latency, stalls), capacity=4_000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a leap's explanation (tested above)
        out = loop.run_realtime(3_000, clock=clock, sleep=clock.sleep)
    rec, counts = loop.recorder.arrays(), loop.counts
    assert loop.k >= 3_000 and counts["stale"] == 0
    leaps = sum(1 for d in stalls.values() if d / T + 1 > loop.limits.confirm_leap)  # (the phase: up to a tick)
    assert counts["fallback"] <= leaps and out["deadline_misses"] <= len(stalls)
    read = ~np.isnan(rec["stamp"])
    slip = rec["t"][read][-1] - (rec["stamp"][read][-1] - rec["stamp"][0])
    assert abs(slip) <= T * (1 + 1e-9), slip
    crossings = abs(ppm) * 1e-6 * 3_000 + 1
    assert counts["old"] <= 2 * crossings + 2 * len(stalls)
    assert counts["behind"] <= 2 * crossings + sum(d / T + 2 for d in stalls.values())


def test_following_the_clock_faults_advice_a_reset_loop_runs_clean_on_a_driver_whose_clock_restarted():
    """A driver whose clock restarted (its stamps from 0 again) faults every tick after: the loop holds the
    fallback, as the warning says; reset() (its advice) runs the motion again from the plant's new clock, with
    no fault."""

    class Restarting(Hostile):
        def read(self):
            t, q, qd = super().read()
            return (t - 30 * T if self.reads > 30 else t), q, qd

    io = Restarting(["ok"] * 80)
    loop = ControlLoop(controller("suction"), io)
    with pytest.warns(UserWarning, match=r"tick 30: .* 0\.0 s is earlier than the last good one \(0\.029 s\).* "
                                        r"reset\(\)"):
        loop.run(40)
    flags = loop.recorder.arrays()["flags"]
    assert np.all(flags[30:40] & FLAGS["clock"]) and not np.any(flags[:30] & FAULTS)
    loop.reset()
    loop.run(40)
    assert not np.any(loop.recorder.arrays()["flags"][-40:] & FAULTS)


@pytest.mark.parametrize("field, value", [("stale_after", 0), ("stale_after", 2.5), ("catch_up", -1),
                                          ("catch_up", True), ("confirm_leap", -1), ("confirm_leap", 1.5)])
def test_a_stale_count_or_catch_up_that_is_not_a_whole_number_is_refused_naming_it(field, value):
    with pytest.raises(InvalidParameter, match=rf"limits\.{field} must be a whole number >= [01], got"):
        ControlLoop(controller("computed torque"), Hostile([]), limits=SafetyLimits(**{field: value}))


@pytest.mark.parametrize("delay", [0.0, 1e-3])
def test_a_write_the_driver_refuses_is_raised_after_its_tick_is_recorded_and_the_clocks_stay_together(delay):
    """io.write raising left the controller a tick ahead of the loop (loop.k 10, controller.tick 11), and every
    later step off its table's grid (the slow path, a warning). Now the tick is recorded, flagged unwritten and
    void, the error raised after it; the next ticks are on the grid, and the certificate is proven again. With a
    declared delay the held torque, written before the step, is the one refused."""
    io = Hostile(["ok"] * 10 + ["unwritten"] + ["ok"] * 69)
    c = SuctionController(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=T,
                          sampling_delay=delay)
    loop = ControlLoop(c, io)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an off-grid step would warn
        for _ in range(10):
            loop.tick()
        with pytest.raises(OSError, match="refused the command"):
            loop.tick()
        assert loop.k == c.tick == 11 and loop.recorder.size == 11
        for _ in range(69):
            loop.tick()
    flags = loop.recorder.arrays()["flags"]
    assert flag_names(int(flags[10])) == ["uncertified", "unwritten"] and loop.counts["unwritten"] == 1
    assert c.off_grid_ticks == 0 and not np.any(flags[11:] & FAULTS)
    mask = certified_ticks(loop.result())
    np.testing.assert_array_equal(flags & FLAGS["uncertified"] == 0, mask)
    assert not mask[10] and mask[-1]
