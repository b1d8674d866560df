"""Closed-loop simulation speed against a bare Pinocchio + NumPy loop, in one run.

For lkc3 and puma560: computed torque at 1 kHz, RK4 with one step per tick.

- ``simulator``: ``robosmc.simulation.simulate`` (recording everything);
- ``bare loop``: the same arithmetic written inline with Pinocchio and
  NumPy (same trajectory evaluation, same law, same RK4), nothing recorded;
- ``controller step``: ``ComputedTorque.step`` alone, in µs.

Each timing is the best of ``--repeat`` runs. Run: ``python benchmarks/bench_simulation.py``.
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
from timing_util import best
import pinocchio as pin

from robosmc.controllers import ComputedTorque
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic, lkc_trajectory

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
        M = pin.crba(m, d_ctrl, q)
        tau = M @ v + pin.nonLinearEffects(m, d_ctrl, q, qd)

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
    print(f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
          f"{platform.machine()}")
    print(f"{'robot':8s} {'simulator (sim-s/s)':>20s} {'bare loop (sim-s/s)':>20s} {'ratio':>7s} "
          f"{'step (us)':>10s} {'step, bare law (us)':>20s}")
    for name, (model, traj, duration) in cases.items():
        ctrl = ComputedTorque(model, traj, bandwidth=LAM, period=T)
        plant = Plant(model)
        t_sim = best(lambda: simulate(plant, ctrl, traj, duration=duration), args.repeat)
        t_bare = best(lambda: bare_loop(model, traj, duration), args.repeat)
        q, qd, _ = traj.evaluate(0.3)
        calls = 5000
        ctrl.reset()
        t_step = best(lambda: [ctrl.step(0.3, q, qd) for _ in range(calls)], args.repeat) / calls
        m, dd = model.pin_model, model.pin_model.createData()

        def law():
            for _ in range(calls):
                q_d, qd_d, qdd_d = traj.evaluate(0.3)
                v = qdd_d - 2 * LAM * (qd - qd_d) - LAM**2 * (q - q_d)
                pin.crba(m, dd, q) @ v + pin.nonLinearEffects(m, dd, q, qd)

        t_law = best(law, args.repeat) / calls
        print(f"{name:8s} {duration / t_sim:20.1f} {duration / t_bare:20.1f} {t_sim / t_bare:7.3f} "
              f"{1e6 * t_step:10.1f} {1e6 * t_law:20.1f}")


if __name__ == "__main__":
    main()
