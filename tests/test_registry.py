"""Bring your own controller (issue 32): the contract the simulator calls, and kinds from outside robosmc.

An object with only the contract's members (no robosmc base class) runs through the same path as a built-in, its
declared slower loop called at its rate; a scenario names it as ``package.module:Class`` or by an installed entry
point, its keys checked against its constructor like a built-in's."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from robosmc.controllers import ComputedTorque, LKCController, as_controller
from robosmc.errors import InvalidParameter
from robosmc.experiments import registry
from robosmc.experiments.run import run_scenario
from robosmc.experiments.scenario import ScenarioError, load_scenario, validate
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import lkc_trajectory

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_controller"
ARM, MOTION = load("lkc3"), lkc_trajectory()


class Counting:
    """The contract only: a computed-torque law with a slower loop that counts its calls and their ticks."""

    recorded = ("u",)

    def __init__(self, model, trajectory, period=1e-3, slow=5e-3, bandwidth=20.0):
        self.n, self.periods, self.name = model.n, (period, slow), "counting"
        self.inner = ComputedTorque(model, trajectory, bandwidth=bandwidth, period=period)
        self.reset()

    def reset(self):
        self.inner.reset()
        self.updates, self.steps, self.u = [], 0, []

    def update(self, rate, t, q, qd):
        self.updates.append((rate, self.steps, t))

    def step(self, t, q, qd):
        self.steps += 1
        tau = self.inner.step(t, q, qd)
        self.u.append(tau)
        return tau

    def signals(self):
        return {"u": np.array(self.u)}


def test_an_object_with_the_contract_runs_like_a_built_in_and_gets_its_slower_loop_at_its_rate():
    c = Counting(ARM, MOTION)
    r = simulate(Plant(ARM), c, MOTION, duration=0.1)
    built_in = simulate(Plant(ARM), ComputedTorque(ARM, MOTION, bandwidth=20.0, period=1e-3), MOTION, duration=0.1)
    np.testing.assert_array_equal(r.q, built_in.q)  # the same path, the same run
    assert c.steps == 100 and r.signals["u"].shape == (100, 3)
    # every 5th fast tick, before that tick's step, at its time
    assert [(rate, k) for rate, k, _ in c.updates] == [(1, k) for k in range(0, 100, 5)]
    np.testing.assert_allclose([t for *_, t in c.updates], np.arange(0, 100, 5) * 1e-3)
    simulate(Plant(ARM), c, MOTION, duration=0.05)  # reset before the run: counted afresh
    assert c.steps == 50 and len(c.updates) == 10


def test_a_built_in_multirate_law_runs_its_slow_loop_through_update():
    """The LKC law's feedforward is its declared slow loop: held between its ticks, recomputed at each."""
    c = LKCController(ARM, MOTION, fast_period=1e-3, slow_period=1e-2)
    r = simulate(Plant(ARM), c, MOTION, duration=0.1)
    tau_f = r.signals["tau_f"]
    changes = np.flatnonzero(np.any(np.diff(tau_f, axis=0) != 0, axis=1)) + 1
    assert set(changes) <= set(range(10, 100, 10)) and len(changes) >= 8


def test_what_the_contract_lacks_or_a_promised_signal_missing_is_refused():
    class NoStep:
        n, periods = 3, (1e-3,)

        def reset(self):
            pass

    with pytest.raises(InvalidParameter, match="has no step"):
        as_controller(NoStep())
    c = Counting(ARM, MOTION)
    c.recorded = ("u", "never")
    with pytest.raises(InvalidParameter, match=r"did not record \['never'\]"):
        simulate(Plant(ARM), c, MOTION, duration=0.01)


@pytest.fixture
def on_path(monkeypatch, tmp_path):
    """The example package and a module of the test's importable, as a user's PYTHONPATH makes them."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    (tmp_path / "byo_module.py").write_text(
        "from tests.test_registry import Counting\nclass NotAController:\n    pass\nnot_a_class = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1]))
    yield
    for name in [m for m in sys.modules if m.startswith(("my_controller", "byo_module"))]:
        del sys.modules[name]


def scenario(kind: str, **keys) -> dict:
    return {"name": "byo", "duration": 0.2, "robot": {"model": "lkc3"}, "trajectory": {"kind": "lkc"},
            "controllers": [{"kind": kind, **keys}, {"kind": "computed-torque", "bandwidth": 20.0,
                                                     "period": 1e-3}]}


def test_a_scenario_names_a_class_and_its_keys_are_checked_against_its_constructor(on_path, tmp_path):
    sc = validate(scenario("byo_module:Counting", slow=0.01))
    assert sc["controllers"][0] == {"kind": "byo_module:Counting", "name": "", "slow": 0.01, "period": 1e-3,
                                    "bandwidth": 20.0}  # its constructor's defaults filled in, as a built-in's
    summary = json.loads(run_scenario(sc, tmp_path / "run", report=False).read_text())
    by = {r["name"].split(" | ")[1]: r for r in summary["runs"]}  # labelled by kind and position, as a built-in
    assert by["byo_module:Counting 1"]["controller"] == "counting"  # its own name
    assert by["byo_module:Counting 1"]["max_error"] == by["computed-torque 2"]["max_error"]
    for keys, match in (({"slowest": 0.01}, r"controllers\[0\]\.slowest: not a parameter of tests.test_registry.Counting"),
                        ({"period": -1.0}, r"controllers\[0\]\.period: .* needs a period"),
                        ({"uncertainty": {"inertia": 0.1}}, "takes no uncertainty")):
        with pytest.raises(ScenarioError, match=match):
            validate(scenario("byo_module:Counting", **keys))
    for kind, match in (("byo_module:Missing", "cannot import 'byo_module:Missing'"),
                        ("no_such_package.x:Y", "cannot import"), ("byo_module:not_a_class", "is not a class"),
                        ("pbcc", "must be one of")):
        with pytest.raises(ScenarioError, match=match):
            validate(scenario(kind))


def test_an_installed_entry_point_is_a_kind_and_appears_in_the_schema(on_path, monkeypatch, tmp_path):
    """A distribution on the path (its dist-info, as pip install writes it) declaring the entry point: the kind
    "pbc" is found through importlib.metadata, as an installed package's would be."""
    info = tmp_path / "site" / "my_controller-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-controller\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text("[robosmc.controllers]\npbc = my_controller.pbc:PassivityBased\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    assert registry.installed() == {"pbc": "my_controller.pbc:PassivityBased"}
    sc = validate(scenario("pbc", bandwidth=20.0))
    summary = json.loads(run_scenario(sc, tmp_path / "run", report=False).read_text())
    assert [r["name"].split(" | ")[1] for r in summary["runs"]] == ["pbc 1", "computed-torque 2"]
    from robosmc.experiments.scenario import SCENARIO

    schema = json.dumps(SCENARIO.schema())
    assert '"const": "pbc"' in schema and "gain_period" in schema
    with pytest.raises(ScenarioError, match="gain_periods: not a parameter"):
        validate(scenario("pbc", gain_periods=0.01))


def test_a_sweep_ships_the_users_package_to_dask_workers(on_path, tmp_path):
    """``shipped``: the example package zipped with its folder at the top (what ``upload_file`` needs to import
    ``my_controller.pbc`` on a worker), a plain module as its file, built-ins and installed packages not at all."""
    import zipfile

    files = registry.shipped(["my_controller.pbc:PassivityBased", "byo_module:Counting", "suction",
                              "numpy.linalg:LinAlgError"], tmp_path / "ship")
    assert [f.name for f in files] == ["my_controller.zip", "byo_module.py"]
    assert {"my_controller/__init__.py", "my_controller/pbc.py"} <= set(zipfile.ZipFile(files[0]).namelist())


@pytest.mark.long  # three points, three controllers (~15 s): make test-long
def test_the_example_sweep_runs_the_users_controller_at_every_point(on_path, tmp_path):
    from robosmc.experiments.sweep import read_table, run_sweep

    run_sweep(EXAMPLE / "sweep_payload.toml", tmp_path / "sweep", workers=1, progress=False, report=False)
    rows = read_table(tmp_path / "sweep").to_pylist()
    mine = [r for r in rows if r["controller"] == "passivity-based"]
    assert len(mine) == 3 and not any(r["failed"] for r in mine)
    assert {r["controller"] for r in rows} == {"passivity-based", "computed-torque 3"}  # suction: not built


def test_only_the_controllers_a_run_uses_are_built(on_path, monkeypatch):
    """``build(only=...)`` (a sweep's ``controllers``): the suction controller is neither built nor designed."""
    from robosmc.experiments import build as build_module

    made = []
    real = build_module.build_suction
    monkeypatch.setattr(build_module, "build_suction", lambda *a, **k: made.append(1) or real(*a, **k))
    sc = load_scenario(EXAMPLE / "pbc_vs_suction.toml")
    b = build_module.build(sc, only=["passivity-based"])
    assert list(b.controllers) == ["passivity-based"] and made == []
    build_module.build(sc)
    assert made == [1]
    with pytest.raises(ScenarioError, match=r"\['pbc'\] not among the scenario's"):
        build_module.build(sc, only=["pbc"])


def test_the_sweep_table_carries_every_metrics_field_and_the_controllers_parameters(on_path, tmp_path):
    """A paper's table needs every metric: each field of ``Metrics`` is a column, and the controller's own
    ``describe()`` is one (JSON), for a controller of the user's as for a built-in."""
    from dataclasses import fields

    from robosmc.experiments.sweep import SCHEMA, run_one
    from robosmc.simulation.results import Metrics

    missing = {f.name for f in fields(Metrics)} - set(SCHEMA.names)
    assert not missing, missing
    sc = load_scenario(EXAMPLE / "pbc_vs_suction.toml")
    _, rows = run_one({"run_id": "r", "point": {}, "draw": 0, "seed": 0, "scenario": sc,
                       "only": ["passivity-based", "suction 2"]})
    by = {r["controller"]: r for r in rows}
    assert json.loads(by["passivity-based"]["controller_params"])["periods"] == [1e-3, 0.01]
    assert by["suction 2"]["effort"] > 0 and len(by["suction 2"]["final_bound"]) == 3
    assert set(SCHEMA.names) >= set(rows[0])


def test_an_extra_controllers_file_is_checked_before_any_run(on_path, tmp_path, capsys):
    from robosmc.cli import main
    from robosmc.experiments.extra import load_extra

    good = tmp_path / "extra.toml"
    good.write_text('[[controllers]]\nkind = "my_controller.pbc:PassivityBased"\nname = "pbc"\n')
    assert load_extra(good)[0]["kind"] == "my_controller.pbc:PassivityBased"
    bad = tmp_path / "bad.toml"
    bad.write_text('[[controllers]]\nkind = "my_controller.pbc:PassivityBased"\nbandwith = 10.0\n')
    with pytest.raises(ScenarioError, match=r"controllers\[0\]\.bandwith: not a parameter"):
        load_extra(bad)
    (tmp_path / "none.toml").write_text('name = "x"\n')
    with pytest.raises(ScenarioError, match=r"holds \[\[controllers\]\] tables only"):
        load_extra(tmp_path / "none.toml")
    assert main(["reproduce", "demo", "--out", str(tmp_path / "d"), "--extra", str(good)]) == 2
    assert "demo takes no extra controllers (lkc-fig3 does)" in capsys.readouterr().err


@pytest.mark.long  # the whole Fig. 3 grid twice (~50 s): make test-long
def test_lkc_fig3_takes_an_extra_controller_and_its_claims_stay_the_papers(on_path, tmp_path):
    from robosmc.experiments import lkc_fig3

    plain = json.loads(lkc_fig3.run(tmp_path / "plain").read_text())
    extra = json.loads(lkc_fig3.run(tmp_path / "extra", extra=[{"kind": "my_controller.pbc:PassivityBased",
                                                                  "name": "passivity-based"}]).read_text())
    assert extra["claims"] == plain["claims"]  # computed from the paper's controllers, on the same runs
    mine = [r for r in extra["runs"] if r["name"].startswith("extra: passivity-based")]
    assert [r["payload"] for r in mine] == [0.0, 0.3, 0.5] and len(extra["runs"]) == len(plain["runs"]) + 3
    assert all(r["max_error"] is not None and not r["diverged"] for r in mine)


def test_the_certificate_band_stops_where_the_certificate_is_void(tmp_path):
    """plot_tracking_errors' dashed envelope is NaN at every tick the run does not certify (void from tick 3 to the
    end here), drawn elsewhere; a title and a file name are the caller's."""
    import matplotlib.pyplot as plt

    from robosmc.plots import plot_tracking_errors
    from robosmc.simulation import SimulationResult

    t, z = np.arange(8) * 1e-3, np.zeros((8, 1))
    void, layer = np.zeros((8, 1)), z + 0.5
    void[3], layer[4] = 1.0, 1.5  # a premise fails, then a layer exit: void to the end
    r = SimulationResult(t=t, q=z, qd=z, q_d=z, qd_d=z, tau=z, tau_applied=z, success=True, message="",
                         signals={"precision_bound": z + 1.0, "certificate_void": void, "s_over_Phi": layer})
    seen = {}
    real = plt.Axes.plot

    def spy(ax, *args, **kw):
        if kw.get("ls") == "--":
            seen.setdefault("bands", []).append(np.asarray(args[1], dtype=float))
        return real(ax, *args, **kw)

    plt.Axes.plot = spy
    try:
        path = plot_tracking_errors({"run": r}, tmp_path / "mine.png", title="my title")
    finally:
        plt.Axes.plot = real
    assert path.name == "mine.png" and path.stat().st_size > 0
    upper = seen["bands"][0]
    assert np.all(np.isfinite(upper[:3])) and np.all(np.isnan(upper[3:]))


@pytest.mark.long  # a local Dask cluster (~20 s): make test-long
def test_dask_workers_that_cannot_import_the_users_module_get_it_shipped(tmp_path, monkeypatch):
    """The cluster starts before the user's folder is on the path, so its workers cannot import the module on
    their own; the sweep uploads it (its package zipped) and every row runs."""
    from dask.distributed import LocalCluster

    from robosmc.experiments.sweep import read_table, run_sweep

    package = tmp_path / "userpkg" / "late_pbc"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text((EXAMPLE / "my_controller" / "pbc.py").read_text())
    base = (EXAMPLE / "pbc_vs_suction.toml").read_text().replace("my_controller.pbc:", "late_pbc:")
    (tmp_path / "base.toml").write_text(base)
    (tmp_path / "sweep.toml").write_text('base = "base.toml"\ndraws = 1\ncontrollers = ["passivity-based"]\n'
                                         '[axes]\n"plant.payload" = [0.0, 0.04]\n')
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        monkeypatch.syspath_prepend(str(tmp_path / "userpkg"))  # here only: the workers started without it
        try:
            run_sweep(tmp_path / "sweep.toml", tmp_path / "out", scheduler=cluster.scheduler_address,
                      progress=False, report=False)
        finally:
            sys.modules.pop("late_pbc", None)
    rows = read_table(tmp_path / "out").to_pylist()
    assert len(rows) == 2 and not any(r["failed"] for r in rows), [r["message"] for r in rows]
