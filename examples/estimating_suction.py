"""Suction control on a set estimated on line: a payload picked up mid-run, the certificate tightening as it is
identified (docs/theory.md §5.3)."""

import numpy as np

from robosmc.controllers import EstimatingSuction, SuctionController
from robosmc.models import Perturbation, load
from robosmc.simulation import PayloadChange, Plant, simulate
from robosmc.trajectories import Sinusoid
from robosmc.uncertainty import ModelUncertainty

arm = load("lkc3")
# links within ±2%, a payload anywhere in 0-0.12 kg, friction and a disturbance the model does not have
known = ModelUncertainty.links(arm, 0.02, payload=0.12, viscous=0.02, coulomb=0.05, disturbance=0.05)
motion = Sinusoid((0.3, -0.2, 0.4), (0.5, 0.4, 0.6), (0.3, 0.45, 0.6), duration=3.0)


def plant(payload):  # the true arm: links 1% heavier, the payload, friction, a one-sample delay
    true = Perturbation.uniform(3, mass=1.01, inertia=1.01, payload=payload).apply(arm)
    return Plant(true, viscous_friction=0.02, coulomb_friction=0.05, delay_samples=1)


robot = PayloadChange(plant(0.0), plant(0.1), 1.5)  # 0.1 kg picked up at 1.5 s
kw = dict(bandwidth=20.0, period=1e-3, sampling_delay=1e-3)
fixed = simulate(robot, SuctionController(known, motion, **kw), motion, duration=3.0)
ctrl = EstimatingSuction(known, motion, acceleration_max=200.0, events=(1.5,), **kw)  # told when it picks up
est = simulate(robot, ctrl, motion, duration=3.0)

j = known.labels.index("payload 0..0.12 kg")
lo, hi = (known.payload / 2 * (1 + est.signals[k][-1, j]) for k in ("estimate_lower", "estimate_upper"))
print(f"payload interval at the end (kg): [{lo:.4f}, {hi:.4f}]")
last = est.t >= 2.5  # the last half second: the fixed box's joint 3, near its refusal, certifies little
for label, res in (("fixed box", fixed), ("estimated", est)):
    S = res.signals
    ok = S["certificate_void"][:, 0] == 0
    bound = S["precision_bound"][last].max(axis=0)
    print(f"{label:10s} certificate (rad): {np.round(bound, 5).tolist()}  violations: "
          f"{int(np.sum(np.abs(res.e[ok]) > S['precision_bound'][ok]))}  certified ticks: {100 * ok.mean():.1f}%")
