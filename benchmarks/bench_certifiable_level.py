"""S85 Fig. 5's certifiable level: the bisection over the 5% steps against the linear scan it replaced.

``s85_fig5.certifiable_level`` returns the largest declared ``links`` level (5% steps, up to 95%) that the
rigorous bounds accept. It used to design a controller at 5%, 10%, ... until the first refusal (up to 19
designs); it now bisects the same grid (5 designs). Both are timed here in the same run on the flagship's
three cases (puma560_dd at λ = 20 and 40, puma560 at 20), for the decoupled and the full design: the designs
each makes, the time, and whether the two answers agree (they must: a larger box only makes the bounds larger).

Run: ``python benchmarks/bench_certifiable_level.py``.
"""

from __future__ import annotations

import time

import numpy as np

from robosmc.controllers import SuctionController
from robosmc.experiments import s85_fig5 as fig5
from robosmc.models import load
from robosmc.trajectories import Quintic
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

CASES = [("puma560_dd", 20.0), ("puma560_dd", 40.0), ("puma560", 20.0)]


def linear_scan(robot: str, lam: float, structure) -> tuple[float, int]:
    """The replaced algorithm: 5%, 10%, ... until the first refusal; ``(level, designs)``."""
    model = load(robot)
    traj = Quintic(tuple(fig5.Q0), tuple(fig5.Q1), fig5.MOVE)
    geared = bool(np.any(model.armature > 0))
    best, designs = 0.0, 0
    for r in np.arange(0.05, 0.96, 0.05):
        designs += 1
        try:
            SuctionController(ModelUncertainty.links(model, float(r), armature=float(r) if geared else 0.0), traj,
                              bandwidth=lam, period=fig5.PERIOD, structure=structure,
                              horizon=fig5.MOVE + fig5.REST, sampling_delay=fig5.DELAY * fig5.PERIOD)
        except UncertaintyTooLarge:
            break
        best = float(round(r, 2))
    return best, designs


def bisection(robot: str, lam: float, structure) -> tuple[float, int]:
    """``certifiable_level`` itself, its designs counted."""
    count = [0]
    original = fig5.SuctionController

    def counted(*a, **k):
        count[0] += 1
        return original(*a, **k)

    fig5.SuctionController = counted
    try:
        return fig5.certifiable_level(robot, lam, structure), count[0]
    finally:
        fig5.SuctionController = original


def main() -> None:
    print("| case | design | level (scan) | level (bisection) | designs (scan) | designs (bisection) | "
          "time scan (s) | time bisection (s) |")
    print("|---|---|---|---|---|---|---|---|")
    totals = [0.0, 0.0]
    for robot, lam in CASES:
        for name, structure in (("decoupled", fig5.DECOUPLED), ("full", None)):
            t0 = time.perf_counter()
            a, na = linear_scan(robot, lam, structure)
            t1 = time.perf_counter()
            b, nb = bisection(robot, lam, structure)
            t2 = time.perf_counter()
            totals[0] += t1 - t0
            totals[1] += t2 - t1
            assert a == b, (robot, lam, name, a, b)
            print(f"| {robot} λ={lam:g} | {name} | {a} | {b} | {na} | {nb} | {t1 - t0:.1f} | {t2 - t1:.1f} |")
    print(f"\nall: scan {totals[0]:.1f} s, bisection {totals[1]:.1f} s, ratio {totals[0] / totals[1]:.2f}")


if __name__ == "__main__":
    main()
