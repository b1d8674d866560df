"""Robot models: rigid-body dynamics from Pinocchio, loaders, perturbed plants."""

from .loaders import BUNDLED, bundled_path, from_mjcf, from_urdf, load
from .perturbation import Perturbation, check_physical, physical_violations
from .robot import RobotModel, file_torque_limits

__all__ = [
    "BUNDLED",
    "Perturbation",
    "RobotModel",
    "file_torque_limits",
    "bundled_path",
    "check_physical",
    "from_mjcf",
    "from_urdf",
    "load",
    "physical_violations",
]
