"""Slotine's Fig. 5, reduced (four levels, one draw, two bandwidths): the crossing point exists."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosmc.experiments import s85_fig5

from .helpers import assert_claims, assert_reports_render


def test_crossing_interpolation_by_hand():
    # log(su/ct) goes from log 4 to log 0.5: zero at 2/3 of the way
    assert s85_fig5.crossing([0.0, 0.3], [1.0, 2.0], [4.0, 1.0]) == pytest.approx(0.3 * np.log(4) / np.log(8))
    assert s85_fig5.crossing([0.0, 0.1], [1.0, 1.0], [2.0, 3.0]) is None
    assert s85_fig5.crossing([0.0, 0.1], [2.0, 2.0], [1.0, 3.0]) == 0.0


@pytest.fixture(scope="module")
def fig5(flagship):
    out = flagship / "s85-fig5"  # the flagship's part: s85_fig5.run(out, **REDUCED, workers=2)
    return out, json.loads((out / "summary.json").read_text())


@pytest.mark.long  # the flagship's S85 Fig. 5 part (make demo): make test-long
def test_reduced_fig5_claims(fig5):
    out, s = fig5
    assert_claims(s, {"computed_torque_near_perfect_at_zero": True, "crossing_point_exists": True,
                      "suction_better_beyond_crossing": True, "suction_within_certificate_inside_declared_set": True,
                      "alpha_shrinks_as_lambda_grows": True,
                      # computed torque compensates the geared arm's friction (the paper's full h: its error at
                      # r = 0 is 3.8 mrad, 64 without) and the rotor inertias are drawn with the links: alpha
                      # 9.8% on the geared arm against 10.9% direct drive (31% with the rotors left exact; on
                      # the levels 0/0.2/0.4 alone, 16.8 against 16.4%: too coarse to tell; the full sweep:
                      # 12.3 against 28.4%)
                      "geared_arm_enhances_the_effect": True,
                      # the full 6-DOF design beside the 2 x 3-DOF one: 4.0 against 48.7 mrad at r = 0 (it beats
                      # computed torque's 6.3 there: its alpha is 0); the decoupling is what sets alpha
                      "decoupling_costs_precision_at_zero": True,
                      # the full design's own certificates (the full sweep has one void at t = 0.505 s: 5%, draw 0)
                      "full_design_within_certificate_inside_declared_set": True,
                      # no computed-torque run diverges up to 40%: its linearised loop under the 2.5-ms delay
                      # keeps stable to an inertia ratio of 15.5 (lambda 20) and 7.7 (40), i.e. r = 94% / 87%
                      "computed_torque_instability_explained": True})
    lin = {k: v["computed_torque_linearised_instability"] for k, v in s["cases"].items()}
    assert lin["puma560_dd lambda=20"]["level"] == pytest.approx(1 - 1 / 15.545, abs=1e-3)
    assert lin["puma560_dd lambda=40"]["level"] < lin["puma560_dd lambda=20"]["level"]  # a faster loop: sooner
    geared = s["curves"]["puma560 lambda=20"]
    assert geared["computed-torque"]["mean_max_error"][0] < 0.005  # friction compensated: 3.8 mrad
    ct = [r for r in s["runs"] if r["robot"] == "puma560" and r["controller"] == "computed-torque"]
    assert ct and not any(u["kind"].endswith("friction") for r in ct for u in r["undeclared"])
    # the paper's x-axis beside r: the drawn plants' average relative parameter error (0 at r = 0)
    main = s["curves"]["puma560_dd lambda=20"]
    assert main["average_relative_error"][0] == 0 and 0 < main["average_relative_error"][1] < 0.2
    assert 0 < main["crossing_point_average_relative_error"] < main["crossing_point"]
    # the headline numbers in the report's body: alpha (both units), instability level, certifiable level
    assert s["cases"]["puma560_dd lambda=20"]["alpha"] == s["crossing_point"]
    assert s["cases"]["puma560_dd lambda=20"]["alpha_full_design"] == 0.0  # better from zero uncertainty on
    assert {r["controller"] for r in s["runs"]} == {"computed-torque", "suction", "suction-full"}
    page = (out / "report.md").read_text()
    assert "| cases |" in page and "certifiable_level" in page and "computed_torque_unstable_from" in page
    # the margins behind them (measured): computed torque 7.8x below suction at zero uncertainty (margin 2x)
    assert s["claim_details"]["computed_torque_near_perfect_at_zero"]["values"]["ratio"] < 1 / 2
    alphas = [c["crossing_point"] for k, c in s["curves"].items() if k.startswith("puma560_dd")]
    assert alphas[1] < alphas[0]  # strictly: 0.096 < 0.109
    assert s["crossing_point"] is not None
    assert_reports_render(out)
    # what α means, checked on the curves themselves: suction worse below it, better at every level above it
    main = s["curves"]["puma560_dd lambda=20"]
    alpha, levels = s["crossing_point"], main["levels"]
    su, ct = main["suction"]["mean_max_error"], main["computed-torque"]["mean_max_error"]
    below = [lv for lv in levels if lv < alpha]
    above = [lv for lv in levels if lv > alpha]
    assert below and above, (alpha, levels)
    assert all(su[levels.index(lv)] > ct[levels.index(lv)] for lv in below)
    assert all(su[levels.index(lv)] < ct[levels.index(lv)] for lv in above)
    # the 2-sample delay is declared and covered (theory §3.3): no run excluded for it; every in-box level checked,
    # no violation and no void certificate (the premise of the delay's cover held at every tick)
    within = {k: c["suction_within_certificate"] for k, c in s["curves"].items()}
    assert s["claims"]["suction_within_certificate_inside_declared_set"] is all(
        all(w is True for w in v.values()) for v in within.values())
    for key, c in s["curves"].items():
        assert "delay" not in c["excluded_for"] and c["certificate_runs_checked"] > 0, key
        checked = [r for r in s["runs"] if r["controller"] == "suction"
                   and key.startswith(r["robot"] + " ")
                   and f"-l{key.split('=')[1]}-" in r["name"] and not r["outside_declared_bounds"]
                   and not r["undeclared"]]
        assert len(checked) == c["certificate_runs_checked"], key
        for lv, w in c["suction_within_certificate"].items():
            at = [r for r in checked if r["uncertainty_level"] == float(lv)]
            assert w is (None if not at else all(r["bound_violations"] == 0 and r["certificate_void_from"] is None
                                                  for r in at)), (key, lv)
    for key, c in s["curves"].items():
        assert len(c["computed-torque"]["mean_max_error"]) == 4
        assert c["certifiable_level"] >= 0.2
    assert (out / "fig5.png").stat().st_size > 10_000 and (out / "report.md").is_file()
    assert len(list((out / "table").glob("*.parquet"))) == 3 * 4  # 3 cases (2 lambdas + geared) x 4 levels


@pytest.mark.long  # the flagship's S85 Fig. 5 part (make demo): make test-long
def test_resume_keeps_finished_runs(fig5, monkeypatch):
    """A resume recomputes nothing: neither a run nor a certifiable level (kept in certifiable.json)."""
    out, _ = fig5
    before = {p.name: p.stat().st_mtime_ns for p in (out / "table").glob("*.parquet")}
    assert len(json.loads((out / "certifiable.json").read_text())) == 2 * 3  # 3 cases, 2 designs each
    monkeypatch.setattr(s85_fig5, "certifiable_level", lambda *a, **k: pytest.fail("recomputed a level"))
    s85_fig5.run(out, **s85_fig5.REDUCED, workers=1)  # resume: nothing to recompute
    after = {p.name: p.stat().st_mtime_ns for p in (out / "table").glob("*.parquet")}
    assert before == after


@pytest.mark.long  # ~15-20 s: make test-long; resuming a sweep: test_sweep.py, test_bad_input.py
def test_alpha_sensitivity_to_the_motion(tmp_path):
    """One setting of the sensitivity study (a 1-s motion, three levels): alpha of the decoupled design is
    computed from its own runs (measured 6.4% on the full study's levels, 16% for the 0.5-s main case) and the
    full 6-DOF design's is 0 (better than computed torque from zero uncertainty on)."""
    found = s85_fig5.alpha_sensitivity(tmp_path, settings={"move": (1.0,)}, levels=(0.0, 0.1, 0.2), workers=2)
    (tag, f), = found.items()
    assert tag == "move=1"
    ct, dec, full = f["max_error"].values()
    assert None not in ct + dec + full
    assert f["alpha"] == s85_fig5.crossing(f["levels"], ct, dec) and 0 < f["alpha"] < 0.2
    assert f["alpha_full_design"] == 0.0 and full[0] < ct[0]
    assert f["certifiable_level"] >= 0.2 and f["certifiable_level_full_design"] >= f["certifiable_level"]


def test_a_kept_level_is_read_back_and_any_change_computes_it_again(tmp_path, monkeypatch):
    """``certifiable.json``: the same arguments read the kept level (no design), other arguments, another robosmc
    source or ``resume=False`` compute it again."""
    from robosmc.experiments import designs

    calls = []
    monkeypatch.setattr(s85_fig5, "certifiable_level",
                        lambda *a, **k: calls.append((a, k)) or round(0.05 * len(calls), 2))
    first = s85_fig5.kept_level(tmp_path, "puma560_dd", 20.0)
    assert s85_fig5.kept_level(tmp_path, "puma560_dd", 20.0) == first == 0.05 and len(calls) == 1
    assert s85_fig5.kept_level(tmp_path, "puma560_dd", 20.0, None) == 0.1  # the full design: another level
    assert s85_fig5.kept_level(tmp_path, "puma560_dd", 20.0, delay=5) == 0.15
    assert s85_fig5.kept_level(tmp_path, "puma560_dd", 20.0, resume=False) == 0.2
    monkeypatch.setattr(designs, "code_fingerprint", lambda: "another robosmc")
    assert s85_fig5.kept_level(tmp_path, "puma560_dd", 20.0) == 0.25 and len(calls) == 5
    # resume=False computed its own key again and kept the others
    assert len(json.loads((tmp_path / "certifiable.json").read_text())) == 4


def test_a_changed_run_is_never_resumed_from_an_old_row():
    """Run ids carry a hash of the whole scenario: the same run keeps its id (resume), any change (here one more
    controller, as this version added) gets a new one, so a folder from an older version is not reused."""
    sc = s85_fig5.scenario("puma560_dd", 0.2, 20.0, 0, 0.2, 0.2)
    again = s85_fig5.scenario("puma560_dd", 0.2, 20.0, 0, 0.2, 0.2)
    assert s85_fig5.run_id("a", sc) == s85_fig5.run_id("a", again)
    older = {**sc, "controllers": sc["controllers"][:2]}
    assert s85_fig5.run_id("a", older) != s85_fig5.run_id("a", sc)
    assert s85_fig5.run_id("a", sc).startswith("a-")
