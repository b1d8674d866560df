"""Closed-loop simulation speed against a bare Pinocchio + NumPy loop, in one run.

For lkc3 (2 s), puma560 (1 s) and the 7-DOF Panda (5 s of a sinusoid), 1
kHz, RK4 with one step per tick, a plant drawn inside ±10% links and 0.1 kg:

- ``bare loop``: computed torque written inline with Pinocchio and NumPy
  (the same trajectory evaluation, one RNEA pass for the law, the same RK4),
  nothing recorded;
- the simulator (``robosmc.simulation.simulate``, recording everything)
  with computed torque, suction simplified and suction exact, as ratios of
  the bare loop's time. Targets (issue 15, Panda): computed torque <= 1.15x,
  suction exact <= 2x.

Alternating repeats, best of ``--repeat``. Run: ``python benchmarks/bench_simulation.py``.
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
from timing_util import best
import pinocchio as pin

from bench_controllers import panda
from robosmc.controllers import ComputedTorque, SuctionController
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic, Sinusoid, lkc_trajectory
from robosmc.uncertainty import ModelUncertainty

T = 1e-3
LAM = 20.0


def bare_loop(model, traj, duration):
    m = model.pin_model
    d_ctrl, d_plant = m.createData(), m.createData()
    n = m.nv
    N = int(round(duration / T))
    q, qd, _ = traj.evaluate(0.0)
    x = np.concatenate([q, qd])
    for k in range(N):
        t = k * T
        q_d, qd_d, qdd_d = traj.evaluate(t)
        q, qd = x[:n], x[n:]
        v = qdd_d - 2 * LAM * (qd - qd_d) - LAM**2 * (q - q_d)
        tau = pin.rnea(m, d_ctrl, q, qd, v)  # R̂ v + ĥ in one pass

        def f(y):
            return np.concatenate([y[n:], pin.aba(m, d_plant, y[:n], y[n:], tau)])

        k1 = f(x)
        k2 = f(x + 0.5 * T * k1)
        k3 = f(x + 0.5 * T * k2)
        k4 = f(x + T * k3)
        x = x + (T / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cases = {
        "lkc3": (load("lkc3"), lkc_trajectory(), 2.0),
        "puma560": (load("puma560"), Quintic((0, -0.5, 0.5, 0, 0.3, 0), (1.0, 0.2, -0.3, 2.0, -0.5, 3.1), 1.0), 1.0),
    }
    p = panda()
    if p is not None:
        home = np.array([0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8])
        cases["panda"] = (p, Sinusoid(offset=tuple(home), amplitude=(0.2,) * 7, frequency=(0.5,) * 7,
                                      duration=5.0), 5.0)
    print(f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
          f"{platform.machine()}")
    print(f"{'robot':8s} {'bare loop (sim-s/s)':>20s} {'CT':>7s} {'simplified':>11s} {'exact':>7s}   "
          f"(simulator time / bare loop time)")
    for name, (model, traj, duration) in cases.items():
        unc = ModelUncertainty.links(model, 0.1, payload=0.1)
        plant = Plant(unc.sample(np.random.default_rng(0)))
        ctrls = {"ct": ComputedTorque(model, traj, bandwidth=LAM, period=T),
                 "simplified": SuctionController(unc, traj, bandwidth=LAM, period=T, gains="simplified"),
                 "exact": SuctionController(unc, traj, bandwidth=LAM, period=T, gains="exact")}
        times = {k: [] for k in ctrls}
        bare = []
        for _ in range(args.repeat):  # alternating, so that a slow spell of the machine hits every entry alike
            bare.append(best(lambda: bare_loop(model, traj, duration), 1))
            for k, c in ctrls.items():
                times[k].append(best(lambda: simulate(plant, c, traj, duration=duration), 1))
        b = min(bare)
        print(f"{name:8s} {duration / b:20.1f} {min(times['ct']) / b:7.2f} {min(times['simplified']) / b:11.2f} "
              f"{min(times['exact']) / b:7.2f}")


if __name__ == "__main__":
    main()
