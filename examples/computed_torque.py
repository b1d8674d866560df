"""Computed torque on the LKC arm when the model is 1% off and a 0.5 kg payload is unknown."""

from robosmc.controllers import ComputedTorque
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, metrics, simulate
from robosmc.trajectories import lkc_trajectory

arm, traj = load("lkc3"), lkc_trajectory()
true = Perturbation.uniform(arm.n, mass=1.01, com=1.01, inertia=1.01, length=1.01, payload=0.5).apply(arm)
ctrl = ComputedTorque(arm, traj, bandwidth=20.0, period=1e-3)
result = simulate(Plant(true, viscous_friction=0.01), ctrl, traj, duration=2.0)
print("max |e| per joint (rad):", [round(x, 4) for x in metrics(result).max_error])
