"""Slotine (1985) §2 reproduced: the examples (5)-(10) and the §2.3.1 design.

The system (S85 eqs. 5 and 8; θ₂ is a given signal, so θ̇₂ is known)::

    θ̈₁ = a(t) θ₁³ + 2 θ̇₂² + b₁(t) u₁ + d₁(t)

Our numbers (the paper gives none), all recorded in ``summary.json``:

- ``a(t) = â + α sin(1.3 t)`` with ``â = 1``, ``α = 0.5``;
- ``θ₂(t) = sin(0.5 t)``;
- ``b₁(t) = 1 + 0.4 sin(0.7 t) ∈ [0.6, 1.4]``, ``b̂₁ = 1``, so
  ``b̂₁/b₁ ∈ [1/1.4, 1/0.6]`` and, recentred, ``β₁ = 1.528``; the (5)-(7)
  runs use ``b₁ = 1`` (known, β = 1);
- ``d₁(t)``: three sinusoids of random frequency (0.5-5 rad/s) and phase
  plus a per-tick uniform term, all from the run's seeded generator,
  bounded by ``d̄ = 0.3``;
- ``θ_d1(t) = 1.3 sin(π t / 2)``, so ``|θ̈_d1| <= v = 1.3 (π/2)²``;
- the plant has an unmodeled structural mode at 5 Hz, a second-order
  filter on u₁ with damping ratio 0.5, and the input saturates at ±30;
- λ = 10 rad/s < (2π/3) 5 Hz = 10.47 rad/s, η = 0.1, 1 kHz sampling, 8 s.

Why ζ = 0.5: the linearised loop (a PD of double pole -λ on a double
integrator behind the filter) is unstable at λ = 10 for ζ <= 0.3, and at
ζ = 0.05 even λ = 5 is. The paper's rule λ <= (2π/3)ν is a rule of thumb
that holds for a well-damped mode; :func:`mode_stability` computes this.

Runs: (7) switched with ``v`` (x_d^(n) unavailable, b known); (10)
switched with uncertain b₁; boundary layer with the static balance
(ε₁ = β₁ k₁max / λ²); dynamic balance (suction); time-varying λ
(λ_desired 5 -> 10 rad/s at t = 2 s, λ₀ = 10); the quasi-static variant;
and λ = 20 rad/s, above the bound, which excites the 5 Hz mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers import SlidingChannel, SlidingController
from ..design import bandwidth_limit, gain_margin_constants, structural_limit
from ..plots import plot_sliding_variables, plot_tracking_errors
from ..simulation import InputMode, NthOrderPlant, SimulationResult
from ..trajectories import Sinusoid, StateTrajectory
from .claims import compare, every, fact, some
from .common import write_summary
from .runs import RunSpec, run_specs

A_HAT, ALPHA = 1.0, 0.5
D_BAR = 0.3
AMPLITUDE, FREQ = 1.3, 0.25  # θ_d1 = 1.3 sin(2π 0.25 t)
V = AMPLITUDE * (2 * np.pi * FREQ) ** 2
B_RANGE = (0.6, 1.4)
MODE_HZ, MODE_ZETA = 5.0, 0.5
INPUT_LIMIT = 30.0
LAM, LAM_HIGH, ETA = 10.0, 20.0, 0.1
PERIOD, DURATION, SETTLE = 1e-3, 8.0, 0.5
SEED = 2026


def theta2_dot(t: float) -> float:
    """θ̇₂ of the given signal θ₂(t) = sin(0.5 t)."""
    return 0.5 * np.cos(0.5 * t)


def a_true(t: float) -> float:
    """The true, time-varying a(t)."""
    return A_HAT + ALPHA * np.sin(1.3 * t)


def b_true(t: float) -> float:
    """The true input gain b₁(t) ∈ [0.6, 1.4]."""
    return 1.0 + 0.4 * np.sin(0.7 * t)


@dataclass(frozen=True)
class BoundedDisturbance:
    """``d(t) = d̄ (0.8 Σ_k w_k sin(ω_k t + φ_k) + 0.2 U(-1, 1))``, so ``|d| <= d̄``.

    The sinusoids are drawn once from ``np.random.default_rng(seed)``; the
    uniform term is drawn per tick from the run's generator.
    """

    bound: float
    seed: int

    def __post_init__(self) -> None:
        g = np.random.default_rng(self.seed)
        w = g.uniform(0.2, 1.0, 3)
        object.__setattr__(self, "_w", w / w.sum())
        object.__setattr__(self, "_omega", g.uniform(0.5, 5.0, 3))
        object.__setattr__(self, "_phase", g.uniform(0, 2 * np.pi, 3))

    def __call__(self, t: float, X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        smooth = float(np.sum(self._w * np.sin(self._omega * t + self._phase)))
        return np.array([self.bound * (0.8 * smooth + 0.2 * rng.uniform(-1.0, 1.0))])

    def describe(self) -> dict:
        return {"bound": self.bound, "seed": self.seed, "weights": self._w.tolist(),
                "omega": self._omega.tolist(), "phase": self._phase.tolist()}


def mode_stability(bandwidth: float, frequency: float, damping_ratio: float) -> float:
    """Largest real part of the linearised loop: ``θ̈ = u_a``, mode filter, ``u = -2λθ̇ - λ²θ``.

    Negative: stable. This is the inside-the-layer dynamics of the law with
    β = 1 and the balance condition (``k/Φ = λ``).
    """
    w, lam, z = 2 * np.pi * frequency, bandwidth, damping_ratio
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-w * w * lam**2, -2 * w * w * lam, -w * w,
                                                             -2 * z * w]])
    return float(np.max(np.linalg.eigvals(A).real))


def largest_stable_bandwidth(frequency: float, damping_ratio: float, *, hi: float = 200.0) -> float:
    """The λ (rad/s) at which :func:`mode_stability` first turns unstable: the linearised loop is stable for
    every smaller λ (a scan, then bisection to 1e-9 rad/s)."""
    lams = np.linspace(hi / 2000, hi, 2000)
    unstable = [lam for lam in lams if mode_stability(lam, frequency, damping_ratio) >= 0]
    if not unstable:
        return hi
    b = unstable[0]
    a = b - (lams[1] - lams[0])
    while b - a > 1e-9:
        m = (a + b) / 2
        a, b = (m, b) if mode_stability(m, frequency, damping_ratio) < 0 else (a, m)
    return a


#: the damping ratios of the ζ sweep (the 5-Hz mode), and those simulated at λ = 10 rad/s
ZETAS, ZETAS_RUN = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0), (0.1, 0.3, 1.0)


def damping_sweep() -> dict:
    """Per damping ratio of the 5-Hz mode: the largest stable λ of the linearised loop against the rule
    ``(2π/3)ν`` (S85 §2.3.1)."""
    rule = structural_limit(MODE_HZ).value
    return {f"{z:g}": {"largest_stable_lambda": largest_stable_bandwidth(MODE_HZ, z), "rule": rule,
                       "rule_holds": largest_stable_bandwidth(MODE_HZ, z) >= rule} for z in ZETAS}


def plant(uncertain_gain: bool, *, mode: bool = True, zeta: float = MODE_ZETA) -> NthOrderPlant:
    """The true system (8) (or (5) with b₁ = 1), with the 5 Hz mode (``mode``: damping ``zeta``) and input
    saturation; ``mode=False``: the ideal plant of the paper's "perfect tracking" (sampling kept)."""
    def f(X, t):
        return [a_true(t) * X[0] ** 3 + 2 * theta2_dot(t) ** 2]

    def b(X, t):
        return [b_true(t) if uncertain_gain else 1.0]

    return NthOrderPlant(orders=(2,), f=f, b=b, disturbance=BoundedDisturbance(D_BAR, SEED),
                         input_modes=(InputMode(MODE_HZ, zeta) if mode else None,), input_limits=[INPUT_LIMIT])


def channel(trajectory: Sinusoid, *, uncertain_gain: bool, use_v: bool) -> SlidingChannel:
    """What the controller is told: â, α, d̄, the b̂ range, and v or θ̈_d."""
    def f_hat(X, t):
        return A_HAT * X[0] ** 3 + 2 * theta2_dot(t) ** 2

    def F(X, t):
        return ALPHA * abs(X[0]) ** 3

    bmin, bmax = B_RANGE
    return SlidingChannel(
        order=2,
        desired=trajectory,
        f_hat=f_hat,
        F=F,
        b_hat=1.0,
        beta_range=(1 / bmax, 1 / bmin) if uncertain_gain else None,
        D=D_BAR,
        v=V if use_v else None,
        eta=ETA,
    )


def a_priori_k_max(beta: float) -> float:
    """The §2.3.1 upper bound ``β[ζ(a_max θ_max³ + 2θ̇₂max² + v) + α θ_max³ + d̄ + η]`` (x_d^(n) available)."""
    zeta = gain_margin_constants(beta)[1]
    th = AMPLITUDE
    return beta * (zeta * (A_HAT * th**3 + 2 * 0.5**2 + V) + ALPHA * th**3 + D_BAR + ETA)


def switching_rate(result: SimulationResult) -> float:
    """Sign changes of s per second (after settling)."""
    s = result.signals["s"][result.t >= SETTLE, 0]
    return float(np.count_nonzero(np.diff(np.sign(s)) != 0) / max(DURATION - SETTLE, 1e-9))


def dominant_frequency(result: SimulationResult) -> float:
    """Frequency (Hz) of the largest peak of the commanded input's spectrum after settling."""
    u = result.tau[result.t >= SETTLE, 0]
    P = np.abs(np.fft.rfft(u - u.mean())) ** 2
    return float(np.fft.rfftfreq(u.size, PERIOD)[np.argmax(P)])


CASES = {
    "eq7 switched (b known, v bound)": dict(law="switched", gain=False, use_v=True, lam=LAM),
    "eq10 switched (b uncertain)": dict(law="switched", gain=True, use_v=False, lam=LAM),
    "static balance": dict(law="static", gain=True, use_v=False, lam=LAM),
    "dynamic balance (suction)": dict(law="dynamic", gain=True, use_v=False, lam=LAM),
    "time-varying lambda": dict(law="time-varying-lambda", gain=True, use_v=False, lam=5.0,
                                extra=dict(lambda_desired=lambda t: 5.0 if t < 2.0 else 10.0, lambda_break=LAM)),
    "quasi-static (Remark 3)": dict(law="quasi-static", gain=True, use_v=False, lam=LAM),
    "lambda above bound (20 rad/s)": dict(law="static", gain=True, use_v=False, lam=LAM_HIGH, violate=True),
    # the switched law (10) with no unmodeled mode: "perfect tracking", paid for with chattering
    "eq10 switched, ideal plant (no mode)": dict(law="switched", gain=True, use_v=False, lam=LAM, mode=False),
    # (10) as printed: gamma > d + v (no x_d^(n)), against the variant with x_d^(n) available used above
    "static balance, literal eq10 (v bound)": dict(law="static", gain=True, use_v=True, lam=LAM),
    **{f"static balance, mode zeta={z:g}": dict(law="static", gain=True, use_v=False, lam=LAM, zeta=z,
                                                 violate=largest_stable_bandwidth(MODE_HZ, z) <= LAM)
       for z in ZETAS_RUN},
}


def _case_fields(c: dict, ch, ctrl, res) -> dict:
    """What a case adds to its entry: switching, the dominant input frequency, the balance numbers."""
    extra = {
        "switching_rate": switching_rate(res),
        "dominant_input_frequency": dominant_frequency(res),
        "bandwidth": c["lam"],
        "beta": ch.effective_beta,
        "max_s_over_Phi_after_settle": float(np.abs(res.signals["s_over_Phi"][res.t >= SETTLE]).max())
        if "s_over_Phi" in res.signals else None,
        "mode_stability_real_part": mode_stability(c["lam"], MODE_HZ, c.get("zeta", MODE_ZETA))
        if c.get("mode", True) else None,
    }
    if c["law"] == "static":
        extra["k_max"] = float(ctrl.k_max[0])
        extra["k_max_a_priori"] = a_priori_k_max(ch.effective_beta)
        extra["epsilon"] = float(ctrl.static_thickness[0] / c["lam"])  # ε₁ = β₁ k₁max / λ²
    if "k_desired" in res.signals and c["law"] != "static":
        kd = res.signals["k_desired"][:, 0]
        extra["k_desired_range"] = [float(kd.min()), float(kd.max())]
    return extra


def _case(label: str, c: dict, traj, state) -> RunSpec:
    """One case: the channel's controller, the true system, and its run entry's fields."""
    ch = channel(traj, uncertain_gain=c["gain"], use_v=c["use_v"])
    true = plant(c["gain"], mode=c.get("mode", True), zeta=c.get("zeta", MODE_ZETA))
    system = {"a_hat": A_HAT, "alpha": ALPHA, "d_bar": D_BAR, "v": V, "b_range": list(B_RANGE),
              "theta_d1": f"{AMPLITUDE} sin(2 pi {FREQ} t)", "theta2": "sin(0.5 t)",
              "a(t)": "a_hat + alpha sin(1.3 t)", "b1(t)": "1 + 0.4 sin(0.7 t)",
              "disturbance": BoundedDisturbance(D_BAR, SEED).describe()}
    violate = bool(c.get("violate", False))
    return RunSpec(
        label, lambda: true,
        lambda: SlidingController([ch], bandwidth=c["lam"], period=PERIOD, law=c["law"], **c.get("extra", {})),
        state, DURATION,
        dict(robot="s85-eq8" if c["gain"] else "s85-eq5", controller="sliding", law=c["law"], settle_time=SETTLE,
             outside_declared_bounds=violate, expect_violation=violate),
        params=lambda ctrl: {"controller": ctrl.describe(), "plant": true.describe(), "system": system,
                             "seed": SEED},
        extra=lambda ctrl, res: _case_fields(c, ch, ctrl, res),
        simulation=dict(seed=SEED, on_divergence="return"))  # a 1-DOF system of the paper's §2: no arm to draw


def _claims(runs: list, sweep: dict) -> dict:
    """The §2 statements, computed from the cases."""
    by = {r["name"]: r for r in runs}
    layer = [r for r in runs if r["law"] != "switched" and not r["expect_violation"]]
    kd = by["dynamic balance (suction)"]["k_desired_range"]
    high, chosen = by["lambda above bound (20 rad/s)"], by["static balance"]
    limit = structural_limit(MODE_HZ).value

    def near_mode(r):  # the input's dominant frequency within 30% of the mode's
        return compare(abs(r["dominant_input_frequency"] - MODE_HZ), "<", 0.3 * MODE_HZ,
                       what=f"{r['name']}: |dominant input frequency - {MODE_HZ:g} Hz| vs 30% of it (Hz)")

    switched = [by["eq7 switched (b known, v bound)"]["chattering"],
                by["eq10 switched (b uncertain)"]["chattering"]]
    return {
        "boundary_layer_runs_within_bounds": every(
            (fact(r["bound_violations"] == 0 and not r["diverged"], f"{r['name']}: {r['bound_violations']} "
                  f"violations, diverged {r['diverged']}") for r in layer), what="boundary-layer runs"),
        "k_desired_varies_along_trajectory": compare(kd[1] - kd[0], ">", 0.3 * kd[1],
                                                     what="range of k_desired vs 30% of its maximum"),
        "dynamic_balance_smaller_error_than_static": compare(
            by["dynamic balance (suction)"]["max_error_after_settle"][0], "<",
            by["static balance"]["max_error_after_settle"][0], what="max |x~| after settling, dynamic vs "
                                                                    "static (rad)"),
        "switched_law_chatters_much_more": compare(min(switched), ">", max((r["chattering"] for r in layer),
                                                                           default=None),
                                                   margin=10.0, what="chattering, switched laws vs layer laws"),
        # the rule λ <= (2π/3)ν (S85 §2.3.1), and the run at the chosen λ shows no response at the mode
        "chosen_lambda_within_structural_limit": every(
            [compare(LAM, "<", limit, what="chosen lambda vs the structural limit (rad/s)"),
             fact(not near_mode(chosen).holds and chosen["bound_violations"] == 0,
                  f"{chosen['name']}: dominant input frequency {chosen['dominant_input_frequency']:.3g} Hz, "
                  f"{chosen['bound_violations']} violations")], what="the rule and the run at lambda"),
        "lambda_above_bound_excites_5hz_mode": every(
            [fact(high["bound_violations"] > 0, f"{high['name']}: {high['bound_violations']} violations"),
             near_mode(high)], what="the run above the limit"),
        **_completion_claims(by, sweep),
    }


#: "perfect tracking" of the switched law on the ideal plant: at least this many times below the static layer's
PERFECT_MARGIN = 5.0


def _completion_claims(by: dict, sweep: dict) -> dict:
    """The switched law's perfect tracking on the ideal plant, the two variants of (10), and where the
    (2π/3)ν rule holds (the ζ sweep, and the runs at λ = 10 rad/s)."""
    ideal, static = by["eq10 switched, ideal plant (no mode)"], by["static balance"]
    literal = by["static balance, literal eq10 (v bound)"]
    light = by[f"static balance, mode zeta={ZETAS_RUN[0]:g}"]
    return {
        "switched_law_near_perfect_on_ideal_plant": every(
            [compare(ideal["max_error_after_settle"][0], "<", static["max_error_after_settle"][0],
                     margin=PERFECT_MARGIN, what="max |x~| after settling, switched on the ideal plant vs static "
                                                 "layer (rad)"),
             compare(ideal["switching_rate"], ">", 100.0, what="sign changes of s per second (chattering)")],
            what="the ideal plant"),
        "literal_eq10_needs_a_thicker_layer": compare(literal["epsilon"], ">", static["epsilon"], margin=1.2,
                                                      what="static-balance precision epsilon_1, literal (10) "
                                                           "vs x_d^(n) available (rad)"),
        "lambda_rule_holds_for_a_damped_mode": every(
            (fact(v["rule_holds"], f"zeta {z}: largest stable lambda {v['largest_stable_lambda']:.3g} vs rule "
                                   f"{v['rule']:.3g} rad/s") for z, v in sweep.items() if float(z) >= 0.5),
            what="damping ratios >= 0.5"),
        "lambda_rule_fails_for_a_lightly_damped_mode": every(
            [some((fact(not v["rule_holds"], f"zeta {z}: largest stable lambda {v['largest_stable_lambda']:.3g} "
                                             f"< rule {v['rule']:.3g} rad/s") for z, v in sweep.items()
                   if float(z) <= 0.3), what="damping ratios <= 0.3"),
             fact(light["diverged"] or light["bound_violations"] > 0,
                  f"{light['name']}: {light['bound_violations']} violations, diverged {light['diverged']}")],
            what="the sweep and the run at lambda = 10 rad/s, zeta = 0.1"),
    }


def run(out: Path) -> Path:
    """Run every case, write ``out/summary.json`` and the figures; return the summary path."""
    out = Path(out)
    traj = Sinusoid(offset=(0.0,), amplitude=(AMPLITUDE,), frequency=(FREQ,), duration=DURATION)
    state = StateTrajectory((traj,), (2,))
    limit = bandwidth_limit(structural_frequency=MODE_HZ, sampling_rate=1 / PERIOD, delay=0.0)
    sweep = damping_sweep()
    done = run_specs([_case(label, c, traj, state) for label, c in CASES.items()], out)
    results, runs = {r.name: r.result for r in done}, [r.entry for r in done]
    labels = ["x~ (rad)", "x~' (rad/s)"]
    shown = {k: results[k] for k in ("static balance", "dynamic balance (suction)", "time-varying lambda")}
    plot_tracking_errors(shown, out / "errors.png", scale=1.0, labels=labels,
                         title="S85 §2.3: tracking error and guaranteed bounds (dashed)")
    plot_tracking_errors({"lambda = 20 rad/s": results["lambda above bound (20 rad/s)"],
                          "lambda = 10 rad/s": results["static balance"]}, out / "errors_lambda_above_bound.png",
                         scale=1.0, labels=labels, title="λ above the structural limit excites the 5 Hz mode")
    for i, (label, res) in enumerate(results.items()):
        plot_sliding_variables(res, out / f"sliding_{i + 1}.png", title=f"{label}: s, s/Φ and u")
    return write_summary(
        out, "s85-sec2", runs, _claims(runs, sweep),
        fields=dict(error_units=["rad", "rad/s"],  # the error lists run over x~ and x~' (docs/outputs.md)
                    mode_damping_sweep=sweep,
                    bandwidth_limit={"value": limit.value, "explanation": limit.explanation},
                    structural_limit=structural_limit(MODE_HZ).explanation,
                    figures=["errors.png", "errors_lambda_above_bound.png"]
                    + [f"sliding_{i + 1}.png" for i in range(len(results))],
                    run_figures={label: f"sliding_{i + 1}.png" for i, label in enumerate(results)}))
