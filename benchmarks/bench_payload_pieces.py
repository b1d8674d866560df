"""A payload in pieces (docs/theory.md §3.2): what the bounds gain and what a tick costs, per number of pieces.

SO-100 (``example-robot-data``), links ±10% and 0-0.5 kg at the tip, on the quintic of
``bench_precision_search.py``: the largest Remark 1 Perron root of ``β_i Δ_ij G_j`` over 7 states of the motion
(Remark 2's ρ is 1.1 times it) and joint 5's ``dh`` at its end, for 1, 2, 4, 8 and 16 pieces. Then the
exact controller's step on ``reproduce certificates``' declaration (links ±5%, 0-0.2 kg, λ = 20 rad/s, 1 kHz):
whole (the compiled Jacobian tick, the baseline, timed in the same run) against 8 pieces (the compiled tick,
``suction_core.pieces_at_state``), the same with ``closed_loop`` in Python at the state (what the tick of pieces
was before it was compiled) and 8 pieces with the simplified gains (the pieces' table, compiled tick).

    python benchmarks/bench_payload_pieces.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from bench_precision_search import scenario

from robosmc.controllers import SuctionController
from robosmc.design import desired_gain
from robosmc.experiments import certificates as C
from robosmc.experiments.build import build_robot, build_trajectory, build_uncertainty
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge


def roots() -> None:
    sc = scenario("so100")
    model = build_robot(sc["robot"], sc["plant"])
    traj = build_trajectory(sc["trajectory"], model)
    whole = build_uncertainty(sc["controllers"][0]["uncertainty"], model)
    q, qd, qdd = traj.evaluate(0.0)
    desired_gain(whole, q, qd, qdd, 0.0, np.full(whole.n, 0.1))  # warm: the compiled functions' first calls
    print("pieces | largest Remark 1 root | joint 5 dh at the end (rad/s^2) | ms per state")
    for k in (1, 2, 4, 8, 16):
        unc = whole.in_pieces(k) if k > 1 else whole
        t0, worst = time.perf_counter(), 0.0
        try:
            for t in np.linspace(0.0, traj.duration, 7):
                q, qd, qdd = traj.evaluate(t)
                _, g, rho = desired_gain(unc, q, qd, qdd, t, np.full(unc.n, 0.1))
                worst = max(worst, rho)
        except UncertaintyTooLarge as exc:
            print(f"{k} | refused: {str(exc)[:100]}")
            continue
        print(f"{k} | {worst:.3f} | {g.dh[4]:.1f} | {(time.perf_counter() - t0) / 7 * 1e3:.1f}")


def step_us(ctrl, traj, ticks: int = 500) -> float:
    q, qd, _ = traj.evaluate(0.3)
    for i in range(50):  # warm: first calls, the record's first rows
        ctrl.advance(i * 1e-3, q + 1e-3, qd)
    t0 = time.perf_counter()
    for i in range(50, 50 + ticks):
        ctrl.advance(i * 1e-3, q + 1e-3, qd)
    return (time.perf_counter() - t0) / ticks * 1e6


def ticks() -> None:
    model, _, traj = C.arm("so100", Path(tempfile.mkdtemp()))
    whole = ModelUncertainty.links(model, 0.05, payload=0.2)
    base, eight = None, whole.in_pieces(8)
    for label, unc, gains, compiled in (("whole, exact (baseline)", whole, "exact", True),
                                        ("8 pieces, exact, compiled", eight, "exact", True),
                                        ("8 pieces, exact, closed_loop in Python", eight, "exact", False),
                                        ("8 pieces, simplified", eight, "simplified", True)):
        ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, horizon=traj.duration + 0.5, gains=gains)
        if not compiled:
            ctrl._gains.jacobians = False  # the tick takes closed_loop at the state (formed R_d, NumPy)
        us = step_us(ctrl, traj)
        base = us if base is None else base
        print(f"{label}: {us:.0f} us a step ({us / base:.2f}x the baseline)")


if __name__ == "__main__":
    roots()
    ticks()
