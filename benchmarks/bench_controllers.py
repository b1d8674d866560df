"""Controller step time: suction (simplified and exact gains) against computed torque, in one run.

For lkc3, puma560 (geared) and a 7-DOF arm (the Franka Panda of
``example-robot-data``, fingers locked; ``pip install -e '.[bench]'``), every
call of the controller's step is timed inside a real closed-loop run
(1 kHz, RK4, a plant drawn inside the declared set), so the states and
boundary layers are those the controller really meets; the median per call
is reported, best of ``--repeat`` runs, beside the bare computed-torque law
measured in the same run (the quintic's plain formula and one Pinocchio
RNEA pass). Targets (issue 15), on the Panda against the bare law: computed
torque <= 1.5x, suction simplified <= 2.5x, exact <= 4x; a 12-DOF chain
shows the growth with n. The controllers beyond the papers (Slotine–Li
adaptive, three regressor calls a step; super-twisting, one RNEA pass) are
given against computed torque in the same run, and so is suction on the set
estimated on line (``EstimatingSuction``: the exact step plus one
set-membership update; its median step, and its slowest, a redesign of the
set, which a real-time loop would run beside the loop, not in it). A second
table gives the estimating step against the bare law (issue 27's target,
<= 4x), learning in the step and after the write (``learn="after_write"``:
the update runs in ``after_write()``, which the simulator calls after each
step, so it is not in the step's time), beside the exact step.

Run: ``python benchmarks/bench_controllers.py``.
"""

from __future__ import annotations

import argparse
import platform
import time
from importlib import metadata

import numpy as np
import pinocchio as pin

from robosmc.controllers import AdaptiveSliding, ComputedTorque, EstimatingSuction, SuctionController, SuperTwisting
from robosmc.models import RobotModel, load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty


def panda() -> RobotModel | None:
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    path = dist.locate_file("cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf")
    full = pin.buildModelFromUrdf(str(path))
    fingers = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    arm = pin.buildReducedModel(full, fingers, pin.neutral(full))
    return RobotModel(arm, name="panda (7 DOF)")


def cases():
    out = {"lkc3": (load("lkc3"), lkc_trajectory())}
    puma = load("puma560")
    out["puma560"] = (puma, Quintic((0, -0.5, 0.5, 0, 0.3, 0), (1.0, 0.2, -0.3, 2.0, -0.5, 3.1), 1.0))
    p = panda()
    if p is not None:
        q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
        out["panda"] = (p, Quintic(tuple(q0), tuple(q0 + 0.4), 1.0))
    return out


def median_step_us(plant, ctrl, traj, duration: float, repeat: int, stat=np.median) -> float:
    """Median (or ``stat``) wall time of ``ctrl.step`` over a closed-loop run, best of ``repeat`` runs."""
    best = float("inf")
    for _ in range(repeat):
        times = []
        inner = ctrl.advance

        def timed(t, *y, _inner=inner):
            t0 = time.perf_counter()
            out = _inner(t, *y)  # the law as the simulator calls it (the public step adds ~3 µs of checks)
            times.append(time.perf_counter() - t0)
            return out

        ctrl.advance = timed
        try:
            simulate(plant, ctrl, traj, duration=duration)
        finally:
            del ctrl.advance  # back to the class's method
        best = min(best, float(stat(times)))
    return 1e6 * best


def bare_law_us(model, traj, repeat: int, calls: int = 5000) -> float:
    """The bare computed-torque law on one state: the desired state by the plain formula of the quintic and one
    Pinocchio RNEA pass (``R̂ v + ĥ``), nothing else; µs per call, best of ``repeat``."""
    m, dd = model.pin_model, model.pin_model.createData()
    a = np.array(traj.q_start)
    d = np.array(traj.q_end) - a
    T, lam = traj.duration, 20.0
    q, qd, _ = traj.evaluate(0.3 * T)
    q, qd = q + 1e-3, qd + 1e-3

    def law():
        for _ in range(calls):
            u = 0.3
            s0, s1, s2 = 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4, 60 * u - 180 * u**2 + 120 * u**3
            q_d, qd_d, qdd_d = a + s0 * d, (s1 / T) * d, (s2 / T**2) * d
            pin.rnea(m, dd, q, qd, qdd_d - 2 * lam * (qd - qd_d) - lam**2 * (q - q_d))

    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        law()
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / calls


def chain(n: int) -> RobotModel:
    """An n-DOF spatial chain for the growth with n: alternating z and y revolute joints, 0.2 m links of 1 kg."""
    links = "".join(f'<link name="l{i}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" '
                    f'iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i + 1}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                     f'<origin xyz="0 0 {0.2 if i else 0.0}"/><axis xyz="0 {i % 2} {1 - i % 2}"/>'
                     f'<limit effort="1000" velocity="10" lower="-6" upper="6"/></joint>' for i in range(n))
    m = pin.buildModelFromXML(f'<robot name="chain{n}">{links}{joints}</robot>')
    return RobotModel(m, name=f"chain{n}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
          f"{platform.machine()}")
    print(f"{'robot':8s} {'n':>2s} {'bare (us)':>9s} {'CT (us)':>8s} {'ratio':>6s} {'simplified':>10s} {'ratio':>6s} "
          f"{'exact':>8s} {'ratio':>6s} {'adaptive':>9s} {'/CT':>5s} {'twisting':>9s} {'/CT':>5s} "
          f"{'estimating':>10s} {'/CT':>5s} {'redesign (ms)':>13s}")
    all_cases = cases()
    all_cases["chain12"] = (chain(12), Quintic(tuple([0.1] * 12), tuple([0.5] * 12), 1.0))
    learned = []
    for name, (model, traj) in all_cases.items():
        # the long chain's R̂⁻¹ is ill-conditioned: ±10% and a payload are refused at λ = 20 there; ±2% pass
        unc = ModelUncertainty.links(model, 0.02) if name.startswith("chain") else ModelUncertainty.links(
            model, 0.1, payload=0.1)
        plant = Plant(unc.sample(np.random.default_rng(0)))
        T, duration = 1e-3, min(traj.duration, 1.0)
        bare = bare_law_us(model, traj, args.repeat)
        times = {"ct": median_step_us(plant, ComputedTorque(unc.nominal, traj, bandwidth=20.0, period=T), traj,
                                      duration, args.repeat)}
        for gains in ("simplified", "exact"):
            ctrl = SuctionController(unc, traj, bandwidth=20.0, period=T, gains=gains, balance="dynamic")
            times[gains] = median_step_us(plant, ctrl, traj, duration, args.repeat)
        times["adaptive"] = median_step_us(plant, AdaptiveSliding(unc, traj, bandwidth=20.0, period=T), traj,
                                           duration, args.repeat)
        times["twisting"] = median_step_us(plant, SuperTwisting(unc, traj, bandwidth=20.0, period=T, L=100.0), traj,
                                           duration, args.repeat)
        def estimating():
            return EstimatingSuction(unc, traj, bandwidth=20.0, period=T, acceleration_max=200.0)

        times["estimating"] = median_step_us(plant, estimating(), traj, duration, args.repeat)
        times["redesign"] = median_step_us(plant, estimating(), traj, duration, 1, stat=np.max)
        after = EstimatingSuction(unc, traj, bandwidth=20.0, period=T, acceleration_max=200.0, learn="after_write")
        times["after"] = median_step_us(plant, after, traj, duration, args.repeat)
        ct = times["ct"]
        learned.append(f"{name:8s} {model.n:2d} {bare:9.2f} {times['estimating']:10.2f} "
                       f"{times['estimating'] / bare:6.2f} {times['after']:14.2f} {times['after'] / bare:6.2f} "
                       f"{times['exact']:8.2f} {times['exact'] / bare:6.2f}")
        print(f"{name:8s} {model.n:2d} {bare:9.2f} {ct:8.2f} {ct / bare:6.2f} "
              f"{times['simplified']:10.2f} {times['simplified'] / bare:6.2f} {times['exact']:8.2f} "
              f"{times['exact'] / bare:6.2f} {times['adaptive']:9.2f} {times['adaptive'] / ct:5.2f} "
              f"{times['twisting']:9.2f} {times['twisting'] / ct:5.2f} {times['estimating']:10.2f} "
              f"{times['estimating'] / ct:5.2f} {times['redesign'] / 1e3:13.1f}")
    print("\nthe estimating step against the bare law, learning in the step and after the write (its update "
          "then in after_write(), after the torque; not in the step's time)")
    print(f"{'robot':8s} {'n':>2s} {'bare (us)':>9s} {'estimating':>10s} {'ratio':>6s} {'after the write':>14s} "
          f"{'ratio':>6s} {'exact':>8s} {'ratio':>6s}")
    print("\n".join(learned))


if __name__ == "__main__":
    main()
