"""The plant and the closed loop: unmodeled dynamics, divergence, results, metrics."""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque
from robosmc.errors import InvalidParameter, SimulationDiverged
from robosmc.models import from_mjcf, load
from robosmc.simulation import Plant, SimulationResult, StructuralMode, metrics, rk4, simulate
from robosmc.trajectories import lkc_trajectory

from .helpers import OpenLoop
from .test_timing import rest, zero_gravity


def test_computed_torque_error_shrinks_with_the_control_period():
    arm, traj = load("lkc3"), lkc_trajectory()
    errors = []
    for T in (4e-3, 2e-3, 1e-3, 5e-4):
        res = simulate(Plant(arm), ComputedTorque(arm, traj, bandwidth=20.0, period=T), traj, duration=2.0)
        errors.append(np.abs(res.e).max())
    # exact model: the only error is the zero-order hold's, O(T), so each halving about halves it
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 1.6), (errors, ratios)
    assert errors[-1] < 1e-4


def one_joint(tmp_path, link_inertia):
    path = tmp_path / "one.xml"
    path.write_text(
        '<mujoco><compiler angle="radian"/><worldbody><body name="b"><joint name="j" axis="0 0 1" range="-9 9"/>'
        f'<inertial pos="0 0 0" mass="1" diaginertia="{link_inertia} {link_inertia} {link_inertia}"/></body>'
        "</worldbody></mujoco>"
    )
    return from_mjcf(path)


def test_structural_mode_frequency_and_damping(tmp_path):
    J_l, mode = 0.2, StructuralMode(frequency=5.0, damping_ratio=0.1, motor_inertia=0.05)
    plant = Plant(one_joint(tmp_path, J_l), modes=(mode,))
    x0 = plant.initial_state([0.0])
    # linearise ẋ = A x numerically (the model is linear: vertical axis, no gravity)
    A = np.column_stack([
        (plant.rhs(0.0, x0 + 1e-6 * e, np.zeros(1), np.zeros(1)) - plant.rhs(0.0, x0, np.zeros(1), np.zeros(1)))
        / 1e-6 for e in np.eye(4)
    ])
    lam = np.linalg.eigvals(A)
    osc = lam[np.abs(lam.imag) > 1e-6]
    wn = np.abs(osc[0])
    # two-mass system: ω² = k (1/J_m + 1/J_l), ζ_free = c ω / (2 k) ... here c = 2 ζ sqrt(k J_m)
    k, c = mode.stiffness, mode.damping
    assert k == pytest.approx(0.05 * (2 * np.pi * 5.0) ** 2)
    assert wn == pytest.approx(np.sqrt(k * (1 / 0.05 + 1 / J_l)), rel=1e-6)
    assert -osc[0].real == pytest.approx(0.5 * c * (1 / 0.05 + 1 / J_l), rel=1e-6)


def test_structural_mode_starts_in_static_equilibrium():
    arm = load("lkc3")
    modes = (None, StructuralMode(8.0, 0.05, 0.01), StructuralMode(8.0, 0.05, 0.01))
    plant = Plant(arm, modes=modes)
    x0 = plant.initial_state([0.0, 0.3, -0.2])
    assert plant.state_size == 6 + 4
    g = arm.gravity([0.0, 0.3, -0.2])
    # with the gravity torque applied at the rotors, nothing accelerates
    dx = plant.rhs(0.0, x0, g, np.zeros(3))
    np.testing.assert_allclose(dx, 0.0, atol=1e-12)


def test_actuator_lag_is_first_order():
    arm = zero_gravity("planar2")
    plant = Plant(arm, actuator_lag=0.02)
    x = plant.initial_state([0.0, 0.0])
    cmd = np.array([1.0, -2.0])
    for _ in range(20):  # 20 ms = one time constant
        x = rk4(lambda t, y: plant.rhs(t, y, cmd, np.zeros(2)), 0.0, x, 1e-3)
    # RK4 with h / T_a = 0.05: error ~ (h / T_a)⁵ / 120 per step, measured 3e-8 after 20 steps
    np.testing.assert_allclose(x[4:], (1 - np.exp(-1)) * cmd, rtol=1e-6)


def test_friction_opposes_motion_and_is_smoothed():
    plant = Plant(load("planar2"), viscous_friction=[0.5, 0.1], coulomb_friction=[2.0, 1.0],
                  coulomb_velocity_scale=0.01)
    np.testing.assert_allclose(plant.friction(np.array([1.0, -1.0])), [0.5 + 2.0 * np.tanh(100), -0.1 - np.tanh(100)])
    np.testing.assert_allclose(plant.friction(np.array([0.005, 0.0])), [0.0025 + 2 * np.tanh(0.5), 0.0])
    geared = Plant.from_file(load("puma560"))
    np.testing.assert_array_equal(geared.coulomb_friction, load("puma560").coulomb_friction)


def test_disturbance_equals_an_added_torque_and_saturation_clips():
    arm = load("planar2")
    c = np.array([3.0, -1.0])
    a = simulate(Plant(arm, disturbance=lambda t, q, qd, rng: c), OpenLoop(2, 1e-3), rest(2), duration=0.2)
    b = simulate(Plant(arm), OpenLoop(2, 1e-3, lambda t: c), rest(2), duration=0.2)
    np.testing.assert_allclose(a.q, b.q, atol=1e-15)
    s = simulate(Plant(arm, torque_limits=[1.0, 0.5]), OpenLoop(2, 1e-3, lambda t: [5.0, -5.0]), rest(2), duration=0.01)
    np.testing.assert_array_equal(s.tau[0], [5.0, -5.0])
    np.testing.assert_array_equal(s.tau_applied[0], [1.0, -0.5])


def test_noise_is_reproducible_from_the_seed_and_quantisation_applies():
    arm, traj = load("lkc3"), lkc_trajectory()
    def run(seed, **kw):
        ctrl = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3)
        return simulate(Plant(arm, position_noise=1e-4, velocity_noise=1e-3, **kw), ctrl, traj, duration=0.3,
                        seed=seed)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, c.q)
    res = 2 * np.pi / 4096
    plant = Plant(arm, position_quantization=res)
    qm, _ = plant.measure(plant.initial_state([0.1, 0.2, 0.3]), np.random.default_rng(0))
    np.testing.assert_allclose(qm / res, np.round(qm / res), atol=1e-9)
    assert np.abs(qm - [0.1, 0.2, 0.3]).max() <= res / 2


def test_divergence_stops_with_time_and_state():
    arm = load("planar2")
    big = OpenLoop(2, 1e-3, lambda t: [1e5, 0.0])
    with pytest.raises(SimulationDiverged) as info:
        simulate(Plant(arm), big, rest(2), duration=1.0)
    assert 0 < info.value.t < 1.0
    assert np.abs(info.value.state[2:4]).max() > 1e3
    assert f"t = {info.value.t:.6g} s" in str(info.value)
    res = simulate(Plant(arm), big, rest(2), duration=1.0, on_divergence="return")
    assert not res.success and res.diverged_at == pytest.approx(info.value.t)
    assert res.t.size == round(res.diverged_at / 1e-3)
    m = metrics(res)
    assert m.diverged and m.diverged_at == res.diverged_at
    nan = OpenLoop(2, 1e-3, lambda t: [np.nan, 0.0] if t > 0.005 else [0.0, 0.0])
    bad = simulate(Plant(arm), nan, rest(2), duration=1.0, on_divergence="return")
    assert "non-finite or out-of-range torque" in bad.message and bad.t.size == 7


def test_bad_simulation_input():
    arm = load("planar2")
    with pytest.raises(InvalidParameter, match="q0 must be finite"):
        simulate(Plant(arm), OpenLoop(2, 1e-3), rest(2), duration=0.1, q0=[np.nan, 0.0])
    with pytest.raises(InvalidParameter, match=r"q0 has shape \(3,\), expected \(2,\)"):
        simulate(Plant(arm), OpenLoop(2, 1e-3), rest(2), duration=0.1, q0=[0.0, 0.0, 0.0])
    with pytest.raises(InvalidParameter, match="controller commands 3 joints, plant has 2"):
        simulate(Plant(arm), OpenLoop(3, 1e-3), rest(2), duration=0.1)
    with pytest.raises(InvalidParameter, match="trajectory has 3 joints"):
        simulate(Plant(arm), OpenLoop(2, 1e-3), rest(3), duration=0.1)
    with pytest.raises(InvalidParameter, match="substeps must be a whole number >= 1"):
        simulate(Plant(arm), OpenLoop(2, 1e-3), rest(2), duration=0.1, substeps=0)
    with pytest.raises(InvalidParameter, match="duration must be finite and > 0"):
        simulate(Plant(arm), OpenLoop(2, 1e-3), rest(2), duration=-1.0)
    with pytest.raises(InvalidParameter, match=r"modes has 1 entries, expected 2"):
        Plant(arm, modes=(None,))
    with pytest.raises(InvalidParameter, match="frequency must be finite and > 0"):
        StructuralMode(frequency=0.0)
    with pytest.raises(InvalidParameter, match="torque_limits must be > 0"):
        Plant(arm, torque_limits=[1.0, 0.0])
    with pytest.raises(InvalidParameter, match="viscous_friction must be >= 0"):
        Plant(arm, viscous_friction=[-1.0, 0.0])
    with pytest.raises(InvalidParameter, match=r"q has shape \(1,\), expected \(2,\)"):
        OpenLoop(2, 1e-3).step(0.0, [0.0], [0.0, 0.0])


def hand_result():
    t = np.arange(5) * 0.1
    q_d = np.zeros((5, 2))
    q = np.array([[0, 0], [0.1, -0.2], [0.0, 0.3], [-0.1, 0.0], [0.05, 0.0]])
    tau = np.array([[0, 0], [1, 0], [-1, 0], [1, 2], [1, 2]], dtype=float)
    bound = np.full((5, 2), 0.25)
    return SimulationResult(t=t, q=q, qd=q * 0, q_d=q_d, qd_d=q_d, tau=tau, tau_applied=tau,
                            signals={"precision_bound": bound}, meta={"period": 0.1})


def test_metrics_by_hand():
    m = metrics(hand_result(), settle_time=0.15)
    assert m.max_error == pytest.approx([0.1, 0.3])
    assert m.rms_error == pytest.approx([np.sqrt((0.01 + 0.01 + 0.0025) / 5), np.sqrt((0.04 + 0.09) / 5)])
    assert m.max_error_after_settle == pytest.approx([0.1, 0.3])
    assert m.max_torque == [1.0, 2.0]
    # total variation: joint 1 |1|+|-2|+|2|+0 = 5, joint 2: 2; over 5 samples x 0.1 s
    assert m.chattering_per_joint == pytest.approx([10.0, 4.0])
    assert m.chattering == pytest.approx(14.0)
    assert m.predicted_bound == [0.25, 0.25]
    assert m.bound_violations == 1  # only t = 0.2 (|e2| = 0.3); t = 0.1 is before settling
    assert m.effort == pytest.approx(0.1 * (1 + 1 + 5 + 5))


def test_save_and_load_round_trip(tmp_path):
    arm, traj = load("lkc3"), lkc_trajectory()
    res = simulate(Plant(arm), ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3), traj, duration=0.1)
    res.save(tmp_path / "run")
    back = SimulationResult.load(tmp_path / "run")
    for k in ("t", "q", "qd", "q_d", "qd_d", "tau", "tau_applied"):
        np.testing.assert_array_equal(getattr(back, k), getattr(res, k))
    assert back.meta == res.meta and back.success
    h = hand_result()
    h.save(tmp_path / "h")
    np.testing.assert_array_equal(SimulationResult.load(tmp_path / "h").signals["precision_bound"], 0.25)
    with pytest.raises(InvalidParameter, match="does not exist"):
        SimulationResult.load(tmp_path / "nothing")
    with pytest.raises(ValueError):
        res.q[0, 0] = 1.0  # results are frozen


def test_layer_violations_are_counted_after_settling():
    h = hand_result()
    ratio = np.array([[0.5, 2.0], [1.5, 0.0], [0.2, 0.1], [0.0, -1.2], [0.9, 0.9]])
    r = SimulationResult(t=h.t, q=h.q, qd=h.qd, q_d=h.q_d, qd_d=h.qd_d, tau=h.tau, tau_applied=h.tau,
                         signals={"s_over_Phi": ratio}, meta=h.meta)
    assert metrics(r, settle_time=0.15).layer_violations == 1  # t = 0.3 only (t = 0.0, 0.1 before settling)
    assert metrics(h).layer_violations is None


def test_every_plant_follows_the_one_plant_protocol():
    """Plant, NthOrderPlant and MujocoPlant: the same method set (runtime-checked), time first where time enters."""
    import inspect

    from robosmc.models import bundled_path
    from robosmc.simulation import MujocoPlant, NthOrderPlant, SimulatedPlant

    plants = [Plant(load("planar2")), NthOrderPlant(orders=(2,), f=lambda X, t: [0.0], b=1.0),
              MujocoPlant(bundled_path("planar2").with_name("mujoco_planar2.xml"))]
    for p in plants:
        assert isinstance(p, SimulatedPlant), type(p).__name__
        for name in ("record", "sample_disturbance"):
            assert list(inspect.signature(getattr(p, name)).parameters)[0] == "t", (type(p).__name__, name)
        assert not hasattr(p, "derivative") and not hasattr(p, "advance")  # one method set, no second spelling


def test_an_nth_order_plant_with_a_delay_holds_its_initial_input():
    """The scheduler's delay line starts from the protocol's ``initial_torque`` (here the plant's initial input)."""
    from robosmc.simulation import NthOrderPlant
    from robosmc.trajectories import Sinusoid, StateTrajectory

    from robosmc.controllers import Controller

    class Constant(Controller):
        def _step(self, t, X):
            return np.array([-1.0])

    plant = NthOrderPlant(orders=(1,), f=lambda X, t: [0.0], b=1.0, delay_samples=2, initial_input=[0.5])
    traj = StateTrajectory((Sinusoid((0.0,), (0.0,), (0.0,), duration=0.01),), (1,))
    res = simulate(plant, Constant(1, (1e-3,)), traj, duration=0.004)
    np.testing.assert_allclose(res.tau_applied[:, 0], [0.5, 0.5, -1.0, -1.0])


def test_saturation_voids_the_certificate_from_that_tick_on():
    from dataclasses import replace

    h = hand_result()
    assert metrics(h, settle_time=0.15).certificate_void_from is None
    m = metrics(replace(h, saturated=np.array([0, 0, 1, 0, 0.0])), settle_time=0.15)
    # the violation at t = 0.2 is at the saturated tick itself: no longer a violation of a valid certificate
    assert m.saturated_ticks == 1 and m.certificate_void_from == pytest.approx(0.2)
    assert m.bound_violations == 1 and m.violations_while_valid == 0
    voided = replace(h, signals={**h.signals, "certificate_void": np.array([[0], [0], [0], [1], [0.0]])})
    assert metrics(voided, settle_time=0.15).certificate_void_from == pytest.approx(0.3)
    assert metrics(voided, settle_time=0.15).violations_while_valid == 1


def test_the_simulator_records_which_ticks_saturated():
    arm, traj = load("lkc3"), lkc_trajectory()
    ct = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3)
    free = simulate(Plant(arm), ct, traj, duration=0.2)
    assert free.saturated.sum() == 0
    peak = np.abs(free.tau).max(axis=0)
    limited = simulate(Plant(arm, torque_limits=0.8 * peak + 1e-9), ct, traj, duration=0.2)
    clipped = np.any(np.abs(limited.tau) > 0.8 * peak + 1e-9, axis=1)  # the command exceeded a limit
    np.testing.assert_array_equal(limited.saturated > 0, clipped)
    assert clipped.any()


def test_the_tick_loop_uses_one_blas_thread_and_gives_it_back():
    """OpenBLAS's second thread spin-waits after each call and takes the core a second worker needs: the loop
    holds BLAS to one thread, and the caller's setting is back afterwards."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    seen = []

    class Watching(ComputedTorque):
        def _step(self, t, q, qd):
            seen.append(blas_threads())
            return super()._step(t, q, qd)

    arm, traj = load("lkc3"), lkc_trajectory()
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        simulate(Plant(arm), Watching(arm, traj, bandwidth=10.0, period=1e-3), traj, duration=0.01)
        assert blas_threads() == before
    assert seen and all(s == [1] * len(s) for s in seen), seen[:3]


def test_the_plants_own_zero_disturbance_is_read_only_and_the_same_dynamics():
    plant = Plant(load("lkc3"), viscous_friction=0.1)
    x = np.array([0.1, 0.2, 0.3, 0.5, -0.2, 0.1])
    tau = np.array([1.0, -2.0, 0.5])
    z = plant.zero_disturbance
    with pytest.raises(ValueError):
        z[0] = 1.0  # shared by every tick of every run: never written
    np.testing.assert_array_equal(plant.rhs(0.0, x, tau, z), plant.rhs(0.0, x, tau, np.zeros(3)))
    d = np.array([0.3, 0.0, -0.1])
    np.testing.assert_array_equal(plant.rhs(0.0, x, tau, d), plant.rhs(0.0, x, tau + d, np.zeros(3)))
    assert plant.failure(np.array([0, 0, 0, 0, np.nan, 0.0])) is not None  # a NaN velocity is a failure
    assert plant.failure(np.array([0, 0, 0, 0, -2e3, 0.0])) is not None and plant.failure(x) is None
