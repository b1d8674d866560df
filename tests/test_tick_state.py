"""The compiled tick's bound state (robosmc.design.tick_state) and the local Jacobians it reads.

The tick reads the body Jacobians from Pinocchio's workspace and writes the
controller's state in place; these tests pin what that must preserve: the
Jacobians are Pinocchio's own, a version whose bindings copy gets the same
torques, the caller's arrays are never written, a take-over in mid-run is
the uninterrupted run, and the record keeps growing past its first buffer.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robosmc.controllers import SuctionController
from robosmc.design import suction_core as core
from robosmc.design.bounds import JacobianWorkspace
from robosmc.design.tick_state import TICK_STATE_FIELDS, no_rigorous, tick_state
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


def test_local_jacobians_are_pinocchios_get_joint_jacobian(tmp_path):
    """``J_l = Ad(ᵒM_l)⁻¹ J_w`` on the support, from the workspace views, against ``getJointJacobian(LOCAL)``
    (Pinocchio's own frame change) at random configurations of four arms."""
    rng = np.random.default_rng(3)
    for model in _arms(tmp_path):
        pm, data = model.pin_model, model.data
        joints = list(range(1, pm.njoints))
        ws = JacobianWorkspace(model, joints)
        assert ws.shared, f"{model.name}: these bindings hand out views of the workspace"
        J = np.zeros((pm.njoints, 6, pm.nv))
        for _ in range(5):
            q = rng.uniform(-2.5, 2.5, pm.nq)
            pin.computeJointJacobians(pm, data, q)
            core.local_jacobians(ws.world, ws.rotation_list, ws.translation_list,
                                 np.array(joints, dtype=np.int64), ws.support, J)
            for j in joints:
                # one frame change of unit-size columns: a few ulps
                np.testing.assert_allclose(J[j], pin.getJointJacobian(pm, data, j, pin.LOCAL), rtol=0, atol=1e-13,
                                           err_msg=f"{model.name} joint {j}")


def test_the_support_is_the_joints_from_the_base():
    """On a serial chain body ``l`` (joint ``l + 1``) moves with the first ``l + 1`` joints only."""
    model = load("puma560")
    ws = JacobianWorkspace(model, range(1, 7))
    np.testing.assert_array_equal(ws.support, np.tril(np.ones((6, 6), dtype=np.int64)))


def _states(n: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    for k in range(count):
        q_d, qd_d, _ = TRAJ.evaluate(k * 1e-3)
        yield k * 1e-3, q_d + rng.normal(0, 0.02, n), qd_d + rng.normal(0, 0.2, n)


def test_a_binding_that_copies_gets_the_same_torques(monkeypatch):
    """Where the placements are not views, the buffers are refreshed after each call: the same torques and
    records, bit for bit (break-check: without the refresh the buffers stay zero and the law differs)."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    shared = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3)
    monkeypatch.setattr(JacobianWorkspace, "_check", lambda self: False)
    copied = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3, design=shared.design)
    assert shared._gains._workspace.shared and not copied._gains._workspace.shared
    for t, q, qd in _states(6, 60, 1):
        np.testing.assert_array_equal(copied.step(t, q, qd), shared.step(t, q, qd))
    a, b = shared.signals(), copied.signals()
    for key in ("k", "Phi", "precision_bound", "velocity_bound"):
        np.testing.assert_array_equal(b[key], a[key], err_msg=key)
    assert float(np.abs(a["k"]).max()) > 0.0


def test_set_state_never_writes_into_the_callers_arrays():
    """The ticks write ∫e and Φ in place: into the controller's own copies, not into what ``set_state`` got."""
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
    the one that ran on (break-check: without handing back the filter's ring head, the precision bound differs)."""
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
    """Beyond the tabulated horizon the record grows (a new buffer the tick is rebound to): every row of a 0.4-s
    run is the surface of its own tick, ``s = ė + 2λe + λ²∫e`` (37) recomputed from the run."""
    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, horizon=0.05)
    assert ctrl._rows.buffer.shape[0] == 52
    res = simulate(Plant(unc.sample(np.random.default_rng(0))), ctrl, traj, duration=0.4)
    s = res.signals["s"]
    N = s.shape[0]
    assert N == 400 and ctrl._rows.buffer.shape[0] >= N
    e, ed = res.e[:N], res.ed[:N]
    int_e = np.vstack([np.zeros(3), np.cumsum(e * 1e-3, axis=0)[:-1]])
    lam = 20.0
    # the same few operations in another order: relative 1e-9 of the terms' size
    np.testing.assert_allclose(s, ed + 2 * lam * e + lam**2 * int_e, rtol=0,
                               atol=1e-9 * float(np.abs(ed).max() + 2 * lam * np.abs(e).max()))


def test_tick_state_names_what_is_missing_or_unknown():
    n = 3
    with pytest.raises(TypeError, match="missing fields .*int_e"):
        tick_state(**no_rigorous(n))
    fields = {name: 0 for name, _ in TICK_STATE_FIELDS}
    with pytest.raises(TypeError, match="unknown fields .*bogus"):
        tick_state(**fields, bogus=1)



def test_a_moving_bandwidth_retunes_the_state_as_a_full_rebind_would():
    """``time-varying-lambda`` binds the new λ and the layers' filter each tick without rebuilding the state:
    the same torques and certificate as rebuilding it every tick (break-check: a retune that keeps the old
    filter matrices gives another precision bound)."""
    unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.05)
    traj = lkc_trajectory()
    kw = dict(bandwidth=20.0, period=1e-3, balance="time-varying-lambda", lambda_desired=lambda t: 20.0 + 40.0 * t)
    fast = SuctionController(unc, traj, **kw)
    full = SuctionController(unc, traj, design=fast.design, **kw)
    full._retune = full._bind
    rng = np.random.default_rng(6)
    for k in range(120):
        q_d, qd_d, _ = traj.evaluate(k * 1e-3)
        q, qd = q_d + rng.normal(0, 0.01, 3), qd_d + rng.normal(0, 0.1, 3)
        np.testing.assert_array_equal(fast.step(k * 1e-3, q, qd), full.step(k * 1e-3, q, qd))
    a, b = fast.signals(), full.signals()
    assert float(a["lambda"][-1].min()) > 20.5  # λ did move
    for key in ("Phi", "lambda", "precision_bound", "velocity_bound"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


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
    ctrl.step(t, q, qd)
    q_grid, qd_grid, _ = TRAJ.evaluate(0.5)
    assert np.abs(q_grid - q_d).max() > 1e-4  # the two desired states differ far beyond the tolerance below
    np.testing.assert_allclose(ctrl.signals()["s"][0], (qd - qd_d) + 2 * 20.0 * (q - q_d), rtol=0, atol=1e-12)


def test_the_fallback_of_an_unboundable_state_finishes_the_tick_as_the_compiled_one(monkeypatch):
    """Where the measured state cannot be bounded, the tick is finished from the desired state's bounds, in Python
    (``closed_loop`` + ``exact_law`` + ``tick_finish`` on the bound state), and voided. At the desired state itself
    the two bounds are the same, so that path must give the compiled tick's torque, gains and Φ (another
    arithmetic: ``closed_loop``'s NumPy products against the compiled Jacobian sums), every tick void."""
    unc = ModelUncertainty.links(load("puma560"), 0.1, payload=0.1)
    compiled = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3)
    fallback = SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3, design=compiled.design)

    def unbounded(q, qd, M, Y, r, tick, count, st):  # the compiled tick's answer at an unboundable state
        fallback._status[0] = core.UNBOUNDED
        return np.zeros(6)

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
