"""Baseline controllers: the contract, the laws against hand computations, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import PD, ComputedTorque
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic, lkc_trajectory


def test_computed_torque_law_by_hand():
    arm, traj = load("lkc3"), lkc_trajectory()
    lam = 15.0
    ct = ComputedTorque(arm, traj, bandwidth=lam, period=1e-3)
    t, q, qd = 0.7, np.array([0.3, 0.1, 0.4]), np.array([0.2, -0.1, 0.3])
    q_d, qd_d, qdd_d = traj.evaluate(t)
    v = qdd_d - 2 * lam * (qd - qd_d) - lam**2 * (q - q_d)
    np.testing.assert_allclose(ct.step(t, q, qd), arm.inverse_dynamics(q, qd, v), atol=1e-12)


def test_computed_torque_on_the_two_link_closed_form():
    """τ = M v + C q̇ + g with M, C, g written out for the planar 2-link arm (tests/test_models.py), not
    Pinocchio's Newton-Euler pass the law uses."""
    from .test_models import planar2_closed_form

    arm = load("planar2")
    traj = Quintic((0.1, -0.2), (0.9, 0.6), 1.0)
    lam = 12.0
    ct = ComputedTorque(arm, traj, bandwidth=lam, period=1e-3)
    rng = np.random.default_rng(3)
    for t in (0.0, 0.35, 0.8):
        q, qd = rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)
        q_d, qd_d, qdd_d = traj.evaluate(t)
        v = qdd_d - 2 * lam * (qd - qd_d) - lam**2 * (q - q_d)
        M, C, g = planar2_closed_form(q, qd)
        # rounding of two different algorithms on O(10) N·m numbers
        np.testing.assert_allclose(ct.step(t, q, qd), M @ v + C @ qd + g, rtol=1e-12, atol=1e-10)


def test_integral_computed_torque_accumulates_and_resets():
    arm, traj = load("lkc3"), lkc_trajectory()
    lam, T = 10.0, 1e-3
    ct = ComputedTorque(arm, traj, bandwidth=lam, period=T, integral=True)
    q_d, qd_d, qdd_d = traj.evaluate(0.0)
    q = q_d + 0.01
    tau0 = ct.step(0.0, q, qd_d)
    tau1 = ct.step(T, q, traj.evaluate(T)[1])
    qd1, qdd1 = traj.evaluate(T)[1:]
    e1 = q - traj.position(T)
    v1 = qdd1 - 3 * lam**2 * e1 - lam**3 * (0.01 * T)  # ∫e after one sample: e(0) T
    np.testing.assert_allclose(tau1, arm.inverse_dynamics(q, qd1, v1), atol=1e-12)
    ct.reset()
    np.testing.assert_allclose(ct.step(0.0, q, qd_d), tau0, atol=0)
    assert ct.tick == 1


def test_explicit_integral_gain_by_hand():
    """``v = q̈_d - K_v ė - K_p e - K_i ∫e`` (the LKC effective-gain baseline), ``∫e`` a forward-Euler sum."""
    arm, traj = load("lkc3"), lkc_trajectory()
    T, Kv, Kp, Ki = 1e-3, 150.0, 5100.0, np.diag([1e4, 2e4, 3e4])
    ct = ComputedTorque(arm, traj, period=T, Kv=Kv, Kp=Kp, Ki=Ki)
    q_d0, qd_d0, _ = traj.evaluate(0.0)
    q = q_d0 + np.array([0.01, -0.02, 0.005])
    ct.step(0.0, q, qd_d0)
    q_d1, qd_d1, qdd_d1 = traj.evaluate(T)
    e0, e1 = q - q_d0, q - q_d1
    v1 = qdd_d1 - Kp * e1 - Ki @ (e0 * T)  # ė = 0 at this state
    np.testing.assert_allclose(ct.step(T, q, qd_d1), arm.inverse_dynamics(q, qd_d1, v1), atol=1e-9)
    assert ct.describe()["integral"] and ct.describe()["gains"]["Ki"][2][2] == 3e4
    with pytest.raises(InvalidParameter, match="Ki is given with Kv and Kp"):
        ComputedTorque(arm, traj, period=T, bandwidth=10.0, Ki=1.0)


def test_pd_law_by_hand_and_gravity_compensation():
    arm, traj = load("planar2"), Quintic((0.2, 0.3), (0.5, -0.2), 1.0)
    lam = 8.0
    D = np.diag(arm.mass_matrix([0.2, 0.3]))
    pd = PD(arm, traj, bandwidth=lam, period=1e-3, gravity_compensation=True)
    q, qd = np.array([0.25, 0.2]), np.array([0.1, 0.0])
    q_d, qd_d, _ = traj.evaluate(0.4)
    expected = -lam**2 * D * (q - q_d) - 2 * lam * D * (qd - qd_d) + arm.gravity(q)
    np.testing.assert_allclose(pd.step(0.4, q, qd), expected, atol=1e-12)
    bare = PD(arm, traj, bandwidth=lam, period=1e-3, gravity_compensation=False)
    np.testing.assert_allclose(bare.step(0.4, q, qd), expected - arm.gravity(q), atol=1e-12)


def test_equal_bandwidth_closed_loops():
    """At bandwidth λ both baselines put joint 1's error on e0 (1 + λt) e^{-λt} (double pole at -λ)."""
    arm = load("planar2")
    traj = Quintic((0.0, 0.0), (0.0, 0.0), 1.0)
    lam, e0 = 12.0, 1e-4
    dev = {}
    for C in (PD, ComputedTorque):
        ctrl = C(arm, traj, bandwidth=lam, period=1e-4)
        r = simulate(Plant(arm), ctrl, traj, duration=0.5, q0=[e0, 0.0])
        dev[C.name] = np.abs(r.e[:, 0] - e0 * (1 + lam * r.t) * np.exp(-lam * r.t)).max()
    # computed torque, exact model: only the zero-order hold differs, relative ~ λT/2 = 6e-4
    # (measured 2.3e-8 absolute); PD: the inertia coupling it ignores (off-diagonal of R),
    # measured 3.5e-6, i.e. 3.5% of e0
    assert dev["computed-torque"] < 1e-3 * e0
    assert dev["pd"] < 0.1 * e0


def test_computed_torque_with_a_wrong_model_still_converges_at_rest():
    arm = load("lkc3")
    true = Perturbation.uniform(3, mass=1.2, inertia=1.2).apply(arm)
    traj = Quintic((0.1, 0.2, 0.3), (0.1, 0.2, 0.3), 1.0)
    ct = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3, integral=True)
    res = simulate(Plant(true), ct, traj, duration=3.0)
    assert np.abs(res.e[-1]).max() < 1e-5  # integral action removes the gravity error


def test_bad_controller_input():
    arm, traj = load("lkc3"), lkc_trajectory()
    with pytest.raises(InvalidParameter, match="bandwidth must be finite and > 0"):
        ComputedTorque(arm, traj, bandwidth=-3.0, period=1e-3)
    with pytest.raises(InvalidParameter, match=r"periods\[0\] must be finite and > 0"):
        PD(arm, traj, bandwidth=3.0, period=0.0)
    with pytest.raises(InvalidParameter, match="trajectory has 2 joints, model 'lkc3' has 3"):
        PD(arm, Quintic((0, 0), (1, 1), 1.0), bandwidth=3.0, period=1e-3)


def test_computed_torque_compensates_the_file_friction_and_is_then_told_of_it():
    """``τ = R̂ v + ĥ + f̂(q̇)`` with the geared PUMA's file friction; the undeclared report then lists no friction
    for it, and does for computed torque without it."""
    from robosmc.simulation import undeclared
    from robosmc.uncertainty import NominalFriction

    arm = load("puma560")
    traj = Quintic(tuple(np.zeros(6)), tuple(np.full(6, 0.3)), 1.0)
    fr = NominalFriction.of_file(arm)
    with_f = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3, friction=fr)
    without = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3)
    q, qd = np.full(6, 0.1), np.array([0.5, -0.2, 0.0, 1e-3, -0.3, 2.0])
    expected = arm.viscous_friction * qd + arm.coulomb_friction * np.tanh(qd / 0.01)  # by hand
    np.testing.assert_allclose(with_f.step(0.0, q, qd) - without.step(0.0, q, qd), expected, atol=1e-9)
    plant = Plant(arm, viscous_friction=arm.viscous_friction, coulomb_friction=arm.coulomb_friction)
    kinds = {u.kind for u in undeclared(plant, without)}
    assert {"viscous_friction", "coulomb_friction"} <= kinds
    assert not {"viscous_friction", "coulomb_friction"} & {u.kind for u in undeclared(plant, with_f)}
    with pytest.raises(InvalidParameter, match="friction is for 6 joints, the model has 3"):
        ComputedTorque(load("lkc3"), lkc_trajectory(), bandwidth=20.0, period=1e-3, friction=fr)


def test_the_signal_log_is_the_list_of_its_samples_across_growth_clears_and_reserves():
    """SignalLog keeps one growing array per signal and clearing keeps the room: over random sequences of
    records (through several doublings), clears and reserves, what it returns is exactly the samples recorded
    since the last clear, stacked (a plain list of lists kept beside it, the reference), and its last sample is
    the last one recorded; a sample of another shape is refused, naming the signal."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from robosmc.controllers.base import SignalLog

    # mostly records (runs long enough to double the room several times: it starts at 16 rows), some clears
    kinds = st.sampled_from(["record"] * 30 + ["clear", "reserve"])
    ops = st.lists(st.tuples(kinds, st.sampled_from("ab"), st.floats(-1e6, 1e6), st.integers(1, 80)),
                   min_size=100, max_size=300)

    def same(log, reference):
        got = log.arrays()
        assert sorted(got) == sorted(reference)
        for name, samples in reference.items():
            np.testing.assert_array_equal(got[name], np.array(samples, dtype=float))
            np.testing.assert_array_equal(log.last(name), np.array(samples[-1], dtype=float))
        for name in "ab":
            assert (log.last(name) is None) == (name not in reference)

    @settings(max_examples=30)
    @given(ops)
    def check(sequence):
        log, reference = SignalLog(), {}
        for kind, name, x, ticks in sequence:
            if kind == "record":
                value = [x, -x] if name == "a" else x  # "a" two columns, "b" a scalar
                log.record(name, value)
                reference.setdefault(name, []).append(value)
            elif kind == "clear":
                same(log, reference)  # what the clear drops was all there
                log.clear()
                reference = {}
            else:
                log.reserve(ticks)
                same(log, reference)  # a reserve keeps every sample
        same(log, reference)

    check()
    log = SignalLog()
    log.record("s", [1.0, 2.0])
    with pytest.raises(InvalidParameter, match="signal 's'"):
        log.record("s", [1.0, 2.0, 3.0])
    returned = log.arrays()["s"]
    returned[0, 0] = 9.0  # the arrays returned are copies: the log's own rows stay
    assert log.arrays()["s"][0, 0] == 1.0
