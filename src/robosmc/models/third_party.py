"""Robot descriptions we did not write, from packages on PyPI (optional).

``example-robot-data`` (``pip install robosmc[robots]``) ships the URDFs of
the Franka Panda (Apache-2.0) and Universal Robots arms among others; every
fixed-base arm it ships is listed in :data:`ROBOTS` (its legged, mobile and
humanoid robots, the two-armed Baxter and the unactuated double pendulum,
whose file gives its joints no torque, are not; the Talos left arm is, as
its loader ``talos_arm`` gives it: fixed base, with the SRDF's rotor
inertias as armature, :data:`ROTORS`). For
dynamics only, :func:`example_robot` writes a copy of the URDF without its
visual and collision geometry (whose mesh paths are ``package://`` URIs
neither Pinocchio's model builder nor MuJoCo needs or can resolve here),
with the listed joints turned fixed (the Panda's fingers) and continuous
joints turned revolute within their ±2π (the Kinova's: one angle per joint,
the same dynamics), and loads it.
Both engines then read the same file (MuJoCo given the armature of an arm
of :data:`ROTORS`, which no URDF holds).
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

from ..errors import ModelError
from .loaders import continuous_as_revolute, from_urdf
from .robot import RobotModel

ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2"), "panda_link7"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", (), "wrist_3_link"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", (), "wrist_3_link"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", (), "link7"),
    "z1": ("z1_description/urdf/z1.urdf", ("jointGripper",), "link06"),
    "kinova": ("kinova_description/robots/kinova.urdf", (), "j2s6s200_link_6"),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", (), "wrist_3_link"),
    "so100": ("so_arm_description/urdf/so100.urdf", ("gripper",), "jaw"),
    "so101": ("so_arm_description/urdf/so101.urdf", ("gripper",), "gripper_link"),
    "finger_edu": ("finger_edu_description/robots/finger_edu.urdf", (), "finger_tip_link"),
    "asr_twodof": ("asr_twodof_description/urdf/TwoDofs.urdf", (), "Tip"),
    "talos_arm": ("talos_data/robots/talos_left_arm.urdf", ("gripper_left_joint",), "arm_left_7_link"),
}
#: the arms whose ``example-robot-data`` loader reads rotor parameters from an SRDF (``has_rotor_parameters``):
#: each joint's armature, rotor inertia x gear ratio² (Talos: 1e-5 kg·m² x 100² = 0.1 kg·m²), is part of the
#: arm as that loader gives it. A URDF cannot hold it, so a MuJoCo plant of the copy is given it
#: (``MujocoPlant(path, armature=model.armature)``)
ROTORS = {"talos_arm": "talos_data/srdf/talos.srdf"}
#: a pose of each arm inside its joint ranges and away from its singularities (rad): where a test motion starts
HOME = {"panda": [0.0, -0.9, 0.0, -2.3, 0.0, 1.6, 0.8], "ur5": [0.0, -1.2, 1.2, -1.5, -1.5, 0.0],
        "ur10": [0.0, -1.2, 1.2, -1.5, -1.5, 0.0], "xarm7": [0.0, -0.5, 0.0, 1.0, 0.0, 1.2, 0.0],
        "z1": [0.0, 1.0, -1.2, 0.0, 0.3, 0.0],
        "kinova": [0.0, 2.9, 1.3, 4.2, 1.4, 0.0],  # the Jaco 2's "home" pose
        "ur3": [0.0, -1.2, 1.2, -1.5, -1.5, 0.0], "so100": [0.0, 1.5, -1.5, 0.5, 0.0],
        "so101": [0.0, 0.3, -0.3, 0.3, 0.0], "finger_edu": [0.0, 0.5, -1.0], "asr_twodof": [0.3, 0.6],
        "talos_arm": [0.3, 0.2, -0.8, 0.0, 0.3, 0.0]}


def _installed(rel: str) -> Path:
    """The path of a file of the installed ``example-robot-data`` (``rel`` under its ``robots``)."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise ModelError("example-robot-data is not installed: pip install 'robosmc[robots]'") from exc
    src = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{rel}")))
    if not src.is_file():
        raise ModelError(f"{src} is missing from the example-robot-data installation")
    return src


def example_robot_rotors(name: str) -> Path | None:
    """The SRDF whose rotor parameters give an arm's armature (:data:`ROTORS`), else ``None``."""
    return _installed(ROTORS[name]) if name in ROTORS else None


def example_robot_path(name: str, out_dir: str | Path | None = None) -> Path:
    """A dynamics-only copy of an ``example-robot-data`` URDF; returns its path. An arm of :data:`ROTORS` has
    an armature the copy cannot hold: load it with :func:`example_robot`."""
    if name not in ROBOTS:
        raise ModelError(f"unknown example robot {name!r}; available: {sorted(ROBOTS)}")
    rel, lock, _ = ROBOTS[name]
    src = _installed(rel)
    tree = ET.parse(src)
    root = tree.getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for joint in root.iter("joint"):
        if joint.get("name") in lock:
            joint.set("type", "fixed")
    continuous_as_revolute(root)  # one angle per joint, as every controller here expects (nq = nv)
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="robosmc-"))
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}_dynamics.urdf"
    tree.write(path)
    return path


def example_robot(name: str, out_dir: str | Path | None = None, *,
                  tip_frame: str | None = None) -> tuple[RobotModel, Path]:
    """The robot (with its rotors' armature, :data:`ROTORS`) and the path of the URDF it was loaded from (for
    MuJoCo to load too, given ``armature=model.armature``); ``tip_frame`` defaults to the arm's last link."""
    path = example_robot_path(name, out_dir)
    return from_urdf(path, name=name, tip_frame=tip_frame or ROBOTS[name][2],
                     rotors=example_robot_rotors(name)), path
