"""Trajectories: derivatives against finite differences, end points, continuity, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robosmc.cartesian import CartesianTrajectory, cartesian_trajectory
from robosmc.errors import InvalidParameter
from robosmc.models import load
from robosmc.trajectories import Cycloidal, Quintic, Sequence, Sinusoid, StateTrajectory, lkc_trajectory

TRAJS = {
    "lkc": lkc_trajectory(),
    "quintic": Quintic((0.0, 1.0), (1.0, -2.0), 0.7),
    "sinusoid": Sinusoid(offset=(0.1, 0.2), amplitude=(0.5, 0.3), frequency=(1.0, 2.5), phase=(0.0, 1.0)),
    "sequence": Sequence(waypoints=((0, 0), (1, 2), (1, 2), (-1, 0)), durations=(0.5, 0.2, 0.8)),
    "sequence-cycloidal": Sequence(waypoints=((0, 0), (1, 2), (-1, 0)), durations=(0.5, 0.8), profile="cycloidal"),
    # the LKC arm's tool along two lines (inverse kinematics, robosmc.cartesian), 0.6 s and 0.9 s
    "cartesian": cartesian_trajectory(load("lkc3"), [0.2, 0.3, 0.5], [[0.35, 0.1, 0.2], [0.3, -0.05, 0.3]],
                                      durations=[0.6, 0.9], orientation=False),
}


@pytest.mark.parametrize("name", sorted(TRAJS))
@settings(max_examples=30, deadline=None)
@given(u=st.floats(0.01, 0.99))
def test_derivatives_match_central_differences(name, u):
    traj = TRAJS[name]
    t = u * traj.duration
    # a difference across a joint between segments sees the jerk jump: such points are rejected, not passed
    assume(not (isinstance(traj, Sequence) and np.min(np.abs(t - np.cumsum((0,) + traj.durations))) < 1e-3))
    assume(not (isinstance(traj, CartesianTrajectory) and np.min(np.abs(t - np.array(traj._starts))) < 1e-3))
    h = 1e-5
    q, qd, qdd = traj.evaluate(t)
    # O(h²) truncation (~1e-9 here) plus rounding eps/h (~1e-11)
    np.testing.assert_allclose((traj.position(t + h) - traj.position(t - h)) / (2 * h), qd, atol=1e-6)
    np.testing.assert_allclose((traj.evaluate(t + h)[1] - traj.evaluate(t - h)[1]) / (2 * h), qdd, atol=1e-5)
    np.testing.assert_allclose((traj.evaluate(t + h)[2] - traj.evaluate(t - h)[2]) / (2 * h), traj.jerk(t),
                               atol=1e-4 * max(1, np.abs(traj.jerk(t)).max()))
    np.testing.assert_allclose((traj.jerk(t + h) - traj.jerk(t - h)) / (2 * h), traj.snap(t),
                               atol=1e-4 * max(1, np.abs(traj.snap(t)).max()))
    D = traj.derivatives(t, 4)
    # the scalar path (derivatives, Horner's form) and the vectorised one (jerk) sum the same polynomial in another
    # order: they may differ by a few ulps of its largest terms, not of its value, which is smaller where the
    # terms cancel (u = 0.963: 5.6 ulps of the value). The quintic's jerk 60 - 360u + 360u² has terms up to 13
    # times its largest value over the motion, so 4 ulps of 13 x that largest value.
    jmax = np.abs(traj.jerk(np.linspace(0.0, traj.duration, 201))).max()
    np.testing.assert_allclose(D[3], traj.jerk(t), rtol=0, atol=4 * 13 * np.finfo(float).eps * jmax)


def test_vectorised_shapes_match_scalar_calls():
    traj = TRAJS["sequence"]
    t = np.linspace(-0.1, 1.6, 37)
    Q, QD, QDD = traj.evaluate(t)
    assert Q.shape == (37, 2)
    for k in (0, 5, 20, 36):
        q, qd, qdd = traj.evaluate(t[k])
        assert q.shape == (2,)
        np.testing.assert_allclose(Q[k], q, rtol=1e-13, atol=1e-15)  # Horner's form in the scalar path
        np.testing.assert_allclose(QDD[k], qdd, rtol=1e-13, atol=1e-12)


def _concrete(cls):
    for sub in cls.__subclasses__():
        if not sub.__name__.startswith("_"):
            yield sub
        yield from _concrete(sub)


def test_every_trajectory_type_has_its_own_scalar_fast_path():
    from robosmc.trajectories import Trajectory

    types = set(_concrete(Trajectory))
    from robosmc.cartesian import CartesianTrajectory

    assert types == {Cycloidal, Quintic, Sinusoid, Sequence, StateTrajectory, CartesianTrajectory}  # add new ones
    for cls in types:
        assert cls._at is not Trajectory._at, f"{cls.__name__} has no scalar fast path"


FAST = dict(TRAJS, state=StateTrajectory(channels=(Quintic((0.0,), (1.0,), 0.7), TRAJS["lkc"].__class__(
    (0.2,), (-0.3,), 1.1), Sinusoid(offset=(0.1,), amplitude=(0.4,), frequency=(1.5,))), orders=(2, 3, 1)))


@pytest.mark.parametrize("name", sorted(FAST))
@settings(max_examples=40, deadline=None)
@given(u=st.one_of(st.floats(-0.3, 1.3), st.sampled_from([0.0, 1.0, 0.5 / 1.5, 0.7 / 1.5])))
def test_scalar_fast_path_equals_the_vectorised_form(name, u):
    """The scalar path (a controller's call) against the vectorised formula at one time, ends and segment
    joints included; the same arithmetic in another order, so to a few ulps (rtol 1e-12)."""
    traj = FAST[name]
    t = u * traj.duration
    vec = traj._derivs(np.array([t]))
    for got, want in zip(traj.evaluate(t), vec[:3]):
        assert got.shape == (traj.n,)
        np.testing.assert_allclose(got, want[0], rtol=1e-12, atol=1e-12)
    if name != "state":
        np.testing.assert_allclose(traj.derivatives(t, 4), np.array([d[0] for d in vec]), rtol=1e-12, atol=1e-12)


def test_scalar_results_are_fresh_arrays():
    traj = TRAJS["quintic"]
    for t in (-1.0, 0.3, 5.0):  # at rest before, moving, at rest after
        q, qd, qdd = traj.evaluate(t)
        q += 1.0
        qd += 1.0
        qdd += 1.0
        np.testing.assert_array_equal(traj.evaluate(t)[1], traj._derivs(np.array([t]))[1][0])
        assert np.all(np.abs(traj.evaluate(t)[0] - q) >= 1.0 - 1e-12)


def test_lkc_trajectory_is_the_papers():
    traj = lkc_trajectory()
    qi, qf = np.array([0.4, -0.1, 0.2]), np.array([-0.1, 0.3, 0.65])
    t = np.array([0.0, 0.3, 1.0, 1.7, 2.0])
    q, qd, qdd = traj.evaluate(t)
    np.testing.assert_allclose(q, qi + np.outer(t / 2 - np.sin(np.pi * t) / (2 * np.pi), qf - qi), atol=1e-15)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-15)
    np.testing.assert_allclose(qdd[[0, -1]], 0.0, atol=1e-14)
    np.testing.assert_allclose(traj.position(5.0), qf)  # held after the end
    np.testing.assert_array_equal(traj.evaluate(5.0)[1], 0.0)


def test_stop_to_stop_ends_and_sequence_continuity():
    seq = TRAJS["sequence"]
    for t in (0.5, 0.7):  # segment joints: rest, continuous position
        a, b = seq.evaluate(t - 1e-12), seq.evaluate(t + 1e-12)
        np.testing.assert_allclose(a[0], b[0], atol=1e-9)
        np.testing.assert_allclose(a[1], 0.0, atol=1e-9)
        np.testing.assert_allclose(b[1], 0.0, atol=1e-9)
    assert seq.duration == pytest.approx(1.5)
    np.testing.assert_allclose(seq.position(1.5), [-1, 0])
    q = Quintic((0.0,), (2.0,), 1.0)
    np.testing.assert_allclose(q.evaluate(0.5)[0], [1.0])
    np.testing.assert_allclose(q.evaluate(0.5)[1], [2 * 30 / 16])  # σ'(½) = 30/16


def test_bad_trajectories():
    with pytest.raises(InvalidParameter, match="duration must be finite and > 0"):
        Cycloidal((0, 0), (1, 1), 0.0)
    with pytest.raises(InvalidParameter, match=r"q_end has shape \(3,\), expected \(2,\)"):
        Quintic((0, 0), (1, 1, 1), 1.0)
    with pytest.raises(InvalidParameter, match="frequency must be >= 0 Hz"):
        Sinusoid(offset=(0,), amplitude=(1,), frequency=(-1,))
    with pytest.raises(InvalidParameter, match="durations must all be > 0"):
        Sequence(waypoints=((0,), (1,)), durations=(-1,))
    with pytest.raises(InvalidParameter, match="profile must be one of"):
        Sequence(waypoints=((0,), (1,)), durations=(1,), profile="spline")
    with pytest.raises(InvalidParameter, match="waypoints has shape"):
        Sequence(waypoints=((0,),), durations=())


def test_state_trajectory_stacks_derivatives_by_channel():
    a, b = Quintic((0.0,), (1.0,), 2.0), Sinusoid(offset=(0.0,), amplitude=(1.0,), frequency=(0.5,))
    st_ = StateTrajectory((a, b), (2, 3))
    assert st_.n == 5
    t = 0.7
    X, Xd, Xdd = st_.evaluate(t)
    da, db = a.derivatives(t, 4)[:, 0], b.derivatives(t, 4)[:, 0]
    np.testing.assert_array_equal(X, [da[0], da[1], db[0], db[1], db[2]])
    np.testing.assert_array_equal(Xd, [da[1], da[2], db[1], db[2], db[3]])
    np.testing.assert_array_equal(Xdd, [da[2], da[3], db[2], db[3], db[4]])
    assert st_.evaluate(np.array([0.1, 0.2]))[0].shape == (2, 5)
    with pytest.raises(InvalidParameter, match=r"orders\[0\] must be in 1..3"):
        StateTrajectory((a,), (4,))
    with pytest.raises(InvalidParameter, match="one-joint Trajectory"):
        StateTrajectory((lkc_trajectory(),), (2,))
    with pytest.raises(InvalidParameter, match="order must be in 0..4"):
        a.derivatives(0.1, 5)
