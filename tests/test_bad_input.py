"""Bad input, as issue 14 found it: each a one-line error naming the key or file, raised before any work.

Each case is one finding of the fuzzing that filed the issue (a type, a
shape, a file, a work budget, a number out of range, an output or a sweep
that is not the same sweep), now a :class:`ScenarioError` (or ``ModelError``)
whose message names the key path, and, through the command line, exit 2
with one line on stderr.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import textwrap
from pathlib import Path

import pytest
import tomli_w

from robosmc.cli import main
from robosmc.errors import RobosmcError
from robosmc.experiments.build import build
from robosmc.experiments.run import run_scenario
from robosmc.experiments.scenario import ScenarioError, save_scenario, validate
from robosmc.experiments.sweep import load_sweep, run_sweep

from .test_scenario import MINIMAL, with_

LKC = {"duration": 0.05, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
       "controllers": [{"kind": "computed-torque", "bandwidth": 20.0, "period": 0.001},
                       {"kind": "lkc", "fast_period": 0.001, "slow_period": 0.01},
                       {"kind": "suction", "bandwidth": 20.0, "period": 0.001,
                        "uncertainty": {"inertia": 0.02, "payload": 0.01}}]}


def lkc_with(**changes):
    sc = copy.deepcopy(LKC)
    for path, value in changes.items():
        node, keys = sc, path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
        node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return sc


# ----- types and shapes: at load (validate), no robot needed -------------------------------------------------
@pytest.mark.parametrize("change, where", [
    ({"seed": 18446744073709551616}, r"^seed: must be at most"),
    ({"seed": 10**400}, r"^seed: must be finite, got a number of 401 digits"),
    ({"trajectory.kind": [1]}, r"^trajectory\.kind: must be a string"),
    ({"controllers.0.Kv": [[1.0, 0.0], [0.0]], "controllers.0.Kp": 1.0}, r"^controllers\[0\]\.Kv\[1\]: has 1"),
    ({"controllers.0.Kv": [[1.0, 0.0, 2.0], [0.0, 1.0, 2.0]], "controllers.0.Kp": 1.0},
     r"^controllers\[0\]\.Kv: a gain matrix must be square"),
    ({"plant.payload_offset": [0.0, 0.0]}, r"^plant\.payload_offset: must have 3 entries, got 2"),
    ({"plant.payload_offset": 0.1}, r"^plant\.payload_offset: must be an array"),
    ({"plant.random": {"payload": [0.1]}}, r"^plant\.random\.payload: must have 2 entries, got 1"),
    ({"trajectory": {"kind": "sequence", "waypoints": [[0.0, 0.0], [0.1]], "durations": [0.1]}},
     r"^trajectory\.waypoints\[1\]: has 1 entries, row 0 has 2"),
    ({"settle_time": 0.2}, r"^settle_time: must be < duration"),
    ({"trajectory.duration": 5e-324}, r"^trajectory\.duration: must be >= 1e-06"),
    ({"trajectory.duration": 1e308}, r"^trajectory\.duration: must be <= 1e\+09"),  # fuzz case 3857: T² overflowed
    ({"plant.perturbation": {"length": 1e308}}, r"^plant\.perturbation\.length: must be <= 100"),  # case 9653
    ({"controllers.0.period": 0.5}, r"^controllers\[0\]\.period: 0\.5 s is longer than the duration"),
])
def test_types_and_shapes_are_refused_at_load_naming_the_key(change, where):
    with pytest.raises(ScenarioError, match=where):
        validate(with_(change))


def test_uncertainty_payload_offset_of_the_wrong_length_names_the_controller():
    sc = lkc_with(controllers__2__uncertainty__payload_offset=[0.0, 0.1])
    with pytest.raises(ScenarioError, match=r"^controllers\[2\]\.uncertainty\.payload_offset: must have 3 entries"):
        validate(sc)


@pytest.mark.parametrize("changes, where", [
    ({"plant__torque_limits": [1.0, 2.0]}, r"^plant\.torque_limits: has 2 entries, the robot has 3 joints"),
    ({"controllers__2__eta": [0.1, 0.1]}, r"^controllers\[2\]\.eta: has 2 entries"),
    ({"controllers__0__Kv": [[1.0, 0.0], [0.0, 1.0]], "controllers__0__Kp": 1.0, "controllers__0__bandwidth": None},
     r"^controllers\[0\]\.Kv: has 2 x 2, the robot has 3 joints"),
    ({"plant__engine": "mujoco", "plant__armature": [0.001, 0.001]}, r"^plant\.armature: has 2 entries"),
    ({"controllers__1__slow_period": 1e308}, r"^controllers\[1\]\.slow_period: must be in \[fast_period, duration\]"),
    # rotor-inertia draws are for our plant; MuJoCo's rotor inertia is plant.armature (never silently dropped)
    ({"plant__engine": "mujoco", "plant__random": {"armature": 0.1}}, r"^plant\.random\.armature: not supported"),
    ({"plant__random": {"armature": 1.0}}, r"^plant\.random\.armature: must be < 1"),
])
def test_per_joint_lengths_and_cross_key_rules_name_the_key(changes, where):
    sc = lkc_with(**{k: v for k, v in changes.items() if v is not None})
    if changes.get("controllers__0__bandwidth", 1) is None:
        del sc["controllers"][0]["bandwidth"]
    with pytest.raises(ScenarioError, match=where):
        build(validate(sc))


def test_a_payload_on_the_universe_frame_is_refused(tmp_path):
    sc = lkc_with(robot={"model": "lkc3", "tip_frame": "universe"}, plant={"payload": 0.1})
    with pytest.raises(RobosmcError, match=r"tip_frame"):
        build(validate(sc))


# ----- the work budget -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("changes, where", [
    ({"controllers__0__period": 1e-300}, r"work budget: 5e\+298 plant steps \(duration 0\.05 s / controllers\[0\]"),
    ({"duration": 1e30}, r"work budget: .* plant steps"),
    ({"controllers__0__period": 1e-9}, r"work budget: .*controllers\[0\]\.period 1e-09 s"),
    ({"simulation__substeps": 1000000}, r"work budget: .* x simulation\.substeps 1e\+06"),
    ({"plant__delay_samples": 1000000000}, r"work budget: about .* GiB .*plant\.delay_samples"),
    ({"plant__engine": "mujoco", "plant__mujoco_timestep": 1e-9}, r"work budget: .*plant\.mujoco_timestep 1e-09"),
])
def test_the_work_budget_refuses_with_the_estimate_and_the_key(changes, where):
    sc = lkc_with(**changes)
    if "duration" in changes:
        sc["controllers"][1]["slow_period"] = 0.01
    with pytest.raises(ScenarioError, match=where):
        build(validate(sc))


def test_the_work_budget_is_settable_and_the_estimate_is_the_tick_count():
    from robosmc.experiments.budget import Budget, check_budget

    sc = validate(lkc_with())
    work = check_budget(sc, 3)
    assert work.steps == pytest.approx(3 * 0.05 / 0.001)  # three controllers, 50 ticks each, one step per tick
    with pytest.raises(ScenarioError, match=r"150 plant steps .* above the limit 149"):
        check_budget(sc, 3, Budget(max_ticks=149))
    check_budget(sc, 3, Budget(max_ticks=150))


# ----- files -------------------------------------------------------------------------------------------------------
def test_a_file_that_is_not_utf8_is_one_error(tmp_path):
    p = tmp_path / "s.toml"
    p.write_bytes(b'name = "a\xff"\nduration = 1.0\n')
    from robosmc.experiments.scenario import load_scenario

    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(byte 9: "):
        load_scenario(p)


@pytest.mark.parametrize("name", ["a" * 5000 + ".toml", "bad\x00name.toml"])
def test_a_path_the_system_refuses_is_one_error(tmp_path, name):
    from robosmc.experiments.scenario import load_scenario

    with pytest.raises(ScenarioError, match=r"scenario file"):
        load_scenario(str(tmp_path / name))


@pytest.mark.parametrize("kind, key, value", [("links", "mass", 0.05), ("links", "com", 0.01),
                                             ("intervals", "armature", 0.1), ("intervals", "armature_range", 0.1)])
def test_a_declaration_key_of_the_other_kind_is_refused_and_the_advice_works(kind, key, value):
    """Issue 28, item 2: ``mass = 5.0`` under ``kind = "links"`` exited 0 with the same design (the key was
    allowed and ignored). Now it is refused naming the kind it acts in; either advice (that kind, or the key
    removed) then gives a declaration that uses or drops it, and the validated scenario validates again."""
    sc = copy.deepcopy(LKC)
    table = {"kind": kind, key: value}
    sc["controllers"] = [{"kind": "suction", "bandwidth": 20.0, "period": 1e-3, "uncertainty": table}]
    other = "intervals" if kind == "links" else "links"
    with pytest.raises(ScenarioError, match=rf'^controllers\[0\]\.uncertainty\.{key}: acts only with kind = "{other}"'
                                            rf'.*set kind = "{other}" or remove {key}$'):
        validate(sc)
    for advice in ({"kind": other, key: value}, {"kind": kind}):
        sc["controllers"][0]["uncertainty"] = advice
        v = validate(sc)
        assert validate(v) == v
        from robosmc.experiments.build import build_uncertainty
        from robosmc.models import load

        unc = build_uncertainty(v["controllers"][0]["uncertainty"], load("lkc3"))
        default = build_uncertainty(validate({**sc, "controllers": [{**sc["controllers"][0], "uncertainty": {
            "kind": advice["kind"]}}]})["controllers"][0]["uncertainty"], load("lkc3"))
        # the key acts where it is taken: the declaration differs from that kind's default one
        assert (unc.describe() != default.describe()) is (key in advice)


@pytest.mark.parametrize("key", ["robot.urdf", "robot.mjcf", "plant.mujoco_model"])
def test_a_robot_file_path_with_a_nul_character_is_refused_naming_the_key(tmp_path, key):
    """Issue 28, item 9: a NUL byte in a file key reached the path resolution (``ValueError: embedded null
    byte``, an internal error, exit 1); now one line naming the key, exit 2."""
    sc = copy.deepcopy(LKC)
    section, k = key.split(".")
    if section == "robot":
        sc["robot"] = {k: "ro\x00bot.urdf"}
    else:
        sc["plant"] = {k: "ro\x00bot.xml"}
    with pytest.raises(ScenarioError, match=rf"^{key.replace('.', '[.]')}: must be a file's path .*NUL"):
        validate(sc)
    f = tmp_path / "s.toml"
    f.write_text(tomli_w.dumps(sc))  # TOML writes the NUL as \u0000, as a user's file would have it
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 2


@pytest.mark.parametrize("name", ["a" * 300 + ".urdf", "a" * 300 + ".xml", "bad\x00name.urdf"])
def test_a_robot_file_name_the_system_refuses_is_one_model_error_from_the_library(tmp_path, name):
    """Issue 28, item 9: a 300-character file name raised a bare ``OSError`` from the loader; now a
    ``ModelError`` naming the file, as a missing file is."""
    from robosmc.errors import ModelError
    from robosmc.models import from_mjcf, from_urdf

    load = from_mjcf if name.endswith(".xml") else from_urdf
    with pytest.raises(ModelError, match=r"(URDF|MJCF) file .*(cannot be opened: File name too long|does not exist)"):
        load(str(tmp_path / name))


@pytest.mark.parametrize("mass, inertia, where", [
    ("0", "0", r"body 'link'.*moves no mass"),  # a massless body on a joint: a singular mass matrix
    ("-1", "0.01", r"body 'link'.*mass -1.0 kg"),
    ("nan", "0.01", r"moving link link could not be read, so it would load massless \(the parser said: .*mass "
                    r"\[nan\] is not a float")])
def test_a_robot_file_with_a_non_physical_mass_is_refused_naming_the_body(tmp_path, mass, inertia, where):
    from robosmc.errors import ModelError
    from robosmc.models import from_urdf

    urdf = tmp_path / "bad.urdf"
    urdf.write_text(textwrap.dedent(f"""\
        <robot name="bad"><link name="base"/>
        <link name="link"><inertial><mass value="{mass}"/><origin xyz="0.5 0 0"/>
        <inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="link"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="10" velocity="5"/></joint></robot>"""))
    with pytest.raises(ModelError, match=where):
        from_urdf(urdf)


def test_a_robot_file_with_an_impossible_inertia_is_refused_naming_the_body(tmp_path):
    from robosmc.errors import ModelError
    from robosmc.models import from_urdf

    urdf = tmp_path / "bad.urdf"
    urdf.write_text(textwrap.dedent("""\
        <robot name="bad"><link name="base"/>
        <link name="link"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
        <inertia ixx="0.01" iyy="0.01" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="link"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="10" velocity="5"/></joint></robot>"""))
    with pytest.raises(ModelError, match=r"body 'link'.*triangle"):
        from_urdf(urdf)


# ----- outputs -----------------------------------------------------------------------------------------------------
def test_controllers_whose_names_slug_alike_keep_both_results(tmp_path):
    sc = with_({"controllers.0.name": "名前", "controllers.1.name": "日本"})
    run_scenario(validate(sc), tmp_path)
    files = sorted(p.name for p in (tmp_path / "results").glob("*.npz"))
    assert len(files) == 2, files
    from robosmc.experiments.results_io import _slug

    assert _slug("名前") == _slug("名前") and _slug("computed torque 1") != _slug("computed_torque_1")
    assert _slug("suction") == "suction"  # a safe name is kept as it is


@pytest.mark.parametrize("kind", ["file", "proc"])
def test_an_output_folder_that_cannot_be_written_is_refused_before_any_run(tmp_path, kind, monkeypatch):
    import robosmc.experiments.run as run_module

    out = tmp_path / "x"
    if kind == "file":
        out.write_text("")
    else:
        out = Path("/proc/robosmc-out")
    monkeypatch.setattr(run_module, "simulate_scenario", lambda *a, **k: pytest.fail("simulated before the check"))
    with pytest.raises(RobosmcError, match=r"output folder"):
        run_scenario(validate(MINIMAL), out)


# ----- sweeps ------------------------------------------------------------------------------------------------------
def _sweep_files(tmp_path, body):
    save_scenario(validate(MINIMAL), tmp_path / "base.toml")
    p = tmp_path / "sweep.toml"
    p.write_text(body)
    return p


@pytest.mark.parametrize("body, where", [
    ('base = "base.toml"\nseed = "x"\n', r"^seed: must be a number"),
    ('base = 5\n', r"^base: must be a string"),
    ('base = "base.toml"\nseed = 1.7\n', r"^seed: must be a whole number"),
    ('base = "base.toml"\ndraws = true\n', r"^draws: must be a number"),
    ('base = "base.toml"\nname = 7\n', r"^name: must be a string"),
    ('base = "base.toml"\n[axes]\n"duration" = []\n', r"^axes\.duration: must be a non-empty array"),
    ('base = "base.toml"\ndraws = 1e9\n[axes]\n"plant.payload" = [0.0, 0.1]\n', r"^draws: 1000000000 draws x 2 points"),
])
def test_sweep_files_are_checked_at_load(tmp_path, body, where):
    with pytest.raises(ScenarioError, match=where):
        load_sweep(_sweep_files(tmp_path, body))


def test_an_axis_through_a_value_and_a_bad_point_are_refused_before_the_first_run(tmp_path, monkeypatch):
    import robosmc.experiments.sweep as sweep_module

    monkeypatch.setattr(sweep_module, "run_one", lambda spec: pytest.fail("ran before every point was checked"))
    p = _sweep_files(tmp_path, 'base = "base.toml"\n[axes]\n"plant.payload.x" = [1.0]\n')
    with pytest.raises(ScenarioError, match=r"axes\.plant\.payload\.x: plant\.payload is a value, not a table"):
        run_sweep(p, tmp_path / "out", progress=False)
    p = _sweep_files(tmp_path, 'base = "base.toml"\n[axes]\n"plant.torque_limits" = [1.0, [1.0, 2.0, 3.0]]\n')
    with pytest.raises(ScenarioError, match=r"point \{'plant.torque_limits': \[1.0, 2.0, 3.0\]\}.*plant\.torque_limits: "
                                            r"has 3 entries, the robot has 2 joints"):
        run_sweep(p, tmp_path / "out", progress=False)


def test_resume_extends_an_axis_or_the_draws_and_refuses_another_sweep_saying_what_differs(tmp_path, capsys):
    """Issue 28 item 6: an axis given more values (or more draws) resumes, running only the new points and keeping
    every finished file; fewer values are said; another base or other axes are refused, naming what differs."""
    from robosmc.experiments.sweep import read_table

    p = _sweep_files(tmp_path, 'base = "base.toml"\n[axes]\n"plant.payload" = [0.0, 0.1]\n')
    out = tmp_path / "out"
    run_sweep(p, out, progress=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs_done"] == summary["runs_expected"] == 2
    first = {f.name: f.stat().st_mtime_ns for f in (out / "table").glob("*.parquet")}
    assert sorted(first) == ["payload=0-d000.parquet", "payload=0.1-d000.parquet"]
    run_sweep(p, out, progress=False, resume=True)  # the same sweep resumes (nothing left to run)
    p.write_text('base = "base.toml"\ndraws = 2\n[axes]\n"plant.payload" = [0.0, 0.05, 0.1]\n')
    with pytest.raises(ScenarioError, match="use resume"):
        run_sweep(p, out, progress=False)
    run_sweep(p, out, progress=False, resume=True)
    files = {f.name: f.stat().st_mtime_ns for f in (out / "table").glob("*.parquet")}
    assert len(files) == 6 and all(files[k] == t for k, t in first.items())  # only the 4 new runs ran
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs_done"] == summary["runs_expected"] == 6
    assert [r["params"]["point"]["plant.payload"] for r in summary["runs"][::2]] == [0.0, 0.0, 0.05, 0.05, 0.1, 0.1]
    table = read_table(out).to_pylist()
    assert sorted({r["plant.payload"] for r in table}) == [0.0, 0.05, 0.1] and {r["draw"] for r in table} == {0, 1}
    capsys.readouterr()
    p.write_text('base = "base.toml"\n[axes]\n"plant.payload" = [0.05]\n')
    run_sweep(p, out, progress=False, resume=True)
    assert "also holds 5 runs of points this sweep file no longer names" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs_done"] == summary["runs_expected"] == 1 and len(list((out / "table").iterdir())) == 6
    for body in ('"plant.viscous_friction" = [0.0, 0.1]', '"plant.payload" = [0.0]\n"settle_time" = [0.0]'):
        p.write_text(f'base = "base.toml"\n[axes]\n{body}\n')
        with pytest.raises(ScenarioError, match=r"holds another sweep \(axis_names differ.*its axes may take more "
                                                r"values"):
            run_sweep(p, out, progress=False, resume=True)
    p.write_text('base = "base.toml"\nseed = 3\n[axes]\n"plant.payload" = [0.0, 0.1]\n')
    with pytest.raises(ScenarioError, match=r"holds another sweep \(seed differ"):
        run_sweep(p, out, progress=False, resume=True)
    save_scenario(validate(with_({"duration": 0.1})), tmp_path / "base.toml")
    p.write_text('base = "base.toml"\n[axes]\n"plant.payload" = [0.0, 0.1]\n')
    with pytest.raises(ScenarioError, match=r"holds another sweep \(base differ"):
        run_sweep(p, out, progress=False, resume=True)


def test_an_axis_the_draws_overwrite_is_refused(tmp_path):
    """The sweep sets every run's seed (and its plant draw's) to seed + draw: such an axis would do nothing."""
    for key in ("seed", "plant.random.seed"):
        p = _sweep_files(tmp_path, f'base = "base.toml"\n[axes]\n"{key}" = [1, 2]\n')
        with pytest.raises(ScenarioError, match=rf"axes\.{key}: every run's {key} is the sweep's seed \+ the draw"):
            run_sweep(p, tmp_path / "out", progress=False)


def test_a_second_writer_is_refused_while_the_lock_is_held(tmp_path):
    from robosmc.experiments.sweep import sweep_lock

    out = tmp_path / "out"
    out.mkdir()
    with sweep_lock(out):
        p = _sweep_files(tmp_path, 'base = "base.toml"\n[axes]\n"plant.payload" = [0.0]\n')
        with pytest.raises(ScenarioError, match=r"in use by another sweep"):
            run_sweep(p, out, progress=False)
    run_sweep(p, out, progress=False)  # released


def test_a_run_that_fails_at_run_time_is_a_failed_row_and_the_rest_go_on(tmp_path, monkeypatch):
    import robosmc.experiments.run as run_module

    real = run_module.simulate_scenario

    def flaky(sc, budget=None, **kw):
        if sc["plant"]["payload"] == 0.1:
            raise ZeroDivisionError("a bug at this point")
        return real(sc, budget, **kw)

    monkeypatch.setattr(run_module, "simulate_scenario", flaky)
    p = _sweep_files(tmp_path, 'base = "base.toml"\n[axes]\n"plant.payload" = [0.0, 0.1, 0.2]\n')
    summary = json.loads(run_sweep(p, tmp_path / "out", progress=False).read_text())
    failed = [r for r in summary["runs"] if r.get("failed")]
    assert len(failed) == 1 and "internal error: ZeroDivisionError: a bug at this point" in failed[0]["message"]
    assert len(summary["runs"]) == 1 + 2 * 2  # the two other points ran both controllers


# ----- the command line contract -----------------------------------------------------------------------------------
def test_exit_codes_are_0_2_and_1_with_one_line(tmp_path, capsys, monkeypatch):
    s = save_scenario(validate(MINIMAL), tmp_path / "ok.toml")
    assert main(["run", str(s), "--out", str(tmp_path / "o")]) == 0
    capsys.readouterr()
    bad = tmp_path / "bad.toml"
    bad.write_text('duration = -1\n')
    assert main(["run", str(bad), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("robosmc: error: duration: must be > 0")
    assert main(["run", str(s), "--out", str(tmp_path / "o3"), "--max-ticks", "10"]) == 2
    assert "work budget" in capsys.readouterr().err

    import robosmc.experiments.run as run_module

    monkeypatch.setattr(run_module, "simulate_scenario", lambda *a, **k: 1 / 0)
    assert main(["run", str(s), "--out", str(tmp_path / "o4")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (a bug" in err and "--debug" in err and "Traceback" not in err
    assert main(["--debug", "run", str(s), "--out", str(tmp_path / "o5")]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_a_sweep_pool_worker_ends_with_its_parent(tmp_path):
    """The pool's initializer watches its parent: a child whose parent is killed exits within a second."""
    import signal
    import subprocess
    import time

    code = textwrap.dedent("""\
        import os, sys, time
        from robosmc.experiments.executor import _end_with_parent
        parent = os.getpid()  # as the pool passes it (initargs): read in the child, a late start would see PID 1
        pid = os.fork()
        if pid == 0:
            _end_with_parent(parent)
            time.sleep(60)
            os._exit(0)
        print(pid, flush=True)
        time.sleep(60)
    """)
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    def ended(pid):  # gone, or a zombie nobody reaped yet (its parent is dead; in a container PID 1 may not reap)
        try:
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
        except (FileNotFoundError, ProcessLookupError):
            return True

    for _ in range(200):  # the watchdog polls every 0.5 s; up to 10 s on a loaded machine
        if ended(child):
            break
        time.sleep(0.05)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the worker outlived its parent")


MESHED = """<mujoco model="arm">
  <asset><mesh name="m1" file="missing.stl"/></asset>
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      {inertial}
      <geom type="mesh" mesh="m1"/>
      <body name="link2" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def test_a_missing_mesh_is_one_behaviour_as_robot_file_and_as_mujoco_model(tmp_path):
    """Meshes do not enter the dynamics where a body states its inertia: Pinocchio never opens them, and MuJoCo's
    plant now drops them (said in its description); where MuJoCo would take the inertia from the mesh, both uses
    refuse, naming the mesh and the body."""
    f = tmp_path / "arm.xml"
    f.write_text(MESHED.format(inertial='<inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'))
    base = {"duration": 0.02, "trajectory": {"kind": "quintic", "start": [0.0, 0.0], "end": [0.1, 0.1],
                                             "duration": 0.02},
            "controllers": [{"kind": "pd", "bandwidth": 10.0, "period": 0.001}]}
    as_robot = validate({**base, "robot": {"mjcf": str(f)}, "plant": {"engine": "mujoco"}})
    as_plant = validate({**base, "robot": {"mjcf": str(f)}, "plant": {"engine": "mujoco", "mujoco_model": str(f)}})
    for sc in (as_robot, as_plant):
        assert build(sc).plant.describe()["dropped_meshes"] == ["m1"]
    f.write_text(MESHED.format(inertial=""))
    with pytest.raises(RobosmcError, match=r"mesh 'm1' \(file missing\) gives body 'link1' its inertia"):
        build(as_plant)


def test_a_torque_whose_effort_would_overflow_is_a_divergence_not_a_null_metric(tmp_path):
    """Under torque limits the plant clips a 1e200 N m command and the state stays finite; the run is still
    diverged (its effort Σ|τ|²T would be inf, a null in summary.json), at the tick it happened."""
    sc = with_({"controllers.0.bandwidth": None, "controllers.0.Kv": 1.0, "controllers.0.Kp": 1e200,
                "plant.torque_limits": 5.0, "plant.perturbation": {"mass": 1.1},
                "trajectory.check_limits": False})  # the limits are below the motion's own torque: the point
    del sc["controllers"][0]["bandwidth"]
    summary = json.loads(run_scenario(validate(sc), tmp_path).read_text())
    ct = next(r for r in summary["runs"] if "computed-torque" in r["name"])
    assert ct["diverged"] and ct["diverged_at"] is not None
    assert all(r["max_error"] is not None for r in summary["runs"])
