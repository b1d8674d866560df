"""Design arithmetic: bandwidth limits, balance conditions, bounds, the λ filter."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from robosmc.design import (
    BandwidthFilter,
    BoundaryLayerBound,
    bandwidth_limit,
    dynamic_balance_rate,
    dynamic_balance_step,
    gain_margin_constants,
    initial_boundary_layer,
    layer_width,
    precision_bounds,
    recentre_gain_margin,
    sampling_limit,
    static_boundary_layer,
    structural_limit,
)
from robosmc.errors import InvalidParameter


def test_bandwidth_limits_of_the_paper():
    assert structural_limit(5.0).value == pytest.approx(2 * np.pi / 3 * 5.0)
    assert 10.0 < structural_limit(5.0).value  # the §2.3.1 choice λ = 10 is admissible
    assert sampling_limit(1000.0, delay=1e-3).value == pytest.approx(250.0)  # full-period delay: ν/4
    assert sampling_limit(1000.0).value == pytest.approx(500.0)
    both = bandwidth_limit(structural_frequency=200.0, sampling_rate=1000.0, delay=1e-3)
    assert both.value == pytest.approx(250.0) and "sampling" in both.explanation
    assert "10.47 rad/s" in str(structural_limit(5.0))


def test_balance_arithmetic_and_bounds():
    phi = static_boundary_layer(k_max=6.0, beta=1.5, bandwidth=10.0)
    assert phi.value == pytest.approx(0.9)  # λΦ = βk_max
    eps = layer_width(phi.value, 10.0, 3)
    assert eps == pytest.approx(0.9 / 100)  # ε = Φ/λ^(n-1)
    assert 10.0**3 * eps == pytest.approx(1.5 * 6.0)  # λⁿ ε = β k_max
    np.testing.assert_allclose(precision_bounds(phi.value, 10.0, 3), [0.009, 0.18, 3.6])
    assert initial_boundary_layer(4.0, 2.0, 8.0) == pytest.approx(1.0)
    c, zeta = gain_margin_constants(2.0)
    assert (c, zeta) == pytest.approx((0.8, 0.6))
    # |1 - r c| <= ζ for every r = b/b̂ in [1/β, β], with equality at both ends
    r = np.linspace(0.5, 2.0, 101)
    assert np.abs(1 - r * c).max() == pytest.approx(zeta)


@settings(max_examples=50, deadline=None)
@given(lo=st.floats(0.1, 5.0), ratio=st.floats(1.0, 20.0))
def test_recentring_gives_a_symmetric_margin(lo, ratio):
    hi = lo * ratio
    beta, scale = recentre_gain_margin(lo, hi)
    # b̂/b ∈ [lo, hi]  =>  (scale b̂)/b ∈ [scale lo, scale hi] = [1/β, β]
    assert scale * lo == pytest.approx(1 / beta)
    assert scale * hi == pytest.approx(beta)


@settings(max_examples=40, deadline=None)
@given(phi0=st.floats(0.01, 5.0), k=st.floats(0.1, 10.0), beta=st.floats(1.0, 3.0), lam=st.floats(1.0, 30.0))
def test_dynamic_balance_step_solves_28_29(phi0, k, beta, lam):
    dt = 0.01
    sol = solve_ivp(lambda t, y: [dynamic_balance_rate(y[0], k, beta, lam)], (0, dt), [phi0], rtol=1e-11, atol=1e-13)
    # the exact exponential against an adaptive integration of the switched ODE (rtol 1e-11)
    assert dynamic_balance_step(phi0, k, beta, lam, dt) == pytest.approx(sol.y[0, -1], rel=1e-8, abs=1e-12)


def test_bandwidth_filter_is_critically_damped():
    w, lam0, target, dt = 8.0, 5.0, 12.0, 1e-3
    f = BandwidthFilter(w, initial=lam0, dt=dt)
    t = dt * np.arange(1, 2001)
    got = np.array([f.step(target) for _ in t])
    # step response of λ̈ + 2wλ̇ + w²λ = w² λ_d from rest: λ_d + (λ0 - λ_d)(1 + wt) e^{-wt}
    exact = target + (lam0 - target) * (1 + w * t) * np.exp(-w * t)
    np.testing.assert_allclose(got[:, 0], exact, rtol=1e-12)
    np.testing.assert_allclose(got[:, 1], (target - lam0) * w**2 * t * np.exp(-w * t), rtol=1e-9, atol=1e-12)
    assert got[:, 0].max() <= target  # no overshoot
    f.reset()
    assert f.value == (5.0, 0.0)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_filtered_bound_equals_the_paper_for_a_constant_layer(n):
    b = BoundaryLayerBound(n, 1e-3)
    b.reset(0.7, 6.0)
    for _ in range(500):
        b.step(0.7, 6.0)
    np.testing.assert_allclose(b.bound(0.7, 6.0), precision_bounds(0.7, 6.0, n), rtol=1e-12)


def test_order_three_bound_is_the_exact_l1_gain_for_a_constant_layer():
    """x = ∫e, e = p/(p+λ)² s: ∫|(1 - λt)e^{-λt}| dt = 2/(eλ) and ė: 1 + ∫|λ(λt - 2)e^{-λt}| dt = 2 + 2e⁻² (by hand:
    the integrals split at λt = 1 and 2), against the paper's 2Φ/λ and 4Φ."""
    lam, phi = 6.0, 0.7
    b = BoundaryLayerBound(3, 1e-3)
    hand = [phi / lam**2, 2 / (np.e * lam) * phi, (2 + 2 * np.exp(-2)) * phi]
    np.testing.assert_allclose(b.reset(phi, lam), hand, rtol=1e-12)
    for _ in range(700):
        b.step(phi, lam)
    np.testing.assert_allclose(b.bound(phi, lam), hand, rtol=1e-12)
    assert b.exact


def _adversarial_error(phis, dt, lam, T_end, kernel, derivative, sub=20, past=4.0):
    """|x̃^(i)(T_end)| for s = Φ(τ) sgn(kernel(T_end - τ)) (Φ held per sample, Φ(0) before t = 0), the error chain
    ``[∫e, e]'' = [e, s - 2λe - λ²∫e]`` discretised exactly with s held per sub-step (sign at the sub-step's
    middle)."""
    h = dt / sub
    M = np.array([[0.0, 1.0, 0.0], [-(lam**2), -2 * lam, 1.0], [0.0, 0.0, 0.0]])
    E = expm(M * h)
    z = np.zeros(2)
    for tau in np.arange(-past, T_end - h / 2, h) + h / 2:
        level = phis[0] if tau < 0 else phis[int(tau // dt)]
        z = (E @ np.append(z, level * np.sign(kernel(T_end - tau))))[:2]
    if derivative == 1:
        return abs(z[1])
    smooth = -2 * lam * z[1] - lam**2 * z[0]  # ė = s - 2λe - λ²∫e: the smooth part, >= 0 for this s
    return abs(phis[int(round(T_end / dt))] + smooth)  # s(T_end) = +Φ: the δ part adds


@pytest.mark.parametrize("lam, dt", [(6.0, 1e-3), (10.0, 1e-3), (7.3, 2e-3)])
def test_order_three_bound_is_attained_by_the_worst_s_while_the_layer_moves(lam, dt):
    """The worst s with |s| <= Φ(t) (Φ moving both ways, held per sample) reaches the certificate at the chosen
    tick and never exceeds it: the bound is exact, for e and ė, with the sign change at a fractional sample
    (λ = 6, 7.3) and on one (λ = 10, T = 100 samples). The sub-step sign leaves a second-order loss: rel 1e-4."""
    N = 400
    t = dt * np.arange(N)
    phis = 0.2 + 0.5 * np.exp(-2.0 * t) + 0.1 * np.sin(9.0 * t)
    b = BoundaryLayerBound(3, dt)
    b.reset(phis[0], lam)
    bounds = []
    for pk in phis:
        bounds.append(b.advance(pk, lam))
    K = N - 1
    e_kernel = lambda u: (1 - lam * u) * np.exp(-lam * u)  # noqa: E731
    v_kernel = lambda u: lam * (lam * u - 2) * np.exp(-lam * u)  # noqa: E731
    e_worst = _adversarial_error(phis, dt, lam, K * dt, e_kernel, 1)
    v_worst = _adversarial_error(phis, dt, lam, K * dt, v_kernel, 2)
    assert e_worst <= bounds[K][1] + 1e-12 and e_worst == pytest.approx(bounds[K][1], rel=1e-4)
    assert v_worst <= bounds[K][2] + 1e-12 and v_worst == pytest.approx(bounds[K][2], rel=1e-4)


def test_order_three_bound_falls_back_to_the_majorants_when_lambda_moves():
    b = BoundaryLayerBound(3, 1e-3)
    b.reset(0.7, 6.0)
    assert b.exact
    for _ in range(3000):
        b.step(0.7, 8.0)
    assert not b.exact
    # Φ/λ, 2.5Φ once the switch from λ = 6 has decayed (3 s at rate 8: e^-24 times a polynomial, ~4e-9)
    np.testing.assert_allclose(b.bound(0.7, 8.0), [0.7 / 64, 0.7 / 8, 2.5 * 0.7], rtol=1e-7)
    b.reset(0.7, 8.0)
    assert b.exact


@pytest.mark.parametrize("n", [2, 3])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_filtered_bound_holds_for_any_s_inside_a_moving_layer(n, seed):
    rng = np.random.default_rng(seed)
    lam, dt, N = 8.0, 1e-3, 3000
    t = dt * np.arange(N)
    phi = 0.5 + 0.4 * np.sin(rng.uniform(0.5, 4.0) * t + rng.uniform(0, 6))  # a moving layer
    s = phi * np.clip(np.cumsum(rng.normal(0, 0.2, N)), -1, 1)  # an arbitrary s with |s| <= Φ
    # x̃ from s in companion form: x̃^(n-1) = s - Σ_{i<n-1} C(n-1, i) λ^(n-1-i) x̃^(i), X̃(0) = 0,
    # s held per sample and the chain discretised exactly (augmented matrix exponential)
    m = n - 1
    coef = np.array([comb(m, i) * lam ** (m - i) for i in range(m)])
    M = np.zeros((m + 1, m + 1))
    M[: m - 1, 1:m] = np.eye(m - 1)
    M[m - 1, :m] = -coef
    M[m - 1, m] = 1.0
    E = expm(M * dt)
    bound = BoundaryLayerBound(n, dt)
    bound.reset(phi[0], lam)
    z = np.zeros(m)  # [x̃, ..., x̃^(n-2)]
    for k in range(N):
        xt = np.append(z, s[k] - coef @ z)  # [x̃, ..., x̃^(n-1)]
        B = bound.bound(phi[k], lam)
        assert np.all(np.abs(xt) <= B + 1e-12), (k, xt, B)
        bound.step(phi[k], lam)
        z = (E @ np.append(z, s[k]))[:m]


def test_bad_design_input():
    with pytest.raises(InvalidParameter, match="frequency must be finite and > 0"):
        structural_limit(0.0)
    with pytest.raises(InvalidParameter, match="delay must be finite and >= 0"):
        sampling_limit(1000.0, delay=-1.0)
    with pytest.raises(InvalidParameter, match=r"beta \(gain margin\) must be finite and >= 1"):
        static_boundary_layer(1.0, 0.5, 10.0)
    with pytest.raises(InvalidParameter, match="k_max must be finite and > 0"):
        static_boundary_layer(0.0, 1.0, 10.0)
    with pytest.raises(InvalidParameter, match="bandwidth must be finite and > 0"):
        static_boundary_layer(1.0, 1.0, -10.0)
    with pytest.raises(InvalidParameter, match="boundary_layer must be finite and > 0"):
        precision_bounds(0.0, 10.0, 2)
    with pytest.raises(InvalidParameter, match="beta_max must be >= beta_min"):
        recentre_gain_margin(2.0, 1.0)
    with pytest.raises(InvalidParameter, match="order n must be a whole number >= 1"):
        layer_width(1.0, 1.0, 0)


def test_appendix_conditions_a7_to_a10():
    """(A7)-(A10): with no uncertainty A0' = I and R^-1 R_hat = I; inside the set the true R^-1 R_hat lies in the
    design's bounds and (A7)'s minors agree with the M-matrix test by eigenvalues; a plant far outside the set
    leaves them (the compatibility check can fail)."""
    from robosmc.design import appendix_conditions
    from robosmc.models import load
    from robosmc.trajectories import lkc_trajectory
    from robosmc.uncertainty import ModelUncertainty

    arm, traj = load("lkc3"), lkc_trajectory()
    q, qd, _ = traj.evaluate(0.7)
    exact = appendix_conditions(ModelUncertainty.links(arm, 0.0), arm, q, qd)
    assert np.allclose(exact.a7_minors, 1.0) and exact.a10_det == pytest.approx(1.0) and exact.compatible
    unc = ModelUncertainty.links(arm, 0.1, payload=0.05)
    rng = np.random.default_rng(3)
    outside = []
    for _ in range(20):
        c = appendix_conditions(unc, unc.sample(rng), q, qd)
        assert c.a7 and c.a8_det > 0 and c.a10_det > 0 and c.compatible
        outside.append(appendix_conditions(unc, unc.sample(rng, scale=4.0), q, qd).compatible)
    assert not all(outside)


def test_a7_by_leading_minors_is_the_m_matrix_test_by_eigenvalues():
    """``A₀' = diag(β_min) - Δ`` is a Z-matrix, so its leading principal minors are all positive exactly when
    its eigenvalues all have a positive real part: the two forms decide (A7) alike at every state of growing
    declarations on the PUMA, where (A7) holds and where it fails (both seen: break-check, a test on one minor
    alone disagrees at the failing states)."""
    from robosmc.design import appendix_conditions, gain_margins
    from robosmc.models import load
    from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

    arm = load("puma560_dd")
    rng = np.random.default_rng(0)
    seen = {True: 0, False: 0}
    for r in (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6):
        unc = ModelUncertainty.links(arm, r, payload=0.5)
        for _ in range(10):
            q, qd = rng.uniform(-2, 2, arm.n), rng.uniform(-1, 1, arm.n)
            try:
                c = appendix_conditions(unc, arm, q, qd)
            except UncertaintyTooLarge:
                continue  # the bounds themselves are refused there: no (A7) to decide
            m = gain_margins(unc, q, qd)
            A0 = np.diag(m.beta_min) - m.Delta
            assert c.a7 == bool(np.linalg.eigvals(A0).real.min() > 0), (r, c.a7_minors)
            seen[c.a7] += 1
    assert seen[True] >= 10 and seen[False] >= 3, seen  # measured 42 and 7


def test_computed_torque_critical_ratio_against_a_simulated_delayed_loop():
    """ë(t) = -κ (2λ ė(t-τ) + λ² e(t-τ)), integrated with a fine step: it decays 10% below the computed κ* and
    grows 10% above it (an independent check of the phase-margin computation)."""
    from robosmc.design import computed_torque_critical_ratio

    lam, tau, h = 20.0, 0.0025, 2e-5
    kc = computed_torque_critical_ratio(lam, tau)
    lag = int(round(tau / h))

    def envelope(kappa):
        n = int(1.5 / h)
        e, ed = np.zeros(n), np.zeros(n)
        e[: lag + 1] = 1e-3
        for k in range(lag, n - 1):
            acc = -kappa * (2 * lam * ed[k - lag] + lam**2 * e[k - lag])
            ed[k + 1] = ed[k] + h * acc
            e[k + 1] = e[k] + h * ed[k + 1]
        return np.abs(e[-n // 10:]).max() / 1e-3

    assert envelope(0.9 * kc) < 1.0 and envelope(1.1 * kc) > 1.0, kc
    assert computed_torque_critical_ratio(lam, 0.0) == np.inf
    # κ* λ is nearly invariant (the crossover ω ≈ 2κλ meets ωτ ≈ atan(4κ) ≈ π/2)
    assert computed_torque_critical_ratio(80.0, tau) * 80 == pytest.approx(kc * 20, rel=0.05)


def test_a_precision_design_covers_a_run_that_goes_on_past_its_motion():
    """``bandwidth_for_precision(duration=)``: the certificate over a run 0.2 s longer than its motion (the end
    held), against a controller of that design run there: the rows past the motion's end (computed twice, then
    repeated) equal the rows computed tick by tick, bit for bit, and the design's certificate is the largest the
    controller states over the whole run (to the bisection's 1e-3), where the motion's alone is smaller: a slow
    joint's bound still grows after the motion."""
    from robosmc.design.suction import _span_rows, bandwidth_for_precision, desired_rows, tick_times
    from robosmc.controllers import SuctionController
    from robosmc.models import load
    from robosmc.simulation import Plant, simulate
    from robosmc.trajectories import Quintic
    from robosmc.uncertainty import ModelUncertainty

    unc = ModelUncertainty.links(load("lkc3"), 0.05, payload=0.3).in_pieces(8)
    motion = Quintic((0.4, -0.1, 0.2), (0.7, 0.3, 0.6), 0.6)
    t = tick_times(0.8, 1e-3)
    full = desired_rows(unc, motion, t, 0.1, "rigorous", None)
    fast = _span_rows(unc, motion, t, 0.1, "rigorous", None)
    assert all(np.array_equal(full[k], fast[k]) for k in full) and full["k_desired"].shape == (801, 3)
    from dataclasses import replace

    later = replace(unc, extra_torque=lambda q, qd, t: np.full(3, 0.5 if t > 0.7 else 0.0))  # past the motion
    full, fast = desired_rows(later, motion, t, 0.1, "rigorous", None), _span_rows(later, motion, t, 0.1,
                                                                                   "rigorous", None)
    assert all(np.array_equal(full[k], fast[k]) for k in full)  # computed, not repeated: the bound moves at 0.7 s
    assert not np.array_equal(full["k_desired"][650], full["k_desired"][750])
    run = bandwidth_for_precision(unc, motion, 0.11, period=1e-3, duration=0.8)
    alone = bandwidth_for_precision(unc, motion, 0.11, period=1e-3)
    ctrl = SuctionController(unc, motion, bandwidth=run.bandwidth, period=1e-3, horizon=0.8)
    stated = simulate(Plant(unc.nominal), ctrl, motion, duration=0.8).signals["precision_bound"].max(axis=0)
    np.testing.assert_allclose(run.certificate, stated, rtol=1e-3)
    with_alone = SuctionController(unc, motion, bandwidth=alone.bandwidth, period=1e-3, horizon=0.8)
    over = simulate(Plant(unc.nominal), with_alone, motion, duration=0.8).signals["precision_bound"].max(axis=0)
    assert np.any(over > alone.certificate * (1 + 1e-2))  # the motion's own certificate, exceeded in the hold


def test_the_layers_along_a_table_are_the_balance_stepped_tick_by_tick():
    """``DynamicBalance.layers_along`` (compiled, (28)'s factor computed once per joint) against Φ from (30) then
    :func:`dynamic_balance_step` tick by tick, k(X_d) and β held over each sample: the same bits, on random
    tables that cross Φ* both ways (rows of k(X_d) set to 0, a rising and a falling layer) and end on held rows
    (the motion's end). Break-checked: (28)'s factor for both branches fails."""
    from robosmc.design.balance import DynamicBalance

    rng = np.random.default_rng(11)
    for _ in range(60):
        ticks, n = int(rng.integers(2, 400)), int(rng.integers(1, 8))
        k_desired = rng.uniform(0.0, 5.0, (ticks, n)) * (rng.uniform(size=(ticks, n)) > 0.2)
        beta = rng.uniform(1.0, 3.0, (ticks, n))
        k_desired[ticks // 2:], beta[ticks // 2:] = k_desired[ticks // 2], beta[ticks // 2]
        lam, dt = rng.uniform(1.0, 700.0, n), float(rng.choice([1e-3, 2.5e-4, 6.25e-5]))
        got = DynamicBalance(dt).layers_along(k_desired, beta, lam)
        want = np.empty_like(k_desired)
        want[0] = beta[0] * k_desired[0] / lam
        for k in range(1, ticks):
            want[k] = dynamic_balance_step(want[k - 1], k_desired[k - 1], beta[k - 1], lam, dt)
        np.testing.assert_array_equal(got, want)
