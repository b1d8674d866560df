"""The rehearsal of a tick (the contract's optional ``rehearse``; ``ControlLoop.rehearse``, ``run_realtime``'s
``rehearse``): it computes the next step and changes nothing. A controller rehearsed before every step steps bit
for bit as its twin that never is, over every path of its tick (on and off the tick grid, past a cyclic table,
the delay's command ring, a payload in pieces, the simplified law, on-line estimation, computed torque with
integral action, PD, a user's wrapped object); a suction controller's rehearsal is the very tick its step then
computes (its record row); a paced loop rehearses each tick at its lead, on the last good measurement, and writes
the torques of a loop that does not."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import PD, ComputedTorque, EstimatingSuction, SuctionController
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.runtime import ControlLoop, RehearsalLead
from robosmc.simulation import Plant, SimulatedIO
from robosmc.trajectories import Sinusoid, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

# every 37th tick is stepped off the tick grid on purpose (the off-grid rows' path), which a suction controller
# warns of once (tests/test_tick_state.py tests that warning)
pytestmark = pytest.mark.filterwarnings("ignore:.*not tick .* time:UserWarning")

ARM, MOTION = load("lkc3"), lkc_trajectory()
UNC = ModelUncertainty.links(ARM, 0.05, payload=0.05)
CYCLE = Sinusoid((0.4, -0.1, 0.2), (0.1, 0.1, 0.1), (5.0, 5.0, 5.0), duration=0.2, period=0.2)
T = 1e-3


class UserLaw:
    """A user's object with the contract and a rehearse of its own (a PD law that counts its steps)."""

    n, periods, name = 3, (T,), "user"

    def __init__(self):
        self.steps = self.rehearsals = 0

    def reset(self):
        self.steps = 0

    def step(self, t, q, qd):
        self.steps += 1
        return -40.0 * (np.asarray(q) - MOTION.evaluate(t)[0]) - 4.0 * np.asarray(qd) + self.steps * 1e-6

    def rehearse(self, t, q, qd):
        self.rehearsals += 1

    def signals(self):
        return {}

    def describe(self):
        return {"name": self.name}


MAKERS = {
    "exact": lambda: SuctionController(UNC, MOTION, bandwidth=20.0, period=T),
    "exact, a 1-ms delay": lambda: SuctionController(UNC, MOTION, bandwidth=20.0, period=T, sampling_delay=T),
    "exact, past a cyclic table": lambda: SuctionController(UNC, CYCLE, bandwidth=20.0, period=T, cyclic=True,
                                                             balance="static"),
    "exact, a payload in pieces": lambda: SuctionController(UNC.in_pieces(4), MOTION, bandwidth=20.0, period=T),
    "simplified": lambda: SuctionController(UNC, MOTION, bandwidth=20.0, period=T, gains="simplified"),
    "estimating": lambda: EstimatingSuction(UNC, MOTION, bandwidth=20.0, period=T, acceleration_max=200.0),
    "estimating, learning after the write": lambda: EstimatingSuction(UNC, MOTION, bandwidth=20.0, period=T,
                                                                      acceleration_max=200.0, learn="after_write"),
    "estimating, its declaration contradicted": lambda: EstimatingSuction(UNC, MOTION, bandwidth=20.0, period=T,
                                                                          acceleration_max=200.0),
    "computed torque, integral": lambda: ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T, integral=True),
    "pd": lambda: PD(ARM, MOTION, bandwidth=20.0, period=T),
    "a user's object": lambda: ControlLoop(UserLaw(), SimulatedIO(Plant(ARM), T, *MOTION.evaluate(0.0)[:2]))
    .controller,
}


LEARNING = ("estimating", "estimating, learning after the write")  # on the grid: their data fit the declaration
TRUE = Perturbation.uniform(3, mass=1.02, inertia=1.02, payload=0.03).apply(ARM)  # inside UNC


def states(kind: str, ticks: int = 300, seed: int = 1):
    """The ticks ``(t, q, q̇)`` of a closed-loop run of ``kind`` on a plant inside the declared set, every 37th
    read at a time off the tick grid (the off-grid rows), but for the estimating controller, which learns from them
    (read off the grid, its commands are not those the plant was run with: the data then contradict its
    declaration, the case named so)."""
    loop = ControlLoop(MAKERS[kind](), SimulatedIO(Plant(TRUE), T, *MOTION.evaluate(0.0)[:2], seed=seed))
    loop.run(ticks)
    rec = loop.recorder.arrays()
    for k in range(ticks):
        off = 0.3 * T if k % 37 == 11 and kind not in LEARNING else 0.0
        yield k * T + off, rec["q"][k], rec["qd"][k]


@pytest.mark.parametrize("kind", list(MAKERS))
def test_a_controller_rehearsed_before_every_step_steps_bit_for_bit_as_one_never_rehearsed(kind):
    """Both step the same 300 ticks (past the 0.2-s cyclic table's end); one is rehearsed before each step,
    twice: at the last state and at another one. Torques, every signal, the tick counter and an estimator's box
    are the same bits."""
    plain, rehearsed = MAKERS[kind](), MAKERS[kind]()
    rng = np.random.default_rng(3)
    last = None
    taus = {id(plain): [], id(rehearsed): []}
    for t, q, qd in states(kind):
        if last is not None:
            rehearsed.rehearse(t, *last)
            rehearsed.rehearse(t, q + 0.05 * rng.standard_normal(3), qd + 0.5 * rng.standard_normal(3))
        for c in (plain, rehearsed):
            taus[id(c)].append(c.step(t, q, qd))
        last = (q, qd)
    np.testing.assert_array_equal(taus[id(plain)], taus[id(rehearsed)])
    a, b = plain.signals(), rehearsed.signals()
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert plain.tick == rehearsed.tick == 300
    if kind in LEARNING:
        plain.after_write(), rehearsed.after_write()  # the last tick's learning, after the write
        assert plain.estimator.used == rehearsed.estimator.used > 250  # it learnt, and from the same intervals
        np.testing.assert_array_equal(plain.estimator.lower, rehearsed.estimator.lower)
        np.testing.assert_array_equal(plain.estimator.upper, rehearsed.estimator.upper)
        assert np.any(plain.estimator.upper - plain.estimator.lower < 2.0)  # the box did shrink
    if kind == "estimating, its declaration contradicted":
        assert plain.contradicted_at == rehearsed.contradicted_at is not None
    if kind == "a user's object":
        assert rehearsed.inner.rehearsals == 2 * 299 and plain.inner.rehearsals == 0  # forwarded, each time


@pytest.mark.parametrize("kind", ["exact", "exact, a 1-ms delay", "exact, past a cyclic table",
                                  "exact, a payload in pieces", "simplified"])
def test_a_suction_rehearsal_is_the_tick_its_step_then_computes(kind):
    """The rehearsal's own record row (its scratch state's) equals the row the step at the same ``(t, q, q̇)``
    records: every gain, margin, Φ, bound and the delay's premise ratio, to the bit (a rehearsal that computed
    nothing, or another tick, fails)."""
    c = MAKERS[kind]()
    rows = 0
    for t, q, qd in states(kind, 260, seed=2):
        c.rehearse(t, q, qd)
        rehearsal = c._scratch.record.rows[0].copy()
        c.step(t, q, qd)
        np.testing.assert_array_equal(rehearsal, c._record.rows[c._record.count - 1])
        rows += 1
    assert rows == 260 and c._scratch.record.count == 1


def paced(rehearse, controller, ticks: int = 40, took: float = 5e-5):
    """``run_realtime`` on a fake clock (each reading 1 µs on, a step 0.1 ms, a rehearsal ``took`` s); returns the
    loop, the calls ``(clock at the call, t, q)`` of the controller's rehearsal, the run's result and timings."""
    now = [0.0]

    def clock():
        now[0] += 1e-6
        return now[0]

    def sleep(dt):
        now[0] += max(dt, 0.0)

    calls = []
    inner = controller._step

    def step(t, q, qd):
        now[0] += 1e-4
        return inner(t, q, qd)

    def rehearsal(t, q, qd):
        calls.append((now[0], t, np.array(q)))
        now[0] += took

    controller._step, controller.rehearse = step, rehearsal
    loop = ControlLoop(controller, SimulatedIO(Plant(ARM), T, *MOTION.evaluate(0.0)[:2]))
    timings = np.zeros((ticks, 3))
    out = loop.run_realtime(ticks, clock=clock, sleep=sleep, rehearse=rehearse, timings=timings)
    return loop, calls, out, timings


def test_a_paced_loop_rehearses_each_next_tick_at_its_lead_on_the_last_measurement_and_writes_the_same():
    ref, none, _, _ = paced(0.0, ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T, integral=True))
    loop, calls, out, timings = paced(2e-4, ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T, integral=True))
    assert none == [] and len(calls) == 39  # before every tick but the first
    q = loop.recorder.arrays()["q"]
    for k, (at, t, q_rehearsed) in enumerate(calls, start=1):
        assert t == k * T  # the next tick's own time, from its counter
        np.testing.assert_array_equal(q_rehearsed, q[k - 1])  # the last good measurement
        assert k * T - 2e-4 <= at <= k * T - 2e-4 + 5e-6  # at its lead before the tick (the clock's 1-µs steps)
    np.testing.assert_array_equal(loop.recorder.arrays()["tau"], ref.recorder.arrays()["tau"])
    assert out["rehearsals_late"] == 0 and out["deadline_misses"] == 0
    np.testing.assert_allclose(timings[1:, 2], 5e-5, rtol=0, atol=3e-6)  # the third column: each rehearsal
    assert timings[0, 2] == 0.0


def test_a_late_rehearsal_is_counted_a_failing_one_changes_nothing_and_the_lead_is_checked():
    loop, calls, out, _ = paced(3e-5, ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T))  # 50 µs past a 30-µs
    assert out["rehearsals_late"] == len(calls) == 39  # lead: each rehearsal ends after its tick was due
    ref = ControlLoop(ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T),
                      SimulatedIO(Plant(ARM), T, *MOTION.evaluate(0.0)[:2]))
    ref.run(10)

    class Failing(ComputedTorque):
        def rehearse(self, t, q, qd):
            raise ZeroDivisionError("singular")

    loop = ControlLoop(Failing(ARM, MOTION, bandwidth=20.0, period=T), SimulatedIO(Plant(ARM), T,
                                                                                   *MOTION.evaluate(0.0)[:2]))
    assert loop.rehearse() == 0.0  # nothing measured yet: nothing to rehearse
    for _ in range(10):
        loop.tick()
        loop.rehearse()
    assert loop.rehearsals_failed == 10
    np.testing.assert_array_equal(loop.recorder.arrays()["tau"], ref.recorder.arrays()["tau"])
    for bad in (1e-3, 2e-3, -1e-4):
        with pytest.raises(InvalidParameter, match="rehearse"):
            loop.run_realtime(2, rehearse=bad)


def test_a_rehearsal_outside_the_declared_set_leaves_the_certificate_of_the_run_as_it_was():
    """On a plant inside the declared set the rehearsed loop's live certificate and the controller's bounds are
    the unrehearsed one's, tick for tick, with rehearsals at states far off (the estimator's premise fails
    there, the law's bounds are other ones): nothing of them reaches the run."""
    runs = []
    for far in (None, 0.3):
        ctrl = MAKERS["estimating"]()
        loop = ControlLoop(ctrl, SimulatedIO(Plant(TRUE), T, *MOTION.evaluate(0.0)[:2]))
        certified = []
        for k in range(250):
            if far is not None and k:
                ctrl.rehearse(k * T, loop._good[0] + far, loop._good[1] - 10 * far)
            loop.tick()
            certified.append(loop.certified)
        runs.append((loop.recorder.arrays()["tau"], ctrl.signals()["precision_bound"], certified))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2] and sum(runs[0][2]) > 200


def test_an_automatic_lead_follows_the_rehearsals_own_time():
    """``rehearse="auto"``: from 0.2 T, each 64 rehearsals the lead becomes three times their median (within
    [0.05 T, 0.5 T]): rehearsals of 0.25 ms are late while the lead is 0.2 ms, the first 64, and never after
    (0.5 ms, the cap); of 0.01 ms, the lead falls to 0.05 ms (the floor). A fixed lead stays; a word other than
    "auto" is refused, naming what works."""
    loop, calls, out, timings = paced("auto", ComputedTorque(ARM, MOTION, bandwidth=20.0, period=T), 200, 2.5e-4)
    assert len(calls) == 199 and out["rehearsals_late"] == RehearsalLead.WINDOW == 64
    leads = [k * T - at for k, (at, _, _) in enumerate(calls, start=1)]
    np.testing.assert_allclose(leads[:64], 2e-4, rtol=0, atol=5e-6)
    np.testing.assert_allclose(leads[64:], 5e-4, rtol=0, atol=5e-6)
    assert out["deadline_misses"] == 0
    lead = RehearsalLead("auto", T)
    for _ in range(64):
        lead.took(1e-5)
    assert lead.seconds == pytest.approx(0.05 * T)
    for _ in range(64):
        lead.took(1e-4)
    assert lead.seconds == pytest.approx(3e-4)
    fixed = RehearsalLead(1e-4, T)
    for _ in range(128):
        fixed.took(5e-4)
    assert fixed.seconds == 1e-4
    with pytest.raises(InvalidParameter, match="'auto'"):
        RehearsalLead("fast", T)
