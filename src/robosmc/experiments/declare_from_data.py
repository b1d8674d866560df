"""Declare from data, with a truth we know: logs of MuJoCo arms in, the declaration they allow out, a design on it.

Per arm (the Franka Panda and the UR5 of ``example-robot-data``), the
truth is MuJoCo's model of the file with every link 4% heavier, a payload
at the last link, the joint damping of a viscous + Coulomb friction family
(``b q̇ + F_c tanh(q̇ / 0.02)``: MuJoCo's ``damping``, and the Coulomb part
as a torque held over each tick, inside the family's enclosure). Four 4-s
logs under computed torque on the file's model (sinusoids of random
amplitudes, frequencies and phases around the arm's home pose), measured
by a 1e-6-rad encoder and a velocity within 2e-4 rad/s. The prior: links
±20%, a payload of 0-2 kg, the friction family with ``b, F_c`` in
``[0, 1]``.

- Logs 1, 2, 3 are used in turn (``identify(..., start=previous)``): the
  box after each must hold the truth in every direction and never widen.
- Log 4 is held back: the declaration found must enclose it (no
  contradicted interval).
- Suction is designed on the declaration found and on the prior (its
  friction as bounds: ``viscous = coulomb = 1``) at λ = 20 rad/s, 1 kHz, and
  run on the truth on a 1.5-s quintic of +0.3 rad per joint: the
  declaration's run must state a certificate and never violate it while
  certified; computed torque on the declaration's nominal is the baseline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import ComputedTorque, SuctionController
from ..identification import FrictionFamily, Log, MeasurementBounds, check, identify
from ..models import Perturbation
from ..models.third_party import HOME, example_robot
from ..plots import plot_identified_boxes, plot_tracking_errors
from ..simulation import MujocoPlant, simulate
from ..trajectories import Quintic, Sinusoid
from ..uncertainty import ModelUncertainty
from .claims import compare, every, fact
from .common import write_summary
from .runs import RunSpec, run_specs

#: per arm, the truth's payload (kg)
ARMS = {"panda": 0.8, "ur5": 1.0}
LINKS, VELOCITY_SCALE = 1.04, 0.02
LOGS, LOG_TIME, RESOLUTION, VELOCITY_NOISE = 4, 4.0, 1e-6, 2e-4
PRIOR = dict(inertia=0.2, payload=2.0)
FAMILY_MAX = 1.0
LAM, PERIOD, SETTLE = 20.0, 1e-3, 0.3
#: a joint's certificate above this says nothing useful (the suction controller's default vacuous_tolerance), rad
VACUOUS = 0.1


def truth_friction(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The truth's viscous (N·m·s/rad) and Coulomb (N·m) friction per joint."""
    return np.linspace(0.3, 0.1, n), np.linspace(0.4, 0.1, n)


def truth_plant(arm, urdf, payload: float) -> MujocoPlant:
    """The truth (module docstring) as a MuJoCo plant: the file's links scaled, the payload, the friction."""
    n = arm.n
    b, F = truth_friction(n)
    return MujocoPlant(urdf, timestep=PERIOD / 2, payload=payload, tip_body=arm.tip_frame,
                       perturbation=Perturbation.uniform(n, mass=LINKS, inertia=LINKS), damping=b,
                       disturbance=lambda t, q, qd, rng: -F * np.tanh(qd / VELOCITY_SCALE))


def make_logs(arm, name: str, urdf, payload: float) -> list[Log]:
    """The :data:`LOGS` logs of one arm, measured (module docstring); seeded."""
    n, logs = arm.n, []
    for k in range(LOGS):
        rng = np.random.default_rng(100 + k)
        motion = Sinusoid(HOME[name], rng.uniform(0.2, 0.4, n), rng.uniform(0.3, 0.8, n),
                          phase=rng.uniform(0, 2 * np.pi, n), duration=LOG_TIME)
        r = simulate(truth_plant(arm, urdf, payload), ComputedTorque(arm, motion, bandwidth=15.0, period=PERIOD),
                     motion, duration=LOG_TIME)
        noise = rng.uniform(-VELOCITY_NOISE, VELOCITY_NOISE, r.qd.shape)
        logs.append(Log(r.t, np.round(r.q / RESOLUTION) * RESOLUTION, r.qd + noise, r.tau_applied,
                        name=f"{name} log {k + 1}"))
    return logs


def identify_arm(arm, name: str, urdf, payload: float) -> dict:
    """The boxes after 1, 2, 3 logs, the truth's coordinates, and the held-back log's check."""
    n = arm.n
    prior = ModelUncertainty.links(arm, PRIOR["inertia"], payload=PRIOR["payload"], file_friction=False,
                                   friction_margin=0.0)
    family = FrictionFamily(FAMILY_MAX, FAMILY_MAX, VELOCITY_SCALE)
    bounds = MeasurementBounds(position=RESOLUTION / 2, velocity=VELOCITY_NOISE)
    logs = make_logs(arm, name, urdf, payload)
    truth = Perturbation.uniform(n, mass=LINKS, inertia=LINKS, payload=payload).apply(arm)
    found, steps = None, []
    for k in range(1, LOGS):
        found = identify(prior, logs[:k], bounds, family, start=found)
        steps.append(found)
    held = check(found.declaration(), logs[LOGS - 1:], bounds)
    x = found.true_coordinates(truth.parameters(), *truth_friction(n))
    return {"prior": prior, "found": found, "steps": steps, "held": held, "truth_x": x}


def run(out: Path) -> Path:
    """Identify, check and design on each arm; write ``out/summary.json``, figures and report."""
    out = Path(out)
    runs, shown, boxes, per_arm = [], {}, {}, {}
    for name, payload in ARMS.items():
        arm, urdf = example_robot(name, out / "models")
        ident = identify_arm(arm, name, urdf, payload)
        found, x = ident["found"], ident["truth_x"]
        boxes[name] = {"labels": list(found.labels), "truth": x.tolist(),
                       "lower": [s.lower.tolist() for s in ident["steps"]],
                       "upper": [s.upper.tolist() for s in ident["steps"]]}
        per_arm[name] = {
            "widths_per_log_count": [s.widths.tolist() for s in ident["steps"]],
            "identified": found.identified.tolist(), "labels": list(found.labels),
            "truth_coordinates": x.tolist(),
            "inside_per_log_count": [_inside(s, x) for s in ident["steps"]],
            "held_back": {"encloses": ident["held"].encloses, "first": ident["held"].first,
                          "margin": ident["held"].margin, "intervals": ident["held"].intervals},
            "identification": found.describe()}
        q0 = np.array(HOME[name])
        traj = Quintic(tuple(q0), tuple(q0 + 0.3), 1.5)
        prior_bounds = ModelUncertainty.links(arm, PRIOR["inertia"], payload=PRIOR["payload"], file_friction=False,
                                              viscous=FAMILY_MAX, coulomb=FAMILY_MAX)
        declared = found.declaration()
        makes = {"suction, declared from data": (declared, "suction"), "suction, prior": (prior_bounds, "suction"),
                 "computed torque, declared nominal": (declared, "computed-torque")}
        specs = []
        for label, (unc, kind) in makes.items():
            make = (lambda unc=unc: SuctionController(unc, traj, bandwidth=LAM, period=PERIOD, horizon=2.0)) \
                if kind == "suction" else (lambda unc=unc: ComputedTorque(unc.nominal, traj, bandwidth=LAM,
                                                                          period=PERIOD))
            specs.append(RunSpec(f"{name} | {label}", lambda: truth_plant(arm, urdf, payload), make, traj, 2.0,
                                 dict(robot=name, controller=kind, settle_time=SETTLE, payload=payload,
                                      law="dynamic" if kind == "suction" else None),
                                 simulation=dict(on_divergence="return"), model=arm))
        for spec, done in zip(specs, run_specs(specs, out)):
            runs.append(done.entry)
            shown[spec.name] = done.result
        plot_tracking_errors({k: v for k, v in shown.items() if k.startswith(name)}, out / f"{name}_errors.png",
                             title=f"{name} in MuJoCo, the truth: errors (dashed: the certificates)")
    plot_identified_boxes(boxes, out / "boxes.png")
    claims = _claims(per_arm, {r["name"]: r for r in runs})
    return write_summary(out, "declare-from-data", runs, claims,
                         fields=dict(run_name_parts=["robot", "controller"], arms=per_arm,
                                     figures=["boxes.png"] + [f"{a}_errors.png" for a in ARMS]))


def _inside(found, x) -> bool:
    """The truth's coordinates in the box, to the least-squares fit's round-off (1e-9 in ``x``)."""
    return bool(np.all(x >= found.lower - 1e-9) and np.all(x <= found.upper + 1e-9))


def _claims(per_arm: dict, by: dict) -> dict:
    arms = list(per_arm)

    def certified(a):
        r = by[f"{a} | suction, declared from data"]
        bound = r["predicted_bound"]
        vacuous = [j + 1 for j, b in enumerate(bound or []) if b > VACUOUS]
        return fact(bound is not None and r["violations_while_valid"] == 0 and not r["diverged"]
                    and (r["certified_share"] or 0) > 0,
                    f"{a}: certificate {np.round(bound, 4).tolist() if bound else None} rad (above {VACUOUS} rad, "
                    f"vacuous, on joints {vacuous or 'none'}), {r['violations_while_valid']} violations while "
                    f"certified, certified share {r['certified_share']}",
                    certified_share=r["certified_share"], violations=r["violations_while_valid"])

    def monotone(a):
        w = np.array(per_arm[a]["widths_per_log_count"])
        grew = np.diff(w, axis=0).max()
        return fact(grew <= 1e-12 and w[-1].sum() < w[0].sum(),
                    f"{a}: widths summed {np.round(w.sum(axis=1), 3).tolist()} after 1..{len(w)} logs; the "
                    f"largest growth of one {grew:.2g}", widths_summed=w.sum(axis=1).tolist())

    return {
        "declaration_encloses_the_truth": every(
            (fact(all(per_arm[a]["inside_per_log_count"]), f"{a}: truth inside after 1..3 logs: "
                  f"{per_arm[a]['inside_per_log_count']}") for a in arms), what="arms"),
        "held_back_logs_not_contradicted": every(
            (fact(per_arm[a]["held_back"]["encloses"], f"{a}: {per_arm[a]['held_back']['intervals']} intervals, "
                  f"first contradicted {per_arm[a]['held_back']['first']}, margin "
                  f"{per_arm[a]['held_back']['margin']:.3g} N·m") for a in arms), what="arms"),
        "widths_shrink_as_logs_are_added": every((monotone(a) for a in arms), what="arms"),
        "design_on_declaration_certifies_the_truth": every((certified(a) for a in arms), what="arms"),
        "declaration_certifies_tighter_than_the_prior": every(
            (compare(_max(by[f"{a} | suction, declared from data"]["predicted_bound"]), "<",
                     _max(by[f"{a} | suction, prior"]["predicted_bound"]), margin=1.1,
                     what=f"{a}: certificate max, declared vs prior (rad)") for a in arms), what="arms"),
    }


def _max(bound) -> float | None:
    return None if bound is None else float(max(bound))
