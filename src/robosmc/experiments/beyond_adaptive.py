"""Beyond the papers: a payload picked up during a repeated motion, five controllers (docs/theory.md §5).

On the LKC arm (payload declared in 0-0.5 kg, 0.3 kg picked up) and the
Panda (0-2 kg, 1.2 kg picked up), both at 1 kHz with a one-sample delay, the
plant's friction and a square-wave disturbance at its declared bound, the
links 1 + r/2 times the model's (half their declared range ``r``): computed
torque on the declared nominal, suction with the fixed declared box,
suction on the set estimated on line
(:class:`~robosmc.controllers.EstimatingSuction`), Slotine–Li adaptive
control and super-twisting, all at λ = 20 rad/s. The payload is picked up at
``PICKUP`` s, a time the estimating controller is told (its gripper closes
then); the others are not told.

Claims computed from the runs, per arm:

- ``*_estimate_contains_truth``: at every tick the estimated box contains the
  true parameter coordinates (before and after the pick-up), with the
  smallest distance of the truth to the box's ends;
- ``*_estimator_premise``: the declared ``acceleration_max`` held (no interval
  was skipped) and no strip contradicted the box;
- ``*_estimating_certificate_holds``: ``|e_i| <= B_i`` at every tick the
  estimating controller certifies (:func:`~robosmc.simulation.certified_ticks`:
  no premise failed since its certificate began; some tick must be);
- ``*_estimating_certified_share``: those ticks are at least 90% of the run,
  with where and why each certificate ended;
- ``*_fixed_box``: the fixed-box suction either certifies (and its certificate
  holds at every certified tick) or is refused with its reason;
  ``*_fixed_box_certified_share`` (where it certifies): at least 90% of the
  run, with where and why the certificate ended;
- ``panda_estimating_certificate_tighter``: over the last second, the
  estimating controller's certificate is at least 5x smaller than the fixed
  box's (the median over joints of the ratio of their largest bounds; every
  joint's ratio is written); false where the estimating bound is not
  certified at every tick of that second;
- ``lkc3_only_estimation_certifies``: on the LKC arm the fixed box is refused
  and the estimating controller certifies (with no violation at its certified
  ticks);
- ``*_adaptive_beats_computed_torque``: over the last second (the payload
  picked up 3 s before), the adaptive controller's worst error is below
  computed torque's.

The errors and chattering of every controller after the pick-up, and which
controllers guarantee anything, are top-level fields.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import AdaptiveSliding, ComputedTorque, EstimatingSuction, SuctionController, SuperTwisting
from ..estimation import coordinates
from ..models import Perturbation, load
from ..models.third_party import example_robot
from ..plots import plot_estimated_interval, plot_tracking_errors
from ..simulation import PayloadChange, Plant, certified_ticks, void_causes
from ..trajectories import Sinusoid
from ..uncertainty import ModelUncertainty, UncertaintyTooLarge
from .claims import Claim, compare, fact
from .common import save_results, write_summary
from .runs import RunSpec, run_specs

LAM, PERIOD, PICKUP, DURATION = 20.0, 1e-3, 2.0, 6.0
ACCELERATION_MAX = 200.0  # rad/s², the estimator's declared bound on |q̈| (the runs reach about 40)
# : per arm: links r, payload range (kg), the payload picked up (kg), disturbance bound (N·m), friction beyond
# the model
ARMS = {
    "lkc3": dict(links=0.02, payload=0.5, picked=0.3, disturbance=0.05, viscous=0.02, coulomb=0.05,
                 motion=((0.3, -0.2, 0.4), (0.5, 0.4, 0.6), (0.3, 0.45, 0.6))),
    "panda": dict(links=0.01, payload=2.0, picked=1.2, disturbance=0.02, viscous=0.0, coulomb=0.0,
                  motion=((0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8), (0.4, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3),
                          (0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55))),
}
CONTROLLERS = ("computed torque", "suction, fixed box", "suction, estimating", "adaptive", "super-twisting")
GUARANTEES = {"computed torque": "none", "suction, fixed box": "precision certificate (declared box)",
              "suction, estimating": "precision certificate (estimated set, tick by tick)",
              "adaptive": "none (asymptotic convergence only)", "super-twisting": "none (no precision bound)"}


def setting(name: str, out: Path, duration: float = DURATION):
    """``(model, declaration, motion, plant, true models before and after)`` of one arm."""
    cfg = ARMS[name]
    model = load(name) if name == "lkc3" else example_robot(name, out / "models")[0]
    n = model.n
    unc = ModelUncertainty.links(model, cfg["links"], payload=cfg["payload"], viscous=cfg["viscous"],
                                 coulomb=cfg["coulomb"], disturbance=cfg["disturbance"])
    offset, amplitude, frequency = cfg["motion"]
    motion = Sinusoid(offset, amplitude, frequency, duration=duration)
    f = 1 + cfg["links"] / 2
    before = Perturbation.uniform(n, mass=f, inertia=f).apply(model, name=f"{name} (links x{f:g})")
    after = Perturbation.uniform(n, mass=f, inertia=f, payload=cfg["picked"]).apply(
        model, name=f"{name} (links x{f:g}, {cfg['picked']:g} kg)")
    bound = cfg["disturbance"]

    def disturbance(t, q, qd, rng):  # a square wave at the declared bound, a phase per joint
        return bound * np.sign(np.sin(7.0 * t + np.arange(n)))

    disturbance.amplitude_bound = np.full(n, bound)  # what undeclared() compares with the declared bound

    q0, qd0, qdd0 = motion.evaluate(0.0)

    def plant(m):
        # before the run a loop held the arm on the motion: the torque acting until the first command arrives
        # (one sample of delay) is the true rigid body's at the motion's start, not zero (a zero torque drops the
        # arm for a tick, a jump the delay premise does not cover: the certificate would be void from 2 ms)
        return Plant.from_file(m, viscous_friction=m.viscous_friction + cfg["viscous"],
                               coulomb_friction=m.coulomb_friction + cfg["coulomb"], delay_samples=1,
                               disturbance=disturbance, initial_torque=m.inverse_dynamics(q0, qd0, qdd0))

    return model, unc, motion, PayloadChange(plant(before), plant(after), PICKUP), before, after


def controllers(unc: ModelUncertainty, motion) -> tuple[dict, dict]:
    """The five controllers by label, and the refusals (label -> reason) of those that could not be built."""
    kw = dict(bandwidth=LAM, period=PERIOD)
    made, refused = {}, {}
    makers = {
        "computed torque": lambda: ComputedTorque(unc.nominal, motion, **kw),
        "suction, fixed box": lambda: SuctionController(unc, motion, sampling_delay=PERIOD, **kw),
        "suction, estimating": lambda: EstimatingSuction(unc, motion, acceleration_max=ACCELERATION_MAX,
                                                         events=(PICKUP,), sampling_delay=PERIOD, **kw),
        "adaptive": lambda: AdaptiveSliding(unc, motion, **kw),
        "super-twisting": lambda: SuperTwisting(unc, motion, **kw),
    }
    for label, make in makers.items():
        try:
            made[label] = make()
        except UncertaintyTooLarge as exc:  # a refusal never stops the other runs
            refused[label] = str(exc)
    return made, refused


def certificate_check(res) -> dict:
    """``|e| <= B`` at the certified ticks (:func:`~robosmc.simulation.certified_ticks`: no premise failed since
    the certificate began): counts, the worst ratio, the certified fraction."""
    S = res.signals
    if "precision_bound" not in S:
        return {"certified_ticks": 0, "fraction": 0.0, "violations": None, "worst_ratio": None, "void_causes": []}
    ok = certified_ticks(res)
    e, B = np.abs(res.e[ok]), S["precision_bound"][ok]
    ratio = float((e / B).max()) if ok.any() else None
    return {"certified_ticks": int(ok.sum()), "fraction": float(ok.mean()), "violations": int(np.sum(e > B)),
            "worst_ratio": ratio, "void_causes": [str(c) for c in void_causes(res)]}


def containment(res, ctrl: EstimatingSuction, unc: ModelUncertainty, before, after) -> dict:
    """The truth's coordinates against the estimated box at every tick: the smallest margin (>= 0 inside)."""
    S = res.signals
    lo, hi = S["estimate_lower"], S["estimate_upper"]
    truth = np.where(res.t[:, None] < PICKUP, coordinates(unc, before), coordinates(unc, after))
    margin = np.minimum(truth - lo, hi - truth).min(axis=1)
    k = int(np.argmin(margin))
    return {"ticks": int(margin.size), "min_margin": float(margin[k]), "at": float(res.t[k]),
            "outside": int(np.sum(margin < -1e-9)), "truth_after": coordinates(unc, after).tolist(),
            "final_lower": lo[-1].tolist(), "final_upper": hi[-1].tolist()}


def payload_interval(res, unc: ModelUncertainty) -> tuple[np.ndarray, np.ndarray]:
    """The payload's estimated interval (kg) per tick: the payload direction is ``m = m_max/2 (1 + x)``."""
    j = [k for k, lab in enumerate(unc.labels) if lab.startswith("payload")][0]
    half = unc.payload / 2
    S = res.signals
    return half * (1 + S["estimate_lower"][:, j]), half * (1 + S["estimate_upper"][:, j])


def _after(res, key: str = "e") -> np.ndarray:
    sel = res.t >= PICKUP
    return np.abs(res.e[sel]) if key == "e" else res.tau[sel]


def simulate_arm(name: str, made: dict, plant, motion, unc: ModelUncertainty, duration: float):
    """Run every controller: ``(results, run entries, fields)`` with the errors and chattering after the pick-up
    and each certificate's check."""
    params = {"declaration": unc.describe(), "bandwidth": LAM, "pickup_time": PICKUP,
              "picked_payload": ARMS[name]["picked"], "delay_samples": 1,
              "trajectory": {"offset": motion.offset, "amplitude": motion.amplitude, "frequency": motion.frequency,
                             "duration": duration}}
    specs = [RunSpec(f"{name} {label}", lambda: plant, lambda ctrl=ctrl: ctrl, motion, duration,
                     dict(robot=name, controller=ctrl.name, settle_time=0.3, payload=ARMS[name]["picked"]),
                     params=lambda ctrl: params)
             for label, ctrl in made.items()]
    done = run_specs(specs)  # saved by run(), with the arm's kinematics
    results, runs, fields = {}, [r.entry for r in done], {"after_pickup": {}, "certificate": {}}
    for label, run in zip(made, done):
        res = results[label] = run.result
        tau = _after(res, "tau")
        fields["after_pickup"][label] = {
            "max_error": _after(res).max(axis=0).tolist(),
            "max_error_last_second": np.abs(res.e[res.t >= duration - 1.0]).max(axis=0).tolist(),
            "chattering": float(np.abs(np.diff(tau, axis=0)).sum() / (duration - PICKUP)),
        }
        if "precision_bound" in res.signals:
            fields["certificate"][label] = certificate_check(res)
    return results, runs, fields


def estimation_claims(name: str, est, ctrl: EstimatingSuction, unc: ModelUncertainty, before, after, fields: dict,
                      out: Path) -> dict[str, Claim]:
    """The estimating controller's claims (containment, premises, certificate), its fields and payload figure."""
    c = containment(est, ctrl, unc, before, after)
    d = ctrl.estimator.describe()
    fields.update(containment=c, estimator=d, designs=ctrl.describe()["designs"])
    k = fields["certificate"]["suction, estimating"]
    claims = {
        f"{name}_estimate_contains_truth": fact(
            c["outside"] == 0 and c["ticks"] > 0,
            f"truth inside the estimated box at {c['ticks'] - c['outside']} of {c['ticks']} ticks; smallest "
            f"margin "
            f"{c['min_margin']:.3g} (in box coordinates) at t = {c['at']:.3g} s", **c),
        f"{name}_estimator_premise": fact(
            d["premise_failures"] == 0 and d["contradictions"] == 0 and d["intervals_used"] > 0,
            f"{d['intervals_used']} intervals used, {d['premise_failures']} skipped for |dq/dt| above "
            f"acceleration_max = {ACCELERATION_MAX:g} rad/s^2 x T, {d['contradictions']} contradictions; largest "
            f"mean acceleration {float(np.abs(np.diff(est.qd, axis=0)).max() / PERIOD):.3g} rad/s^2",
            intervals=d["intervals_used"], skipped=d["premise_failures"], contradictions=d["contradictions"]),
        f"{name}_estimating_certificate_holds": fact(
            k["violations"] == 0 and k["certified_ticks"] > 0,
            f"|e| <= B at {k['certified_ticks'] - (k['violations'] or 0)} of {k['certified_ticks']} "
            f"certified ticks (worst |e|/B {k['worst_ratio']:.3g})" if k["certified_ticks"] else
            "empty selection: no tick certified, nothing was tested", **k),
        f"{name}_estimating_certified_share": fact(
            k["fraction"] >= 0.9,
            f"{100 * k['fraction']:.1f}% of the run certified (needs >= 90%); the certificate was interrupted: "
            f"{'; '.join(k['void_causes']) or 'never'}", **k),
    }
    lo, hi = payload_interval(est, unc)
    m_true = np.where(est.t < PICKUP, 0.0, ARMS[name]["picked"])
    plot_estimated_interval(est.t, lo, hi, m_true, out / f"{name}_payload_interval.png",
                            title=f"{name}: estimated payload interval (set-membership), truth in black",
                            ylabel="payload (kg)", events=(PICKUP,))
    fields["payload_interval_final"] = [float(lo[-1]), float(hi[-1])]
    return claims


def comparison_claims(name: str, results: dict, refused: dict, fields: dict, duration: float) -> dict[str, Claim]:
    """The fixed box (certifies or is refused), the estimating certificate's ratio to it, adaptive against
    computed torque."""
    claims: dict[str, Claim] = {}
    est = results.get("suction, estimating")
    if "suction, fixed box" in results:
        k = fields["certificate"]["suction, fixed box"]
        claims[f"{name}_fixed_box"] = fact(k["violations"] == 0 and k["certified_ticks"] > 0,
                                           f"fixed box certifies {100 * k['fraction']:.1f}% of the run; |e| "
                                           f"<= B at "
                                           f"every certified tick: {k['violations'] == 0}", **k)
        claims[f"{name}_fixed_box_certified_share"] = fact(
            k["fraction"] >= 0.9, f"{100 * k['fraction']:.1f}% of the run certified (needs >= 90%); the "
            f"certificate was interrupted: {'; '.join(k['void_causes']) or 'never'}", **k)
    else:
        claims[f"{name}_fixed_box"] = fact("suction, fixed box" in refused,
                                           f"fixed box refused: {refused.get('suction, fixed box', '?')}")
    if "suction, fixed box" in results and est is not None:
        last = est.t >= duration - 1.0
        Bf = results["suction, fixed box"].signals["precision_bound"][last].max(axis=0)
        Be = est.signals["precision_bound"][last].max(axis=0)
        ratio = Bf / Be
        fields["certificate_ratio_per_joint"] = ratio.tolist()
        fields["certificate_last_second"] = {"fixed": Bf.tolist(), "estimating": Be.tolist()}
        held = certified_ticks(est)[last]
        if held.all():
            claims[f"{name}_estimating_certificate_tighter"] = compare(
                float(np.median(ratio)), ">", 1.0, margin=5.0,
                what=f"median over joints of (fixed box's / estimating's largest bound in the last second); per "
                     f"joint {np.round(ratio, 2).tolist()}")
        else:  # a bound not certified is no certificate, however small
            claims[f"{name}_estimating_certificate_tighter"] = fact(
                False, f"the estimating controller's bound is certified at {100 * held.mean():.1f}% of the last "
                       f"second's ticks: no certificate to compare (its stated bound is "
                       f"{np.round(ratio, 2).tolist()} times smaller per joint)", ratio=ratio.tolist())
    if "computed torque" in results and "adaptive" in results:
        last = [float(np.abs(results[k].e[results[k].t >= duration - 1.0]).max()) for k in ("adaptive",
                                                                                             "computed torque")]
        claims[f"{name}_adaptive_beats_computed_torque"] = compare(
            last[0], "<", last[1], what="worst |e| over the last second (rad), adaptive vs computed torque")
    return claims


def run_arm(name: str, out: Path, duration: float = DURATION) -> tuple[list, dict, dict, dict, object]:
    """Every controller on one arm: ``(run entries, claims, fields, results, the arm's model)``."""
    model, unc, motion, plant, before, after = setting(name, out, duration)
    made, refused = controllers(unc, motion)
    results, runs, fields = simulate_arm(name, made, plant, motion, unc, duration)
    fields["refused"] = refused
    claims: dict[str, Claim] = {}
    if "suction, estimating" in results:
        claims.update(estimation_claims(name, results["suction, estimating"], made["suction, estimating"], unc,
                                        before, after, fields, out))
    claims.update(comparison_claims(name, results, refused, fields, duration))
    fields["guarantees"] = {label: ("refused: " + refused[label]) if label in refused else GUARANTEES[label]
                            for label in CONTROLLERS}
    plot_tracking_errors(results, out / f"{name}_errors.png",
                         title=f"{name}: error (solid) and certificate (dashed), payload picked up at "
                               f"{PICKUP:g} s")
    return runs, claims, fields, results, model


def run(out: Path, *, arms=("lkc3", "panda"), duration: float = DURATION) -> Path:
    """Run every arm, write ``out/summary.json``, the figures and the results; return the summary path."""
    out = Path(out)
    runs, claims, fields = [], {}, {}
    for name in arms:
        r, c, f, res, model = run_arm(name, out, duration)
        runs += r
        claims.update(c)
        fields[name] = f
        save_results(out, {f"{name} {label}": v for label, v in res.items()}, model)  # for report.html
    if "lkc3" in fields:
        f = fields["lkc3"]
        k = f["certificate"].get("suction, estimating", {"fraction": 0.0})
        claims["lkc3_only_estimation_certifies"] = fact(
            "suction, fixed box" in f["refused"] and k.get("certified_ticks", 0) > 0 and k.get("violations") == 0,
            f"fixed box refused: {'suction, fixed box' in f['refused']}; the estimating controller certifies "
            f"{100 * k['fraction']:.1f}% of the run, {k.get('violations')} violations at its certified ticks "
            f"(how much of the run: lkc3_estimating_certified_share)")
    return write_summary(out, "beyond-adaptive", runs, claims,
                         fields=dict(bandwidth=LAM, period=PERIOD, pickup_time=PICKUP, duration=duration,
                                     acceleration_max=ACCELERATION_MAX, arms=fields))
