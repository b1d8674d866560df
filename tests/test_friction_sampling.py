"""The compensation's v_s raised by the sampling (NominalFriction.for_sampling): resolved, and still a valid bound."""

import numpy as np
import pytest

from robosmc.controllers import SuctionController
from robosmc.models import load
from robosmc.trajectories import Quintic
from robosmc.uncertainty import ModelUncertainty, NominalFriction


def test_velocity_scale_keeps_the_compensations_loop_gain_at_one_quarter():
    f = NominalFriction(np.array([0.1, 1.0]), np.array([0.5, 1.0]), 0.25).for_sampling(3e-4, np.array([1.0, 1e3]))
    np.testing.assert_allclose(f.velocity_scale, [0.01, 9.6])  # joint 1 already resolved; joint 2: 16 n θ F_c m
    assert np.all(4 * 2 * 3e-4 * f.coulomb * np.array([1.0, 1e3]) / f.velocity_scale <= 0.25 + 1e-12)
    np.testing.assert_allclose(f.slope(), f.viscous + f.coulomb / f.velocity_scale)


def test_the_error_bound_still_covers_a_stiffer_true_law():
    """True friction (b, F_c) within the margin and a Coulomb shape tanh(q̇/0.01) (the plant's): |f - f̂| is
    below the bound at every speed, with the raised v_s."""
    nom = NominalFriction(np.array([0.2]), np.array([1.0]), 0.25).for_sampling(1e-4, np.array([1e3]))
    qd = np.linspace(-3.0, 3.0, 6001)[:, None]
    for b, fc in ((0.15, 0.75), (0.25, 1.25), (0.2, 1.0)):
        true = b * qd + fc * np.tanh(qd / 0.01)
        err = np.abs(true - nom.torque(qd))
        assert np.all(err <= nom.error_bound(qd) * (1 + 1e-12))
    # and the bound is used: at rest and just off it the tanh difference is most of it
    assert (np.abs(1.25 * np.tanh(0.05 / 0.01) - nom.torque(np.array([[0.05]])))[0, 0]
            > 0.5 * nom.error_bound(np.array([[0.05]]))[0, 0])


def test_the_controller_resolves_the_files_friction(monkeypatch):
    """The geared PUMA (Coulomb friction up to 26 N·m through large reflected inertias) with its file's friction
    compensated: the resolved compensation is certified, tracks inside its certificate and commands a smooth
    torque in the 1 kHz loop (tick to tick at most 10% of each joint's Coulomb friction; measured 2-5%); the file's
    own v_s = 0.01 rad/s, unresolved, is refused by the hold's loop gain (measured 3.37 >= 1). What the sampling
    does to the compensation, not the formula of ``for_sampling``."""
    from robosmc.simulation import Plant, metrics, simulate
    from robosmc.uncertainty import UncertaintyTooLarge

    puma = load("puma560")
    traj = Quintic((0.0, -0.5, 0.5, 0.0, 0.3, 0.0), (0.6, -0.1, 0.1, 0.8, -0.2, 1.0), 1.0)
    unc = ModelUncertainty.links(puma, 0.05)
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3)
    v = np.asarray(ctrl.uncertainty.friction.velocity_scale)
    assert v.shape == (6,) and np.all(v >= 0.01) and np.any(v > 0.01)  # raised where the sampling needs it
    res = simulate(Plant.from_file(puma), ctrl, traj, duration=1.3)
    assert metrics(res, settle_time=0.2).bound_violations == 0
    step = np.abs(np.diff(res.tau, axis=0)).max(axis=0)
    assert np.all(step <= 0.1 * puma.coulomb_friction), step / puma.coulomb_friction
    monkeypatch.setattr(NominalFriction, "for_sampling", lambda self, window, mobility: self)
    with pytest.raises(UncertaintyTooLarge, match="loop gain"):
        SuctionController(unc, traj, bandwidth=20.0, period=1e-3)


def test_the_error_bound_is_the_worst_case_over_the_declared_friction():
    """The bound against a brute-force maximum, not its formula: at each speed, over a grid of the declared set
    (b and F_c anywhere within the margin, any Coulomb shape between tanh(q̇/v_s) and sgn, written as
    |σ| = t + α (1 - t)), the largest |f - f̂| never exceeds the bound and reaches it at the grid's corner, to
    rounding. The first version's bound, m (b̂|q̇| + F̂_c) + (1 + m) F̂_c (1 - t), is larger by m F̂_c (1 - t):
    at rest 1.5 F̂_c against the true 1.25 F̂_c."""
    m, b0, F0, vs = 0.25, 0.3, 1.2, 0.05
    nom = NominalFriction(np.array([b0]), np.array([F0]), m, velocity_scale=vs)
    grid = np.linspace(-1.0, 1.0, 21)
    b, F, alpha = np.meshgrid(b0 * (1 + m * grid), F0 * (1 + m * grid), (grid + 1) / 2, indexing="ij")
    for qd in (0.0, 1e-4, 0.01, 0.05, 0.2, 1.0, -0.03, -2.0):
        t = np.tanh(qd / vs)
        sigma = np.sign(qd) * (abs(t) + alpha * (1 - abs(t))) if qd else 0.0 * alpha
        worst = np.max(np.abs(b * qd + F * sigma - nom.torque(np.array([qd]))[0]))
        bound = nom.error_bound(np.array([qd]))[0]
        assert worst <= bound * (1 + 1e-12) + 1e-15, qd
        if qd:  # at rest sgn(0) = 0: the shape cannot reach it
            assert worst == pytest.approx(bound, rel=1e-12), qd
        old = m * (b0 * abs(qd) + F0) + (1 + m) * F0 * (1 - abs(t))
        assert old - bound == pytest.approx(m * F0 * (1 - abs(t)), rel=1e-9, abs=1e-15)
