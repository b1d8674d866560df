"""Declare from data: logs of an arm whose truth we know, the smallest declaration that encloses them, a design.

The truth is the LKC arm with links 6% heavier, a 0.3-kg payload and
viscous + Coulomb friction; the prior (``examples/declare/lkc_prior.toml``)
knows links within ±20%, a payload of 0-1 kg and no friction: too wide for
a design to certify (it is refused), which the logs fix. Two 1-s logs
under computed torque (the ones in ``examples/declare/`` are these, made by
this script) are measured by a 1e-5-rad encoder; the first is used, the
second held back.

    python examples/declare_from_logs.py [OUT]
"""

import sys
from pathlib import Path

import numpy as np

from robosmc.controllers import ComputedTorque
from robosmc.experiments.declare import declare_scenario
from robosmc.experiments.run import design_scenario
from robosmc.experiments.scenario import load_scenario
from robosmc.identification import FrictionFamily, Log, MeasurementBounds
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import Sinusoid

HERE = Path(__file__).parent
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/declare")
out.mkdir(parents=True, exist_ok=True)

arm = load("lkc3")
truth = Perturbation.uniform(3, mass=1.06, inertia=1.06, payload=0.3).apply(arm)
plant = Plant(truth, viscous_friction=[0.05, 0.04, 0.03], coulomb_friction=[0.1, 0.08, 0.06])
logs = []
for name, offset, phase in (("log_a", (0.3, -0.2, 0.4), 0.0), ("log_b", (0.1, 0.2, -0.4), 1.0)):
    motion = Sinusoid(offset, (0.5, 0.4, 0.6), (0.3, 0.45, 0.6), phase=(phase,) * 3, duration=1.0)
    r = simulate(plant, ComputedTorque(arm, motion, bandwidth=15.0, period=1e-3), motion, duration=1.0)
    encoder = np.round(r.q / 1e-5) * 1e-5
    logs.append(Log(r.t, encoder, r.qd, r.tau_applied, name=name).save(out / f"{name}.npz"))

found = declare_scenario(load_scenario(HERE / "declare" / "lkc_prior.toml"), logs[:1], holdout=logs[1:],
                         bounds=MeasurementBounds(position=0.5e-5), friction=FrictionFamily(0.2, 0.4))
print(found.summary())
toml, _ = found.write(out / "declared.toml")
print(design_scenario(load_scenario(toml), precision=None))
