"""The hold and a declared delay covered by the certificate (docs/theory.md §3.3)."""

import re

import numpy as np
import pytest

from robosmc.controllers import SuctionController
from robosmc.design import desired_gain
from robosmc.design.bounds import closed_loop
from robosmc.design.delay import KAPPA, delay_window, feedforward_change
from robosmc.models import load
from robosmc.simulation import Plant, metrics, simulate
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge


def test_the_window_is_one_hold_plus_the_delay_in_samples():
    assert delay_window(1e-3, 0.0) == 1 and delay_window(1e-3, 2e-3) == 3 and delay_window(1e-3, 2.5e-3) == 4


def test_feedforward_change_is_the_largest_change_over_the_window():
    tau = np.array([[0.0], [1.0], [3.0], [2.0]])
    inv = np.tile(np.eye(1), (4, 1, 1)) * 2.0  # R̂⁻¹ = 2
    np.testing.assert_allclose(feedforward_change(tau, inv, 2)[:, 0], [0.0, 2.0, 6.0, 2.0])


def test_the_covered_gains_solve_their_fixed_point():
    """k(X_d) with the hold covered: each joint's gain exceeds the uncovered one by exactly β(I + Q) δ̄ with
    δ̄ = a + 2 λ θ G k (static balance: k̄ = k), checked at ticks from the table's own margins."""
    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    plain = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, balance="static", sampling_delay=0.0)
    late = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, balance="static", sampling_delay=2e-3)
    assert np.all(late.table.k_desired > plain.table.k_desired) and np.all(plain.table.dbar > 0)
    a = feedforward_change(late.table.tau_d, late.table.inverse, 3)
    for k in (0, 400, 1200):
        tb = late.table
        dbar = a[k] + KAPPA * 3e-3 * 20.0 * tb.G[k] * tb.k_desired[k]
        np.testing.assert_allclose(tb.dbar[k], dbar, rtol=1e-12)
        # the uncovered gains (50) plus β (I + Q) δ̄, Q and β from the bounds directly
        q_d, qd_d, qdd_d = traj.evaluate(k * 1e-3)
        kd0, _, _ = desired_gain(unc, q_d, qd_d, qdd_d, k * 1e-3, np.full(3, 0.1))
        Q = closed_loop(unc, q_d, qd_d).Q
        beta = np.sqrt(1 + 2 * np.diag(Q))  # (48) with the one-sided beta_min = (1 + Q_ii)/(1 + 2Q_ii)
        np.testing.assert_allclose(tb.k_desired[k], kd0 + beta * ((np.eye(3) + Q) @ dbar), rtol=1e-9)


def _advised(exc) -> np.ndarray:
    """The λ a delay refusal advises, read as printed."""
    found = re.search(r"lambda = \[([^\]]*)\] rad/s or lower passes", str(exc))
    assert found, str(exc)
    return np.array([float(x) for x in found.group(1).split(",")])


@pytest.mark.parametrize("arm", ["lkc3", "puma560"])
def test_a_refused_delay_advises_a_bandwidth_that_passes_when_followed(arm):
    """The advice is a fixed point: the λ it names, as printed, is designed, and 1.5x that λ is refused. The geared
    PUMA's file friction is compensated: its change over θ joins the loop gain with a part that does not scale
    with λ, so the loop gain is affine in λ, and ``λ / loop gain`` (the advice before) is refused again when
    followed (measured: 88.4 rad/s, from 100 rad/s and a 4-ms delay); the checked advice (69.38) is not."""
    from robosmc.trajectories import Quintic

    if arm == "lkc3":
        unc, traj = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05), lkc_trajectory()
    else:
        unc = ModelUncertainty.links(load("puma560"), 0.05)
        traj = Quintic((0.0, -0.5, 0.5, 0.0, 0.3, 0.0), (0.6, -0.1, 0.1, 0.8, -0.2, 1.0), 1.0)
    kw = dict(period=1e-3, sampling_delay=4e-3)
    with pytest.raises(UncertaintyTooLarge) as info:
        SuctionController(unc, traj, bandwidth=100.0, **kw)
    assert info.value.term == "delay"
    lam = _advised(info.value)
    assert np.all(lam < 100.0)
    ctrl = SuctionController(unc, traj, bandwidth=lam, **kw)  # following it: designed
    assert np.all(np.isfinite(ctrl.table.k_desired))
    with pytest.raises(UncertaintyTooLarge):  # and the advice is not needlessly low: 1.5x is refused again
        SuctionController(unc, traj, bandwidth=1.5 * lam, **kw)
    if arm == "puma560":
        radius = float(re.search(r"loop gain ([0-9.]+) >=", str(info.value)).group(1))
        with pytest.raises(UncertaintyTooLarge, match="or lower passes"):
            SuctionController(unc, traj, bandwidth=0.999 * 100.0 / radius, **kw)


def test_where_no_bandwidth_passes_the_refusal_names_the_bounded_friction_and_its_bandwidth_which_designs():
    """lkc3 with a Coulomb friction of 0.5 N·m in its file, compensated, links ±10% and 0-0.3 kg: the
    compensation's change over θ alone has loop gain >= 1, so no λ passes (loop gain 12 at 20 rad/s). The
    refusal once advised "a shorter period or delay": measured, 10x shorter does not pass (the Coulomb part's
    smoothing v_s is raised in proportion to θ, so its loop gain stays: 12 at 1 ms, 10.2 at 0.1 ms, 10 at 25 µs;
    the 40x case, 8.5 s of design, is not run here). It now names
    the friction bounded instead, with a λ checked to pass: following it designs, and 1.5x that λ is refused."""
    from robosmc.models import RobotModel

    base = load("lkc3")
    pm = base.pin_model.copy()
    pm.friction[:], pm.damping[:] = 0.5, 0.0
    arm = RobotModel(pm, name="lkc3 with coulomb friction", tip_frame=base.tip_frame)
    unc, traj = ModelUncertainty.links(arm, 0.1, payload=0.3), lkc_trajectory()
    with pytest.raises(UncertaintyTooLarge, match="no lambda passes with the friction compensated") as info:
        SuctionController(unc, traj, bandwidth=20.0, period=1e-3)
    assert "shorter period or delay" not in str(info.value)  # the advice that did not work
    with pytest.raises(UncertaintyTooLarge, match="no lambda passes"):  # and why: not even 10x shorter
        SuctionController(unc, traj, bandwidth=20.0, period=1e-4)
    lam = _advised(info.value)
    assert np.all(lam < 20.0)
    bounded = ModelUncertainty.links(arm, 0.1, payload=0.3, file_friction=False, coulomb=0.5 * (1 + 0.25))
    ctrl = SuctionController(bounded, traj, bandwidth=lam, period=1e-3)  # following it: designed
    assert np.all(np.isfinite(ctrl.table.k_desired))
    with pytest.raises(UncertaintyTooLarge, match="or lower passes"):
        SuctionController(bounded, traj, bandwidth=1.5 * lam, period=1e-3)


@pytest.mark.parametrize("delay_samples", [0, 2])
def test_the_certificate_holds_with_the_declared_delay(delay_samples):
    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    true = unc.sample(np.random.default_rng(3))
    hold = load("lkc3").rnea(traj.position(0.0), np.zeros(3), np.zeros(3))  # the arm held before the motion
    plant = Plant(true, delay_samples=delay_samples, initial_torque=hold)
    ctrl = SuctionController(unc, traj, bandwidth=40.0, period=1e-3, sampling_delay=delay_samples * 1e-3)
    res = simulate(plant, ctrl, traj, duration=traj.duration)
    m = metrics(res, settle_time=0.3)
    ratio = res.signals["delay_premise_ratio"]
    assert ratio.max() <= 1.0 and ratio.max() > 0.05  # the premise held, and was checked (not all zeros)
    assert m.certificate_void_from is None and m.bound_violations == 0


def test_a_compensated_friction_adds_its_change_to_the_bound():
    """Geared PUMA (file friction): δ̄ = a + j + 2θλGk + |R̂⁻¹| φ (|q̈_d| + 4k), φ = θ (b̂ + F̂_c/v_s), and the
    Coulomb friction's reversal j = 2λθ (I + Q)|R̂⁻¹| J, J = 2(1 + m)F̂_c (the integral surface: u₀'s error terms
    follow ṡ with 2λ), written out at a few ticks from the model and the bounds themselves (static balance:
    k̄ = k); without the friction term the bound is smaller."""
    from robosmc.trajectories import Quintic

    puma = load("puma560")
    traj = Quintic((0.0, -0.5, 0.5, 0.0, 0.3, 0.0), (0.6, -0.1, 0.1, 0.8, -0.2, 1.0), 1.0)
    ctrl = SuctionController(ModelUncertainty.links(puma, 0.05), traj, bandwidth=20.0, period=1e-3,
                             balance="static")
    tb, fr = ctrl.table, ctrl.uncertainty.friction
    phi = 1e-3 * (fr.viscous + fr.coulomb / fr.velocity_scale)
    a = feedforward_change(tb.tau_d, tb.inverse, 1)
    for k in (0, 300, 700):
        q_d, _, qdd_d = traj.evaluate(k * 1e-3)
        Linv = np.abs(np.linalg.inv(puma.mass_matrix(q_d)))
        layer = KAPPA * 1e-3 * 20.0 * tb.G[k] * tb.k_desired[k]
        friction = Linv @ (phi * (np.abs(qdd_d) + 4.0 * tb.k_desired[k]))
        Q = closed_loop(ctrl.uncertainty, q_d, traj.evaluate(k * 1e-3)[1]).Q
        jump = 2 * 20.0 * 1e-3 * (np.eye(6) + Q) @ Linv @ (2 * (1 + fr.margin) * fr.coulomb)
        np.testing.assert_allclose(tb.dbar[k], a[k] + jump + layer + friction, rtol=1e-9)
        assert np.all(jump > 0)
        assert np.all(friction > 0.1 * layer)  # the friction's term matters on this arm


def test_the_row_sum_shortcut_gives_the_eigenvalues_answer():
    """:func:`loop_gain_below` skips the eigenvalues where the Collatz-Wielandt bounds (the row sums, then a few
    power iterations) settle the answer: it is the exact one's, on random non-negative tables whose loop gains
    straddle the threshold, on reducible ones with the threshold 1e-4 from the largest radius, and on the tables
    of a real design."""
    from robosmc.design.delay import delay_matrix, loop_gain, loop_gain_below

    rng = np.random.default_rng(4)
    for _ in range(200):
        S, B = rng.uniform(0, 1, (30, 4, 4)), rng.uniform(0, 1, (30, 4, 4)) * rng.uniform(0, 1, (30, 1, 1))
        rho = rng.uniform(0.05, 0.6)
        below = rng.uniform(0.3, 1.0)
        assert loop_gain_below(S, B, rho, below) == bool(loop_gain(S, B, rho).max() < below)
    for _ in range(200):  # reducible tables (zero entries, zero rows), the threshold 1e-4 from a tick's radius
        n = int(rng.integers(1, 8))
        S = rng.uniform(0, 1, (40, n, n)) * (rng.uniform(size=(40, n, n)) < 0.4)
        B = rng.uniform(0, 1, (40, n, n)) * (rng.uniform(size=(40, n, n)) < 0.6)
        radius = loop_gain(S, B, 1.0)
        for below in (radius.max() * (1 + 1e-4), radius.max() * (1 - 1e-4), np.median(radius) + 1e-9):
            if below > 0:
                assert loop_gain_below(S, B, 1.0, below) == bool(radius.max() < below)
    ctrl = SuctionController(ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05), lkc_trajectory(),
                             bandwidth=20.0, period=1e-3, sampling_delay=2e-3)
    tb = ctrl.table
    for lam in (20.0, 60.0, 120.0, 200.0):
        B = delay_matrix(tb.G, np.full(3, lam), 3e-3)
        exact = loop_gain(tb.sens, B, ctrl.rho).max()
        assert loop_gain_below(tb.sens, B, ctrl.rho) == bool(exact < 1.0), lam


def test_a_loop_gain_just_above_one_is_printed_above_one():
    """At λ = 10.04 rad/s lkc3's loop gain is 1.000-and-a-little: the refusal printed "loop gain 1 >= 1" (three
    digits); it now prints the digits that show the number is 1 or more."""
    import re

    from robosmc.controllers import SuctionController
    from robosmc.models import load
    from robosmc.trajectories import lkc_trajectory
    from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

    with pytest.raises(UncertaintyTooLarge) as info:
        SuctionController(ModelUncertainty.links(load("lkc3"), 0.1, payload=0.3), lkc_trajectory(),
                          bandwidth=10.04, period=1e-3)
    printed = re.search(r"loop gain ([0-9.e+]+) >= 1", str(info.value)).group(1)
    assert printed != "1" and float(printed) >= 1.0, printed


def test_a_table_whose_rows_repeat_gets_each_ticks_own_loop_gain():
    """:func:`loop_gain` and :func:`loop_gain_below` compute each run of equal rows once
    (:func:`changed_rows`): on tables with held runs (a motion's end), repeats far apart and rows that differ in
    one entry, every tick's radius is its own matrix's, from ``numpy.linalg.eigvals`` one tick at a time, the
    same bits, and the test below a threshold is that of the largest. Break-checked: a row compared with the
    first of the table instead of the one before fails."""
    from robosmc.design.delay import changed_rows, loop_gain, loop_gain_below

    rng = np.random.default_rng(8)
    for _ in range(100):
        ticks, n = int(rng.integers(1, 60)), int(rng.integers(1, 7))
        S, B = rng.uniform(0, 1, (ticks, n, n)), rng.uniform(0, 1, (ticks, n, n))
        for _ in range(3):  # runs of equal rows, a row equal to one far before it, a row nearly equal
            a = int(rng.integers(0, ticks))
            b = int(rng.integers(a, ticks + 1))
            S[a:b], B[a:b] = S[a], B[a]
        if ticks > 3:
            S[-1], B[-1] = S[0], B[0]
            S[1], B[1] = S[0], B[0]
            S[1, 0, 0] = np.nextafter(S[1, 0, 0], 2.0)
        rho = rng.uniform(0.05, 1.0)
        each = np.array([np.max(np.abs(np.linalg.eigvals(rho * S[k] @ B[k]))) for k in range(ticks)])
        np.testing.assert_array_equal(loop_gain(S, B, rho), each)
        M = rho * S @ B
        assert changed_rows(M).sum() == 1 + sum(not np.array_equal(M[k], M[k - 1]) for k in range(1, ticks))
        for below in (each.max() * (1 + 1e-9), each.max() * (1 - 1e-9)):
            assert loop_gain_below(S, B, rho, below) == bool(each.max() < below)
