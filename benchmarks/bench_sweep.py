"""Monte Carlo throughput: plants per second per worker, 1 and 2 workers, local processes and Dask, in one run.

For lkc3 and the 7-DOF Franka Panda (``example-robot-data``, fingers locked):
``--plants`` plants (default 1,000) drawn inside one declaration (links
±10%, payload up to 0.1 kg on lkc3 and 0.5 kg on the Panda; each plant's
links within ±8%), one 0.5-s quintic motion at 1 kHz, suction control with
exact gains and a 1-ms declared delay. Every plant shares the one suction
design (``DIR/designs``, computed by the first run that needs it). Timed:
1 worker in process, 2 local worker processes (their start included), and
a Dask ``LocalCluster`` with 1 and 2 worker processes (started before the
clock). Run: ``python benchmarks/bench_sweep.py [--plants N]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from robosmc.experiments.scenario import validate
from robosmc.experiments.sweep import execute, read_table

ARMS = {"lkc3": ({"model": "lkc3"}, [0.0, 0.2, 0.1], 0.3, 0.1),
        "panda": (None, [0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8], 0.3, 0.5)}


def robot_table(name: str, folder: Path) -> dict:
    if ARMS[name][0] is not None:
        return ARMS[name][0]
    from robosmc.models.third_party import ROBOTS, example_robot_path

    return {"urdf": str(example_robot_path(name, folder)), "tip_frame": ROBOTS[name][2]}


def specs(name: str, plants: int, folder: Path) -> list[dict]:
    _, start, move, payload = ARMS[name]
    base = {"name": f"{name} Monte Carlo", "duration": 0.5, "robot": robot_table(name, folder),
            "trajectory": {"kind": "quintic", "start": start, "end": [q + move for q in start], "duration": 0.5},
            "plant": {"random": {"mass": 0.08, "com": 0.08, "inertia": 0.08, "payload": [0.0, payload], "seed": 0}},
            "controllers": [{"kind": "suction", "name": "suction", "bandwidth": 20.0, "period": 0.001,
                             "sampling_delay": 0.001,
                             "uncertainty": {"kind": "links", "inertia": 0.1, "payload": payload}}]}
    out = []
    for d in range(plants):
        sc = validate({**base, "seed": d, "plant": {"random": {**base["plant"]["random"], "seed": d}}})
        out.append({"run_id": f"{name}-d{d:05d}", "point": {}, "draw": d, "seed": d, "scenario": sc})
    return out


def timed(todo, **kw) -> tuple[float, Path]:
    tmp = Path(tempfile.mkdtemp(prefix="robosmc-bench-"))
    t0 = time.perf_counter()
    execute(todo, tmp, progress=False, **kw)
    return time.perf_counter() - t0, tmp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=1000)
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores, {args.plants} plants per arm")
    from dask.distributed import LocalCluster

    folder = Path(tempfile.mkdtemp(prefix="robosmc-arms-"))
    for name in ARMS:
        todo = specs(name, args.plants, folder)
        t0 = time.perf_counter()
        execute(todo[:1], Path(tempfile.mkdtemp()), progress=False)  # warm: Numba cache, imports; one design
        first = time.perf_counter() - t0
        t1, out = timed(todo, workers=1)
        rows = read_table(out).to_pylist()
        failed = sum(r["failed"] for r in rows)
        violations = sum(r["bound_violations"] or 0 for r in rows if not r["failed"])
        t2, _ = timed(todo, workers=2)
        dask = {}
        for n in (1, 2):
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
                dask[n] = timed(todo, scheduler=cluster.scheduler_address)[0]
        N = len(todo)
        print(f"{name}: first run with its design {first:.2f} s; {N} plants ({failed} failed, {violations} bound "
              f"violations); 1 worker {t1:.1f} s = {N / t1:.1f} plants/s; 2 workers {t2:.1f} s = "
              f"{N / t2 / 2:.1f} plants/s/worker (speed-up {t1 / t2:.2f}x); Dask 1 worker {dask[1]:.1f} s "
              f"= {N / dask[1]:.1f} plants/s, 2 workers {dask[2]:.1f} s (speed-up {dask[1] / dask[2]:.2f}x)")


if __name__ == "__main__":
    main()
