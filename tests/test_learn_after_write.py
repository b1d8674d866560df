"""Learning after the write (``EstimatingSuction(learn="after_write")``, the contract's optional ``after_write()``,
issue 27): the estimator's update leaves the step, which then costs the running design's alone; what it learns acts
one tick later, and a contradiction found after the write still voids the certificate from its own tick
(tests/test_runtime.py and tests/test_estimating_suction.py run their contradiction cases in both modes)."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import EstimatingSuction
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.runtime import ControlLoop
from robosmc.simulation import Plant, SimulatedIO, metrics, simulate
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

ARM, MOTION, T = load("lkc3"), lkc_trajectory(), 1e-3
UNC = ModelUncertainty.links(ARM, 0.3, payload=0.3)  # wide: the box shrinks and redesigns within 0.1 s
TRUE = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=0.02).apply(ARM)  # inside UNC
PLANT = Plant(TRUE, delay_samples=1)


def make(learn: str) -> EstimatingSuction:
    return EstimatingSuction(UNC, MOTION, bandwidth=20.0, period=T, sampling_delay=T, acceleration_max=200.0,
                             redesign_period=0.05, learn=learn)


def counted(ctrl: EstimatingSuction) -> dict:
    """Wraps the estimator's update and the controller's step: how many updates ran in all, and inside a step."""
    seen = {"all": 0, "in_step": 0, "stepping": False}
    update, advance = ctrl.estimator.update, ctrl.advance

    def counting_update(*args):
        seen["all"] += 1
        seen["in_step"] += seen["stepping"]
        return update(*args)

    def counting_advance(*args):
        seen["stepping"] = True
        try:
            return advance(*args)
        finally:
            seen["stepping"] = False

    ctrl.estimator.update, ctrl.advance = counting_update, counting_advance
    return seen


def test_after_the_write_no_update_runs_inside_a_step_and_learn_runs_each_one():
    """In a runtime loop, 300 ticks on a plant inside the set: ``"in_step"`` updates inside every step;
    ``"after_write"`` inside none, the loop's ``after_write()`` doing the same number of updates (timed: the loop's
    ``after_write_seconds_max``)."""
    runs = {}
    for learn in ("in_step", "after_write"):
        ctrl = make(learn)
        seen = counted(ctrl)
        loop = ControlLoop(ctrl, SimulatedIO(PLANT, T, *MOTION.evaluate(0.0)[:2]))
        loop.run(300)
        runs[learn] = (seen, ctrl, loop)
    in_step, after = runs["in_step"][0], runs["after_write"][0]
    assert in_step["all"] == in_step["in_step"] > 250
    assert after["in_step"] == 0 and after["all"] == in_step["all"]
    assert runs["after_write"][2].after_write_seconds_max > 0
    assert runs["after_write"][1].contradicted_at is None and runs["after_write"][1].estimator.used > 250


def test_a_loop_that_never_calls_after_write_steps_the_same_torques_and_records_the_same_rows():
    """The controller stepped by hand on a simulated run's states, ``after_write()`` never called (each step does
    the learning its tick before left undone; ``signals()`` the last one): the run's torques and every signal, bit
    for bit."""
    ref = simulate(PLANT, make("after_write"), MOTION, duration=0.4)
    ctrl = make("after_write")
    taus = [ctrl.step(t, q, qd) for t, q, qd in zip(ref.t, ref.q, ref.qd)]
    np.testing.assert_array_equal(taus, ref.tau)
    got = ctrl.signals()
    assert len(ctrl.designs) > 1  # it redesigned on what it learnt
    for name, value in ref.signals.items():
        np.testing.assert_array_equal(got[name], value, err_msg=name)


def test_learning_after_the_write_is_learning_in_the_step_one_tick_later():
    """Both modes on the same plant: up to the first redesign of ``"in_step"`` (tick ``r``) the torques are the
    same bits and so is the box recorded after each tick's update, ``r`` included; ``"after_write"`` redesigns at
    ``r`` or ``r + 1`` (its step sees the box of the update before), and both runs hold their certificate."""
    runs = {learn: (simulate(PLANT, c := make(learn), MOTION, duration=0.6), c) for learn in ("in_step",
                                                                                          "after_write")}
    (a, ca), (b, cb) = runs["in_step"], runs["after_write"]
    assert len(ca.designs) > 1 and len(cb.designs) > 1
    r = int(round(ca.designs[1][0] / T))
    assert 0 < r < a.t.size - 1
    np.testing.assert_array_equal(a.tau[:r], b.tau[:r])
    assert not np.array_equal(a.tau[r], b.tau[r]) or int(round(cb.designs[1][0] / T)) == r
    for name in ("estimate_lower", "estimate_upper"):
        np.testing.assert_array_equal(a.signals[name][: r + 1], b.signals[name][: r + 1], err_msg=name)
    assert int(round(cb.designs[1][0] / T)) in (r, r + 1)
    for res in (a, b):
        m = metrics(res)
        assert m.violations_while_valid == 0 and m.certified_share > 0.5


@pytest.mark.parametrize("learn", ["in_step", "after_write"])
def test_a_contradiction_voids_its_own_tick_and_the_fallback_design_follows(learn):
    """A 2-kg payload against 0-0.3 kg: the data contradict the set at tick ``k``; ``certificate_void``,
    ``declaration_contradicted`` and ``guaranteed`` say so from ``k`` in both modes (the row ``after_write()``
    amends), the declared box's provisional design runs from ``k`` (``"in_step"``) or ``k + 1``
    (``"after_write"``)."""
    heavy = Perturbation.uniform(3, payload=2.0).apply(ARM)
    ctrl = make(learn)
    res = simulate(Plant(heavy, delay_samples=1), ctrl, MOTION, duration=0.3)
    assert ctrl.contradicted_at is not None
    k = int(round(ctrl.contradicted_at / T))
    sig = res.signals
    assert sig["declaration_contradicted"][k:, 0].all() and not sig["declaration_contradicted"][:k].any()
    assert sig["certificate_void"][k:].all() and not sig["guaranteed"][k:].any()
    np.testing.assert_array_equal(sig["estimate_lower"][k], -1.0)  # the declared box again, from k
    fallback_t, *_, guaranteed = ctrl.designs[-1]
    assert fallback_t == pytest.approx((k + (learn == "after_write")) * T) and guaranteed is False
    assert metrics(res).violations_while_valid == 0


def test_a_bad_learn_mode_is_refused_naming_both():
    with pytest.raises(InvalidParameter, match="'in_step' or 'after_write'"):
        make("later")


def test_an_interruption_told_between_a_step_and_its_learn_is_kept():
    """Stepped by hand on a run's states with ``interrupted(k, "interval")`` before three steps: a controller that
    never has ``after_write()`` called (the interruption then comes before the tick's learning) skips the same
    intervals as one learning after each step: the same torques, boxes and count of intervals used."""
    ref = simulate(PLANT, make("after_write"), MOTION, duration=0.3)
    told = {60, 61, 150}
    ctrls = {"learning": make("after_write"), "never": make("after_write")}
    taus = {name: [] for name in ctrls}
    for k, (t, q, qd) in enumerate(zip(ref.t, ref.q, ref.qd)):
        for name, c in ctrls.items():
            if k in told:
                c.interrupted(k, "interval")
            taus[name].append(c.step(t, q, qd))
            if name == "learning":
                c.after_write()
    np.testing.assert_array_equal(taus["learning"], taus["never"])
    a, b = ctrls["learning"], ctrls["never"]
    b.after_write()  # its last tick's learning, still pending
    # every interval but three told and the first one held under the 1-ms delay (its torque before any command)
    assert a.estimator.used == b.estimator.used == (ref.t.size - 1) - 3 - 1
    np.testing.assert_array_equal(a.signals()["estimate_upper"], b.signals()["estimate_upper"])


class UsersLaw:
    """A user's controller (the contract's members only, no base class) that counts its ``after_write()`` calls
    and what it was last stepped at."""

    n, periods, name = 3, (T,), "users-law"

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.steps, self.after = 0, []

    def step(self, t, q, qd):
        self.steps += 1
        return -40.0 * (np.asarray(q) - MOTION.evaluate(t)[0]) - 4.0 * np.asarray(qd)

    def after_write(self):
        self.after.append(self.steps)  # called once per tick, after that tick's step

    def signals(self):
        return {}

    def describe(self):
        return {"name": self.name}


@pytest.mark.parametrize("where", ["loop", "simulate"])
def test_a_users_controller_gets_after_write_once_a_tick_after_its_step(where):
    """The contract's optional ``after_write()`` on an object that is not a robosmc controller: the runtime loop
    and the simulator call it once per tick, right after that tick's step."""
    law = UsersLaw()
    if where == "loop":
        ControlLoop(law, SimulatedIO(Plant(ARM), T, *MOTION.evaluate(0.0)[:2])).run(50)
    else:
        simulate(Plant(ARM), law, MOTION, duration=0.05)
    assert law.after == list(range(1, 51))
