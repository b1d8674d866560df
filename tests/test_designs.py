"""Suction designs shared across plants: the same runs with and without sharing, the fingerprint, the cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosmc.controllers import SuctionController, SuctionDesign
from robosmc.design import Refusal
from robosmc.errors import InvalidParameter
from robosmc.experiments.designs import DesignCache, fingerprint
from robosmc.experiments.scenario import save_scenario, validate
from robosmc.experiments.sweep import SCHEMA, expand, load_sweep, read_table, run_one, run_sweep
from robosmc.models import load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Quintic
from robosmc.uncertainty import ModelUncertainty

SUCTION = {"kind": "suction", "name": "suction", "bandwidth": 15.0, "period": 0.001, "sampling_delay": 0.001,
           "uncertainty": {"kind": "links", "inertia": 0.1, "payload": 0.05}}
BASE = {
    "name": "shared designs",
    "duration": 0.3,
    "robot": {"model": "lkc3"},
    "trajectory": {"kind": "quintic", "start": [0.0, 0.2, 0.1], "end": [0.3, -0.1, 0.4], "duration": 0.3},
    "plant": {"random": {"mass": 0.08, "inertia": 0.08, "seed": 0}},
    "controllers": [SUCTION, {"kind": "computed-torque", "name": "ct", "bandwidth": 15.0, "period": 0.001}],
}


def test_a_controller_given_another_ones_design_runs_identically(tmp_path):
    arm = load("lkc3")
    traj = Quintic((0.0, 0.2, 0.1), (0.3, -0.1, 0.4), 0.3)
    unc = ModelUncertainty.links(arm, 0.1, payload=0.05)
    first = SuctionController(unc, traj, bandwidth=15.0, period=1e-3, sampling_delay=1e-3)
    first.design.save(tmp_path / "d.npz")
    loaded = SuctionDesign.load(tmp_path / "d.npz")
    second = SuctionController(unc, traj, bandwidth=15.0, period=1e-3, sampling_delay=1e-3, design=loaded)
    for k, v in vars(first.table).items():
        np.testing.assert_array_equal(getattr(second.table, k), v)
    assert second.rho == first.rho
    plant = Plant(unc.sample(np.random.default_rng(4)))
    a = simulate(plant, first, traj, duration=0.3)
    b = simulate(plant, second, traj, duration=0.3)
    np.testing.assert_array_equal(a.tau, b.tau)  # bitwise: the design is all the controller computes off line
    np.testing.assert_array_equal(a.signals["precision_bound"], b.signals["precision_bound"])
    longer = Quintic((0.0, 0.2, 0.1), (0.3, -0.1, 0.4), 0.5)
    with pytest.raises(InvalidParameter, match=r"design must be the SuctionDesign .* 501 ticks of 3 joints, got "
                                               r"\(301, 3\)"):
        SuctionController(unc, longer, bandwidth=15.0, period=1e-3, design=loaded)


def test_fingerprint_follows_what_the_design_depends_on_only():
    sc = validate(BASE)
    key = fingerprint(sc, sc["controllers"][0])
    other_plant = validate({**BASE, "plant": {"random": {"mass": 0.3, "seed": 9}}, "seed": 3})
    renamed = validate({**BASE, "controllers": [{**SUCTION, "name": "other name"}]})
    assert fingerprint(other_plant, other_plant["controllers"][0]) == key  # the plant and the seed: no
    assert fingerprint(renamed, renamed["controllers"][0]) == key  # the label: no
    for changed in ({**BASE, "controllers": [{**SUCTION, "bandwidth": 16.0}]},
                    {**BASE, "controllers": [{**SUCTION, "uncertainty": {**SUCTION["uncertainty"], "payload": 0.06}}]},
                    {**BASE, "trajectory": {**BASE["trajectory"], "end": [0.3, -0.1, 0.41]}},
                    {**BASE, "duration": 0.29, "trajectory": {**BASE["trajectory"], "duration": 0.29}},
                    {**BASE, "robot": {"model": "puma560_dd"}, "trajectory": {
                        "kind": "quintic", "start": [0.0] * 6, "end": [0.1] * 6, "duration": 0.3}}):
        sc2 = validate(changed)
        assert fingerprint(sc2, sc2["controllers"][0]) != key, changed


def test_fingerprint_reads_the_robot_file(tmp_path):
    from robosmc.models import bundled_path

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(bundled_path("lkc3").read_text())
    sc = validate({**BASE, "robot": {"urdf": str(urdf)}})
    key = fingerprint(sc, sc["controllers"][0])
    urdf.write_text(urdf.read_text().replace("<robot", "<!-- edited -->\n<robot", 1))
    assert fingerprint(sc, sc["controllers"][0]) != key


def make_sweep(tmp_path, draws: int):
    save_scenario(validate(BASE), tmp_path / "base.toml")
    p = tmp_path / "sweep.toml"
    p.write_text(f'base = "base.toml"\ndraws = {draws}\nseed = 1\n[axes]\n"plant.random.inertia" = [0.02, 0.08]\n')
    return p


def test_a_sweep_computes_each_design_once_and_gives_the_rows_of_unshared_runs(tmp_path):
    sweep = make_sweep(tmp_path, draws=3)
    out = tmp_path / "out"
    run_sweep(sweep, out, workers=1, progress=False)
    assert len(list((out / "designs").glob("*.npz"))) == 1  # 6 plants, one declaration: one design
    # the table's own columns (it adds the axis, plant.random.inertia, which run_one's rows leave to the writer)
    shared = sorted(({k: r[k] for k in SCHEMA.names} for r in read_table(out).to_pylist()),
                    key=lambda r: (r["run_id"], r["controller"]))
    specs = expand(load_sweep(sweep))
    alone = sorted(({k: r.get(k) for k in SCHEMA.names} for s in specs for r in run_one(s)[1]),
                   key=lambda r: (r["run_id"], r["controller"]))
    assert len(shared) == 12 and shared == alone  # bitwise the same rows as each plant designing for itself
    # the cache was used: a new cache on the folder finds the design for every spec
    cache = DesignCache(out / "designs")
    for s in specs:
        run_one(s, cache)
    assert (cache.hits, cache.misses) == (6, 0)


def test_two_workers_share_the_folder(tmp_path):
    sweep = make_sweep(tmp_path, draws=2)
    run_sweep(sweep, tmp_path / "one", workers=1, progress=False)
    run_sweep(sweep, tmp_path / "two", workers=2, progress=False)

    def rows(o):
        return sorted(read_table(o).to_pylist(), key=lambda r: (r["run_id"], r["controller"]))

    assert rows(tmp_path / "one") == rows(tmp_path / "two")
    assert len(list((tmp_path / "two" / "designs").glob("*.npz"))) == 1  # two workers may both write it: same file


def test_a_damaged_design_is_computed_again(tmp_path):
    sc = validate(BASE)
    key = fingerprint(sc, sc["controllers"][0])
    folder = tmp_path / "designs"
    folder.mkdir()
    (folder / f"{key}.npz").write_bytes(b"not a zip file")
    cache = DesignCache(folder)
    spec = {"run_id": "r", "point": {}, "draw": 0, "seed": 0, "scenario": sc}
    _, rows_damaged = run_one(spec, cache)
    assert cache.misses == 1 and not rows_damaged[0]["failed"]
    assert SuctionDesign.load(folder / f"{key}.npz").table.k_desired.shape == (301, 3)  # rewritten whole
    assert rows_damaged == run_one(spec)[1]


def test_a_refusal_is_kept_and_reused(tmp_path):
    big = {**SUCTION, "uncertainty": {"kind": "links", "inertia": 0.9, "payload": 3.0}}
    sc = validate({**BASE, "controllers": [big]})
    spec = {"run_id": "r", "point": {}, "draw": 0, "seed": 0, "scenario": sc}
    cache = DesignCache(tmp_path / "designs")
    _, first = run_one(spec, cache)
    assert first[0]["failed"] and first[0]["message"].startswith("refused:")
    kept = json.loads(next((tmp_path / "designs").glob("*.json")).read_text())
    again = DesignCache(tmp_path / "designs")
    got = again.get(fingerprint(sc, sc["controllers"][0]))
    assert isinstance(got, Refusal) and got.to_dict() == kept
    assert run_one(spec, again)[1] == first and again.hits == 2  # the lookup above and the run's
