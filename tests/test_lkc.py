"""The LKC hybrid multirate controller, its stability conditions, and the Fig. 3 reproduction."""

from __future__ import annotations

import json

from .helpers import assert_claims, assert_reports_render

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from robosmc.controllers import LKCController
from robosmc.design import check_theorems, filter_bound, filter_matrix, reaching_time, search_N_M
from robosmc.errors import InvalidParameter
from robosmc.experiments import lkc_fig3
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import lkc_trajectory

from .test_cli import RUN_FIELDS


def plant(payload=0.3):
    return lkc_fig3.true_plant(payload)


def test_precomputed_feedforward_gives_identical_results():
    arm, traj = load("lkc3"), lkc_trajectory()
    runs = []
    for pre in (False, True):
        c = LKCController(arm, traj, fast_period=1e-3, slow_period=0.05, precompute=pre)
        runs.append(simulate(Plant(plant()), c, traj, duration=1.0))
    np.testing.assert_array_equal(runs[0].tau, runs[1].tau)
    np.testing.assert_array_equal(runs[0].q, runs[1].q)


def test_feedforward_is_held_between_slow_ticks_and_the_law_by_hand():
    arm, traj = load("lkc3"), lkc_trajectory()
    c = LKCController(arm, traj, fast_period=1e-3, slow_period=0.01, Kv=[40, 50, 60], Kp=100.0, ks=80.0, ko=10.0)
    res = simulate(Plant(plant()), c, traj, duration=0.1)
    tf = res.signals["tau_f"]
    for j in range(10):  # constant within each 10-tick block, from the desired state at the block start
        np.testing.assert_array_equal(tf[10 * j : 10 * j + 10], np.broadcast_to(tf[10 * j], (10, 3)))
        q, qd, qdd = traj.evaluate(j * 0.01)
        np.testing.assert_allclose(tf[10 * j], arm.inverse_dynamics(q, qd, qdd), atol=1e-12)
    assert not np.array_equal(tf[9], tf[10])
    k = 37  # tick 37: hand computation of (24)-(27)
    q_d, qd_d, _ = traj.evaluate(res.t[k])
    e, ed = res.q[k] - q_d, res.qd[k] - qd_d
    ie = (res.q[:k] - res.q_d[:k]).sum(axis=0) * 1e-3
    Kv, Kp = np.diag([40.0, 50.0, 60.0]), 100 * np.eye(3)
    s = ed + Kv @ e + Kp @ ie
    u = -Kv @ ed - Kp @ e - 80 * s - 10 * s / (np.linalg.norm(s) + 0.01)
    D = arm.mass_matrix(traj.position(0.03))
    np.testing.assert_allclose(res.tau[k], tf[k] + D @ u, atol=1e-9)
    np.testing.assert_allclose(res.signals["s"][k], s, atol=1e-12)


def test_filter_bound_and_the_paper_constant():
    fb = filter_bound(50 * np.eye(3), 100 * np.eye(3))
    A = filter_matrix(50 * np.eye(3), 100 * np.eye(3))
    from scipy.linalg import expm

    for t in np.linspace(0, 5, 200):  # ‖e^{At}‖ <= g e^{-κt}, with g the supremum (attained: equality somewhere)
        assert np.linalg.norm(expm(A * t), 2) <= fb.g * np.exp(-fb.kappa * t) * (1 + 1e-9)
    assert fb.g >= 1.0
    # (15) is the minimum over α of the proof's E(α, 1) = 2 e^{‖A‖T}/(1 - α) (18), with T the time after which
    # g e^{-κT} = α (17); minimised numerically here, with A written out by hand
    A_hand = np.block([[np.zeros((3, 3)), np.eye(3)], [-100 * np.eye(3), -50 * np.eye(3)]])
    normA = np.linalg.norm(A_hand, 2)
    from scipy.optimize import minimize_scalar

    def E(alpha):
        return 2 * np.exp(normA * np.log(fb.g / alpha) / fb.kappa) / (1 - alpha)

    best = minimize_scalar(lambda a: np.log(E(a)), bounds=(1e-9, 1 - 1e-9), method="bounded",
                           options={"xatol": 1e-12})
    assert np.log(fb.epsilon) == pytest.approx(best.fun, rel=1e-6)
    assert fb.epsilon > 1e30  # astronomically conservative for the paper's gains
    # the L1 bound per joint against the closed form: ∫|h| for h(t) = (b e^{-bt} - a e^{-at})/(b - a)
    a, b = np.sort(-np.roots([1, 50, 100]).real)
    l1, _ = quad(lambda t: abs(b * np.exp(-b * t) - a * np.exp(-a * t)) / (b - a), 0, 50, limit=200)
    assert fb.l1_error[0] == pytest.approx(l1, rel=1e-3)  # trapezoid on 4000 points
    with pytest.raises(InvalidParameter, match="not stable"):
        filter_bound(-np.eye(2), np.eye(2))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_l1_bound_holds_for_any_s_inside_gamma(seed):
    rng = np.random.default_rng(seed)
    Kv, Kp = np.diag(rng.uniform(5, 60, 2)), np.diag(rng.uniform(10, 300, 2))
    fb = filter_bound(Kv, Kp)
    gamma, dt, N = 0.1, 1e-3, 4000
    s = np.clip(np.cumsum(rng.normal(0, 0.02, (N, 2)), axis=0), -1, 1)
    s *= gamma / np.maximum(np.linalg.norm(s, axis=1, keepdims=True), gamma)  # ‖s‖ <= γ
    A = filter_matrix(Kv, Kp)
    from scipy.linalg import expm

    M = np.zeros((6, 6))
    M[:4, :4] = A
    M[2:4, 4:] = np.eye(2)
    E = expm(M * dt)
    x = np.zeros(4)  # [∫e; e]
    for k in range(N):
        e = x[2:]
        assert np.all(np.abs(e) <= fb.l1_error * gamma * (1 + 1e-6) + 1e-12)
        x = (E @ np.concatenate([x, s[k]]))[:4]


def test_theorem_checks_by_hand():
    c = check_theorems(2.0, 0.5, ks=100.0, ko=20.0, Delta=0.01, gamma=0.1)
    assert c.ko_min == pytest.approx(2.2) and c.ko_max == pytest.approx(100 * 0.11 / 0.5)
    assert c.theorem1 and c.theorem2_ko_min == pytest.approx(4.4) and c.theorem2
    bad = check_theorems(50.0, 2.0, ks=100.0, ko=20.0, Delta=0.01, gamma=0.1)
    assert not bad.theorem1 and bad.theorem2_ko_min is None and not bad.theorem2


def test_N_M_search_is_seeded_and_finds_the_maximum_of_its_samples():
    arm, traj = load("lkc3"), lkc_trajectory()
    c = LKCController(arm, traj, fast_period=1e-3, slow_period=0.01)
    a = search_N_M(c, plant(0.0), radius=0.02, gamma=0.1, samples=100, polish=2, seed=3)
    b = search_N_M(c, plant(0.0), radius=0.02, gamma=0.1, samples=100, polish=2, seed=3)
    assert (a.N, a.M, a.evaluations) == (b.N, b.M, b.evaluations)
    assert a.evaluations > 100
    wider = search_N_M(c, plant(0.0), radius=0.02, gamma=0.1, samples=300, polish=0, seed=99)
    # a local search is not a global one: an independent 300-point sample may beat it only slightly
    assert a.N >= 0.95 * wider.N and a.M >= 0.95 * wider.M
    # on the model itself, in a vanishing tube, δD = D(q_d(t))⁻¹ D(q_d(t - a)) - I comes from the held q̄_d
    # alone: its largest norm over a fine (t, a) grid, computed here with the checked public mass matrix
    exact = search_N_M(c, arm, radius=1e-6, gamma=1e-6, samples=50, polish=1, seed=1)
    ref = max(np.linalg.norm(np.linalg.solve(arm.mass_matrix(traj.position(t)),
                                             arm.mass_matrix(traj.position(max(t - a, 0.0)))) - np.eye(3), 2)
              for t in np.arange(0.0, 2.0001, 0.01) for a in np.linspace(0.0, 0.01, 6))
    # a sampled search cannot exceed the supremum (grid resolution: 1%), and its polish finds it (measured 0.99995)
    assert 0.9 * ref <= exact.M <= 1.01 * ref + 1e-12
    # over a declared set: at least as large as over its nominal member
    from robosmc.uncertainty import ModelUncertainty

    unc = ModelUncertainty.links(arm, 0.05)
    over = search_N_M(c, unc, radius=1e-6, gamma=1e-6, samples=50, polish=1, seed=1, plants=4)
    assert over.M > exact.M and 0 <= over.M_at["plant"] < 4


def test_reaching_time_against_quadrature_and_an_ode():
    """(28) without disturbance: the closed form against numerical quadrature of dt = dr / |r'| and against
    integrating r' = -ks r - ko r/(r + Delta) until r = gamma."""
    for s0, gamma, ks, ko, Delta in ((0.5, 0.1, 100.0, 20.0, 0.01), (3.0, 0.02, 5.0, 40.0, 0.3), (1.0, 0.5, 1.0, 0.0, 1.0)):
        t = reaching_time(s0, gamma, ks=ks, ko=ko, Delta=Delta)
        q = quad(lambda r: 1.0 / (ks * r + ko * r / (r + Delta)), gamma, s0, epsabs=1e-13)[0]
        assert t == pytest.approx(q, rel=1e-9)
        hit = lambda _t, r: r[0] - gamma  # noqa: E731
        hit.terminal = True
        sol = solve_ivp(lambda _t, r: [-ks * r[0] - ko * r[0] / (r[0] + Delta)], (0, 10 * t + 1), [s0], events=hit,
                        rtol=1e-11, atol=1e-13)
        assert sol.t_events[0][0] == pytest.approx(t, rel=1e-6)
    assert reaching_time(0.05, 0.1, ks=100.0, ko=20.0, Delta=0.01) == 0.0  # already inside
    with pytest.raises(InvalidParameter, match="gamma must be finite and > 0"):
        reaching_time(0.5, 0.0, ks=100.0, ko=20.0, Delta=0.01)


def test_bad_lkc_input():
    arm, traj = load("lkc3"), lkc_trajectory()
    with pytest.raises(InvalidParameter, match=r"periods\[1\] 0.0155 s is not a whole multiple"):
        LKCController(arm, traj, fast_period=1e-3, slow_period=0.0155)
    with pytest.raises(InvalidParameter, match=r"Kv has shape \(2,\), expected a scalar, \(3,\) or \(3, 3\)"):
        LKCController(arm, traj, fast_period=1e-3, slow_period=0.01, Kv=[1.0, 2.0])
    with pytest.raises(InvalidParameter, match="Delta must be finite and > 0"):
        LKCController(arm, traj, fast_period=1e-3, slow_period=0.01, Delta=0.0)


@pytest.fixture(scope="module")
def fig3(flagship):
    out = flagship / "lkc-fig3"  # the flagship's part: lkc_fig3.run(out), as `make demo` runs it
    return out, json.loads((out / "summary.json").read_text())


@pytest.mark.long  # the flagship's LKC Fig. 3 grid (make demo, ~45 s with its S85 part): make test-long
def test_fig3_claims_and_fields(fig3):
    out, s = fig3
    assert s["experiment"] == "lkc-fig3"
    assert_claims(s, {
        "very_good_tracking_0kg_10ms": True, "error_larger_at_50ms": True,
        # with payload the 50-ms error is larger by 0.1% only: not the 1.2x the claim asks
        "error_larger_at_50ms_with_payload": (False, "ratio 1.001 at 0.3 and 0.5 kg"),
        "robust_with_payload_error": True, "smooth_torque_small_chattering": True, "s_within_gamma_0kg": True,
        # Theorem 1's set ||s|| <= gamma is left with payload: max ||s|| 0.68 and 1.37 against gamma = 0.1
        "s_within_gamma_with_payload": (False, "max ||s|| 0.68 / 1.37 > 0.1"),
        # ablations (T_beta 10 ms): without k_o the error grows 19x at 0 kg, 1.32x at 0.3 kg, 1.17x at 0.5 kg
        "sliding_term_reduces_error": (False, "1.17x at 0.5 kg, below the 1.2x margin"),
        "linear_term_carries_robustness": True,  # without k_s: 0.84 and 1.33 rad, 56-70x
        "hybrid_beats_computed_torque_at_its_effective_gains": True,  # 19x / 1.33x / 1.18x
        # the paper ties chattering to payload error: the runs chatter at 0 kg (180 sign changes/s), not with it (1.5)
        "chattering_grows_with_payload_error": (False, "180 sign changes/s at 0 kg, 1.2-1.5 with payload"),
        "lemma1_bound_holds_at_0kg": True,
        "reaching_time_as_28_predicts": True,  # 9 ms simulated (1-ms ticks) vs 8.66 ms from (28) with n = 0
        "lemma1_bound_holds_while_reaching": True,  # deviation 0.33 at reaching, bound 2.7 there
    })
    # Lemma 1 (13): ||A|| of the paper's gains from the 2 x 2 block of one joint (the filter is n copies of it)
    block = np.array([[0.0, 1.0], [-100.0, -50.0]])
    lem = s["lemma1"]
    assert lem["norm_A"] == pytest.approx(np.sqrt(np.linalg.eigvalsh(block.T @ block).max()), rel=1e-9)
    assert lem["bound_exceeds_1_rad_after"] == pytest.approx(np.log(5) / lem["norm_A"])  # 14 ms: finite time only
    # with gamma = the run's own max ||s|| (1.7e-3) the bound is 0.44 of tight; with the paper's 0.1, 60x looser
    assert lem["gamma_used"] < 0.01 and 0.2 < lem["max_ratio"] < 1 and lem["max_ratio_paper_gamma"] < 0.02
    reach = s["reaching"]
    assert reach["s0_norm"] == pytest.approx(0.5)
    # the reaching phase: the first 1-ms tick at or after the closed-form time of (28) without disturbance
    assert reach["predicted_28"] < reach["simulated"] < reach["predicted_28"] + 2e-3
    assert reach["lemma1"]["deviation_at_reaching"] < reach["lemma1"]["bound_at_reaching"]
    assert reach["lemma1"]["bound_at_reaching"] == pytest.approx(2 * 0.5 * np.exp(lem["norm_A"] * reach["simulated"]))
    # the deviation from the equivalent trajectory, recomputed from the saved run: x* integrates (5) from x(0)
    from robosmc.experiments.common import load_results
    run = next(r.result for r in load_results(out) if r.label.startswith("lkc reaching"))
    k = int(np.flatnonzero(run.t >= reach["simulated"] - 1e-12)[0])
    n = run.e.shape[1]
    filt = lambda _t, x: np.concatenate([x[n:], -100.0 * x[:n] - 50.0 * x[n:]])  # noqa: E731  (5): e'' = -Kv e' - Kp e
    star = solve_ivp(filt, (0, run.t[k]), np.concatenate([run.e[0], run.ed[0]]), rtol=1e-11, atol=1e-13).y[:, -1]
    dev = np.linalg.norm(np.concatenate([run.e[k], run.ed[k]]) - star)
    assert reach["lemma1"]["deviation_at_reaching"] == pytest.approx(dev, rel=1e-6)
    ab = s["ablations"]
    assert ab["0 kg"]["without_ko"] > 10 * ab["0 kg"]["hybrid"]  # at 0 kg the sliding term does the work
    for p in ("0.3 kg", "0.5 kg"):
        assert ab[p]["without_ks"] > 0.5 and ab[p]["hybrid"] < 0.03  # with payload the linear k_s term does
        assert 1.0 < ab[p]["error_ratio_50ms_10ms"] < 1.01  # "larger at 50 ms" by 0.1% only, reported as a number
    assert s["effective_gains"] == {"Kv": 150.0, "Kp": 5100.0, "Ki": 10000.0}
    cost = s["computation_cost"]  # the paper's 132n / (2n + 6) = 33 for n = 3; ours 132n / (our multiplications)
    assert cost["count_ratio_paper"] == pytest.approx(33.0)
    # our count against the law's arithmetic counted operation by operation (not the formula of the summary)
    assert cost["feedback_operations_ours"] == counted_operations(3)
    assert cost["count_ratio_ours"] == pytest.approx(132 * 3 / counted_operations(3)["multiplications"])
    assert_reports_render(out)
    # one stability check per grid run of the hybrid law (Theorems 1 and 2), and the report shows them
    hybrid_grid = {r["name"] for r in s["runs"] if r["controller"] == "lkc-hybrid" and "Delta=" not in r["name"]}
    assert set(s["theorem_checks"]) == hybrid_grid and len(hybrid_grid) == len(PAYLOADS_TBETAS)
    assert "theorem_checks" in (out / "report.md").read_text()
    ratio = s["claim_details"]["error_larger_at_50ms"]["values"]["ratio"]
    assert 1.2 < ratio < 2.0  # measured 1.35 on max ||e||
    cases = [r for r in s["runs"] if r["controller"] == "lkc-hybrid" and r["params"]["controller"]["Delta"] == 0.01]
    assert sorted((r["payload"], r["T_beta"]) for r in cases) == PAYLOADS_TBETAS
    for r in cases:
        assert RUN_FIELDS <= set(r)
        assert {"max_s_norm", "s_within_gamma", "theorems", "epsilon_15", "l1_bound"} <= set(r)
        assert r["epsilon_15"] > 1e30
    assert {r["controller"] for r in s["runs"]} == {"lkc-hybrid", "computed-torque", "suction", "lkc-hybrid (ko=0)",
                                                   "lkc-hybrid (ks=0)", "computed-torque (effective gains)",
                                                   "lkc-hybrid (reaching)"}
    for f in s["figures"]:
        assert (out / f).stat().st_size > 10_000


class _Counted:
    """A number that counts the arithmetic done on it (an independent count of the law's operations)."""

    ops = {"multiplications": 0, "additions": 0, "divisions": 0, "roots": 0}

    def __init__(self, v):
        self.v = float(v.v if isinstance(v, _Counted) else v)

    def _op(self, kind, v):
        _Counted.ops[kind] += 1
        return _Counted(v)

    def __mul__(self, o):
        if isinstance(o, np.ndarray):
            return NotImplemented  # numpy applies it element by element
        return self._op("multiplications", self.v * _v(o))

    __rmul__ = __mul__

    def __add__(self, o):
        return self._op("additions", self.v + _v(o))

    __radd__ = __add__

    def __sub__(self, o):
        return self._op("additions", self.v - _v(o))

    def __rsub__(self, o):
        return self._op("additions", _v(o) - self.v)

    def __neg__(self):
        return _Counted(-self.v)

    def __truediv__(self, o):
        return self._op("divisions", self.v / _v(o))

    def __rtruediv__(self, o):
        return self._op("divisions", _v(o) / self.v)

    def sqrt(self):
        return self._op("roots", np.sqrt(self.v))

    def __float__(self):
        return self.v


def _v(x):
    return x.v if isinstance(x, _Counted) else x


PAYLOADS_TBETAS = [(p, t) for p in (0.0, 0.3, 0.5) for t in (0.01, 0.05)]  # the paper's grid


def counted_operations(n: int, seed: int = 0) -> dict:
    """The hybrid feedback's operations for ``n`` joints, counted by running it on numbers that count."""
    from robosmc.controllers.lkc import hybrid_feedback

    rng = np.random.default_rng(seed)
    vals = {k: rng.standard_normal(shape) for k, shape in
            (("q", n), ("q_d", n), ("qd", n), ("qd_d", n), ("ie", n), ("Kv", (n, n)), ("Kp", (n, n)), ("D", (n, n)))}
    c = {k: np.vectorize(_Counted, otypes=[object])(v) for k, v in vals.items()}
    _Counted.ops = dict.fromkeys(_Counted.ops, 0)
    hybrid_feedback(c["q"] - c["q_d"], c["qd"] - c["qd_d"], c["ie"], c["Kv"], c["Kp"], 100.0, 20.0, 0.01, c["D"], 1e-3)
    return dict(_Counted.ops)


def test_feedback_operation_count_by_counting_each_operation(rng):
    """The law's arithmetic run on numbers that count: the same totals as feedback_operations (and, with
    floats, the same torque)."""
    from robosmc.controllers.lkc import PAPER_COST, feedback_operations, hybrid_feedback

    for n in (1, 3, 7):
        vals = {k: rng.standard_normal(shape) for k, shape in
                (("q", n), ("q_d", n), ("qd", n), ("qd_d", n), ("ie", n), ("Kv", (n, n)), ("Kp", (n, n)),
                 ("D", (n, n)))}
        c = {k: np.vectorize(_Counted, otypes=[object])(v) for k, v in vals.items()}
        _Counted.ops = dict.fromkeys(_Counted.ops, 0)
        e, ed = c["q"] - c["q_d"], c["qd"] - c["qd_d"]
        out = hybrid_feedback(e, ed, c["ie"], c["Kv"], c["Kp"], 100.0, 20.0, 0.01, c["D"], 1e-3)
        counted = dict(_Counted.ops)
        assert counted == feedback_operations(n), (n, counted)
        ref = hybrid_feedback(vals["q"] - vals["q_d"], vals["qd"] - vals["qd_d"], vals["ie"], vals["Kv"], vals["Kp"],
                              100.0, 20.0, 0.01, vals["D"], 1e-3)
        np.testing.assert_allclose(np.array([x.v for x in out[2]]), ref[2], rtol=1e-12)
    # the paper's feedback count (2n + 6) leaves D u out: ours is 57 multiplications for n = 3, its 12
    assert PAPER_COST["feedback"]["multiplications"] == "2 n + 6" and feedback_operations(3)["multiplications"] == 57
