"""Sweeps: determinism across workers and a Dask cluster, resume after a kill, the table schema."""

from __future__ import annotations

import json

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robosmc.experiments.scenario import ScenarioError, save_scenario, validate
from robosmc.experiments.sweep import SCHEMA, expand, load_sweep, read_table, run_sweep, table_schema, write_rows

from .helpers import assert_reports_render

BASE = {
    "name": "planar sweep",
    "duration": 0.3,
    "robot": {"model": "planar2"},
    "trajectory": {"kind": "quintic", "start": [0.0, 0.5], "end": [0.4, 0.1], "duration": 0.3},
    # no torque limits (the file gives planar2 some): the unstable λ T = 3 run diverges rather than saturates
    "plant": {"random": {"mass": 0.2, "inertia": 0.2, "seed": 0}, "viscous_friction": 0.05, "file_limits": False},
    "controllers": [{"kind": "computed-torque", "name": "ct", "bandwidth": 10.0, "period": 0.001},
                    {"kind": "pd", "name": "pd", "bandwidth": 10.0, "period": 0.001}],
}


def make_sweep(tmp_path: Path, axes: str, draws: int = 2, duration: float | None = None) -> Path:
    base = dict(BASE)
    if duration is not None:
        base = {**base, "duration": duration, "trajectory": {**BASE["trajectory"], "duration": duration}}
    save_scenario(validate(base), tmp_path / "base.toml")
    p = tmp_path / "sweep.toml"
    p.write_text(f'base = "base.toml"\ndraws = {draws}\nseed = 5\n[axes]\n{axes}\n')
    return p


def rows(out):
    return sorted(read_table(out).to_pylist(), key=lambda r: (r["run_id"], r["controller"]))


def test_expansion_is_deterministic_and_seeds_follow_draws(tmp_path):
    sw = load_sweep(make_sweep(tmp_path, '"controllers[0].bandwidth" = [5.0, 10.0, 20.0]'))
    specs = expand(sw)
    # readable ids, the axis' label and value and the draw (issue 28 item 6)
    assert [s["run_id"] for s in specs] == [f"bandwidth={b}-d00{d}" for b in (5, 10, 20) for d in range(2)]
    assert len({s["run_id"] for s in specs}) == 6 and [s["run_id"] for s in expand(sw)] == [s["run_id"] for s in specs]
    assert [s["scenario"]["plant"]["random"]["seed"] for s in specs] == [5, 6] * 3
    assert specs[4]["scenario"]["controllers"][0]["bandwidth"] == 20.0


def test_same_results_with_one_or_two_workers_and_on_a_dask_cluster(tmp_path):
    from dask.distributed import LocalCluster

    sweep = make_sweep(tmp_path, '"controllers[0].bandwidth" = [5.0, 15.0]')
    run_sweep(sweep, tmp_path / "one", workers=1, progress=False)
    run_sweep(sweep, tmp_path / "two", workers=2, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    a, b, c = rows(tmp_path / "one"), rows(tmp_path / "two"), rows(tmp_path / "dask")
    assert len(a) == 2 * 2 * 2
    assert a == b == c  # bitwise: runs depend on their point and draw only
    assert_reports_render(tmp_path / "one")
    page = (tmp_path / "one" / "report.html").read_text()
    assert "max |e| against controllers[0].bandwidth" in page  # every draw a point against the swept axis


def test_an_axis_of_whole_numbers_beyond_int64_is_written_as_the_floats_they_are(tmp_path):
    """A fuzz case: ``"plant.payload" = [10**31, 0.02]`` ran, and then writing its row failed inside Arrow
    (``PyLong is too large to fit int64``): the run was lost."""
    import pyarrow.parquet as pq

    points = [{"plant.payload": 10**31}, {"plant.payload": 0.02}, {"plant.payload": 3}]
    schema = table_schema(points)
    for i, p in enumerate(points):
        write_rows(tmp_path, f"r{i}", [{"run_id": f"r{i}"}], schema, p)
    got = {r["run_id"]: r["plant.payload"] for r in pq.read_table(tmp_path).to_pylist()}
    assert got == {"r0": 1e31, "r1": 0.02, "r2": 3.0}


def test_table_schema_and_diverged_and_failed_runs_are_rows(tmp_path):
    sweep = make_sweep(tmp_path, '"controllers[0].bandwidth" = [10.0, 3000.0]', draws=1)
    out = tmp_path / "out"
    run_sweep(sweep, out, progress=False)
    table = read_table(out)
    # the axis is a column of the table too, a number each run (issue 28 item 6), after the fixed columns
    assert table.schema.names == [*SCHEMA.names, "controllers[0].bandwidth"]
    assert table.schema.field("controllers[0].bandwidth").type == "double"
    assert all(r["controllers[0].bandwidth"] == json.loads(r["point"])["controllers[0].bandwidth"]
               for r in table.to_pylist())
    assert sorted({r["controllers[0].bandwidth"] for r in table.to_pylist()}) == [10.0, 3000.0]
    # runs.csv carries the axis and the draw as columns, one value a cell, each row the value of its own run
    import csv

    with (out / "runs.csv").open() as f:
        csv_rows = list(csv.DictReader(f))
    assert list(csv_rows[0])[-2:] == ["controllers[0].bandwidth", "draw"]
    by_id = {r["run_id"]: json.loads(r["point"])["controllers[0].bandwidth"] for r in table.to_pylist()}
    assert sorted({float(r["controllers[0].bandwidth"]) for r in csv_rows}) == [10.0, 3000.0]
    assert all(float(r["controllers[0].bandwidth"]) == by_id[r["run"]] and r["draw"] == "0" for r in csv_rows)
    diverged = [r for r in table.to_pylist() if r["diverged"]]
    assert diverged and all(r["controller"] == "ct" and r["diverged_at"] > 0 for r in diverged)  # λ T = 3: unstable
    with pytest.raises(ScenarioError, match="use resume"):
        run_sweep(sweep, out, progress=False)
    # a refused suction declaration is a failed row of that controller; the scenario's other controllers run
    bad = tmp_path / "bad"
    bad.mkdir()
    suction = validate({**BASE, "controllers": [{"kind": "suction", "bandwidth": 10.0, "period": 0.001,
                                                 # ρ(P) = 1.59 (±95% alone certifies since the one-sided β_min)
                                                 "uncertainty": {"inertia": 0.95, "payload": 5.0}},
                                                BASE["controllers"][0]]})
    save_scenario(suction, bad / "base.toml")
    (bad / "sweep.toml").write_text('base = "base.toml"\n[axes]\n"settle_time" = [0.0]\n')
    run_sweep(bad / "sweep.toml", bad / "out", progress=False)
    rows = {r["controller"]: r for r in read_table(bad / "out").to_pylist()}
    assert rows["suction 1"]["failed"] and rows["suction 1"]["message"].startswith("refused: ")
    assert not rows["ct"]["failed"] and rows["ct"]["max_error"]
    # a scenario that cannot be built at all fails as a whole: its summary entry names no controller
    broken = tmp_path / "broken"
    broken.mkdir()
    wrong = validate({**BASE, "controllers": [{"kind": "suction", "bandwidth": 10.0, "period": 0.001,
                                               "structure": [[0]]}]})
    save_scenario(wrong, broken / "base.toml")
    (broken / "sweep.toml").write_text('base = "base.toml"\n[axes]\n"settle_time" = [0.0]\n')
    run_sweep(broken / "sweep.toml", broken / "out", progress=False)
    (row,) = read_table(broken / "out").to_pylist()
    assert row["failed"] and "controllers[0]" in row["message"]
    (entry,) = json.loads((broken / "out" / "summary.json").read_text())["runs"]
    assert entry["failed"] and entry["controller"] is None and "max_error" not in entry
    assert entry["name"].endswith("(failed)") and "controllers[0]" in entry["message"]


def test_a_killed_sweep_resumes_with_nothing_lost_or_duplicated(tmp_path):
    sweep = make_sweep(tmp_path, '"controllers[0].bandwidth" = [4.0, 6.0, 8.0, 10.0, 12.0, 14.0]', draws=2,
                       duration=1.0)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "robosmc.cli", "sweep", str(sweep), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((out / "table").glob("*.parquet"))) < 3:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = sorted(p.name for p in (out / "table").glob("*.parquet"))
    assert 3 <= len(before) < 12  # killed mid-way
    read_table(out)  # every file left behind is complete
    assert main_sweep(sweep, out) == 0
    after = rows(out)
    ids = [r["run_id"] for r in after]
    assert len(set(ids)) == 12 and len(after) == 24  # 12 runs x 2 controllers, none twice
    assert set(before) <= {p.name for p in (out / "table").glob("*.parquet")}


def main_sweep(sweep, out) -> int:
    from robosmc.cli import main

    return main(["sweep", str(sweep), "--out", str(out), "--resume"])


def _start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


@pytest.mark.long  # a cluster losing a worker (~15 s): make test-long; a Dask sweep's rows: the test above
def test_a_dask_cluster_loses_a_worker_mid_sweep_and_nothing_is_lost(tmp_path):
    """A real multi-process cluster (``dask scheduler`` and two ``dask worker`` processes on localhost, no
    nanny to restart them): one worker is killed once some rows are written; the sweep finishes on the other,
    with every row finished before the kill kept, none twice, and the rows of a local run."""
    from dask.distributed import Client

    sweep = make_sweep(tmp_path, '"controllers[0].bandwidth" = [4.0, 6.0, 8.0, 10.0, 12.0, 14.0]', draws=3,
                       duration=1.5)
    dask = str(Path(sys.executable).with_name("dask"))
    info = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    procs = [_start([dask, "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(info)], log)]
    try:
        deadline = time.monotonic() + 60
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        workers = [_start([dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                           "--name", f"w{i}"], log) for i in range(2)]
        procs += workers
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        sw = subprocess.Popen([sys.executable, "-m", "robosmc.cli", "sweep", str(sweep), "--out", str(out),
                               "--scheduler", address], stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((out / "table").glob("*.parquet"))) < 3:
            time.sleep(0.02)
        os.killpg(workers[0].pid, signal.SIGKILL)  # worker 0 and anything it started
        workers[0].wait()
        before = {p.name for p in (out / "table").glob("*.parquet")}
        assert 3 <= len(before) < 18, len(before)  # killed mid-way
        assert sw.wait(timeout=240) == 0, (tmp_path / "cluster.log").read_text()[-3000:]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()
    after = {p.name for p in (out / "table").glob("*.parquet")}
    assert before <= after and len(after) == 18  # nothing finished was lost; every run finished
    got = rows(out)
    assert len(got) == 36 and len({(r["run_id"], r["controller"]) for r in got}) == 36  # none twice
    run_sweep(sweep, tmp_path / "local", workers=1, progress=False)
    assert got == rows(tmp_path / "local")  # the surviving worker's rows are the local ones, bitwise


def test_a_rows_certificate_fields_and_a_table_of_other_columns_is_never_resumed_into(tmp_path):
    """A suction run's row carries its certified share, first certified tick and void causes (issue 25), read
    back into the summary; a folder whose table was written with other columns (an older robosmc) is refused on
    resume, naming the table's columns, never mixed with new rows."""
    base = validate({**BASE, "plant": {**BASE["plant"], "random": {"mass": 0.05, "inertia": 0.05, "seed": 0}},
                     "controllers": [{"kind": "suction", "name": "suction", "bandwidth": 10.0, "period": 0.001,
                                      "uncertainty": {"inertia": 0.1, "viscous": 0.06}}]})
    save_scenario(base, tmp_path / "base.toml")
    (tmp_path / "sweep.toml").write_text('base = "base.toml"\n[axes]\n"settle_time" = [0.0]\n')
    out = tmp_path / "out"
    run_sweep(tmp_path / "sweep.toml", out, progress=False)
    (row,) = read_table(out).to_pylist()
    assert not row["failed"], row["message"]
    assert row["certified_share"] == 1.0 and row["first_certified_at"] == 0.0
    assert json.loads(row["certificate_void_causes"]) == [] and row["violations_while_valid"] == 0
    (entry,) = json.loads((out / "summary.json").read_text())["runs"]
    assert entry["certified_share"] == 1.0 and entry["certificate_void_causes"] == []
    # the same folder as an older version left it: its fingerprint knows no table columns
    meta = json.loads((out / "sweep.json").read_text())
    del meta["fingerprint"]["parts"]["table_columns"]
    meta["fingerprint"]["sha256"] = "0" * 64
    (out / "sweep.json").write_text(json.dumps(meta))
    with pytest.raises(ScenarioError, match="table_columns"):
        run_sweep(tmp_path / "sweep.toml", out, resume=True, progress=False)


def test_the_sweep_schema_accepts_the_examples_and_refuses_what_the_loader_refuses(tmp_path, capsys):
    """Issue 28 item 7: a sweep-file schema, published as docs/sweep.schema.json (``robosmc schema --sweep``)."""
    import tomllib

    import jsonschema

    from robosmc.cli import main
    from robosmc.experiments.sweep import json_schema

    root = Path(__file__).resolve().parents[1]
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    v = jsonschema.Draft202012Validator(schema)
    assert main(["schema", "--sweep"]) == 0
    assert json.loads(capsys.readouterr().out) == schema
    assert (root / "docs" / "sweep.schema.json").read_text() == json.dumps(schema, indent=1) + "\n", \
        "run: robosmc schema --sweep --out docs/sweep.schema.json"
    examples = sorted((root / "examples").glob("sweep*.toml"))
    assert examples
    for f in examples:
        assert not list(v.iter_errors(tomllib.loads(f.read_text()))), f.name
        load_sweep(f)
    good = make_sweep(tmp_path, '"controllers[0].bandwidth" = [5.0, 10.0]')
    text = good.read_text()
    axis = '"controllers[0].bandwidth"'
    for bad in (text.replace("draws = 2", "draws = 0"), text.replace("seed = 5", "seed = 5\nextra = 1"),
                text.replace("[5.0, 10.0]", "[]"), text.replace("[5.0, 10.0]", "5.0"),
                text.replace(axis, '"controllers[x].bandwidth"'), text.replace(axis, '"controllers[0]..bandwidth"'),
                text.replace('base = "base.toml"\n', "")):
        p = tmp_path / "bad.toml"
        p.write_text(bad)
        with pytest.raises(ScenarioError):
            load_sweep(p)
        assert list(v.iter_errors(tomllib.loads(bad))), bad
    assert not list(v.iter_errors(tomllib.loads(text)))


def test_run_ids_read_as_their_point_and_never_stand_for_two_points(tmp_path):
    """Issue 28 item 6: ``payload=0.1-d000``, the shortest unambiguous label of each axis; a value with no plain
    spelling (a per-joint list) or a long id gets a hash of the whole point."""
    from hypothesis import given, settings, strategies as st

    from robosmc.experiments.sweep import axis_labels, run_id

    axes = ('"controllers[0].bandwidth" = [5.0, 12.5]\n"controllers[1].bandwidth" = [8.0]\n'
            '"plant.torque_limits" = [[10.0, 20.0], [30.0, 40.0]]')
    sw = load_sweep(make_sweep(tmp_path, axes, draws=1))
    ids = [s["run_id"] for s in expand(sw)]
    assert len(set(ids)) == 4
    assert ids[0].startswith("controllers[0].bandwidth=5-controllers[1].bandwidth=8-torque_limits=~-d000-")
    assert len(ids[0].rsplit("-", 1)[1]) == 8 and ids[0] != ids[1]  # the two lists differ in their hashes only
    assert ids[2].startswith("controllers[0].bandwidth=12.5-")
    long = run_id({f"plant.axis{i}": 0.123456789 for i in range(20)}, 0, axis_labels([f"plant.axis{i}"
                                                                                     for i in range(20)]))
    assert len(long) <= 160

    # a small pool, so that equal and nearly equal values (the same to 6 digits) meet often
    pool = [0.1234567, 0.1234568, 1e-5, 1.0000001e-5, -0.0, 0.0, 3.0, 20.0, True, False, "a-b", "a", "b-d000", "1",
            [1.0, 2.0], [1.0, 3.0], [], "x y"]
    values = st.one_of(st.sampled_from(pool), st.floats(allow_nan=False, allow_infinity=False))
    labels = axis_labels(["plant.a", "controllers[0].a", "b"])

    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(st.tuples(values, values, values), st.integers(0, 2), values, st.integers(0, 2), st.integers(0, 2))
    def distinct(x, i, v, dx, dy):  # y: x with one axis' value changed
        px = dict(zip(labels, x))
        py = {**px, list(labels)[i]: v}
        same = json.dumps([px, dx]) == json.dumps([py, dy])
        assert (run_id(px, dx, labels) == run_id(py, dy, labels)) == same, (px, py)

    distinct()


def test_the_table_reads_as_a_pandas_frame_grouped_by_its_axes(tmp_path, monkeypatch):
    """``read_frame``: the table for pandas (the ``analysis`` extra), the axes as columns; without pandas, an
    error that says what to install."""
    import sys

    from robosmc.errors import RobosmcError
    from robosmc.experiments.sweep import read_frame

    out = tmp_path / "out"
    run_sweep(make_sweep(tmp_path, '"controllers[0].bandwidth" = [5.0, 15.0]', draws=2), out, progress=False,
              report=False)
    frame = read_frame(out)
    assert len(frame) == 8 and set(frame["controllers[0].bandwidth"]) == {5.0, 15.0}
    worst = frame.assign(worst=frame["max_error"].map(max)).groupby(["controller", "controllers[0].bandwidth"])
    table = {k: v for k, v in worst["worst"].max().items()}
    ct = {b: max(max(r["max_error"]) for r in rows(out) if r["controller"] == "ct"
                 and json.loads(r["point"])["controllers[0].bandwidth"] == b) for b in (5.0, 15.0)}
    assert table[("ct", 5.0)] == ct[5.0] and table[("ct", 15.0)] == ct[15.0]
    assert ct[15.0] < ct[5.0]  # the higher bandwidth tracks closer: the columns are not shuffled
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(RobosmcError, match=r"pip install -e '\.\[analysis\]'"):
        read_frame(out)
