"""Sliding control of n-th order systems: the sliding condition pointwise, the guarantees in simulation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.controllers import SlidingChannel, SlidingController, channel_desired_gain, channel_law, surface
from robosmc.design import dynamic_balance_rate, initial_boundary_layer, precision_bounds
from robosmc.errors import InvalidParameter
from robosmc.simulation import NthOrderPlant, metrics, simulate
from robosmc.trajectories import Sinusoid, StateTrajectory

A_HAT = (1.0, -0.5)  # f = a1 x³ + a2 x^(n-1) |x^(n-1)|
ALPHA = (0.4, 0.3)
D_BOUND = 0.2
B_RANGE = (0.7, 1.5)  # b̂/b ∈ [1/1.5, 1/0.7] with b̂ = 1


def traj(seed=0):
    r = np.random.default_rng(seed)
    return Sinusoid(offset=(0.1,), amplitude=(r.uniform(0.3, 0.8),), frequency=(r.uniform(0.1, 0.4),), duration=2.0)


def declared(n, desired, *, uncertain_gain=True, eta=0.2):
    def f_hat(X, t):
        return A_HAT[0] * X[0] ** 3 + A_HAT[1] * X[n - 1] * abs(X[n - 1])

    def F(X, t):
        return ALPHA[0] * abs(X[0]) ** 3 + ALPHA[1] * X[n - 1] ** 2

    return SlidingChannel(order=n, desired=desired, f_hat=f_hat, F=F, b_hat=1.0,
                          beta_range=(1 / B_RANGE[1], 1 / B_RANGE[0]) if uncertain_gain else None,
                          D=D_BOUND, eta=eta)


def true_plant(n, rng, *, scale=1.0):
    """A random plant inside the declared bounds (``scale > 1`` puts it outside)."""
    a = [A_HAT[i] + scale * rng.uniform(-ALPHA[i], ALPHA[i]) for i in range(2)]
    b0, w = rng.uniform(*B_RANGE), rng.uniform(0.2, 2.0)
    amp = min(b0 - B_RANGE[0], B_RANGE[1] - b0)

    def f(X, t):
        return [a[0] * X[0] ** 3 + a[1] * X[n - 1] * abs(X[n - 1])]

    def b(X, t):  # time-varying gain inside the range
        return [b0 + amp * np.sin(w * t)]

    phase = rng.uniform(0, 6)

    def d(t, X, g):
        return np.array([D_BOUND * np.sin(3 * t + phase)])

    return a, f, b, d


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("law", ["switched", "static", "dynamic", "time-varying-lambda"])
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_sliding_condition_holds_pointwise_outside_the_layer(n, law, seed):
    rng = np.random.default_rng(seed)
    desired = traj(seed % 7)
    ch = declared(n, desired)
    _, f, b, d = true_plant(n, rng)
    t = rng.uniform(0, 2)
    xd = desired.derivatives(t, n)[:, 0]
    lam = rng.uniform(2, 20)
    lam_dot = rng.uniform(-5, 5) if law == "time-varying-lambda" else 0.0
    X = xd[:n] + rng.normal(0, 1, n) * rng.choice([0.1, 1.0, 3.0])
    Xd = xd[:n]
    phi = None if law == "switched" else rng.uniform(0.01, 2.0)
    kd = channel_desired_gain(ch, Xd, xd, t, lam) if law in ("dynamic", "time-varying-lambda") else None
    s = surface(X - xd[:n], lam)
    if phi is not None and abs(s) <= phi:
        X = xd[:n] + (X - xd[:n]) * (1.5 * phi / abs(s))  # push the state outside the layer (s is linear in X̃)
        s = surface(X - xd[:n], lam)
    r = channel_law(ch, X, X, xd, t, lam=lam, lam_dot=lam_dot, thickness=phi, k_desired=kd)
    assert r.s == pytest.approx(s)
    # ṡ from the true dynamics, by differentiating s(X̃(t), λ(t)) along the motion (central difference,
    # exact to rounding for these low-degree polynomials in h), independent of the law's algebra
    x_n = f(X, t)[0] + b(X, t)[0] * r.u + d(t, X, None)[0]
    xt_dot = np.append(X[1:] - xd[1:n], x_n - xd[n])
    h = 1e-6
    s_dot = (surface(X - xd[:n] + h * xt_dot, lam + h * lam_dot)
             - surface(X - xd[:n] - h * xt_dot, lam - h * lam_dot)) / (2 * h)
    phi_dot = 0.0 if kd is None else dynamic_balance_rate(phi, kd, ch.effective_beta, lam)
    eta = ch.eta
    # (26): ½ d/dt s² = s ṡ <= (Φ̇ - η)|s|; rounding of ~1e-7 relative from the difference
    assert s * s_dot <= (phi_dot - eta) * abs(s) + 1e-6 * (1 + abs(s * s_dot)), (s, s_dot, phi_dot)


def count_violations(scale: float) -> int:
    rng = np.random.default_rng(3)
    n, lam, phi = 2, 10.0, 0.1
    desired = traj()
    ch = declared(n, desired)
    violations = 0
    for _ in range(300):
        _, f, b, d = true_plant(n, rng, scale=scale)
        t = rng.uniform(0, 2)
        xd = desired.derivatives(t, n)[:, 0]
        X = xd[:n] + rng.normal(0, 2.0, n)
        s = surface(X - xd[:n], lam)
        if abs(s) <= phi:
            continue
        r = channel_law(ch, X, X, xd, t, lam=lam, thickness=phi)
        s_dot = (X[1] - xd[1]) * lam + f(X, t)[0] + b(X, t)[0] * r.u + d(t, X, None)[0] - xd[2]
        violations += s * s_dot > -ch.eta * abs(s)
    return int(violations)


def test_sliding_condition_fails_for_a_plant_outside_the_bounds():
    assert count_violations(scale=1.0) == 0  # the same 300 states, plants inside the bounds
    assert count_violations(scale=4.0) > 0  # |a - â| up to 4α: measured 10 of 300 violate


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("law", ["static", "dynamic"])
@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_errors_stay_inside_the_guaranteed_bounds(n, law, seed):
    rng = np.random.default_rng(seed)
    desired = traj(seed % 5)
    _, f, b, d = true_plant(n, rng)
    lam = 6.0
    ctrl = SlidingController([declared(n, desired)], bandwidth=lam, period=1e-3, law=law)
    plant = NthOrderPlant(orders=(n,), f=f, b=b, disturbance=d)
    settle = 5 * (n - 1) / lam  # the bounds hold after a few time constants (n-1)/λ
    res = simulate(plant, ctrl, StateTrajectory((desired,), (n,)), duration=round(settle + 1.5, 3), seed=seed)
    m = metrics(res, settle_time=settle)
    assert m.bound_violations == 0, (m.max_error_after_settle, m.predicted_bound)
    assert np.abs(res.signals["s_over_Phi"][res.t >= settle]).max() <= 1.0 + 1e-3  # s stays in the layer


def test_dynamic_balance_starts_at_the_paper_value_and_static_uses_k_max():
    n, lam = 2, 8.0
    desired = traj(1)
    ch = declared(n, desired)
    dyn = SlidingController([ch], bandwidth=lam, period=1e-3, law="dynamic")
    xd0 = desired.derivatives(0.0, n)[:, 0]
    k0 = channel_desired_gain(ch, xd0[:n], xd0, 0.0, lam)
    dyn.step(0.0, xd0[:n])
    assert dyn.signals()["Phi"][0, 0] == pytest.approx(initial_boundary_layer(k0, ch.effective_beta, lam))
    np.testing.assert_allclose(dyn.signals()["precision_bound"][0],
                               precision_bounds(dyn.signals()["Phi"][0, 0], lam, n), rtol=1e-12)
    static = SlidingController([ch], bandwidth=lam, period=1e-3, law="static")
    ks = [channel_desired_gain(ch, desired.derivatives(k * 1e-3, n)[:n, 0], desired.derivatives(k * 1e-3, n)[:, 0],
                       k * 1e-3, lam) for k in range(2001)]
    assert static.k_max[0] == pytest.approx(max(ks))
    assert static.static_thickness[0] == pytest.approx(ch.effective_beta * max(ks) / lam)
    fixed = SlidingController([ch], bandwidth=lam, period=1e-3, law="static", k_max=[3.0])
    assert fixed.static_thickness[0] == pytest.approx(ch.effective_beta * 3.0 / lam)


def test_gain_margin_recentring_in_the_channel():
    ch = declared(2, traj())
    assert ch.effective_beta == pytest.approx(np.sqrt((1 / 0.7) / (1 / 1.5)))
    assert ch.resolved["b_hat"](np.zeros(2), 0.0) == pytest.approx(1.0 / np.sqrt((1 / 0.7) * (1 / 1.5)))


def test_reset_reproduces_the_run():
    ch = declared(2, traj())
    ctrl = SlidingController([ch], bandwidth=5.0, period=1e-3, law="time-varying-lambda",
                             lambda_desired=lambda t: 8.0, lambda_break=5.0)
    X = np.array([0.3, -0.1])
    a = [ctrl.step(k * 1e-3, X) for k in range(50)]
    lam_end = ctrl.signals()["lambda"][-1, 0]
    assert 5.0 < lam_end < 8.0
    ctrl.reset()
    b = [ctrl.step(k * 1e-3, X) for k in range(50)]
    np.testing.assert_array_equal(a, b)


def test_bad_sliding_input():
    d = traj()
    ch = declared(2, d)
    with pytest.raises(InvalidParameter, match="bandwidth must be > 0"):
        SlidingController([ch], bandwidth=0.0, period=1e-3)
    with pytest.raises(InvalidParameter, match="eta must be finite and > 0"):
        SlidingChannel(order=2, desired=d, f_hat=lambda X, t: 0.0, eta=0.0)
    with pytest.raises(InvalidParameter, match=r"beta \(gain margin\) must be finite and >= 1"):
        SlidingChannel(order=2, desired=d, f_hat=lambda X, t: 0.0, beta=0.5)
    with pytest.raises(InvalidParameter, match="k_max must be > 0"):  # Φ = βk_max/λ would be <= 0
        SlidingController([ch], bandwidth=5.0, period=1e-3, law="static", k_max=[0.0])
    with pytest.raises(InvalidParameter, match="F must be finite and >= 0"):
        SlidingChannel(order=2, desired=d, f_hat=lambda X, t: 0.0, F=-1.0)
    neg = SlidingChannel(order=2, desired=d, f_hat=lambda X, t: 0.0, F=lambda X, t: -1.0)
    with pytest.raises(InvalidParameter, match=r"F\(X, t\) must return a finite value >= 0, got -1.0"):
        SlidingController([neg], bandwidth=5.0, period=1e-3).step(0.0, [0.0, 0.0])
    nan = SlidingChannel(order=2, desired=d, f_hat=lambda X, t: 0.0, D=lambda X, t: float("nan"))
    with pytest.raises(InvalidParameter, match=r"D\(X, t\) must return a finite value >= 0, got nan"):
        SlidingController([nan], bandwidth=5.0, period=1e-3).step(0.0, [0.0, 0.0])
    with pytest.raises(InvalidParameter, match=r"X has shape \(3,\), expected \(2,\)"):
        SlidingController([ch], bandwidth=5.0, period=1e-3).step(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(InvalidParameter, match=r"bandwidth has shape \(2,\), expected \(1,\)"):
        SlidingController([ch], bandwidth=[5.0, 6.0], period=1e-3)
    with pytest.raises(InvalidParameter, match="needs lambda_desired"):
        SlidingController([ch], bandwidth=5.0, period=1e-3, law="time-varying-lambda")
    with pytest.raises(InvalidParameter, match="law must be one of"):
        SlidingController([ch], bandwidth=5.0, period=1e-3, law="fuzzy")
    with pytest.raises(InvalidParameter, match="order must be 1, 2 or 3"):
        SlidingChannel(order=4, desired=d, f_hat=lambda X, t: 0.0)
    with pytest.raises(InvalidParameter, match="b_hat must be finite and nonzero"):
        SlidingChannel(order=2, desired=d, f_hat=lambda X, t: 0.0, b_hat=0.0)
    plant = NthOrderPlant(orders=(2,), f=lambda X, t: [0.0])
    with pytest.raises(InvalidParameter, match="trajectory has 3 joints, plant has 2"):
        simulate(plant, SlidingController([ch], bandwidth=5.0, period=1e-3),
                 StateTrajectory((d,), (3,)), duration=0.1)
    with pytest.raises(InvalidParameter, match="orders must be whole numbers >= 1"):
        NthOrderPlant(orders=(0,), f=lambda X, t: [0.0])


def test_decoupled_multi_input_form_with_coupling():
    """Two channels (orders 2 and 1) whose drifts depend on each other's state (S85 eq. 11)."""
    d1 = Sinusoid(offset=(0.0,), amplitude=(0.5,), frequency=(0.3,), duration=2.0)
    d2 = Sinusoid(offset=(0.2,), amplitude=(0.3,), frequency=(0.5,), duration=2.0)
    # true: x1'' = 0.8 sin(x2) x1' + u1 + d,  x2' = -x2 + 0.5 x1 + 1.2 u2
    ch1 = SlidingChannel(order=2, desired=d1, f_hat=lambda X, t: 0.6 * np.sin(X[2]) * X[1],
                         F=lambda X, t: 0.3 * abs(X[1]), D=0.1, eta=0.1)
    ch2 = SlidingChannel(order=1, desired=d2, f_hat=lambda X, t: -X[2] + 0.5 * X[0], b_hat=1.0,
                         beta_range=(1 / 1.5, 1.0), eta=0.1)
    plant = NthOrderPlant(orders=(2, 1), f=lambda X, t: [0.8 * np.sin(X[2]) * X[1], -X[2] + 0.5 * X[0]],
                          b=[1.0, 1.2], disturbance=lambda t, X, g: np.array([0.1 * np.cos(5 * t), 0.0]))
    ctrl = SlidingController([ch1, ch2], bandwidth=[8.0, 5.0], period=1e-3, law="dynamic")
    res = simulate(plant, ctrl, StateTrajectory((d1, d2), (2, 1)), duration=2.0)
    m = metrics(res, settle_time=0.5)
    assert len(m.max_error) == 3  # x̃1, x̃1', x̃2
    assert m.bound_violations == 0
    assert res.signals["s"].shape == (2000, 2) and res.signals["precision_bound"].shape == (2000, 3)
