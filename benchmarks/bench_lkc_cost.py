"""LKC's computation-cost claim, measured: the slow feedforward against the fast feedback, per evaluation.

Lee, Kwon & Choi count 132n multiplications for the feedforward (recursive
Newton-Euler) against 2n + 6 for the feedback τ_c, and conclude the feedback
may run "up to forty times" faster. Here, on the LKC arm (n = 3) and the
7-DOF Panda: the operation counts of our feedback
(``controllers.lkc.feedback_operations``, checked operation by operation in
tests/test_lkc.py), and the time per evaluation of

- the feedforward as the controller computes it at a slow tick
  (``LKCController._feedforward``: ``D̂(q_d)`` by Pinocchio's CRBA and
  ``τ_f = D̂ q̈_d + ĥ``), and Pinocchio's bare RNEA (the paper's algorithm);
- the fast feedback (``hybrid_feedback``: ``s``, ``u``, ``τ_c = D̂ u``);

best of 5 runs of 20,000 evaluations each, the ratio in the same run.

Run: ``python benchmarks/bench_lkc_cost.py``.
"""

from __future__ import annotations

import tempfile
import time

import numpy as np
import pinocchio as pin

from robosmc.controllers import LKCController
from robosmc.controllers.lkc import feedback_operations, hybrid_feedback
from robosmc.models import load
from robosmc.trajectories import Quintic, lkc_trajectory

CALLS = 20_000


def per_call(fn, calls: int = CALLS, repeat: int = 5) -> float:
    """Best over ``repeat`` runs of the mean time of one call (µs)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def measure(arm, traj) -> dict:
    ctrl = LKCController(arm, traj, fast_period=1e-3, slow_period=0.01, Kv=50.0, Kp=100.0, precompute=False)
    n = arm.n
    q, qd, qdd = traj.evaluate(0.3)
    data = arm.pin_model.createData()
    rng = np.random.default_rng(0)
    e, ed, ie = rng.standard_normal((3, n)) * 1e-3
    D = arm.mass_matrix(q)
    out = {
        "feedforward (CRBA + D q̈ + h)": per_call(lambda: ctrl._feedforward(30)),
        "Pinocchio RNEA alone": per_call(lambda: pin.rnea(arm.pin_model, data, q, qd, qdd)),
        "feedback (hybrid_feedback)": per_call(lambda: hybrid_feedback(e, ed, ie, ctrl.Kv, ctrl.Kp, 100.0, 20.0, 0.01,
                                                                       D, 1e-3)),
    }
    ops = feedback_operations(n)
    return {"n": n, "times_us": out, "feedback_operations": ops,
            "paper_counts": {"feedforward_mult": 132 * n, "feedback_mult": 2 * n + 6}}


def main() -> None:
    from robosmc.models.third_party import example_robot

    cases = {"lkc3": (load("lkc3"), lkc_trajectory())}
    panda = example_robot("panda", tempfile.mkdtemp(prefix="robosmc-bench-"))[0]
    q0 = np.array([0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8])
    cases["panda"] = (panda, Quintic(tuple(q0), tuple(q0 + 0.3), 1.5))
    for name, (arm, traj) in cases.items():
        r = measure(arm, traj)
        t = r["times_us"]
        ff, rnea, fb = t["feedforward (CRBA + D q̈ + h)"], t["Pinocchio RNEA alone"], t["feedback (hybrid_feedback)"]
        ops, pc = r["feedback_operations"], r["paper_counts"]
        print(f"{name} (n = {r['n']}): feedforward {ff:.2f} µs, RNEA alone {rnea:.2f} µs, feedback {fb:.2f} µs; "
              f"time ratio feedforward / feedback {ff / fb:.2f} (RNEA / feedback {rnea / fb:.2f})")
        print(f"  operations: our feedback {ops['multiplications']} mult, {ops['additions']} add, 1 div, 1 root; "
              f"the paper's {pc['feedback_mult']} mult against {pc['feedforward_mult']} for RNEA: count ratio "
              f"{pc['feedforward_mult'] / pc['feedback_mult']:.1f} (paper), "
              f"{pc['feedforward_mult'] / ops['multiplications']:.1f} (ours)")


if __name__ == "__main__":
    main()
