"""MuJoCo as the plant: our simulator cross-checked, and the controllers on arms we did not write.

1. Cross-check: the bundled models' MuJoCo exports, driven by the same
   recorded torque sequence (computed torque tracking a 2-s motion in our
   plant, replayed open loop) in our RK4 plant and in MuJoCo's RK4 at the
   same 1-ms step: the largest joint-angle difference over 2 s.
2. Validation on the Franka Panda (7 DOF, fingers locked) and the UR5 of
   ``example-robot-data``, MuJoCo as the plant, loaded from the same
   dynamics-only URDF as the controller's Pinocchio model. What the plant
   has and the controller is not told: a 0.3 kg payload at the last link,
   a rotor inertia of 5% of each joint's inertia at the start pose (MuJoCo
   armature) and joint damping of 0.5 N·m·s/rad on top of the file's.
   Declared to suction control: links within ±2%, a payload of 0-0.5 kg,
   rotor inertias of 0-10% of the joint inertias, viscous friction up to
   0.6 N·m·s/rad. Computed torque uses
   the same (recentred) nominal model. λ = 20 rad/s, 1 kHz, a 1.5-s quintic
   motion of every joint by 0.3 rad (the Panda kept away from q2 = 0, where
   joints 1 and 3 align and its inertia matrix nearly loses rank), then
   0.5 s at rest.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import Controller, ComputedTorque, SuctionController
from ..models import bundled_path, from_mjcf
from ..models.third_party import example_robot
from ..plots import plot_tracking_errors
from ..simulation import MujocoPlant, Plant, simulate
from ..trajectories import Quintic, lkc_trajectory
from ..uncertainty import ModelUncertainty
from .claims import compare, every, fact
from .common import write_summary
from .runs import RunSpec, run_specs

LAM, PERIOD, SETTLE = 20.0, 1e-3, 0.3
HOME = {"panda": [0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8], "ur5": [0.0, -1.2, 1.2, -1.5, -1.5, 0.0]}


class Replay(Controller):
    """Open loop: the torque recorded at each tick of an earlier run."""

    name = "replay"

    def __init__(self, torques: np.ndarray, period: float) -> None:
        super().__init__(torques.shape[1], (period,))
        self.torques = torques

    def _step(self, t, q, qd):
        return self.torques[self.tick]


def cross_check() -> dict:
    """Max |q_ours - q_mujoco| over 2 s for each bundled model's MuJoCo export."""
    out = {}
    for name in ("planar2", "lkc3", "puma560_dd"):
        path = bundled_path("lkc3").with_name(f"mujoco_{name}.xml")
        arm = from_mjcf(path)
        n = arm.n
        traj = lkc_trajectory() if name == "lkc3" else Quintic(tuple(np.linspace(-0.3, 0.3, n)),
                                                               tuple(np.linspace(0.4, -0.2, n)), 2.0)
        rec = simulate(Plant(arm), ComputedTorque(arm, traj, bandwidth=LAM, period=PERIOD), traj, duration=2.0).tau
        ours = simulate(Plant(arm), Replay(rec, PERIOD), traj, duration=2.0)
        theirs = simulate(MujocoPlant(path, timestep=PERIOD), Replay(rec, PERIOD), traj, duration=2.0)
        out[name] = float(np.abs(ours.q - theirs.q).max())
    return out


def run(out: Path) -> Path:
    """Cross-check and validation; write ``out/summary.json``, figures and report; return the summary path."""
    out = Path(out)
    checks = cross_check()
    runs, shown = [], {}
    for robot in ("panda", "ur5"):
        arm, urdf = example_robot(robot, out / "models")
        q0 = np.array(HOME[robot])
        traj = Quintic(tuple(q0), tuple(q0 + 0.3), 1.5)
        J = np.diag(arm.mass_matrix(q0))
        unc = ModelUncertainty.links(arm, 0.02, payload=0.5, armature_range=0.1 * J, viscous=0.6)
        base_damping = MujocoPlant(urdf).model.dof_damping.copy()
        plant = MujocoPlant(urdf, timestep=PERIOD, payload=0.3, tip_body=arm.tip_frame, armature=0.05 * J,
                            damping=base_damping + 0.5)
        ctrls = {"suction": (lambda: SuctionController(unc, traj, bandwidth=LAM, period=PERIOD, horizon=2.0),
                             dict(controller="suction", law="dynamic")),
                 "computed torque": (lambda: ComputedTorque(unc.nominal, traj, bandwidth=LAM, period=PERIOD),
                                     dict(controller="computed-torque"))}
        specs = [RunSpec(f"{robot} | {label}", lambda: plant, make, traj, 2.0,
                         dict(robot=robot, settle_time=SETTLE, payload=0.3, **kind),
                         params=lambda ctrl: {"controller": ctrl.describe(), "plant": plant.describe()},
                         simulation=dict(on_divergence="return"), model=arm)
                 for label, (make, kind) in ctrls.items()]
        for label, done in zip(ctrls, run_specs(specs, out)):
            runs.append(done.entry)
            shown[f"{robot}, {label}"] = done.result
        plot_tracking_errors({k: v for k, v in shown.items() if k.startswith(robot)}, out / f"{robot}_errors.png",
                             title=f"{robot} in MuJoCo: errors (dashed: suction certificate)")
    by = {r["name"]: r for r in runs}
    claims = {
        "our_rk4_plant_matches_mujoco_rk4_to_1e-9": every(
            (compare(v, "<", 1e-9, what=f"{k}: max |q - q_mujoco| (rad)") for k, v in checks.items()),
            what="bundled models"),
        "suction_zero_certificate_violations": every(
            (fact(by[f"{r} | suction"]["bound_violations"] == 0 and not by[f"{r} | suction"]["diverged"],
                  f"{r}: {by[f'{r} | suction']['bound_violations']} violations") for r in ("panda", "ur5")),
            what="arms"),
        "suction_beats_computed_torque": every(
            (compare(max(by[f"{r} | suction"]["max_error"]), "<", max(by[f"{r} | computed torque"]["max_error"]),
                     what=f"{r}: suction vs computed torque max |e| (rad)") for r in ("panda",
                                                                                      "ur5")), what="arms"),
    }
    return write_summary(out, "mujoco-validation", runs, claims, fields=dict(run_name_parts=["robot",
                                                                                             "controller"],
                         cross_check_max_abs_q_difference=checks,
                         figures=["panda_errors.png", "ur5_errors.png"]))
