"""Where a suction step's time goes on the Panda: cProfile of the closed loop, then each piece timed alone.

The profile (``cProfile``, sorted by own time) names the functions; since
the profiler's own cost per Python call inflates small functions, each
piece is then timed alone with ``timeit`` on the state of tick 300 of a
real run (best of 5 x 10,000 calls). Run:
``python benchmarks/profile_suction.py [--gains exact|simplified]``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import timeit

import numpy as np
from bench_controllers import panda

from robosmc.controllers import SuctionController
from robosmc.design import suction_core as core
from robosmc.design.bounds import JacobianWorkspace, closed_loop, regressor_and_jacobians
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic
from robosmc.uncertainty import ModelUncertainty


def us(f, n: int = 10000) -> float:
    return min(timeit.repeat(f, number=n, repeat=5)) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", default="exact", choices=("exact", "simplified"))
    args = ap.parse_args()
    p = panda()
    if p is None:
        raise SystemExit("pip install -e '.[bench]' (example-robot-data) for the Panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    traj = Quintic(tuple(q0), tuple(q0 + 0.4), 1.0)
    unc = ModelUncertainty.links(p, 0.1, payload=0.1)
    c = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, gains=args.gains, balance="dynamic")
    plant = Plant(unc.sample(np.random.default_rng(0)))
    simulate(plant, c, traj, duration=1.0)  # warm
    pr = cProfile.Profile()
    pr.enable()
    simulate(plant, c, traj, duration=1.0)
    pr.disable()
    pstats.Stats(pr).sort_stats("tottime").print_stats(12)

    c.reset()
    q, qd, _ = traj.evaluate(0.3)
    q, qd = q + 1e-3, qd + 1e-3
    for k in range(300):
        c.advance(k * 1e-3, q, qd)

    def step():
        c.tick = 300  # the record grows by a row each call (it doubles when full, as in a long run)
        c.advance(300 * 1e-3, q, qd)

    print(f"whole step ({args.gains}): {us(step, 5000):.2f} us")
    M, h = p.M(q), p.h(q, qd)
    friction = c.uncertainty.friction
    st = c.state
    pieces = {"M (CRBA)": lambda: p.M(q),
              "h (NLE; the exact tick takes it from its workspace's rnea)": lambda: p.h(q, qd),
              "desired rows off the tick grid (on the grid: the table's row)": lambda: (
                  setattr(c, "tick", 300), c._offgrid_rows(0.3 + 1e-4, st)),
              "compensated friction (as a NumPy call; inside the compiled tick now)":
                  lambda: friction.torque(qd) if friction.active else None}
    if args.gains == "exact":
        U = c.uncertainty
        ws = JacobianWorkspace(U.nominal, [j + 1 for j in sorted(set(U.spatial[0].tolist()))])
        bounds = closed_loop(U, q, qd, 0.3, M=M)
        pieces.update({
            "rnea and world Jacobian (Pinocchio; the tick reads motions and local Jacobians from its workspace)":
                lambda: ws.update(q, qd),
            "regressor and 7 local Jacobians, as getJointJacobian gives them (the reference route, off the path)":
                lambda: regressor_and_jacobians(U, q, qd, range(U.n)),
            "torque bound d_max (as a NumPy call; inside the compiled tick now)":
                lambda: U.torque_bound(q, qd, 0.3),
            "the rigorous tick (compiled: bounds from the Jacobians, law, record)": lambda: core.rigorous_tick(
                q, qd, M, ws.update(q, qd), np.zeros(U.n), 300, 300, st),
            "the law and record from given bounds (compiled bounded_tick)": lambda: core.bounded_tick(
                q, qd, M, h, bounds.Q, bounds.dh, bounds.beta_range, 300, 300, 0.0, st)})
    else:
        pieces["the simplified tick (compiled)"] = lambda: core.simplified_tick(q, qd, M, h, 300, 300, st)
    for name, f in pieces.items():
        print(f"  {name}: {us(f):.2f} us")


if __name__ == "__main__":
    main()
