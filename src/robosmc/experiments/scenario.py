"""Scenario files: one TOML file describes a robot, a plant, a trajectory and controllers.

Everything is validated on load, before anything runs: an unknown key, a
wrong type or an out-of-range value gives one :class:`ScenarioError` with
the key's path, e.g. ``controllers[1].bandwidth: must be >= 0.001, got -3``.
The checks are :mod:`robosmc.experiments.schema`'s; every key that is a
constructor argument takes its default from that constructor's signature
(never restated here); :func:`json_schema` (``robosmc schema``) publishes
the same rules as JSON Schema. :func:`robosmc.experiments.build.build`
turns a validated scenario into objects.

The sections: ``name``, ``duration`` (s), ``seed``, ``settle_time``;
``[robot]`` (exactly one of ``model``, ``urdf``, ``mjcf``; ``tip_frame``);
``[trajectory]`` (``kind`` = lkc, quintic, cycloidal, sinusoid, sequence, and
its keys); ``[plant]`` (engine, perturbation or seeded random draw, payload,
friction, torque limits, lag, delay, structural modes, disturbance, noise);
``[simulation]``; ``[outputs]``; one or more ``[[controllers]]`` (``kind`` =
pd, computed-torque, suction, adaptive and super-twisting, each of these three
with its ``[controllers.uncertainty]``, lkc).
Every key with its type, range and default: ``robosmc schema`` (or
:data:`SCENARIO` here); complete files: ``examples/*.toml``.
"""

from __future__ import annotations

import json
from pathlib import Path

import tomli_w

from ..controllers import (PD, AdaptiveSliding, ComputedTorque, EstimatingSuction, LKCController,
                           SuctionController,
                           SuperTwisting)
from ..controllers.suction import GAINS, SCALINGS, SURFACES
from ..design import METHODS
from ..models import BUNDLED
from ..models.third_party import ROBOTS as EXAMPLE_ROBOTS
from ..simulation import MujocoPlant, Plant, StructuralMode, simulate
from ..trajectories import Sequence
from ..uncertainty import ModelUncertainty
from .budget import cross_checks
from .schema import (BOOLEAN, COUNT, FILE_PATH, NONNEG, NUMBER, POINT, POSITIVE, REQUIRED, STRING, ArrayOf, Check,
                     Choice, Gain,
                     Key, Num, Rows, ScenarioError, Table, Vector, from_signature, read_toml)

__all__ = ["SCENARIO", "ScenarioError", "json_schema", "load_scenario", "save_scenario", "validate"]

# ----- the sections; a key that is a constructor argument takes its default from the constructor ----------
# : A factor on a model parameter: above 100 the true robot is another machine (and its inertias overflow near
# 1e308)
FACTORS = {k: Key(Vector(Num(0.0, True, hi=100.0)), 1.0) for k in ("mass", "com", "inertia", "length")}
BOUNDS = {**{k: Key(NONNEG, 0.0) for k in ("mass", "com", "inertia", "length", "links", "armature")},
          "payload": Key(ArrayOf(NONNEG, 2), [0.0, 0.0]), "seed": Key(COUNT, 0)}
# the keys of one kind only are unset by default (that kind's own default, build_uncertainty) and refused with the
# other kind (budget.cross_checks)
UNCERTAINTY_KEYS = {
    "kind": Key(Choice(("links", "intervals")), "links", "ModelUncertainty.links or .intervals"),
    "mass": Key(Vector(NONNEG), None, "kind = \"intervals\" only: each link's mass, relative half-width "
                                      "(default 0.1)"),
    "com": Key(Vector(NONNEG), None, "kind = \"intervals\" only: each link's centre of mass, m (default 0)"),
    **from_signature(ModelUncertainty.links, {
        "inertia": Vector(NONNEG), "payload": NONNEG, "payload_offset": POINT,
        "viscous": Vector(NONNEG), "coulomb": Vector(NONNEG),
        "disturbance": Vector(NONNEG), "file_friction": BOOLEAN, "friction_margin": NONNEG}),
    "armature": Key(NONNEG, None, "kind = \"links\" only: the rotor inertia's relative half-width (default 0)"),
    "armature_range": Key(Vector(NONNEG), None, "kind = \"links\" only: rotor inertia absent from the file, "
                                                "kg·m² (default 0)"),
}
#: λ (rad/s): below 1e-3 is a time constant of over 15 minutes, above 1e6 beyond any sampling this runs at
BANDWIDTH = Num(1e-3, hi=1e6)
#: A motion's duration (s): below 1 µs no controller here samples it, above 1e9 s (30 years) its square overflows
MOTION_TIME = Num(1e-6, hi=1e9)
#: Noise standard deviations (rad, rad/s): beyond 1e3 nothing is measured
NOISE = Num(0.0, hi=1e3)
COMMON = {"kind": Key(STRING, REQUIRED), "name": Key(STRING, "", "label (default: kind and position)")}
# : ``[controllers.estimation]`` of a suction controller: :class:`~robosmc.controllers.EstimatingSuction`'s
# own arguments
ESTIMATION_KEYS = from_signature(EstimatingSuction, {
    "acceleration_max": Vector(POSITIVE), "discretisation": Vector(NONNEG), "shrink": Num(0.0, True, hi=1.0),
    "redesign_period": POSITIVE, "events": ArrayOf(NONNEG), "reopen": STRING},
    help={"acceleration_max": "rad/s^2: bound on |qdd| inside a sampling interval",
          "events": "s: times a payload is picked up or released (on the tick grid)"})

CONTROLLER_KEYS = {
    "pd": {**COMMON, **from_signature(PD, {"bandwidth": BANDWIDTH, "period": POSITIVE,
                                           "gravity_compensation": BOOLEAN})},
    "computed-torque": {**COMMON, **from_signature(ComputedTorque, {
        "bandwidth": BANDWIDTH, "period": POSITIVE, "integral": BOOLEAN, "Kv": Gain(), "Kp": Gain(),
        "Ki": Gain()}),
        "file_friction": Key(BOOLEAN, False, "compensate the robot file's friction (the model's, as known)")},
    "suction": {**COMMON, **from_signature(SuctionController, {
        "bandwidth": Vector(BANDWIDTH), "period": POSITIVE, "surface": Choice(SURFACES), "gains": Choice(GAINS),
        "bounds": Choice(METHODS), "balance": Choice(("static", "dynamic")), "eta": Vector(POSITIVE),
        "scaling": Choice(SCALINGS), "structure": ArrayOf(ArrayOf(COUNT)), "structural_frequency": POSITIVE,
        "sampling_delay": NONNEG, "vacuous_tolerance": POSITIVE}),
        "uncertainty": Key(Table(UNCERTAINTY_KEYS), {}, "the declared uncertainty set"),
        "estimation": Key(Table(ESTIMATION_KEYS), None, "estimate the declared set on line (set-membership) and "
                                                        "redesign on it: docs/theory.md 5.3"),
        "on_refusal": Key(Choice(("skip", "uncertified")), "skip",
                          "a refused declaration: left out (its refusal reported), or also run uncertified for "
                          "comparison: designed for the largest certifiable declaration, no certificate stated")},
    "adaptive": {**COMMON, **from_signature(AdaptiveSliding, {
        "bandwidth": Vector(BANDWIDTH), "period": POSITIVE, "adaptation_rate": POSITIVE, "dead_zone": NONNEG,
        "samples": Num(2, integer=True)}),
        "uncertainty": Key(Table(UNCERTAINTY_KEYS), {}, "the declared set the estimate stays in")},
    "super-twisting": {**COMMON, **from_signature(SuperTwisting, {
        "bandwidth": Vector(BANDWIDTH), "period": POSITIVE, "L": Vector(NONNEG), "k1": Vector(NONNEG),
        "k2": Vector(NONNEG)}),
        "uncertainty": Key(Table(UNCERTAINTY_KEYS), {}, "the declared set L is estimated over")},
    "lkc": {**COMMON, **from_signature(LKCController, {
        "fast_period": POSITIVE, "slow_period": POSITIVE, "Kv": Gain(), "Kp": Gain(), "ks": POSITIVE,
        "ko": NONNEG, "Delta": POSITIVE, "gamma": POSITIVE, "precompute": BOOLEAN})},
}


class ControllerEntry(Check):
    """A ``[[controllers]]`` table, checked against its kind's keys."""

    def __call__(self, path, v):
        if not isinstance(v, dict):
            raise ScenarioError(f"{path}: must be a table, got {v!r}")
        kind = v.get("kind")
        if not isinstance(kind, str) or kind not in CONTROLLER_KEYS:
            raise ScenarioError(f"{path}.kind: must be one of {sorted(CONTROLLER_KEYS)}, got {kind!r}")
        out = Table(CONTROLLER_KEYS[kind])(path, v)
        if kind == "computed-torque" and (out["bandwidth"] is None) == (out["Kv"] is None or out["Kp"] is None):
            raise ScenarioError(f"{path}: give either bandwidth or both Kv and Kp")
        return out

    def schema(self):
        kinds = []
        for kind, keys in CONTROLLER_KEYS.items():
            s = Table(keys).schema()
            s["properties"]["kind"] = {"const": kind}
            kinds.append(s)
        return {"oneOf": kinds}


#: where a ``[robot]`` table takes its robot from: exactly one
ROBOT_SOURCES = ("model", "example", "urdf", "mjcf")


class RobotEntry(Check):
    """The ``[robot]`` table: exactly one of model, example, urdf, mjcf."""

    keys = {"model": Key(Choice(tuple(sorted(BUNDLED))), None, "a bundled model"),
            "example": Key(Choice(tuple(sorted(EXAMPLE_ROBOTS))), None,
                           "an arm of example-robot-data by name (pip install -e '.[robots]')"),
            "urdf": Key(FILE_PATH, None, "a URDF file, relative to the scenario file"),
            "mjcf": Key(FILE_PATH, None, "an MJCF file, relative to the scenario file"),
            "tip_frame": Key(STRING, None, "the frame that carries a payload"),
            "continuous": Key(Choice(("refuse", "revolute")), "refuse",
                              "a URDF's continuous joints: refused, or loaded as revolute within ±2π"),
            "check_physical": Key(BOOLEAN, True, "refuse a file whose bodies are not physical (false: load a "
                                                 "published table as it is)")}

    def __call__(self, path, v):
        if isinstance(v, dict) and isinstance(v.get("model"), str) and v["model"] not in BUNDLED:
            raise ScenarioError(f"{path}.model: must be one of {sorted(BUNDLED)}, got {v['model']!r}")
        out = Table(self.keys)(path, v)
        given = [k for k in ROBOT_SOURCES if out[k] is not None]
        if len(given) != 1:
            raise ScenarioError(f"{path}: give exactly one of {', '.join(ROBOT_SOURCES)} (got {given or 'none'})")
        return out

    def schema(self):
        s = Table(self.keys).schema()
        s["oneOf"] = [{"required": [k]} for k in ROBOT_SOURCES]
        return s


TRAJECTORY_KEYS = {
    "kind": Key(Choice(("lkc", "quintic", "cycloidal", "sinusoid", "sequence")), REQUIRED),
    "start": Key(ArrayOf(NUMBER)), "end": Key(ArrayOf(NUMBER)), "duration": Key(MOTION_TIME),
    "offset": Key(ArrayOf(NUMBER)), "amplitude": Key(ArrayOf(NUMBER)),
    "frequency": Key(ArrayOf(NONNEG)), "phase": Key(ArrayOf(NUMBER)),
    "waypoints": Key(Rows(NUMBER)), "durations": Key(ArrayOf(MOTION_TIME)),
    **from_signature(Sequence, {"profile": Choice(("quintic", "cycloidal"))}),
    "check_limits": Key(BOOLEAN, True, "refuse a motion beyond the robot's position, velocity or torque limits "
                                       "before any run (robosmc.feasibility)"),
}
MODE = {"joint": Key(COUNT, REQUIRED, "1-based"), **{k: v for k, v in from_signature(StructuralMode, {
    "frequency": POSITIVE, "damping_ratio": NONNEG, "motor_inertia": POSITIVE}).items()}}
SINE = {"joint": Key(COUNT, REQUIRED, "1-based"), "amplitude": Key(NUMBER, REQUIRED, "N m"),
        "frequency": Key(NONNEG, REQUIRED, "Hz"), "phase": Key(NUMBER, 0.0, "rad")}
PLANT_KEYS = {
    "engine": Key(Choice(("pinocchio", "mujoco")), "pinocchio", "mujoco: the MuJoCo model file is the truth"),
    "mujoco_model": Key(FILE_PATH, None, "default: the robot's own file"),
    **from_signature(MujocoPlant, {"mujoco_integrator": Choice(("RK4", "implicitfast", "Euler")),
                                   "mujoco_timestep": POSITIVE, "armature": Vector(NONNEG),
                                   "damping": Vector(NONNEG)},
                     rename={"mujoco_integrator": "integrator", "mujoco_timestep": "timestep"}),
    "perturbation": Key(Table(FACTORS), {}, "factors on the model's parameters"),
    "random": Key(Table(BOUNDS), None, "seeded draw of the factors"),
    "payload": Key(NONNEG, 0.0, "kg at the tip, unknown to the controllers"),
    "payload_offset": Key(POINT, [0.0, 0.0, 0.0], "m, in the tip frame"),
    "file_friction": Key(BOOLEAN, True, "the robot file's friction in the plant, and viscous_friction / "
                                        "coulomb_friction on top of it; false: only those"),
    "file_limits": Key(BOOLEAN, True, "the robot file's torque limits, where torque_limits is not given"),
    **from_signature(Plant, {
        "viscous_friction": Vector(NONNEG), "coulomb_friction": Vector(NONNEG), "coulomb_velocity_scale": POSITIVE,
        "torque_limits": Vector(POSITIVE), "actuator_lag": NONNEG, "delay_samples": COUNT,
        "position_noise": Vector(NOISE), "velocity_noise": Vector(NOISE),
        "position_quantization": Vector(NONNEG), "initial_torque": Vector(NUMBER)}),
    "modes": Key(ArrayOf(Table(MODE)), [], "structural modes"),
    "disturbance": Key(ArrayOf(Table(SINE)), [], "sinusoidal torques"),
}
SIMULATION_KEYS = from_signature(simulate, {"substeps": Num(1, integer=True),
                                            "integrator": Choice(("rk4", "solve_ivp"))})
SCENARIO = Table({
    "name": Key(STRING, "scenario"), "duration": Key(POSITIVE, REQUIRED, "s"), "seed": Key(COUNT, 0),
    "settle_time": Key(NONNEG, 0.0, "s, metrics after the transient"),
    "robot": Key(RobotEntry(), REQUIRED), "trajectory": Key(Table(TRAJECTORY_KEYS), REQUIRED),
    "plant": Key(Table(PLANT_KEYS), {}), "simulation": Key(Table(SIMULATION_KEYS), {}),
    "controllers": Key(ArrayOf(ControllerEntry()), REQUIRED),
    "outputs": Key(Table({"figures": Key(BOOLEAN, True), "results": Key(BOOLEAN, True)}), {}),
})


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of scenario files: what :func:`validate` accepts.

    Examples
    --------
    >>> sorted(json_schema()["properties"])[:3]
    ['controllers', 'duration', 'name']
    """
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "robosmc scenario",
            **SCENARIO.schema()}


def json_schema_text() -> str:
    """:func:`json_schema` as indented JSON (``robosmc schema``)."""
    return json.dumps(json_schema(), indent=1)


# ----- load, save -------------------------------------------------------------------------
def validate(data: dict) -> dict:
    """A checked copy of a scenario dictionary with every default filled in.

    Keys set to ``None`` count as absent, so a validated scenario validates again unchanged.
    """
    out = SCENARIO("", _strip_none(data))
    if not out["controllers"]:
        raise ScenarioError("controllers: at least one controller is required")
    cross_checks(out)
    return out


def load_scenario(path: str | Path) -> dict:
    """Read and validate a TOML scenario; relative file paths (``robot.urdf``, ``robot.mjcf``,
    ``plant.mujoco_model``) are resolved against its folder."""
    p = Path(path)
    sc = validate(read_toml(p, "scenario file"))
    for section, k in (("robot", "urdf"), ("robot", "mjcf"), ("plant", "mujoco_model")):
        if sc[section][k] is not None and not Path(sc[section][k]).is_absolute():
            sc[section][k] = str((p.parent / sc[section][k]).resolve())
    return sc


TRAJECTORY_JOINT_KEYS = ("start", "end", "offset", "amplitude", "frequency", "phase")


def _joint_lengths(keys: dict, path: str, table: dict, n: int) -> None:
    """Every per-joint list of a validated table (a :class:`Vector` or :class:`Gain` key) has ``n`` entries."""
    for k, key in keys.items():
        v, p = table.get(k), f"{path}.{k}".lstrip(".")
        if isinstance(key.check, Table) and isinstance(v, dict):
            _joint_lengths(key.check.keys, p, v, n)
        elif isinstance(key.check, (Vector, Gain)) and isinstance(v, list):
            if len(v) != n or (v and isinstance(v[0], list) and len(v[0]) != n):
                shape = f"{len(v)} x {len(v[0])}" if v and isinstance(v[0], list) else f"{len(v)} entries"
                raise ScenarioError(f"{p}: has {shape}, the robot has {n} joints (give one value, or one "
                                    f"per joint)")


def check_joints(sc: dict, n: int) -> None:
    """The per-joint values of a validated scenario against the robot's ``n`` joints (one :class:`ScenarioError`
    naming the key), before anything is built."""
    _joint_lengths(PLANT_KEYS, "plant", sc["plant"], n)
    for i, c in enumerate(sc["controllers"]):
        _joint_lengths(CONTROLLER_KEYS[c["kind"]], f"controllers[{i}]", c, n)
    tr = sc["trajectory"]
    for k in TRAJECTORY_JOINT_KEYS:
        if tr[k] is not None and len(tr[k]) != n:
            raise ScenarioError(f"trajectory.{k}: has {len(tr[k])} entries, the robot has {n} joints")
    if tr["waypoints"] and len(tr["waypoints"][0]) != n:
        raise ScenarioError(f"trajectory.waypoints: points of {len(tr['waypoints'][0])} entries, the robot has "
                            f"{n} joints")
    given = tr["waypoints"] is not None and tr["durations"] is not None
    if given and len(tr["durations"]) != len(tr["waypoints"]) - 1:
        raise ScenarioError(f"trajectory.durations: {len(tr['durations'])} entries for {len(tr['waypoints'])} "
                            f"waypoints (one per segment: {len(tr['waypoints']) - 1})")


def _strip_none(x):
    if isinstance(x, dict):
        return {k: _strip_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [_strip_none(v) for v in x]
    return x


def save_scenario(scenario: dict, path: str | Path) -> Path:
    """Write a (validated) scenario as TOML; :func:`load_scenario` reads it back equal."""
    p = Path(path)
    p.write_text(tomli_w.dumps(_strip_none(scenario)))
    return p


