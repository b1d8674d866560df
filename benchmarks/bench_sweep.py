"""Sweep speed-up with 1 and 2 local workers (and a 2-worker Dask LocalCluster), in one run.

The reduced Fig. 5 sweep (puma560_dd and puma560, three levels, two draws,
λ = 20 rad/s, four draws: 24 runs of two controllers each), written to temporary
directories. Run: ``python benchmarks/bench_sweep.py``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from robosmc.experiments import s85_fig5
from robosmc.experiments.sweep import execute
from robosmc.models import load


def specs():
    out = []
    for robot in ("puma560_dd", "puma560"):
        m = load(robot)
        cap = s85_fig5.certifiable_level(robot, 20.0, {"viscous": 1.2 * m.viscous_friction,
                                                       "coulomb": 1.2 * m.coulomb_friction})
        for i, r in enumerate((0.0, 0.2, 0.4)):
            for d in range(4):
                declared = min(max(r, s85_fig5.FLOOR), cap)
                out.append({"run_id": f"{robot}-{i}-{d}", "point": {"level": r}, "draw": d, "seed": d,
                            "scenario": s85_fig5.scenario(robot, r, 20.0, d, declared)})
    return out


def timed(todo, **kw) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        execute(todo, Path(tmp), progress=False, **kw)
        return time.perf_counter() - t0


def main() -> None:
    print(f"{os.cpu_count()} cores")
    todo = specs()  # built once, outside the timings
    timed(todo[:2], workers=1)  # warm the Numba cache and the file system
    t1 = timed(todo, workers=1)
    t2 = timed(todo, workers=2)  # includes starting the 2 worker processes (imports, Numba cache load)
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        td = timed(todo, scheduler=cluster.scheduler_address)
    print(f"1 worker: {t1:.2f} s; 2 workers: {t2:.2f} s (speed-up {t1 / t2:.2f}x); "
          f"Dask LocalCluster, 2 workers: {td:.2f} s (speed-up {t1 / td:.2f}x)")


if __name__ == "__main__":
    main()
