"""Start-up: wall time of ``robosmc --version``, ``robosmc --help`` and ``robosmc run`` of a 0.1-s scenario.

Each command runs as its own process (what a user waits for), ``--repeat``
times, alternating; the best and the median are printed. The scenario is
lkc3 on the LKC motion cut to 0.1 s, computed torque and suction, with every
output (``summary.json``, ``report.md``, ``report.html``, the PNG figures,
``runs.csv``). The baseline measured in the same run is a bare
``python -c pass`` of the same interpreter. Where the run's time goes:
``python benchmarks/bench_startup.py --profile`` (cProfile of one in-process
run, by cumulative time). Run: ``python benchmarks/bench_startup.py
[--repeat N]``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENARIO = """\
name = "start-up: lkc3, computed torque and suction, 0.1 s"
duration = 0.1
seed = 0
settle_time = 0.05

[robot]
model = "lkc3"

[trajectory]
kind = "lkc"

[plant]
perturbation = { mass = 1.01, com = 1.01, inertia = 1.01, length = 1.01 }
payload = 0.04
viscous_friction = 0.005
coulomb_friction = 0.01

[[controllers]]
kind = "computed-torque"
name = "computed torque"
bandwidth = 20.0
period = 0.001

[[controllers]]
kind = "suction"
name = "suction"
bandwidth = 20.0
period = 0.001
[controllers.uncertainty]
kind = "links"
inertia = 0.05
payload = 0.05
viscous = 0.01
coulomb = 0.02
"""


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="profile one in-process run instead")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "startup.toml"
        scenario.write_text(SCENARIO)
        if args.profile:
            from robosmc import cli

            pr = cProfile.Profile()
            pr.enable()
            cli.main(["run", str(scenario), "--out", str(Path(tmp) / "profiled")])
            pr.disable()
            pstats.Stats(pr).sort_stats("cumulative").print_stats(30)
            return
        cli = [sys.executable, "-m", "robosmc.cli"]
        commands = {"python -c pass (baseline)": [sys.executable, "-c", "pass"],
                    "robosmc --version": cli + ["--version"],
                    "robosmc --help": cli + ["--help"],
                    "robosmc run (0.1 s scenario)": cli + ["run", str(scenario), "--out", str(Path(tmp) / "out")]}
        wall(commands["robosmc run (0.1 s scenario)"])  # the compiled functions' cache exists from here on
        times: dict[str, list[float]] = {k: [] for k in commands}
        for _ in range(args.repeat):
            for name, cmd in commands.items():
                times[name].append(wall(cmd))
        print(f"python {sys.version.split()[0]}; {args.repeat} alternating repeats, wall seconds")
        print(f"{'command':32s} {'best':>7s} {'median':>7s}")
        for name, ts in times.items():
            print(f"{name:32s} {min(ts):7.2f} {statistics.median(ts):7.2f}")


if __name__ == "__main__":
    main()
