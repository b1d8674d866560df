"""Set-membership estimation (docs/theory.md §5.3): the box never loses the truth, and it shrinks.

The propagation is checked against linear programming (SciPy's ``linprog``:
a second algorithm), the friction enclosure against sampled velocity paths,
the midpoint rule's default bound against the residual of a run with the
true model, and containment over seeded runs with plants at the box's
vertices and disturbances at their declared bound in the sign that pushes
the estimate.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from robosmc.controllers import ComputedTorque
from robosmc.errors import InvalidParameter
from robosmc.estimation import SetMembershipEstimator, coordinates, interval_load, model_with_parameters, tighten
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Sinusoid
from robosmc.uncertainty import ModelUncertainty, TorqueTerms, friction_torque

MOTION = Sinusoid((0.3, -0.2, 0.4), (0.5, 0.4, 0.6), (0.3, 0.45, 0.6), duration=2.0)


def lp_range(A, L, U, lo, hi, j):
    """The exact range of ``x_j`` over ``{lo <= x <= hi, L <= A x <= U}`` (None if empty)."""
    m = A.shape[1]
    A_ub, b_ub = np.vstack([A, -A]), np.concatenate([U, -L])
    out = []
    for sign in (1.0, -1.0):
        c = np.zeros(m)
        c[j] = sign
        r = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=list(zip(lo, hi)), method="highs")
        if r.status == 2:
            return None
        out.append(sign * r.fun)
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 3), st.integers(1, 5))
def test_tightening_contains_the_exact_set_and_is_exact_for_one_strip(seed, rows, m):
    """Every point of box ∩ strips stays in the tightened box (outer bound: ``linprog``'s exact range of each
    coordinate lies inside it); with one strip, interval propagation is the exact projection."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(rows, m)) * (rng.random((rows, m)) > 0.2)
    x0 = rng.uniform(-1, 1, m)  # a point that satisfies every strip
    width = rng.uniform(0.05, 2.0, rows)
    centre = A @ x0 + rng.uniform(-0.5, 0.5, rows) * width
    L, U = centre - width / 2 - 1e-9, centre + width / 2 + 1e-9
    L, U = np.minimum(L, A @ x0), np.maximum(U, A @ x0)
    lo, hi = -np.ones(m), np.ones(m)
    assert tighten(lo, hi, A, L, U) == 0
    assert np.all(lo <= x0 + 1e-12) and np.all(x0 <= hi + 1e-12)
    for j in range(m):
        exact = lp_range(A, L, U, -np.ones(m), np.ones(m), j)
        assert exact is not None
        assert lo[j] <= exact[0] + 1e-7 and exact[1] <= hi[j] + 1e-7
        if rows == 1:  # one strip: the projection itself
            assert lo[j] == pytest.approx(exact[0], abs=1e-7) and hi[j] == pytest.approx(exact[1], abs=1e-7)


def test_a_contradicting_strip_is_counted_and_changes_nothing():
    lo, hi = -np.ones(2), np.ones(2)
    A = np.array([[1.0, 1.0]])
    assert tighten(lo, hi, A, np.array([3.0]), np.array([4.0])) == 2  # x1 + x2 >= 3 is outside the box
    assert lo.tolist() == [-1.0, -1.0] and hi.tolist() == [1.0, 1.0]


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 100_000))
def test_the_interval_load_encloses_the_mean_friction_of_every_velocity_path(seed):
    """Random velocity paths of slope ``<= a`` between the two ends, a true friction anywhere in the declared
    spread (coefficients within the margin, extra viscous and Coulomb within their bounds, a disturbance within
    its bound): the mean load lies in ``[F_lo, F_hi]``."""
    rng = np.random.default_rng(seed)
    n, T, a = 3, 1e-3, rng.uniform(10, 500)
    b, Fc, vs, margin = rng.uniform(0, 0.5, n), rng.uniform(0, 1, n), 0.01, 0.25
    bmax, Fmax, dist = rng.uniform(0, 0.1, n), rng.uniform(0, 0.1, n), rng.uniform(0, 0.1, n)
    v0 = rng.normal(0, 0.02, n) * rng.choice([1, 100], n)
    # a path from v0 with |slope| <= a: piecewise constant slopes, reflected to stay feasible
    K = 64
    slopes = rng.uniform(-a, a, (K, n))
    v = v0 + np.concatenate([np.zeros((1, n)), np.cumsum(slopes * T / K, axis=0)])
    v1 = v[-1]
    true_b = b * (1 + margin * rng.uniform(-1, 1, n)) + bmax * rng.uniform(-1, 1, n)
    true_F = Fc * (1 + margin * rng.uniform(-1, 1, n)) + Fmax * rng.uniform(-1, 1, n)
    d = dist * rng.uniform(-1, 1, n)
    vs_true = rng.uniform(1e-4, vs)  # the declared law: a true Coulomb at least as sharp as the modelled one
    load_path = true_b * v + true_F * np.tanh(v / vs_true) + d
    mid = 0.5 * (load_path[1:] + load_path[:-1]).mean(axis=0)  # the mean over the interval (trapezoid on 64 steps)
    F_lo, F_hi = interval_load(v0, v1, np.full(n, a * T), TorqueTerms(bmax, Fmax, dist, b, Fc, np.full(n, vs), margin))
    tol = 1e-9 + 0.05 * np.abs(true_F) * a * T / K / vs_true  # the trapezoid's own error on a steep tanh
    assert np.all(F_lo <= mid + tol) and np.all(mid <= F_hi + tol), (F_lo, mid, F_hi)


def test_the_default_discretisation_bound_covers_the_midpoint_residual_of_a_run():
    """With the true model the strips' residual is the midpoint rule's alone: measured on a 1 kHz run with a
    delay and a 0.3 kg payload, it stays below 1/100 of the default bound (which is about 400x it)."""
    arm = load("lkc3")
    true = Perturbation.uniform(3, payload=0.3).apply(arm)
    res = simulate(Plant(true, delay_samples=1), ComputedTorque(arm, MOTION, bandwidth=20.0, period=1e-3), MOTION,
                   duration=2.0)
    theta, T = true.parameters(), 1e-3
    worst = 0.0
    for k in range(len(res.t) - 1):
        q0, q1, v0, v1 = res.q[k], res.q[k + 1], res.qd[k], res.qd[k + 1]
        r = res.tau_applied[k] - true.regressor((q0 + q1) / 2, (v0 + v1) / 2, (v1 - v0) / T) @ theta
        eps = 1e-3 * np.abs(res.tau_applied[k]) + 1e-3
        worst = max(worst, float(np.max(np.abs(r) / eps)))
    assert 0 < worst < 1e-2, worst


def declared():
    return ModelUncertainty.links(load("lkc3"), 0.05, payload=0.5, viscous=0.02, coulomb=0.05, disturbance=0.05)


def vertex_plants(unc):
    """Every vertex of the box (each link at 1 ± r, the payload at 0 or its maximum)."""
    r, m = 0.05, unc.payload
    for c in itertools.product((-1.0, 1.0), repeat=4):
        f = 1 + r * np.array(c[:3])
        yield Perturbation.uniform(3, mass=f, inertia=f, payload=m if c[3] > 0 else 0.0).apply(load("lkc3")), c


def estimate_run(unc, true, disturbance, *, duration=1.5, viscous=0.02, coulomb=0.05):
    plant = Plant(true, viscous_friction=viscous, coulomb_friction=coulomb, delay_samples=1, disturbance=disturbance)
    res = simulate(plant, ComputedTorque(unc.nominal, MOTION, bandwidth=20.0, period=1e-3), MOTION,
                   duration=duration)
    est = SetMembershipEstimator(unc, 1e-3, acceleration_max=200.0)
    x = coordinates(unc, true)
    margins = []
    for k in range(len(res.t) - 1):
        assert est.update(res.q[k], res.qd[k], res.q[k + 1], res.qd[k + 1], res.tau_applied[k])
        margins.append(min((x - est.lower).min(), (est.upper - x).min()))
    return est, x, np.array(margins)


def test_the_truth_stays_inside_at_every_vertex_under_a_pushing_disturbance():
    """All 16 vertices of the box, each with the disturbance at its bound in the sign of the payload's torque
    (it pushes the estimate's payload up) and friction beyond the model at its bounds: inside at every tick."""
    unc = declared()
    for true, c in vertex_plants(unc):
        def push(t, q, qd, rng, sign=c[3]):
            return sign * 0.05 * np.ones(3)

        est, x, margins = estimate_run(unc, true, push, duration=1.0)
        assert np.all(np.abs(x) <= 1 + 1e-9)
        assert margins.min() >= -1e-9, (c, margins.min())
        assert est.contradictions == 0 and est.premise_failures == 0


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 10_000))
def test_the_truth_stays_inside_over_random_plants_and_disturbances(seed):
    """Random plants of the set (seeded), a disturbance that switches between its bounds at random, and the
    estimate shrinks: the payload's interval ends well below its declared width on this exciting motion."""
    unc = declared()
    rng = np.random.default_rng(seed)
    true = unc.sample(rng)

    def noise(t, q, qd, r):
        return 0.05 * r.choice([-1.0, 1.0], 3)

    est, x, margins = estimate_run(unc, true, noise, duration=2.0)
    assert margins.min() >= -1e-9
    assert est.upper[3] - est.lower[3] < 0.5  # from 2 (the declared [-1, 1])


def test_a_bound_that_does_not_hold_loses_the_truth():
    """The guarantee is conditional on the declared bounds: a disturbance 20x its declared bound loses the truth
    (or is caught as a contradiction), so the containment tests above can fail."""
    unc = declared()
    true = Perturbation.uniform(3, payload=0.25).apply(load("lkc3"))

    def big(t, q, qd, rng):
        return np.full(3, 1.0)

    est, x, margins = estimate_run(unc, true, big, duration=1.0)
    assert margins.min() < -1e-6 or est.contradictions > 0


def test_reopen_and_the_shrunk_declaration():
    unc = declared()
    est = SetMembershipEstimator(unc, 1e-3, acceleration_max=200.0)
    est._lo[:], est._hi[:] = [-0.5, 0.0, -1.0, 0.2], [0.5, 1.0, 1.0, 0.4]
    now = est.uncertainty_now()
    # its members are the box's: the vertices of the new set are the old box's corners
    for c in itertools.product((-1.0, 1.0), repeat=4):
        theta = now.parameters(np.array(c))
        xs = np.linalg.lstsq(est.D, theta - unc.theta, rcond=None)[0]
        assert est.contains(xs, tolerance=1e-8)
    mid = np.array([0.0, 0.5, 0.0, 0.3])  # the box's centre: the re-centred nominal's parameters
    assert np.allclose(now.nominal.parameters(), unc.theta + est.D @ mid)
    est.reopen("payload")
    assert est.lower[3] == -1.0 and est.upper[3] == 1.0 and est.lower[1] == 0.0
    with pytest.raises(InvalidParameter, match="no declared direction"):
        est.reopen("gripper")


def test_model_with_parameters_round_trips():
    """Also for a massless body (the PUMA 560's first link: no centre of mass to divide by)."""
    for name in ("lkc3", "puma560"):
        arm = load(name)
        theta = Perturbation.uniform(arm.n, mass=1.1, payload=0.2).apply(arm).parameters()
        back = model_with_parameters(arm, theta).parameters()
        assert np.all(np.isfinite(back)) and np.allclose(back, theta, atol=1e-12)


def test_bad_input_names_the_parameter():
    unc = declared()
    for kw, word in ((dict(acceleration_max=0.0), "acceleration_max"), (dict(acceleration_max=1.0, discretisation=-1),
                                                                        "discretisation")):
        with pytest.raises(InvalidParameter, match=word):
            SetMembershipEstimator(unc, 1e-3, **kw)
    with pytest.raises(InvalidParameter, match="extra_torque"):
        SetMembershipEstimator(ModelUncertainty.links(load("lkc3"), 0.05, extra_torque=lambda q, qd, t: np.ones(3)),
                               1e-3, acceleration_max=1.0)
    est = SetMembershipEstimator(unc, 1e-3, acceleration_max=1.0)  # 1 rad/s²: the run's accelerations exceed it
    assert not est.update(np.zeros(3), np.zeros(3), np.zeros(3), np.full(3, 0.01), np.zeros(3))
    assert est.premise_failures == 1


def test_friction_torque_is_what_the_enclosure_brackets():
    """The enclosure's centre term is the compensated law itself at the hull's ends (the same compiled function)."""
    b, F, vs = np.array([0.1]), np.array([0.2]), np.array([0.01])
    lo, hi = interval_load(np.array([0.5]), np.array([0.5]), np.array([0.0]),
                           TorqueTerms(np.zeros(1), np.zeros(1), np.zeros(1), b, F, vs, 0.0))
    assert lo[0] == pytest.approx(friction_torque(b, F, vs, np.array([0.5]))[0])
    assert hi[0] == pytest.approx(lo[0])


def test_an_intervals_declaration_is_estimated_too():
    """Per-parameter directions (``ModelUncertainty.intervals``: mass, first moments, inertias of each link, and
    the payload): a plant drawn in the set stays inside at every tick."""
    arm = load("lkc3")
    unc = ModelUncertainty.intervals(arm, mass=0.05, com=0.0, inertia=0.05, payload=0.5, viscous=0.02, coulomb=0.05,
                                     disturbance=0.05)
    true = unc.sample(np.random.default_rng(1))
    x = coordinates(unc, true)
    D = unc.directions * unc.weights
    assert np.abs(D @ x - (true.parameters() - unc.theta)).max() < 1e-9 and np.abs(x).max() <= 1 + 1e-9

    def square(t, q, qd, rng):
        return 0.05 * np.sign(np.sin(5 * t + np.arange(3)))

    est, _, margins = estimate_run(unc, true, square, duration=1.5)
    assert margins.min() >= -1e-9 and est.contradictions == 0
    assert (est.upper - est.lower).min() < 2.0  # something was learned
