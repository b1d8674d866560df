"""Perturbed (true) models: payload, parameter scaling, seeded draws, consistency."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.errors import InvalidParameter, ModelError
from robosmc.models import Perturbation, RobotModel, check_physical, load, physical_violations

from .conftest import random_state

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@pytest.mark.parametrize("name", ["lkc3", "puma560_dd", "planar2"])
@settings(max_examples=20, deadline=None)
@given(seed=seeds, mass=st.floats(0.01, 5.0))
def test_tip_point_mass_adds_m_JT_J(name, seed, mass):
    arm = load(name)
    q, _, _ = random_state(arm, np.random.default_rng(seed))
    loaded = Perturbation.uniform(arm.n, payload=mass).apply(arm)
    J = arm.tip_jacobian(q)
    # a point mass has no rotational inertia: its kinetic energy is ½ m |J q̇|²
    np.testing.assert_allclose(loaded.mass_matrix(q) - arm.mass_matrix(q), mass * J.T @ J, atol=1e-12)


def test_payload_offset_is_in_the_tip_frame():
    arm = load("lkc3")
    q = np.array([0.3, 0.2, -0.4])
    moved = Perturbation.uniform(3, payload=0.4, payload_offset=(0.1, 0.0, 0.0)).apply(arm)
    # 0.1 m further along link 3 is the tip of a link 0.1 m longer
    longer = Perturbation.uniform(3, length=(1.0, 1.0, (0.23 + 0.1) / 0.23)).apply(arm)
    J = longer.tip_jacobian(q)
    np.testing.assert_allclose(moved.mass_matrix(q) - arm.mass_matrix(q), 0.4 * J.T @ J, atol=1e-12)


@pytest.mark.parametrize("name", ["lkc3", "puma560"])
@settings(max_examples=20, deadline=None)
@given(seed=seeds)
def test_scaling_a_whole_link_scales_its_parameters(name, seed):
    arm = load(name)
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.5, 1.5, arm.n)
    # mass and rotational inertia by a, centre of mass unchanged: parameter vector (m, mc, I_O) by a
    scaled = Perturbation.uniform(arm.n, mass=a, inertia=a).apply(arm)
    theta, theta_s = arm.parameters(), scaled.parameters()
    n10 = 10 * arm.n
    np.testing.assert_allclose(theta_s[:n10], np.repeat(a, 10) * theta[:n10], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(theta_s[n10:], theta[n10:])  # armature untouched
    q, qd, qdd = random_state(arm, rng)
    Y = arm.regressor(q, qd, qdd)
    np.testing.assert_allclose(scaled.inverse_dynamics(q, qd, qdd), Y @ theta_s, atol=1e-10)
    # torque of each link's part scales by its factor
    per_link = [Y[:, 10 * j : 10 * j + 10] @ theta[10 * j : 10 * j + 10] for j in range(arm.n)]
    expected = sum(a[j] * per_link[j] for j in range(arm.n)) + Y[:, n10:] @ theta[n10:]
    np.testing.assert_allclose(scaled.inverse_dynamics(q, qd, qdd), expected, atol=1e-10)


def test_com_scaling_moves_first_moment_only():
    arm = load("lkc3")
    s = Perturbation.uniform(3, com=1.2).apply(arm)
    for j in (1, 2, 3):
        I0, I1 = arm.pin_model.inertias[j], s.pin_model.inertias[j]
        assert I1.mass == I0.mass
        np.testing.assert_allclose(I1.lever, 1.2 * I0.lever)
        np.testing.assert_allclose(I1.inertia, I0.inertia)


def test_length_scaling_moves_joints_and_tip():
    arm = load("lkc3")
    s = Perturbation.uniform(3, length=(1.0, 1.1, 1.2)).apply(arm)
    q = np.zeros(3)
    pin.framesForwardKinematics(s.pin_model, s.data, q)
    tip = s.data.oMf[s.pin_model.getFrameId("tool")].translation
    np.testing.assert_allclose(tip, [0.23 * 1.1 + 0.23 * 1.2, 0, 0], atol=1e-15)


def test_same_seed_same_model_and_draws_are_consistent():
    arm = load("puma560")
    kw = dict(mass=0.3, com=0.2, inertia=0.4, length=0.05, payload=(0.0, 2.0))
    p1 = Perturbation.random(arm.n, np.random.default_rng(7), **kw)
    p2 = Perturbation.random(arm.n, np.random.default_rng(7), **kw)
    assert p1 == p2
    q = np.linspace(-0.5, 0.5, 6)
    np.testing.assert_array_equal(p1.apply(arm).mass_matrix(q), p2.apply(arm).mass_matrix(q))
    assert all(0.7 <= f <= 1.3 for f in p1.mass) and 0 <= p1.payload <= 2.0
    for seed in range(50):
        drawn = Perturbation.random(arm.n, np.random.default_rng(seed), **kw).apply(arm)
        check_physical(drawn, allowed={"joint1", "joint3"})  # as published, see the test below
    assert Perturbation.random(arm.n, np.random.default_rng(8), **kw) != p1


def test_nominal_model_is_not_changed():
    arm = load("lkc3")
    before = arm.mass_matrix(np.zeros(3))
    Perturbation.uniform(3, mass=2.0, length=1.5, payload=1.0).apply(arm)
    np.testing.assert_array_equal(arm.mass_matrix(np.zeros(3)), before)


def test_bad_perturbations():
    with pytest.raises(InvalidParameter, match="mass factors must be > 0"):
        Perturbation.uniform(3, mass=(1.0, -1.0, 1.0))
    with pytest.raises(InvalidParameter, match=r"inertia has shape \(2,\), expected \(3,\)"):
        Perturbation.uniform(3, inertia=(1.0, 1.0))
    with pytest.raises(InvalidParameter, match="payload must be a finite mass >= 0"):
        Perturbation.uniform(3, payload=-0.1)
    with pytest.raises(InvalidParameter, match=r"relative bound must be in \[0, 1\)"):
        Perturbation.random(3, np.random.default_rng(0), mass=1.5)
    with pytest.raises(InvalidParameter, match="rng must be a numpy.random.Generator"):
        Perturbation.random(3, 42, mass=0.1)
    with pytest.raises(InvalidParameter, match="perturbation is for 2 links"):
        Perturbation.uniform(2).apply(load("lkc3"))


def test_check_physical_rejects_a_broken_body():
    arm = load("planar2")
    m = pin.Model(arm.pin_model)
    m.inertias[1] = pin.Inertia(1.0, np.zeros(3), np.diag([0.01, 0.01, 0.05]))  # 0.01 + 0.01 < 0.05
    with pytest.raises(ModelError, match="triangle inequality"):
        check_physical(RobotModel(m))
    # (an indefinite tensor cannot even be built: pinocchio.Inertia refuses it)


def test_published_puma_inconsistent_bodies_are_known():
    # the table gives link 1 only its moment about its own axis (0.35 kg m²), and link 3
    # principal moments 0.0125 + 0.066 < 0.086: both as published, kept as published
    for name in ("puma560", "puma560_dd"):
        assert set(physical_violations(load(name))) == {"joint1", "joint3"}
    for name in ("planar2", "lkc3"):
        assert physical_violations(load(name)) == {}


def test_rotor_inertia_factors_scale_the_reflected_inertia_only():
    """The geared PUMA's rotor inertias (the mass matrix's diagonal addition) scaled by their own factors: the
    mass matrix changes by diag((f - 1) a) exactly, the rigid-body part not at all; the factors are checked."""
    arm = load("puma560")
    f = np.array([0.5, 1.5, 1.0, 0.8, 1.2, 1.1])
    true = Perturbation(*(tuple(np.ones(6)),) * 4, 0.0, (0.0, 0.0, 0.0), tuple(f)).apply(arm)
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(true.mass_matrix(q) - arm.mass_matrix(q), np.diag((f - 1) * arm.armature), atol=1e-12)
    assert Perturbation.uniform(arm.n).armature == ()  # no factors: unchanged, as before
    with pytest.raises(InvalidParameter, match="armature factors must be > 0"):
        Perturbation(*(tuple(np.ones(6)),) * 4, 0.0, (0.0, 0.0, 0.0), (1.0, -1.0, 1.0, 1.0, 1.0, 1.0))
