"""The suction law's arithmetic (robosmc.design.suction_core) against independent computations."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.design import dynamic_balance_rate, perron_root
from robosmc.design import suction_core as core
from robosmc.design.balance import layer_shift, no_shift
from robosmc.design.bounds import direction_terms_regressor, jacobian_terms
from robosmc.design.linalg import perron_bound, solve_small
from robosmc.models import load
from robosmc.uncertainty import ModelUncertainty

from .conftest import random_state


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 7), scale=st.floats(0.01, 3.0))
def test_perron_bound_bounds_the_spectral_radius_and_decides_below_one(seed, n, scale):
    B = scale * np.random.default_rng(seed).uniform(0, 1, (n, n)) / n
    rho = float(np.max(np.abs(np.linalg.eigvals(B))))  # LAPACK's eigenvalues, not the power iteration
    ub = perron_bound(B)
    assert ub >= rho - 1e-12 * max(1.0, rho)
    if abs(rho - 1.0) > 1e-9:  # the decision the callers make is exact
        assert (ub < 1.0) == (rho < 1.0), (ub, rho)
    if ub >= 1.0:
        assert ub == pytest.approx(rho, rel=1e-9)  # exact whenever >= 1


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 12), m=st.integers(1, 12), permute=st.booleans())
def test_solve_small_against_lapack(seed, n, m, permute):
    """Against NumPy's LAPACK solve on well-conditioned random systems, a row-permuted one included (it needs
    the pivoting): the residual to rounding, cond ~ 10 here (diagonal shift)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) + 3 * np.sqrt(n) * np.eye(n)
    if permute:
        A = A[rng.permutation(n)]
    B = rng.normal(size=(n, m))
    X = solve_small(A, B)
    np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(A @ X, B, atol=1e-12 * max(1.0, np.abs(B).max()) * n)


def test_solve_small_needs_the_pivot_and_refuses_a_singular_matrix():
    A = np.array([[0.0, 1.0], [1.0, 0.0]])  # a zero first pivot: elimination without row swaps fails
    np.testing.assert_array_equal(solve_small(A, np.eye(2)), A)
    with pytest.raises(ZeroDivisionError, match="singular matrix"):
        solve_small(np.array([[1.0, 2.0], [2.0, 4.0]]), np.eye(2))


def test_perron_root_is_the_spectral_radius_not_a_row_sum():
    # ρ of [[0, a], [b, 0]] is sqrt(ab); its max row sum is max(a, b)
    B = np.array([[0.0, 0.99], [0.01, 0.0]])
    assert perron_root(B) == pytest.approx(np.sqrt(0.99 * 0.01), rel=1e-12)
    assert perron_bound(B) >= perron_root(B)


def _random_bounds(rng, n, size):
    Q = size * rng.uniform(0, 1, (n, n)) / n
    return Q, rng.uniform(0, 2, n)


def _neumann_matrix(rng, n, radius):
    """A random nonnegative ``P`` with spectral radius ``radius`` (LAPACK's), often diagonally heavy."""
    P = rng.uniform(0, 1, (n, n)) * rng.uniform(0, 1, (n, 1)) + np.diag(rng.uniform(0, 3, n))
    return P * (radius / max(abs(np.linalg.eigvals(P))))


def _neumann_bounds(rng, n, size):
    """``Q = P(I - P)⁻¹`` (the rigorous bounds' form) for a random ``P`` of spectral radius ``1.5 size`` (<= 0.9)."""
    P = _neumann_matrix(rng, n, 1.5 * size)
    return P @ np.linalg.inv(np.eye(n) - P), rng.uniform(0, 2, n)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 7), size=st.floats(0.01, 0.6), dynamic=st.booleans(),
       one_sided=st.booleans())
def test_the_exact_law_makes_every_joint_outside_its_layer_slide_for_every_closed_loop_in_the_bounds(
        seed, n, size, dynamic, one_sided):
    """The sliding condition (26) against the worst closed loop the bounds allow, not against the law's formulas:
    with the law's own command ``u`` (:func:`~robosmc.design.suction_core.torque` with ``R̂ = I``, ``ĥ = 0``),
    ``ṡ = (I + E) u + u0 + d`` for every ``|E_ij| <= Q_ij`` and ``|d_i| <= dh_i``; for a joint outside its
    layer (``|s_i| >= Φ_i``) the worst ``sgn(s_i) ṡ_i``, at a vertex ``E_ii = ±Q_ii`` with the off-diagonal
    ``E_ij`` and ``d_i`` at their worst sign, is at most ``Φ̇_i - η_i`` (``Φ̇ = 0`` for the static balance,
    (28)-(29) for the dynamic one, whose ``k̄ = k - k(X_d) + λΦ/β``). With ``one_sided``, ``Q = P(I - P)⁻¹`` of a
    random ``P`` (ρ up to 0.95) and the diagonal's lower end is the one-sided ``(1 + Q_ii)/(1 + 2Q_ii) - 1``
    (the test below checks that end against true inverses). Break-check: a gain numerator without the
    coupling ``Δ_ij |u_j|`` lets it win."""
    rng = np.random.default_rng(seed)
    Q, dh = _neumann_bounds(rng, n, size) if one_sided else _random_bounds(rng, n, size)
    m = core.margins(Q, one_sided)
    if m.status != core.DONE:
        return  # β_min <= 0: no gains exist (tested below)
    u0, phi = rng.normal(0, 5, n), rng.uniform(0.1, 2, n)
    s = phi * rng.uniform(-3, 3, n)
    kd, lam, eta = rng.uniform(0, 5, n), rng.uniform(5, 40, n), rng.uniform(0.01, 1, n)
    shift = (layer_shift if dynamic else no_shift)(lam, phi, m.beta, kd)
    g = core.exact_gains(Q, dh, m, u0, s, phi, shift, eta, 1.0, False)
    if g.status == core.INADMISSIBLE:
        # (A5) inadmissible: the real eigenvalues of A are not all positive
        A = np.eye(n) - core.gain_matrix(Q, m.beta, m.G, np.clip(s / phi, -1, 1))
        assert np.min(np.linalg.eigvals(A).real) <= 1e-12
        return
    u = core.torque(np.eye(n), np.zeros(n), m.G, m.c, u0, g.k + shift, s, phi)
    for i in np.flatnonzero(np.abs(s) >= phi):
        sign = np.sign(s[i])
        coupling = sum(Q[i, j] * abs(u[j]) for j in range(n) if j != i)
        lower = (1 + Q[i, i]) / (1 + 2 * Q[i, i]) - 1 if one_sided else -Q[i, i]
        worst = max(sign * ((1 + e) * u[i] + u0[i]) for e in (lower, Q[i, i])) + coupling + dh[i]
        phi_dot = dynamic_balance_rate(phi[i], kd[i], m.beta[i], lam[i]) if dynamic else 0.0
        # the terms are O(k): rounding at 1e-9 of their size
        assert worst <= phi_dot - eta[i] + 1e-9 * (1 + abs(u[i]) + coupling + dh[i]), (i, worst, phi_dot - eta[i])


def test_margins_by_hand():
    # Q_ii = 0.2: β_min = 0.8, β_max = 1.2, β = sqrt(1.5), G = 1/sqrt(0.96)
    status, bmin, beta, G, c, zeta = core.margins(np.array([[0.2, 0.1], [0.0, 0.2]]), False)
    assert status == core.DONE
    np.testing.assert_allclose(bmin, 0.8)
    np.testing.assert_allclose(beta, np.sqrt(1.5))
    np.testing.assert_allclose(G, 1 / np.sqrt(0.96))
    b = np.sqrt(1.5)
    np.testing.assert_allclose(c, 2 / (b + 1 / b))
    np.testing.assert_allclose(zeta, (b - 1 / b) / (b + 1 / b))
    assert core.margins(np.array([[1.0, 0.0], [0.0, 0.1]]), False)[0] == core.BETA_MIN
    # one-sided, Q_ii = 1 (refused above): β_min = 2/3, β_max = 2, β = sqrt(3), G = sqrt(3)/2
    status, bmin, beta, G, _, _ = core.margins(np.array([[1.0, 0.0], [0.0, 0.1]]), True)
    assert status == core.DONE
    np.testing.assert_allclose(bmin, [2 / 3, 1.1 / 1.2])
    np.testing.assert_allclose(beta[0], np.sqrt(3.0))
    np.testing.assert_allclose(G[0], np.sqrt(3.0) / 2)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 7), radius=st.floats(0.01, 0.99))
def test_the_one_sided_margin_bounds_every_inverse_the_neumann_set_allows(seed, n, radius):
    """For every ``|E| <= P`` with ``ρ(P) < 1``: ``(I + E)⁻¹``'s diagonal lies in
    ``[(1 + Q_ii)/(1 + 2Q_ii), 1 + Q_ii]`` and its off-diagonal within ``Q_ij``, ``Q = P(I - P)⁻¹`` (the one-sided
    diagonal, docs/theory.md §3.2), checked against LAPACK's inverse at the vertices ``E = ±P`` entrywise (random
    signs, plus the all-negative and the diagonal-only vertices, where the diagonal's extremes sit) and inside.
    The lower end is attained in one dimension (``E = P``: ``1/(1 + P)``, asserted); over 300 such draws the
    smallest diagonal seen is within 0.002% of it on the median draw, 0.55% at the 90th percentile, 7.3% at worst
    (so little is left between the bound and the set). Break-check: ``1 - Q_ii/2`` as the lower end fails on 228
    of those 300 draws.
    """
    rng = np.random.default_rng(seed)
    P = _neumann_matrix(rng, n, radius)
    Q = P @ np.linalg.inv(np.eye(n) - P)
    lower = core.lower_margin(Q, True)
    assert np.all(lower > 0) and np.all(lower <= 1)
    seen = np.full(n, np.inf)
    signs = [np.ones((n, n)), np.eye(n)] + [rng.choice((-1.0, 1.0), (n, n)) for _ in range(30)]
    for S in signs + [rng.uniform(-1, 1, (n, n)) for _ in range(10)]:
        M = np.linalg.inv(np.eye(n) + S * P)
        d, off = np.diag(M), np.abs(M - np.diag(np.diag(M)))
        tol = 1e-10 * np.abs(M).max()
        assert np.all(d >= lower - tol) and np.all(d <= 1 + np.diag(Q) + tol), (d, lower)
        assert np.all(off <= Q - np.diag(np.diag(Q)) + tol)
        seen = np.minimum(seen, d)
    if n == 1:
        assert seen[0] == pytest.approx(1 / (1 + P[0, 0]), rel=1e-12) == pytest.approx(lower[0], rel=1e-12)


def test_rigorous_bounds_are_the_neumann_series():
    rng = np.random.default_rng(3)
    P = rng.uniform(0, 0.1, (4, 4))
    Linv = rng.normal(0, 1, (4, 4))
    hsum, d_max = rng.uniform(0, 1, 4), rng.uniform(0, 1, 4)
    status, rho, Q, dh = core.rigorous_bounds(P, hsum, Linv, d_max)
    series = sum(np.linalg.matrix_power(P, k) for k in range(1, 60))  # P + P² + ... = P (I - P)⁻¹
    np.testing.assert_allclose(Q, series, rtol=1e-12)
    v = hsum + np.abs(Linv) @ d_max
    np.testing.assert_allclose(dh, v + series @ v, rtol=1e-12)
    assert core.rigorous_bounds(2 * np.ones((3, 3)), hsum[:3], Linv[:3, :3], d_max[:3])[0] == core.UNBOUNDED


def test_jacobian_sums_equal_the_sums_over_regressor_matrices():
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.5, armature=0.1)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd, _ = random_state(unc.nominal, rng)
        Linv = np.linalg.inv(unc.nominal.mass_matrix(q))
        R_d, h_d = direction_terms_regressor(unc, q, qd)  # regressor columns: an independent route
        P1, h1 = core.direction_sums(Linv, R_d, h_d, unc.weights)
        J, h_d2 = jacobian_terms(unc, q, qd)
        bodies, I6 = unc.spatial
        P2, h2 = core.jacobian_sums(Linv, J, I6, bodies, unc.armature_matrices, h_d2, unc.weights)
        np.testing.assert_allclose(P2, P1, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(h2, h1, rtol=1e-10, atol=1e-13)


def test_direction_torques_are_the_regressor_times_each_direction():
    import pinocchio as pin

    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.5, armature=0.1)
    rng = np.random.default_rng(3)
    q, qd, _ = random_state(unc.nominal, rng)
    m = unc.nominal
    Y = pin.computeJointTorqueRegressor(m.pin_model, m.data, q, qd, np.zeros(m.n))
    full = (Y @ unc.link_directions).T  # every parameter of every direction, dense
    np.testing.assert_allclose(core.direction_torques(Y, unc.spatial[0], unc.link_directions), full,
                               rtol=1e-12, atol=1e-12 * np.abs(full).max())


def test_motion_torques_are_the_regressor_times_each_direction():
    """``h_d`` from the bodies' motion after ``rnea`` (the compiled tick's route) against Pinocchio's joint-torque
    regressor times each direction (another algorithm, a fresh workspace), and the workspace's ``ĥ`` against the
    regressor times the nominal parameters, at random states of two arms with a payload and armature declared."""
    import pinocchio as pin

    from robosmc.design.bounds import JacobianWorkspace

    rng = np.random.default_rng(11)
    for name in ("puma560", "lkc3"):
        unc = ModelUncertainty.links(load(name), 0.1, payload=0.5, armature=0.1)
        m = unc.nominal
        pm, n = m.pin_model, m.n
        bodies, I6 = unc.spatial
        joints = sorted(set(bodies.tolist()))
        ws = JacobianWorkspace(m, [j + 1 for j in joints])
        for _ in range(5):
            q, qd, _ = random_state(m, rng)
            h = ws.update(q, qd).copy()
            J = core.local_jacobians(ws.world, ws.rotation_list, ws.translation_list, np.array(joints),
                                     ws.support, np.zeros((n, 6, n)))
            h_d = core.motion_torques(ws.velocity_list, ws.acceleration_list, np.array(joints), I6, bodies, J)
            Y = pin.computeJointTorqueRegressor(pm, pm.createData(), q, qd, np.zeros(n))
            full = (Y @ unc.link_directions).T
            # the same sums in another order: a few ulps of the largest term
            np.testing.assert_allclose(h_d, full, rtol=0, atol=1e-12 * np.abs(full).max(), err_msg=name)
            np.testing.assert_allclose(h, Y @ unc.theta[:10 * n], rtol=0, atol=1e-12 * np.abs(h).max() + 1e-13)


TRACE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from robosmc.controllers import SuctionController
    from robosmc.models import load
    from robosmc.trajectories import Quintic
    from robosmc.uncertainty import ModelUncertainty

    traj = Quintic((0.0, -0.6, 0.6, 0.0, 0.4, 0.0), (0.8, 0.0, -0.2, 1.2, -0.4, 1.5), 1.5)
    unc = ModelUncertainty.links(load("puma560_dd"), 0.15, payload=1.0, viscous=0.01)
    out = {}
    for gains, bounds, balance in (("exact", "rigorous", "dynamic"), ("exact", "first-order", "static"),
                                   ("simplified", "rigorous", "dynamic")):
        ctrl = SuctionController(unc, traj, bandwidth=[15.0] * 3 + [30.0] * 3, period=1e-3, gains=gains,
                                 bounds=bounds, balance=balance, structure=[(0, 1, 2), (3, 4, 5)], horizon=0.05)
        rng = np.random.default_rng(5)
        taus = []
        for k in range(40):
            q_d, qd_d, _ = traj.evaluate(k * 1e-3)
            taus.append(ctrl.step(k * 1e-3, q_d + rng.normal(0, 0.02, 6), qd_d + rng.normal(0, 0.2, 6)).tolist())
        sig = ctrl.signals()
        out[gains + " " + bounds] = {"tau": taus, **{key: sig[key].tolist() for key in
                                     ("k", "kbar", "Phi", "beta", "precision_bound", "velocity_bound")}}
    json.dump(out, sys.stdout)
""")


def _trace(env_extra: dict) -> dict:
    env = {**os.environ, **env_extra}
    done = subprocess.run([sys.executable, "-c", TRACE], capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout)


def test_interpreted_and_compiled_suction_law_agree():
    """The same functions with NUMBA_DISABLE_JIT=1 (plain Python) and compiled: one arithmetic, two executions."""
    interpreted = _trace({"NUMBA_DISABLE_JIT": "1"})
    compiled = _trace({})
    assert interpreted.keys() == compiled.keys() and len(compiled) == 3
    for case in compiled:
        for key, value in compiled[case].items():
            # the same operations in the same order; LAPACK inverses may differ in the last bits
            np.testing.assert_allclose(interpreted[case][key], value, rtol=1e-10, atol=1e-12, err_msg=case + key)
