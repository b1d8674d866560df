"""Loading robot descriptions: URDF and MJCF files, and the bundled models.

Bundled models (``robosmc.models.load(name)``), shipped as package data and
written by ``tools/make_models.py`` (sources cited there and in each file):

- ``planar2``: a 2-link arm in a vertical plane;
- ``lkc3``: the Lee-Kwon-Choi 3-DOF direct-drive arm (docs/theory.md §4);
- ``puma560``: PUMA 560 with reflected motor inertia and friction (geared);
- ``puma560_dd``: PUMA 560 link dynamics only (direct drive).
"""

from __future__ import annotations

import math
import os
import re
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .robot import RobotModel

BUNDLED: dict[str, str] = {
    "planar2": "planar2.urdf",
    "lkc3": "lkc3.urdf",
    "puma560": "puma560.xml",
    "puma560_dd": "puma560_dd.urdf",
}


def _body_name(m: pin.Model, j: int) -> str:
    """The name of the body joint ``j`` moves (its first BODY frame), else the joint's name."""
    for f in m.frames:
        if f.parentJoint == j and f.type == pin.FrameType.BODY:
            return f.name
    return m.names[j]


def check_bodies(model: RobotModel) -> None:
    """Refuse a loaded model whose bodies are not physical, naming the body (:class:`ModelError`).

    A body's mass must be finite and ``>= 0`` (zero is accepted: published
    tables give it to a body whose mass never enters the dynamics, the
    PUMA 560's link 1); a body has a finite centre of mass and a
    symmetric, positive semidefinite inertia whose principal moments obey
    the triangle inequality (:func:`~robosmc.models.perturbation.physical_violations`);
    and every joint must move some inertia (a positive-definite mass matrix).

    Parameters
    ----------
    model : RobotModel
        The model as loaded (or drawn).
    """
    from .perturbation import physical_violations

    m = model.pin_model
    inconsistent = physical_violations(model)
    for j in range(1, m.njoints):
        I, body = m.inertias[j], _body_name(m, j)
        where = f"model {model.name!r}, body {body!r} (joint {m.names[j]!r})"
        mass, c, Ic = float(I.mass), np.array(I.lever), np.array(I.inertia)
        if not (np.isfinite(mass) and mass >= 0):
            raise ModelError(f"{where}: mass {mass} kg, expected a finite value >= 0")
        if not (np.isfinite(c).all() and np.isfinite(Ic).all()):
            raise ModelError(f"{where}: centre of mass or inertia not finite")
        if mass > 0 and m.names[j] in inconsistent:  # a massless body claims no physical inertia
            raise ModelError(f"{where}: {inconsistent[m.names[j]]} (as published? load it with "
                             f"check_physical=False, scenario key robot.check_physical = false)")
    M = model.mass_matrix(pin.neutral(m))
    if not np.all(np.isfinite(M)):
        raise ModelError(f"model {model.name!r}: its mass matrix at the neutral pose is not finite (a body's "
                         f"mass, inertia or distance from its joint too large for floating point)")
    scale = max(np.abs(M).max(), 1e-300)
    if not np.linalg.eigvalsh(M / scale).min() > 1e-12:  # scaled: entries near 1e308 would overflow
        j = int(np.argmin(np.diag(M))) + 1
        raise ModelError(f"model {model.name!r}, body {_body_name(m, j)!r} (joint {m.names[j]!r}): the "
                         f"joint moves "
                         f"no mass or inertia (a singular mass matrix; did the file's <inertial> parse?)")


#: the farthest a joint sits from its parent joint (m): 10 km, beyond any robot; a parser's garbage is farther
MAX_OFFSET = 1e4


def check_joints(model: RobotModel) -> None:
    """Refuse a loaded model whose joints' numbers cannot be a robot's, naming the joint (:class:`ModelError`):
    a placement not finite or beyond :data:`MAX_OFFSET`, a position range whose lower end is above its upper one
    (every position would be outside it), or a damping, friction or armature that is negative or not finite (a
    negative damping puts energy in; the controller would compensate it as friction).

    Parameters
    ----------
    model : RobotModel
        The model as loaded.
    """
    m = model.pin_model
    lo, hi = np.array(m.lowerPositionLimit, dtype=float), np.array(m.upperPositionLimit, dtype=float)
    per_v = {"damping": (model.viscous_friction, "N·m·s/rad"), "friction": (model.coulomb_friction, "N·m"),
             "armature": (model.armature, "kg·m²")}
    for j in range(1, m.njoints):
        qs, vs = slice(m.idx_qs[j], m.idx_qs[j] + m.nqs[j]), slice(m.idx_vs[j], m.idx_vs[j] + m.nvs[j])
        where = f"model {model.name!r}, joint {m.names[j]!r}"
        offset = np.array(m.jointPlacements[j].homogeneous)
        if not (np.all(np.isfinite(offset)) and np.abs(offset[:3, 3]).max() <= MAX_OFFSET):
            raise ModelError(f"{where}: its placement in its parent body, {offset[:3, 3].tolist()} m, is not a "
                             f"robot's (finite, within {MAX_OFFSET:g} m): the file's origin or pos of that "
                             f"joint's body, as the parser read it")
        if np.any(lo[qs] > hi[qs]):
            raise ModelError(f"{where}: its position range has lower {lo[qs].tolist()} above upper "
                             f"{hi[qs].tolist()} (swapped in the file? give lower <= upper)")
        for key, (values, unit) in per_v.items():
            v = values[vs]
            if not (np.all(np.isfinite(v)) and np.all(v >= 0)):
                raise ModelError(f"{where}: {key} {v.tolist()} {unit}, expected finite values >= 0")


def _existing(path: str | Path, kind: str) -> Path:
    """``path`` as a ``Path``, or the :class:`ModelError` that says why it is not a file to read."""
    p = Path(path)
    try:
        found = p.is_file()
    except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL byte in it
        raise ModelError(f"{kind} file {str(p)[:200]!r} cannot be opened: {getattr(exc, 'strerror', None) or exc} "
                         f"(give the path of an existing file)") from None
    if not found:
        raise ModelError(f"{kind} file {str(p)[:200]!r} does not exist or is not a file")
    return p


def _build(path: str | Path, kind: str, builder, name: str | None, tip_frame: str | None,
           armature: bool = True, check_physical: bool = True, rotors: str | Path | None = None) -> RobotModel:
    p = _existing(path, kind)
    srdf = None if rotors is None else _existing(rotors, "SRDF")
    with _parser_output() as printed:  # the parser's own complaints (its C++ side prints them)
        try:
            model = builder(str(p))
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"cannot parse {kind} file {str(p)!r}: {' '.join(str(exc).split())}") from exc
        if srdf is not None:
            _rotor_armature(model, srdf)
    said = " ".join("".join(printed).split())  # one line: a refusal is one line on the command line
    dropped = [b for b in re.findall(r"Could not parse inertial element for Link \[([^\]]*)\]", said)
               if model.existFrame(b) and model.frames[model.getFrameId(b)].parentJoint > 0]
    if dropped:  # urdfdom leaves such a link massless and goes on: the model would be another robot
        raise ModelError(f"cannot parse {kind} file {str(p)!r}: the <inertial> of moving link"
                         f"{'s' if len(dropped) > 1 else ''} {', '.join(dropped)} could not be read, so it would "
                         f"load massless (the parser said: {said})")
    if not armature:  # what the controller is told: a model without the rotor inertias of the file
        model.armature = model.armature * 0.0
    out = RobotModel(model, name=name or p.stem, tip_frame=tip_frame)
    check_joints(out)
    bundled = p.resolve().parent == Path(str(resources.files("robosmc.models") / "data")).resolve()
    if check_physical and not bundled:  # the bundled PUMA 560 files keep the published (inconsistent) tables
        try:
            check_bodies(out)
        except ModelError as exc:
            raise ModelError(f"{exc} (the parser said: {said})" if said else str(exc)) from None
    if said:
        warnings.warn(f"{kind} parser on {p.name}: {said}", stacklevel=3)
    return out


def _rotor_armature(model: pin.Model, srdf: Path) -> None:
    """Each joint's armature from an SRDF's ``<rotor_params>``: the rotor inertia times the gear ratio squared
    (the inertia the rotor adds on the joint's side), as ``example-robot-data``'s loaders set it; in place."""
    try:
        pin.loadRotorParameters(model, str(srdf), False)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"cannot read the rotor parameters of SRDF file {str(srdf)!r}: {exc}") from exc
    inertia, ratio = np.array(model.rotorInertia, dtype=float), np.array(model.rotorGearRatio, dtype=float)
    if not np.any(inertia):
        raise ModelError(f"SRDF file {str(srdf)!r} gives none of the model's joints a rotor inertia "
                         f"(<rotor_params><joint name=... mass=... gear_ratio=...>); its joints: "
                         f"{', '.join(model.names[1:])}")
    missing = [model.names[j] for j in range(1, model.njoints)
               if model.joints[j].nv and not np.any(inertia[model.idx_vs[j]:model.idx_vs[j] + model.joints[j].nv])]
    if missing:  # said, not assumed: such a joint is loaded without a rotor
        warnings.warn(f"SRDF file {srdf.name}: no rotor inertia for joint{'s' if len(missing) > 1 else ''} "
                      f"{', '.join(missing)}: loaded with armature 0 there", stacklevel=4)
    model.armature = inertia * ratio ** 2


@contextmanager
def _parser_output():
    """Collect what a C++ parser writes to the process's stderr while the block runs: the yielded list holds it
    on exit, in full (the command line shows it on one line, or as printed with ``--verbose``)."""
    out: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace").strip()[:4000])


def continuous_as_revolute(root) -> int:
    """Turn every ``continuous`` joint of a parsed URDF (an ``ElementTree`` root) into a ``revolute`` one within
    ±2π, in place (one angle per joint, as every controller here expects: ``nq = nv``; the same dynamics);
    return how many."""
    count = 0
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            count += 1
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
            for side, value in (("lower", -2 * math.pi), ("upper", 2 * math.pi)):
                limit.set(side, limit.get(side, repr(value)))
    return count


def from_urdf(path: str | Path, *, name: str | None = None, tip_frame: str | None = None,
              check_physical: bool = True, continuous: str = "refuse",
              rotors: str | Path | None = None) -> RobotModel:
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
    check_physical : bool
        Refuse bodies that are not physical (:func:`check_bodies`); ``False``
        loads a published table as it is. The bundled files are not checked:
        they keep the PUMA 560's published tables.
    continuous : {"refuse", "revolute"}
        A ``continuous`` (unbounded) joint has two configuration coordinates
        in Pinocchio (``nq != nv``), which no controller here takes:
        ``"refuse"`` says so, ``"revolute"`` loads it as a revolute joint
        within ±2π (:func:`continuous_as_revolute`, on a copy of the file).
    rotors : str or Path, optional
        An SRDF file whose ``<rotor_params>`` give joints a rotor inertia
        and a gear ratio (a URDF has no armature): each such joint's
        armature is then the inertia times the ratio squared, as
        ``example-robot-data``'s loaders set it (Pinocchio's
        ``loadRotorParameters``). A MuJoCo plant of the same URDF must be
        given it (``MujocoPlant(path, armature=model.armature)``).

    Raises
    ------
    ModelError
        If the file is missing, cannot be parsed, has unsupported joints, or a body that is not physical.
    """
    if continuous not in ("refuse", "revolute"):
        raise ModelError(f"continuous must be 'refuse' or 'revolute', got {continuous!r}")
    if continuous == "revolute":
        p = _existing(path, "URDF")
        try:
            tree = ET.parse(p)
        except ET.ParseError as exc:
            raise ModelError(f"cannot parse URDF file {str(p)!r}: {exc}") from exc
        if continuous_as_revolute(tree.getroot()):
            copy = Path(tempfile.mkdtemp(prefix="robosmc-")) / p.name
            tree.write(copy)
            return _build(copy, "URDF", pin.buildModelFromUrdf, name or p.stem, tip_frame,
                          check_physical=check_physical, rotors=rotors)
    return _build(path, "URDF", pin.buildModelFromUrdf, name, tip_frame, check_physical=check_physical,
                  rotors=rotors)


def from_mjcf(path: str | Path, *, name: str | None = None, tip_frame: str | None = None,
              armature: bool = True, check_physical: bool = True) -> RobotModel:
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
    check_physical : bool
        Refuse bodies that are not physical (:func:`check_bodies`).

    Raises
    ------
    ModelError
        If the file is missing, cannot be parsed, has unsupported joints, or a body that is not physical.
    """
    _mujoco_reads(path)
    return _build(path, "MJCF", pin.buildModelFromMJCF, name, tip_frame, armature, check_physical)


def _mujoco_reads(path: str | Path) -> None:
    """Where MuJoCo is installed, its own parser reads the file first (``MjSpec.from_file``: the XML and its
    numbers, no meshes loaded): Pinocchio's reader takes ``pos="1 2"`` with a number missing and fills it with
    whatever was in memory; MuJoCo's refuses it, and so does this (:class:`ModelError`, MuJoCo's words)."""
    try:
        import mujoco
    except ImportError:
        return
    p = _existing(path, "MJCF")
    try:
        mujoco.MjSpec.from_file(str(p))
    except ValueError as exc:
        said = " ".join(str(exc).split())
        raise ModelError(f"cannot parse MJCF file {str(p)!r}: MuJoCo's parser says: {said}") from None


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


def load(name: str, *, tip_frame: str | None = None) -> RobotModel:
    """Load a bundled model by name (``planar2``, ``lkc3``, ``puma560``, ``puma560_dd``).

    Parameters
    ----------
    name : str
        A bundled model's name.
    tip_frame : str or None
        The frame that carries a payload (default: the model's own).

    Examples
    --------
    >>> from robosmc.models import load
    >>> load("puma560_dd").n
    6
    """
    path = bundled_path(name)
    loader = from_mjcf if path.suffix == ".xml" else from_urdf
    return loader(path, name=name, tip_frame=tip_frame)
