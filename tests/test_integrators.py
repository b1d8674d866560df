"""Integrators: RK4 convergence order, agreement with solve_ivp, energy of a free arm."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.models import load
from robosmc.simulation import Plant, rk4, simulate, solve_ivp_interval
from robosmc.trajectories import Quintic

from .helpers import OpenLoop


def oscillator(t, x):
    return np.array([x[1], -4.0 * x[0]])  # ẍ = -ω² x, ω = 2


def exact(t):
    return np.array([np.cos(2 * t), -2 * np.sin(2 * t)])


def test_rk4_is_fourth_order():
    errors = []
    for steps in (20, 40, 80, 160):
        x = rk4(oscillator, 0.0, np.array([1.0, 0.0]), 3.0, substeps=steps)
        errors.append(np.abs(x - exact(3.0)).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # global error C h⁴: each halving divides it by 2⁴ = 16 up to higher-order terms
    assert np.all((ratios > 14.5) & (ratios < 17.5)), ratios


def test_solve_ivp_interval_matches_exact():
    x = solve_ivp_interval(oscillator, 0.0, np.array([1.0, 0.0]), 3.0)
    np.testing.assert_allclose(x, exact(3.0), atol=1e-9)  # rtol 1e-10 over ~1 period


def test_energy_of_a_free_frictionless_arm_is_conserved():
    arm = load("lkc3")
    traj = Quintic((0.4, -0.1, 0.2), (0.4, -0.1, 0.2), 1.0)
    drift = []
    for substeps in (1, 2):
        res = simulate(Plant(arm), OpenLoop(3, 1e-3), traj, duration=10.0, qd0=[2.0, -1.0, 3.0], substeps=substeps)
        E = np.array([arm.energy(q, qd) for q, qd in zip(res.q, res.qd)])
        drift.append(np.abs(E - E[0]).max() / abs(E[0]))
    # The unforced arm tumbles (joint 3 reaches 40 rad/s, so h ω ~ 0.04 at h = 1 ms).
    # Measured: 2.5e-6 at h = 1 ms and 1.2e-7 at 0.5 ms, i.e. RK4's h⁴ law; the bound
    # 1e-5 leaves a factor 4 for other platforms' rounding of a chaotic motion.
    assert drift[0] < 1e-5, drift
    assert drift[0] / drift[1] > 8, drift  # the drift is integration error, shrinking as h⁴
    assert np.ptp(res.q[:, 1]) > 1.0  # it really moved (swung under gravity)


def test_rk4_simulation_agrees_with_solve_ivp_reference():
    arm = load("planar2")
    traj = Quintic((0.0, 0.5), (0.0, 0.5), 1.0)
    kw = dict(duration=0.5, qd0=[1.0, -2.0])
    a = simulate(Plant(arm), OpenLoop(2, 1e-3, lambda t: [np.sin(7 * t), 0.5]), traj, substeps=2, **kw)
    b = simulate(Plant(arm), OpenLoop(2, 1e-3, lambda t: [np.sin(7 * t), 0.5]), traj, integrator="solve_ivp", **kw)
    # RK4 with h = 0.5 ms on a ~10 rad/s motion: global error ~1e-10
    np.testing.assert_allclose(a.q, b.q, atol=1e-8)
    with pytest.raises(ValueError, match="integrator must be one of"):
        simulate(Plant(arm), OpenLoop(2, 1e-3), traj, integrator="euler", duration=0.1)
