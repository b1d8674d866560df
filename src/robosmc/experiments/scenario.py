"""Scenario files: one TOML file describes a robot, a plant, a trajectory and controllers.

Everything is validated on load, before anything runs: an unknown key, a
wrong type or an out-of-range value gives one :class:`ScenarioError` with
the key's path, e.g. ``controllers[1].bandwidth: must be > 0, got -3``.
:func:`build` turns a validated scenario into objects; :func:`run_scenario`
simulates every controller on the same plant.

The format (every key, its default; ``examples/*.toml`` are complete files)::

    name = "my run"            # label
    duration = 2.0             # s, a whole number of the fastest period
    seed = 0                   # the run's random generator (noise, draws)
    settle_time = 0.2          # s, metrics "after the transient"

    [robot]                    # exactly one of:
    model = "lkc3"             # bundled: planar2, lkc3, puma560, puma560_dd
    # urdf = "arm.urdf"        # a path, relative to the scenario file
    # mjcf = "arm.xml"

    [trajectory]
    kind = "lkc"               # lkc | quintic | cycloidal | sinusoid | sequence
    # start, end (rad), duration (s)           for quintic / cycloidal
    # offset, amplitude, frequency, phase       for sinusoid (per joint)
    # waypoints, durations, profile             for sequence

    [plant]
    engine = "pinocchio"       # or "mujoco": the MuJoCo model file is the true robot
    # mujoco_model = "arm.xml" # default: the robot's own file (a bundled model's MuJoCo export)
    # mujoco_integrator = "RK4"; mujoco_timestep = 0.001; armature = 0.0; damping = 0.0 (overrides)
    perturbation = { mass = 1.0, com = 1.0, inertia = 1.0, length = 1.0 }   # factors
    # random = { mass = 0.1, com = 0.0, inertia = 0.1, length = 0.0, seed = 1 }  # bounds
    # random = { links = 0.2, seed = 1 }   # one factor per link for its mass and inertia together:
    #                                      # the set ModelUncertainty.links(model, 0.2) declares
    payload = 0.0              # kg at the tip, unknown to the controllers
    payload_offset = [0, 0, 0]
    viscous_friction = 0.0     # N m s/rad, scalar or per joint
    coulomb_friction = 0.0     # N m
    coulomb_velocity_scale = 0.01
    torque_limits = []         # N m; empty for none
    actuator_lag = 0.0         # s
    delay_samples = 0
    modes = []                 # [{ joint = 1, frequency = 10.0, damping_ratio = 0.05, motor_inertia = 0.01 }]
    disturbance = []           # [{ joint = 1, amplitude = 0.5, frequency = 1.0 }]  sinusoids, N m, Hz
    position_noise = 0.0       # rad
    velocity_noise = 0.0       # rad/s
    position_quantization = 0.0

    [simulation]
    substeps = 1
    integrator = "rk4"         # rk4 | solve_ivp

    [outputs]
    figures = true             # errors.png, torques.png
    results = true             # every run's arrays: DIR/results/<name>.npz + .json

    [[controllers]]            # one or more
    kind = "computed-torque"   # pd | computed-torque | suction | lkc
    # see CONTROLLER_KEYS for each kind's keys
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import tomli_w

from ..controllers import PD, ComputedTorque, LKCController, SuctionController
from ..errors import RobosmcError
from ..models import BUNDLED, Perturbation, RobotModel, from_mjcf, from_urdf, load
from ..simulation import Plant, StructuralMode
from ..trajectories import Cycloidal, Quintic, Sequence, Sinusoid, lkc_trajectory
from ..uncertainty import ModelUncertainty


class ScenarioError(RobosmcError, ValueError):
    """A scenario file is invalid; the message starts with the key's path."""


# ----- a small schema language ----------------------------------------------------------
def _num(path, v, *, lo=None, lo_open=False, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{path}: must be a number, got {v!r}")
    if integer and not float(v).is_integer():
        raise ScenarioError(f"{path}: must be a whole number, got {v!r}")
    v = int(v) if integer else float(v)
    if not np.isfinite(v):
        raise ScenarioError(f"{path}: must be finite, got {v!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ScenarioError(f"{path}: must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
    return v


def positive(path, v):
    """A number > 0."""
    return _num(path, v, lo=0.0, lo_open=True)


def nonneg(path, v):
    """A number >= 0."""
    return _num(path, v, lo=0.0)


def number(path, v):
    """A finite number."""
    return _num(path, v)


def count(path, v):
    """A whole number >= 0."""
    return _num(path, v, lo=0, integer=True)


def vector(check):
    """A scalar or a list of numbers, each checked."""
    def f(path, v):
        if isinstance(v, list):
            return [check(f"{path}[{i}]", x) for i, x in enumerate(v)]
        return check(path, v)
    return f


def matrix_or_vector(path, v):
    """A gain: a number, a list (a diagonal) or a list of lists (a matrix)."""
    if isinstance(v, list) and v and isinstance(v[0], list):
        return [[number(f"{path}[{i}][{j}]", x) for j, x in enumerate(row)] for i, row in enumerate(v)]
    return vector(number)(path, v)


def string(path, v):
    """A string."""
    if not isinstance(v, str):
        raise ScenarioError(f"{path}: must be a string, got {v!r}")
    return v


def boolean(path, v):
    """true or false."""
    if not isinstance(v, bool):
        raise ScenarioError(f"{path}: must be true or false, got {v!r}")
    return v


def choice(*options):
    """One of the given strings."""
    def f(path, v):
        string(path, v)
        if v not in options:
            raise ScenarioError(f"{path}: must be one of {list(options)}, got {v!r}")
        return v
    return f


def table(keys: dict[str, tuple[Callable, Any]]):
    """A table with the given keys: ``{key: (check, default)}``; ``REQUIRED`` marks required keys."""
    def f(path, v):
        """Check a table against its keys, fill in the defaults."""
        if not isinstance(v, dict):
            raise ScenarioError(f"{path}: must be a table, got {v!r}")
        for k in v:
            if k not in keys:
                raise ScenarioError(f"{path}.{k}: unknown key (allowed: {sorted(keys)})".lstrip("."))
        out = {}
        for k, (check, default) in keys.items():
            p = f"{path}.{k}".lstrip(".")
            if k in v:
                out[k] = check(p, v[k])
            elif default is REQUIRED:
                raise ScenarioError(f"{p}: required")
            else:  # defaults go through the same check, so nested tables get their own defaults
                out[k] = None if default is None else check(p, copy.deepcopy(default))
        return out
    return f


def array_of(check):
    """An array whose items pass ``check``."""
    def f(path, v):
        if not isinstance(v, list):
            raise ScenarioError(f"{path}: must be an array, got {v!r}")
        return [check(f"{path}[{i}]", x) for i, x in enumerate(v)]
    return f


REQUIRED = object()

FACTORS = {k: (vector(positive), 1.0) for k in ("mass", "com", "inertia", "length")}
BOUNDS = {**{k: (nonneg, 0.0) for k in ("mass", "com", "inertia", "length", "links")},
          "payload": (array_of(nonneg), [0.0, 0.0]), "seed": (count, 0)}
UNCERTAINTY_KEYS = {
    "kind": (choice("links", "intervals"), "links"),
    "inertia": (vector(nonneg), 0.1),
    "mass": (vector(nonneg), 0.1),
    "com": (vector(nonneg), 0.0),
    "payload": (nonneg, 0.0),
    "payload_offset": (vector(number), [0.0, 0.0, 0.0]),
    "armature": (nonneg, 0.0),
    "armature_range": (vector(nonneg), 0.0),
    "viscous": (vector(nonneg), 0.0),
    "coulomb": (vector(nonneg), 0.0),
    "disturbance": (vector(nonneg), 0.0),
}
COMMON = {"kind": (string, REQUIRED), "name": (string, "")}
CONTROLLER_KEYS = {
    "pd": {**COMMON, "bandwidth": (positive, REQUIRED), "period": (positive, REQUIRED),
           "gravity_compensation": (boolean, True)},
    "computed-torque": {**COMMON, "bandwidth": (positive, None), "period": (positive, REQUIRED),
                        "integral": (boolean, False), "Kv": (matrix_or_vector, None), "Kp": (matrix_or_vector, None)},
    "suction": {**COMMON, "bandwidth": (vector(positive), REQUIRED), "period": (positive, REQUIRED),
                "surface": (choice("integral", "plain"), "integral"), "gains": (choice("exact", "simplified"), "exact"),
                "bounds": (choice("rigorous", "first-order", "paper"), "rigorous"),
                "balance": (choice("static", "dynamic"), "dynamic"), "eta": (vector(positive), 0.1),
                "scaling": (choice("auto", "off"), "auto"),
                "structure": (array_of(array_of(count)), []), "uncertainty": (table(UNCERTAINTY_KEYS), {}),
                "structural_frequency": (positive, None), "sampling_delay": (nonneg, 0.0)},
    "lkc": {**COMMON, "fast_period": (positive, REQUIRED), "slow_period": (positive, REQUIRED),
            "Kv": (matrix_or_vector, 50.0), "Kp": (matrix_or_vector, 100.0), "ks": (positive, 100.0),
            "ko": (nonneg, 20.0), "Delta": (positive, 0.01), "gamma": (positive, 0.1),
            "precompute": (boolean, True)},
}


def controller_entry(path, v):
    """A ``[[controllers]]`` table, checked against its kind's keys."""
    if not isinstance(v, dict):
        raise ScenarioError(f"{path}: must be a table, got {v!r}")
    kind = v.get("kind")
    if kind not in CONTROLLER_KEYS:
        raise ScenarioError(f"{path}.kind: must be one of {sorted(CONTROLLER_KEYS)}, got {kind!r}")
    out = table(CONTROLLER_KEYS[kind])(path, v)
    if kind == "computed-torque" and (out["bandwidth"] is None) == (out["Kv"] is None or out["Kp"] is None):
        raise ScenarioError(f"{path}: give either bandwidth or both Kv and Kp")
    return out


def robot_entry(path, v):
    """The ``[robot]`` table: exactly one of model, urdf, mjcf."""
    out = table({"model": (string, None), "urdf": (string, None), "mjcf": (string, None),
                 "tip_frame": (string, None)})(path, v)
    given = [k for k in ("model", "urdf", "mjcf") if out[k] is not None]
    if len(given) != 1:
        raise ScenarioError(f"{path}: give exactly one of model, urdf, mjcf (got {given or 'none'})")
    if out["model"] is not None and out["model"] not in BUNDLED:
        raise ScenarioError(f"{path}.model: must be one of {sorted(BUNDLED)}, got {out['model']!r}")
    return out


TRAJECTORY_KEYS = {
    "kind": (choice("lkc", "quintic", "cycloidal", "sinusoid", "sequence"), REQUIRED),
    "start": (array_of(number), None), "end": (array_of(number), None), "duration": (positive, None),
    "offset": (array_of(number), None), "amplitude": (array_of(number), None),
    "frequency": (array_of(nonneg), None), "phase": (array_of(number), None),
    "waypoints": (array_of(array_of(number)), None), "durations": (array_of(positive), None),
    "profile": (choice("quintic", "cycloidal"), "quintic"),
}
PLANT_KEYS = {
    "engine": (choice("pinocchio", "mujoco"), "pinocchio"),
    "mujoco_model": (string, None), "mujoco_integrator": (choice("RK4", "implicitfast", "Euler"), "RK4"),
    "mujoco_timestep": (positive, None), "armature": (vector(nonneg), None), "damping": (vector(nonneg), None),
    "perturbation": (table(FACTORS), {}), "random": (table(BOUNDS), None),
    "payload": (nonneg, 0.0), "payload_offset": (vector(number), [0.0, 0.0, 0.0]),
    "viscous_friction": (vector(nonneg), 0.0), "coulomb_friction": (vector(nonneg), 0.0),
    "coulomb_velocity_scale": (positive, 0.01), "torque_limits": (vector(positive), []),
    "actuator_lag": (nonneg, 0.0), "delay_samples": (count, 0),
    "modes": (array_of(table({"joint": (count, REQUIRED), "frequency": (positive, REQUIRED),
                              "damping_ratio": (nonneg, 0.05), "motor_inertia": (positive, 0.01)})), []),
    "disturbance": (array_of(table({"joint": (count, REQUIRED), "amplitude": (number, REQUIRED),
                                    "frequency": (nonneg, REQUIRED), "phase": (number, 0.0)})), []),
    "position_noise": (vector(nonneg), 0.0), "velocity_noise": (vector(nonneg), 0.0),
    "position_quantization": (vector(nonneg), 0.0),
}
SCENARIO = table({
    "name": (string, "scenario"), "duration": (positive, REQUIRED), "seed": (count, 0),
    "settle_time": (nonneg, 0.0),
    "robot": (robot_entry, REQUIRED), "trajectory": (table(TRAJECTORY_KEYS), REQUIRED),
    "plant": (table(PLANT_KEYS), {}),
    "simulation": (table({"substeps": (lambda p, v: _num(p, v, lo=1, integer=True), 1),
                          "integrator": (choice("rk4", "solve_ivp"), "rk4")}), {}),
    "controllers": (array_of(controller_entry), REQUIRED),
    "outputs": (table({"figures": (boolean, True), "results": (boolean, True)}), {}),
})


# ----- load, save -------------------------------------------------------------------------
def validate(data: dict) -> dict:
    """A checked copy of a scenario dictionary with every default filled in.

    Keys set to ``None`` count as absent, so a validated scenario validates again unchanged.
    """
    out = SCENARIO("", _strip_none(data))
    if not out["controllers"]:
        raise ScenarioError("controllers: at least one controller is required")
    return out


def load_scenario(path: str | Path) -> dict:
    """Read and validate a TOML scenario; relative robot paths are resolved against its folder."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"scenario file {str(p)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from exc
    sc = validate(data)
    for k in ("urdf", "mjcf"):
        if sc["robot"][k] is not None and not Path(sc["robot"][k]).is_absolute():
            sc["robot"][k] = str((p.parent / sc["robot"][k]).resolve())
    return sc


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


# ----- build ------------------------------------------------------------------------------
@dataclass
class Built:
    """A scenario turned into objects."""

    model: RobotModel
    plant: Plant
    trajectory: object
    controllers: dict
    perturbation: Perturbation


def build_robot(r: dict) -> RobotModel:
    """The robot model of a ``[robot]`` table."""
    if r["model"] is not None:
        return load(r["model"])
    loader = from_urdf if r["urdf"] is not None else from_mjcf
    return loader(r["urdf"] or r["mjcf"], tip_frame=r["tip_frame"])


def build_trajectory(tr: dict, n: int, path: str = "trajectory"):
    """The trajectory of a ``[trajectory]`` table for an ``n``-joint robot."""
    kind = tr["kind"]

    def need(*keys):
        for k in keys:
            if tr[k] is None:
                raise ScenarioError(f"{path}.{k}: required for kind {kind!r}")

    if kind == "lkc":
        if n != 3:
            raise ScenarioError(f"{path}.kind: 'lkc' is a 3-joint trajectory, the robot has {n} joints")
        return lkc_trajectory()
    if kind in ("quintic", "cycloidal"):
        need("start", "end", "duration")
        for k in ("start", "end"):
            if len(tr[k]) != n:
                raise ScenarioError(f"{path}.{k}: has {len(tr[k])} entries, the robot has {n} joints")
        return (Quintic if kind == "quintic" else Cycloidal)(tuple(tr["start"]), tuple(tr["end"]), tr["duration"])
    if kind == "sinusoid":
        need("offset", "amplitude", "frequency")
        return Sinusoid(tuple(tr["offset"]), tuple(tr["amplitude"]), tuple(tr["frequency"]),
                        None if tr["phase"] is None else tuple(tr["phase"]), tr["duration"] or 1.0)
    need("waypoints", "durations")
    return Sequence(tuple(map(tuple, tr["waypoints"])), tuple(tr["durations"]), tr["profile"])


class SinusoidalDisturbance:
    """``d_j(t) = Σ amplitude sin(2π frequency t + phase)`` on the listed joints (picklable)."""

    def __init__(self, n: int, terms: list[dict]) -> None:
        self.n, self.terms = n, terms

    def __call__(self, t, q, qd, rng):
        d = np.zeros(self.n)
        for term in self.terms:
            d[term["joint"] - 1] += term["amplitude"] * np.sin(2 * np.pi * term["frequency"] * t + term["phase"])
        return d


def build_mujoco_plant(pl: dict, robot: dict, model: RobotModel, path: str = "plant"):
    """A :class:`~robosmc.simulation.MujocoPlant` for ``engine = "mujoco"`` (the file is the truth)."""
    from ..models import bundled_path
    from ..simulation import MujocoPlant

    for key, default in (("random", None), ("modes", []), ("disturbance", []), ("actuator_lag", 0.0)):
        if pl[key] not in (default,):
            raise ScenarioError(f"{path}.{key}: not supported with engine = 'mujoco' (the model file is the truth)")
    if pl["perturbation"] != table(FACTORS)("", {}):
        raise ScenarioError(f"{path}.perturbation: not supported with engine = 'mujoco' (the model file is the truth)")
    file = pl["mujoco_model"] or robot["mjcf"] or robot["urdf"]
    if file is None:
        file = str(bundled_path(robot["model"]).with_name(f"mujoco_{robot['model']}.xml"))
    n = model.n
    try:
        return MujocoPlant(file, integrator=pl["mujoco_integrator"], timestep=pl["mujoco_timestep"],
                           payload=pl["payload"], payload_offset=tuple(np.broadcast_to(pl["payload_offset"], (3,))),
                           tip_body=None, armature=None if pl["armature"] is None else np.broadcast_to(pl["armature"], (n,)),
                           damping=None if pl["damping"] is None else np.broadcast_to(pl["damping"], (n,)),
                           delay_samples=pl["delay_samples"])
    except RobosmcError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc


def build_plant(pl: dict, model: RobotModel, seed_path: str = "plant") -> tuple[Plant, Perturbation]:
    """The plant of a ``[plant]`` table, and the perturbation that made its true model."""
    n = model.n
    if pl["armature"] is not None or pl["damping"] is not None:
        raise ScenarioError(f"{seed_path}.armature/damping: only with engine = 'mujoco'")
    if pl["random"] is not None:
        rnd = pl["random"]
        g = np.random.default_rng(rnd["seed"])
        pert = Perturbation.random(n, g, mass=rnd["mass"], com=rnd["com"],
                                   inertia=rnd["inertia"], length=rnd["length"], payload=tuple(rnd["payload"]),
                                   payload_offset=tuple(np.broadcast_to(pl["payload_offset"], (3,))))
        if rnd["links"] > 0:  # the whole parameter vector of each link by one factor
            if rnd["links"] >= 1:
                raise ScenarioError(f"{seed_path}.random.links: must be < 1, got {rnd['links']}")
            f = g.uniform(1 - rnd["links"], 1 + rnd["links"], n)
            pert = Perturbation(tuple(np.multiply(pert.mass, f)), pert.com, tuple(np.multiply(pert.inertia, f)),
                                pert.length, pert.payload, pert.payload_offset)
        if pl["payload"]:
            pert = Perturbation(pert.mass, pert.com, pert.inertia, pert.length, pert.payload + pl["payload"],
                                pert.payload_offset)
    else:
        f = pl["perturbation"]
        pert = Perturbation.uniform(n, mass=f.get("mass", 1.0), com=f.get("com", 1.0), inertia=f.get("inertia", 1.0),
                                    length=f.get("length", 1.0), payload=pl["payload"],
                                    payload_offset=tuple(np.broadcast_to(pl["payload_offset"], (3,))))
    true = pert.apply(model)
    modes = [None] * n
    for i, m in enumerate(pl["modes"]):
        if not 1 <= m["joint"] <= n:
            raise ScenarioError(f"{seed_path}.modes[{i}].joint: must be in 1..{n}, got {m['joint']}")
        modes[m["joint"] - 1] = StructuralMode(m["frequency"], m["damping_ratio"], m["motor_inertia"])
    for i, d in enumerate(pl["disturbance"]):
        if not 1 <= d["joint"] <= n:
            raise ScenarioError(f"{seed_path}.disturbance[{i}].joint: must be in 1..{n}, got {d['joint']}")
    plant = Plant(true, viscous_friction=pl["viscous_friction"], coulomb_friction=pl["coulomb_friction"],
                  coulomb_velocity_scale=pl["coulomb_velocity_scale"],
                  torque_limits=pl["torque_limits"] if pl["torque_limits"] != [] else None,
                  actuator_lag=pl["actuator_lag"], delay_samples=pl["delay_samples"], modes=tuple(modes),
                  disturbance=SinusoidalDisturbance(n, pl["disturbance"]) if pl["disturbance"] else None,
                  position_noise=pl["position_noise"], velocity_noise=pl["velocity_noise"],
                  position_quantization=pl["position_quantization"])
    return plant, pert


def build_uncertainty(u: dict, model: RobotModel) -> ModelUncertainty:
    """The declaration of a ``[controllers.uncertainty]`` table."""
    common = dict(payload=u["payload"], payload_offset=tuple(np.broadcast_to(u["payload_offset"], (3,))),
                  viscous=u["viscous"], coulomb=u["coulomb"], disturbance=u["disturbance"])
    if u["kind"] == "links":
        return ModelUncertainty.links(model, u["inertia"], armature=u["armature"], armature_range=u["armature_range"],
                                      **common)
    return ModelUncertainty.intervals(model, mass=u["mass"], com=u["com"], inertia=u["inertia"], **common)


def build_controller(c: dict, model: RobotModel, traj, horizon: float, path: str):
    """One controller of a ``[[controllers]]`` table; errors name the table."""
    kind = c["kind"]
    try:
        if kind == "pd":
            return PD(model, traj, bandwidth=c["bandwidth"], period=c["period"],
                      gravity_compensation=c["gravity_compensation"])
        if kind == "computed-torque":
            return ComputedTorque(model, traj, bandwidth=c["bandwidth"], period=c["period"], integral=c["integral"],
                                  Kv=c["Kv"], Kp=c["Kp"])
        if kind == "suction":
            unc = build_uncertainty(c["uncertainty"], model)
            return SuctionController(unc, traj, bandwidth=c["bandwidth"], period=c["period"], surface=c["surface"],
                                     gains=c["gains"], bounds=c["bounds"], balance=c["balance"], eta=c["eta"],
                                     scaling=c["scaling"], structure=c["structure"] or None, horizon=horizon,
                                     structural_frequency=c["structural_frequency"],
                                     sampling_delay=c["sampling_delay"])
        return LKCController(model, traj, fast_period=c["fast_period"], slow_period=c["slow_period"], Kv=c["Kv"],
                             Kp=c["Kp"], ks=c["ks"], ko=c["ko"], Delta=c["Delta"], gamma=c["gamma"],
                             precompute=c["precompute"], horizon=horizon)
    except RobosmcError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc


def build(sc: dict) -> Built:
    """Objects from a validated scenario; errors name the key they come from."""
    try:
        model = build_robot(sc["robot"])
    except RobosmcError as exc:
        raise ScenarioError(f"robot: {exc}") from exc
    traj = build_trajectory(sc["trajectory"], model.n)
    try:
        if sc["plant"]["engine"] == "mujoco":
            plant, pert = build_mujoco_plant(sc["plant"], sc["robot"], model), Perturbation.uniform(model.n)
        else:
            plant, pert = build_plant(sc["plant"], model)
    except ScenarioError:
        raise
    except RobosmcError as exc:
        raise ScenarioError(f"plant: {exc}") from exc
    ctrls = {}
    for i, c in enumerate(sc["controllers"]):
        label = c["name"] or f"{c['kind']} {i + 1}"
        if label in ctrls:
            raise ScenarioError(f"controllers[{i}].name: {label!r} is used twice")
        ctrls[label] = build_controller(c, model, traj, sc["duration"], f"controllers[{i}]")
    return Built(model=model, plant=plant, trajectory=traj, controllers=ctrls, perturbation=pert)
