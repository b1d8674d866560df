"""The runtime loop on a user's own MuJoCo model and data (issue 27, item 3): driven from the stepping loop or from
MuJoCo's control callback, it writes what robosmc's own MuJoCo plant run gives, bit for bit; RK4's staged callback
is refused with what works instead, and following that advice works."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.errors import InvalidParameter
from robosmc.models import bundled_path, from_mjcf
from robosmc.runtime import ControlLoop
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

mujoco = pytest.importorskip("mujoco")
from robosmc.simulation import ControlCallback, MujocoIO, MujocoPlant, SimulatedIO, run_mujoco  # noqa: E402

FILE = bundled_path("lkc3").with_name("mujoco_lkc3.xml")
ARM, MOTION = from_mjcf(FILE), lkc_trajectory()
TICKS = 200


def users_model(integrator: str):
    """What a user has: their own model and data, stepped by them, the arm starting on the motion."""
    m = mujoco.MjModel.from_xml_path(str(FILE))
    m.opt.integrator = int(getattr(mujoco.mjtIntegrator, integrator))
    m.opt.timestep = 5e-4
    d = mujoco.MjData(m)
    q0, qd0, _ = MOTION.evaluate(0.0)
    d.qpos[:], d.qvel[:] = q0, qd0
    return m, d


def suction():
    return SuctionController(ModelUncertainty.links(ARM, 0.05, payload=0.05), MOTION, bandwidth=20.0, period=1e-3)


def robosmcs_own(make, integrator: str) -> np.ndarray:
    """The same file run by robosmc (MujocoPlant behind SimulatedIO): the torques of TICKS ticks."""
    plant = MujocoPlant(FILE, integrator=integrator, timestep=5e-4)
    q0, qd0, _ = MOTION.evaluate(0.0)
    loop = ControlLoop(make(), SimulatedIO(plant, 1e-3, q0, qd0))
    loop.run(TICKS)
    return loop.recorder.arrays()["tau"]


@pytest.mark.parametrize("make", [suction, lambda: ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3)])
def test_the_stepping_loop_on_a_users_model_is_robosmcs_own_mujoco_run(make):
    m, d = users_model("mjINT_RK4")
    loop = ControlLoop(make(), MujocoIO(m, d))
    out = run_mujoco(loop, TICKS * 1e-3)
    assert out["ticks"] == TICKS and d.time == pytest.approx(TICKS * 1e-3)
    np.testing.assert_array_equal(loop.recorder.arrays()["tau"], robosmcs_own(make, "RK4"))
    assert sum(loop.counts.values()) == 0


def test_muJoCos_control_callback_runs_one_tick_per_period_at_the_steps_start_state():
    m, d = users_model("mjINT_IMPLICITFAST")
    loop = ControlLoop(suction(), MujocoIO(m, d))
    with ControlCallback(loop):
        for _ in range(2 * TICKS):  # someone else's stepping: two MuJoCo steps per tick
            mujoco.mj_step(m, d)
    assert mujoco.get_mjcb_control() is None  # the previous callback (none) is back
    assert loop.k == TICKS
    np.testing.assert_array_equal(loop.recorder.arrays()["tau"], robosmcs_own(suction, "implicitfast"))
    np.testing.assert_array_equal(loop.recorder.arrays()["t"], np.arange(TICKS) * 1e-3)


def test_rk4s_staged_callback_is_refused_and_its_advice_works():
    m, d = users_model("mjINT_RK4")
    loop = ControlLoop(suction(), MujocoIO(m, d))
    with pytest.raises(InvalidParameter, match="mjINT_IMPLICITFAST") as refused:
        ControlCallback(loop)
    assert "run_mujoco" in str(refused.value)
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)  # the advice
    with ControlCallback(loop):
        for _ in range(20):
            mujoco.mj_step(m, d)
    assert loop.k == 10


def test_joints_are_named_or_refused_and_the_period_must_be_whole_timesteps():
    m, d = users_model("mjINT_RK4")
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert MujocoIO(m, d, joints=names[::-1]).joints == tuple(names[::-1])
    with pytest.raises(InvalidParameter, match="no joint named 'elbow_x'"):
        MujocoIO(m, d, joints=["elbow_x"])
    m.opt.timestep = 3e-4
    with pytest.raises(InvalidParameter, match="whole number of MuJoCo timesteps"):
        run_mujoco(ControlLoop(suction(), MujocoIO(m, d)), 0.01)


def test_the_viewer_is_synced_once_per_tick_after_the_steps_and_closing_it_stops_the_run(monkeypatch):
    """The passive viewer's handle (MuJoCo's, replaced here by a recording one: this machine has no display):
    launched on the user's model and data, synced after each tick's physics steps (it sees the state at the
    tick's end), the run paced at wall clock by default with it, and the run ends when the user closes the
    window (``is_running`` false), the handle closed either way."""
    import time

    import mujoco.viewer

    m, d = users_model("mjINT_RK4")
    seen = []

    class Handle:
        closed = False

        def __init__(self, model, data):
            assert model is m and data is d
            self.synced = 0

        def is_running(self):
            return self.synced < 30  # the user closes the window after 30 frames

        def sync(self):
            self.synced += 1
            seen.append(d.time)

        def close(self):
            Handle.closed = True

    monkeypatch.setattr(mujoco.viewer, "launch_passive", Handle)
    slept = []
    monkeypatch.setattr(time, "sleep", lambda s: slept.append(s))  # paced: it waits; not here
    loop = ControlLoop(ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3), MujocoIO(m, d))
    out = run_mujoco(loop, 1.0, viewer=True)
    assert out["ticks"] == 30 and Handle.closed
    np.testing.assert_allclose(seen, np.arange(1, 31) * 1e-3, rtol=0, atol=1e-12)  # each tick's end state
    assert slept  # paced at wall clock by default with the viewer


def test_learning_after_the_write_on_a_users_mujoco_model_learns_and_holds_its_certificate():
    """An estimating controller with ``learn="after_write"`` in the stepping loop of a user's MuJoCo model (a
    truth robosmc did not integrate; the file's arm is inside the declared set): the loop's ``after_write()``
    does every update (none inside a step), the data never contradict the declaration, the box shrinks and
    redesigns, and no tick the live monitor holds certified exceeds its bound."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.runtime import FLAGS

    ctrl = EstimatingSuction(ModelUncertainty.links(ARM, 0.3, payload=0.3), MOTION, bandwidth=20.0, period=1e-3,
                             acceleration_max=200.0, redesign_period=0.05, learn="after_write")
    inside, stepping = [], [False]  # per update: whether it ran inside a step
    update, advance = ctrl.estimator.update, ctrl.advance
    ctrl.estimator.update = lambda *a: inside.append(stepping[0]) or update(*a)

    def marked_advance(*a):
        stepping[0] = True
        try:
            return advance(*a)
        finally:
            stepping[0] = False

    ctrl.advance = marked_advance
    m, d = users_model("mjINT_RK4")
    loop = ControlLoop(ctrl, MujocoIO(m, d))
    run_mujoco(loop, 0.6)
    assert len(inside) > 500 and not any(inside)
    assert ctrl.contradicted_at is None and len(ctrl.designs) > 1
    flags = loop.recorder.arrays()["flags"]
    assert not np.any(flags & FLAGS["violation"]) and np.mean(flags & FLAGS["uncertified"] == 0) > 0.5


def test_a_users_loop_giving_step_mujocos_own_clock_steps_on_the_tick_grid():
    """A user who steps the controller from their MuJoCo loop with ``data.time`` (summed by MuJoCo, two steps of
    0.5 ms a tick): its clock drifts off ``k T``, yet every step reads its tick's row of the design's table (the
    same torques, bit for bit, as given ``k T``), nothing off the grid."""
    runs = {}
    for clock in ("data.time", "k T"):
        m, d = users_model("mjINT_RK4")
        ctrl, taus, drifted = suction(), [], 0
        for k in range(TICKS):
            t = float(d.time) if clock == "data.time" else k * 1e-3
            drifted += float(d.time) != k * 1e-3
            taus.append(ctrl.step(t, d.qpos.copy(), d.qvel.copy()))
            d.qfrc_applied[:] = taus[-1]
            for _ in range(2):
                mujoco.mj_step(m, d)
        runs[clock] = (np.array(taus), ctrl.off_grid_ticks, drifted)
    assert runs["data.time"][2] > TICKS // 2  # MuJoCo's clock was off k T at most ticks
    np.testing.assert_array_equal(runs["data.time"][0], runs["k T"][0])
    assert runs["data.time"][1] == 0
