"""Super-twisting: the 1-DOF case with a known answer (finite-time convergence, the integral term reconstructs the
perturbation, sampled accuracy O(T²)), the gains, the manipulator law."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque, SuperTwisting, super_twisting_gains, super_twisting_step
from robosmc.errors import InvalidParameter
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

A, OMEGA, OFFSET = 2.0, 3.0, 1.5  # ρ(t) = A sin(ωt) + offset, so |ρ̇| <= L = A ω


def scalar_run(period: float, *, duration: float = 4.0, s0: float = 1.0, substeps: int = 20):
    """``ṡ = w + ρ(t)`` integrated exactly between samples (ρ is known in closed form), ``w`` from the sampled
    law, held over each period. Returns times, s, v, ρ at the samples."""
    k1, k2 = super_twisting_gains(A * OMEGA)
    n = int(round(duration / period))
    t = np.arange(n) * period
    s, v = np.empty(n), np.empty(n)
    sk, vk = s0, 0.0
    for k in range(n):
        s[k], v[k] = sk, vk
        w, vk = super_twisting_step(np.array([sk]), np.array([vk]), k1, k2, period)
        # s(t+T) = s + T w + ∫ρ: the exact integral of A sin(ωt) + offset over the period
        t0, t1 = t[k], t[k] + period
        sk = sk + period * float(w[0]) + A / OMEGA * (np.cos(OMEGA * t0) - np.cos(OMEGA * t1)) + OFFSET * period
        vk = float(vk[0])
    return t, s, v, A * np.sin(OMEGA * t) + OFFSET


def test_gains_are_the_literatures():
    k1, k2 = super_twisting_gains([4.0, 100.0])
    np.testing.assert_allclose(k1, [3.0, 15.0])  # 1.5 √L
    np.testing.assert_allclose(k2, [4.4, 110.0])  # 1.1 L
    with pytest.raises(InvalidParameter, match="L"):
        super_twisting_gains(-1.0)


def test_finite_time_convergence_and_the_perturbation_reconstructed():
    """From s(0) = 1 the sampled loop reaches |s| ~ T² in finite time (well inside 4 s) and stays; v tracks -ρ
    (the known answer: in the second-order sliding mode ṡ = 0, so w = -ρ and v = -ρ at s = 0)."""
    t, s, v, rho = scalar_run(1e-3)
    reached = np.argmax(np.abs(s) < 1e-4)
    assert 0 < t[reached] < 2.0
    after = t > t[reached] + 0.5
    assert np.abs(s[after]).max() < 1e-4
    assert np.abs(v[after] + rho[after]).max() < 0.05 * A  # O(T): k2 T = 7e-3 per tick


def test_sampled_accuracy_is_second_order_in_the_period():
    """Levant (1993): sampled at T, |s| = O(T²) and |v + ρ| = O(T) in the sliding mode. Halving T four times:
    the largest |s| after convergence falls about 4x per halving (a first-order law would give 2x)."""
    worst_s, worst_v = [], []
    for T in (4e-3, 2e-3, 1e-3, 5e-4):
        t, s, v, rho = scalar_run(T, duration=6.0)
        late = t > 3.0  # converged at every T (measured ratios: 4.0, 4.2, 3.9 and 2.0, 2.0, 2.0)
        worst_s.append(np.abs(s[late]).max())
        worst_v.append(np.abs(v[late] + rho[late]).max())
    ratios_s = np.array(worst_s[:-1]) / np.array(worst_s[1:])
    ratios_v = np.array(worst_v[:-1]) / np.array(worst_v[1:])
    assert np.all((ratios_s > 3.0) & (ratios_s < 5.5)), ratios_s
    assert np.all((ratios_v > 1.5) & (ratios_v < 2.8)), ratios_v


def test_on_the_manipulator_it_tracks_a_plant_of_the_set_better_than_computed_torque():
    """lkc3, links ±20% and a 0.5-kg payload: for three plants drawn in the set, super-twisting at the same λ
    ends with max |e| below a tenth of computed torque's with the nominal model (measured: below 1/40)."""
    unc = ModelUncertainty.links(load("lkc3"), 0.2, payload=0.5, viscous=0.01, coulomb=0.02)
    traj = lkc_trajectory()
    ctrl = SuperTwisting(unc, traj, bandwidth=20.0, period=1e-3)
    assert np.all(ctrl.L > 0) and np.allclose(ctrl.k2, 1.1 * ctrl.L)
    rng = np.random.default_rng(0)
    for _ in range(3):
        plant = Plant(unc.sample(rng), viscous_friction=0.01, coulomb_friction=0.02)
        st = simulate(plant, ctrl, traj, duration=2.0)
        ct = simulate(plant, ComputedTorque(unc.nominal, traj, bandwidth=20.0, period=1e-3), traj, duration=2.0)
        assert np.abs(st.q - st.q_d).max() < 0.1 * np.abs(ct.q - ct.q_d).max()


def test_the_estimated_rate_covers_the_initial_jump():
    """v starts at 0 while ρ(0) ≠ 0 (the model's gravity error): L is raised to λ max|ρ(0)| / 2 where that is
    larger, and without it the loop leaves the surface by far more (measured: max |s| 1.2 against 0.14)."""
    unc = ModelUncertainty.links(load("lkc3"), 0.2, payload=0.5)
    traj = lkc_trajectory()
    from robosmc.controllers import perturbation_rate

    rate, rho0 = perturbation_rate(unc, traj)
    ctrl = SuperTwisting(unc, traj, bandwidth=20.0, period=1e-3)
    np.testing.assert_allclose(ctrl.L, np.maximum(rate, 20.0 * rho0 / 2))
    plant = Plant(unc.sample(np.random.default_rng(0)))
    with_jump = simulate(plant, ctrl, traj, duration=2.0).signals["s"]
    rate_only = simulate(plant, SuperTwisting(unc, traj, bandwidth=20.0, period=1e-3, L=rate), traj,
                         duration=2.0).signals["s"]
    assert np.abs(with_jump).max() < 0.2 * np.abs(rate_only).max()


def test_bad_super_twisting_input():
    unc = ModelUncertainty.links(load("lkc3"), 0.1)
    traj = lkc_trajectory()
    for kw, word in ((dict(bandwidth=0.0), "bandwidth"), (dict(L=-1.0), "L"), (dict(k1=-1.0), "k1"),
                     (dict(k2=[1.0, 2.0]), "k2"), (dict(period=-1e-3), "period")):
        with pytest.raises(InvalidParameter, match=word):
            SuperTwisting(unc, traj, **(dict(bandwidth=20.0, period=1e-3, L=10.0) | kw))
