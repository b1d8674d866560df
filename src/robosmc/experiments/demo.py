"""The demo: PD against computed torque on the LKC arm with an unknown payload.

docs/theory.md §4's arm and 2-s cycloidal trajectory; the plant's masses,
lengths (and so centres of mass) and inertias are 1.01 x the model's and it
carries a 0.5 kg point mass at the tip, unknown to the controllers. All
controllers run at 1 kHz with the same bandwidth λ = 20 rad/s (our choice:
well inside the sampling limit λ < ν_s / 4 = 250 rad/s, and the value at
which the payload's effect is plain to see). A fourth run, computed torque
on the exact plant, is the reference: what the baselines would do if the
model were right.

Claims checked (computed from the runs):

- ``computed_torque_exact_model_precise``: with the exact model computed
  torque tracks within 1 mrad on every joint (its error is then only the
  sampling error of a 1 kHz loop);
- ``model_error_degrades_computed_torque``: with the payload and 1% errors
  its worst joint error is more than 10x larger;
- ``integral_action_reduces_final_error``: computed torque with integral
  action ends (last 0.3 s, arm at rest) closer than without.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import PD, ComputedTorque
from ..models import Perturbation, load
from ..plots import plot_error_norm, plot_torques, plot_tracking_errors
from ..simulation import Plant
from ..trajectories import lkc_trajectory
from .claims import compare
from .common import write_summary
from .runs import RunSpec, run_specs

BANDWIDTH = 20.0  # rad/s
PERIOD = 1e-3  # s
DURATION = 2.5  # s: the 2-s motion and 0.5 s at rest
PAYLOAD = 0.5  # kg
SETTLE = 0.2  # s


def run(out: Path) -> Path:
    """Run the demo, write ``out/summary.json`` and the PNG figures; return the summary path."""
    out = Path(out)
    arm = load("lkc3")
    traj = lkc_trajectory()
    pert = Perturbation.uniform(arm.n, mass=1.01, com=1.01, inertia=1.01, length=1.01, payload=PAYLOAD)
    true = pert.apply(arm, name="lkc3 (1% errors, 0.5 kg payload)")
    cases = {  # label: (controller, true model, its perturbation)
        "PD + gravity": (lambda: PD(arm, traj, bandwidth=BANDWIDTH, period=PERIOD), true, pert),
        "computed torque": (lambda: ComputedTorque(arm, traj, bandwidth=BANDWIDTH, period=PERIOD), true, pert),
        "computed torque + integral": (
            lambda: ComputedTorque(arm, traj, bandwidth=BANDWIDTH, period=PERIOD, integral=True), true, pert),
        "computed torque, exact model": (
            lambda: ComputedTorque(arm, traj, bandwidth=BANDWIDTH,
                                   period=PERIOD), arm, Perturbation.uniform(arm.n)),
    }
    specs = [RunSpec(label, lambda m=model: Plant(m), make, traj, DURATION,
                     dict(robot="lkc3", controller=(PD if label.startswith("PD") else ComputedTorque).name,
                          settle_time=SETTLE, payload=p.payload),
                     params=lambda ctrl, p=p: {"perturbation": p.to_dict(), "bandwidth": BANDWIDTH,
                                               "trajectory": "lkc"},
                     simulation=dict(substeps=1), model=arm)
             for label, (make, model, p) in cases.items()]
    done = run_specs(specs, out)
    results = {run.name: run.result for run in done}
    runs = [run.entry for run in done]
    by = {r["name"]: r for r in runs}
    rest = results["computed torque"].t >= DURATION - 0.3

    def final(label):
        return float(np.abs(results[label].e[rest]).max())

    exact, modelled = (max(by[name]["max_error"]) for name in ("computed torque, exact model", "computed torque"))
    claims = {
        "computed_torque_exact_model_precise": compare(exact, "<", 1e-3, what="exact model: max |e| (rad) "
                                                                              "vs 1 mrad"),
        "model_error_degrades_computed_torque": compare(
            modelled, ">", exact, margin=10.0, what="max |e|, model errors vs exact model (rad)"),
        "integral_action_reduces_final_error": compare(
            final("computed torque + integral"), "<", final("computed torque"), margin=1.5,
            what="max |e| of the last 0.3 s, with vs without integral action (rad)"),
    }
    plot_tracking_errors(results, out / "errors.png",
                         title=f"LKC arm, 0.5 kg unknown payload, λ = {BANDWIDTH:g} rad/s, 1 kHz")
    plot_torques(results, out / "torques.png", title="Commanded torque")
    plot_error_norm(results, out / "error_norm.png")
    return write_summary(out, "demo", runs, claims, fields=dict(bandwidth=BANDWIDTH, period=PERIOD,
                         final_error={k: final(k) for k in results}))
