"""Declare what you know, get gains, boundary layers and a precision certificate, then check it."""

import numpy as np

from robosmc.controllers import SuctionController
from robosmc.design import predict_precision
from robosmc.models import load
from robosmc.simulation import Plant, metrics, simulate
from robosmc.trajectories import Quintic
from robosmc.uncertainty import ModelUncertainty

arm = load("puma560_dd")
known = ModelUncertainty.links(arm, 0.15, payload=1.0)  # links within ±15%, a 0-1 kg payload
traj = Quintic((0.0, -0.6, 0.6, 0.0, 0.4, 0.0), (0.8, 0.0, -0.2, 1.2, -0.4, 1.5), 1.5)
print(predict_precision(known, traj, bandwidth=20.0, period=1e-3).summary())  # before any simulation

ctrl = SuctionController(known, traj, bandwidth=20.0, period=1e-3)  # exact gains, dynamic balance
true = known.sample(np.random.default_rng(0))  # one robot from the declared set
m = metrics(simulate(Plant(true), ctrl, traj, duration=2.0), settle_time=0.3)
print("max |e| (rad):", np.round(m.max_error_after_settle, 5))
print("certificate  :", np.round(m.predicted_bound, 5), "violations:", m.bound_violations)
