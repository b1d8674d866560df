"""The compiled tick's running state (robosmc.design.tick_state, robosmc.design.structures) and what it reads.

The tick reads the body Jacobians from Pinocchio's workspace and writes the
controller's state in place; these tests pin what that must preserve: the
Jacobians are Pinocchio's own, the buffers of a binding that copies follow
the workspace, the caller's arrays are never written, a take-over in mid-run
is the uninterrupted run, the record keeps growing past its first buffer,
the certificate filter a moving λ re-discretises is the one the tick
advances, and a structure refuses missing or unknown fields.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from numba import types

from robosmc.controllers import SuctionController
from robosmc.design import BoundaryLayerBound
from robosmc.design import suction_core as core
from robosmc.design.bounds import JacobianWorkspace
from robosmc.design.structures import F1, Structure
from robosmc.design.tick_state import RUNNING
from robosmc.models import load
from robosmc.models.third_party import example_robot
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

TRAJ = Quintic((0.0, -0.5, 0.5, 0.0, 0.3, 0.0), (0.8, 0.2, -0.3, 1.5, -0.5, 2.0), 1.0)


def _arms(tmp_path):
    arms = [load("lkc3"), load("puma560")]
    for name in ("panda", "ur5"):
        arms.append(example_robot(name, tmp_path)[0])
    return arms


def _local_jacobians(ws, model):
    joints = np.array(ws.joints, dtype=np.int64)
    J = np.zeros((model.pin_model.njoints, 6, model.pin_model.nv))
    return core.local_jacobians(ws.world, ws.rotation_list, ws.translation_list, joints, ws.support, J)


def test_local_jacobians_are_pinocchios_get_joint_jacobian(tmp_path):
    """``J_l = Ad(ᵒM_l)⁻¹ J_w`` on the support, from the workspace views, against ``getJointJacobian(LOCAL)``
    (Pinocchio's own frame change) at random configurations of four arms."""
    rng = np.random.default_rng(3)
    for model in _arms(tmp_path):
        pm, data = model.pin_model, model.data
        joints = list(range(1, pm.njoints))
        ws = JacobianWorkspace(model, joints)
        assert ws.shared, f"{model.name}: these bindings hand out views of the workspace"
        for _ in range(5):
            q = rng.uniform(-2.5, 2.5, pm.nq)
            pin.computeJointJacobians(pm, data, q)
            J = _local_jacobians(ws, model)
            for j in joints:
                # one frame change of unit-size columns: a few ulps
                np.testing.assert_allclose(J[j], pin.getJointJacobian(pm, data, j, pin.LOCAL), rtol=0, atol=1e-13,
                                           err_msg=f"{model.name} joint {j}")


def test_the_support_is_the_joints_from_the_base():
    """On a serial chain body ``l`` (joint ``l + 1``) moves with the first ``l + 1`` joints only."""
    model = load("puma560")
    ws = JacobianWorkspace(model, range(1, 7))
    np.testing.assert_array_equal(ws.support, np.tril(np.ones((6, 6), dtype=np.int64)))


def test_the_buffers_of_a_binding_that_copies_follow_the_workspace():
    """Where the placements are not views (``copy=True``: what a binding that copies needs), ``update`` refreshes
    the buffers after each of Pinocchio's calls: the local Jacobians from them are ``getJointJacobian``'s at every
    new state (break-check: without the refresh the buffers keep the construction's last state)."""
    model = load("puma560")
    pm, data = model.pin_model, model.data
    joints = list(range(1, 7))
    ws = JacobianWorkspace(model, joints, copy=True)
    assert not ws.shared
    rng = np.random.default_rng(8)
    for _ in range(4):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
        h = ws.update(q, qd)
        fresh = pm.createData()
        np.testing.assert_allclose(h, pin.rnea(pm, fresh, q, qd, np.zeros(6)), rtol=1e-12, atol=1e-12)
        J = _local_jacobians(ws, model)
        for i, j in enumerate(joints):
            np.testing.assert_allclose(J[j], pin.getJointJacobian(pm, data, j, pin.LOCAL), rtol=0, atol=1e-13)
            np.testing.assert_array_equal(ws.velocities[i], fresh.v[j].vector)
            np.testing.assert_array_equal(ws.accelerations[i], fresh.a_gf[j].vector)


def _states(n: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    for k in range(count):
        q_d, qd_d, _ = TRAJ.evaluate(k * 1e-3)
        yield k * 1e-3, q_d + rng.normal(0, 0.02, n), qd_d + rng.normal(0, 0.2, n)


def test_set_state_never_writes_into_the_callers_arrays():
    """The ticks write ∫e and Φ in place: into the controller's own state, not into what ``set_state`` got."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    ctrl = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3)
    phi, int_e = ctrl.thickness * 1.5, np.full(6, 1e-3)
    phi0, int_e0 = phi.copy(), int_e.copy()
    ctrl.set_state(thickness=phi, integral_error=int_e)
    for t, q, qd in _states(6, 20, 2):
        ctrl.step(t, q, qd)
    np.testing.assert_array_equal(phi, phi0)
    np.testing.assert_array_equal(int_e, int_e0)
    assert not np.allclose(ctrl.thickness, phi0)  # the controller's own Φ moved (dynamic balance)


@pytest.mark.parametrize("gains", ["exact", "simplified"])
def test_continue_from_in_mid_run_is_the_uninterrupted_run(gains):
    """A controller that takes over another's state after 150 ticks gives the torques, layers and certificate of
    the one that ran on (break-check: without the filter's ring head carried over, the precision bound differs)."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    kw = dict(bandwidth=20.0, period=1e-3, gains=gains)
    straight = SuctionController(unc, TRAJ, **kw)
    first = SuctionController(unc, TRAJ, design=straight.design, **kw)
    second = SuctionController(unc, TRAJ, design=straight.design, **kw)
    taus = []
    for t, q, qd in _states(6, 300, 4):
        taus.append(straight.step(t, q, qd))
        if first.tick < 150:
            first.step(t, q, qd)
        else:
            if second.tick == 0:
                second.continue_from(first)
            np.testing.assert_array_equal(second.step(t, q, qd), taus[-1])
    a, b = straight.signals(), second.signals()
    for key in ("Phi", "precision_bound", "velocity_bound"):
        np.testing.assert_array_equal(b[key], a[key][150:], err_msg=key)


def test_the_record_keeps_growing_past_its_first_buffer():
    """Beyond the tabulated horizon the record grows (the tick doubles its rows): every row of a 0.4-s run is the
    surface of its own tick, ``s = ė + 2λe + λ²∫e`` (37) recomputed from the run."""
    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, horizon=0.05)
    assert ctrl.state.record.rows.shape[0] < 400  # the first buffer: the run below outgrows it
    res = simulate(Plant(unc.sample(np.random.default_rng(0))), ctrl, traj, duration=0.4)
    s = res.signals["s"]
    N = s.shape[0]
    assert N == 400
    e, ed = res.e[:N], res.ed[:N]
    int_e = np.vstack([np.zeros(3), np.cumsum(e * 1e-3, axis=0)[:-1]])
    lam = 20.0
    # the same few operations in another order: relative 1e-9 of the terms' size
    np.testing.assert_allclose(s, ed + 2 * lam * e + lam**2 * int_e, rtol=0,
                               atol=1e-9 * float(np.abs(ed).max() + 2 * lam * np.abs(e).max()))


def test_a_structure_names_what_is_missing_or_unknown():
    with pytest.raises(TypeError, match=r"SuctionRunning: missing fields \['lam'.*unknown fields \[\]"):
        RUNNING.new(int_e=np.zeros(3))
    with pytest.raises(TypeError, match=r"unknown fields \['bogus'\]"):
        RUNNING.new(**{name: np.zeros(3) for name in RUNNING.names}, bogus=1)
    with pytest.raises(ValueError, match="named twice"):
        Structure("Twice", (("a", F1), ("a", types.int64)))


def test_a_structure_is_shared_not_copied():
    """A structure holds the caller's contiguous arrays themselves (the compiled tick writes into them), and its
    fields are read and written by name from Python."""
    c = Structure("Counter", (("count", types.int64), ("values", F1)))
    values = np.zeros(3)
    st = c.new(count=1, values=values)
    st.values[1] = 5.0
    st.count = st.count + 1
    assert values[1] == 5.0 and st.count == 2
    with pytest.raises(AttributeError, match="no field 'other'"):
        st.other = 1


def test_a_moving_bandwidth_advances_the_certificate_filter_of_its_own_lambda():
    """``time-varying-lambda`` re-discretises the layers' filter every tick into the structure the compiled tick
    advances: the recorded certificate is that of an independent
    :class:`~robosmc.design.BoundaryLayerBound` fed the recorded Φ and λ (break-check: a tick that keeps the
    filter of the first λ, or of the previous one, gives another bound)."""
    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, balance="time-varying-lambda",
                             lambda_desired=lambda t: 20.0 + 40.0 * t)
    rng = np.random.default_rng(6)
    for k in range(120):
        q_d, qd_d, _ = traj.evaluate(k * 1e-3)
        ctrl.step(k * 1e-3, q_d + rng.normal(0, 0.01, 3), qd_d + rng.normal(0, 0.1, 3))
    sig = ctrl.signals()
    lam, phi = sig["lambda"], sig["Phi"]
    assert float(lam[-1].min()) > 20.5  # λ did move
    ref = BoundaryLayerBound(3, 1e-3, channels=3)
    ref.reset(phi[0], lam[0])
    for k in range(lam.shape[0]):
        b = ref.bound(phi[k], lam[k])
        np.testing.assert_array_equal(sig["precision_bound"][k], b[:, 1], err_msg=f"tick {k}")
        np.testing.assert_array_equal(sig["velocity_bound"][k], b[:, 2], err_msg=f"tick {k}")
        ref.step(phi[k], lam[k])


@pytest.mark.parametrize("gains", ["exact", "simplified"])
def test_a_time_off_the_tick_grid_tracks_the_trajectory_at_that_time(gains):
    """A step at t = 500.4 ms (between ticks 500 and 501) takes the desired state of that very time (the off-grid
    rows), not of the tabulated tick: the recorded surface is ``ė + 2λe`` with ``e = q - q_d(500.4 ms)``,
    ``∫e = 0``."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    ctrl = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3, gains=gains)
    ctrl.set_state(tick=500)
    t = 0.5004
    q_d, qd_d, _ = TRAJ.evaluate(t)
    q, qd = q_d + 0.01, qd_d - 0.05
    with pytest.warns(UserWarning, match=r"t = 0.5004 s, not tick 500's time .* Give each step its tick's time"):
        ctrl.step(t, q, qd)
    q_grid, qd_grid, _ = TRAJ.evaluate(0.5)
    assert np.abs(q_grid - q_d).max() > 1e-4  # the two desired states differ far beyond the tolerance below
    np.testing.assert_allclose(ctrl.signals()["s"][0], (qd - qd_d) + 2 * 20.0 * (q - q_d), rtol=0, atol=1e-12)
    assert ctrl.off_grid_ticks == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once: the next off-grid step is counted, not warned of again
        ctrl.step(0.5014, q, qd)
    assert ctrl.off_grid_ticks == 2


def test_the_count_of_steps_off_the_grid_carries_over_a_take_over():
    """A redesign in mid-run (``continue_from``) keeps the run's count of off-grid steps, and its warning is not
    said again."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    first = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3)
    q, qd, _ = TRAJ.evaluate(0.0)
    with pytest.warns(UserWarning, match="not tick 0's time"):
        first.step(0.0004, q, qd)
    second = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3, design=first.design)
    second.continue_from(first)
    assert second.off_grid_ticks == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        second.step(0.0014, q, qd)
    assert second.off_grid_ticks == 2


@pytest.mark.parametrize("kind", ["suction", "estimating"])
def test_a_step_given_a_clock_that_adds_the_period_is_the_grid_step_bit_for_bit(kind):
    """A user's loop that sums its clock (``t += T``) drifts off ``k T`` within a few ticks; each step still reads
    its tick's row of the design's table (not the off-grid rows): the torques and every signal are those of the
    same controller given ``k T``, bit for bit, nothing counted off the grid, no warning."""
    from robosmc.controllers import EstimatingSuction

    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj, T = lkc_trajectory(), 1e-3

    def make():
        if kind == "estimating":
            return EstimatingSuction(unc, traj, bandwidth=20.0, period=T, acceleration_max=200.0)
        return SuctionController(unc, traj, bandwidth=20.0, period=T)

    plant = Plant(unc.sample(np.random.default_rng(2)))
    run = simulate(plant, make(), traj, duration=0.4)
    grid, summed = make(), make()
    t, drifted = 0.0, 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(run.t.shape[0]):
            q, qd = run.q[k], run.qd[k]
            np.testing.assert_array_equal(summed.step(t, q, qd), grid.step(k * T, q, qd), err_msg=f"tick {k}")
            drifted += t != k * T
            t += T
    assert drifted > 0.9 * run.t.shape[0]  # the summed clock was off the grid at most ticks
    assert summed.off_grid_ticks == 0
    if kind == "estimating":  # its redesigns' times are the ticks' own
        assert len(grid.designs) > 1 and [d[0] for d in summed.designs] == [d[0] for d in grid.designs]
    a, b = grid.signals(), summed.signals()
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_the_fallback_of_an_unboundable_state_finishes_the_tick_as_the_compiled_one(monkeypatch):
    """Where the measured state cannot be bounded, the tick is finished from the desired state's bounds
    (``closed_loop`` at ``q_d``, then the one compiled ``bounded_tick``), and voided. At the desired state itself
    the two bounds are the same, so that path must give the compiled tick's torque, gains and Φ (another
    arithmetic: ``closed_loop``'s NumPy products against the compiled Jacobian sums), every tick void."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    compiled = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3)
    fallback = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3, design=compiled.design)

    def unbounded(q, qd, M, Y, extra, r, tick, st):  # the compiled tick's answer at an unboundable state
        return np.zeros(6), core.UNBOUNDED, np.nan

    taus = []
    for k in range(30):
        q_d, qd_d, _ = TRAJ.evaluate(k * 1e-3)
        taus.append(compiled.step(k * 1e-3, q_d, qd_d))
    monkeypatch.setattr(core, "rigorous_tick", unbounded)
    for k in range(30):
        q_d, qd_d, _ = TRAJ.evaluate(k * 1e-3)
        # two arithmetics of the same bounds: 1e-9 relative of the torque's size
        np.testing.assert_allclose(fallback.step(k * 1e-3, q_d, qd_d), taus[k], rtol=0,
                                   atol=1e-9 * float(np.abs(taus[k]).max()))
    a, b = compiled.signals(), fallback.signals()
    assert a["certificate_void"].max() == 0.0 and b["certificate_void"].min() == 1.0
    for key in ("k", "Phi", "precision_bound"):
        np.testing.assert_allclose(b[key], a[key], rtol=1e-9, err_msg=key)


def test_set_state_puts_the_bandwidth_filter_in_that_state_too():
    """``time-varying-lambda``: λ and λ̇ have one owner, the running state, so ``set_state(bandwidth=...,
    bandwidth_rate=...)`` moves the λ filter too: the next tick's λ is the critically damped filter's step from
    the state set (an independent ``BandwidthFilter`` put there), not from a copy the filter kept (break-check: a
    filter with its own state ignores the set λ and λ̇)."""
    from robosmc.design import BandwidthFilter

    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, balance="time-varying-lambda",
                             lambda_desired=lambda t: 30.0, lambda_break=15.0)
    for k in range(50):
        q_d, qd_d, _ = traj.evaluate(k * 1e-3)
        ctrl.step(k * 1e-3, q_d, qd_d)
    ctrl.set_state(bandwidth=[24.0, 25.0, 26.0], bandwidth_rate=[1.0, -2.0, 0.5])
    for k in range(50, 52):
        q_d, qd_d, _ = traj.evaluate(k * 1e-3)
        ctrl.step(k * 1e-3, q_d, qd_d)
    lam = ctrl.signals()["lambda"]
    np.testing.assert_array_equal(lam[50], [24.0, 25.0, 26.0])  # the tick after set_state runs at the λ set
    for j, (l0, r0) in enumerate(((24.0, 1.0), (25.0, -2.0), (26.0, 0.5))):
        ref = BandwidthFilter(15.0, initial=l0, dt=1e-3)
        ref.state = np.array([l0, r0])
        assert lam[51, j] == pytest.approx(ref.step(30.0)[0], rel=1e-14), j


def _still_allocated(make, times: int = 5) -> int:
    """Bytes still allocated (tracemalloc: NumPy's buffers included) after ``make()`` ran ``times`` times, each
    result dropped; one run before, so compiling and first-use caches are not counted."""
    import gc
    import tracemalloc

    make()
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for _ in range(times):
            make()
            gc.collect()
        return tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()


def test_an_array_field_read_from_python_is_freed_with_its_structure():
    """Reading a record's rows from Python once kept them for ever (Numba's ``getattr(st, name)`` took two
    references where one is returned): 5 dropped records of 3 MB each stayed allocated, 15 MB."""
    from robosmc.design.tick_state import new_record

    rows = new_record(3, 10_000).rows.nbytes
    assert _still_allocated(lambda: new_record(3, 10_000).rows.sum()) < rows  # not one record's worth left


def test_a_controller_run_again_and_again_frees_each_runs_record():
    """Each run resets the controller (a new record) and reads its signals: 30 runs of lkc3 grew the process by
    18 MB, one record (0.6 MB) a run, and a 10^4-run sweep on a 7-DOF arm by gigabytes. Now 5 runs leave the
    controller's own record, made by the last one's reset, and less than one more (a leak: 5 more)."""
    arm, motion = load("lkc3"), lkc_trajectory()
    from robosmc.uncertainty import ModelUncertainty

    c = SuctionController(ModelUncertainty.links(arm, 0.05, payload=0.05), motion, bandwidth=20.0, period=1e-3)
    plant = Plant(arm)
    record = c.state.record.rows.nbytes
    assert _still_allocated(lambda: simulate(plant, c, motion, duration=0.5)) < 2 * record
