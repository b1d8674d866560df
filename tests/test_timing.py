"""Timing: integer ticks, whole-multiple periods, held torque, delays (docs/timing.md)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.errors import InvalidParameter
from robosmc.models import RobotModel, load
from robosmc.simulation import Plant, simulate, tick_ratios, tick_times
from robosmc.timing import tick_time
from robosmc.trajectories import Quintic

from .helpers import OpenLoop, TwoRate


def zero_gravity(name: str) -> RobotModel:
    arm = load(name)
    m = pin.Model(arm.pin_model)
    m.gravity = pin.Motion.Zero()
    return RobotModel(m, name=f"{name} (no gravity)")


def rest(n):
    return Quintic((0.1,) * n, (0.1,) * n, 1.0)


def test_timing_doc_example():
    """The example of docs/timing.md, line by line."""
    assert tick_ratios((0.001, 0.01)) == (1, 10)
    ctrl = TwoRate(2, 0.001, 0.01)
    res = simulate(Plant(load("planar2")), ctrl, rest(2), duration=0.05)
    assert len(ctrl.fast_times) == 50
    assert ctrl.fast_times == [k * 0.001 for k in range(50)]
    assert ctrl.slow_times == [k * 0.001 for k in (0, 10, 20, 30, 40)]
    np.testing.assert_array_equal(res.t, np.arange(50) * 0.001)
    with pytest.raises(InvalidParameter, match=r"periods\[1\] 0.0015 s is not a whole multiple of the fastest "
                                               r"period 0.001 s \(ratio 1.5\)"):
        tick_ratios((0.001, 0.0015))
    # delay: the torque computed at t = 0.010 acts on [0.012, 0.013)
    hits = []

    class Probe(Plant):
        def rhs(self, t, x, tau, d):
            hits.append(tau.copy())
            return super().rhs(t, x, tau, d)

    f = OpenLoop(2, 0.001, lambda t: [round(t * 1000), 0.0])  # command = tick index
    r = simulate(Probe(load("planar2"), delay_samples=2), f, rest(2), duration=0.05)
    np.testing.assert_array_equal(r.tau_applied[12], [10.0, 0.0])
    np.testing.assert_array_equal(r.tau_applied[:2], 0.0)  # initial_torque before the first command arrives
    hits = np.array(hits).reshape(50, 4, 2)  # 4 RK4 stages per tick
    np.testing.assert_array_equal(hits[12], [[10.0, 0.0]] * 4)  # held over the whole interval


def test_tick_times_are_exact_multiples():
    t = tick_times(0.001, 5000)
    assert all(t[k] == k * 0.001 for k in (0, 1, 999, 4999))
    assert t[4999] == 4999 * 0.001  # not an accumulated sum of 0.001


@pytest.mark.parametrize("substeps", [1, 3])
def test_torque_constant_between_ticks_and_call_counts(substeps):
    seen = []

    class Probe(Plant):
        def rhs(self, t, x, tau, d):
            seen.append(tau.copy())
            return super().rhs(t, x, tau, d)

    calls = []

    def f(t):
        calls.append(t)
        return [np.sin(50 * t), np.cos(30 * t)]

    res = simulate(Probe(load("planar2")), OpenLoop(2, 0.002, f), rest(2), duration=0.1, substeps=substeps)
    assert len(calls) == 50
    seen = np.array(seen).reshape(50, 4 * substeps, 2)
    for k in range(50):
        np.testing.assert_array_equal(seen[k], np.broadcast_to(res.tau[k], seen[k].shape))


@pytest.mark.parametrize("delay", [1, 3, 7])
def test_delay_shifts_response_by_exactly_k_periods(delay):
    arm = zero_gravity("planar2")  # at rest with zero torque the state stays exactly put

    def f(t):
        return [2.0, -1.0] if t >= 0.02 else [0.0, 0.0]

    base = simulate(Plant(arm), OpenLoop(2, 1e-3, f), rest(2), duration=0.2)
    late = simulate(Plant(arm, delay_samples=delay), OpenLoop(2, 1e-3, f), rest(2), duration=0.2)
    np.testing.assert_array_equal(late.q[delay:], base.q[:-delay])
    np.testing.assert_array_equal(late.tau, base.tau)  # commanded: unchanged
    np.testing.assert_array_equal(late.tau_applied[delay:], base.tau_applied[:-delay])


def test_bad_periods_and_durations():
    with pytest.raises(InvalidParameter, match=r"periods\[0\] must be finite and > 0"):
        OpenLoop(2, 0.0)
    with pytest.raises(InvalidParameter, match=r"periods\[0\] must be the fastest"):
        TwoRate(2, 0.01, 0.001)
    with pytest.raises(InvalidParameter, match="duration 0.0105 s is not a whole multiple"):
        simulate(Plant(load("planar2")), OpenLoop(2, 0.001), rest(2), duration=0.0105)
    with pytest.raises(InvalidParameter, match="delay_samples must be a whole number >= 0"):
        Plant(load("planar2"), delay_samples=1.5)


@settings(max_examples=40, deadline=None)
@given(period=st.floats(1e-4, 1e-2), ticks=st.integers(1, 5000), substeps=st.integers(1, 16))
def test_a_clock_that_adds_the_period_or_its_substeps_is_read_as_the_tick_grid(period, ticks, substeps):
    """A clock summed as a simulator sums it (``t += T / m``, ``m`` substeps a tick) is read as tick ``k``'s own
    time; a time a thousandth of a period off, either side, is not (it would be at these lengths: the clock's
    drift stays below 16 (k + 1) ulp(k T), under 1e-9 s here, against 1e-7 s or more)."""
    h, t = period / substeps, 0.0
    for _ in range(ticks * substeps):
        t += h
    assert tick_time(t, ticks, period) == ticks * period
    for off in (1e-3 * period, -1e-3 * period):
        assert tick_time(ticks * period + off, ticks, period) is None


def test_a_million_ticks_of_an_added_millisecond_are_still_read_as_the_grid():
    """10^6 additions of 1 ms (1000 s of a user's ``t += T`` loop) drift from 1000 s; still tick 10^6's time."""
    t = 0.0
    for _ in range(1_000_000):
        t += 1e-3
    assert t != 1000.0 and tick_time(t, 1_000_000, 1e-3) == 1000.0
    assert tick_time(1000.0 + 1e-5, 1_000_000, 1e-3) is None  # 1% of a period off: off the grid
