"""A driver that calls back (``robosmc.runtime.CallbackIO``, issue 27): how long its call takes, with the whole
tick inside it and with the rest of the tick deferred (``CallbackIO(defer=True)``: the torque returned once
written, the rest in a thread of its own after the call).

The Panda (``example-robot-data``, fingers locked), the estimating controller learning after the write
(``learn="after_write"``: its update is in the deferred part; its redesigns inline, so deterministic), on a
plant drawn inside the declared set. The emulated driver hands in, at each millisecond, the state a closed-loop
run of the same controller measured (the controller is deterministic: it computes the same torques, so its data
are its own), calls ``exchange`` and sleeps until the next millisecond: ``time.sleep`` releases Python's lock,
as a driver's binding does while it waits, and the driver holds it for nothing else (a plant integrated in
the driver's thread would hold it for most of the period). Per call its wall time; the two modes alternated,
``--passes`` times each. The baseline is the whole tick in the call, measured in the same run.

Run: ``python benchmarks/bench_callback.py [--ticks 5000] [--passes 2]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from robosmc.controllers import EstimatingSuction
from robosmc.runtime import CallbackIO, ControlLoop
from robosmc.simulation import Plant, SimulatedIO

sys.path.insert(0, str(Path(__file__).parent))
from bench_runtime import T, arm, replayed  # noqa: E402


def make(unc, motion) -> EstimatingSuction:
    return EstimatingSuction(unc, motion, bandwidth=20.0, period=T, acceleration_max=200.0, cyclic=True,
                             learn="after_write")


def run(defer: bool, ticks: int) -> dict:
    model, unc, motion = arm("panda")
    q0, qd0, _ = motion.evaluate(0.0)
    plant = Plant.from_file(unc.sample(np.random.default_rng(0)))
    driver = replayed(ControlLoop(make(unc, motion), SimulatedIO(plant, T, q0, qd0)), plant, q0, qd0, ticks)
    ctrl = make(unc, motion)
    port = CallbackIO(defer=defer)
    loop = ControlLoop(ctrl, port, capacity=10_000)
    calls = np.empty(ticks)
    with loop.realtime():
        start = time.perf_counter()
        for k in range(ticks):
            state = driver.read()
            began = time.perf_counter()
            port.exchange(loop, *state)
            calls[k] = time.perf_counter() - began
            time.sleep(max(start + (k + 1) * T - time.perf_counter(), 0.0))
        port.settle()
    port.close()
    p = np.percentile(calls[200:] * 1e6, [50, 99, 99.9, 100])
    return {"defer": defer, "ticks": ticks, "call_p50_us": round(p[0], 1), "call_p99_us": round(p[1], 1),
            "call_p999_us": round(p[2], 1), "call_max_us": round(p[3], 1), "recorded": loop.k,
            "redesigns": len(ctrl.designs) - 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--passes", type=int, default=2)
    args = ap.parse_args()
    for _ in range(args.passes):
        for defer in (False, True):
            print(json.dumps(run(defer, args.ticks)), flush=True)


if __name__ == "__main__":
    main()
