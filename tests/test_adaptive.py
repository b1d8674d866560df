"""Slotine–Li adaptive sliding control: the regressor, the Lyapunov function, the projection, the dead zone,
parameter convergence under persistent excitation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.controllers import AdaptiveSliding, ComputedTorque, slotine_li_regressor
from robosmc.errors import InvalidParameter
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Sinusoid, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

from .conftest import random_state
from .test_models import planar2_closed_form

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_the_regressor_is_the_christoffel_form_of_the_closed_form_arm(seed):
    """``Y θ = M q̈_r + C(q, q̇) q̇_r + g`` with the textbook 2-link ``C`` (Christoffel symbols), for q̇_r ≠ q̇."""
    arm = load("planar2")
    rng = np.random.default_rng(seed)
    q, qd, qdd_r = random_state(arm, rng, speed=3.0)
    qd_r = rng.uniform(-3, 3, 2)
    M, C, g = planar2_closed_form(q, qd)
    want = M @ qdd_r + C @ qd_r + g
    got = slotine_li_regressor(arm, q, qd, qd_r, qdd_r) @ arm.parameters()
    # two computations of the same sums of products: rounding of the torque's size
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * (1 + np.abs(want).max()))


@pytest.mark.parametrize("name", ["lkc3", "puma560", "puma560_dd"])
def test_the_regressor_with_the_true_velocity_is_inverse_dynamics_and_its_c_is_skew_compatible(name):
    """With ``q̇_r = q̇`` it is Newton-Euler; and ``sᵀ(Ṙ/2 - C)s = 0`` for ``C s = Y(q, q̇, s, 0)θ - g``: the
    property the Lyapunov argument uses (Ṙ by a central difference, O(h²) ≈ 1e-10)."""
    arm = load(name)
    rng = np.random.default_rng(1)
    theta = arm.parameters()
    for _ in range(5):
        q, qd, qdd = random_state(arm, rng)
        np.testing.assert_allclose(slotine_li_regressor(arm, q, qd, qd, qdd) @ theta,
                                   arm.inverse_dynamics(q, qd, qdd), rtol=1e-10, atol=1e-9)
        s = rng.uniform(-1, 1, arm.n)
        Cs = slotine_li_regressor(arm, q, qd, s, np.zeros(arm.n)) @ theta - arm.gravity(q)
        h = 1e-5
        Rdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        assert abs(s @ (0.5 * Rdot @ s - Cs)) <= 1e-7 * max(1.0, np.abs(Rdot).max()) * (s @ s)


def declared_lkc3():
    return ModelUncertainty.links(load("lkc3"), 0.2, payload=0.5)


def in_set(unc, rng):
    """A plant of the set and its coordinates ``x*`` in the box (``θ = θ̂_0 + D x*``, ``|x*| <= 1``)."""
    true = unc.sample(rng)
    D = unc.directions * unc.weights
    x_star, *_ = np.linalg.lstsq(D, true.parameters() - unc.theta, rcond=None)
    assert np.abs(D @ x_star - (true.parameters() - unc.theta)).max() < 1e-9  # in the span: x* exact
    assert np.abs(x_star).max() <= 1 + 1e-9
    return true, x_star


def test_the_lyapunov_function_does_not_increase():
    """``V = ½ sᵀ R s + ½ x̃ᵀ Γ⁻¹ x̃`` (theory §5.1) along a sampled closed loop with the true plant in the set, no
    friction, no disturbance (dead zone 0): it never grows by more than the sampling's O(T) effect per tick,
    and it falls overall. A sign error in the adaptation law makes it grow."""
    unc = declared_lkc3()
    traj = lkc_trajectory()
    true, x_star = in_set(unc, np.random.default_rng(3))
    ctrl = AdaptiveSliding(unc, traj, bandwidth=20.0, period=1e-3, adaptation_rate=5.0)
    assert ctrl.dead_zone is None  # the state's own test: nothing beyond the inertias is declared, so it adapts
    q0 = traj.evaluate(0.0)[0] + np.array([0.02, -0.03, 0.04])
    res = simulate(Plant(true), ctrl, traj, duration=1.0, q0=q0)
    s, x = res.signals["s"], res.signals["estimate"]
    acts = ctrl.Gamma > 0
    x_prev = np.vstack([np.zeros(x.shape[1]), x[:-1]])  # the estimate s was computed with
    V = np.array([0.5 * si @ true.mass_matrix(qi) @ si for si, qi in zip(s, res.q)]) + \
        0.5 * (((x_prev - x_star)[:, acts] ** 2) / ctrl.Gamma[acts]).sum(axis=1)
    rise = np.diff(V).max()
    assert V[-1] < 0.5 * V[0], (V[0], V[-1])
    # sampling could let V rise by O(T) per tick (zero-order hold of τ, Euler on x); measured: it falls every
    # tick (the largest change is -1.5e-6)
    assert rise <= 1e-4 * V[0], (rise, V[0])


def test_the_projection_keeps_the_estimate_in_the_declared_box():
    """A plant far outside the set (3x the declared spread) and a fast adaptation: the estimate presses against
    the box and never leaves it."""
    unc = declared_lkc3()
    traj = lkc_trajectory()
    true = unc.sample(np.random.default_rng(0), scale=3.0)
    ctrl = AdaptiveSliding(unc, traj, bandwidth=20.0, period=1e-3, adaptation_rate=50.0)
    x = simulate(Plant(true), ctrl, traj, duration=2.0).signals["estimate"]
    assert np.abs(x).max() <= 1.0
    assert np.isclose(np.abs(x).max(), 1.0)  # the projection was active
    assert np.all(np.abs(ctrl.parameters() - unc.theta) <= np.abs(ctrl.D).sum(axis=1) + 1e-12)


def test_the_dead_zone_stops_adaptation_and_the_drift():
    """Inside the dead zone nothing moves: with a zone wider than any ‖s‖ of the run the estimate stays at the
    declared centre while a bounded disturbance acts; without it, the same disturbance moves it."""
    unc = declared_lkc3()
    traj = lkc_trajectory()
    true, _ = in_set(unc, np.random.default_rng(4))

    def dist(t, q, qd, rng):
        return 0.05 * np.sin(40 * t + np.arange(3))

    plant = Plant(true, disturbance=dist)
    wide = simulate(plant, AdaptiveSliding(unc, traj, bandwidth=20.0, period=1e-3, dead_zone=10.0), traj,
                    duration=1.0)
    assert np.abs(wide.signals["s"]).max() < 10.0 / np.sqrt(3)  # ‖s‖ stayed inside the zone
    assert wide.signals["adapting"].max() == 0 and np.all(wide.signals["estimate"] == 0)
    none = simulate(plant, AdaptiveSliding(unc, traj, bandwidth=20.0, period=1e-3, dead_zone=0.0), traj,
                    duration=1.0)
    assert none.signals["adapting"].mean() > 0.9 and np.abs(none.signals["estimate"][-1]).max() > 1e-3


def test_the_default_dead_zone_adapts_exactly_where_the_lyapunov_rate_is_negative():
    """Default: adapt iff ``sᵀ K_D(q) s > |s|ᵀ d_max(q, q̇)`` (theory §5.1), ``K_D = Λ½ R̂ Λ½`` and ``d_max``
    recomputed here from the declaration, at random states: on both sides of the test, and never at ``s = 0``."""
    unc = ModelUncertainty.links(load("lkc3"), 0.2, payload=0.5, viscous=0.01, coulomb=0.02, disturbance=0.05)
    traj = lkc_trajectory()
    rng = np.random.default_rng(4)
    seen = set()
    for _ in range(200):
        ctrl = AdaptiveSliding(unc, traj, bandwidth=20.0, period=1e-3, samples=11)
        t = float(rng.uniform(0, traj.duration))
        q_d, qd_d, _ = traj.evaluate(t)
        scale = 10.0 ** rng.uniform(-4, -1)
        q, qd = q_d + scale * rng.standard_normal(3), qd_d + 10 * scale * rng.standard_normal(3)
        ctrl.step(t, q, qd)
        s = ctrl.signals()["s"][-1]
        K = 20.0 * unc.nominal.mass_matrix(q)
        want = s @ K @ s > np.abs(s) @ unc.torque_bound(q, qd)
        got = bool(ctrl.signals()["adapting"][-1, 0])
        assert got == want, (s, q, qd)
        assert got == bool(np.any(ctrl.estimate != 0))  # it moved exactly when it adapted
        seen.add(got)
    assert seen == {True, False}  # both sides were tested


EXCITING = Sinusoid(offset=(0.0, 0.3, 0.2), amplitude=(0.6, 0.5, 0.6), frequency=(0.37, 0.53, 0.71), duration=10.0)


def test_an_unknown_payload_is_identified_on_a_persistently_exciting_motion():
    """One direction (the payload, 0-0.5 kg), three frequencies per joint: the estimate reaches the true payload
    (measured: within 0.002 of x* after 10 s), and the error ends far below computed torque's with the nominal
    model (which assumes 0.25 kg)."""
    unc = ModelUncertainty.links(load("lkc3"), 0.0, payload=0.5)
    true, x_star = in_set(unc, np.random.default_rng(7))
    ctrl = AdaptiveSliding(unc, EXCITING, bandwidth=20.0, period=1e-3)
    res = simulate(Plant(true), ctrl, EXCITING, duration=10.0)
    x = res.signals["estimate"][:, 0]
    assert abs(x_star[0]) > 0.2  # the nominal is far from the truth: there is something to learn
    assert abs(x[-1] - x_star[0]) < 0.01 and abs(x[res.t > 3.0] - x_star[0]).max() < 0.02
    ct = simulate(Plant(true), ComputedTorque(unc.nominal, EXCITING, bandwidth=20.0, period=1e-3), EXCITING,
                  duration=10.0)
    last = res.t > 8.0
    assert np.abs(res.q - res.q_d)[last].max() < 0.2 * np.abs(ct.q - ct.q_d)[last].max()


def test_with_four_directions_the_excited_combination_is_learned():
    """Links ±20% and the payload on lkc3: on this motion three of the four directions act almost alike (singular
    values of the stacked regressor 25, 2.4, 0.22, 0.17), so x itself converges slowly (theory §5.1: what
    excitation is needed); the torque the estimate predicts along the motion, ``Y D (x - x*)``, falls at
    least 5x (measured 10x in 5 s)."""
    unc = declared_lkc3()
    true, x_star = in_set(unc, np.random.default_rng(7))
    ctrl = AdaptiveSliding(unc, EXCITING, bandwidth=20.0, period=1e-3, adaptation_rate=5.0)
    x = simulate(Plant(true), ctrl, EXCITING, duration=5.0).signals["estimate"]
    Y = np.array([slotine_li_regressor(unc.nominal, q, qd, qd, qdd) @ ctrl.D
                  for q, qd, qdd in (EXCITING.evaluate(t) for t in np.linspace(0, 10, 200))])

    def torque_error(xe):
        return np.sqrt(np.mean(np.einsum("knm,m->kn", Y, xe - x_star) ** 2))

    assert torque_error(x[-1]) < 0.2 * torque_error(np.zeros(4)), (torque_error(x[-1]), torque_error(np.zeros(4)))


def test_reset_restarts_the_estimate_and_runs_repeat():
    unc = declared_lkc3()
    traj = lkc_trajectory()
    true, _ = in_set(unc, np.random.default_rng(5))
    ctrl = AdaptiveSliding(unc, traj, bandwidth=20.0, period=1e-3)
    a = simulate(Plant(true), ctrl, traj, duration=0.5)
    assert np.abs(ctrl.estimate).max() > 0
    b = simulate(Plant(true), ctrl, traj, duration=0.5)  # simulate resets the controller
    np.testing.assert_array_equal(a.tau, b.tau)


def test_bad_adaptive_input():
    unc = declared_lkc3()
    traj = lkc_trajectory()
    for kw, word in ((dict(bandwidth=-1.0), "bandwidth"), (dict(adaptation_rate=0.0), "adaptation_rate"),
                     (dict(dead_zone=-1.0), "dead_zone"), (dict(samples=1), "samples"), (dict(period=0.0), "period")):
        args = dict(bandwidth=20.0, period=1e-3) | kw
        with pytest.raises(InvalidParameter, match=word):
            AdaptiveSliding(unc, traj, **args)
    with pytest.raises(InvalidParameter, match="uncertainty"):
        AdaptiveSliding(load("lkc3"), traj, bandwidth=20.0, period=1e-3)
