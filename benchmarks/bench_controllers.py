"""Controller step time: suction (simplified and exact gains) against computed torque, in one run.

For lkc3, puma560 (geared) and a 7-DOF arm (the Franka Panda of
``example-robot-data``, fingers locked; ``pip install -e '.[bench]'``), every
call of the controller's step is timed inside a real closed-loop run
(1 kHz, RK4, a plant drawn inside the declared set), so the states and
boundary layers are those the controller really meets; the median per call
is reported, best of ``--repeat`` runs. Targets (issue 4): simplified within
3x of computed torque, exact within 6x, and below 50 µs on 7 DOF.

Run: ``python benchmarks/bench_controllers.py``.
"""

from __future__ import annotations

import argparse
import platform
import time
from importlib import metadata

import numpy as np
import pinocchio as pin

from robosmc.controllers import ComputedTorque, SuctionController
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


def median_step_us(plant, ctrl, traj, duration: float, repeat: int) -> float:
    """Median wall time of ``ctrl.step`` over a closed-loop run, best of ``repeat`` runs."""
    best = float("inf")
    for _ in range(repeat):
        times = []
        inner = ctrl._advance

        def timed(t, *y, _inner=inner):
            t0 = time.perf_counter()
            out = _inner(t, *y)  # the law as the simulator calls it (the public step adds ~3 µs of checks)
            times.append(time.perf_counter() - t0)
            return out

        ctrl._advance = timed
        try:
            simulate(plant, ctrl, traj, duration=duration)
        finally:
            del ctrl._advance  # back to the class's method
        best = min(best, float(np.median(times)))
    return 1e6 * best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
          f"{platform.machine()}")
    print(f"{'robot':8s} {'n':>2s} {'CT (us)':>8s} {'simplified (us)':>16s} {'ratio':>6s} {'exact (us)':>11s} "
          f"{'ratio':>6s}")
    for name, (model, traj) in cases().items():
        unc = ModelUncertainty.links(model, 0.1, payload=0.1)
        plant = Plant(unc.sample(np.random.default_rng(0)))
        T, duration = 1e-3, min(traj.duration, 1.0)
        times = {"ct": median_step_us(plant, ComputedTorque(unc.nominal, traj, bandwidth=20.0, period=T), traj,
                                      duration, args.repeat)}
        for gains in ("simplified", "exact"):
            ctrl = SuctionController(unc, traj, bandwidth=20.0, period=T, gains=gains, balance="dynamic")
            times[gains] = median_step_us(plant, ctrl, traj, duration, args.repeat)
        print(f"{name:8s} {model.n:2d} {times['ct']:8.1f} {times['simplified']:16.1f} "
              f"{times['simplified'] / times['ct']:6.2f} {times['exact']:11.1f} {times['exact'] / times['ct']:6.2f}")


if __name__ == "__main__":
    main()
