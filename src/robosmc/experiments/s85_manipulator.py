"""Suction control of manipulators (S85 §3, Appendix): the certificate against simulation.

Two robots, each with a declared uncertainty (our choices, stated here and
in ``summary.json``):

- ``lkc3`` on the LKC trajectory (2 s, then 0.5 s at rest): every link's
  inertial parameters within ±15%, a payload of 0 to 0.05 kg at the tip
  (the nominal carries 0.025 kg), viscous friction up to 0.01 N·m·s/rad and
  Coulomb friction up to 0.02 N·m per joint, none of it in the model. The
  payload range is small because this light arm (0.78-kg links) is very
  sensitive to it: with 0.2 kg the set cannot be bounded at all (ρ(P) > 1).
- ``puma560_dd`` on a 1.5-s quintic motion of all six joints (then 0.5 s at
  rest): links within ±15%, a payload of 0 to 1 kg at the flange.

λ = 20 rad/s, 1 kHz, the torque held between samples, RK4 with one step
per tick. For each robot: three plants drawn inside the declared set (seeds
0, 1, 2) and one outside it (links ±60%, payload 3x the maximum), under

- suction, exact gains (Appendix), dynamic balance, rigorous bounds;
- suction, exact gains, static balance;
- suction, simplified gains (corrected (50)), dynamic balance;
- suction, exact gains, dynamic balance, the paper's first-order bounds
  (``L`` from ``R̂⁻¹``);
- for puma560_dd, the decoupled design: arm (1-3) and wrist (4-6) on the
  block-diagonal model, wrist at 2λ;
- computed torque at the same λ on the same nominal model (half payload),
  as the paper uses it (double pole at -λ) and with integral action
  (triple pole at -λ, like the integral sliding surface).

Also measured, without simulation: how often the simplified gains violate
the sliding condition (26) at random states outside the layers of plants
inside the set, against the exact gains (the paper says the simplified
ones are adequate in practice: here is the number).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import ComputedTorque, SuctionController
from ..design import appendix_conditions, predict_precision
from ..models import load
from ..plots import plot_boundary_layers, plot_tracking_errors
from ..simulation import Plant
from ..trajectories import Quintic, lkc_trajectory
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from .claims import compare, every, fact, some
from .common import write_summary
from .runs import RunSpec, run_specs

LAM, PERIOD, REST, SETTLE = 20.0, 1e-3, 0.5, 0.3
PUMA_TRAJ = Quintic((0.0, -0.6, 0.6, 0.0, 0.4, 0.0), (0.8, 0.0, -0.2, 1.2, -0.4, 1.5), 1.5)


def robots() -> dict:
    """The two declared robots: (uncertainty, trajectory, extra controllers)."""
    lkc, puma = load("lkc3"), load("puma560_dd")
    return {
        "lkc3": dict(unc=ModelUncertainty.links(lkc, 0.15, payload=0.05, viscous=0.01, coulomb=0.02),
                     traj=lkc_trajectory(), friction=True, decoupled=None),
        "puma560_dd": dict(unc=ModelUncertainty.links(puma, 0.15, payload=1.0), traj=PUMA_TRAJ, friction=False,
                           decoupled=[(0, 1, 2), (3, 4, 5)]),
    }


def outside(unc: ModelUncertainty) -> ModelUncertainty:
    """A wider set (links ±60%, payload 3x) whose draws lie outside ``unc``."""
    return ModelUncertainty.links(unc.base, np.minimum(4 * unc.declaration.inertia, 0.6), payload=3 * unc.payload,
                                  payload_offset=unc.payload_offset, viscous=unc.viscous, coulomb=unc.coulomb)


def controllers(unc, traj, decoupled) -> tuple[dict, dict]:
    """Every controller of the comparison by label, and the ones the declaration makes impossible (why)."""
    kw = dict(bandwidth=LAM, period=PERIOD, horizon=traj.duration + REST)
    specs = {
        "suction exact dynamic": dict(gains="exact", balance="dynamic"),
        "suction exact static": dict(gains="exact", balance="static"),
        "suction simplified dynamic": dict(gains="simplified", balance="dynamic"),
        "suction exact dynamic first-order": dict(gains="exact", balance="dynamic", bounds="first-order"),
    }
    if decoupled is not None:
        lam = np.array([LAM if i in decoupled[0] else 2 * LAM for i in range(unc.n)])
        specs["suction decoupled arm/wrist"] = dict(gains="exact", balance="dynamic", structure=decoupled,
                                                    bandwidth=lam)
    out, impossible = {}, {}
    for label, spec in specs.items():
        try:
            out[label] = SuctionController(unc, traj, **{**kw, **spec})
        except UncertaintyTooLarge as exc:
            impossible[label] = str(exc)
    out["computed torque"] = ComputedTorque(unc.nominal, traj, bandwidth=LAM, period=PERIOD)
    out["computed torque + integral"] = ComputedTorque(unc.nominal, traj, bandwidth=LAM, period=PERIOD,
                                                       integral=True)
    return out, impossible


def pointwise_violations(unc, traj, gains: str, *, states: int, seed: int) -> dict:
    """Fraction of joint-states outside their layers where (26) fails, over random plants and states."""
    ctrl = SuctionController(unc, traj, bandwidth=LAM, period=PERIOD, gains=gains, balance="dynamic")
    rng = np.random.default_rng(seed)
    n, ticks = unc.n, int(traj.duration / PERIOD)
    bad = total = 0
    for _ in range(states):
        true = unc.sample(rng)
        k = int(rng.integers(0, ticks))
        t = k * PERIOD
        q_d, qd_d, _ = traj.evaluate(t)
        ctrl.reset()
        _, bkd = ctrl.desired_gains(k, t)
        phi = bkd / LAM * rng.uniform(0.3, 3.0, n)
        ctrl.set_state(tick=k, thickness=phi, integral_error=rng.normal(0, 1, n) * phi / LAM**2)
        q = q_d + rng.normal(0, 1, n) * phi / LAM
        qd = qd_d + rng.normal(0, 1, n) * phi
        try:
            margin, out = ctrl.sliding_margins(true, t, q, qd)
        except UncertaintyTooLarge:
            continue
        if ctrl.signals()["certificate_void"][-1, 0]:
            continue
        total += int(out.sum())
        bad += int((margin[out] > 1e-9 * (1 + np.abs(margin[out]))).sum())
    return {"gains": gains, "joint_states_outside_layers": total, "violations": bad,
            "rate": bad / total if total else None}


def appendix_check(unc, traj, *, states: int, seed: int) -> dict:
    """(A7)-(A10) over random states on the motion and true robots drawn inside the declared set: the worst
    minor, determinants, and whether every true ``R⁻¹R̂`` was inside the design's bounds (compatible)."""
    rng = np.random.default_rng(seed)
    found = []
    for _ in range(states):
        q, qd, _ = traj.evaluate(float(rng.uniform(0, traj.duration)))
        found.append(appendix_conditions(unc, unc.sample(rng), q, qd))
    return {"states": len(found), "a7_smallest_minor": float(min(c.a7_minors.min() for c in found)),
            "a7_holds": all(c.a7 for c in found), "a8_smallest_det": min(c.a8_det for c in found),
            "a10_smallest_det": min(c.a10_det for c in found), "compatible": all(c.compatible for c in found),
            "a7_implies_a10": all(c.a10_det > 0 for c in found if c.a7 and c.compatible)}


def _suction_fields(ctrl, res) -> dict:
    """What a suction run adds to its entry: its modes, the layers and the certificate's velocity part."""
    sig, after = res.signals, res.t >= SETTLE
    return {"gain_mode": ctrl.gains, "balance_mode": ctrl.balance, "bounds_mode": ctrl.bounds,
            "max_s_over_Phi_after_settle": float(np.abs(sig["s_over_Phi"][after]).max()) if after.any() else None,
            "velocity_bound_violations": int(np.any(np.abs(res.ed[after]) > sig["velocity_bound"][after],
                                                    axis=1).sum()),
            "void_samples": int(sig["certificate_void"].sum())}


#: the runs of draw 0 that the figures show
SHOWN = ("suction exact dynamic", "computed torque", "computed torque + integral")


def _robot_specs(robot: str, spec: dict, draws: int, impossible: dict) -> list[RunSpec]:
    """Every controller on every plant of one robot (draws inside the set, one outside); saved: suction exact on
    every plant and draw 0's shown runs."""
    unc, traj = spec["unc"], spec["traj"]
    duration = round(traj.duration + REST, 9)
    plants = [(f"draw {i}", unc.sample(np.random.default_rng(i)), False) for i in range(draws)]
    plants.append(("outside the declared set", outside(unc).sample(np.random.default_rng(100)), True))
    specs = []
    for plant_label, true, violate in plants:
        k = 3 if violate else 0.8  # the plant's friction against the declared bound
        plant = Plant(true, viscous_friction=k * unc.viscous, coulomb_friction=k * unc.coulomb)
        ctrls, impossible[robot] = controllers(unc, traj, spec["decoupled"])
        for label, ctrl in ctrls.items():
            sliding = isinstance(ctrl, SuctionController)

            def fields(ctrl, res, plant_label=plant_label, sliding=sliding):
                return {"plant": plant_label, **(_suction_fields(ctrl, res) if sliding else {})}

            def params(ctrl, plant=plant, true=true, plant_label=plant_label):
                return {"controller": ctrl.describe(), "plant": plant.describe(),
                        "true_parameters": true.parameters().tolist(), "seed_or_label": plant_label}

            specs.append(RunSpec(
                f"{robot} | {plant_label} | {label}", lambda plant=plant: plant, lambda ctrl=ctrl: ctrl, traj,
                duration, dict(robot=robot, controller="suction" if sliding else "computed-torque",
                               law=ctrl.balance if sliding else None, settle_time=SETTLE,
                               outside_declared_bounds=violate, expect_violation=violate),
                params=params, extra=fields, simulation=dict(on_divergence="return"), model=unc.nominal,
                save=label == "suction exact dynamic" or (plant_label == "draw 0" and label in SHOWN)))
    return specs


def _claims(runs: list, pointwise: dict) -> dict:
    """The certificate inside and outside the declared set, the sliding condition, the comparisons."""
    inside = [r for r in runs if not r["expect_violation"]]
    suction_rig = [r for r in inside if r["controller"] == "suction" and r["bounds_mode"] == "rigorous"]
    outside_runs = [r for r in runs if r["expect_violation"] and r["controller"] == "suction"
                    and r["bounds_mode"] == "rigorous"]
    by_plant = {}
    for r in inside:
        by_plant.setdefault((r["robot"], r["plant"]), {})[r["name"].split(" | ")[-1]] = r
    def exits(r):
        return fact(r["bound_violations"] > 0 or r["layer_violations"] > 0,
                    f"{r['name']}: {r['bound_violations']} bound violations, {r['layer_violations']} layer exits",
                    bound_violations=r["bound_violations"], layer_violations=r["layer_violations"])

    def beats(g, other):
        return compare(max(g["suction exact dynamic"]["max_error"]), "<", max(g[other]["max_error"]),
                       what=f"{g['suction exact dynamic']['name']}: suction vs {other} max |e| (rad)")

    robots = sorted({r["robot"] for r in outside_runs})
    return {
        "certificate_holds_inside_declared_set": every(
            (fact(r["bound_violations"] == 0 and r["layer_violations"] == 0 and not r["diverged"],
                  f"{r['name']}: {r['bound_violations']} bound violations, {r['layer_violations']} layer exits, "
                  f"diverged {r['diverged']}") for r in suction_rig), what="rigorous suction runs inside the set"),
        # per robot: each robot's plants outside the set show the certificate failing (not one robot for both)
        "certificate_fails_outside_declared_set": every(
            (some((exits(r) for r in outside_runs if r["robot"] == rb), what=f"{rb}: plants outside the set")
             for rb in robots), what="robots with a plant outside the set"),
        "exact_gains_never_violate_sliding_condition": every(
            (fact(p["exact"]["joint_states_outside_layers"] > 0 and p["exact"]["violations"] == 0,
                  f"{rb}: {p['exact']['violations']} violations in {p['exact']['joint_states_outside_layers']} "
                  "joint-states outside their layers")
             for rb, p in pointwise.items()), what="robots, exact gains"),
        "suction_beats_computed_torque_on_every_plant": every(
            (beats(g, "computed torque") for g in by_plant.values()), what="plants inside the set"),
        "suction_beats_integral_computed_torque_on_every_plant": every(
            (beats(g, "computed torque + integral") for g in by_plant.values()), what="plants inside the set"),
    }


def run(out: Path, *, draws: int = 3, states: int = 400) -> Path:
    """Run every case, write ``out/summary.json`` and the figures; return the summary path."""
    out = Path(out)
    runs, figures, pointwise, predictions, impossible, appendix = [], [], {}, {}, {}, {}
    for robot, spec in robots().items():
        unc, traj = spec["unc"], spec["traj"]
        pred = predict_precision(unc, traj, bandwidth=LAM, period=PERIOD, duration=round(traj.duration + REST, 9))
        predictions[robot] = {"max_error_bound": pred.max_error_bound.tolist(), "summary": pred.summary()}
        done = run_specs(_robot_specs(robot, spec, draws, impossible), out)
        runs += [r.entry for r in done]
        shown = {label: r.result for r in done for label in SHOWN if r.name == f"{robot} | draw 0 | {label}"}
        tag = robot.replace("_", "-")
        plot_tracking_errors(shown, out / f"{tag}_errors.png",
                             title=f"{robot}: errors, draw 0 (dashed: suction certificate Φ/λ)")
        plot_boundary_layers(shown["suction exact dynamic"], out / f"{tag}_layers.png",
                             title=f"{robot}, suction exact dynamic, draw 0")
        figures += [f"{tag}_errors.png", f"{tag}_layers.png"]
        pointwise[robot] = {g: pointwise_violations(unc, traj, g, states=states, seed=7) for g in ("exact",
                                                                                                   "simplified")}
        appendix[robot] = appendix_check(unc, traj, states=states, seed=11)
    table = [{"robot": r["robot"], "plant": r["plant"], "controller": r["name"].split(" | ")[-1],
              "max_error": max(r["max_error"]), "rms_error": float(np.sqrt(np.mean(np.square(r["rms_error"])))),
              "chattering": r["chattering"],
              "certificate": max(r["predicted_bound"]) if r["predicted_bound"] else None}
             for r in runs]
    claims = {**_claims(runs, pointwise), "appendix_conditions_hold_inside_declared_set": every(
        (fact(a["a7_holds"] and a["a8_smallest_det"] > 0 and a["a10_smallest_det"] > 0 and a["compatible"],
              f"{rb}: {a['states']} states, smallest (A7) minor {a['a7_smallest_minor']:.3g}, det R_hat "
              f"{a['a8_smallest_det']:.3g}, det(R^-1 R_hat) {a['a10_smallest_det']:.3g}, compatible "
              f"{a['compatible']}")
         for rb, a in appendix.items()), what="robots")}
    return write_summary(out, "s85-manipulator", runs, claims, fields=dict(
        appendix_conditions=appendix, run_name_parts=["robot", "plant", "controller"],
        pointwise_sliding_condition=pointwise, not_admissible=impossible, comparison_table=table,
        predicted_precision=predictions, figures=figures,
        settings={"bandwidth": LAM, "period": PERIOD, "settle_time": SETTLE, "draws": draws}))
