"""Slotine's Fig. 5 as a robustness sweep: computed torque against decoupled suction control.

The paper's claim (§4, no numbers given): on a fast stop-to-stop motion
with a wrist flip, computed torque on the full 6-DOF model tracks perfectly
without uncertainty, then degrades quickly as the inertia uncertainty grows
(eventually unstable); suction control on two decoupled 3-DOF models is
imperfect at zero uncertainty but better beyond a crossing point α of a few
percent for direct-drive arms, and α shrinks as the allowed λ grows.

Our setting (every choice stated; all in ``summary.json``):

- the motion, 0.5 s quintic stop-to-stop then 0.3 s at rest:
  ``q: [-1.0, -0.6, 0.6, -π/2, 0.8, -π/2] -> [1.0, 0.0, -0.3, π/2, -0.8, π/2]``
  (rad): the waist sweeps 2 rad across the workspace, joints 4 and 6 turn by
  π and joint 5 passes through 0, a full wrist flip;
- the unmodeled dynamics that limit λ: a transport delay of 2 samples at
  1 kHz (τ = 2 ms), so Remark 1's rule ``2(1 + τν)λ < ν`` allows λ < 167
  rad/s; λ = 20 rad/s is the main case, 40 and 80 rad/s show α moving;
  suction declares the delay (``sampling_delay``), and its certificate
  covers it with the hold (:mod:`robosmc.design.delay`);
- the plants: each link's whole inertial-parameter vector scaled by a
  factor drawn in ``[1 - r, 1 + r]`` (``plant.random.links = r``), for
  uncertainty levels r from 0 to 60%, several seeded draws per level;
- computed torque: the full nominal 6-DOF model, double pole at -λ;
- suction: exact gains, dynamic balance, the decoupled design (arm 1-3,
  wrist 4-6, block-diagonal R̂), and beside it the full 6-DOF design (to
  separate the cost of decoupling, its own certifiable cap), declared
  uncertainty ``links = max(r, 5%)``
  (the floor covers the decoupled model's own imperfection
  at r = 0) capped at the largest level the rigorous bounds can certify on
  this motion; plants beyond the cap are flagged ``outside_declared_bounds``;
- the geared puma560 as the second case, its rotor inertias drawn with
  the links (each joint's by a factor in ``[1 - r, 1 + r]``, declared to
  suction as ``armature = r``), its reflected motor friction in
  the plant; computed torque compensates the file's friction (the paper's
  computed torque uses the full model h, friction included as known);
  suction models the same friction and declares it known to ±25%.
- beside the half-width r, the paper's x-axis: the average relative error
  of the drawn plant's inertial parameters, ``mean |θ - θ̂| / |θ̂|`` over the
  parameters the nominal model has (about r/2 for uniform draws).

Average tracking precision is the mean over draws of the maximum (and of
the RMS) joint error; the crossing point α is where the mean maximum error
of suction falls below computed torque's, interpolated linearly on the log
of their ratio.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..controllers import SuctionController
from ..design import computed_torque_critical_ratio
from ..models import load
from ..trajectories import Quintic
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from ..plots import plot_fig5
from .claims import compare, every, fact
from .common import write_summary
from .scenario import validate
from .sweep import execute, read_table, row_entry

Q0 = [-1.0, -0.6, 0.6, -np.pi / 2, 0.8, -np.pi / 2]
Q1 = [1.0, 0.0, -0.3, np.pi / 2, -0.8, np.pi / 2]
MOVE, REST, PERIOD, DELAY = 0.5, 0.3, 1e-3, 2
FLOOR = 0.05
FULL = dict(levels=(0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6), draws=4, lambdas=(20.0, 40.0, 80.0))
#: the flagship's sweep: four levels, one draw, two bandwidths (0.1 resolves alpha, which lies at 10-17% here: on
#: 0/0.2/0.4 alone its interpolation could not tell the geared arm's from the direct-drive one's)
REDUCED = dict(levels=(0.0, 0.1, 0.2, 0.4), draws=1, lambdas=(20.0, 40.0), sensitivity=None)
#: the sensitivity of alpha (puma560_dd, lambda = 20, one draw): the delay (samples) and the motion's duration (s)
#: varied one at a time from the main case (2 samples, 0.5 s), both designs; lambda is the main sweep's axis
SENSITIVITY = {"delay_samples": (0, 2, 5), "move": (0.25, 1.0)}  # delay 2: the main case, on these levels
SENSITIVITY_LEVELS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4)


def alpha_sensitivity(out: Path, *, settings: dict = SENSITIVITY, levels=SENSITIVITY_LEVELS, workers: int = 2,
                      resume: bool = True) -> dict:
    """α of both suction designs when one setting moves (``out/sensitivity``, resumable): per setting, the
    mean max |e| of the three controllers per level, α (decoupled) and α (full 6-DOF), and the caps."""
    robot, lam, specs, found = "puma560_dd", 20.0, [], {}
    for key, values in settings.items():
        for v in values:
            move, delay = (v, DELAY) if key == "move" else (MOVE, int(v))
            tag = f"{key}={v:g}"
            cap, cap_full = (kept_level(out / "sensitivity", robot, lam, s, move=move, delay=delay, resume=resume)
                             for s in (DECOUPLED, None))
            found[tag] = {"certifiable_level": cap, "certifiable_level_full_design": cap_full}
            for i, r in enumerate(levels):
                dec, full = (min(max(r, FLOOR), c) if c > 0 else FLOOR for c in (cap, cap_full))
                sc = scenario(robot, r, lam, 0, dec, full, move=move, delay=delay)
                specs.append({"run_id": run_id(f"sens-{key}-{v:g}-r{i:02d}", sc), "point": {"setting": tag,
                                                                                            "level": r},
                              "draw": 0, "seed": 0, "scenario": sc})
    execute(specs, out / "sensitivity", workers=workers, resume=resume, progress=False)
    point = {s["run_id"]: s["point"] for s in specs}
    rows = [r for r in read_table(out / "sensitivity").to_pylist() if r["run_id"] in point and not r["failed"]]
    for tag, f in found.items():
        errors = {c: [next((max(r["max_error"]) for r in rows if point[r["run_id"]]["setting"] == tag
                            and point[r["run_id"]]["level"] == lv and r["controller"] == c and not r["diverged"]),
                           None) for lv in levels] for c in ("computed torque (6-DOF)", "suction (2 x 3-DOF)",
                                                             "suction (6-DOF)")}
        ct, dec, full = errors.values()
        f.update(levels=list(levels), max_error=errors, alpha=crossing(levels, ct, dec),
                 alpha_full_design=crossing(levels, ct, full))
    return found


#: the decoupled design of the paper (arm, wrist), and the full 6-DOF design beside it (None: one block)
DECOUPLED = [(0, 1, 2), (3, 4, 5)]


def certifiable_level(robot: str, lam: float, structure=DECOUPLED, *, move: float = MOVE,
                      delay: int = DELAY) -> float:
    """The largest declared ``links`` level (5% steps) the rigorous bounds accept on this motion (of duration
    ``move``, with ``delay`` samples), for the decoupled design (``structure``) or the full one (``None``)."""
    model = load(robot)
    traj = Quintic(tuple(Q0), tuple(Q1), move)
    geared = bool(np.any(model.armature > 0))

    def certifies(r: float) -> bool:
        try:
            SuctionController(ModelUncertainty.links(model, r, armature=r if geared else 0.0), traj, bandwidth=lam,
                              period=PERIOD, structure=structure, horizon=move + REST,
                              sampling_delay=delay * PERIOD)
        except UncertaintyTooLarge:
            return False
        return True

    # a bisection over the 5% steps (5 designs, not up to 19): a larger box only makes every bound larger, and
    # whatever it returns was designed (certifies) and one step above it was refused (or it is 95%)
    grid = [round(0.05 * k, 2) for k in range(1, 20)]
    lo, hi = -1, len(grid)  # grid[lo] certifies (-1: none tried), grid[hi] is refused (len: none tried)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if certifies(grid[mid]) else (lo, mid)
    return grid[lo] if lo >= 0 else 0.0


def kept_level(folder: Path, robot: str, lam: float, structure=DECOUPLED, *, move: float = MOVE,
               delay: int = DELAY, resume: bool = True) -> float:
    """:func:`certifiable_level`, kept in ``folder/certifiable.json`` (keyed by its arguments and robosmc's
    source): a resumed study reads it back, as its finished runs (each level designs 5 controllers, 1-3 s)."""
    from .designs import code_fingerprint

    path = Path(folder) / "certifiable.json"
    key = json.dumps([robot, lam, None if structure is None else [list(g) for g in structure], move, delay,
                      code_fingerprint()])
    kept = json.loads(path.read_text()) if path.is_file() else {}
    if key not in kept or not resume:  # resume = False: computed again (the other kept levels stay)
        kept[key] = certifiable_level(robot, lam, structure, move=move, delay=delay)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(kept, indent=1))
        os.replace(tmp, path)  # a killed study leaves the old file or the new one, never half of one
    return kept[key]


def scenario(robot: str, level: float, lam: float, seed: int, declared: float, declared_full: float, *,
             move: float = MOVE, delay: int = DELAY) -> dict:
    """One plant draw of the sweep with the three controllers (``move``: the motion's duration, s; ``delay``:
    the transport delay, samples)."""
    model = load(robot)
    geared = bool(np.any(model.armature > 0))
    return validate({
        "name": f"{robot} lambda={lam:g} r={level:g} draw={seed}", "duration": move + REST, "seed": seed,
        "settle_time": 0.0, "robot": {"model": robot},
        "trajectory": {"kind": "quintic", "start": Q0, "end": Q1, "duration": move},
        # before the first command arrives the arm is held at rest by the nominal gravity torque (the first
        # command of both controllers: the loop ran before the motion started)
        # the rotor inertia (the geared arm's reflected motor inertia) is an inertia parameter: drawn as the links
        # the geared arm's file friction (F_c up to 26 N·m, smoothed over 0.01 rad/s) near rest: one RK4 step per
        # tick moves it by up to 0.37 rad/s², beyond the margin η = 0.1 (undeclared kind "integration"); two
        # substeps resolve it (simulation.resolving_integration), and every run's report checks it again
        "simulation": {"substeps": 2 if geared else 1},
        "plant": {"random": {"links": level, "armature": level if geared else 0.0, "seed": seed},
                  "delay_samples": delay,
                  "initial_torque": model.rnea(np.array(Q0), np.zeros(6), np.zeros(6)).tolist()},
        "controllers": [
            # the paper's computed torque: the full nominal h, the file's friction included as known
            {"kind": "computed-torque", "name": "computed torque (6-DOF)", "bandwidth": lam, "period": PERIOD,
             "file_friction": True},
            {"kind": "suction", "name": "suction (2 x 3-DOF)", "bandwidth": lam, "period": PERIOD,
             "structure": [[0, 1, 2], [3, 4, 5]], "sampling_delay": delay * PERIOD,
             "uncertainty": {"kind": "links", "inertia": declared, "armature": declared if geared else 0.0}},
            # the full 6-DOF design beside it: what the decoupling costs
            {"kind": "suction", "name": "suction (6-DOF)", "bandwidth": lam, "period": PERIOD,
             "sampling_delay": delay * PERIOD,
             "uncertainty": {"kind": "links", "inertia": declared_full,
                             "armature": declared_full if geared else 0.0}},
        ],
    })


def run_id(base: str, scenario: dict) -> str:
    """A run's id: its readable name and a hash of its whole scenario, so that a resumed sweep reuses a row
    only when nothing about the run changed (a folder from an older version, or other settings, starts anew
    for those runs)."""
    digest = hashlib.sha1(json.dumps(scenario, sort_keys=True, default=str).encode()).hexdigest()[:8]
    return f"{base}-{digest}"


def average_relative_error(robot: str, plant: dict) -> float:
    """The paper's x-axis for one plant: ``mean |θ - θ̂| / |θ̂|`` over the nominal model's nonzero inertial
    parameters (the links' and the rotor inertias), the plant drawn as the scenario's ``[plant]`` table draws
    it."""
    from .build import build_perturbation

    model = load(robot)
    drawn = build_perturbation(plant, model.n).apply(model)
    nominal = np.concatenate([model.parameters(), model.armature])
    true = np.concatenate([drawn.parameters(), drawn.armature])
    used = np.abs(nominal) > 1e-12 * np.abs(nominal).max()
    return float(np.mean(np.abs(true[used] - nominal[used]) / np.abs(nominal[used])))


def _instability(curves: dict, levels, cases) -> dict:
    """Per case, where computed torque's linearised loop loses stability: the critical inertia ratio κ* under
    the delay (2 samples and half a hold, :func:`~robosmc.design.computed_torque_critical_ratio`) and the
    level ``r* = 1 - 1/κ*`` from which a drawn plant (every link's inertia times at least ``1 - r``, so
    ``R⁻¹R̂ <= 1/(1 - r)``) can exceed it."""
    out = {}
    for robot, lam in cases:
        kappa = computed_torque_critical_ratio(lam, DELAY * PERIOD + PERIOD / 2)
        out[f"{robot} lambda={lam:g}"] = {"critical_inertia_ratio": kappa, "level": 1 - 1 / kappa,
                                          "delay": DELAY * PERIOD + PERIOD / 2}
    return out


def crossing(levels, ct, su) -> float | None:
    """First level where ``su < ct``; ``None`` if never.

    Interpolated linearly in the level on ``log(su/ct)`` (the errors span
    decades, and this is where the curves cross on the log-scale figure).
    """
    d = np.log(np.asarray(su, dtype=float)) - np.log(np.asarray(ct, dtype=float))
    for k in range(len(levels)):
        if d[k] < 0:
            if k == 0:
                return float(levels[0])
            return float(levels[k - 1] + (levels[k] - levels[k - 1]) * d[k - 1] / (d[k - 1] - d[k]))
    return None


def run(out: Path, *, levels=None, draws=None, lambdas=None, workers: int = 2, resume: bool = True,
        sensitivity: dict | None = SENSITIVITY) -> Path:
    """The sweep (resumable: finished runs in ``out/table`` are kept), the sensitivity of α (``sensitivity``:
    settings to vary, :data:`SENSITIVITY`; ``None``: none), the summary, figures and report."""
    out = Path(out)
    levels = tuple(levels or FULL["levels"])
    draws = int(draws or FULL["draws"])
    lambdas = tuple(lambdas or FULL["lambdas"])
    cases = [("puma560_dd", lam) for lam in lambdas] + [("puma560", lambdas[0])]
    specs, caps = [], {}
    for robot, lam in cases:
        caps[(robot, lam)] = cap = kept_level(out, robot, lam, resume=resume)
        cap_full = kept_level(out, robot, lam, None, resume=resume)
        for i, r in enumerate(levels):
            declared = min(max(r, FLOOR), cap) if cap > 0 else FLOOR
            declared_full = min(max(r, FLOOR), cap_full) if cap_full > 0 else FLOOR
            for d in range(draws):
                sc = scenario(robot, r, lam, d, declared, declared_full)
                point = {"robot": robot, "lambda": lam, "level": r, "declared": declared,
                         "declared_full": declared_full, "certifiable_full": cap_full}
                specs.append({"run_id": run_id(f"{robot}-l{lam:g}-r{i:02d}-d{d:02d}", sc), "point": point,
                              "draw": d, "seed": d, "scenario": sc})
    out.mkdir(parents=True, exist_ok=True)
    execute(specs, out, workers=workers, resume=resume, progress=False)
    rows = read_table(out).to_pylist()
    sens = None if not sensitivity else alpha_sensitivity(out, settings=sensitivity, workers=workers,
                                                          resume=resume)
    return summarize(out, rows, specs, levels, cases, caps, sens)


def _within_certificate(runs: list, robot: str, lam: float, levels, controller: str) -> tuple:
    """Per in-box level, whether every clean run of ``controller`` stayed within its certificate, never void;
    and the clean runs, the in-box runs and levels behind it.

    A run whose plant has an effect the controller was not told of is no test of the certificate: excluded
    (and counted); a level with no run left is not a success (None); a run whose certificate went void (the
    delay's premise failed, or a torque limit clipped) is not one either; levels whose every plant is outside
    the declared set (above the certifiable cap) test nothing: listed apart.
    """
    su = [r for r in runs if r["robot"] == robot and r["params"]["lambda"] == lam and r["controller"] == controller
          and not r["outside_declared_bounds"]]
    inside = [lv for lv in levels if any(r["uncertainty_level"] == lv for r in su)]
    clean = {str(lv): [r for r in su if r["uncertainty_level"] == lv and not r["undeclared"]] for lv in inside}
    within = {lv: (all(r["bound_violations"] == 0 and r["certificate_void_from"] is None for r in rs) if rs
                   else None) for lv, rs in clean.items()}
    return within, clean, su, inside


def _curves(runs: list, robot: str, lam: float, levels, cap: float) -> dict:
    """Fig. 5's curves of one case: mean (and spread of) max and RMS error per level and controller, α, the
    level where computed torque first diverges, and whether suction stayed within its certificate."""
    curve = {}
    for ctrl in ("computed-torque", "suction", "suction-full"):
        sel = [r for r in runs if r["robot"] == robot and r["params"]["lambda"] == lam and r["controller"] == ctrl
               and not r["params"]["failed"]]
        mean_max, mean_rms, lo, hi, div = [], [], [], [], []
        for lv in levels:
            at = [r for r in sel if r["uncertainty_level"] == lv]
            mx = [np.inf if r["diverged"] else max(r["max_error"]) for r in at]
            rm = [np.inf if r["diverged"] else float(np.sqrt(np.mean(np.square(r["rms_error"])))) for r in at]
            mean_max.append(float(np.mean(mx)) if mx else None)
            mean_rms.append(float(np.mean(rm)) if rm else None)
            lo.append(float(np.min(mx)) if mx else None)
            hi.append(float(np.max(mx)) if mx else None)
            div.append(any(r["diverged"] for r in at))
        curve[ctrl] = {"mean_max_error": mean_max, "mean_rms_error": mean_rms, "min_max_error": lo,
                       "max_max_error": hi, "diverged": div}
    # the paper's x-axis beside r: the mean over the level's draws of the average relative parameter error
    paper_x = [[r["average_relative_parameter_error"] for r in runs if r["robot"] == robot
                and r["params"]["lambda"] == lam and r["uncertainty_level"] == lv
                and r["controller"] == "computed-torque"] for lv in levels]
    alpha = crossing(levels, curve["computed-torque"]["mean_max_error"], curve["suction"]["mean_max_error"])
    alpha_full = crossing(levels, curve["computed-torque"]["mean_max_error"],
                          curve["suction-full"]["mean_max_error"])
    cap_full = next((r["params"]["certifiable_full"] for r in runs if r["robot"] == robot
                     and r["params"]["lambda"] == lam), None)
    unstable = next((lv for lv, d in zip(levels, curve["computed-torque"]["diverged"]) if d), None)
    within, clean, su, inside = _within_certificate(runs, robot, lam, levels, "suction")
    within_full = _within_certificate(runs, robot, lam, levels, "suction-full")[0]
    excluded = sorted({u["kind"] for r in su for u in r["undeclared"]})
    avg = [float(np.mean(x)) if x else None for x in paper_x]
    known = [(lv, a) for lv, a in zip(levels, avg) if a is not None]
    alpha_paper = None if alpha is None or not known else float(np.interp(alpha, *zip(*known)))
    return {"levels": list(levels), "average_relative_error": avg, **curve, "crossing_point": alpha,
            "crossing_point_average_relative_error": alpha_paper, "crossing_point_full_design": alpha_full,
            "certifiable_level_full_design": cap_full, "computed_torque_unstable_from": unstable,
            "suction_within_certificate": within, "full_design_within_certificate": within_full,
            "levels_outside_declared_set": [lv for lv in levels
                                                                                  if lv not in inside],
            "certificate_runs_checked": sum(map(len, clean.values())),
            "certificate_runs_excluded": sum(1 for r in su if r["undeclared"]), "excluded_for": excluded,
            "certifiable_level": cap}


#: computed torque "perfect without uncertainty": at zero uncertainty at least this many times below suction
PERFECT_MARGIN = 2.0


def _claims(curves: dict, main: str, levels) -> dict:
    """The paper's Fig. 5 statements on the direct-drive arm (the main case: the smallest λ), each with the
    numbers it compares; an empty selection is false."""
    c = curves[main]
    ct, su, alpha = c["computed-torque"]["mean_max_error"], c["suction"]["mean_max_error"], c["crossing_point"]
    dd = [k for k in curves if k.startswith("puma560_dd")]
    alphas = [(k, curves[k]["crossing_point"]) for k in dd]
    above = [] if alpha is None else [(lv, s, t) for lv, s, t in zip(levels, su, ct) if lv > alpha]
    def cert(field):
        return [fact(w is True, f"{key}, level {lv}: " + {True: "no violation, never void",
                                                          False: "violated or void",
                                                           None: "no run tested the certificate"}[w])
                for key, v in curves.items() for lv, w in v[field].items()]

    return {
        "computed_torque_near_perfect_at_zero": compare(ct[0], "<", su[0], margin=PERFECT_MARGIN,
                                                        what=f"{main}, zero uncertainty: computed torque vs "
                                                             f"suction "
                                                             "mean max |e| (rad)"),
        "crossing_point_exists": fact(alpha is not None,
                                      f"{main}: alpha = {alpha if alpha is None else round(alpha, 4)}",
                                      alpha=alpha),
        "suction_better_beyond_crossing": every(
            (compare(s, "<", t, what=f"level {lv}: suction vs computed torque mean max |e| (rad)")
             for lv, s, t in above), what=f"{main}: levels above alpha"),
        # every in-box level of every case checked (no level's runs all excluded) and no violation or void
        # certificate: else False
        "suction_within_certificate_inside_declared_set": every(cert("suction_within_certificate"),
                                                                what="in-box levels of every case"),
        "full_design_within_certificate_inside_declared_set": every(cert("full_design_within_certificate"),
                                                                    what="in-box levels of every case, "
                                                                         "6-DOF design"),
        "alpha_shrinks_as_lambda_grows": every(
            (compare(b, "<", a, what=f"alpha at {kb} vs {ka}") for (ka, a), (kb, b) in zip(alphas, alphas[1:])),
            what="consecutive bandwidths of the direct-drive arm"),
        # the cost of decoupling: at zero uncertainty the 2 x 3-DOF design's error is its own model error
        "decoupling_costs_precision_at_zero": compare(su[0], ">", c["suction-full"]["mean_max_error"][0],
                                                      what=f"{main}, zero uncertainty: decoupled vs full 6-DOF "
                                                           "suction mean max |e| (rad)"),
        # "further enhanced for geared arms": suction wins from a smaller uncertainty on the geared arm
        "geared_arm_enhances_the_effect": every(
            (compare(g["crossing_point"], "<", alpha if k.split("=")[1] == main.split("=")[1] else None,
                     what=f"alpha, {k} vs {main}") for k, g in curves.items() if k.startswith("puma560 ")),
            what="geared cases at the main bandwidth"),
    }


def summarize(out: Path, rows, specs, levels, cases, caps, sensitivity: dict | None = None) -> Path:
    """Curves, crossing points, claims, figures and ``summary.json`` from the sweep table's rows."""
    runs, curves = [], {}
    point = {s["run_id"]: s["point"] for s in specs}
    errors = {s["run_id"]: average_relative_error(s["point"]["robot"], s["scenario"]["plant"]) for s in specs}
    for r in sorted(rows, key=lambda r: (r["run_id"], r["controller"])):
        p = point.get(r["run_id"])
        if p is None:
            continue
        suction = r["controller"].startswith("suction")
        full = r["controller"] == "suction (6-DOF)"
        kind = "suction-full" if full else ("suction" if suction else "computed-torque")
        runs.append(row_entry(r, robot=p["robot"], controller=None if r["failed"] else kind,
                              law="dynamic" if suction else None,
                              params={**p, "draw": r["draw"], "seed": r["seed"], "failed": r["failed"],
                                      "message": r["message"]},
                              outside_declared_bounds=bool(suction and p["level"] > p["declared_full" if full
                                                                                     else "declared"]),
                              extra={"uncertainty_level": p["level"],
                                     "average_relative_parameter_error": errors[r["run_id"]]}))
    for robot, lam in cases:
        key = f"{robot} lambda={lam:g}"
        curves[key] = _curves(runs, robot, lam, levels, caps[(robot, lam)])
    main = f"puma560_dd lambda={cases[0][1]:g}"
    claims = _claims(curves, main, levels)
    instability = _instability(curves, levels, cases)
    claims["computed_torque_instability_explained"] = every(
        (fact((c["computed_torque_unstable_from"] is None) == (instability[k]["level"] > max(levels)),
              f"{k}: linearised loop unstable from r = {instability[k]['level']:.3g} (inertia ratio "
              f"{instability[k]['critical_inertia_ratio']:.3g}); diverged in the runs from "
              f"{c['computed_torque_unstable_from']}") for k, c in curves.items() if k.startswith("puma560_dd")),
        what="direct-drive cases")
    plot_fig5(out, curves, levels)
    (out / "curves.json").write_text(json.dumps(curves, indent=1))
    headline = {k: {"computed_torque_linearised_instability": instability[k], "alpha": c["crossing_point"],
                    "alpha_average_relative_error":
                    c["crossing_point_average_relative_error"], "computed_torque_unstable_from":
                    c["computed_torque_unstable_from"], "certifiable_level": c["certifiable_level"],
                    "alpha_full_design": c["crossing_point_full_design"],
                    "certifiable_level_full_design": c["certifiable_level_full_design"]}
                for k, c in curves.items()}
    return write_summary(out, "s85-fig5", runs, claims, fields=dict(run_name_parts=["run", "controller"],
                         cases=headline, alpha_sensitivity=sensitivity,
                         crossing_point=curves[main]["crossing_point"],
                         curves=curves, settings={"q_start": Q0, "q_end": Q1, "move": MOVE, "rest": REST,
                                                  "period": PERIOD, "delay_samples": DELAY, "floor": FLOOR},
                         figures=["fig5.png", "fig5_lambda.png"]))
