"""The precision certificate on several arms, two plant engines, many plants inside (and outside) the set.

For each arm (the bundled lkc3 and puma560_dd, and the Franka Panda, UR5,
UR10, xArm7 and Unitree Z1 of ``example-robot-data``): a standard declaration (every link's parameters
within ±5% and a payload interval at the tip), or, where the rigorous
bounds refuse it, the largest certifiable declaration
(:func:`robosmc.design.largest_certifiable`). One suction controller
(exact gains, dynamic balance, λ = 20 rad/s, 1 kHz) is designed per arm and
run on seeded plants drawn inside the declared set: the two extreme
vertices (every link at ``1 - r`` and no payload; every link at ``1 + r``
and the full payload), then uniform draws, in the Pinocchio plant and in
MuJoCo (the same perturbation applied to the file's bodies, the payload on
the same tip body). One plant outside the set (3x its bounds) per arm and
engine shows the certificate failing. Per arm, ``friction_stiffness``:
the largest ``h (b̂_j + F̂_c,j / v_s) / R_jj`` at the home pose, the sampled
gain of the file's friction (and of its compensation) on the lightest
joint; above RK4's 2.7 neither the plant's integration at one step per tick
nor the held compensation resolves it, which the certificate's
continuous-time argument does not cover (the xArm7's and Z1's wrists).
Per run: the certificate's
violations, what the plant has that the controller was not told, and the
tightness (the measured error over the certificate, per joint, after the
transient).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import SuctionController
from ..design import largest_certifiable
from ..models import Perturbation, bundled_path, from_mjcf
from ..models.third_party import example_robot
from ..plots import plot_tightness, plot_tracking_errors
from ..simulation import MujocoPlant, Plant, simulate
from ..trajectories import Quintic, lkc_trajectory
from ..uncertainty import ModelUncertainty
from .common import run_entry, write_summary
from .run import certificate_fields

LAM, PERIOD, SETTLE, LINKS = 20.0, 1e-3, 0.3, 0.05
# home poses: joint 3 of puma560_dd ends its range at 0.785 rad; the Panda kept away from q2 = 0
HOME = {"puma560_dd": [0.0, -0.6, 0.3, 0.0, 0.4, 0.0], "panda": [0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8],
        "ur5": [0.0, -1.2, 1.2, -1.5, -1.5, 0.0], "ur10": [0.0, -1.2, 1.2, -1.5, -1.5, 0.0],
        "xarm7": [0.0, -0.5, 0.0, 1.0, 0.0, 1.2, 0.0], "z1": [0.0, 1.0, -1.2, 0.0, 0.3, 0.0]}
PAYLOAD = {"lkc3": 0.05, "puma560_dd": 1.0, "panda": 0.5, "ur5": 0.5, "ur10": 1.0, "xarm7": 0.3, "z1": 0.2}


def arm(name: str, out: Path):
    """The arm's model, its MuJoCo file, and its motion (a quintic of every joint by 0.3 rad; LKC's own)."""
    if name in ("lkc3", "puma560_dd"):
        path = bundled_path(name).with_name(f"mujoco_{name}.xml")
        model = from_mjcf(path)
    else:
        model, path = example_robot(name, out / "models")
    if name == "lkc3":
        return model, path, lkc_trajectory()
    q0 = np.array(HOME[name])
    return model, path, Quintic(tuple(q0), tuple(q0 + 0.3), 1.5)


def plants(unc: ModelUncertainty, count: int, seed: int) -> list[tuple[str, Perturbation, float, bool]]:
    """``(label, link perturbation, payload, outside)``: the two extreme vertices, uniform draws, one outside."""
    n, r, m = unc.n, unc.declaration.inertia, unc.payload
    out = [("vertex -", Perturbation.uniform(n, mass=1 - r, inertia=1 - r), 0.0, False),
           ("vertex +", Perturbation.uniform(n, mass=1 + r, inertia=1 + r), m, False)]
    rng = np.random.default_rng(seed)
    for k in range(max(count - 2, 0)):
        f = 1 + r * rng.uniform(-1, 1, n)
        out.append((f"draw {k}", Perturbation.uniform(n, mass=f, inertia=f), m * rng.uniform(0, 1), False))
    f = 1 + np.minimum(3 * r, 0.6) * rng.choice([-1.0, 1.0], n)
    out.append(("outside (3x)", Perturbation.uniform(n, mass=f, inertia=f), 3 * m, True))
    return out[: count] + out[-1:]


def declaration(model, traj, name: str) -> tuple[ModelUncertainty, dict | None]:
    """The standard declaration, or the largest certifiable one where the standard is refused (and why)."""
    unc = ModelUncertainty.links(model, LINKS, payload=PAYLOAD[name])
    refusal = largest_certifiable(unc, traj, period=PERIOD, bandwidth=LAM)
    if refusal is None:
        return unc, None
    return unc.scaled(refusal.largest_scale), refusal.to_dict()


def _plant(engine: str, model, path, pert: Perturbation, payload: float):
    if engine == "pinocchio":
        p = Perturbation(pert.mass, pert.com, pert.inertia, pert.length, payload, pert.payload_offset)
        return Plant.from_file(p.apply(model))  # the file's friction, as the MuJoCo plant has it
    return MujocoPlant(path, timestep=PERIOD, perturbation=pert, payload=payload, tip_body=model.tip_frame)


def tightness(entry: dict) -> list[float] | None:
    """Per joint, the largest error after the transient over the certificate's largest value."""
    b = entry["predicted_bound"]
    return None if not b else [e / c for e, c in zip(entry["max_error_after_settle"], b)]


def _arm_runs(name: str, out: Path, count: int, engines) -> tuple[list, dict, dict]:
    model, path, traj = arm(name, out)
    unc, refusal = declaration(model, traj, name)
    ctrl = SuctionController(unc, traj, bandwidth=LAM, period=PERIOD, horizon=traj.duration + 0.5)
    runs, worst = [], {}
    for engine in engines:
        for label, pert, payload, outside in plants(unc, count, seed=11):
            plant = _plant(engine, model, path, pert, payload)
            res = simulate(plant, ctrl, traj, duration=round(traj.duration + 0.5, 9), on_divergence="return")
            e = run_entry(f"{name} | {engine} | {label}", res, robot=name, controller="suction", law="dynamic",
                          params={"engine": engine, "plant": label, "payload": payload,
                                  "links": list(pert.mass), "declaration": unc.describe()},
                          settle_time=SETTLE, payload=payload, outside_declared_bounds=outside,
                          expect_violation=outside)
            e.update(certificate_fields(plant, ctrl, e["predicted_bound"]))
            e["tightness"] = tightness(e)
            e["engine"] = engine
            runs.append(e)
            if not outside and e["tightness"] and max(e["tightness"]) >= worst.get("ratio", -1):
                worst = {"ratio": max(e["tightness"]), "result": res, "label": e["name"]}
    return runs, worst, {"refused_standard": refusal, "declaration": unc.describe(),
                         "friction_stiffness": friction_stiffness(model, traj, PERIOD)}


def clean(r: dict) -> bool:
    """A test of the certificate: nothing undeclared, torque limits aside while they are never reached."""
    return all(u["kind"] == "saturation" and r["saturated_ticks"] == 0 for u in r["undeclared"])


STIFF = 2.7  # RK4's stability bound on the negative real axis (2.785), rounded down


def friction_stiffness(model, traj, period: float) -> float:
    """``max_j h (b̂_j + F̂_c,j / v_s) / R_jj`` at the motion's start (v_s = 0.01 rad/s, the compensating law's)."""
    R = np.diag(model.mass_matrix(traj.position(0.0)))
    return float(np.max(period * (model.viscous_friction + model.coulomb_friction / 0.01) / R))


def _claims(runs: list, arms: dict) -> dict:
    """In-box runs without undeclared effects: no violation; outside: detected; every selection non-empty."""
    inside = [r for r in runs if not r["outside_declared_bounds"] and clean(r)]
    resolved = [r for r in inside if arms[r["robot"]]["friction_stiffness"] <= STIFF]
    outside = [r for r in runs if r["outside_declared_bounds"]]
    return {
        "zero_violations_inside_declared_set": bool(inside) and all(
            r["bound_violations"] == 0 and r["layer_violations"] == 0 and not r["diverged"] for r in inside),
        "zero_violations_inside_where_the_sampling_resolves_the_friction": bool(resolved) and all(
            r["bound_violations"] == 0 and r["layer_violations"] == 0 and not r["diverged"] for r in resolved),
        "violations_detected_outside_declared_set": bool(outside) and any(
            r["bound_violations"] > 0 or r["layer_violations"] > 0 or r["diverged"] for r in outside),
        "every_arm_certifies_the_standard_declaration": all(a["refused_standard"] is None for a in arms.values()),
    }


def run(out: Path, *, arms=("lkc3", "puma560_dd", "panda", "ur5", "ur10", "xarm7", "z1"), count: int = 8,
        engines=("pinocchio", "mujoco")) -> Path:
    """Every arm and engine; ``out/summary.json``, the tightness and worst-plant figures, report.md."""
    out = Path(out)
    runs, info, worst = [], {}, {}
    for name in arms:
        arm_runs, worst[name], info[name] = _arm_runs(name, out, count, engines)
        runs += arm_runs
    tight = {}
    for name in arms:
        ratios = np.array([r["tightness"] for r in runs if r["robot"] == name and r["tightness"]
                           and not r["outside_declared_bounds"] and clean(r)])
        tight[name] = None if ratios.size == 0 else {
            "worst_per_joint": ratios.max(axis=0).tolist(), "median_per_joint": np.median(ratios, axis=0).tolist(),
            "worst": float(ratios.max()), "plants": int(ratios.shape[0])}
    plot_tightness(tight, out / "tightness.png")
    for name, w in worst.items():
        if w:
            plot_tracking_errors({w["label"]: w["result"]}, out / f"{name}_worst.png",
                                 title=f"{name}: the tightest in-box plant (dashed: certificate)")
    return write_summary(out, "certificates", runs, _claims(runs, info), fields=dict(
        arms=info, tightness=tight, settings={"bandwidth": LAM, "period": PERIOD, "links": LINKS,
                                              "payload": PAYLOAD, "plants_per_engine": count},
        figures=["tightness.png"] + [f"{n}_worst.png" for n in arms if worst[n]]))
