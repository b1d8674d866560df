"""Scenario files: validation (one test per kind of error), save/load round trip, run, design, report."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from robosmc.cli import main
from robosmc.experiments.run import design_scenario, regenerate_report, simulate_scenario
from robosmc.experiments.build import build
from robosmc.experiments.scenario import ScenarioError, load_scenario, save_scenario, validate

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
    ({"controllers.1.bandwidth": -3}, r"controllers\[1\]\.bandwidth: must be >= 0.001, got -3"),
    ({"controllers.0.bandwith": 3.0}, r"controllers\[0\]\.bandwith: unknown key \(did you mean 'bandwidth'\? allowed"),
    ({"duration": "long"}, r"duration: must be a number, got 'long'"),
    ({"plant.delay_samples": 1.5}, r"plant\.delay_samples: must be a whole number, got 1.5"),
    ({"controllers.0.kind": "fuzzy"}, r"controllers\[0\]\.kind: must be one of"),
    ({"trajectory.kind": "spline"}, r"trajectory\.kind: must be one of"),
    ({"robot.model": "ur5"}, r"robot\.model: must be one of"),
    ({"robot.urdf": "x.urdf"}, r"robot: give exactly one of model, example, urdf, mjcf"),
    ({"plant.viscous_friction": [0.1, -1.0]}, r"plant\.viscous_friction\[1\]: must be >= 0, got -1.0"),
    ({"simulation.integrator": "euler"}, r"simulation\.integrator: must be one of"),
    ({"plant.modes": [{"joint": 1}]}, r"plant\.modes\[0\]\.frequency: required"),
    ({"extra": 1}, r"extra: unknown key \(allowed"),  # nothing close: no guess
    ({"controllers.0.bandwidth ": 3.0}, r"controllers\[0\]\.'bandwidth ': unknown key \(did you mean 'bandwidth'"),
    ({"plant.pay\tload": 1.0}, r"plant\.'pay\\tload': unknown key"),  # blanks and tabs shown, not hidden
    ({"plant.payload": 1e308}, r"plant\.payload: must be <= 10000, got 1e\+308"),  # MuJoCo's inertia overflowed
    ({"plant.pickup": {"time": 0.1, "payload": 2e4}}, r"plant\.pickup\.payload: must be <= 10000"),
])
def test_each_kind_of_error_names_its_key(change, message):
    with pytest.raises(ScenarioError, match=message):
        validate(with_(change))


ADAPTIVE = {"kind": "adaptive", "bandwidth": 10.0, "period": 0.001, "uncertainty": {"inertia": 0.1, "payload": 0.2}}
TWISTING = {"kind": "super-twisting", "bandwidth": 10.0, "period": 0.001, "uncertainty": {"inertia": 0.1}}
ESTIMATING = {"kind": "suction", "bandwidth": 10.0, "period": 0.001, "uncertainty": {"inertia": 0.05, "payload": 0.2},
              "estimation": {"acceleration_max": 100.0}}


@pytest.mark.parametrize("entry, change, message", [
    (ADAPTIVE, {"dead_zone": -0.1}, r"controllers\[2\]\.dead_zone: must be >= 0, got -0.1"),
    (ADAPTIVE, {"adaptation_rate": 0.0}, r"controllers\[2\]\.adaptation_rate: must be > 0"),
    (ADAPTIVE, {"samples": 1}, r"controllers\[2\]\.samples: must be >= 2"),
    (TWISTING, {"L": [1.0, -1.0]}, r"controllers\[2\]\.L\[1\]: must be >= 0, got -1.0"),
    (TWISTING, {"gain": 1.0}, r"controllers\[2\]\.gain: unknown key"),
    (ESTIMATING, {"estimation": {}}, r"controllers\[2\]\.estimation\.acceleration_max: required"),
    (ESTIMATING, {"estimation": {"acceleration_max": 1.0, "shrink": 2.0}},
     r"controllers\[2\]\.estimation\.shrink: must be <= 1"),
    (ESTIMATING, {"estimation": {"acceleration_max": [1.0, -2.0]}},
     r"controllers\[2\]\.estimation\.acceleration_max\[1\]: must be > 0"),
    (ESTIMATING, {"estimation": {"acceleration_max": 1.0, "rate": 2.0}},
     r"controllers\[2\]\.estimation\.rate: unknown key"),
])
def test_the_controllers_beyond_the_papers_are_validated_like_the_others(entry, change, message):
    sc = copy.deepcopy(MINIMAL)
    sc["controllers"].append({**entry, **change})
    with pytest.raises(ScenarioError, match=message):
        validate(sc)


def test_adaptive_and_super_twisting_run_from_a_scenario():
    sc = copy.deepcopy(MINIMAL)
    sc["controllers"] += [ADAPTIVE, {**TWISTING, "k1": 5.0, "k2": 20.0}]
    results, entries, refused = simulate_scenario(validate(sc))
    assert not refused and len(entries) == 4 and not any(e["diverged"] for e in entries.values())
    adaptive, twisting = (e["params"]["controller"] for e in list(entries.values())[2:])
    assert adaptive["name"] == "adaptive" and len(adaptive["Gamma"]) == 3  # two links and the payload
    assert twisting["k1"] == [5.0, 5.0] and twisting["k2"] == [20.0, 20.0]


def test_suction_with_estimation_runs_from_a_scenario_and_its_build_errors_name_the_table():
    sc = copy.deepcopy(MINIMAL)
    sc["controllers"].append(ESTIMATING)
    results, entries, refused = simulate_scenario(validate(sc))
    assert not refused and len(entries) == 3
    est = list(entries.values())[2]["params"]["controller"]
    assert est["name"] == "suction-estimating" and est["estimator"]["intervals_used"] == 199
    bad = copy.deepcopy(MINIMAL)
    bad["controllers"].append({**ESTIMATING, "estimation": {"acceleration_max": 1.0, "events": [0.0005]}})
    with pytest.raises(ScenarioError, match=r"controllers\[2\].*events must be times"):
        build(validate(bad))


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


@pytest.mark.long  # every example (~10 s): make test-long; one example through the command line: the test below
def test_every_example_scenario_designs_and_runs(tmp_path):
    for path in sorted(EXAMPLES.glob("*.toml")):
        if "sweep" in path.stem:
            continue
        sc = load_scenario(path)
        assert "bandwidth limit" in design_scenario(sc)
        sc["duration"], sc["settle_time"] = 0.3, 0.1  # a short run: the full one is the CLI's job
        results, entries, _ = simulate_scenario(validate(sc))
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


def _schema_validator():
    import jsonschema

    from robosmc.experiments.scenario import json_schema

    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_published_schema_accepts_every_example_and_rejects_what_the_loader_rejects():
    v = _schema_validator()
    files = sorted(EXAMPLES.glob("*.toml"))
    scenarios = [f for f in files if "sweep" not in f.name]
    assert len(scenarios) >= 3
    for f in scenarios:
        errors = list(v.iter_errors(tomllib.loads(f.read_text())))
        assert not errors, (f.name, [e.message for e in errors])
    assert not list(v.iter_errors(MINIMAL))
    # each mutation the loader refuses (the parametrised cases above) the schema refuses too
    for change in ({"controllers.1.bandwidth": -3}, {"controllers.0.bandwith": 3.0}, {"duration": "long"},
                   {"plant.delay_samples": 1.5}, {"controllers.0.kind": "fuzzy"}, {"trajectory.kind": "spline"},
                   {"robot.model": "ur5"}, {"robot.urdf": "x.urdf"}, {"plant.viscous_friction": [0.1, -1.0]},
                   {"simulation.integrator": "euler"}, {"plant.modes": [{"joint": 1}]}, {"extra": 1}):
        with pytest.raises(ScenarioError):
            validate(with_(change))
        assert list(v.iter_errors(with_(change))), change


def _keys(node, path=""):
    """Every ``(path, property schema)`` of a JSON Schema, through arrays, alternatives and kind branches."""
    if not isinstance(node, dict):
        return
    for k, v in node.get("properties", {}).items():
        yield f"{path}.{k}", v
        yield from _keys(v, f"{path}.{k}")
    for alt in ("anyOf", "oneOf", "allOf"):
        for x in node.get(alt, []):
            yield from _keys(x, path)
    for sub in ("then", "items"):
        if sub in node:
            yield from _keys(node[sub], path + ("[]" if sub == "items" else ""))


def _takes_numbers(v) -> bool:
    """A property whose value is, or holds, a number."""
    if v.get("type") in ("number", "integer"):
        return True
    return any(_takes_numbers(x) for x in v.get("anyOf", [])) or ("items" in v and _takes_numbers(v["items"]))


def test_every_key_is_described_and_every_number_has_its_unit():
    """Issue 28 item 7: an editor shows each key's meaning, and a number's unit in brackets ([1]: a ratio)."""
    import re

    from robosmc.experiments.scenario import json_schema
    from robosmc.experiments.sweep import json_schema as sweep_schema

    for schema in (json_schema(), sweep_schema()):
        keys = list(_keys(schema))
        assert len(keys) >= (150 if schema["title"] == "robosmc scenario" else 5)
        assert [p for p, v in keys if not v.get("description")] == []
        numbers = [(p, v["description"]) for p, v in keys if _takes_numbers(v)]
        assert len(numbers) >= (80 if schema["title"] == "robosmc scenario" else 2)
        assert [(p, d) for p, d in numbers if not re.search(r"\[[^\[\]]+\]$", d)] == []
    units = {p: d for p, d in numbers}
    assert units[".draws"].endswith("[count]")
    described = dict(_keys(json_schema()))
    assert described[".plant.viscous_friction"]["description"].endswith("[N·m·s/rad]")
    assert described[".controllers[].bandwidth"]["description"].endswith("[rad/s]")


def test_a_typo_inside_a_controller_is_reported_as_that_key_by_the_schema():
    """The schema is discriminated by ``kind``: an editor names the wrong key of that kind's table, not a
    mismatch with every kind (before: "'uncertainty' was unexpected / 'pd' was expected")."""
    import jsonschema

    v = _schema_validator()
    sc = tomllib.loads((EXAMPLES / "lkc_computed_torque_vs_suction.toml").read_text())
    i = [c["kind"] for c in sc["controllers"]].index("suction")
    for where, key in (([], "uncertainity"), (["uncertainty"], "inertiaa")):
        bad = copy.deepcopy(sc)
        node = bad["controllers"][i]
        for k in where:
            node = node[k]
        node[key] = 0.1
        errors = list(v.iter_errors(bad))
        assert len(errors) == 1, [e.message for e in errors]
        best = jsonschema.exceptions.best_match(errors)
        assert list(best.absolute_path) == ["controllers", i, *where] and repr(key) in best.message, best.message
        with pytest.raises(ScenarioError, match=key):  # the loader says the same
            validate(bad)
    bad = copy.deepcopy(sc)
    bad["controllers"][i]["kind"] = "sucton"
    best = jsonschema.exceptions.best_match(v.iter_errors(bad))
    assert list(best.absolute_path) == ["controllers", i, "kind"] and "'suction'" in best.message


def test_controller_defaults_are_the_constructors_own():
    """No default restated: every controller key that is a constructor argument defaults to the signature's value."""
    import inspect

    from robosmc.controllers import PD, ComputedTorque, LKCController, SuctionController

    given = [{"kind": "pd", "bandwidth": 5.0, "period": 1e-3},
             {"kind": "computed-torque", "bandwidth": 5.0, "period": 1e-3},
             {"kind": "suction", "bandwidth": 5.0, "period": 1e-3},
             {"kind": "lkc", "fast_period": 1e-3, "slow_period": 1e-2}]
    sc = validate({**MINIMAL, "controllers": copy.deepcopy(given)})
    checked = 0
    for entry, g, cls in zip(sc["controllers"], given, (PD, ComputedTorque, SuctionController, LKCController)):
        params = inspect.signature(cls.__init__).parameters
        for key, value in entry.items():
            if key not in g and key in params and params[key].default is not inspect.Parameter.empty:
                default = params[key].default
                assert value == (list(default) if isinstance(default, tuple) else default), (cls.__name__, key)
                checked += 1
    assert checked >= 15
    assert sc["controllers"][3]["precompute"] is False  # it was True in the scenario and False in the constructor


def test_committed_schema_file_is_the_generated_one():
    from robosmc.experiments.scenario import json_schema_text

    committed = (EXAMPLES.parent / "docs" / "scenario.schema.json").read_text()
    assert committed == json_schema_text() + "\n", "run: robosmc schema --out docs/scenario.schema.json"


def test_mujoco_model_path_is_relative_to_the_scenario_and_the_timestep_is_checked_by_design(tmp_path):
    import shutil

    from robosmc.models import bundled_path

    shutil.copy(bundled_path("lkc3").with_name("mujoco_lkc3.xml"), tmp_path / "arm.xml")
    text = (EXAMPLES / "mujoco_lkc3.toml").read_text().replace('engine = "mujoco"',
                                                                'engine = "mujoco"\nmujoco_model = "arm.xml"')
    (tmp_path / "s.toml").write_text(text)
    sc = load_scenario(tmp_path / "s.toml")
    assert sc["plant"]["mujoco_model"] == str((tmp_path / "arm.xml").resolve())
    assert "undeclared" in design_scenario(sc)
    (tmp_path / "bad.toml").write_text(text.replace("mujoco_timestep = 0.001", "mujoco_timestep = 0.0003"))
    with pytest.raises(ScenarioError, match=r"plant\.mujoco_timestep: .*divisor of 0\.001 s"):
        design_scenario(load_scenario(tmp_path / "bad.toml"))


def test_a_urdf_with_an_srdf_of_rotors_in_a_scenario_file_in_both_engines(tmp_path):
    """``robot.rotors``: an SRDF beside a user's URDF (here the Talos arm's copy and its SRDF, copied next to the
    scenario and named relative to it) gives the model each joint's armature, 0.1 kg m², and the MuJoCo plant of
    the same URDF the same; with an MJCF it is refused, naming the key."""
    import shutil

    from robosmc.experiments.build import build
    from robosmc.models.third_party import HOME, example_robot_path, example_robot_rotors

    shutil.copy(example_robot_path("talos_arm", tmp_path / "arm"), tmp_path / "talos.urdf")
    shutil.copy(example_robot_rotors("talos_arm"), tmp_path / "talos.srdf")
    home = HOME["talos_arm"]
    (tmp_path / "s.toml").write_text(f"""duration = 0.1
[robot]
urdf = "talos.urdf"
rotors = "talos.srdf"
[plant]
engine = "mujoco"
mujoco_timestep = 0.001
[trajectory]
kind = "quintic"
start = {home}
end = {home}
duration = 0.1
[[controllers]]
kind = "pd"
bandwidth = 10.0
period = 0.001
""")
    sc = load_scenario(tmp_path / "s.toml")
    assert sc["robot"]["rotors"] == str((tmp_path / "talos.srdf").resolve())
    b = build(sc)
    np.testing.assert_allclose(b.model.armature, 0.1, rtol=1e-12)
    np.testing.assert_allclose(b.plant.model.dof_armature, 0.1, rtol=1e-12)
    with pytest.raises(ScenarioError, match=r"^robot\.rotors: only with urdf"):
        validate({**sc, "robot": {"mjcf": str(tmp_path / "talos.urdf"), "rotors": "talos.srdf"}})


def test_an_example_robot_data_arm_by_name_in_both_engines():
    """Issue 28, item 8: ``robot.example = "panda"`` loads the package's arm (the same model as
    :func:`~robosmc.models.third_party.example_robot`), its payload on its last link in MuJoCo; an unknown name
    and a second source are refused naming the key."""
    from robosmc.experiments.build import build
    from robosmc.models import Perturbation
    from robosmc.models.third_party import example_robot

    sc = {"duration": 0.2, "robot": {"example": "panda"},
          "trajectory": {"kind": "quintic", "start": [0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8],
                         "end": [0.1, -0.8, 0.0, -2.2, 0.0, 1.6, 0.8], "duration": 0.2},
          "controllers": [{"kind": "computed-torque", "bandwidth": 20.0, "period": 0.001}]}
    b = build(validate(sc))
    ref = example_robot("panda")[0]
    q = np.array(sc["trajectory"]["start"])
    assert b.model.name == "panda" and b.model.tip_frame == "panda_link7"
    np.testing.assert_allclose(b.model.mass_matrix(q), ref.mass_matrix(q), rtol=1e-12)
    mj = build(validate({**sc, "plant": {"engine": "mujoco", "mujoco_timestep": 0.001, "payload": 0.2}})).plant
    np.testing.assert_allclose(mj.rigid_body_torque(q, np.zeros(7), np.zeros(7)),
                               Perturbation.uniform(7, payload=0.2).apply(ref).gravity(q), rtol=1e-6, atol=1e-6)
    # the Talos arm's rotors (its SRDF's, 0.1 kg m² a joint) in the model and in the MuJoCo plant alike; a
    # plant.armature of the scenario's own replaces them
    home = [0.3, 0.2, -0.8, 0.0, 0.3, 0.0]
    talos = {**sc, "robot": {"example": "talos_arm"},
             "trajectory": {"kind": "quintic", "start": home, "end": home, "duration": 0.2},
             "plant": {"engine": "mujoco", "mujoco_timestep": 0.001}}
    b = build(validate(talos))
    np.testing.assert_allclose(b.model.armature, 0.1, rtol=1e-12)
    np.testing.assert_allclose(b.plant.model.dof_armature, 0.1, rtol=1e-12)
    mine = build(validate({**talos, "plant": {**talos["plant"], "armature": 0.05}})).plant
    np.testing.assert_allclose(mine.model.dof_armature, 0.05, rtol=1e-12)
    with pytest.raises(ScenarioError, match=r"^robot\.example: must be one of \["):
        validate({**sc, "robot": {"example": "pandas"}})
    with pytest.raises(ScenarioError, match=r"^robot: give exactly one of model, example, urdf, mjcf"):
        validate({**sc, "robot": {"example": "panda", "model": "lkc3"}})
