"""Uncertainty declarations: the bounds contain every member of the set and are attained."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.design.bounds import closed_loop, delta_bounds, direction_terms, direction_terms_regressor
from robosmc.errors import InvalidParameter
from robosmc.models import load
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

from .conftest import random_state


def declarations():
    lkc, puma = load("lkc3"), load("puma560_dd")
    return {
        "lkc3 links 15% + 0.5 kg": ModelUncertainty.links(lkc, 0.15, payload=0.5, viscous=0.05, coulomb=0.1),
        "puma links per-link": ModelUncertainty.links(puma, [0.05, 0.1, 0.1, 0.2, 0.2, 0.2], payload=1.0,
                                                      payload_offset=(0.0, 0.0, 0.05)),
        "lkc3 intervals": ModelUncertainty.intervals(lkc, mass=0.1, com=0.01, inertia=0.2, payload=0.3),
        "puma intervals": ModelUncertainty.intervals(puma, mass=0.05, com=0.005, inertia=0.1),
    }


def true_delta(unc, true, q, qd):
    nom = unc.nominal
    return nom.mass_matrix(q) - true.mass_matrix(q), nom.bias(q, qd) - true.bias(q, qd)


@pytest.mark.parametrize("name", sorted(declarations()))
def test_bounds_contain_1000_members_of_the_set(name):
    unc = declarations()[name]
    rng = np.random.default_rng(17)
    states = [random_state(unc.nominal, rng) for _ in range(5)]
    bounds = [delta_bounds(unc, q, qd) for q, qd, _ in states]
    worst = 0.0
    for _ in range(200):  # x 5 states = 1,000 draws
        true = unc.sample(rng)
        for (q, qd, _), (dR, dh) in zip(states, bounds):
            tR, th = true_delta(unc, true, q, qd)
            friction = unc.viscous * np.abs(qd) + unc.coulomb
            # rounding of a difference of O(1) matrices: 1e-12
            assert np.all(np.abs(tR) <= dR + 1e-12)
            assert np.all(np.abs(th) <= dh - friction + 1e-12)
            big = dR > 1e-9  # structurally zero entries are rounding on both sides
            worst = max(worst, float(np.max(np.abs(tR[big]) / dR[big])))
    assert 0.2 < worst <= 1.0  # the draws do come near the bound


@pytest.mark.parametrize("name", sorted(declarations()))
def test_bounds_are_attained_at_a_vertex(name):
    unc = declarations()[name]
    q, qd, _ = random_state(unc.nominal, np.random.default_rng(4))
    dR, dh = delta_bounds(unc, q, qd)
    R_d, h_d = direction_terms(unc, q, qd)
    nom = unc.nominal
    for (i, j) in [(0, 0), (0, nom.n - 1), (nom.n - 1, 1)]:
        c = -np.sign(R_d[:, i, j])  # ΔR = R̂ - R = -Σ c_d w_d R_d: pick the signs that make it +|.|
        theta = unc.parameters(c)
        Y = [nom.regressor(q, np.zeros(nom.n), np.eye(nom.n)[k]) - nom.regressor(q, np.zeros(nom.n),
                                                                                   np.zeros(nom.n))
             for k in range(nom.n)]
        R_true_ij = Y[j][i] @ theta
        # an identity (the vertex attains the bound): equal to rounding, measured 2e-13 relative
        assert nom.mass_matrix(q)[i, j] - R_true_ij == pytest.approx(dR[i, j], rel=1e-9, abs=1e-12)
    c = -np.sign(h_d[:, 0])
    theta = unc.parameters(c)
    h_true0 = nom.regressor(q, qd, np.zeros(nom.n))[0] @ theta
    friction = unc.viscous[0] * abs(qd[0]) + unc.coulomb[0]
    assert nom.bias(q, qd)[0] - h_true0 == pytest.approx(dh[0] - friction, rel=1e-9, abs=1e-12)


def test_directions_reassemble_the_model():
    arm = load("puma560")  # geared: armature as its own direction
    unc = ModelUncertainty.links(arm, 1e-3, armature=1e-3)  # w irrelevant: sum the directions
    q, qd, _ = random_state(arm, np.random.default_rng(0))
    R_d, h_d = direction_terms(unc, q, qd)
    np.testing.assert_allclose(R_d.sum(axis=0), arm.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(h_d.sum(axis=0), arm.bias(q, qd), atol=1e-12)


def test_payload_is_recentred():
    arm = load("lkc3")
    unc = ModelUncertainty.links(arm, 0.0, payload=0.6)
    q = np.array([0.2, 0.3, -0.5])
    J = arm.tip_jacobian(q)
    np.testing.assert_allclose(unc.nominal.mass_matrix(q) - arm.mass_matrix(q), 0.3 * J.T @ J, atol=1e-12)
    dR, _ = delta_bounds(unc, q, np.zeros(3))
    np.testing.assert_allclose(dR, 0.3 * np.abs(J.T @ J), atol=1e-12)  # half the payload either way


def test_rigorous_closed_loop_bounds_hold_for_members_of_the_set():
    arm = load("puma560_dd")
    unc = ModelUncertainty.links(arm, 0.05)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, qd, _ = random_state(arm, rng)
        b = closed_loop(unc, q, qd)
        true = unc.sample(rng)
        MR = np.linalg.solve(true.mass_matrix(q), unc.nominal.mass_matrix(q))  # R⁻¹R̂
        assert np.all(np.abs(MR - np.eye(6)) <= b.Q + 1e-12)
        dh = np.linalg.solve(true.mass_matrix(q), unc.nominal.bias(q, qd) - true.bias(q, qd))
        assert np.all(np.abs(dh) <= b.dh + 1e-12)
    # the first-order forms use R̂⁻¹ for R⁻¹ (an estimate, not a bound): Q = |R̂⁻¹| ΔR⁺ from the exact ΔR⁺,
    # and the paper's ΔR⁺ ≈ r R̂⁺; checked against those products computed here
    Linv = np.abs(np.linalg.inv(unc.nominal.mass_matrix(q)))
    dR, dh = delta_bounds(unc, q, qd)
    first = closed_loop(unc, q, qd, method="first-order")
    np.testing.assert_allclose(first.Q, Linv @ dR, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(first.dh, Linv @ dh, rtol=1e-12, atol=1e-15)
    paper = closed_loop(unc, q, qd, method="paper")
    np.testing.assert_allclose(paper.Q, Linv @ (0.05 * np.abs(unc.nominal.mass_matrix(q))), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(paper.dh, Linv @ (0.05 * np.abs(unc.nominal.bias(q, qd))), rtol=1e-12, atol=1e-15)


def test_the_one_sided_beta_min_holds_at_every_vertex_of_a_true_payload_box_where_46_refuses():
    """lkc3, links ±5% and 0-0.5 kg: the 16 vertices of the box as perturbed robots (Pinocchio's mass matrix of
    each, not the declaration's directions), at random states where ρ(P) < 1. Every ``(R⁻¹R̂)_ii`` is at least
    the one-sided ``β_min`` (docs/theory.md §3.2), which some vertex attains to 1e-6 at every state (the bound is
    tight), while the symmetric ``1 - Q_ii`` of (46) is <= 0 there (it refused the arm). Break-check: with
    ``1 - Q_ii/2`` as the lower end the vertices fall below it."""
    import itertools

    from robosmc.models import Perturbation

    arm = load("lkc3")
    unc = ModelUncertainty.links(arm, 0.05, payload=0.5)
    plants = []
    for c in itertools.product((-1.0, 1.0), repeat=4):
        f = 1 + 0.05 * np.array(c[:3])
        plants.append(Perturbation.uniform(3, mass=f, inertia=f, payload=0.5 if c[3] > 0 else 0.0).apply(arm))
    rng = np.random.default_rng(0)
    checked = refused_by_46 = 0
    for _ in range(20):
        q = rng.uniform(-2, 2, 3)
        try:
            b = closed_loop(unc, q, np.zeros(3))
        except UncertaintyTooLarge:
            continue  # ρ(P) >= 1 here (3 of the 20): no bound to check
        R_hat = unc.nominal.mass_matrix(q)
        low = np.min([np.diag(np.linalg.solve(p.mass_matrix(q), R_hat)) for p in plants], axis=0)
        assert np.all(low >= b.beta_min * (1 - 1e-12)), (q, low, b.beta_min)
        assert np.min(low / b.beta_min) < 1 + 1e-6
        refused_by_46 += bool(np.any(1 - np.diag(b.Q) <= 0))
        checked += 1
    assert checked >= 15 and refused_by_46 == checked, (checked, refused_by_46)  # measured 17 and 17


def _perron_with_nominal_at(unc, q, c):
    """ρ(P) with the nominal moved to θ̂ + Σ c_d w_d φ_d inside the box: R̂ = R(θ̂) + Σ c_d w_d R_d and the box's
    half-widths about it w_d (1 + |c_d|), P = Σ w_d (1 + |c_d|) |R̂⁻¹ R_d| (theory.md §3.2, computed here)."""
    R_d, _ = direction_terms_regressor(unc, q, np.zeros(unc.n))
    w = unc.weights
    R_hat = unc.nominal.mass_matrix(q) + np.tensordot(c * w, R_d, 1)
    P = np.tensordot(w * (1 + np.abs(c)), np.abs(np.linalg.solve(R_hat, R_d)), 1)
    return float(max(abs(np.linalg.eigvals(P))))


@pytest.mark.parametrize("name, payload", [("lkc3", 0.1), ("puma560_dd", 0.5)])
def test_the_box_centre_is_the_nominal_with_the_smallest_perron_root(name, payload):
    """The nominal R̂ that minimises ρ(P) (issue 11's candidate slack): along a scaling of R̂,
    ρ(P_γ) = |1/γ - 1| + ρ(P)/γ >= ρ(P) (theory.md §3.2); moving the nominal anywhere in the box raises it too,
    checked over random shifts at random states. The production bound is the centre's."""
    arm = load(name)
    unc = ModelUncertainty.links(arm, 0.1, payload=payload)
    rng = np.random.default_rng(3)
    m = unc.weights.size
    for _ in range(4):
        q, _, _ = random_state(arm, rng)
        centre = _perron_with_nominal_at(unc, q, np.zeros(m))
        assert closed_loop(unc, q, np.zeros(unc.n)).perron_bound >= centre - 1e-12  # an upper bound of the same ρ
        for scale in (0.02, 0.2):
            for _ in range(6):
                shifted = _perron_with_nominal_at(unc, q, rng.uniform(-scale, scale, m))
                assert shifted >= centre, (q, shifted, centre)


def test_too_much_uncertainty_is_a_clear_error():
    arm = load("puma560_dd")
    unc = ModelUncertainty.links(arm, 0.9)
    q = np.array([0.0, 0.5, -0.5, 0.0, 0.5, 0.0])
    with pytest.raises(UncertaintyTooLarge, match=r"spectral radius of P|beta_min"):
        closed_loop(unc, q, np.zeros(6))
    with pytest.raises(InvalidParameter, match=r"inertia must be in \[0, 1\) per joint"):
        ModelUncertainty.links(arm, 1.5)
    with pytest.raises(InvalidParameter, match=r"coulomb must be >= 0 per joint, got"):
        ModelUncertainty.links(arm, 0.1, coulomb=-1.0)
    with pytest.raises(InvalidParameter, match="payload must be a finite mass"):
        ModelUncertainty.links(arm, 0.1, payload=float("nan"))
    with pytest.raises(InvalidParameter, match="method must be one of"):
        closed_loop(ModelUncertainty.links(arm, 0.1), q, np.zeros(6), method="guess")


def test_absolute_armature_range_is_recentred_and_bounded():
    arm = load("lkc3")
    unc = ModelUncertainty.links(arm, 0.0, armature_range=[0.02, 0.01, 0.004])
    np.testing.assert_allclose(unc.nominal.armature, [0.01, 0.005, 0.002])
    rng = np.random.default_rng(3)
    q = np.array([0.1, 0.2, 0.3])
    dR, _ = delta_bounds(unc, q, np.zeros(3))
    np.testing.assert_allclose(dR, np.diag([0.01, 0.005, 0.002]), atol=1e-15)
    for _ in range(100):
        true = unc.sample(rng)
        assert np.all((true.armature >= 0) & (true.armature <= [0.02, 0.01, 0.004]))
        assert np.all(np.abs(unc.nominal.mass_matrix(q) - true.mass_matrix(q)) <= dR + 1e-15)


def test_jacobian_direction_terms_equal_the_regressor_ones():
    rng = np.random.default_rng(9)
    for unc in declarations().values():
        for _ in range(5):
            q, qd, _ = random_state(unc.nominal, rng)
            R1, h1 = direction_terms(unc, q, qd)
            R2, h2 = direction_terms_regressor(unc, q, qd)
            np.testing.assert_allclose(R1, R2, atol=1e-12)  # J_lᵀ I_d J_l against regressor columns
            np.testing.assert_allclose(h1, h2, atol=1e-12)
