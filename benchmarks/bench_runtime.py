"""The runtime loop at wall-clock 1 kHz (issue 27, item 4): step latency, deadline misses and memory per
controller, on the Panda (``example-robot-data``, fingers locked) and a 12-DOF chain.

Each run: ``robosmc.runtime.ControlLoop`` on a plant drawn inside the declared set (RK4, the file's
friction). With ``--plant replay`` (the default) the states of a closed-loop run of the same controller are
read back tick by tick, so the loop computes exactly what it computed in closed loop while its thread runs the
loop alone, as on a robot whose driver hands the state in; the estimating controller, which learns from the
states under its own torques, always runs on the plant itself (``SimulatedIO``, integrating in the loop's
thread), its redesigns in its background worker. Each run is paced by ``run_realtime``
(the garbage collector frozen and off, the last ``--spin`` seconds of each period polled), warmed up first;
a cyclic motion (a 2-s sinusoid, ``cyclic=True``: one table for a run of any length).
Per tick it records the controller's step and the whole tick; the report gives p50/p99/p99.9/max of the step,
the deadline misses, the share of the CPUs' time the hypervisor took over the run (``steal_share``, from
``/proc/stat``: a noisy hour shows there), the resident memory (sampled every second beside the loop; its
growth after the first two rings of 10^4 ticks, when the recorder and the controller's record have reached
their size), and the ratio of each controller's median step to the bare computed-torque law (the trajectory's
formula and one RNEA pass), measured in the same run two ways: ``median_over_bare``, against the law called
back to back on one state (``bench_controllers.bare_law_us``: warm caches, the number earlier passes
reported), and ``median_over_bare_paced``, against the same law stepped in this loop at the same lead
(``bare-law``, run first: each of its steps follows the wait for its tick, as every other controller's does).

``estimating-after-write`` is the estimating controller with ``learn="after_write"``: its estimator's update
runs after the torque is written (the loop's ``after_write()``), so its step is the running design's; the report
adds that call's own times (``after_write_p50_us``, ``after_write_p999_us``), inside the tick, after the write.

Targets (this 2-core machine): exact suction p99.9 <= 100 µs and max <= 500 µs; memory flat after warm-up; the
estimating step's median <= 4x the bare law.

With ``--rehearse 0 2e-4`` each controller runs twice, alternated: without a rehearsal and with its rehearsal
0.2 ms before each tick (``ControlLoop.run_realtime(rehearse=...)``); the report then adds the rehearsals late
(not ended when their tick was due), the rehearsal's own times and the time from each tick's due time to its
step's end.

Run: ``python benchmarks/bench_runtime.py [--ticks 1000000] [--arms panda chain12] [--controllers ...]
[--rehearse 0 2e-4]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from robosmc.controllers import ComputedTorque, Controller, EstimatingSuction, SuctionController
from robosmc.runtime import ControlLoop
from robosmc.simulation import Plant, SimulatedIO
from robosmc.trajectories import Quintic, Sinusoid
from robosmc.uncertainty import ModelUncertainty

sys.path.insert(0, str(Path(__file__).parent))
from bench_controllers import bare_law_us, chain, panda  # noqa: E402

T = 1e-3
CONTROLLERS = ("bare-law", "computed-torque", "simplified", "exact", "estimating", "estimating-after-write")


def rss_mb() -> float:
    """The process's resident memory (MB), from /proc."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def steal_s() -> float:
    """The time the hypervisor gave this machine's CPUs to others so far (s, all CPUs: ``/proc/stat``'s steal, in
    the kernel's 100 Hz ticks): its growth over a run says how much of the run the machine itself lost."""
    with open("/proc/stat") as f:
        return int(f.readline().split()[8]) / 100.0


def arm(name: str):
    """``(model, declaration, cyclic motion)``."""
    if name == "panda":
        model = panda()
        if model is None:
            raise SystemExit("the Panda needs example-robot-data: pip install -e '.[bench]'")
        home = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
        unc = ModelUncertainty.links(model, 0.1, payload=0.1)
    else:
        model, home = chain(12), np.full(12, 0.3)
        unc = ModelUncertainty.links(model, 0.02)  # as bench_controllers: the long chain refuses more at λ = 20
    n = model.n
    motion = Sinusoid(tuple(home), (0.2,) * n, (0.5,) * n, duration=2.0, period=2.0)
    return model, unc, motion


class BareLaw(Controller):
    """The bare computed-torque law as a controller, the baseline stepped in the same paced loop as the others:
    the sinusoid's formula and one Pinocchio RNEA pass (``R̂ v + ĥ``, λ = 20 rad/s), nothing recorded, no checks.
    ``bench_controllers.bare_law_us`` times the same law called back to back on one state (warm caches); here
    each call follows the loop's wait for its tick, as every other controller's step does."""

    name = "bare-law"

    def __init__(self, model, motion: Sinusoid) -> None:
        super().__init__(model.n, (T,))
        self._m, self._d = model.pin_model, model.pin_model.createData()
        self._o, self._A = np.array(motion.offset), np.array(motion.amplitude)
        self._w, self._p = 2 * np.pi * np.array(motion.frequency), np.array(motion.phase)

    def _law(self, t, q, qd):
        lam, x = 20.0, self._w * t + self._p
        sin, cos = np.sin(x), np.cos(x)
        q_d, qd_d, qdd_d = self._o + self._A * sin, self._A * self._w * cos, -self._A * self._w ** 2 * sin
        return pin.rnea(self._m, self._d, q, qd, qdd_d - 2 * lam * (qd - qd_d) - lam ** 2 * (q - q_d)).copy()

    def _step(self, t, q, qd):
        return self._law(t, q, qd)

    def rehearse(self, t, q, qd) -> None:
        self._law(t, q, qd)


def make(kind: str, unc, motion, redesign: str = "background"):
    if kind == "bare-law":
        return BareLaw(unc.nominal, motion)
    if kind == "computed-torque":
        return ComputedTorque(unc.nominal, motion, bandwidth=20.0, period=T)
    if kind.startswith("estimating"):  # -after-write: its update after the torque is written (after_write())
        learn = "after_write" if kind.endswith("after-write") else "in_step"
        return EstimatingSuction(unc, motion, bandwidth=20.0, period=T, acceleration_max=200.0, cyclic=True,
                                 redesign=redesign, learn=learn)
    return SuctionController(unc, motion, bandwidth=20.0, period=T, gains=kind, cyclic=True)


class Replay:
    """A plant that gives back, tick by tick, the states a closed-loop run of the same controller measured: the
    loop then computes exactly what it computed in closed loop (the same states in, the same torques out; the
    runtime loop on SimulatedIO is simulate's run bit for bit), while its thread runs nothing but the loop and
    the controller, as on a robot whose driver hands the state in."""

    def __init__(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.q, self.qd, self.k = q, qd, 0

    def read(self):
        k = self.k
        self.k += 1
        return k * T, self.q[k], self.qd[k]

    def write(self, tau) -> None:
        pass


def replayed(loop: ControlLoop, plant, q0, qd0, ticks: int) -> Replay:
    """The states of ``ticks`` closed-loop ticks of ``loop``'s controller on ``plant`` (free running, from the
    controller's start: the replay then gives it the states of its own run)."""
    loop.io = SimulatedIO(plant, T, q0, qd0)
    loop.reset()
    q, qd = np.zeros((ticks, loop.n)), np.zeros((ticks, loop.n))
    for k in range(ticks):
        q[k], qd[k] = loop.io.read()[1:]
        loop.tick()
        if loop.recorder.full():
            loop.flush()
    return Replay(q, qd)


def run(name: str, kind: str, ticks: int, spin: float, replay: bool, budget: float | None = None,  # noqa: C901
        preempt: bool = False, rehearse=0.0) -> dict:  # one run; budget, preempt: the loop's watchdog
    model, unc, motion = arm(name)
    replay = replay and not kind.startswith("estimating")  # it learns under its own torques: the plant itself
    built = time.perf_counter()
    ctrl = make(kind, unc, motion)
    design_s = time.perf_counter() - built
    q0, qd0, _ = motion.evaluate(0.0)
    plant = Plant.from_file(unc.sample(np.random.default_rng(0)))  # the file's friction: inside the declared set
    capacity = 10_000  # ticks in memory: the ring is full (and the controller forgets) every 10 s
    loop = ControlLoop(ctrl, SimulatedIO(plant, T, q0, qd0), capacity=capacity, budget=budget, preempt=preempt)
    loop.run(200)  # the plant's and the loop's first calls, then the run from its start
    loop.io = replayed(loop, plant, q0, qd0, ticks) if replay else SimulatedIO(plant, T, q0, qd0)
    loop.recorder.size = 0
    loop.warm_up(q0, qd0)
    timings, memory, running = np.full((ticks, 5), 0.0), [], [True]  # committed: its pages are not the growth

    def sample() -> None:  # resident memory once a second, beside the loop (a few µs of the interpreter)
        while running[0]:
            memory.append((loop.k, rss_mb()))
            time.sleep(1.0)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    stolen = steal_s()
    try:
        out = loop.run_realtime(ticks, spin=spin, rehearse=rehearse, timings=timings)
    finally:
        stolen = steal_s() - stolen
        running[0] = False
        sampler.join()
        loop.close()
        if hasattr(ctrl, "close"):
            ctrl.close()
    misses, late = out["deadline_misses"], out["late_max"]
    settled = [mb for k, mb in memory if k >= min(2 * capacity, ticks // 2)] or [memory[-1][1]]
    step = timings[:, 0] * 1e6
    p = np.percentile(step, [50, 99, 99.9, 100])
    built = [k for a, b in getattr(ctrl, "builds", []) for k in range(a, min(b + 1, ticks))]  # steps while built
    return {"arm": name, "n": model.n, "controller": kind, "ticks": ticks, "design_s": round(design_s, 2),
            "p50_us": round(p[0], 1), "p99_us": round(p[1], 1), "p999_us": round(p[2], 1), "max_us": round(p[3], 1),
            "tick_p999_us": round(float(np.percentile(timings[:, 1] * 1e6, 99.9)), 1),
            "deadline_misses": misses, "late_max_us": round(late * 1e6, 1),
            "steal_share": round(stolen / ((os.cpu_count() or 1) * ticks * T), 4),  # of all CPUs' time, the run
            "rss_start_mb": round(memory[0][1], 1), "rss_settled_mb": round(settled[0], 1),
            "rss_end_mb": round(memory[-1][1], 1), "rss_growth_after_settled_mb": round(max(settled) - settled[0], 2),
            "rss_every_10s_mb": [round(mb, 1) for _, mb in memory[::10]],
            "plant": "replay" if replay else "simulated", "flags": {k: v for k, v in loop.counts.items() if v},
            "budget_us": None if budget is None else round(budget * 1e6, 1), "preempt": preempt,
            "rehearse_us": rehearse if rehearse == "auto" else round(rehearse * 1e6, 1),
            "rehearsals_late": out["rehearsals_late"],
            # from the tick's due time to its step's end: how late it began (a late rehearsal, say) plus the step
            **{f"due_to_step_end_{name}_us": round(float(v) * 1e6, 1) for name, v in zip(
                ("p50", "p99", "p999", "max"), np.percentile(timings[:, 3] + timings[:, 0], [50, 99, 99.9, 100]))},
            **({"rehearsal_p50_us": round(float(np.median(timings[1:, 2])) * 1e6, 1),
                "rehearsal_p999_us": round(float(np.percentile(timings[1:, 2], 99.9)) * 1e6, 1),
                "rehearsals_failed": loop.rehearsals_failed} if rehearse else {}),
            **({"redesigns": len(ctrl.designs) - 1} if hasattr(ctrl, "designs") else {}),
            **({f"after_write_{name}_us": round(float(np.percentile(timings[:, 4], p)) * 1e6, 1) for name, p in
                (("p50", 50), ("p999", 99.9))} if kind.endswith("after-write") else {}),
            **({"build_ticks": len(built), "build_step_p50_us": round(float(np.median(step[built])), 1),
                "build_step_max_us": round(float(step[built].max()), 1),
                "build_steps_over_900_us": int(np.sum(step[built] > 900))} if built else {})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1_000_000)
    ap.add_argument("--arms", nargs="+", default=["panda", "chain12"])
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS)
    ap.add_argument("--spin", type=float, default=1e-3, help="seconds polled before each tick (s; 1e-3: the whole "
                    "period, the core never sleeps)")
    ap.add_argument("--out", default=None, help="append each run's JSON line here as it finishes")
    ap.add_argument("--plant", choices=("replay", "simulated"), default="replay",
                    help="replay: the states of a closed-loop run, read back (the loop's thread runs the loop "
                         "alone); simulated: SimulatedIO integrating in the loop's thread")
    ap.add_argument("--budget", type=float, default=None, help="the watchdog's budget per step (s)")
    ap.add_argument("--preempt", action="store_true", help="the watchdog writes the fallback at the budget, while "
                    "a late step still runs (needs --budget)")
    ap.add_argument("--rehearse", type=lambda v: v if v == "auto" else float(v), nargs="+", default=[0.0],
                    help="seconds before each tick the controller rehearses it (ControlLoop.rehearse; 0: never; "
                         "'auto': RehearsalLead); several values: a run each, alternated per controller")
    args = ap.parse_args()
    print(f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
          f"{platform.machine()}, {args.ticks} ticks per run, spin {args.spin * 1e6:.0f} µs", flush=True)
    for name in args.arms:
        model = arm(name)[0]
        bare = bare_law_us(model, Quintic(tuple([0.1] * model.n), tuple([0.5] * model.n), 1.0), 3)
        print(f"{name}: bare computed-torque law {bare:.2f} µs", flush=True)
        paced = {}  # the bare law's median step in this loop, per lead: the like-for-like baseline
        for kind in sorted(args.controllers, key=lambda k: k != "bare-law"):  # the bare law first
            for lead in args.rehearse:
                row = {**run(name, kind, args.ticks, args.spin, args.plant == "replay", args.budget, args.preempt,
                             lead), "bare_law_us": round(bare, 2)}
                row["median_over_bare"] = round(row["p50_us"] / bare, 2)
                if kind == "bare-law":
                    paced[lead] = row["p50_us"]
                if lead in paced:
                    row["median_over_bare_paced"] = round(row["p50_us"] / paced[lead], 2)
                print(json.dumps(row), flush=True)
                if args.out:
                    with open(args.out, "a") as f:
                        f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
