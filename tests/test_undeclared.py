"""What the plant has and the controller was not told: each kind detected, nothing when it was told."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.experiments.build import SinusoidalDisturbance
from robosmc.models import bundled_path, from_mjcf, load
from robosmc.simulation import Integration, MujocoPlant, Plant, StructuralMode, resolving_integration, undeclared
from robosmc.trajectories import lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

ARM, TRAJ = load("lkc3"), lkc_trajectory()


def suction(unc, **kw):
    return SuctionController(unc, TRAJ, bandwidth=20.0, period=1e-3, horizon=0.05, **kw)


def kinds(found):
    return sorted({(u.kind, u.joint) for u in found})


@pytest.fixture(scope="module")
def declared():
    unc = ModelUncertainty.links(ARM, 0.05, payload=0.05, viscous=[0.01, 0.02, 0.03], coulomb=0.05,
                                 disturbance=0.1)
    return unc, suction(unc, sampling_delay=0.002, structural_frequency=30.0)


def test_nothing_is_reported_when_the_plant_is_inside_the_declaration(declared):
    unc, ctrl = declared
    true = unc.sample(np.random.default_rng(1))
    plant = Plant(true, viscous_friction=[0.01, 0.02, 0.03], coulomb_friction=0.05,
                  modes=(None, StructuralMode(40.0), None),
                  disturbance=SinusoidalDisturbance(3, [{"joint": 2, "amplitude": 0.1, "frequency": 1.0,
                                                         "phase": 0.0}]))
    # at one RK4 step per tick the mode and the smoothed Coulomb law (near rest) move joint 3 by 0.17 rad/s²,
    # beyond η = 0.1: the integration is named, and two substeps resolve it
    assert [(u.kind, u.joint) for u in undeclared(plant, ctrl)] == [("integration", 3)]
    assert resolving_integration(plant, ctrl) == {"integrator": "rk4", "substeps": 2}
    assert undeclared(plant, ctrl, integration=Integration("rk4", 2)) == []


@pytest.mark.parametrize("change, expected", [
    (dict(viscous_friction=[0.01, 0.025, 0.03]), [("viscous_friction", 2)]),
    (dict(coulomb_friction=[0.0, 0.0, 0.06]), [("coulomb_friction", 3)]),
    (dict(delay_samples=3), [("delay", None)]),
    (dict(delay_samples=1), []),  # within the declared 2 ms, which the certificate covers (theory §3.3)
    (dict(delay_samples=2), []),
    (dict(modes=(StructuralMode(20.0), None, None)), [("structural_mode", 1)]),
    (dict(actuator_lag=0.002), [("actuator_lag", 1), ("actuator_lag", 2), ("actuator_lag", 3)]),
    (dict(torque_limits=[5.0, 5.0, 5.0]), [("saturation", 1), ("saturation", 2), ("saturation", 3)]),
    (dict(velocity_noise=[0.0, 0.001, 0.0]), [("sensor_noise", 2)]),
    (dict(position_quantization=[1e-4, 0.0, 0.0]), [("quantization", 1)]),
    (dict(disturbance=SinusoidalDisturbance(3, [{"joint": 1, "amplitude": 0.15, "frequency": 1.0, "phase": 0.0}])),
     [("disturbance", 1)]),
])
def test_each_kind_of_undeclared_effect_is_named_with_its_joint(declared, change, expected):
    unc, ctrl = declared
    plant = Plant(unc.nominal, **change)
    assert kinds(undeclared(plant, ctrl)) == expected


def test_parameters_outside_the_declared_box_are_named_per_link(declared):
    unc, ctrl = declared
    inside = unc.sample(np.random.default_rng(3))
    assert kinds(undeclared(Plant(inside), ctrl)) == []
    outside = unc.sample(np.random.default_rng(3), scale=3.0)  # links and payload beyond their bounds
    found = kinds(undeclared(Plant(outside), ctrl))
    assert found and all(k == "inertial_parameters" for k, _ in found)


def test_a_controller_that_declares_nothing_is_told_nothing():
    ct = ComputedTorque(ARM, TRAJ, bandwidth=20.0, period=1e-3)
    assert undeclared(Plant(ARM), ct) == []  # its model is the plant: nothing it does not know
    found = kinds(undeclared(Plant(ARM, viscous_friction=0.01, delay_samples=1), ct))
    assert found == [("delay", None), ("viscous_friction", 1), ("viscous_friction", 2), ("viscous_friction", 3)]


def test_mujoco_damping_frictionloss_and_armature_are_compared_with_the_declaration():
    path = bundled_path("lkc3").with_name("mujoco_lkc3.xml")
    model = from_mjcf(path)
    unc = ModelUncertainty.links(model, 0.05, viscous=0.01, armature_range=0.002)
    ctrl = suction(unc)  # told the file's torque limits (the default): the plant's are the same, so declared
    assert kinds(undeclared(MujocoPlant(path), ctrl)) == []
    limits = [("saturation", j) for j in (1, 2, 3)]  # the export's actuator force ranges: the plant saturates
    assert kinds(undeclared(MujocoPlant(path), suction(unc, torque_limits=None))) == limits
    assert kinds(undeclared(MujocoPlant(path), suction(unc, torque_limits=[100.0, 200.0, 200.0]))) == limits[1:]
    found = kinds(undeclared(MujocoPlant(path, damping=[0.0, 0.02, 0.0], armature=[0.0, 0.0, 0.003]), ctrl))
    assert found == sorted([("armature", 3), ("viscous_friction", 2)])


def test_the_robot_files_friction_is_modelled_and_declared_unless_switched_off():
    """The geared PUMA's file has motor friction: suction models it (±25%), nothing is undeclared, and the
    certificate holds on the plant that applies it; with file_friction=False the same friction is undeclared."""
    from robosmc.simulation import metrics, simulate
    from robosmc.trajectories import Quintic

    puma = load("puma560")
    traj = Quintic((0.0, -0.5, 0.5, 0.0, 0.3, 0.0), (0.6, -0.1, 0.1, 0.8, -0.2, 1.0), 1.0)
    plant = Plant.from_file(puma)
    unc = ModelUncertainty.links(puma, 0.05)
    assert unc.friction.active and unc.friction.margin == 0.25
    np.testing.assert_array_equal(unc.friction.coulomb, puma.coulomb_friction)
    ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3)
    assert undeclared(plant, ctrl) == []
    m = metrics(simulate(plant, ctrl, traj, duration=1.2), settle_time=0.3)
    assert m.bound_violations == 0 and not m.diverged
    bare = SuctionController(ModelUncertainty.links(puma, 0.05, file_friction=False), traj, bandwidth=20.0,
                             period=1e-3, horizon=0.05)
    found = kinds(undeclared(plant, bare))
    assert [k for k, _ in found] == ["coulomb_friction"] * 6 + ["viscous_friction"] * 6
    # a plant with 30% more friction than the file: outside the declared ±25%
    more = Plant(puma, viscous_friction=1.3 * puma.viscous_friction, coulomb_friction=puma.coulomb_friction)
    assert [k for k, _ in kinds(undeclared(more, ctrl))] == ["viscous_friction"] * 6


def test_the_box_residual_is_bounded_least_squares_inside_and_outside_the_box():
    from scipy.optimize import lsq_linear

    from robosmc.simulation.undeclared import box_residual

    rng = np.random.default_rng(4)
    inside = 0
    for trial in range(40):
        P, m = 12, int(rng.integers(2, 8))
        D = rng.normal(size=(P, m))
        if trial % 4 == 0:
            D[:, -1] = D[:, 0]  # a repeated direction: the unconstrained point is not unique
        x = rng.uniform(-1.6, 1.6, m)  # in the box or out of it
        b = D @ x + (0.0 if trial % 2 else 0.1) * rng.normal(size=P)  # in the span, or off it
        inside += bool(np.abs(np.linalg.lstsq(D, b, rcond=None)[0]).max() <= 1)
        ref = b - D @ lsq_linear(D, b, bounds=(-1.0, 1.0), method="bvls", tol=1e-14).x
        # two solvers of one convex problem: the residual (unique) agrees to the solvers' rounding
        np.testing.assert_allclose(box_residual(D, b), ref, atol=1e-9 * (1 + np.abs(b).max()))
    assert 5 <= inside <= 35  # both paths were taken


# ----- plants whose parameters cannot be read: MuJoCo's, a user's -----------------------------------------
# Break-checked: the dynamics check returning nothing fails every "outside" case and the robosmc design case;
# MuJoCo's rotor inertia left in the bodies' torque fails the in-box test (armature=0.001 then reads as
# rigid-body dynamics); a MuJoCo scenario's controllers told the URDF instead of the export fail the design
# case's second assertion (the export's 1e-6 kg m² rods).
MJCF = bundled_path("lkc3").with_name("mujoco_lkc3.xml")


@pytest.fixture(scope="module")
def mujoco_declared():
    """A declaration on the MuJoCo file's own model (±5 % on every link, a 0-0.05 kg payload at the tip)."""
    arm = from_mjcf(MJCF)
    unc = ModelUncertainty.links(arm, 0.05, payload=0.05)
    return arm, unc, suction(unc)


def dynamics_kinds(plant, ctrl):
    return kinds(u for u in undeclared(plant, ctrl) if u.kind in ("rigid_body_dynamics", "inertial_parameters"))


def test_a_mujoco_plant_inside_the_declared_set_is_not_reported(mujoco_declared):
    """Vertices of the box (every link at +5 % or -5 %, the payload at either end) and a draw inside: MuJoCo's
    own dynamics lie in the set, so nothing is reported (the largest unexplained torque measured on the
    certificate study's arms: 8e-10 of the sampled torques, against the 1e-8 reported)."""
    from robosmc.models import Perturbation

    arm, unc, ctrl = mujoco_declared
    for f, payload in [(1.05, 0.05), (0.95, 0.0), (1.05, 0.0), (0.95, 0.05), (1.02, 0.031)]:
        pert = Perturbation.uniform(3, mass=f, inertia=f)  # the links() box: each link's mass and inertia by one factor
        assert dynamics_kinds(MujocoPlant(MJCF, perturbation=pert, payload=payload, tip_body=arm.tip_frame),
                              ctrl) == []
    # rotor inertia the controller was not told is reported as armature, not as the bodies' dynamics
    found = kinds(undeclared(MujocoPlant(MJCF, armature=0.001), ctrl))
    assert found == [("armature", 1), ("armature", 2), ("armature", 3)]


@pytest.mark.parametrize("change", ["heavier payload", "payload elsewhere", "a link beyond its factor",
                                    "lighter link", "centre of mass moved"])
def test_a_mujoco_plant_outside_the_declared_set_is_named_in_each_direction(mujoco_declared, change):
    """Each way out of the box is reported as ``rigid_body_dynamics`` (before: nothing, on MuJoCo), and the same
    plant in the Pinocchio engine is reported too (``inertial_parameters``): the engines agree."""
    from robosmc.models import Perturbation

    arm, unc, ctrl = mujoco_declared
    pert, payload, offset = Perturbation.uniform(3), 0.0, (0.0, 0.0, 0.0)
    if change == "heavier payload":
        payload = 0.1  # declared 0-0.05 kg
    elif change == "payload elsewhere":
        payload, offset = 0.05, (0.05, 0.0, 0.0)  # declared at the tip itself
    elif change == "a link beyond its factor":
        pert = Perturbation((1.0, 1.2, 1.0), (1.0,) * 3, (1.0, 1.2, 1.0), (1.0,) * 3)
    elif change == "lighter link":
        pert = Perturbation((1.0, 1.0, 0.9), (1.0,) * 3, (1.0, 1.0, 0.9), (1.0,) * 3)
    else:  # a direction the links() box does not have at all
        pert = Perturbation((1.0,) * 3, (1.0, 1.0, 1.02), (1.0,) * 3, (1.0,) * 3)
    mj = MujocoPlant(MJCF, perturbation=pert, payload=payload, payload_offset=offset, tip_body=arm.tip_frame)
    found = dynamics_kinds(mj, ctrl)
    assert found and {k for k, _ in found} == {"rigid_body_dynamics"}
    true = Perturbation(pert.mass, pert.com, pert.inertia, pert.length, payload, offset).apply(arm)
    assert {k for k, _ in dynamics_kinds(Plant(true), ctrl)} == {"inertial_parameters"}


def test_the_issue_case_a_mujoco_payload_twice_the_declared_one_is_reported_by_robosmc_design(tmp_path):
    """``robosmc design`` on a MuJoCo scenario carrying 0.1 kg against a declared 0-0.05 kg (it printed
    ``undeclared: none`` before) names the rigid-body dynamics on every joint."""
    from robosmc.experiments.run import design_scenario
    from robosmc.experiments.scenario import load_scenario

    example = Path(__file__).parents[1] / "examples" / "mujoco_lkc3.toml"
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(example.read_text().replace("payload = 0.03", "payload = 0.1"))
    report = design_scenario(load_scenario(heavy))
    suction_part = report.split("[suction]")[1]
    assert all(f"rigid_body_dynamics on joint {j}" in suction_part for j in (1, 2, 3))
    # the example's own 0.03 kg is inside the declaration: its controllers are designed from the MuJoCo export
    # (whose rods carry the 1e-6 kg m² MuJoCo needs), so nothing of the bodies is reported
    assert "rigid_body_dynamics" not in design_scenario(load_scenario(example)).split("[suction]")[1]


def test_a_plant_that_cannot_give_its_dynamics_is_reported_as_not_checked(mujoco_declared):
    """A plant exposing neither its parameters nor ``rigid_body_torque`` is not passed silently."""
    arm, unc, ctrl = mujoco_declared

    class Hiding:  # the wrapped object without the members that would let its dynamics be read
        def __init__(self, inner, hidden):
            self._inner, self._hidden = inner, hidden

        def __getattr__(self, name):
            if name in self._hidden:
                raise AttributeError(name)
            return getattr(self._inner, name)

    class Opaque(Hiding):
        @property
        def model(self):
            return Hiding(self._inner.model, ("parameters",))

    found = [u for u in undeclared(Opaque(Plant(arm), ("rigid_body_torque",)), ctrl) if u.kind == "rigid_body_dynamics"]
    assert len(found) == 1 and found[0].joint is None and np.isnan(found[0].plant)


def test_a_payload_change_is_checked_in_both_phases(declared):
    """``PayloadChange`` delegates to its ``before`` plant; the report checks ``after`` too: a pick-up within the
    declared 0-0.05 kg says nothing, one of 0.2 kg names the links' parameters (both phases otherwise alike)."""
    from robosmc.models import Perturbation
    from robosmc.simulation import PayloadChange

    unc, ctrl = declared
    kw = dict(viscous_friction=[0.01, 0.02, 0.03], coulomb_friction=0.05)
    before = Plant(ARM, **kw)
    within = Plant(Perturbation.uniform(3, payload=0.04).apply(ARM), **kw)
    beyond = Plant(Perturbation.uniform(3, payload=0.2).apply(ARM), **kw)
    assert undeclared(PayloadChange(before, within, 0.5), ctrl) == []
    found = kinds(undeclared(PayloadChange(before, beyond, 0.5), ctrl))
    assert found and {k for k, _ in found} == {"inertial_parameters"}
    assert found == kinds(undeclared(beyond, ctrl))  # what the after plant alone would report
    # a release: the heavy phase first is reported as well
    assert kinds(undeclared(PayloadChange(beyond, before, 0.5), ctrl)) == found


def test_a_mujoco_plant_whose_integration_the_margin_does_not_absorb_is_named():
    """puma560_dd's MuJoCo file at 1 ms: RK4 moves the arm from the continuous motion by < 1e-3 rad/s² (not
    reported); Euler by 7-87 rad/s² on every joint, above the margin η = 0.1 (reported, plant and declared
    values). The error is checked against the plants' own steppers: one tick of the Euler plant against one of an
    RK4 plant at a twentieth of the step, from the same state and torque."""
    from robosmc.simulation import Integration
    from robosmc.simulation.undeclared import dynamics_states

    path = bundled_path("puma560_dd").with_name("mujoco_puma560_dd.xml")
    model = from_mjcf(path)
    from robosmc.trajectories import Quintic

    traj = Quintic((0.0, -0.6, 0.3, 0.0, 0.4, 0.0), (0.3, -0.3, 0.6, 0.3, 0.7, 0.3), 1.5)
    ctrl = SuctionController(ModelUncertainty.links(model, 0.05), traj, bandwidth=20.0, period=1e-3, horizon=0.05)
    rk4, euler = (MujocoPlant(path, timestep=1e-3, integrator=i) for i in ("RK4", "Euler"))
    assert undeclared(rk4, ctrl) == []
    found = undeclared(euler, ctrl)
    assert kinds(found) == [("integration", j) for j in range(1, 7)]
    assert all(u.plant > u.declared == 0.1 for u in found)
    fine = MujocoPlant(path, timestep=5e-5, integrator="RK4")
    q, v, a = (x[0] for x in dynamics_states(ctrl))
    tau = euler.rigid_body_torque(q, v, a)
    x0 = np.concatenate([q, v])
    one = [p.stepper(1e-3, Integration("rk4", 1, "RK45", 1e-9, 1e-9))(0.0, x0, tau, np.zeros(6)) for p in (euler, fine)]
    np.testing.assert_allclose(euler.integration_error(q, v, tau, 1e-3), np.abs(one[0][6:] - one[1][6:]) / 1e-3,
                               rtol=1e-9, atol=1e-12)


def test_the_resolving_timestep_is_the_largest_that_the_margin_absorbs_and_its_refusal_says_what_works(tmp_path):
    """The Z1's file (friction loss on a 0.8 g·m² wrist): 1 ms moves joint 6 by 3.8 rad/s² (η = 0.1); the step
    returned has no ``integration`` effect and the next coarser one tried has; with only 1 ms to try, the refusal
    names the joint's error and a finer step, and following it works."""
    from robosmc.experiments import certificates
    from robosmc.simulation import resolving_timestep
    from robosmc.simulation.undeclared import STEPS_PER_TICK
    from robosmc.errors import InvalidParameter

    model, path, traj = certificates.arm("z1", tmp_path)
    ctrl = SuctionController(ModelUncertainty.links(model, 0.05), traj, bandwidth=20.0, period=1e-3, horizon=0.05)
    h = resolving_timestep(path, ctrl)
    k = STEPS_PER_TICK.index(round(1e-3 / h))
    assert k > 0 and not [u for u in undeclared(MujocoPlant(path, timestep=h), ctrl) if u.kind == "integration"]
    coarser = undeclared(MujocoPlant(path, timestep=1e-3 / STEPS_PER_TICK[k - 1]), ctrl)
    assert [u for u in coarser if u.kind == "integration"]
    with pytest.raises(InvalidParameter, match="integration on joint 6.*finer step"):
        resolving_timestep(path, ctrl, steps=(1,))
    assert resolving_timestep(path, ctrl, steps=(1, STEPS_PER_TICK[k])) == h


@pytest.mark.long  # ~10 s (a 100-substep truth): make test-long; the integration check's rule: the tests around it
def test_a_pinocchio_plant_integrated_too_coarsely_is_named_and_the_resolving_integration_is_a_truth(tmp_path):
    """The Z1's file in the Pinocchio plant: its smoothed Coulomb law (F_c / v_s = 100 N·m·s/rad on a 0.8 g·m²
    wrist) is far beyond RK4's stability at one step per tick near rest, so the default integration is named
    (``integration``, joint 6 above 100 rad/s² against η = 0.1); :func:`resolving_integration` falls back on
    LSODA, which the check passes. Against an independent truth, the same run at 100 RK4 substeps (h F_c /
    (v_s R) = 1.3 < 2.7): LSODA's run agrees to 1e-7 rad, the named one is off by more than 1 mrad (measured:
    8.7 mrad, 0.58 rad/s, while every tick read certified). A refusal names what to try; following it works
    (the stiff solver, ``found``)."""
    from robosmc.errors import InvalidParameter
    from robosmc.experiments import certificates
    from robosmc.simulation import Integration, certified_ticks, resolving_integration, simulate

    model, _, traj = certificates.arm("z1", tmp_path)
    ctrl = SuctionController(ModelUncertainty.links(model, 0.05), traj, bandwidth=20.0, period=1e-3, horizon=0.05)
    plant = Plant.from_file(model)
    coarse = {u.joint: u for u in undeclared(plant, ctrl) if u.kind == "integration"}
    assert 6 in coarse and coarse[6].plant > 100 and coarse[6].declared == pytest.approx(0.1)
    found = resolving_integration(plant, ctrl)
    assert found["integrator"] == "solve_ivp" and found["ivp_method"] == "LSODA"
    assert not [u for u in undeclared(plant, ctrl, integration=Integration.from_options(found))
                if u.kind == "integration"]
    runs = {k: simulate(plant, ctrl, traj, duration=0.3, **kw) for k, kw in
            (("coarse", {}), ("found", found), ("truth", {"substeps": 100}))}
    off = {k: np.abs(r.q - runs["truth"].q).max() for k, r in runs.items()}
    assert off["found"] < 1e-7 and off["coarse"] > 1e-3
    assert certified_ticks(runs["coarse"]).all()  # what the check is for: the coarse run reads clean
    with pytest.raises(InvalidParameter, match="integration on joint .* try more substeps, a tighter solve_ivp"):
        resolving_integration(plant, ctrl, substeps=(1,), stiff=("RK45", 1e-3, 1e-6))
    # the advice, followed: a tighter (and stiff) solve_ivp is what ``found`` is, checked above


def test_a_run_entry_checks_the_integration_its_run_used(tmp_path):
    """:func:`certificate_fields` reads the run's integration from its result's ``meta``: the Z1's Pinocchio
    plant at one RK4 step per tick is named, at LSODA (its ``ivp_*`` settings kept in ``meta``) it is not."""
    from robosmc.experiments import certificates
    from robosmc.experiments.run import certificate_fields
    from robosmc.simulation import simulate

    model, _, traj = certificates.arm("z1", tmp_path)
    ctrl = SuctionController(ModelUncertainty.links(model, 0.05), traj, bandwidth=20.0, period=1e-3, horizon=0.05)
    plant = Plant.from_file(model)
    for kw, named in (({}, True), ({"integrator": "solve_ivp", "ivp_method": "LSODA", "ivp_rtol": 1e-6,
                                    "ivp_atol": 1e-9}, False)):
        meta = simulate(plant, ctrl, traj, duration=0.01, **kw).meta
        fields = certificate_fields(plant, ctrl, None, meta)
        assert any(u["kind"] == "integration" for u in fields["undeclared"]) is named, kw


def test_an_engine_step_the_estimators_slack_does_not_cover_is_named_and_its_strips_exclude_the_truth():
    """lkc3's MuJoCo file, the estimating controller (links ±5% declared, no friction, the default slack ε):
    at 1 ms, MuJoCo's RK4 is within ε (nothing named) and Euler is not (``discretisation`` on joints 2 and 3,
    measured 0.014 against 0.004 N·m). The evidence is the estimator's own strips, built from one tick of each
    engine at the states the check samples: every RK4 strip holds the true parameters (the file's own, ``x =
    0``), and some Euler strips exclude them: a set-membership estimate would be driven off the truth."""
    from robosmc.controllers import EstimatingSuction
    from robosmc.simulation.undeclared import integration_states
    from robosmc.trajectories import Sinusoid

    path = bundled_path("lkc3").with_name("mujoco_lkc3.xml")
    motion = Sinusoid((0.3, -0.2, 0.4), (0.5, 0.4, 0.6), (0.3, 0.45, 0.6), duration=3.0)
    ctrl = EstimatingSuction(ModelUncertainty.links(from_mjcf(path), 0.05), motion, bandwidth=20.0, period=1e-3,
                             acceleration_max=200.0)
    excluded = {}
    for integrator in ("RK4", "Euler"):
        plant = MujocoPlant(path, timestep=1e-3, integrator=integrator)
        found = [u for u in undeclared(plant, ctrl) if u.kind == "discretisation"]
        assert kinds(found) == ([] if integrator == "RK4" else [("discretisation", 2), ("discretisation", 3)])
        assert all(u.plant > u.declared > 0 for u in found)
        step, count = plant.stepper(1e-3, None), 0
        for q, v, a in zip(*integration_states(ctrl)):
            tau = plant.rigid_body_torque(q, v, a)
            x1 = step(0.0, np.concatenate([q, v]), tau, np.zeros(3))
            strips = ctrl.estimator.strips(q, v, x1[:3], x1[3:], tau)
            if strips is not None:
                _, L, U = strips
                count += bool(np.any((L > 0) | (U < 0)))
        excluded[integrator] = count
    assert excluded["RK4"] == 0 and excluded["Euler"] > 0, excluded


def test_design_checks_the_integration_the_scenario_asks_for():
    """``robosmc design`` reports the integration of the scenario's own ``simulation`` table: the geared
    puma560 of s85-fig5 (its file friction near rest) is named at one RK4 step per tick and not at the two
    substeps that sweep runs it with."""
    from robosmc.experiments import s85_fig5
    from robosmc.experiments.run import design_scenario

    sc = s85_fig5.scenario("puma560", 0.0, 20.0, 0, 0.05, 0.05)
    assert sc["simulation"]["substeps"] == 2
    assert "integration on joint" not in design_scenario(sc)
    assert "integration on joint 4" in design_scenario({**sc, "simulation": {**sc["simulation"], "substeps": 1}})
