"""Lee, Kwon & Choi's simulation (their Fig. 3) reproduced: the hybrid multirate controller.

docs/theory.md §4 exactly: the lkc3 arm; the plant's masses, lengths (with them the
centres of mass) and inertias 1.01 x the model's; a payload of 0, 0.3 or
0.5 kg at the tip unknown to the model; the 2-s cycloidal trajectory;
T_α = 1 ms, T_β ∈ {10, 50} ms; K_v = 50 I, K_p = 100 I, k_s = 100, k_o = 20,
γ = 0.1, Δ = 0.01. All six cases, and the same six plants under

- computed torque with the same K_v, K_p and no sliding term, at 1 kHz;
- Slotine's suction controller at a comparable bandwidth: λ = 10 rad/s
  (``(p + λ)²`` has the same ``K_p = λ² = 100`` as ``p² + 50p + 100``), exact
  gains, dynamic balance, declared links ±3% (covering the 1% parameter
  errors and, approximately, the 1% length errors the link-parameter model
  cannot represent) and a payload of 0-0.05 kg: the 0.3 and 0.5 kg plants
  are outside that declaration (a larger payload range cannot be declared
  for this light arm: the bounds of ``R⁻¹R̂`` diverge), and are flagged so.

The guarantees: the paper's ε of (15) (astronomical for these gains) and
the L1 bound of the error filter; N and M of (32)-(33) over the L1 tube
(radius ``l1_state γ``, :func:`robosmc.design.search_N_M`, 300 seeded
samples and 3 local polishes each); Theorems 1 and 2; and the smallest γ of
a grid for which Theorem 1 holds, if any.

Claims (Fig. 3, qualitative in the paper; computed here):

- ``very_good_tracking_0kg_10ms``: max |e| below 1 mrad at 0 kg, 10 ms;
- ``error_larger_at_50ms``: for every payload the max error norm is larger
  at T_β = 50 ms than at 10 ms;
- ``robust_with_payload_error``: at 0.3 and 0.5 kg the hybrid controller's
  max error is below a tenth of computed torque's with the same gains;
- ``smooth_torque_small_chattering``: in every case the torque's
  high-frequency part (τ minus its 20-ms moving average) stays below 5% of
  the arm's peak torque: chattering may be there, but small. The
  sign changes of τ_c per second are reported too: at 0 kg and Δ = 0.01 the
  smoothed switching term has slope ``k_o/Δ = 2000 s⁻¹`` near ``s = 0``,
  and the 1 kHz loop then chatters at small amplitude (real sampled-data
  chattering; a run with Δ = 0.1 is added to show the dependence).

Lemma 1 and the reaching phase (not in the paper's simulation):

- ``lemma1_bound_holds_at_0kg``: (13) with ``x = [q; q̇]`` along the 0-kg,
  10-ms run, with γ the run's own largest ``‖s‖``;
- ``reaching_time_as_28_predicts``: started with ``‖s(0)‖ = 5γ`` (a
  velocity offset), ``‖s‖`` enters the layer within 25% of the closed-form
  time of (28) without disturbance, and stays;
- ``lemma1_bound_holds_while_reaching``: (13) over that reaching phase. The
  bound grows at ``‖A‖ = 112 s⁻¹``: at the 9-ms reaching time it allows 2.7
  where the run deviates 0.33 from its equivalent trajectory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.linalg import expm

from ..controllers import ComputedTorque, LKCController, SuctionController
from ..controllers.lkc import PAPER_COST, feedback_operations
from ..design import check_theorems, filter_bound, filter_matrix, lemma1_bound, reaching_time, search_N_M
from ..models import Perturbation, load
from ..plots import plot_error_norm, plot_signal_norm, plot_torques
from ..simulation import Plant
from ..trajectories import lkc_trajectory
from ..uncertainty import ModelUncertainty
from .claims import compare, every, fact
from .common import write_summary
from .extra import EXTRA_PREFIX, extra_specs, load_extra
from .runs import RunSpec, by_name, run_specs

KV, KP, KS, KO, GAMMA, DELTA = 50.0, 100.0, 100.0, 20.0, 0.1, 0.01
T_ALPHA, T_BETAS, PAYLOADS = 1e-3, (0.01, 0.05), (0.0, 0.3, 0.5)
DURATION = 2.0
GAMMA_GRID = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
SUCTION_LAMBDA = 10.0


def true_plant(payload: float):
    """The plant of docs/theory.md §4: 1.01 x every mass, length and inertia, and the payload."""
    arm = load("lkc3")
    return Perturbation.uniform(arm.n, mass=1.01, com=1.01, inertia=1.01, length=1.01, payload=payload).apply(
        arm, name=f"lkc3 (1% errors, {payload:g} kg)")


def high_frequency_ratio(tau: np.ndarray, period: float, window: float = 0.02) -> float:
    """``max_i max_t |τ_i - movavg(τ_i)|`` over the peak torque of the arm, ``max_{i,t} |τ_i|``.

    The moving average spans ``window`` s (edges cut). Normalising by the
    arm's peak torque, not each joint's, keeps a joint with almost no torque
    (the waist here, ~0.1 N·m) from turning a 0.006 N·m ripple into "100%".
    """
    w = max(int(round(window / period)), 1)
    kernel = np.ones(w) / w
    core = slice(w, tau.shape[0] - w)
    ripple = max(np.abs(tau[core, i] - np.convolve(tau[:, i], kernel, mode="same")[core]).max()
                 for i in range(tau.shape[1]))
    return float(ripple / max(np.abs(tau).max(), 1e-12))


def sign_changes_per_second(x: np.ndarray, duration: float) -> float:
    """Mean over joints of the sign changes per second of each column of ``x``."""
    return float(np.mean(np.count_nonzero(np.diff(np.sign(x), axis=0) != 0, axis=0)) / duration)


def theorems(ctrl: LKCController, true, fb, *, gamma: float, seed: int) -> dict:
    """N, M over the L1 tube for this γ, and both theorems."""
    ts = search_N_M(ctrl, true, radius=fb.l1_state * gamma, gamma=gamma, samples=300, polish=3, seed=seed)
    th = check_theorems(ts.N, ts.M, ks=KS, ko=KO, Delta=DELTA, gamma=gamma)
    return {"N": ts.N, "M": ts.M, "ko_interval": [th.ko_min, th.ko_max], "theorem1": th.theorem1,
            "theorem2_ko_min": th.theorem2_ko_min, "theorem2": th.theorem2, "N_at": ts.N_at, "M_at": ts.M_at,
            "evaluations": ts.evaluations, "tube_radius": ts.radius, "seed": seed}


def _behaviour(res) -> dict:
    """‖s‖ against γ, and where the torque chatters: the fields every hybrid run reports."""
    sn = res.signals["s_norm"][:, 0]
    return dict(max_s_norm=float(sn.max()), s_within_gamma=bool(sn.max() <= GAMMA),
                max_error_norm=float(np.max(np.linalg.norm(res.e, axis=1))),
                feedback_sign_changes_per_second=sign_changes_per_second(res.signals["tau_c"], DURATION),
                high_frequency_ratio=high_frequency_ratio(res.tau, T_ALPHA))


def _hybrid(arm, traj, *, slow: float, ks: float = KS, ko: float = KO, delta: float = DELTA):
    """The hybrid controller of the paper's gains (``ks``, ``ko``, Δ changed for an ablation or a sensitivity)."""
    return lambda: LKCController(arm, traj, fast_period=T_ALPHA, slow_period=slow, Kv=KV, Kp=KP, ks=ks, ko=ko,
                                 Delta=delta, gamma=GAMMA, precompute=True)


def _hybrid_spec(arm, traj, fb, payload: float, Tb: float) -> RunSpec:
    """One grid point of the hybrid controller, with its stability conditions (Theorems 1, 2) in its entry."""
    true = true_plant(payload)

    def conditions(ctrl, res):
        th = theorems(ctrl, true, fb, gamma=GAMMA, seed=int(100 * payload + 1000 * Tb))
        smallest = next((g for g in GAMMA_GRID if theorems(ctrl, true, fb, gamma=g, seed=1)["theorem1"]), None)
        return dict(**_behaviour(res), theorems=th, smallest_gamma_theorem1=smallest, epsilon_15=fb.epsilon,
                    log10_epsilon_15=fb.log10_epsilon,
                    l1_bound={"state": fb.l1_state * GAMMA, "error": (fb.l1_error * GAMMA).tolist(),
                              "velocity": (fb.l1_velocity * GAMMA).tolist()},
                    filter={"g": fb.g, "kappa": fb.kappa, "mu": fb.mu, "decay_rate": fb.decay_rate})

    return RunSpec(
        f"lkc payload={payload:g} T_beta={Tb:g}", lambda: Plant(true), _hybrid(arm, traj, slow=Tb), traj, DURATION,
        dict(robot="lkc3", controller="lkc-hybrid", settle_time=0.0, payload=payload, T_beta=Tb),
        params=lambda ctrl: {"controller": ctrl.describe(), "plant": "1.01 x masses, lengths, inertias",
                             "payload": payload},
        extra=conditions, model=arm)


def _grid(arm, traj, fb) -> list[RunSpec]:
    """The payload x T_β grid: the hybrid controller and computed torque at each point, suction per payload."""
    unc = ModelUncertainty.links(arm, 0.03, payload=0.05)
    specs = []
    for payload in PAYLOADS:
        true = true_plant(payload)
        for Tb in T_BETAS:
            specs.append(_hybrid_spec(arm, traj, fb, payload, Tb))
            specs.append(RunSpec(
                f"computed torque payload={payload:g} T_beta={Tb:g}", lambda true=true: Plant(true),
                lambda: ComputedTorque(arm, traj, period=T_ALPHA, Kv=KV, Kp=KP), traj, DURATION,
                dict(robot="lkc3", controller="computed-torque", settle_time=0.0, payload=payload, T_beta=Tb),
                model=arm))
        specs.append(RunSpec(
            f"suction payload={payload:g}", lambda true=true: Plant(true),
            lambda: SuctionController(unc, traj, bandwidth=SUCTION_LAMBDA, period=T_ALPHA, gains="exact",
                                      balance="dynamic"), traj, DURATION,
            dict(robot="lkc3", controller="suction", law="dynamic", settle_time=0.0, payload=payload,
                 outside_declared_bounds=payload > 0.05, expect_violation=payload > 0.05), model=arm))
    return specs


#: "error larger at 50 ms": by at least this factor (on max ‖e‖); at 0 kg measured 1.67x, with payload 1.001x
SLOW_MARGIN = 1.2
#: "very good tracking": max |e| below this (rad)
GOOD_TRACKING = 1e-3


#: the hybrid law's feedback written as a PID on e: u = -(Kv + ks) ė - (Kp + ks Kv) e - ks Kp ∫e - (k_o term)
EFFECTIVE = {"Kv": KV + KS, "Kp": KP + KS * KV, "Ki": KS * KP}


def _ablations(arm, traj) -> list[RunSpec]:
    """The same grid without the sliding term (k_o = 0), without the linear one (k_s = 0), and computed torque
    with integral action at the hybrid law's effective gains (:data:`EFFECTIVE`): what carries the result."""
    specs = []
    for payload in PAYLOADS:
        true = true_plant(payload)
        for tag, ks, ko in (("ko=0", KS, 0.0), ("ks=0", 0.0, KO)):
            for Tb in T_BETAS:
                specs.append(RunSpec(
                    f"lkc {tag} payload={payload:g} T_beta={Tb:g}", lambda true=true: Plant(true),
                    _hybrid(arm, traj, slow=Tb, ks=ks, ko=ko), traj, DURATION,
                    dict(robot="lkc3", controller=f"lkc-hybrid ({tag})", settle_time=0.0, payload=payload,
                         T_beta=Tb),
                    params=lambda ctrl, payload=payload: {"controller": ctrl.describe(), "payload": payload},
                    extra=lambda ctrl, res: _behaviour(res), simulation=dict(on_divergence="return"), model=arm))
        specs.append(RunSpec(
            f"computed torque PID (effective gains) payload={payload:g}", lambda true=true: Plant(true),
            lambda: ComputedTorque(arm, traj, period=T_ALPHA, **EFFECTIVE), traj, DURATION,
            dict(robot="lkc3", controller="computed-torque (effective gains)", settle_time=0.0, payload=payload),
            simulation=dict(on_divergence="return"), model=arm))
    return specs


def _ablation_claims(runs: list) -> dict:
    """What the ablations show, per payload at T_β = 10 ms: the sliding term's share, the linear term's, the
    hybrid law against a computed torque as stiff as it; and where the torque chatters."""
    by = {(r["controller"], r["payload"], r["T_beta"]): r for r in runs}

    def err(ctrl, p, tb=0.01):
        r = by.get((ctrl, p, tb if not ctrl.startswith("computed-torque (") else None))
        return None if r is None or r["diverged"] else max(r["max_error"])

    loaded = [p for p in PAYLOADS if p > 0]
    chatter = {p: by[("lkc-hybrid", p, 0.01)]["feedback_sign_changes_per_second"] for p in PAYLOADS}
    return {
        "sliding_term_reduces_error": every(
            (compare(err("lkc-hybrid", p), "<", err("lkc-hybrid (ko=0)", p), margin=ABLATION_MARGIN,
                     what=f"{p:g} kg: max |e| with vs without the k_o term (rad)") for p in PAYLOADS),
            what="payloads, T_beta 10 ms"),
        "linear_term_carries_robustness": every(
            (compare(err("lkc-hybrid (ks=0)", p), ">", err("lkc-hybrid", p), margin=10.0,
                     what=f"{p:g} kg: max |e| without vs with the k_s term (rad)") for p in loaded),
            what="payloads 0.3, 0.5 kg, T_beta 10 ms"),
        "hybrid_beats_computed_torque_at_its_effective_gains": every(
            (compare(err("lkc-hybrid", p), "<", err("computed-torque (effective gains)", p),
                     what=f"{p:g} kg: hybrid vs PID computed torque at (Kv, Kp, Ki) = "
                          f"({EFFECTIVE['Kv']:g}, {EFFECTIVE['Kp']:g}, {EFFECTIVE['Ki']:g}), max |e| (rad)")
             for p in PAYLOADS), what="payloads"),
        # the paper attributes chattering to payload error (and long T_β): the feedback torque's sign changes
        "chattering_grows_with_payload_error": every(
            (compare(chatter[p], ">", chatter[0.0], what=f"feedback sign changes per second, {p:g} kg vs 0 kg")
             for p in loaded), what="payloads 0.3, 0.5 kg"),
    }


#: "the sliding term reduces the error": by at least this factor
ABLATION_MARGIN = 1.2


#: the reaching run starts this far off the layer: ‖s(0)‖ = REACH_START γ, a velocity offset (e(0) = 0)
REACH_START = 5.0
#: "the reaching time is as (28) predicts": simulated within this fraction of the undisturbed (28)
REACH_TOLERANCE = 0.25


def _filter_deviation(res, x0_gap: np.ndarray) -> np.ndarray:
    """``‖x(t) - x*(t)‖`` for ``x = [q; q̇]`` and the equivalent trajectory (6) from ``x*(0) = x(0)``:
    ``x* - x_d = e^{At} (x(0) - x_d(0))``."""
    n = res.e.shape[1]
    A = filter_matrix(KV * np.eye(n), KP * np.eye(n))
    star = np.stack([expm(A * t) @ x0_gap for t in res.t])
    return np.linalg.norm(np.hstack([res.e, res.ed]) - star, axis=1)


def lemma1_check(res, *, t_end: float | None = None) -> dict:
    """Lemma 1 (13) on a run: ``‖x(t) - x*(t)‖ <= 2γ e^{‖A‖t}`` with ``x = [q; q̇]``, ``x*(0) = x(0)``, and
    ``γ`` the largest ``‖s‖`` of the run up to ``t_end`` (the smallest γ for which the premise holds there);
    the bound's own γ = 0.1 too. Also how long the bound stays below 1 rad (its finite-time window)."""
    keep = slice(None) if t_end is None else res.t <= t_end + 1e-12
    x0_gap = np.concatenate([res.e[0], res.ed[0]])
    dev = _filter_deviation(res, x0_gap)[keep]
    t = res.t[keep]
    s_max = float(res.signals["s_norm"][keep, 0].max())
    n = res.e.shape[1]
    bound = lemma1_bound(KV * np.eye(n), KP * np.eye(n), s_max, t)
    norm_A = float(np.linalg.norm(filter_matrix(KV * np.eye(n), KP * np.eye(n)), 2))  # the bound's growth rate
    return {"gamma_used": s_max, "premise_s_within_paper_gamma": bool(s_max <= GAMMA), "norm_A": norm_A,
            "max_ratio": float(np.max(dev / bound)),
            "max_ratio_paper_gamma": float(np.max(dev / lemma1_bound(KV * np.eye(n), KP * np.eye(n), GAMMA, t))),
            "max_deviation": float(dev.max()),
            "bound_exceeds_1_rad_after": float(np.log(1 / (2 * GAMMA)) / norm_A),  # paper's γ: 14 ms
            "bound_exceeds_1_rad_after_gamma_used": float(max(np.log(1 / (2 * s_max)), 0.0) / norm_A)}


def _reach_start(n: int) -> np.ndarray:
    """``s(0)`` of the reaching run: :data:`REACH_START` γ along ``(1, ..., 1)``."""
    return REACH_START * GAMMA * np.ones(n) / np.sqrt(n)


def reaching_spec(arm, traj) -> RunSpec:
    """The reaching run: 0 kg, T_β = 10 ms, started with ``ṡ``-free offset ``ė(0) = s(0)``
    (:func:`_reach_start`)."""
    s0 = _reach_start(arm.n)
    q0, qd0, _ = traj.evaluate(0.0)
    s0_norm = float(np.linalg.norm(s0))
    return RunSpec(f"lkc reaching payload=0 T_beta=0.01 s0={s0_norm:g}", lambda: Plant(true_plant(0.0)),
                   _hybrid(arm, traj, slow=0.01), traj, 0.2,
                   dict(robot="lkc3", controller="lkc-hybrid (reaching)", settle_time=0.0, payload=0.0,
                        T_beta=0.01),
                   params=lambda ctrl: {"s0_norm": s0_norm}, extra=lambda ctrl, res: _behaviour(res),
                   simulation=dict(q0=q0, qd0=qd0 + s0), model=arm)


def reaching_check(res) -> dict:
    """The reaching phase of the run of :func:`reaching_spec`: the simulated time to ``‖s‖ <= γ`` against (28)
    without disturbance (:func:`robosmc.design.reaching_time`), and Lemma 1 (13) over the reaching phase (with γ
    the largest ``‖s‖`` there): the bound at the reaching time against the deviation the run has then."""
    s0_norm = float(np.linalg.norm(_reach_start(res.e.shape[1])))
    sn = res.signals["s_norm"][:, 0]
    inside = np.flatnonzero(sn <= GAMMA)
    t_sim = float(res.t[inside[0]]) if inside.size else None
    t_pred = reaching_time(s0_norm, GAMMA, ks=KS, ko=KO, Delta=DELTA)
    out = {"s0_norm": s0_norm, "simulated": t_sim, "predicted_28": t_pred,
           "stays_inside_after": bool(inside.size and np.all(sn[inside[0]:] <= GAMMA))}
    if t_sim is not None:
        lem = lemma1_check(res, t_end=t_sim)
        n_A = lem["norm_A"]
        out["lemma1"] = dict(lem, bound_at_reaching=float(2 * lem["gamma_used"] * np.exp(n_A * t_sim)),
                             deviation_at_reaching=float(_filter_deviation(
                                 res, np.concatenate([res.e[0], res.ed[0]]))[inside[0]]))
    return out


def _ablation_table(runs: list) -> dict:
    """Per payload (T_β = 10 ms): max |e| of the hybrid law, without k_o, without k_s, and of computed torque
    at the effective gains; the 50-ms / 10-ms error ratio; the feedback's sign changes per second."""
    by = {(r["controller"], r["payload"], r["T_beta"]): r for r in runs}

    def err(key):
        r = by.get(key)
        return None if r is None else (None if r["diverged"] else max(r["max_error"]))

    out = {}
    for p in PAYLOADS:
        out[f"{p:g} kg"] = {
            "hybrid": err(("lkc-hybrid", p, 0.01)), "without_ko": err(("lkc-hybrid (ko=0)", p, 0.01)),
            "without_ks": err(("lkc-hybrid (ks=0)", p, 0.01)),
            "computed_torque_effective_gains": err(("computed-torque (effective gains)", p, None)),
            "computed_torque_paper_gains": err(("computed-torque", p, 0.01)),
            "error_ratio_50ms_10ms": by[("lkc-hybrid", p, 0.05)]["max_error_norm"]
            / by[("lkc-hybrid", p, 0.01)]["max_error_norm"],
            "feedback_sign_changes_per_second": {f"{tb:g} s": by[("lkc-hybrid", p, tb)]
                                                 ["feedback_sign_changes_per_second"] for tb in T_BETAS}}
    return out


def _claims(runs: list, results: dict) -> dict:
    """The paper's Fig. 3 statements, computed from the grid, each with the numbers it compares."""
    by = {(r["controller"], r["payload"], r["T_beta"]): r for r in runs}

    def err(key):
        return max(by[key]["max_error"])

    def norm(p, tb):
        return float(np.max(np.linalg.norm(results[f"lkc payload={p:g} T_beta={tb:g}"].result.e, axis=1)))

    lkc = [r for r in runs if r["controller"] == "lkc-hybrid"]
    slower = {p: compare(norm(p, 0.05), ">", norm(p, 0.01), margin=SLOW_MARGIN,
                         what=f"{p:g} kg: max ||e|| at T_beta 50 ms vs 10 ms (rad)") for p in PAYLOADS}
    def within(p, tb):
        r = by[("lkc-hybrid", p, tb)]
        return fact(r["s_within_gamma"],
                    f"{p:g} kg, T_beta {tb:g}: max ||s|| {r['max_s_norm']:.3g} vs gamma {GAMMA:g}",
                    max_s_norm=r["max_s_norm"], gamma=GAMMA)

    gamma = {p: every((within(p, tb) for tb in T_BETAS), what=f"{p:g} kg: ||s|| <= gamma (Theorem 1's set)")
             for p in PAYLOADS}
    return {
        "very_good_tracking_0kg_10ms": compare(err(("lkc-hybrid", 0.0, 0.01)), "<", GOOD_TRACKING,
                                               what="0 kg, 10 ms: max |e| (rad) vs 1 mrad"),
        "error_larger_at_50ms": slower[0.0],
        "error_larger_at_50ms_with_payload": every((slower[p] for p in PAYLOADS if p > 0),
                                                   what="payloads 0.3, 0.5 kg"),
        "robust_with_payload_error": every(
            (compare(err(("lkc-hybrid", p, tb)), "<", err(("computed-torque", p, tb)), margin=10.0,
                     what=f"{p:g} kg, {tb:g} s: hybrid vs computed torque max |e| (rad)")
             for p in PAYLOADS if p > 0 for tb in T_BETAS), what="payload cases"),
        "smooth_torque_small_chattering": every((compare(r["high_frequency_ratio"], "<", 0.05,
                                                         what=f"{r['name']}: high-frequency torque ratio")
                                                 for r in lkc), what="hybrid runs"),
        "s_within_gamma_0kg": gamma[0.0],
        "s_within_gamma_with_payload": every((gamma[p] for p in PAYLOADS if p > 0), what="payloads 0.3, 0.5 kg"),
    }


def _lemma_and_reaching(arm, traj, grid: dict, runs: list, claims: dict, out: Path) -> tuple[dict, dict]:
    """Lemma 1 on the 0-kg run and the reaching run: their claims added to ``claims``, the run's entry to
    ``runs`` (and its result saved); returns the two summaries."""
    lemma1 = lemma1_check(grid["lkc payload=0 T_beta=0.01"].result)
    claims["lemma1_bound_holds_at_0kg"] = every(
        [fact(lemma1["premise_s_within_paper_gamma"], "0 kg, 10 ms: ||s|| <= gamma at every tick (the premise)"),
         compare(lemma1["max_ratio"], "<", 1.0, what="0 kg, 10 ms: max_t ||x - x*|| / (2 max||s|| e^(||A|| t))")],
        what="Lemma 1 (13)")
    (run_r,) = run_specs([reaching_spec(arm, traj)], out)
    reaching = reaching_check(run_r.result)
    runs.append(run_r.entry)
    t_sim, t_pred = reaching["simulated"], reaching["predicted_28"]
    t_txt = "never" if t_sim is None else f"{t_sim:.4g} s"
    claims["reaching_time_as_28_predicts"] = every(
        [fact(t_sim is not None and reaching["stays_inside_after"],
              f"||s|| reaches gamma at {t_txt} and stays inside"),
         compare(None if t_sim is None else abs(t_sim / t_pred - 1), "<", REACH_TOLERANCE,
                 what=f"|t_reach simulated {t_txt} / predicted {t_pred:.4g} s - 1|")],
        what=f"reaching from ||s(0)|| = {reaching['s0_norm']:g}")
    lem_r = reaching.get("lemma1", {})
    claims["lemma1_bound_holds_while_reaching"] = compare(
        lem_r.get("max_ratio"), "<", 1.0, what="reaching phase: max_t ||x - x*|| / (2 max||s|| e^(||A|| t))")
    return lemma1, reaching


def run(out: Path, extra=None) -> Path:
    """Run the grid, write ``out/summary.json`` and the figures; return the summary path.

    ``extra``: a file of ``[[controllers]]`` tables, or the tables (:mod:`robosmc.experiments.extra`): each runs
    on the grid's three plants, its runs are added to the rows and its 0.3-kg run to every figure; the claims
    are the paper's controllers' only, on the same runs."""
    out = Path(out)
    extras = load_extra(extra) if extra is not None else []  # refused before any run
    arm, traj = load("lkc3"), lkc_trajectory()
    fb = filter_bound(KV * np.eye(3), KP * np.eye(3))
    grid = by_name(run_specs(_grid(arm, traj, fb), out))
    runs = [r.entry for r in grid.values()]
    claims = _claims(runs, grid)
    # sensitivity: the same 0-kg, 10-ms case with a wider smoothing Δ = 0.1
    (wide,) = run_specs([RunSpec(
        "lkc payload=0 T_beta=0.01 Delta=0.1", lambda: Plant(true_plant(0.0)),
        _hybrid(arm, traj, slow=0.01, delta=0.1), traj, DURATION,
        dict(robot="lkc3", controller="lkc-hybrid", settle_time=0.0, payload=0.0, T_beta=0.01),
        extra=lambda ctrl, res: _behaviour(res), model=arm)], out)
    ab_runs = [r.entry for r in run_specs(_ablations(arm, traj), out)]
    grid_entries = list(runs)  # the Δ = 0.1 sensitivity run is no grid point
    runs.append(wide.entry)
    claims.update(_ablation_claims(grid_entries + ab_runs))
    table = _ablation_table(grid_entries + ab_runs)
    runs += ab_runs
    results = {name: run.result for name, run in grid.items()}
    lemma1, reaching = _lemma_and_reaching(arm, traj, grid, runs, claims, out)
    published = {"0 kg, 10 ms": results["lkc payload=0 T_beta=0.01"],
                 "0.3 kg, 10 ms": results["lkc payload=0.3 T_beta=0.01"],
                 "0.5 kg, 50 ms": results["lkc payload=0.5 T_beta=0.05"]}
    if extras:  # the same three plants; the claims above were computed before, from the paper's runs
        plants = {f"payload={p:g}": (lambda p=p: Plant(true_plant(p)), dict(payload=p)) for p in PAYLOADS}
        done = by_name(run_specs(extra_specs(extras, model=arm, trajectory=traj, horizon=DURATION,
                                             plants=plants, robot="lkc3"), out))
        runs += [r.entry for r in done.values()]
        published.update({name[len(EXTRA_PREFIX):].replace(" payload=0.3", ", 0.3 kg"): r.result
                          for name, r in done.items() if name.endswith("payload=0.3")})
    plot_error_norm(published, out / "error_norm.png", title="LKC Fig. 3: tracking error norm (hybrid controller)")
    plot_torques(published, out / "torques.png", title="LKC Fig. 3: joint torques")
    plot_signal_norm(published, "s_norm", out / "s_norm.png", level=GAMMA, ylabel="‖s‖",
                     title="LKC: ‖s‖ against γ = 0.1 (dashed)")
    ops, n = feedback_operations(arm.n), arm.n
    cost = {"paper": PAPER_COST, "feedback_operations_ours": ops, "count_ratio_paper": 132 * n / (2 * n + 6),
            "count_ratio_ours": 132 * n / ops["multiplications"],
            "timing": "benchmarks/bench_lkc_cost.py (benchmarks/README.md)"}
    checks = {r["name"]: {"theorem1": r["theorems"]["theorem1"], "theorem2": r["theorems"]["theorem2"],
                          "smallest_gamma_theorem1": r["smallest_gamma_theorem1"]} for r in grid_entries
              if "theorems" in r}
    settings = {"Kv": KV, "Kp": KP, "ks": KS, "ko": KO, "gamma": GAMMA, "Delta": DELTA, "T_alpha": T_ALPHA,
                "suction_bandwidth": SUCTION_LAMBDA}
    return write_summary(out, "lkc-fig3", runs, claims, fields=dict(
        theorem_checks=checks, lemma1=lemma1, reaching=reaching, ablations=table, effective_gains=EFFECTIVE,
        computation_cost=cost, epsilon_15=fb.epsilon, l1_state_bound=fb.l1_state * GAMMA,
        figures=["error_norm.png", "torques.png", "s_norm.png"], settings=settings))
