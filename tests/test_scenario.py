"""Scenario files: validation (one test per kind of error), save/load round trip, run, design, report."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import pytest

from robosmc.cli import main
from robosmc.experiments.run import design_scenario, regenerate_report, simulate_scenario
from robosmc.experiments.scenario import ScenarioError, build, load_scenario, save_scenario, validate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

MINIMAL = {
    "duration": 0.2,
    "robot": {"model": "planar2"},
    "trajectory": {"kind": "quintic", "start": [0.0, 0.5], "end": [0.3, 0.2], "duration": 0.2},
    "controllers": [{"kind": "computed-torque", "bandwidth": 10.0, "period": 0.001},
                    {"kind": "pd", "bandwidth": 10.0, "period": 0.001}],
}


def with_(path_value):
    sc = copy.deepcopy(MINIMAL)
    for path, value in path_value.items():
        node = sc
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
        node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return sc


@pytest.mark.parametrize("change, message", [
    ({"controllers.1.bandwidth": -3}, r"controllers\[1\]\.bandwidth: must be > 0, got -3"),
    ({"controllers.0.bandwith": 3.0}, r"controllers\[0\]\.bandwith: unknown key"),
    ({"duration": "long"}, r"duration: must be a number, got 'long'"),
    ({"plant.delay_samples": 1.5}, r"plant\.delay_samples: must be a whole number, got 1.5"),
    ({"controllers.0.kind": "fuzzy"}, r"controllers\[0\]\.kind: must be one of"),
    ({"trajectory.kind": "spline"}, r"trajectory\.kind: must be one of"),
    ({"robot.model": "ur5"}, r"robot\.model: must be one of"),
    ({"robot.urdf": "x.urdf"}, r"robot: give exactly one of model, urdf, mjcf"),
    ({"plant.viscous_friction": [0.1, -1.0]}, r"plant\.viscous_friction\[1\]: must be >= 0, got -1.0"),
    ({"simulation.integrator": "euler"}, r"simulation\.integrator: must be one of"),
    ({"plant.modes": [{"joint": 1}]}, r"plant\.modes\[0\]\.frequency: required"),
    ({"extra": 1}, r"extra: unknown key"),
])
def test_each_kind_of_error_names_its_key(change, message):
    with pytest.raises(ScenarioError, match=message):
        validate(with_(change))


def test_errors_found_while_building_name_their_key():
    with pytest.raises(ScenarioError, match=r"trajectory\.start: has 3 entries, the robot has 2 joints"):
        build(validate(with_({"trajectory.start": [0, 0, 0]})))
    with pytest.raises(ScenarioError, match=r"plant\.modes\[0\]\.joint: must be in 1\.\.2, got 5"):
        build(validate(with_({"plant.modes": [{"joint": 5, "frequency": 10.0}]})))
    bad = with_({"controllers.0": {"kind": "computed-torque", "period": 0.0, "bandwidth": 5.0}})
    with pytest.raises(ScenarioError, match=r"controllers\[0\]\.period: must be > 0, got 0.0"):
        validate(bad)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario("no-such-file.toml")


def test_save_load_round_trip(tmp_path):
    sc = load_scenario(EXAMPLES / "puma_structural_mode.toml")
    path = save_scenario(sc, tmp_path / "copy.toml")
    assert load_scenario(path) == sc
    assert tomllib.loads(path.read_text())["robot"]["model"] == "puma560_dd"


def test_every_example_scenario_designs_and_runs(tmp_path):
    for path in sorted(EXAMPLES.glob("*.toml")):
        if "sweep" in path.stem:
            continue
        sc = load_scenario(path)
        assert "bandwidth limit" in design_scenario(sc)
        sc["duration"] = 0.3  # a short run: the full one is the CLI's job
        results, entries = simulate_scenario(validate(sc))
        assert entries and all(not e["diverged"] for e in entries.values())


def test_run_and_report_from_the_command_line(tmp_path, capsys):
    sc = load_scenario(EXAMPLES / "lkc_computed_torque_vs_suction.toml")
    sc["duration"] = 0.5
    path = save_scenario(sc, tmp_path / "s.toml")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["runs"]) == 3 and summary["scenario"]["duration"] == 0.5
    assert (out / "report.md").read_text().count("![") == 2
    (out / "errors.png").unlink()
    (out / "report.md").unlink()
    assert main(["report", str(out)]) == 0  # figures from the saved results, no simulation
    assert (out / "errors.png").stat().st_size > 10_000 and (out / "report.md").is_file()
    assert main(["design", str(path)]) == 0
    assert "predicted" not in capsys.readouterr().err
    regenerate_report(out)
    sc["outputs"] = {"figures": False, "results": False}
    quiet = tmp_path / "quiet"
    assert main(["run", str(save_scenario(sc, tmp_path / "q.toml")), "--out", str(quiet)]) == 0
    assert not (quiet / "results").exists() and not (quiet / "errors.png").exists()
    assert (quiet / "summary.json").is_file() and (quiet / "report.md").is_file()
