"""In-box adversarial disturbances keep the certificate (issue 25, item 4; docs/theory.md §3.3).

A disturbance at its declared bound that jumps (a square wave) or that works against the loop
(``±D sgn(s)``) is inside the declared set: the certificate must not void itself on it. The delay's bound
``δ̄`` covers the part of ``u₀`` that follows a jump of ``ṡ`` (:func:`robosmc.design.delay.jump_change`);
and a run that starts from a torque the controller did not command (zero, on an arm under gravity) has its
certificate proven again after the start phase (:func:`robosmc.simulation.certified_ticks`).

Break-checked: without the jump's term the puma560_dd runs void at 2-21 ms (certified share 0.1-1%, the delay
premise at 1.2-2.3); without the proof again (a void certificate never revived by itself) the zero-torque start voids the whole
run at 2 ms.
"""

from __future__ import annotations

import numpy as np
import pytest

from robosmc.controllers import SuctionController
from robosmc.models import Perturbation, bundled_path, from_mjcf
from robosmc.simulation import MujocoPlant, Plant, certified_ticks, metrics, simulate
from robosmc.trajectories import Quintic
from robosmc.uncertainty import ModelUncertainty

LAM, T = 20.0, 1e-3
HOME = np.array([0.0, -0.6, 0.3, 0.0, 0.4, 0.0])


@pytest.fixture(scope="module")
def puma():
    """puma560_dd (its MuJoCo file), a quintic of every joint by 0.3 rad, and a disturbance bound of 2% of each
    joint's peak nominal torque on the motion (at least 1 mN·m: on the light wrist more than its own torque)."""
    path = bundled_path("puma560_dd").with_name("mujoco_puma560_dd.xml")
    model = from_mjcf(path)
    traj = Quintic(tuple(HOME), tuple(HOME + 0.3), 1.5)
    peak = np.max([np.abs(model.inverse_dynamics(*traj.evaluate(t))) for t in np.linspace(0, 1.5, 100)], axis=0)
    D = np.maximum(0.02 * peak, 1e-3)
    return model, path, traj, D, ModelUncertainty.links(model, 0.05, payload=1.0, disturbance=D)


def disturbance(kind: str, D: np.ndarray, traj):
    n = D.size

    def square(t, q, qd, rng):  # 10 Hz at the bound, a phase per joint
        return D * np.sign(np.sin(2 * np.pi * 10.0 * t + np.arange(n) + 0.1))

    def against(t, q, qd, rng):  # +D sgn(s), s = ė + λe: pushes s out of the layer at the bound
        q_d, qd_d, _ = traj.evaluate(t)
        return D * np.where(qd - qd_d + LAM * (q - q_d) >= 0, 1.0, -1.0)

    return {"square": square, "against": against}[kind]


def run(puma, surface: str, kind: str, engine: str = "pinocchio", *, held: bool = True, duration: float = 0.3):
    model, path, traj, D, unc = puma
    n = model.n
    pert = Perturbation.uniform(n, mass=np.ones(n), inertia=np.ones(n))
    true = Perturbation.uniform(n, mass=np.ones(n), inertia=np.ones(n), payload=0.5).apply(model)
    q0, qd0, qdd0 = traj.evaluate(0.0)
    start = true.inverse_dynamics(q0, qd0, qdd0) if held else None  # held on the motion before, or dropped
    d = disturbance(kind, D, traj)
    if engine == "pinocchio":
        plant = Plant.from_file(true, delay_samples=1, disturbance=d, initial_torque=start)
    else:
        plant = MujocoPlant(path, timestep=T, perturbation=pert, payload=0.5, tip_body=model.tip_frame,
                            delay_samples=1, disturbance=d, initial_torque=start)
    ctrl = SuctionController(unc, traj, bandwidth=LAM, period=T, surface=surface, sampling_delay=T)
    return simulate(plant, ctrl, traj, duration=duration)


@pytest.mark.parametrize("surface, kind, engine", [
    ("integral", "square", "pinocchio"), ("plain", "square", "pinocchio"), ("integral", "against", "pinocchio"),
    ("integral", "square", "mujoco")])
def test_a_disturbance_at_its_bound_does_not_void_the_certificate(puma, surface, kind, engine):
    res = run(puma, surface, kind, engine)
    m = metrics(res)
    ratio = res.signals["delay_premise_ratio"].max()
    assert 0.1 < ratio <= 1.0, ratio  # the premise was checked (not all zeros) and held (measured 0.39-0.82)
    assert m.certified_share >= 0.99 and m.violations_while_valid == 0 and m.certificate_void_causes == []


def test_a_start_from_zero_torque_is_void_until_the_premise_holds_then_certified(puma):
    """The arm dropped for the first tick (zero initial torque, one sample of delay): the delay premise fails at
    its first check, 2 ms; the certificate is proven again once a window of w + 1 = 3 ticks passed with every
    premise holding (``certified_ticks``; the layer was never left), every certified tick within its bound."""
    res = run(puma, "plain", "against", held=False)
    ratio = res.signals["delay_premise_ratio"].max(axis=1)
    assert ratio[2] > 1.0 and (ratio[3:] <= 1.0).all()  # the start's failure is real, and the only one
    ok = certified_ticks(res)
    assert ok[:2].all() and not ok[2:5].any() and ok[5:].all()
    m = metrics(res)
    assert m.violations_while_valid == 0 and m.certified_share >= 0.99 and m.certificate_restarts == 0
    assert [(c["cause"], c["t"], c["until"]) for c in m.certificate_void_causes] == [
        ("delay_premise", pytest.approx(2e-3), pytest.approx(5e-3))]
