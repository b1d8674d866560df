"""Suction control of manipulators: the sliding condition pointwise, the certificate in simulation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.design import closed_loop, dynamic_balance_rate, predict_precision
from robosmc.errors import InvalidParameter
from robosmc.models import load
from robosmc.simulation import Plant, metrics, simulate
from robosmc.trajectories import Quintic, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

PUMA_TRAJ = Quintic((0.0, -0.6, 0.6, 0.0, 0.4, 0.0), (0.8, 0.0, -0.2, 1.2, -0.4, 1.5), 1.5)


def setups():
    lkc = load("lkc3")
    puma = load("puma560_dd")
    return {
        "lkc3": (ModelUncertainty.links(lkc, 0.15, payload=0.05, viscous=0.01, coulomb=0.02), lkc_trajectory()),
        "puma560_dd": (ModelUncertainty.links(puma, 0.15, payload=1.0), PUMA_TRAJ),
    }


def sliding_check(ctrl, unc, traj, true, rng, *, tv=False, friction=True, size=1.0, focus=None):
    """Evaluate the law at a random state and return, per joint outside its layer, s ṡ - (Φ̇ - η)|s|."""
    n, T = unc.n, ctrl.periods[0]
    ticks = int(traj.duration / T)
    k = int(rng.integers(0, ticks))
    t = k * T
    q_d, qd_d, qdd_d = traj.evaluate(t)
    lam = ctrl.bandwidth * (rng.uniform(0.7, 1.3, n) if tv else 1.0)  # λ per joint
    lam_dot = rng.uniform(-20, 20, n) if tv else np.zeros(n)
    phi0 = ctrl.static_thickness if ctrl.balance == "static" else ctrl.desired_gains(k, t)[1] / lam
    ctrl.reset()
    ctrl.set_state(tick=k, bandwidth=lam, bandwidth_rate=lam_dot)
    if ctrl.balance != "static":
        ctrl.set_state(thickness=phi0 * rng.uniform(0.3, 3.0, n))
    phi = ctrl.thickness
    # errors scaled so that |s| is up to a few Φ (most joints end up outside their layers)
    size = np.full(n, size)
    if focus is not None:  # one joint far outside its layer, the others well inside
        size[focus] *= 40
    ie = size * rng.normal(0, 1, n) * phi / lam**2
    e = size * rng.normal(0, 1, n) * phi / lam
    ed = size * rng.normal(0, 1, n) * phi
    ctrl.set_state(integral_error=ie)
    q, qd = q_d + e, qd_d + ed
    tau = ctrl.step(t, q, qd)
    sig = {key: v[-1] for key, v in ctrl.signals().items()}
    s, Phi, kd, beta = sig["s"], sig["Phi"], sig["k_desired"], sig["beta"]
    fr = (unc.viscous * qd + unc.coulomb * np.tanh(qd / 0.01)) * rng.uniform(0, 1, n) if friction else 0.0
    qdd = true.forward_dynamics(q, qd, tau - fr)
    # ṡ of s = ė + 2λe + λ²∫e with λ(t): by hand, independent of the controller's algebra
    s_dot = (qdd - qdd_d) + 2 * lam * ed + lam**2 * e + 2 * lam_dot * e + 2 * lam * lam_dot * ie
    if ctrl.balance == "static":
        phi_dot = np.zeros(n)
    else:
        phi_dot = np.array([dynamic_balance_rate(p, kk, b, lm) for p, kk, b, lm in zip(Phi, kd, beta, lam)])
    out = np.abs(s) > Phi
    if ctrl.rho > 1:  # Remark 2: only where every other |s_j| <= Φ_j/ρ and the certificate is not void
        out &= (sig["scaling_premise"] == 1) & (sig["certificate_void"][0] == 0)
    return (s * s_dot - (phi_dot - ctrl.eta) * np.abs(s))[out], s[out]


@pytest.mark.parametrize("name", ["lkc3", "puma560_dd"])
@pytest.mark.parametrize("balance", ["static", "dynamic", "time-varying-lambda"])
def test_exact_gains_satisfy_the_sliding_condition_pointwise(name, balance):
    unc, traj = setups()[name]
    kw = dict(lambda_desired=lambda t: 20.0) if balance == "time-varying-lambda" else {}
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, gains="exact", balance=balance, **kw)
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(120):
        true = unc.sample(rng)
        margin, s = sliding_check(ctrl, unc, traj, true, rng, tv=balance == "time-varying-lambda")
        checked += margin.size
        # (26) with rounding: the terms are O(|s| k), compared to 1e-9 of their size
        assert np.all(margin <= 1e-9 * (1 + np.abs(s) * 1e3)), margin
    assert checked > 100  # many joint-states outside their layers were tested


def test_sliding_condition_fails_for_a_plant_outside_the_declared_set():
    """The same 150 seeded states with plants drawn 4x outside the declared set and inside it: outside, (26) fails
    at some joint-states by far more than rounding (measured: 12 of 622, worst 0.21 of the terms' size against the
    1e-9 the pointwise test allows); inside, at none of the same states."""
    unc, traj = setups()["puma560_dd"]
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, gains="exact", balance="dynamic")
    counts = {}
    for scale in (4.0, 1.0):
        rng = np.random.default_rng(2)
        checked = failed = 0
        worst = -np.inf
        for _ in range(150):
            margin, s = sliding_check(ctrl, unc, traj, unc.sample(rng, scale=scale), rng)
            checked += margin.size
            failed += int(np.count_nonzero(margin > 1e-9 * (1 + np.abs(s) * 1e3)))
            worst = max(worst, float((margin / (1 + np.abs(s) * 1e3)).max(initial=-np.inf)))
        counts[scale] = (checked, failed, worst)
    (checked, failed, worst), (checked_in, failed_in, _) = counts[4.0], counts[1.0]
    assert checked > 300 and checked_in > 300  # joint-states outside their layers, where (26) is required
    assert failed >= 5 and worst > 1e-3, counts  # a margin of 2x on the count, 200x on the size
    assert failed_in == 0, counts


def test_simplified_and_exact_gains_agree_on_the_desired_trajectory():
    """On X_d every sat is zero: both gains give the corrected (50), by two routes (the table built from the
    regressor's direction matrices by ``closed_loop`` vs the kernel's Jacobian products at the measured state).
    The hold's cover is part of it (the gains exceed ``desired_gain``'s, which has none, by more than 1%), and
    what it covers is what happens: along a run inside the set the command's change over a period stays within
    the covered δ̄ at every tick (``delay_premise_ratio <= 1``), where a plant delay the design does not declare
    breaks it (the premise can fail)."""
    from robosmc.design import desired_gain

    unc, traj = setups()["puma560_dd"]
    t = 0.37
    q_d, qd_d, qdd_d = traj.evaluate(t)
    k = {}
    for gains in ("exact", "simplified"):
        ctrl = SuctionController(unc, traj, bandwidth=15.0, period=1e-3, gains=gains, balance="static")
        ctrl.set_state(tick=370)
        ctrl.step(t, q_d, qd_d)
        k[gains] = ctrl.signals()["k"][-1]
    np.testing.assert_allclose(k["simplified"], k["exact"], rtol=1e-10)
    uncovered, _, _ = desired_gain(ctrl.uncertainty, q_d, qd_d, qdd_d, t, ctrl.eta)
    assert np.all(k["exact"] > 1.01 * uncovered), k["exact"] / uncovered
    ratios = {}
    for delay in (0, 2):
        true = unc.sample(np.random.default_rng(3))
        ctrl = SuctionController(unc, traj, bandwidth=15.0, period=1e-3, balance="static")
        res = simulate(Plant(true, delay_samples=delay), ctrl, traj, duration=traj.duration)
        ratios[delay] = float(res.signals["delay_premise_ratio"].max())
    assert ratios[0] <= 1.0 < ratios[2], ratios


@pytest.mark.parametrize("name", ["lkc3", "puma560_dd"])
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_certificate_holds_in_simulation(name, seed):
    unc, traj = setups()[name]
    true = unc.sample(np.random.default_rng(seed))
    plant = Plant(true, viscous_friction=unc.viscous * 0.8, coulomb_friction=unc.coulomb * 0.8)
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, gains="exact", balance="dynamic")
    res = simulate(plant, ctrl, traj, duration=traj.duration + 0.3, seed=seed)
    settle = 0.3  # a few time constants 1/λ of the s-dynamics
    m = metrics(res, settle_time=settle)
    assert m.bound_violations == 0, (m.max_error_after_settle, m.predicted_bound)
    inside = np.abs(res.signals["s_over_Phi"][res.t >= settle])
    assert inside.max() <= 1.0 + 1e-6


def test_prediction_matches_the_controllers_own_boundary_layers():
    unc, traj = setups()["lkc3"]
    pred = predict_precision(unc, traj, bandwidth=20.0, period=1e-3, balance="dynamic")
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, balance="dynamic")
    res = simulate(Plant(unc.nominal), ctrl, traj, duration=traj.duration)
    # on the exact nominal plant the state stays near X_d: the same Φ up to β at the actual state
    np.testing.assert_allclose(res.signals["Phi"], pred.Phi[: res.t.size], rtol=1e-3)
    assert "joint 3" in pred.summary()


def test_suction_beats_computed_torque_on_a_wrong_model():
    unc, traj = setups()["lkc3"]
    true = unc.sample(np.random.default_rng(8))
    su = simulate(Plant(true), SuctionController(unc, traj, bandwidth=20.0, period=1e-3), traj, duration=2.0)
    ct = simulate(Plant(true), ComputedTorque(unc.nominal, traj, bandwidth=20.0, period=1e-3), traj, duration=2.0)
    assert np.abs(su.e).max() < 0.5 * np.abs(ct.e).max()


def test_bad_suction_input():
    unc, traj = setups()["lkc3"]
    with pytest.raises(InvalidParameter, match="bandwidth must be finite and > 0"):
        SuctionController(unc, traj, bandwidth=0.0, period=1e-3)
    with pytest.raises(InvalidParameter, match="eta must be finite and > 0 per joint"):
        SuctionController(unc, traj, bandwidth=10.0, period=1e-3, eta=[0.1, 0.0, 0.1])
    with pytest.raises(InvalidParameter, match="gains must be one of"):
        SuctionController(unc, traj, bandwidth=10.0, period=1e-3, gains="magic")
    with pytest.raises(InvalidParameter, match="bandwidth 20 rad/s exceeds the admissible 10.47 rad/s"):
        SuctionController(unc, traj, bandwidth=20.0, period=1e-3, structural_frequency=5.0, strict=True)
    with pytest.warns(UserWarning, match="exceeds the admissible"):
        SuctionController(unc, traj, bandwidth=20.0, period=1e-3, structural_frequency=5.0)
    with pytest.raises(UncertaintyTooLarge, match="spectral radius of P|beta_min"):
        SuctionController(ModelUncertainty.links(load("lkc3"), 0.15, payload=0.5), traj, bandwidth=10.0,
                          period=1e-3)
    with pytest.raises(InvalidParameter, match="needs lambda_desired"):
        SuctionController(unc, traj, bandwidth=10.0, period=1e-3, balance="time-varying-lambda")


def test_decoupled_arm_and_wrist_satisfy_the_sliding_condition():
    """S85 §3.1: two 3-DOF subsystems (block-diagonal R̂), the wrist twice as fast as the arm."""
    unc, traj = setups()["puma560_dd"]
    lam = [15.0, 15.0, 15.0, 30.0, 30.0, 30.0]
    ctrl = SuctionController(unc, traj, bandwidth=lam, period=1e-3, structure=[(0, 1, 2), (3, 4, 5)])
    rng = np.random.default_rng(21)
    checked = 0
    for _ in range(100):
        margin, s = sliding_check(ctrl, unc, traj, unc.sample(rng), rng)
        checked += margin.size
        assert np.all(margin <= 1e-9 * (1 + np.abs(s) * 1e3)), margin
    assert checked > 100
    true = unc.sample(np.random.default_rng(3))
    res = simulate(Plant(true), ctrl, traj, duration=traj.duration + 0.3)
    m = metrics(res, settle_time=0.3)
    assert m.bound_violations == 0
    # the block-diagonal model applies no cross-coupling torque: τ = blockdiag(R̂) u + ĥ with u of (49),
    # u_i = -G_i [c_i u_i0 + k̄_i sat(s_i/Φ_i)], u_i0 = -q̈_di + 2λė_i + λ²e_i, from the recorded signals
    sig = res.signals
    for k in (100, 400, 900):
        q, qd, tau = res.q[k], res.qd[k], res.tau[k]
        q_d, qd_d, qdd_d = traj.evaluate(res.t[k])
        lam_k, beta = sig["lambda"][k], sig["beta"][k]
        u0 = -qdd_d + 2 * lam_k * (qd - qd_d) + lam_k**2 * (q - q_d)
        c = 2 / (beta + 1 / beta)
        u = -sig["G"][k] * (c * u0 + sig["kbar"][k] * np.clip(sig["s"][k] / sig["Phi"][k], -1, 1))
        M, h = unc.nominal.mass_matrix(q), unc.nominal.bias(q, qd)
        blocks = M.copy()
        blocks[:3, 3:] = blocks[3:, :3] = 0.0
        np.testing.assert_allclose(tau, blocks @ u + h, rtol=1e-9, atol=1e-9)
        assert np.abs(M @ u + h - tau).max() > 1e-3 * np.abs(tau - h).max()  # the coupled model would differ


def test_remark2_scaling_restores_admissibility():
    traj = PUMA_TRAJ
    # links ±50%, 0-2 kg: the Remark 1 test fails (with the one-sided β_min it passed at ±34%, 1 kg)
    unc = ModelUncertainty.links(load("puma560_dd"), 0.5, payload=2.0)
    with pytest.raises(UncertaintyTooLarge, match="Remark 1 test"):
        SuctionController(unc, traj, bandwidth=20.0, period=1e-3, scaling="off")
    # at lambda = 40 a 1-ms hold and a 1-ms delay cannot be covered with this large a set (loop gain 1.53,
    # theory §3.3)
    with pytest.raises(UncertaintyTooLarge, match="or lower passes") as info:
        SuctionController(unc, traj, bandwidth=40.0, period=1e-3, balance="static", sampling_delay=1e-3)
    assert info.value.term == "delay"
    ctrl = SuctionController(unc, traj, bandwidth=8.0, period=1e-3, balance="static")
    assert ctrl.perron_root_max > 1 and ctrl.rho == pytest.approx(1.1 * ctrl.perron_root_max)
    plain = predict_precision(unc, traj, bandwidth=8.0, period=1e-3, balance="static")
    scaled = predict_precision(unc, traj, bandwidth=8.0, period=1e-3, balance="static", gain_scale=ctrl.rho)
    np.testing.assert_allclose(ctrl.static_thickness, scaled.Phi[0], rtol=1e-12)
    assert np.all(scaled.Phi[0] > ctrl.rho * plain.Phi[0])  # ρ also scales the hold's loop gain (theory §3.3)
    rng = np.random.default_rng(9)
    checked = 0
    for _ in range(60):
        margin, s = sliding_check(ctrl, unc, traj, unc.sample(rng), rng, friction=False, size=0.05,
                                  focus=int(rng.integers(0, 6)))
        checked += margin.size
        assert np.all(margin <= 1e-9 * (1 + np.abs(s) * 1e3))
    assert checked > 10
    true = unc.sample(np.random.default_rng(4))
    res = simulate(Plant(true), ctrl, traj, duration=traj.duration)
    assert metrics(res, settle_time=0.3).bound_violations == 0
    assert res.signals["scaling_premise"].min() == 1.0
    assert res.signals["certificate_void"].max() == 0.0


def test_bad_structure():
    unc, traj = setups()["puma560_dd"]
    with pytest.raises(InvalidParameter, match="structure must split the joints 0..5"):
        SuctionController(unc, traj, bandwidth=20.0, period=1e-3, structure=[(0, 1, 2), (3, 4)])


def test_time_varying_bandwidth_follows_the_critically_damped_filter_in_closed_form():
    """λ_desired steps from 10 to 20 rad/s at t = 0: the recorded λ is the step response of
    λ̈ + 2λ₀λ̇ + λ₀²λ = λ₀²λ_d, i.e. λ(t) = 20 - 10 (1 + λ₀t) e^{-λ₀t} at the ticks (one sample late: each tick
    records the λ it used), with λ₀ the initial λ; the certificate stays finite while λ moves."""
    unc, traj = setups()["lkc3"]
    ctrl = SuctionController(unc, traj, bandwidth=10.0, period=1e-3, gains="exact", balance="time-varying-lambda",
                             lambda_desired=lambda t: 20.0)
    res = simulate(Plant(unc.sample(np.random.default_rng(3))), ctrl, traj, duration=0.3)
    lam = res.signals["lambda"][:, 0]
    t_used = res.t  # tick k records the λ of tick k, the filter's state after k samples
    expected = 20.0 - 10.0 * (1 + 10.0 * t_used) * np.exp(-10.0 * t_used)
    np.testing.assert_allclose(lam, expected, rtol=1e-9)  # an exact discretisation of a held input
    assert lam[0] == 10.0 and 15.0 < lam[-1] < 20.0
    assert np.all(np.isfinite(res.signals["precision_bound"]))


def test_the_exact_step_is_the_law_of_the_design_bounds_at_the_measured_state():
    """The compiled tick (ĥ from the regressor, h_d, d_max, the Jacobian products, Cholesky, plain loops) against
    the Appendix's law written out in NumPy from the public pieces: Pinocchio's R̂ and ĥ, the compensated
    friction, ``closed_loop`` (the batched R_d route) with the hold's acceleration bound δ̄ of the controller's
    table, LAPACK's solve of (A5). An independent implementation of the same equations, not the compiled
    functions run again (break-check: a gain matrix without ``|sat_j|``, or the static balance's ``k̄ = k``,
    gives another torque)."""
    from dataclasses import replace

    base, traj = setups()["lkc3"]
    extra = replace(base, extra_torque=lambda q, qd, t: 0.05 * np.abs(qd) + 0.01 * (1 + np.sin(t)))
    for unc in (base, extra):
        exact_step_against_closed_loop(unc, traj)


def exact_step_against_closed_loop(unc, traj):
    from dataclasses import replace

    from robosmc.design.delay import DelayAcceleration

    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, gains="exact", balance="dynamic")
    model = ctrl.model
    U = replace(ctrl.uncertainty, extra_acceleration=DelayAcceleration(ctrl.table.dbar, 1e-3))
    assert np.all(ctrl.table.dbar > 0)  # the hold's term is there (so the test sees it)
    rng = np.random.default_rng(5)
    lam, n = ctrl.bandwidth, ctrl.n
    for _ in range(20):
        k = int(rng.integers(0, 1500))
        t = k * 1e-3
        q_d, qd_d, qdd_d = traj.evaluate(t)
        ctrl.reset()
        ctrl.set_state(tick=k, thickness=ctrl.desired_gains(k, t)[1] / lam * rng.uniform(0.5, 2.0, n))
        phi = ctrl.thickness
        ie, e, ed = (rng.normal(0, 1, n) * phi / lam ** p for p in (2, 1, 0))
        ctrl.set_state(integral_error=ie)
        q, qd = q_d + e, qd_d + ed
        tau = ctrl.step(t, q, qd)
        # the law written out in NumPy from the paper (not the compiled functions): (37), (A2)
        s = ed + 2 * lam * e + lam**2 * ie
        u0 = 2 * lam * ed + lam**2 * e - qdd_d
        b = closed_loop(U, q, qd, t, method="rigorous", M=model.mass_matrix(q))
        Q, dh = b.Q, b.dh
        bmin, bmax = (1 + np.diag(Q)) / (1 + 2 * np.diag(Q)), 1 + np.diag(Q)  # one-sided (theory §3.2), (46)
        G, beta = 1 / np.sqrt(bmin * bmax), np.sqrt(bmax / bmin)  # (47), (48)
        c, zeta = 2 / (beta + 1 / beta), (beta - 1 / beta) / (beta + 1 / beta)
        Delta = Q - np.diag(np.diag(Q))  # (A1)
        w = np.clip(s / phi, -1, 1)
        shift = lam * phi / beta - ctrl.desired_gains(k, t)[0]  # k̄ - k of the dynamic balance (27)
        kp = beta * (zeta * np.abs(u0) + dh + Delta @ (G * np.abs(c * u0 + shift * w)) + ctrl.eta)  # (A4)
        A = np.eye(n) - beta[:, None] * Delta * (G * np.abs(w))[None, :]  # (A5)
        assert np.max(np.abs(np.linalg.eigvals(np.eye(n) - A))) < 1  # admissible: no scaling at this state
        gains = np.linalg.solve(A, kp)
        u = -G * (c * u0 + (gains + shift) * w)  # (49)
        ref = model.mass_matrix(q) @ u + model.bias(q, qd) + U.friction.torque(qd)  # (35)
        # two arithmetics of the same equations (Jacobian sums, Cholesky and loops against regressor matrices and
        # LAPACK): agreement to rounding of the torque's size
        np.testing.assert_allclose(tau, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
