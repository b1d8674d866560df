"""What a Cartesian motion adds to a scenario's start (issue 30: IK and time scaling < 1 s).

For the Panda and the UR5 (``example-robot-data``), the pick-and-place path of ``robosmc reproduce tool-tube``
(six straight lines of the tip frame): the time to build it with the given durations (Pink's IK and the
spline), and with TOPP-RA's timing (IK, TOPP-RA, the smoothing and the limits' check), each the best of
``--repeat``, beside the baseline measured in the same run: building the suction controller of that
reproduction on the same motion (its gain table), which every scenario start pays anyway. The tube along a
whole run (``tool_tube`` on the 4,001 ticks of one fixed-box run) is timed too.

Run: ``python benchmarks/bench_cartesian.py [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robosmc.cartesian import cartesian_trajectory
from robosmc.controllers import SuctionController
from robosmc.design.tool_tip import ToolFrame
from robosmc.experiments import tool_tube_study as study
from robosmc.models.third_party import HOME, example_robot
from robosmc.simulation import simulate
from robosmc.simulation.tool_tube import tool_tube
from robosmc.uncertainty import ModelUncertainty


def best(f, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def main(repeat: int) -> None:
    print("| arm | given durations (s) | TOPP-RA (s) | suction's table, the baseline (s) | ratios | tube of a run "
          "(s) |")
    print("|---|---|---|---|---|---|")
    for arm in ("panda", "ur5"):
        model = example_robot(arm)[0]
        points, _ = study.path(model)
        given, traj = best(lambda: cartesian_trajectory(model, HOME[arm], points, durations=study.DURATIONS),
                           repeat)
        optimal, _ = best(lambda: cartesian_trajectory(model, HOME[arm], points, time_scaling="toppra",
                                                       acceleration_limits=np.full(model.n, 5.0)), repeat)
        unc = ModelUncertainty.links(model, study.LINKS, payload=study.PAYLOAD)
        base, ctrl = best(lambda: SuctionController(unc, traj, bandwidth=study.LAM, period=study.PERIOD,
                                                    horizon=study.DURATION, surface="plain"), repeat)
        plant, own = study._plant("pinocchio", model, None, np.ones(model.n), 0.3, 1.0, study.PERIOD)
        res = simulate(plant, ctrl, traj, duration=study.DURATION)
        tube, _ = best(lambda: tool_tube(res, ToolFrame(model), plant_tool=own), repeat)
        print(f"| {arm} | {given:.3f} | {optimal:.3f} | {base:.3f} | {given / base:.2f}, {optimal / base:.2f} | "
              f"{tube:.3f} |")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    main(p.parse_args().repeat)
