"""The certified controller in a real-time loop against a plant in another process, as a robot driver runs.

The plant (MuJoCo, the bundled LKC 3-DOF arm) runs in its own process at
wall-clock 1 kHz: at each millisecond it publishes the measured state into
shared memory, applies the newest torque command and steps its physics.
The controller process runs ``robosmc.runtime.ControlLoop`` on a
:class:`SharedMemoryIO`: it waits for each new state, computes, writes the
command. The command computed from the state at ``t_k`` acts from
``t_{k+1}``: a one-period transport delay the plant adds itself, so the
suction controller declares ``sampling_delay = T`` and the loop adds none
(``io_delay = T``).

A tick whose command was not there when the plant needed it is a deadline
miss: the plant then held the older command, a delay beyond the declared
one, so the certificate does not cover that tick. Both sides count them;
the report prints them with the certificate's check on the others.

Run: ``python examples/runtime_shared_memory.py [seconds]`` (default 1 s).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
from dataclasses import replace
from multiprocessing import shared_memory

import numpy as np

T = 1e-3  # the control period (s)
N = 3  # joints


class SeqArray:
    """A float64 array in shared memory under a sequence lock: the writer makes the version odd, writes, makes
    it even; a reader retries until it copied the data between two equal even versions (never a torn read)."""

    def __init__(self, name: str, size: int, create: bool) -> None:
        self.shm = shared_memory.SharedMemory(name=name, create=create, size=8 * (size + 1))
        self.buf = np.ndarray((size + 1,), dtype=np.float64, buffer=self.shm.buf)
        if create:
            self.buf[:] = 0.0

    def write(self, values) -> None:
        self.buf[0] += 1.0
        self.buf[1:] = values
        self.buf[0] += 1.0

    def read(self) -> np.ndarray:
        while True:
            v = self.buf[0]
            if v % 2 == 0:
                out = self.buf[1:].copy()
                if self.buf[0] == v:
                    return out

    def close(self, unlink: bool = False) -> None:
        del self.buf
        self.shm.close()
        if unlink:
            self.shm.unlink()


def plant_process(names: tuple[str, str, str], seconds: float) -> None:
    """The 'robot': publish ``[k, t, q, q̇]`` every T at wall clock, apply the newest command, step MuJoCo."""
    import mujoco

    from robosmc.models import bundled_path
    from robosmc.trajectories import lkc_trajectory

    state, command, report = (SeqArray(names[0], 2 + 2 * N, False), SeqArray(names[1], 1 + N, False),
                              SeqArray(names[2], 3, False))
    late = SeqArray(names[3], int(round(seconds / T)), False)  # 1 at each tick that held an older command
    m = mujoco.MjModel.from_xml_path(str(bundled_path("lkc3").with_name("mujoco_lkc3.xml")))
    m.opt.timestep = 5e-4
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], _ = lkc_trajectory().evaluate(0.0)
    steps, ticks = int(round(T / m.opt.timestep)), int(round(seconds / T))
    while report.read()[2] == 0.0:  # the controller is warmed up and waiting: the driver's clock starts
        time.sleep(1e-3)
    misses, start = 0, time.perf_counter()
    for k in range(ticks):
        while time.perf_counter() < start + k * T:  # the driver's clock
            pass
        state.write(np.concatenate([[k, k * T], d.qpos, d.qvel]))
        if k:
            got = command.read()
            if int(got[0]) != k - 1:  # the command of the previous state had not arrived: held the older one
                misses += 1
                late.buf[1 + k] = 1.0
            d.qfrc_applied[:] = got[1:]
        for _ in range(steps):
            mujoco.mj_step(m, d)
    report.write([ticks, misses, 2.0])
    for a in (state, command, report, late):
        a.close()


class SharedMemoryIO:
    """The controller's side (:class:`robosmc.runtime.PlantIO`): ``read`` waits for the next published state
    (``None``, a dropped measurement, after ``timeout`` s), ``write`` publishes the command with its tick."""

    def __init__(self, state: SeqArray, command: SeqArray, timeout: float = 0.5) -> None:
        self.state, self.command, self.timeout = state, command, timeout
        self.delay = T  # the plant applies each command one period after the state it answers
        self.k = -1

    def read(self):
        give_up = time.perf_counter() + self.timeout
        while time.perf_counter() < give_up:
            got = self.state.read()
            if int(got[0]) > self.k:
                self.k = int(got[0])
                return got[1], got[2:2 + N], got[2 + N:]
            time.sleep(20e-6)  # leave the core to the plant between polls (2 cores: both spinning starve)
        return None

    def write(self, tau) -> None:
        self.command.write(np.concatenate([[self.k], tau]))


def main(seconds: float = 1.0) -> None:
    from robosmc.controllers import SuctionController
    from robosmc.models import load
    from robosmc.runtime import ControlLoop
    from robosmc.simulation import metrics
    from robosmc.trajectories import lkc_trajectory
    from robosmc.uncertainty import ModelUncertainty

    arm, motion = load("lkc3"), lkc_trajectory()
    controller = SuctionController(ModelUncertainty.links(arm, 0.05, payload=0.05), motion, bandwidth=20.0,
                                   period=T, sampling_delay=T, horizon=seconds)  # its table covers the run
    tag, ticks = f"robosmc-{id(controller) % 10**6}", int(round(seconds / T))
    names = tuple(f"{tag}-{part}" for part in "scrl")
    arrays = (SeqArray(names[0], 2 + 2 * N, True), SeqArray(names[1], 1 + N, True), SeqArray(names[2], 3, True),
              SeqArray(names[3], ticks, True))
    arrays[0].buf[1] = -1.0  # no state published yet
    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    plant = context.Process(target=plant_process, args=(names, seconds))
    try:
        plant.start()
        loop = ControlLoop(controller, SharedMemoryIO(arrays[0], arrays[1]))
        loop.warm_up(*motion.evaluate(0.0)[:2])  # the first step's one-off costs, before the clock starts
        steps = np.zeros(ticks)
        with loop.realtime():  # no garbage collection inside a tick
            arrays[2].write([0.0, 0.0, 1.0])  # ready: the plant starts publishing
            # every state the plant published is read (a late loop catches up: ticks it missed count, behind);
            # were the plant to die, each read would time out as a dropped tick and the loop still ends
            while loop.k < ticks:
                loop.tick()
                steps[loop.k - 1] = loop.step_seconds_last
        plant.join(timeout=10.0)
        plant_ticks, plant_misses, _ = arrays[2].read()
        late = arrays[3].read().astype(bool)  # by the plant's tick
    finally:
        if plant.is_alive():
            plant.kill()
        for a in arrays:
            a.close(unlink=True)
    result = loop.result()
    # a state the plant reached holding an older command than declared: that premise failed there, the tick
    # that read it is void (the loop's ticks matched to the plant's by the time stamps they read)
    stamps = loop.recorder.arrays()["stamp"]
    plant_tick = np.where(np.isfinite(stamps), np.round(np.nan_to_num(stamps) / T), 0).astype(int)
    void = np.maximum(result.signals["certificate_void"], late[plant_tick][:, None].astype(float))
    run = metrics(replace(result, signals={**result.signals, "certificate_void": void}), settle_time=0.1)
    us = np.percentile(steps[: loop.k] * 1e6, [50, 99, 100])
    print(f"ticks: plant {int(plant_ticks)}, controller {loop.k}")
    print(f"deadline misses (the plant held an older command): {int(plant_misses)}")
    print(f"loop flags: {sum(loop.counts.values())} ({', '.join(f'{k} {v}' for k, v in loop.counts.items() if v)})")
    print(f"step latency (us): p50 {us[0]:.0f}, p99 {us[1]:.0f}, max {us[2]:.0f}")
    print(f"max |e| per joint (rad): {np.round(run.max_error, 5).tolist()}")
    print(f"void ticks (a premise failed there): {int(void.sum())} of {loop.k}")
    print(f"certificate (rad): {np.round(run.predicted_bound, 5).tolist()}, certified share "
          f"{run.certified_share:.3f}, violations at certified ticks {run.violations_while_valid}")
    if plant_misses:
        print("the missed ticks are void (a delay beyond the declared one): not counted as certified")


if __name__ == "__main__":
    mine = len(sys.argv) == 2 and sys.argv[0].endswith("runtime_shared_memory.py")
    main(float(sys.argv[1]) if mine else 1.0)
