"""``robosmc reproduce tool-tube``: the tool's guaranteed tube on a pick-and-place path (issue 30, item 5).

The Franka Panda and the UR5 of ``example-robot-data``. Their tip frame (the payload's) moves from the home
pose down to a pick point, up, across 0.3 m, down to a place point and up: six straight lines, the orientation
held, solved by inverse kinematics (:func:`~robosmc.cartesian.cartesian_trajectory`, given durations; the same
path timed by TOPP-RA is built too, for its cost). A payload is picked up at the pick point (``PICKUP`` s): the
plant carries none before and a drawn one after.

Declared, for both arms: every link's parameters within ±5%, a payload in 0-0.5 kg at the tip, the file's
friction modelled (±25%). One suction controller on that fixed box (the paper's surface, exact gains, dynamic
balance, λ = 20 rad/s, 1 kHz) runs on ``PLANTS`` in-box plants per arm and engine (the box's two extreme
corners, the file's friction at ``1 ∓ 25%``, and uniform draws: links in the box, a payload picked in
0-0.5 kg), in the Pinocchio plant and in MuJoCo (the tool read from MuJoCo's own bodies,
:class:`~robosmc.simulation.tool_tube.MujocoTool`). On ``ESTIMATED`` of them it runs again on the set estimated
on line (:class:`~robosmc.controllers.EstimatingSuction`, told the pick-up time), and computed torque runs as
the baseline.

Claims, computed from the runs:

- ``{arm}_{engine}_tube_holds``: no certified tick of any in-box run (fixed box and estimating) has the measured
  tool point outside its tube; at least ``PLANTS`` fixed-box runs; a run that diverges, whose controller is
  refused, or that the plant's integration does not resolve (``undeclared``) counts against it;
- ``{arm}_{engine}_tube_certified``: every fixed-box run states its tube on at least 90% of its ticks;
- ``{arm}_{engine}_estimation_narrows_the_tube``: on every plant run with both, the estimating controller's tube
  over the last ``END`` s is below the fixed box's (the ratio of the largest radii is written);
- ``panda_tube_tightness``: on the Panda, the worst in-box plant's measured tool error reaches 30% of its
  tube (issue 30's number: the tube at most 3x the worst measured error);
- ``path_within_one_second``: building each arm's path (IK and TOPP-RA) takes less than 1 s.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from ..cartesian import cartesian_trajectory
from ..controllers import ComputedTorque, EstimatingSuction, SuctionController
from ..design.tool_tip import ToolFrame
from ..models import Perturbation
from ..models.third_party import HOME, example_robot
from ..simulation import (MujocoPlant, PayloadChange, Plant, SimulationResult, resolving_integration,
                          resolving_timestep, simulate)
from ..simulation.tool_tube import MujocoTool, tool_tube
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from .claims import Claim, compare, every, fact
from .common import run_entry, save_results, write_summary
from .executor import resumed_parts
from .run import certificate_fields

ARMS = ("panda", "ur5")
LAM, PERIOD, LINKS, PAYLOAD, SETTLE = 20.0, 1e-3, 0.05, 0.5, 0.3
#: the path's corners from the home tool point (m): above the pick, the pick, ..., and each segment's time (s)
ABOVE_PICK, ABOVE_PLACE, DOWN = (0.05, 0.15, -0.05), (0.05, -0.15, -0.05), (0.0, 0.0, -0.08)
DURATIONS = (0.7, 0.5, 0.5, 1.0, 0.5, 0.5)
PICKUP = 1.2  # s: the arrival at the pick point
DURATION, END = 4.0, 0.5  # s: each run, and the final span whose tube is compared
PLANTS, ESTIMATED = 100, 6
ACCELERATION_MAX = 200.0  # rad/s², the estimator's premise (the path reaches about 6)
TIGHTNESS = 0.3


def path(model) -> tuple[list, float]:
    """The pick-and-place waypoints (m, world) of ``model``'s tip frame from its home pose, and the time (s) to
    build the path with TOPP-RA's timing (IK and time scaling)."""
    p0 = ToolFrame(model).position(np.array(HOME[model.name]))
    above_pick, above_place = p0 + ABOVE_PICK, p0 + ABOVE_PLACE
    points = [above_pick, above_pick + DOWN, above_pick, above_place, above_place + DOWN, above_place]
    t = time.perf_counter()
    cartesian_trajectory(model, HOME[model.name], points, time_scaling="toppra",
                         acceleration_limits=np.full(model.n, 5.0))
    return points, time.perf_counter() - t


def plants(n: int, count: int, seed: int) -> list[tuple]:
    """``(label, link factor (n,), payload picked (kg), friction factor)``: the box's two extreme corners, then
    uniform draws."""
    rng = np.random.default_rng(seed)
    out = [("corner -", np.full(n, 1 - LINKS), 0.0, 0.75), ("corner +", np.full(n, 1 + LINKS), PAYLOAD, 1.25)]
    out += [(f"draw {k}", 1 + LINKS * rng.uniform(-1, 1, n), float(PAYLOAD * rng.uniform()), 1.0)
            for k in range(count - 2)]
    return out


def _plant(engine: str, model, file: Path, f: np.ndarray, picked: float, friction: float, timestep: float):
    """The plant that picks ``picked`` kg up at :data:`PICKUP`, and the tool as it places it."""
    pert = Perturbation.uniform(model.n, mass=f, inertia=f)
    if engine == "pinocchio":
        def make(m):
            return Plant.from_file(m, viscous_friction=friction * m.viscous_friction,
                                   coulomb_friction=friction * m.coulomb_friction)
        empty = pert.apply(model)
        full = Perturbation.uniform(model.n, mass=f, inertia=f, payload=picked).apply(model) if picked else empty
        return PayloadChange(make(empty), make(full), PICKUP), ToolFrame(empty, ToolFrame(model).frame)
    empty = MujocoPlant(file, timestep=timestep, perturbation=pert, tip_body=model.tip_frame)
    full = MujocoPlant(file, timestep=timestep, perturbation=pert, payload=picked, tip_body=model.tip_frame) \
        if picked else empty
    return PayloadChange(empty, full, PICKUP), MujocoTool(empty, ToolFrame(model))


def _entry(name: str, arm: str, engine: str, label: str, kind: str, res, plant, ctrl, tool, own, picked):
    """A run's ``summary.json`` entry with its tube (:func:`~robosmc.simulation.tool_tube.tool_tube`), and the
    tube."""
    e = run_entry(name, res, robot=arm, controller=kind, law="dynamic" if kind != "computed torque" else None,
                  params={"engine": engine, "plant": label, "payload_picked": picked, "pickup": PICKUP},
                  settle_time=SETTLE, payload=picked)
    e.update(certificate_fields(plant, ctrl, e["predicted_bound"], res.meta))
    tube = tool_tube(res, tool, plant_tool=own, settle_time=SETTLE)
    e.update(tube.to_dict())
    last = tube.certified & (tube.t >= DURATION - END - 1e-9)
    e["tool_tube_radius_end"] = float(np.max(tube.radius[last])) if last.any() else None
    e["engine"], e["plant"] = engine, label
    e["params"].pop("simulation", None)
    return e, tube


def _setup(arm: str, engine: str, out: Path):
    """The arm's model, files, path, declaration and fixed-box controller (or its refusal), and how its plants
    are integrated (MuJoCo's time step, the Pinocchio plant's integration: what resolves the stiffest plant)."""
    model, file = example_robot(arm, out / "models")
    points, build = path(model)
    traj = cartesian_trajectory(model, HOME[arm], points, durations=DURATIONS)
    unc = ModelUncertainty.links(model, LINKS, payload=PAYLOAD)
    info = {"path_build_s": build, "refused": None, "tool_frame": ToolFrame(model).frame, "mujoco_timestep": None,
            "integration": None}
    try:
        fixed = SuctionController(unc, traj, bandwidth=LAM, period=PERIOD, horizon=DURATION, surface="plain")
    except UncertaintyTooLarge as exc:
        info["refused"] = str(exc)
        return model, file, traj, unc, None, info, PERIOD, {}
    timestep = resolving_timestep(file, fixed, tip_body=model.tip_frame) if engine == "mujoco" else PERIOD
    options = {} if engine == "mujoco" else resolving_integration(
        _plant(engine, model, file, np.full(model.n, 1 - LINKS), 0.0, 1.25, timestep)[0].before, fixed)
    info.update(mujoco_timestep=timestep if engine == "mujoco" else None, integration=options or None)
    return model, file, traj, unc, fixed, info, timestep, options


def _controllers(fixed, unc, traj, with_others: bool) -> list:
    """``(label, maker)`` of the controllers run on one plant: the fixed box, and with ``with_others`` the
    estimating controller (told the pick-up) and computed torque."""
    kinds = [("suction, fixed box", lambda: fixed)]
    if with_others:
        kinds += [("suction, estimating", lambda: EstimatingSuction(
            unc, traj, acceleration_max=ACCELERATION_MAX, events=(PICKUP,), bandwidth=LAM, period=PERIOD,
            surface="plain")),
            ("computed torque", lambda: ComputedTorque(unc.nominal, traj, bandwidth=LAM, period=PERIOD))]
    return kinds


def _task(task: tuple, out: Path) -> dict:
    """One arm and engine: every run's entry, written to ``out/parts`` when it finishes; the fixed box's
    tightest run saved with its tube."""
    arm, engine, count, estimated = task
    model, file, traj, unc, fixed, info, timestep, options = _setup(arm, engine, out)
    part = {"settings": list(task[2:]), **info, "runs": [], "worst": None}
    stem = out / "parts" / f"{arm}-{engine}"
    worst, tool = None, ToolFrame(model)
    for i, (label, f, picked, friction) in enumerate(plants(model.n, count, seed=5) if fixed else []):
        for kind, make in _controllers(fixed, unc, traj, i < estimated):
            plant, own = _plant(engine, model, file, f, picked, friction, timestep)
            ctrl = make()
            res = simulate(plant, ctrl, traj, duration=DURATION, on_divergence="return", **options)
            e, tube = _entry(f"{arm} | {engine} | {label} | {kind}", arm, engine, label, kind, res, plant, ctrl,
                             tool, own, picked)
            part["runs"].append(e)
            t = e["tool_tube_tightness"]
            if kind == "suction, fixed box" and t is not None and (worst is None or t > worst[0]):
                worst = (t, e["name"], replace(res, signals={**res.signals, **tube.signals()}))
    if worst is not None:
        worst[2].save(stem)
        part["worst"] = worst[1]
    stem.with_suffix(".part.json").write_text(json.dumps(part))
    return part


def _parts(tasks: list, out: Path, workers: int, resume: bool) -> dict:
    """Every task's part, from ``out/parts`` where a finished one with the same settings is there (resume)."""
    return resumed_parts(partial(_task, out=out), tasks, out / "parts", key=2, workers=workers, resume=resume)


def _tested(r: dict) -> bool:
    """An in-box run that tests the tube: nothing undeclared (torque limits aside while never reached)."""
    return all(u["kind"] == "saturation" and r["saturated_ticks"] == 0 for u in r["undeclared"])


def _holds(part: dict, arm: str, engine: str, count: int) -> Claim:
    """No certified tick outside the tube, over every suction run of the part; a refusal, a diverged run or a
    run that tests nothing counts against; at least ``count`` fixed-box runs."""
    what = f"{arm} | {engine}: in-box suction runs"
    if part["refused"]:
        return fact(False, f"{what}: the fixed box is refused: {part['refused']}")
    runs = [r for r in part["runs"] if r["controller"].startswith("suction")]
    fixed = sum(r["controller"] == "suction, fixed box" for r in runs)
    items = [fact(fixed >= count, f"{fixed} fixed-box runs (at least {count})", runs=fixed)]
    items += [fact(_tested(r) and not r["diverged"] and r["tool_tube_violations"] == 0,
                   f"{r['name']}: {r['tool_tube_violations']} ticks outside the tube, diverged {r['diverged']}, "
                   f"undeclared {[u['kind'] for u in r['undeclared']]}") for r in runs]
    return every(items, what=what)


def _claims(parts: dict, count: int) -> dict:
    """The claims of the module docstring, from the parts."""
    claims = {}
    for (arm, engine), part in parts.items():
        runs = part["runs"]
        claims[f"{arm}_{engine}_tube_holds"] = _holds(part, arm, engine, count)
        claims[f"{arm}_{engine}_tube_certified"] = every(
            (compare(r["tool_certified_share"], ">", 0.9, what=f"{r['name']}: share of ticks with a tube vs 0.9")
             for r in runs if r["controller"] == "suction, fixed box"), what=f"{arm} | {engine}: fixed-box runs")
        fixed = {r["plant"]: r for r in runs if r["controller"] == "suction, fixed box"}
        claims[f"{arm}_{engine}_estimation_narrows_the_tube"] = every(
            (compare(r["tool_tube_radius_end"], "<", fixed[r["plant"]]["tool_tube_radius_end"],
                     what=f"{r['plant']}: the estimating tube over the last {END:g} s vs the fixed box's (m)")
             for r in runs if r["controller"] == "suction, estimating"), what=f"{arm} | {engine}: plants")
    panda = [r for (a, _), p in parts.items() if a == "panda" for r in p["runs"]
             if r["controller"] == "suction, fixed box" and r["tool_tube_tightness"] is not None]
    worst = max(panda, key=lambda r: r["tool_tube_tightness"], default=None)
    if any(a == "panda" for a, _ in parts):  # issue 30's number is the Panda's (a Panda with no tube: false)
        claims["panda_tube_tightness"] = compare(
            None if worst is None else worst["tool_tube_tightness"], ">", TIGHTNESS,
            what=f"the Panda's worst in-box plant ({None if worst is None else worst['name']}): its measured tool "
                 f"error over its tube vs {TIGHTNESS:g}")
    claims["path_within_one_second"] = every(
        (compare(p["path_build_s"], "<", 1.0, what=f"{a} | {e}: IK and TOPP-RA (s)") for (a, e), p in
         parts.items()), what="arms and engines")
    return claims


def run(out: Path, *, arms=ARMS, engines=("pinocchio", "mujoco"), plants_per_arm: int = PLANTS,
        estimated: int = ESTIMATED, workers: int = 2, resume: bool = True) -> Path:
    """Every arm and engine (module docstring); each written to ``out/parts`` as it finishes (``resume`` keeps
    them); ``out/summary.json``, the tightest runs' tubes (``report.html``) and ``report.md``."""
    out = Path(out)
    tasks = [(a, e, plants_per_arm, estimated) for a in arms for e in engines]
    parts = _parts(tasks, out, workers, resume)
    runs = [r for t in tasks for r in parts[t[:2]]["runs"]]
    for (arm, engine), part in parts.items():
        if part["worst"]:
            res = SimulationResult.load(out / "parts" / f"{arm}-{engine}")
            save_results(out, {part["worst"]: res}, example_robot(arm, out / "models")[0])
    info = {f"{a} | {e}": {k: v for k, v in p.items() if k != "runs"} for (a, e), p in parts.items()}
    return write_summary(out, "tool-tube", runs, _claims(parts, plants_per_arm), fields=dict(
        run_name_parts=["arm", "engine", "plant", "controller"], arms=info, settings={
            "bandwidth": LAM, "period": PERIOD, "links": LINKS, "payload": PAYLOAD, "pickup": PICKUP,
            "durations": list(DURATIONS), "plants": plants_per_arm, "estimated": estimated,
            "acceleration_max": ACCELERATION_MAX, "tightness_target": TIGHTNESS}))
