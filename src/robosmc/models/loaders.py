"""Loading robot descriptions: URDF and MJCF files, and the bundled models.

Bundled models (``robosmc.models.load(name)``), shipped as package data and
written by ``tools/make_models.py`` (sources cited there and in each file):

- ``planar2``: a 2-link arm in a vertical plane;
- ``lkc3``: the Lee-Kwon-Choi 3-DOF direct-drive arm (docs/theory.md §4);
- ``puma560``: PUMA 560 with reflected motor inertia and friction (geared);
- ``puma560_dd``: PUMA 560 link dynamics only (direct drive).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pinocchio as pin

from ..errors import ModelError
from .robot import RobotModel

BUNDLED: dict[str, str] = {
    "planar2": "planar2.urdf",
    "lkc3": "lkc3.urdf",
    "puma560": "puma560.xml",
    "puma560_dd": "puma560_dd.urdf",
}


def _build(path: str | Path, kind: str, builder, name: str | None, tip_frame: str | None,
           armature: bool = True) -> RobotModel:
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{kind} file {str(p)!r} does not exist or is not a file")
    try:
        model = builder(str(p))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"cannot parse {kind} file {str(p)!r}: {exc}") from exc
    if not armature:  # what the controller is told: a model without the rotor inertias of the file
        model.armature = model.armature * 0.0
    return RobotModel(model, name=name or p.stem, tip_frame=tip_frame)


def from_urdf(path: str | Path, *, name: str | None = None, tip_frame: str | None = None) -> RobotModel:
    """Load a fixed-base manipulator from a URDF file.

    Parameters
    ----------
    path : str or Path
        The URDF file. Joint ``<dynamics damping friction>`` become
        :attr:`RobotModel.viscous_friction` and ``coulomb_friction``.
    name : str, optional
        Label for results (default: the file stem).
    tip_frame : str, optional
        Frame that carries a payload (default ``"tool"`` or the last frame).

    Raises
    ------
    ModelError
        If the file is missing, cannot be parsed, or has unsupported joints.
    """
    return _build(path, "URDF", pin.buildModelFromUrdf, name, tip_frame)


def from_mjcf(path: str | Path, *, name: str | None = None, tip_frame: str | None = None,
              armature: bool = True) -> RobotModel:
    """Load a fixed-base manipulator from a MuJoCo MJCF file.

    Joint ``armature`` enters the mass matrix; ``damping`` and
    ``frictionloss`` become the model's viscous and Coulomb friction (data
    for the plant; never in the model's dynamics). ``armature=False`` drops
    the rotor inertias, as a controller's model often does: the mismatch is
    then real, and can be declared (``ModelUncertainty.links(...,
    armature_range=...)``). A ``<freejoint>`` (floating base) is rejected.

    Parameters
    ----------
    path : str or Path
        The MJCF file.
    name : str or None
        A label; default the file's stem.
    tip_frame : str or None
        The frame that carries a payload.
    armature : bool
        Keep the file's joint armature in the model (what the controller is told).

    Raises
    ------
    ModelError
        If the file is missing, cannot be parsed, or has unsupported joints.
    """
    return _build(path, "MJCF", pin.buildModelFromMJCF, name, tip_frame, armature)


def bundled_path(name: str) -> Path:
    """Path of a bundled description file.

    Parameters
    ----------
    name : str
        A bundled model's name (``planar2``, ``lkc3``, ``puma560``, ``puma560_dd``).
    """
    if name not in BUNDLED:
        raise ModelError(f"unknown model name {name!r}; bundled models are {sorted(BUNDLED)}")
    return Path(str(resources.files("robosmc.models") / "data" / BUNDLED[name]))


def load(name: str) -> RobotModel:
    """Load a bundled model by name (``planar2``, ``lkc3``, ``puma560``, ``puma560_dd``).

    Parameters
    ----------
    name : str
        A bundled model's name.

    Examples
    --------
    >>> from robosmc.models import load
    >>> load("puma560_dd").n
    6
    """
    path = bundled_path(name)
    loader = from_mjcf if path.suffix == ".xml" else from_urdf
    return loader(path, name=name)
