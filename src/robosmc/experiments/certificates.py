"""The precision certificate on several arms, two plant engines, every vertex of the declared box.

For each arm (the bundled lkc3 and puma560_dd, and every arm of
:data:`robosmc.models.third_party.ROBOTS`, the fixed-base arms of
``example-robot-data``: the Franka Panda, UR5, UR10, xArm7, Unitree Z1,
Kinova Jaco 2, UR3, the ASR 2-DOF arm, SO-100, SO-101 and finger_edu): a standard
declaration (every link's parameters within ±5% and a payload interval at
the tip; the file's friction modelled, ±25%), or, where the rigorous bounds
refuse it, the largest certifiable declaration
(:func:`robosmc.design.largest_certifiable`). One suction controller (the
paper's surface ``s = ė + λe``, exact gains, dynamic balance, λ = 20 rad/s,
1 kHz, the hold covered) is designed per arm and run on every vertex of the
declared box (``2^(n+1)`` plants: 1,448 over the thirteen arms, the file's
friction at ``1 ± 25%`` alternately in the Pinocchio plant) and seeded
uniform draws, in the Pinocchio plant and in MuJoCo (the same perturbation
applied to the file's bodies, the payload on the same tip body, the file's
own friction; MuJoCo's time step the largest that resolves the file for the
controller, :func:`~robosmc.simulation.resolving_timestep`, ``mujoco_timestep``
per arm). One plant outside the set (3x its bounds) per arm and
engine shows the certificate failing. The integral surface (37) runs on
the two extreme vertices for contrast: its error filter ``p/(p+λ)²`` has
no DC gain, so a certificate from ``|s| <= Φ`` alone cannot be tight on a
smooth motion (docs/theory.md §2.3).

Adversarial disturbances, in the set (``adversarial_runs``): the same
declaration with a disturbance bound ``D`` declared (2% of each joint's
peak nominal torque on the motion, at least 1 mN·m), its own controller,
on the two extreme vertices in both engines, each with a disturbance at
that bound that jumps (square waves of 1 and 10 Hz, a phase per joint) or
works with or against the loop (``±D sgn(s)``, ``s = ė + λe``). They are
inside the declared set: the claims ask that each is certified on at least
99% of its ticks with no violation at a certified tick, and their
tightness is reported beside the others' (``tightness_adversarial``).

The Pinocchio plant is integrated as
:func:`~robosmc.simulation.resolving_integration` finds for the arm's
stiffest plant (the file's friction at 1.25x): RK4 at one step per tick
where that resolves it, SciPy's LSODA where the smoothed Coulomb law is
too stiff for RK4 near rest (the xArm7's and Z1's wrists); per arm,
``pinocchio_integration``. Every run's own integration is checked again
by :func:`~robosmc.simulation.undeclared` (kind ``integration``): a run it
flags tests nothing and is counted apart. Per run: the certificate's
violations, what the plant has that the controller was not told, and the
tightness ``max_t |e_j(t)| / B_j(t)`` after the transient.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from ..controllers import SuctionController
from ..design import largest_certifiable
from ..models import Perturbation, bundled_path, from_mjcf
from ..models.third_party import HOME as ARM_HOME, example_robot
from ..plots import plot_tightness, plot_tracking_errors
from ..simulation import (MujocoPlant, Plant, SimulationResult, certified_ticks, resolving_integration,
                          resolving_timestep, simulate)
from ..trajectories import Quintic, lkc_trajectory
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from .claims import compare, every, fact, some
from .common import run_entry, save_results, write_summary
from .executor import resumed_parts
from .run import certificate_fields

LAM, PERIOD, SETTLE, LINKS = 20.0, 1e-3, 0.3, 0.05
ARMS = ("lkc3", "puma560_dd", "panda", "ur5", "ur10", "xarm7", "z1", "kinova", "ur3", "asr_twodof", "so100",
        "so101", "finger_edu", "talos_arm")
TARGET = 0.3  # the tightness target: the worst in-box plant reaches 30% of the certificate on every joint
TARGET_ARMS = ("lkc3", "puma560_dd", "panda")
# home poses: joint 3 of puma560_dd ends its range at 0.785 rad; the Panda kept away from q2 = 0
HOME = {"puma560_dd": [0.0, -0.6, 0.3, 0.0, 0.4, 0.0], **ARM_HOME}
# (kg) the light arms' (0.3-1.1 kg of links): what they lift, 0.1-0.2 kg; the ASR arm's links weigh 1.1 kg
PAYLOAD = {"lkc3": 0.05, "puma560_dd": 1.0, "panda": 0.5, "ur5": 0.5, "ur10": 1.0, "xarm7": 0.3, "z1": 0.2,
           "kinova": 0.3, "ur3": 0.5, "asr_twodof": 0.5, "so100": 0.2, "so101": 0.2, "finger_edu": 0.1,
           "talos_arm": 0.5}
#: the adversarial runs' disturbance bound: this share of each joint's peak nominal torque, at least FLOOR (N·m)
DISTURBANCE, FLOOR = 0.02, 1e-3
DISTURBANCES = ("square 1 Hz", "square 10 Hz", "+D sgn(s)", "-D sgn(s)")
SHARE = 0.99  # the share of its ticks an in-box adversarial run must have certified (issue 25)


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


def plants(unc: ModelUncertainty, draws: int, seed: int, *, vertices: bool = True) -> list[tuple]:
    """``(label, link perturbation, payload, friction factor, outside)`` of every plant of one arm.

    ``vertices``: every vertex of the declared box (each link's factor at
    ``1 ± r``, the payload at 0 or its maximum: ``2^(n+1)`` plants), the
    file's friction at ``1 + m`` or ``1 - m`` (its declared margin)
    alternately; otherwise only the two extreme vertices. Then ``draws``
    uniform draws (friction as in the file) and one plant outside (3x the
    link bounds, capped at 60%, and 3x the payload).
    """
    n, r, m = unc.n, unc.declaration.inertia, unc.payload
    margin = unc.friction.margin if unc.friction.active else 0.0
    r = float(np.max(r))
    corners = itertools.product((-1.0, 1.0), repeat=n + 1) if vertices else [(-1.0,) * (n + 1), (1.0,) * (n + 1)]
    out = []
    for k, c in enumerate(corners):
        f = 1 + r * np.array(c[:n])
        sign = "".join("+" if x > 0 else "-" for x in c)
        out.append((f"vertex {sign}", Perturbation.uniform(n, mass=f, inertia=f), m if c[n] > 0 else 0.0,
                    1 + margin * (1 if k % 2 else -1), False))
    rng = np.random.default_rng(seed)
    for k in range(draws):
        f = 1 + r * rng.uniform(-1, 1, n)
        out.append((f"draw {k}", Perturbation.uniform(n, mass=f, inertia=f), m * rng.uniform(0, 1), 1.0, False))
    f = 1 + min(3 * r, 0.6) * rng.choice([-1.0, 1.0], n)
    out.append(("outside (3x)", Perturbation.uniform(n, mass=f, inertia=f), 3 * m, 1.0, True))
    return out


def stiffest(unc: ModelUncertainty) -> tuple[Perturbation, float, float]:
    """``(link perturbation, payload, friction factor)`` of the set's stiffest plant of :func:`plants`: every link
    at its lower factor, no payload, the file's friction at its upper margin (the smoothed Coulomb law's slope
    over the lightest inertia is what RK4's step must resolve)."""
    r = float(np.max(unc.declaration.inertia))
    margin = unc.friction.margin if unc.friction.active else 0.0
    return Perturbation.uniform(unc.n, mass=1 - r, inertia=1 - r), 0.0, 1 + margin


def declaration(model, traj, name: str) -> tuple[ModelUncertainty, dict | None]:
    """The standard declaration, or the largest certifiable one where the standard is refused (and why)."""
    unc = ModelUncertainty.links(model, LINKS, payload=PAYLOAD[name])
    refusal = largest_certifiable(unc, traj, period=PERIOD, bandwidth=LAM)
    if refusal is None:
        return unc, None
    return unc.scaled(refusal.largest_scale), refusal.to_dict()


def _plant(engine: str, model, path, pert: Perturbation, payload: float, friction: float, disturbance=None,
           timestep: float = PERIOD):
    """The true plant: the file's friction (times ``friction``) and torque limits, in either engine, and an
    optional disturbance ``d(t, q, q̇, rng)``; ``timestep``: MuJoCo's (the arm's
    :func:`~robosmc.simulation.resolving_timestep`).

    MuJoCo's friction stays the file's (its damping and frictionloss are not scaled here).
    """
    if engine == "pinocchio":
        p = Perturbation(pert.mass, pert.com, pert.inertia, pert.length, payload, pert.payload_offset)
        true = p.apply(model)
        return Plant.from_file(true, viscous_friction=friction * true.viscous_friction,
                               coulomb_friction=friction * true.coulomb_friction, disturbance=disturbance)
    return MujocoPlant(path, timestep=timestep, perturbation=pert, payload=payload, tip_body=model.tip_frame,
                       armature=model.armature, disturbance=disturbance)


def disturbance_bound(model, traj) -> np.ndarray:
    """``D`` per joint (N·m): :data:`DISTURBANCE` of the joint's peak nominal torque on the motion (100 times),
    at least :data:`FLOOR`."""
    t = np.linspace(0.0, traj.duration, 100)
    peak = np.max([np.abs(model.inverse_dynamics(*traj.evaluate(tk))) for tk in t], axis=0)
    return np.maximum(DISTURBANCE * peak, FLOOR)


def adversary(kind: str, D: np.ndarray, traj, lam: float = LAM):
    """The disturbance ``d(t, q, q̇, rng)`` called ``kind`` (:data:`DISTURBANCES`) at the bound ``D`` (its
    ``amplitude_bound``, which :func:`~robosmc.simulation.undeclared` compares with the declared one)."""
    n = D.size
    if kind.startswith("square"):
        w = 2 * np.pi * float(kind.split()[1])

        def d(t, q, qd, rng):
            return D * np.sign(np.sin(w * t + np.arange(n) + 0.1))
    else:
        sign = 1.0 if kind[0] == "+" else -1.0

        def d(t, q, qd, rng):
            q_d, qd_d, _ = traj.evaluate(t)
            return sign * D * np.where(qd - qd_d + lam * (q - q_d) >= 0, 1.0, -1.0)

    d.amplitude_bound = np.array(D, dtype=float)
    return d


def _adversarial(name: str, engine: str, model, path, traj, unc: ModelUncertainty, timestep: float,
                 options: dict) -> dict:
    """The adversarial in-box runs of one arm and engine: the declaration with ``D`` declared, its controller on
    the two extreme vertices under each of :data:`DISTURBANCES` (``refused``: why no controller was built);
    ``options``: :func:`~robosmc.simulation.simulate`'s integration keywords."""
    D = disturbance_bound(model, traj)
    declared = replace(unc, disturbance=D)
    out = {"disturbance_bound": D.tolist(), "refused": None, "runs": []}
    try:
        ctrl = SuctionController(declared, traj, bandwidth=LAM, period=PERIOD, horizon=traj.duration + 0.5,
                                 surface="plain")
    except UncertaintyTooLarge as exc:
        out["refused"] = str(exc)
        return out
    for (label, pert, payload, friction, _), kind in itertools.product(plants(declared, 0, 11, vertices=False)[:2],
                                                                       DISTURBANCES):
        plant = _plant(engine, model, path, pert, payload, friction, adversary(kind, D, traj), timestep)
        res = simulate(plant, ctrl, traj, duration=round(traj.duration + 0.5, 9), on_divergence="return",
                       **options)
        params = {"engine": engine, "surface": "plain", "plant": label, "payload": payload,
                  "links": list(pert.mass), "friction": friction, "disturbance": kind}
        e = run_entry(f"{name} | {engine} | plain | {label} | {kind}", res, robot=name, controller="suction",
                      law="dynamic", params=params, settle_time=SETTLE, payload=payload)
        e.update(certificate_fields(plant, ctrl, e["predicted_bound"], res.meta))
        ok = certified_ticks(res)
        e.update(tightness=tightness(res), engine=engine, surface="plain", disturbance=kind,
                 certified_share_whole_run=None if ok is None else float(ok.mean()))
        e["params"].pop("simulation")
        out["runs"].append(e)
    return out


def tightness(res: SimulationResult) -> list[float] | None:
    """Per joint, ``max_t |e_j(t)| / B_j(t)`` after the transient: how much of its certificate the error uses."""
    B = res.signals.get("precision_bound")
    after = res.t >= SETTLE
    if B is None or not after.any() or not np.all(np.isfinite(res.e[after])):
        return None
    return (np.abs(res.e[after]) / B[after]).max(axis=0).tolist()


def _task(name: str, engine: str, surface: str, out: Path, draws: int, vertices: bool,
          adversarial: bool = False) -> dict:
    """One arm, engine and surface: every plant run (and, with ``adversarial``, :func:`_adversarial`'s); the
    entries and the tightest in-box plant, written as JSON."""
    model, path, traj = arm(name, out)
    unc, refusal = declaration(model, traj, name)
    part = {"refused_standard": refusal, "declaration": unc.describe(), "settings": [draws, vertices, adversarial],
            "refused": None, "adversarial": None, "mujoco_timestep": None, "pinocchio_integration": None}
    stem = out / "parts" / f"{name}-{engine}-{surface}"
    try:
        ctrl = SuctionController(unc, traj, bandwidth=LAM, period=PERIOD, horizon=traj.duration + 0.5,
                                 surface=surface)
    except UncertaintyTooLarge as exc:  # not even the largest certifiable declaration: say why, run nothing
        part.update(runs=[], worst=None, controller=None, refused=str(exc))
        stem.with_suffix(".part.json").write_text(json.dumps(part))
        return part
    # MuJoCo at the step that resolves the file for this controller (the xArm7's damping and friction loss
    # need 40 steps per tick, the Z1's 10): a truth the 1-ms step moves away from the continuous arm is no test
    timestep = (resolving_timestep(path, ctrl, tip_body=model.tip_frame, armature=model.armature)
                if engine == "mujoco" else PERIOD)
    part["mujoco_timestep"] = timestep if engine == "mujoco" else None
    # the Pinocchio plant, likewise: RK4 at a step per tick where it resolves the arm's stiffest plant (the
    # lightest links, the most friction, :func:`plants`), else LSODA
    options = {} if engine == "mujoco" else resolving_integration(_plant(engine, model, path, *stiffest(unc)),
                                                                  ctrl)
    part["pinocchio_integration"] = options or None
    if adversarial:
        part["adversarial"] = _adversarial(name, engine, model, path, traj, unc, timestep, options)
    runs, worst = [], None
    for label, pert, payload, friction, outside in plants(unc, draws, seed=11, vertices=vertices):
        plant = _plant(engine, model, path, pert, payload, friction, timestep=timestep)
        res = simulate(plant, ctrl, traj, duration=round(traj.duration + 0.5, 9), on_divergence="return",
                       **options)
        e = run_entry(f"{name} | {engine} | {surface} | {label}", res, robot=name, controller="suction",
                      law="dynamic", params={"engine": engine, "surface": surface, "plant": label,
                                             "payload": payload, "links": list(pert.mass), "friction": friction},
                      settle_time=SETTLE, payload=payload, outside_declared_bounds=outside,
                      expect_violation=outside)
        e.update(certificate_fields(plant, ctrl, e["predicted_bound"], res.meta))
        e.update(tightness=tightness(res), engine=engine, surface=surface)
        sim = e["params"].pop("simulation")  # the controller (one per arm and surface) is in the arm's entry
        e["params"]["simulation"] = {k: sim[k] for k in ("period", "duration", "substeps", "integrator", "seed")}
        runs.append(e)
        if not outside and e["tightness"] and (worst is None or max(e["tightness"]) > worst[0]):
            worst = (max(e["tightness"]), e["name"], res)
    if worst is not None:
        worst[2].save(stem)
    part.update(runs=runs, worst=None if worst is None else worst[1], controller=ctrl.describe())
    stem.with_suffix(".part.json").write_text(json.dumps(part))
    return part


def _part(task: tuple, out: Path) -> dict:
    """:func:`_task` of ``(name, engine, surface, draws, vertices, adversarial)``."""
    return _task(*task[:3], out, *task[3:])


def clean(r: dict) -> bool:
    """A test of the certificate: nothing undeclared, torque limits aside while they are never reached."""
    return all(u["kind"] == "saturation" and r["saturated_ticks"] == 0 for u in r["undeclared"])


def tested(runs: list, arms: dict) -> list:
    """The in-box runs that test the certificate: nothing undeclared (an integration that does not resolve the
    plant included, kind ``integration``); ``arms`` is unused, kept for the callers' one signature."""
    return [r for r in runs if not r["outside_declared_bounds"] and clean(r)]


def _claims(runs: list, arms: dict, tight: dict) -> dict:
    """Tested in-box runs: no violation while the certificate holds, and whether it held throughout; outside:
    detected; the tightness target on the target arms (every joint of the worst in-box plant at >= 30% of its
    certificate); every selection non-empty."""
    inside = tested(runs, arms)
    outside = [r for r in runs if r["outside_declared_bounds"]]
    targets = [(a, tight.get(a)) for a in TARGET_ARMS if a in tight]
    return {
        "zero_violations_inside_declared_set": every(
            (fact(r["violations_while_valid"] == 0 and not r["diverged"], f"{r['name']}: "
                  f"{r['violations_while_valid']} violations while valid, diverged "
                  f"{r['diverged']}") for r in inside),
            what="tested in-box runs"),
        "certificate_valid_throughout_inside_declared_set": every(
            (fact(r["certificate_void_from"] is None, f"{r['name']}: void from {r['certificate_void_from']}")
             for r in inside), what="tested in-box runs"),
        "violations_detected_outside_declared_set": some(
            (fact(r["bound_violations"] > 0 or r["layer_violations"] > 0 or r["diverged"],
                  f"{r['name']}: {r['bound_violations']} bound violations, {r['layer_violations']} layer exits, "
                  f"diverged {r['diverged']}") for r in outside), what="plants outside the set"),
        "every_arm_certifies_the_standard_declaration": every(
            (fact(a["refused_standard"] is None and a["refused"] is None,
                  f"{name}: refused {a['refused_standard'] or a['refused'] or 'no'}") for name, a in arms.items()),
            what="arms"),
        "tightness_target_met_on_every_joint": every(
            (compare(min(t["worst_per_joint"]) if t else None, ">", TARGET,
                     what=f"{a}: least-used joint's worst fraction of its certificate vs {TARGET:g}")
             for a, t in targets), what="target arms"),
    }


def _per_arm(runs: list, arms: dict) -> dict:
    """Per arm: how many runs tested the certificate, how many went void (and when first), the vacuous joints."""
    sel = tested(runs, arms)
    out = {}
    for name in arms:
        mine = [r for r in sel if r["robot"] == name]
        void = [r["certificate_void_from"] for r in mine if r["certificate_void_from"] is not None]
        vac = sorted({j + 1 for r in mine for j, v in enumerate(r["vacuous"] or []) if v})
        out[name] = {"tested": len(mine), "void": len(void), "first_void_at": min(void) if void else None,
                     "vacuous_joints": vac, "excluded_plant_not_resolved": sum(
                         1 for r in runs if r["robot"] == name and not r["outside_declared_bounds"]
                         and any(u["kind"] == "integration" for u in r["undeclared"]))}
    return out


def _tightness(runs: list, arms: dict) -> dict:
    """Per arm: the distribution of the tightness per joint of the runs that test the certificate (:func:`tested`)
    and whose certificate held throughout (worst, median, 10th percentile)."""
    out = {}
    for name in arms:
        sel = [r for r in tested(runs, arms) if r["robot"] == name and r["tightness"]
               and r["certificate_void_from"] is None]
        if not sel:
            out[name] = None
            continue
        ratios = np.array([r["tightness"] for r in sel])
        k = int(np.argmax(ratios.max(axis=1)))
        out[name] = {"worst_per_joint": ratios.max(axis=0).tolist(), "median_per_joint": np.median(ratios,
                                                                                                   0).tolist(),
                     "p10_per_joint": np.percentile(ratios, 10, axis=0).tolist(), "worst": float(ratios.max()),
                     "worst_plant": sel[k]["name"], "plants": int(ratios.shape[0])}
    return out


def _parts(tasks: list, out: Path, workers: int, resume: bool) -> dict:
    """Every task's part, from ``out/parts`` where a finished one with the same settings is there (resume)."""
    return resumed_parts(partial(_part, out=out), tasks, out / "parts", key=3, workers=workers, resume=resume)


def _adversarial_claims(parts: dict, tasks: list, arms: dict) -> dict:
    """The adversarial in-box runs (:func:`_adversarial`): each certified on at least :data:`SHARE` of its ticks
    and no violation at a certified tick; an arm and engine whose controller was refused counts against both."""
    sel = [t for t in tasks if t[2] == "plain" and parts[t[:3]].get("adversarial")]
    every_run = [r for t in sel for r in parts[t[:3]]["adversarial"]["runs"]]
    skipped = len(every_run) - len(tested(every_run, arms))  # as the other claims: undeclared, or not resolved
    what = f"adversarial in-box runs that test the certificate ({skipped} others do not, as in tested())"

    def each(check):
        for t in sel:
            adv = parts[t[:3]]["adversarial"]
            if adv["refused"]:
                yield fact(False, f"{t[0]} | {t[1]}: refused with D declared: {adv['refused']}")
            for r in tested(adv["runs"], arms):
                yield check(r)

    return {
        "adversarial_in_box_runs_certified_on_99_percent_of_ticks": every(each(lambda r: fact(
            (r["certified_share_whole_run"] or 0.0) >= SHARE,
            f"{r['name']}: certified on {r['certified_share_whole_run']} of its ticks vs {SHARE:g}")),
            what=what),
        "zero_violations_at_certified_ticks_under_adversarial_disturbances": every(each(lambda r: fact(
            r["violations_while_valid"] == 0 and not r["diverged"],
            f"{r['name']}: {r['violations_while_valid']} violations at certified ticks, "
            f"diverged {r['diverged']}")),
            what=what),
    }


def run(out: Path, *, arms=ARMS, engines=("pinocchio", "mujoco"), draws: int = 8, vertices: bool = True,
        contrast: bool = True, adversarial: bool = True, workers: int = 2, resume: bool = True) -> Path:
    """Every arm and engine with the plain surface (and the integral one on the extreme vertices, and with
    ``adversarial`` the adversarial in-box runs); each arm, engine and surface written to ``out/parts`` as it
    finishes (``resume`` keeps them); ``out/summary.json``, the tightness and worst-plant figures, report.md."""
    out = Path(out)
    tasks = [(a, e, "plain", draws, vertices, adversarial) for a in arms for e in engines]
    tasks += [(a, "pinocchio", "integral", 0, False, False) for a in arms] if contrast else []
    parts = _parts(tasks, out, workers, resume)
    runs = [r for t in tasks if t[2] == "plain" for r in parts[t[:3]]["runs"]]
    integral = [r for t in tasks if t[2] == "integral" for r in parts[t[:3]]["runs"]]
    hostile = [r for t in tasks if t[2] == "plain" and parts[t[:3]]["adversarial"]
               for r in parts[t[:3]]["adversarial"]["runs"]]
    info = {a: {k: parts[(a, engines[0], "plain")][k] for k in ("refused_standard", "declaration",
                                                                  "pinocchio_integration", "controller",
                                                                  "refused")} for a in arms}
    for a in arms:
        info[a]["mujoco_timestep"] = parts[(a, "mujoco", "plain")].get("mujoco_timestep") if (
            a, "mujoco", "plain") in parts else None
        adv = parts[(a, engines[0], "plain")]["adversarial"]
        info[a]["adversarial"] = None if adv is None else {"disturbance_bound": adv["disturbance_bound"],
                                                           "refused": adv["refused"]}
    tight, contrast_tight = _tightness(runs, info), _tightness(integral, info)
    hostile_tight = _tightness(hostile, info)
    plot_tightness(tight, out / "tightness.png")
    figures = ["tightness.png"]
    if integral:
        plot_tightness(contrast_tight, out / "tightness_integral.png")
        figures.append("tightness_integral.png")
    for name, t in tight.items():
        if t:
            engine = t["worst_plant"].split(" | ")[1]
            res = SimulationResult.load(out / "parts" / f"{name}-{engine}-plain")
            plot_tracking_errors({t["worst_plant"]: res}, out / f"{name}_worst.png",
                                 title=f"{name}: the tightest in-box plant (dashed: certificate)")
            figures.append(f"{name}_worst.png")
            save_results(out, {t["worst_plant"]: res}, arm(name, out)[0])
    claims = {**_claims(runs, info, tight), **(_adversarial_claims(parts, tasks, info) if adversarial else {})}
    return write_summary(out, "certificates", runs, claims, fields=dict(
        run_name_parts=["arm", "engine", "surface", "plant"],
        arms=info, per_arm=_per_arm(runs, info), tightness=tight, tightness_integral_surface=contrast_tight,
        tightness_adversarial=hostile_tight, adversarial_runs=hostile,
        integral_surface_runs=integral, settings={
            "bandwidth": LAM, "period": PERIOD, "links": LINKS, "payload": PAYLOAD, "surface": "plain",
            "draws": draws, "all_vertices": vertices, "target": TARGET, "target_arms": list(TARGET_ARMS),
            "adversarial": adversarial, "disturbance_share": DISTURBANCE, "disturbance_floor": FLOOR,
            "disturbances": list(DISTURBANCES), "certified_share_required": SHARE},
        figures=figures))
