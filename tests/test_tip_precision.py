"""``robosmc design --tip-precision`` (experiments.tip_precision, issue 30 item 3): the answer re-run and its tube
measured; a tolerance no choice meets reported with what is missing in millimetres."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosmc.cli import main
from robosmc.design.tool_tip import ToolFrame, joint_box_for_tip, tool_bound
from robosmc.experiments.run import run_scenario
from robosmc.experiments.scenario import load_scenario, save_scenario, validate
from robosmc.experiments.tip_precision import search_tip
from robosmc.models import load

LKC = validate({"name": "lkc3 tool", "duration": 2.5, "settle_time": 0.3, "robot": {"model": "lkc3"},
                "tool": {"frame": "tool"}, "trajectory": {"kind": "lkc"}, "plant": {"payload": 0.05},
                "controllers": [{"kind": "suction", "name": "suction", "bandwidth": 20.0, "period": 1e-3,
                                 "uncertainty": {"kind": "links", "inertia": 0.05, "payload": 0.1}}]})


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), tip=st.sampled_from([1e-4, 1e-3, 1e-2]))
def test_the_joints_share_keeps_the_tool_within_the_tip_and_is_not_loose(seed, tip):
    tool = ToolFrame(load("lkc3"), "tool")
    rng = np.random.default_rng(seed)
    q_d = rng.uniform(-1.5, 1.5, (12, 3))
    r = joint_box_for_tip(tool, q_d, tip)
    radius = max(tool_bound(tool, q, r).position for q in q_d)
    assert radius <= tip
    assert np.all(r >= 0.1) or radius >= tip * (1 - 1e-6)  # the bisection stops at the tip unless capped


@pytest.fixture(scope="module")
def found():
    return search_tip(LKC, 5e-3, rates=[1000.0], slower=[1.0])


def test_the_answer_runs_and_its_tube_holds(found, tmp_path):
    assert not found.impossible
    option, tube = found.certified[0]
    assert tube <= 5e-3
    path = found.write(tmp_path)[0]
    summary = json.loads(run_scenario(load_scenario(path), tmp_path / "run").read_text())
    run = next(r for r in summary["runs"] if r["controller"].startswith("suction"))
    assert run["tool_tube_violations"] == 0 and run["tool_certified_share"] > 0.9
    assert run["tool_tube_radius_max"] <= tube + 1e-12  # the run's tube within the design's bound
    assert 0 < run["tool_error_max_after_settle"] < run["tool_tube_radius_max"]


@pytest.mark.long
def test_a_tolerance_no_choice_meets_says_how_many_millimetres_are_missing(tmp_path):
    """2 mm at 1 kHz: the joints' share misses by 0.16 mm on the tool; the joint search's advice (2 kHz, on-line
    estimation, a smaller declaration) is carried to the tool with its own tube."""
    r = search_tip(LKC, 2e-3, rates=[1000.0], slower=[1.0])
    assert r.impossible
    near = min(t for t in r.tubes if np.isfinite(t))
    assert near > 2e-3
    text = r.summary()
    assert f"keeps the tool within {near * 1e3:.4g} mm, {(near - 2e-3) * 1e3:.4g} mm more than asked" in text
    assert r.advice and all(t <= 2e-3 for _, t in r.advice.values())
    assert "it would as declared, at a faster rate: 2000 Hz" in text
    assert r.write(tmp_path) == []


def test_the_command_line(tmp_path, capsys):
    f = save_scenario(LKC, tmp_path / "lkc.toml")
    assert main(["design", str(f), "--tip-precision", "0.005", "--rates", "1000", "--slower", "1", "--write",
                 str(tmp_path / "w")]) == 0
    out = capsys.readouterr().out
    assert "BEST: 1000 Hz" in out and "the tool's tube" in out
    assert (tmp_path / "w" / "tip-option-1.toml").is_file()
    doc = json.loads((tmp_path / "w" / "tip_search.json").read_text())
    assert doc["frame"] == "tool" and doc["options"][0]["tube"] <= 0.005
    assert main(["design", str(f), "--tip-precision", "-1"]) != 0
    assert "--tip-precision must be > 0 m" in capsys.readouterr().err
