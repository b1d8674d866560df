"""Compile robosmc's Numba kernels into their on-disk cache once, at install (``make``'s set-up step).

Numba compiles a kernel the first time it is called and keeps the machine code beside its source
(``__pycache__/*.nbi|nbc``); a fresh checkout has none, so its first run pays every compilation (about 45 s on
2 cores for the test suite, ~20 s for a first suction design). This runs each kernel once, on short versions of
the bundled examples and of every suction option, so that the first real run starts at once. Rerunning it
with a warm cache takes a few seconds; a kernel it misses is compiled on first use, as before.

    python tools/warm_numba.py
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def examples() -> None:
    """Every example scenario, 50 ms of it, designed and run (as `robosmc run` would)."""
    from robosmc.experiments.run import simulate_scenario
    from robosmc.experiments.scenario import load_scenario, validate

    for path in sorted((ROOT / "examples").glob("*.toml")):
        if "sweep" in path.stem:
            continue
        sc = load_scenario(path)
        sc["duration"], sc["settle_time"] = 0.05, 0.0
        sc["trajectory"]["check_limits"] = False
        simulate_scenario(validate(sc))


def suction_options() -> None:
    """The suction law's options on lkc3 (surface, gains, bounds, balance, structure, delay), 20 ticks each."""
    import numpy as np

    from robosmc.controllers import SuctionController
    from robosmc.models import load
    from robosmc.simulation import Plant, metrics, simulate
    from robosmc.trajectories import lkc_trajectory
    from robosmc.uncertainty import ModelUncertainty, UncertaintyTooLarge

    arm, traj = load("lkc3"), lkc_trajectory()
    unc = ModelUncertainty.links(arm, 0.05, payload=0.05, viscous=0.01, coulomb=0.01)
    for surface, gains, bounds, balance, structure in itertools.product(
            ("integral", "plain"), ("exact", "simplified"), ("rigorous", "first-order", "paper"),
            ("static", "dynamic", "time-varying-lambda"), (None, [(0,), (1, 2)])):
        try:
            c = SuctionController(unc, traj, bandwidth=np.array([20.0, 20.0, 20.0]), period=1e-3, surface=surface,
                                  gains=gains, bounds=bounds, balance=balance, structure=structure,
                                  sampling_delay=1e-3, horizon=0.02,
                                  lambda_desired=(lambda t: 20.0) if balance == "time-varying-lambda" else None)
        except UncertaintyTooLarge:
            continue
        metrics(simulate(Plant(arm, viscous_friction=0.01, coulomb_friction=0.01, delay_samples=1), c, traj,
                         duration=0.02))


def friction_and_estimation() -> None:
    """A geared arm with its file's friction (puma560), and the on-line estimating controller with a delay."""
    import numpy as np

    from robosmc.controllers import EstimatingSuction, SuctionController
    from robosmc.models import load
    from robosmc.simulation import Plant, metrics, simulate
    from robosmc.trajectories import Quintic, lkc_trajectory
    from robosmc.uncertainty import ModelUncertainty

    arm = load("puma560")
    q0 = np.array([0.0, -0.6, 0.3, 0.0, 0.4, 0.0])
    traj = Quintic(tuple(q0), tuple(q0 + 0.3), 1.0)
    for structure in (None, [(0, 1, 2), (3, 4, 5)]):
        c = SuctionController(ModelUncertainty.links(arm, 0.05, payload=0.5), traj, bandwidth=20.0, period=1e-3,
                              structure=structure, sampling_delay=1e-3, horizon=0.02)
        metrics(simulate(Plant.from_file(arm, delay_samples=1), c, traj, duration=0.02))
    lkc, traj = load("lkc3"), lkc_trajectory()
    c = EstimatingSuction(ModelUncertainty.links(lkc, 0.05, payload=0.05), traj, bandwidth=20.0, period=1e-3,
                          acceleration_max=200.0, sampling_delay=1e-3, events=[0.01])
    metrics(simulate(Plant(lkc, delay_samples=1), c, traj, duration=0.03))


def main() -> None:
    start = time.perf_counter()
    examples()
    suction_options()
    friction_and_estimation()
    print(f"robosmc's Numba kernels compiled and cached in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
