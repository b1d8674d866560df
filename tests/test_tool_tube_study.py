"""``robosmc reproduce tool-tube`` (experiments.tool_tube_study): its claims can fail, and a small run computes
them from its runs."""

from __future__ import annotations

import copy
import json

import pytest

from robosmc.experiments.tool_tube_study import _claims, run


def _run(name, controller, plant, *, violations=0, share=1.0, end=0.005, tight=0.35, undeclared=(),
         diverged=False):
    return {"name": name, "controller": controller, "plant": plant, "tool_tube_violations": violations,
            "tool_certified_share": share, "tool_tube_radius_end": end, "tool_tube_tightness": tight,
            "undeclared": [{"kind": k} for k in undeclared], "saturated_ticks": 0, "diverged": diverged}


def _parts():
    runs = [_run(f"p{k}", "suction, fixed box", f"p{k}") for k in range(3)]
    runs += [_run("p0 est", "suction, estimating", "p0", end=0.001), _run("p0 ct", "computed torque", "p0",
                                                                            share=0.0, end=None, tight=None)]
    return {("panda", "pinocchio"): {"refused": None, "runs": runs, "path_build_s": 0.3}}


def test_the_claims_hold_on_clean_runs_and_each_fails_on_its_own_defect():
    claims = _claims(_parts(), 3)
    assert all(c.holds for c in claims.values()), {k: c.detail for k, c in claims.items()}
    defects = {
        "panda_pinocchio_tube_holds": [lambda p: p["runs"][1].update(tool_tube_violations=2),
                                       lambda p: p["runs"][1].update(diverged=True),
                                       lambda p: p["runs"][1].update(undeclared=[{"kind": "integration"}]),
                                       lambda p: p["runs"].pop(2),  # fewer fixed-box runs than asked
                                       lambda p: p.update(refused="rho(P) >= 1")],
        "panda_pinocchio_tube_certified": [lambda p: p["runs"][0].update(tool_certified_share=0.5)],
        "panda_pinocchio_estimation_narrows_the_tube": [lambda p: p["runs"][3].update(tool_tube_radius_end=0.01),
                                                        lambda p: p["runs"][3].update(tool_tube_radius_end=None)],
        "panda_tube_tightness": [lambda p: [r.update(tool_tube_tightness=0.1) for r in p["runs"]]],
        "path_within_one_second": [lambda p: p.update(path_build_s=1.5)],
    }
    for name, changes in defects.items():
        for change in changes:
            parts = copy.deepcopy(_parts())
            change(parts[("panda", "pinocchio")])
            assert not _claims(parts, 3)[name].holds, name


@pytest.mark.long
def test_a_small_reproduction_computes_its_claims_from_its_runs(tmp_path):
    path = run(tmp_path, arms=("ur5",), engines=("pinocchio",), plants_per_arm=3, estimated=1, workers=1)
    s = json.loads(path.read_text())
    assert len(s["runs"]) == 5 and all(s["claims"].values()), s["claim_details"]
    again = run(tmp_path, arms=("ur5",), engines=("pinocchio",), plants_per_arm=3, estimated=1, workers=1)
    assert json.loads(again.read_text())["runs"] == s["runs"]  # resumed from the part written: the same runs
    assert (tmp_path / "report.html").read_text().count("The tool's tube") == 1
