"""Lee-Kwon-Choi: slow feedforward every 10 ms, fast sliding feedback every 1 ms; its guarantees."""

import numpy as np

from robosmc.controllers import LKCController
from robosmc.design import check_theorems, filter_bound, search_N_M
from robosmc.models import Perturbation, load
from robosmc.simulation import Plant, simulate
from robosmc.trajectories import lkc_trajectory

arm, traj = load("lkc3"), lkc_trajectory()
true = Perturbation.uniform(arm.n, mass=1.01, com=1.01, inertia=1.01, length=1.01, payload=0.3).apply(arm)
ctrl = LKCController(arm, traj, fast_period=1e-3, slow_period=0.01)  # K_v = 50, K_p = 100, k_s = 100, k_o = 20
res = simulate(Plant(true), ctrl, traj, duration=2.0)
print("max ||e|| (rad):", round(float(np.linalg.norm(res.e, axis=1).max()), 5),
      " max ||s||:", round(float(res.signals["s_norm"].max()), 3))
fb = filter_bound(ctrl.Kv, ctrl.Kp)
print(f"paper's epsilon (15): 1e{fb.log10_epsilon:.0f};  L1 bound on ||[e; de]||: {fb.l1_state:.3g} gamma")
tube = search_N_M(ctrl, true, radius=fb.l1_state * 0.1, gamma=0.1, samples=200, polish=2)
print(check_theorems(tube.N, tube.M, ks=ctrl.ks, ko=ctrl.ko, Delta=ctrl.Delta, gamma=0.1))
