"""Declaring from data on a 7-DOF arm (issue 31: 10^5 samples in < 30 s on 2 cores).

A log of 10^5 samples (100 s at 1 kHz) of the Panda under computed torque
on a sinusoid, its truth 5% heavier with a 1-kg payload and the friction
of a viscous + Coulomb family, measured by a 1e-5-rad encoder and a
velocity within 1e-3 rad/s. ``identify`` with links ±20%, a payload of
0-2 kg and the friction family, the default noisy windows (2, 5, 10).
The baseline, measured in the same run, is the on-line estimator
(``SetMembershipEstimator.update``) over the same log's intervals: the
same strips, one at a time, with no noise terms and no linear programs.

    python benchmarks/bench_identification.py [SAMPLES]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from robosmc.controllers import ComputedTorque
from robosmc.estimation import SetMembershipEstimator
from robosmc.identification import FrictionFamily, Log, MeasurementBounds, identify
from robosmc.models import Perturbation
from robosmc.models.third_party import HOME, example_robot
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Sinusoid
from robosmc.uncertainty import ModelUncertainty


def main(samples: int = 100_000) -> None:
    arm = example_robot("panda")[0]
    n = arm.n
    truth = Perturbation.uniform(n, mass=1.05, inertia=1.05, payload=1.0).apply(arm)
    b, F = np.full(n, 0.2), np.full(n, 0.3)
    duration = samples / 1000
    motion = Sinusoid(HOME["panda"], [0.3] * n, np.linspace(0.2, 0.5, n), duration=duration)
    t = time.perf_counter()
    r = simulate(Plant(truth, viscous_friction=b, coulomb_friction=F), ComputedTorque(arm, motion, bandwidth=15.0,
                                                                                     period=1e-3),
                 motion, duration=duration - 1e-3)
    print(f"log of {r.t.size} samples simulated in {time.perf_counter() - t:.1f} s")
    rng = np.random.default_rng(0)
    log = Log(r.t, np.round(r.q / 1e-5) * 1e-5, r.qd + rng.uniform(-1e-3, 1e-3, r.qd.shape), r.tau_applied)
    prior = ModelUncertainty.links(arm, 0.2, payload=2.0, file_friction=False, friction_margin=0.0)
    bounds = MeasurementBounds(position=0.5e-5, velocity=1e-3)
    family = FrictionFamily(1.0, 1.0)

    t = time.perf_counter()
    est = SetMembershipEstimator(prior, 1e-3, acceleration_max=500.0)
    for k in range(log.t.size - 1):
        est.update(log.q[k], log.qd[k], log.q[k + 1], log.qd[k + 1], log.tau[k])
    base = time.perf_counter() - t

    t = time.perf_counter()
    found = identify(prior, [log], bounds, family)
    took = time.perf_counter() - t
    x = found.true_coordinates(truth.parameters(), b, F)
    inside = bool(np.all(x >= found.lower) and np.all(x <= found.upper))
    print(f"identify: {took:.1f} s; the on-line estimator over the same intervals: {base:.1f} s (ratio "
          f"{took / base:.2f}); {found.intervals} strips' intervals over {len(found.labels)} directions")
    print(f"truth inside: {inside}; identified {int(found.identified.sum())} of {found.identified.size}; widths "
          f"{np.round(found.widths, 3).tolist()}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
