"""A payload in pieces (docs/theory.md §3.2): the rigorous bounds over the box split along its payload.

The truth here is Pinocchio's mass matrix and bias of perturbed robots (``Perturbation``: each link's mass and
inertia scaled, a payload mass at the tip), not the declaration's directions.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from robosmc.design import desired_gain
from robosmc.design.bounds import closed_loop
from robosmc.errors import InvalidParameter
from robosmc.models import Perturbation, load
from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge


def _plants(arm, r: float, payload: float, draws: int, rng):
    """Every vertex of the box (link factors ``1 ± r``, the payload 0 or ``payload``), then ``draws`` inside."""
    n = arm.n
    coeffs = [np.array(c) for c in itertools.product((-1.0, 1.0), repeat=n + 1)]
    coeffs += [rng.uniform(-1.0, 1.0, n + 1) for _ in range(draws)]
    return [Perturbation.uniform(n, mass=1 + r * c[:n], inertia=1 + r * c[:n],
                                 payload=payload * (1 + c[n]) / 2).apply(arm) for c in coeffs]


def test_the_pieces_bound_every_plant_of_the_box_and_bound_where_the_whole_box_cannot():
    """lkc3, links ±5%, 0-0.5 kg (a payload heavy beside the arm): at 20 random states, every vertex and 60 draws
    inside satisfy ``|R⁻¹R̂ - I| <= Q``, ``β_min <= (R⁻¹R̂)_ii <= β_max`` and ``|R⁻¹Δh| <= dh`` of 8 pieces
    (1e-12: rounding of O(1) products). The pieces' bounds are never above the whole box's (they take the smaller
    of both), the off-diagonal ``Δ_ij`` is below on every state, and they bound states where the whole box has
    ``ρ(P) >= 1``. Break-check: without the piece's centre term ``|R_k⁻¹ c_k w_p h_p|`` in ``dh``, or with
    ``M_k`` taken as ``I``, plants fall outside."""
    arm = load("lkc3")
    whole = ModelUncertainty.links(arm, 0.05, payload=0.5)
    pieces = whole.in_pieces(8)
    rng = np.random.default_rng(0)
    plants = _plants(arm, 0.05, 0.5, 60, rng)
    only_pieces = both = 0
    for _ in range(20):
        q, qd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        b = closed_loop(pieces, q, qd)
        R_hat, h_hat = whole.nominal.mass_matrix(q), whole.nominal.bias(q, qd)
        for p in plants:
            MR = np.linalg.solve(p.mass_matrix(q), R_hat)
            assert np.all(np.abs(MR - np.eye(3)) <= b.Q + 1e-12)
            assert np.all(np.diag(MR) >= b.beta_min - 1e-12) and np.all(np.diag(MR) <= b.beta_max + 1e-12)
            dh = np.linalg.solve(p.mass_matrix(q), h_hat - p.bias(q, qd))
            assert np.all(np.abs(dh) <= b.dh + 1e-12)
        try:
            w = closed_loop(whole, q, qd)
        except UncertaintyTooLarge:
            only_pieces += 1
            continue
        both += 1
        off = ~np.eye(3, dtype=bool)
        assert np.all(b.Q <= w.Q + 1e-15) and np.all(b.dh <= w.dh + 1e-12)
        assert np.all(b.beta_min >= w.beta_min - 1e-15) and np.all(b.Q[off] < w.Q[off])
    assert only_pieces >= 1 and both >= 10, (only_pieces, both)


def test_on_a_light_arm_the_pieces_lower_remark_2s_perron_root_toward_the_plants_own(tmp_path):
    """SO-100 (example-robot-data), links ±10% and 0-0.5 kg at the tip, on its home pose: Remark 1's Perron root
    of ``β_i Δ_ij G_j`` is 4.90 with the box whole and 2.39 with 8 pieces (measured); the same root with ``Δ``
    taken from the plants themselves (every vertex and 200 draws: a lower bound of any valid ``Δ``) is 2.23.
    Claimed: 8 pieces at most 0.6x the whole box's, and never below the plants' own root with the same ``β``
    and ``G`` (a bound below it would not bound)."""
    from robosmc.models.third_party import HOME, example_robot

    arm = example_robot("so100", tmp_path)[0]
    q = np.array(HOME["so100"])
    whole = ModelUncertainty.links(arm, 0.1, payload=0.5)
    roots = {}
    for k in (1, 8):
        _, g, roots[k] = desired_gain(whole.in_pieces(k) if k > 1 else whole, q, np.zeros(arm.n), np.zeros(arm.n),
                                      0.0, 0.1)
    plants = _plants(arm, 0.1, 0.5, 200, np.random.default_rng(1))
    R_hat = whole.nominal.mass_matrix(q)
    true = np.max([np.abs(np.linalg.solve(p.mass_matrix(q), R_hat)) for p in plants], axis=0)
    np.fill_diagonal(true, 0.0)
    own = float(max(abs(np.linalg.eigvals(g.beta[:, None] * true * g.G[None, :]))))
    assert roots[8] <= 0.6 * roots[1], roots
    assert roots[8] >= own, (roots, own)


def test_pieces_are_refused_where_they_cannot_mean_anything():
    arm = load("lkc3")
    with pytest.raises(InvalidParameter, match="pieces must be an integer >= 1"):
        ModelUncertainty.links(arm, 0.05, payload=0.5).in_pieces(0)
    with pytest.raises(InvalidParameter, match="has no payload"):
        ModelUncertainty.links(arm, 0.05).in_pieces(4)
    unc = ModelUncertainty.links(arm, 0.05, payload=0.5).in_pieces(4)
    assert unc.scaled(0.5).pieces == 4 and unc.scaled(0.0, "payload").pieces == 1


def test_a_controller_with_pieces_certifies_its_plants_with_a_smaller_bound(tmp_path):
    """SO-100 as ``reproduce certificates`` declares it (links ±5%, 0-0.2 kg, λ = 20 rad/s at 1 kHz), its
    quintic of 0.3 rad: with 8 pieces the controller's own exact gains (the compiled tick of pieces) certify
    the box's lightest and heaviest corners on every tick after 0.3 s with no violation, and the certified
    bound of joint 5 (the wrist the payload dominates) is at most 0.4x the whole box's (measured 0.129 against
    0.621 rad at the end of the run), and no joint's is above its whole-box bound. (The tick's own gains may
    come from either bound: both hold; the certified bound is the design's.)"""
    from robosmc.controllers import SuctionController
    from robosmc.experiments import certificates as C
    from robosmc.simulation import Plant, metrics, simulate

    model, _, traj = C.arm("so100", tmp_path)
    whole = ModelUncertainty.links(model, 0.05, payload=0.2)
    ends = {}
    for k in (1, 8):
        unc = whole.in_pieces(k) if k > 1 else whole
        ctrl = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, horizon=traj.duration + 0.5)
        for f, payload in ((0.95, 0.0), (1.05, 0.2)):
            true = Perturbation.uniform(model.n, mass=f, inertia=f, payload=payload).apply(model)
            res = simulate(Plant(true), ctrl, traj, duration=traj.duration + 0.5)
            m = metrics(res, settle_time=0.3)
            assert m.violations_while_valid == 0 and m.certified_share == 1.0, (k, f, m.certified_share)
            ends[k] = res.signals["precision_bound"][-1]
    assert ends[8][4] <= 0.4 * ends[1][4], ends
    assert np.all(ends[8] <= ends[1] * (1 + 1e-9)), ends


def test_a_scenario_declares_pieces_and_is_refused_them_without_a_payload():
    from robosmc.experiments.schema import ScenarioError
    from robosmc.experiments.build import build_uncertainty
    from robosmc.experiments.scenario import validate

    def table(**u):
        motion = {"kind": "quintic", "start": [0, 0, 0], "end": [0.1, 0.1, 0.1], "duration": 0.1}
        suction = {"kind": "suction", "bandwidth": 20.0, "period": 1e-3,
                   "uncertainty": {"kind": "links", "inertia": 0.05, **u}}
        sc = validate({"name": "p", "duration": 0.1, "robot": {"model": "lkc3"}, "trajectory": motion,
                       "controllers": [suction]})
        return sc["controllers"][0]["uncertainty"]

    model = load("lkc3")
    assert build_uncertainty(table(payload=0.5, pieces=8), model).pieces == 8
    assert build_uncertainty(table(payload=0.5), model).pieces == 1
    with pytest.raises(ScenarioError, match="uncertainty.pieces = 4 splits the payload"):
        build_uncertainty(table(pieces=4), model)
    with pytest.raises(ScenarioError, match="pieces"):
        table(payload=0.5, pieces=0)


def test_the_compiled_tick_of_pieces_is_the_bounds_of_closed_loop(tmp_path):
    """The exact tick of a payload in pieces computes its bounds from the body Jacobians, compiled
    (``suction_core.pieces_at_state``); the same controller made to take ``closed_loop`` at every state (formed
    ``R_d``, ``bounds.piecewise_bounds``) gives the same torques, gains and margins over 300 ticks of noisy states
    of SO-100 (measured 2e-14 relative on the torque; 1e-9 allowed: the two sum the same terms in another order).
    Break-check: without the piece's centre bias term in the compiled sums, the torques differ."""
    from robosmc.controllers import SuctionController
    from robosmc.experiments import certificates as C

    model, _, traj = C.arm("so100", tmp_path)
    unc = ModelUncertainty.links(model, 0.05, payload=0.2).in_pieces(8)
    compiled = SuctionController(unc, traj, bandwidth=20.0, period=1e-3)
    python = SuctionController(unc, traj, bandwidth=20.0, period=1e-3, design=compiled.design)
    assert compiled._gains.jacobians
    python._gains.jacobians = False
    rng = np.random.default_rng(0)
    for k in range(300):
        q, qd, _ = traj.evaluate(k * 1e-3)
        q, qd = q + rng.normal(0, 0.02, model.n), qd + rng.normal(0, 0.2, model.n)
        a, b = compiled.step(k * 1e-3, q, qd), python.step(k * 1e-3, q, qd)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.max(np.abs(b)))
    sa, sb = compiled.signals(), python.signals()
    for key in ("k", "beta_min", "precision_bound"):
        np.testing.assert_allclose(sa[key], sb[key], rtol=1e-9, atol=1e-12, err_msg=key)


# ----- the precision search offers pieces (issue 26, item 1) -------------------------------------------------
SEARCHED = """name = "lkc pieces"
duration = 0.8
settle_time = 0.2
[robot]
model = "lkc3"
[trajectory]
kind = "quintic"
start = [0.4, -0.1, 0.2]
end = [0.7, 0.3, 0.6]
duration = 0.6
[plant]
payload = 0.3
[[controllers]]
kind = "suction"
name = "s"
bandwidth = 20.0
period = 0.001
[controllers.uncertainty]
kind = "links"
inertia = 0.05
payload = 0.3
viscous = 0.001
"""


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    from robosmc.experiments.scenario import load_scenario

    path = tmp_path_factory.mktemp("pieces") / "lkc.toml"
    path.write_text(SEARCHED)
    return load_scenario(path)


def test_the_search_ranks_the_payload_in_pieces_and_its_written_answer_certifies(searched, tmp_path):
    """lkc3 at 1 kHz, links ±5%, a payload of 0-0.3 kg (and a small viscous bound), 0.11 rad asked: whole, joint
    3's certificate is vacuous (40.8 rad measured) and the option misses; in 8 pieces it meets (0.105 rad). The
    written answer, run (its plant the heaviest payload), states a certificate within 0.11 rad on every joint,
    holds it at every tick after the settling, and the simulated error stays inside it."""
    import json

    from robosmc.experiments.precision_search import search_designs
    from robosmc.experiments.run import run_scenario
    from robosmc.experiments.scenario import load_scenario

    found = search_designs(searched, 0.11, pieces=[1, 8])
    best, whole = found.options
    assert best.meets and best.choice.pieces == 8 and max(best.certificate) <= 0.11
    assert whole.choice.pieces == 1 and not whole.meets and whole.certificate[2] > 10 * best.certificate[2]
    assert "payload in 8 pieces" in found.summary().splitlines()[1] and found.split is None
    (path,) = found.write(tmp_path / "options")
    assert "pieces = 8" in path.read_text()
    summary = json.loads(run_scenario(load_scenario(path), tmp_path / "run", report=False).read_text())
    (s,) = summary["runs"]
    bound = np.max(s["predicted_bound"])
    assert bound <= 0.11 and s["violations_while_valid"] == 0 and s["bound_violations"] == 0
    assert s["certified_share"] == 1.0 and not s["diverged"] and not s["undeclared"]
    assert np.max(s["max_error_after_settle"]) <= bound


def test_pieces_in_a_search_are_checked_before_any_design(searched):
    from robosmc.experiments.precision_search import Choice, option_scenario, search_designs

    for bad in ([0], [2.5], [], [5000]):
        with pytest.raises(InvalidParameter, match="pieces must be"):
            search_designs(searched, 0.11, pieces=bad)
    none = copy_without_payload(searched)
    with pytest.raises(InvalidParameter, match="uncertainty.payload = 0"):
        search_designs(none, 0.11, pieces=[1, 4])
    made = option_scenario(searched, 0, Choice(1000.0, pieces=4))
    assert made["controllers"][0]["uncertainty"]["pieces"] == 4
    assert option_scenario(searched, 0, Choice(1000.0))["controllers"][0]["uncertainty"].get("pieces", 1) == 1
    assert Choice(1000.0, pieces=4).label() == "1000 Hz, motion x1, full, payload in 4 pieces"
    assert Choice(1000.0, pieces=4).cost() > Choice(1000.0).cost()


def copy_without_payload(sc):
    import copy

    sc = copy.deepcopy(sc)
    sc["controllers"][0]["uncertainty"]["payload"] = 0.0
    return sc


@pytest.mark.long  # the whole IMPOSSIBLE path (about 20 s): the declaration's and the faster rates' advice too
def test_impossible_whole_advises_the_pieces_and_the_advice_followed_certifies(searched):
    """With only a whole payload allowed (the default), 0.11 rad is IMPOSSIBLE; the summary says it would with
    the payload in 8 pieces, naming the flag, and that option meets. Followed (``--pieces 1,8``), the search's
    best is that option, certified."""
    from robosmc.experiments.precision_search import PIECES_ADVISED, search_designs

    found = search_designs(searched, 0.11)
    assert found.impossible and found.split is not None and found.split.meets
    assert found.split.choice.pieces == PIECES_ADVISED == 8
    assert "it would with the payload in 8 pieces (--pieces 1,8" in found.summary()
    again = search_designs(searched, 0.11, pieces=[1, PIECES_ADVISED])
    assert not again.impossible and again.certified[0].choice == found.split.choice
    assert again.certified[0].certificate == found.split.certificate


def test_where_the_pieces_tighten_nothing_they_are_not_designed_and_the_search_says_why(searched):
    """A payload of 0.1 g beside a 2 N·m disturbance bound: the pieces' bounds on the worst joint are the whole
    box's (ratios near 1), so the 8-piece design is not run and the reason, with its ratios, is what the search
    reports; on the 0-0.3 kg declaration the same check designs it."""
    import copy

    from robosmc.experiments.precision_search import Choice, _split, evaluate_option
    from robosmc.experiments.scenario import validate

    light = copy.deepcopy(searched)
    light["controllers"][0]["uncertainty"].update(payload=1e-4, disturbance=2.0)
    light = validate(light)
    need = np.full(3, 1e-3)
    near = evaluate_option((light, 0, need, Choice(1000.0)))
    assert not near.meets
    split, why = _split(light, 0, need, near, [Choice(1000.0)])
    assert split is None and why.startswith("the payload in 8 pieces was not designed") and "--pieces 1,8" in why
    near = evaluate_option((searched, 0, np.full(3, 0.11), Choice(1000.0)))
    split, why = _split(searched, 0, np.full(3, 0.11), near, [Choice(1000.0)])
    assert why == "" and split is not None and split.meets and split.choice.pieces == 8
