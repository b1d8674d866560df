"""Closed-loop speed with the MuJoCo plant against our RK4 plant, same robot and controller, in one run.

Computed torque at 1 kHz on the MuJoCo exports of lkc3 and puma560_dd; our
plant integrates the Pinocchio model of the same file with RK4 (one step per
tick); MuJoCo integrates with its RK4 at the same 1-ms step. Best of 5.
Run: ``python benchmarks/bench_mujoco.py``.
"""

from __future__ import annotations


import numpy as np
from timing_util import best

from robosmc.controllers import ComputedTorque
from robosmc.models import bundled_path, from_mjcf
from robosmc.simulation import MujocoPlant, Plant, simulate
from robosmc.trajectories import Quintic, lkc_trajectory


def main() -> None:
    print(f"{'robot':12s} {'ours RK4 (sim-s/s)':>19s} {'MuJoCo RK4 (sim-s/s)':>21s} {'ratio':>6s}")
    for name in ("lkc3", "puma560_dd"):
        path = bundled_path("lkc3").with_name(f"mujoco_{name}.xml")
        arm = from_mjcf(path)
        traj = lkc_trajectory() if name == "lkc3" else Quintic(tuple(np.zeros(6)), tuple(np.full(6, 0.5)), 2.0)
        ctrl = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3)
        ours, theirs = Plant(arm), MujocoPlant(path, timestep=1e-3)
        t_ours = best(lambda: simulate(ours, ctrl, traj, duration=2.0))
        t_mj = best(lambda: simulate(theirs, ctrl, traj, duration=2.0))
        print(f"{name:12s} {2.0 / t_ours:19.1f} {2.0 / t_mj:21.1f} {t_mj / t_ours:6.2f}")


if __name__ == "__main__":
    main()
