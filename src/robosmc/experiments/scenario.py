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

import inspect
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
from . import registry
from .budget import cross_checks
from .schema import (BOOLEAN, COUNT, FILE_PATH, NONNEG, NUMBER, POINT, POSITIVE, REQUIRED, STRING, ArrayOf, Check,
                     Choice, Gain,
                     Key, Num, Rows, ScenarioError, Table, Vector, from_signature, read_toml)

__all__ = ["SCENARIO", "ScenarioError", "json_schema", "load_scenario", "save_scenario", "validate"]

# ----- the sections; a key that is a constructor argument takes its default from the constructor ----------
# Every key's help ends with its unit in brackets where it has one ([1]: a ratio or factor), so an editor shows it.
# : A factor on a model parameter: above 100 the true robot is another machine (and its inertias overflow near
# 1e308)
#: A payload's mass (kg): above 10 t no arm lifts it (the largest industrial arms carry about 2.3 t), and at 1e308
#: MuJoCo's inertia matrix overflows (a fuzz case)
MASS = Num(0.0, hi=1e4)
FACTORS = {k: Key(Vector(Num(0.0, True, hi=100.0)), 1.0, f"each link's {what} times this, one for all or one "
                                                         f"per link [1]")
           for k, what in (("mass", "mass"), ("com", "centre of mass (from its joint)"),
                           ("inertia", "rotational inertia"), ("length", "length"))}
BOUNDS = {**{k: Key(NONNEG, 0.0, f"each link's {what} times a factor drawn uniformly from [1 - r, 1 + r], "
                                 f"r < 1 [1]")
             for k, what in (("mass", "mass"), ("com", "centre of mass"), ("inertia", "rotational inertia"),
                             ("length", "length"), ("links", "whole inertial-parameter vector"),
                             ("armature", "rotor inertia (per joint)"))},
          "payload": Key(ArrayOf(MASS, 2), [0.0, 0.0], "[low, high]: the payload drawn uniformly from it [kg]"),
          "seed": Key(COUNT, 0, "the draw's seed (a sweep sets it to the run's seed) [count]")}
# the keys of one kind only are unset by default (that kind's own default, build_uncertainty) and refused with the
# other kind (budget.cross_checks)
UNCERTAINTY_KEYS = {
    "kind": Key(Choice(("links", "intervals")), "links",
                "links: each link's parameters within (1 ± inertia) (ModelUncertainty.links); intervals: mass and "
                "centre of mass intervals per link (ModelUncertainty.intervals)"),
    "mass": Key(Vector(NONNEG), None, "kind = \"intervals\" only: each link's mass, relative half-width "
                                      "(default 0.1) [1]"),
    "com": Key(Vector(NONNEG), None, "kind = \"intervals\" only: each link's centre of mass, half-width "
                                     "(default 0) [m]"),
    **from_signature(ModelUncertainty.links, {
        "inertia": Vector(NONNEG), "payload": MASS, "payload_offset": POINT,
        "viscous": Vector(NONNEG), "coulomb": Vector(NONNEG),
        "disturbance": Vector(NONNEG), "file_friction": BOOLEAN, "friction_margin": NONNEG},
        help={"inertia": "each link's whole inertial-parameter vector within (1 ± this) of the file's, < 1 [1]",
              "payload": "a payload anywhere in [0, this] at payload_offset; the nominal carries half [kg]",
              "payload_offset": "the payload's point in the tip frame [m]",
              "viscous": "viscous friction beyond the modelled one, per joint [N·m·s/rad]",
              "coulomb": "Coulomb friction beyond the modelled one, per joint [N·m]",
              "disturbance": "an external torque bound, per joint [N·m]",
              "file_friction": "model the robot file's friction (compensated, known to friction_margin); false: "
                               "none is modelled",
              "friction_margin": "the modelled friction's relative error [1]"}),
    "armature": Key(NONNEG, None, "kind = \"links\" only: the rotor inertia's relative half-width (default 0) "
                                  "[1]"),
    "armature_range": Key(Vector(NONNEG), None, "kind = \"links\" only: rotor inertia absent from the file, "
                                                "in [0, this] (default 0) [kg·m²]"),
    "pieces": Key(Num(1, hi=4096, integer=True), 1, "the rigorous bounds split the payload's interval into this "
                  "many pieces (ModelUncertainty.pieces): the same set, bounded less conservatively where the "
                  "payload is heavy beside the arm, at this many times the cost; needs payload > 0 [count]"),
    "box": Key(Rows(NUMBER), None, "the set shrunk to [lo, hi] of each declared direction's coordinate, one row "
                                   "per direction, -1 <= lo <= hi <= 1 (what robosmc declare writes) [1]"),
}
#: λ (rad/s): below 1e-3 is a time constant of over 15 minutes, above 1e6 beyond any sampling this runs at
BANDWIDTH = Num(1e-3, hi=1e6)
#: A motion's duration (s): below 1 µs no controller here samples it, above 1e9 s (30 years) its square overflows
MOTION_TIME = Num(1e-6, hi=1e9)
#: Noise standard deviations (rad, rad/s): beyond 1e3 nothing is measured
NOISE = Num(0.0, hi=1e3)
#: what each controller kind is (the help of its ``kind``)
CONTROLLER_KINDS = {
    "pd": "decoupled PD at bandwidth λ, optionally with gravity compensation (a baseline)",
    "computed-torque": "computed torque on the nominal model at bandwidth λ (a baseline)",
    "suction": "Slotine 1985's sliding control, gains and boundary layers from the declared uncertainty, with a "
               "precision certificate",
    "adaptive": "Slotine-Li adaptive sliding control, the estimate kept in the declared set",
    "super-twisting": "super-twisting sliding control per joint around the nominal computed torque",
    "lkc": "Lee, Kwon & Choi's hybrid multirate controller: slow feedforward, fast modified sliding feedback",
}
COMMON = {"kind": Key(Choice(tuple(CONTROLLER_KINDS)), REQUIRED,
                      "; ".join(f"{k}: {v}" for k, v in CONTROLLER_KINDS.items())),
          "name": Key(STRING, "", "label (default: kind and position)")}
#: the help of keys several controllers share
PERIOD = "the sampling period: the command is held between ticks [s]"
LAMBDA = "λ, the sliding surface's (or the loop's) bandwidth: one for all joints or one per joint [rad/s]"
GAIN = "a number, a diagonal (one per joint) or a matrix (a list of rows)"
# : ``[controllers.estimation]`` of a suction controller: :class:`~robosmc.controllers.EstimatingSuction`'s
# own arguments
ESTIMATION_KEYS = from_signature(EstimatingSuction, {
    "acceleration_max": Vector(POSITIVE), "discretisation": Vector(NONNEG), "shrink": Num(0.0, True, hi=1.0),
    "redesign_period": POSITIVE, "events": ArrayOf(NONNEG), "reopen": STRING},
    help={"acceleration_max": "bound on |qdd| inside a sampling interval, the estimator's premise [rad/s²]",
          "discretisation": "bound on the midpoint rule's residual (default: the estimator's) [N·m]",
          "shrink": "redesign when a direction's half-width is at most this share of the running design's [1]",
          "redesign_period": "at least this long between two redesigns [s]",
          "events": "times a payload is picked up or released, on the tick grid [s]",
          "reopen": "the directions an event reopens: label words (default \"payload\")"})
SUCTION_HELP = {
    "bandwidth": LAMBDA, "period": PERIOD,
    "surface": "integral: s = ė + 2λe + λ²∫e (S85 37); plain: s = ė + λe",
    "gains": "exact: the Appendix's (A5) at the measured state; simplified: (A2) on the desired motion",
    "bounds": "how R⁻¹ is bounded (design.bounds.closed_loop): rigorous, first-order or the paper's",
    "balance": "how the boundary layer Φ moves: static (22)-(23) or dynamic (27)-(30)",
    "eta": "η of the sliding condition, one for all joints or one per joint [rad/s²]",
    "scaling": "auto: Remark 2's ρ-scaling when the state-independent test fails; off: refuse instead",
    "structure": "decoupled design (S85 3.1): groups of joints, e.g. [[0, 1, 2], [3, 4, 5]] (arm, wrist) "
                 "[0-based joint index]",
    "structural_frequency": "the declared lowest structural mode; λ is checked against it [Hz]",
    "sampling_delay": "the declared processing delay beyond the hold, covered by the certificate [s]",
    "cyclic": "one table for a periodic motion (trajectory.period), read again every period: a run of any "
              "length in the memory of two periods",
    "vacuous_tolerance": "a joint's certificate above this guarantees nothing and is reported vacuous [rad]"}

CONTROLLER_KEYS = {
    "pd": {**COMMON, **from_signature(PD, {"bandwidth": BANDWIDTH, "period": POSITIVE,
                                           "gravity_compensation": BOOLEAN},
                                      help={"bandwidth": "λ: Kp = λ² D, Kd = 2λ D, D the nominal inertia's "
                                                         "diagonal at the start [rad/s]", "period": PERIOD,
                                            "gravity_compensation": "add the nominal model's gravity torque"})},
    "computed-torque": {**COMMON, **from_signature(ComputedTorque, {
        "bandwidth": BANDWIDTH, "period": POSITIVE, "integral": BOOLEAN, "Kv": Gain(), "Kp": Gain(),
        "Ki": Gain()}, help={
            "bandwidth": "λ (or give Kv and Kp instead) [rad/s]", "period": PERIOD,
            "integral": "v = q̈_d - 3λė - 3λ²e - λ³∫e (integral action)",
            "Kv": f"explicit velocity gain in place of λ: {GAIN} [1/s]",
            "Kp": f"explicit position gain in place of λ: {GAIN} [1/s²]",
            "Ki": f"with Kv and Kp, integral gain: {GAIN} [1/s³]"}),
        "file_friction": Key(BOOLEAN, False, "compensate the robot file's friction (the model's, as known)")},
    "suction": {**COMMON, **from_signature(SuctionController, {
        "bandwidth": Vector(BANDWIDTH), "period": POSITIVE, "surface": Choice(SURFACES), "gains": Choice(GAINS),
        "bounds": Choice(METHODS), "balance": Choice(("static", "dynamic")), "eta": Vector(POSITIVE),
        "scaling": Choice(SCALINGS), "structure": ArrayOf(ArrayOf(COUNT)), "structural_frequency": POSITIVE,
        "sampling_delay": NONNEG, "vacuous_tolerance": POSITIVE, "cyclic": BOOLEAN}, help=SUCTION_HELP),
        "uncertainty": Key(Table(UNCERTAINTY_KEYS), {}, "the declared uncertainty set"),
        "estimation": Key(Table(ESTIMATION_KEYS), None, "estimate the declared set on line (set-membership) and "
                                                        "redesign on it: docs/theory.md 5.3"),
        "on_refusal": Key(Choice(("skip", "uncertified")), "skip",
                          "a refused declaration: left out (its refusal reported), or also run uncertified for "
                          "comparison: designed for the largest certifiable declaration, no certificate stated")},
    "adaptive": {**COMMON, **from_signature(AdaptiveSliding, {
        "bandwidth": Vector(BANDWIDTH), "period": POSITIVE, "adaptation_rate": POSITIVE, "dead_zone": NONNEG,
        "samples": Num(2, integer=True)}, help={
            "bandwidth": LAMBDA, "period": PERIOD,
            "adaptation_rate": "about how fast each direction's estimate settles (default λ/4) [1/s]",
            "dead_zone": "no adaptation while ‖s‖ is at most this (default: the state's own test) [rad/s]",
            "samples": "desired states the defaults are computed on [count]"}),
        "uncertainty": Key(Table(UNCERTAINTY_KEYS), {}, "the declared set the estimate stays in")},
    "super-twisting": {**COMMON, **from_signature(SuperTwisting, {
        "bandwidth": Vector(BANDWIDTH), "period": POSITIVE, "L": Vector(NONNEG), "k1": Vector(NONNEG),
        "k2": Vector(NONNEG)}, help={
            "bandwidth": LAMBDA, "period": PERIOD,
            "L": "bound on the perturbation's rate |ρ̇| (default: estimated over the declared set) [rad/s³]",
            "k1": "the square-root term's gain (default: from L) [rad^½/s^½]",
            "k2": "the integral term's gain (default: from L) [rad/s³]"}),
        "uncertainty": Key(Table(UNCERTAINTY_KEYS), {}, "the declared set L is estimated over")},
    "lkc": {**COMMON, **from_signature(LKCController, {
        "fast_period": POSITIVE, "slow_period": POSITIVE, "Kv": Gain(), "Kp": Gain(), "ks": POSITIVE,
        "ko": NONNEG, "Delta": POSITIVE, "gamma": POSITIVE, "precompute": BOOLEAN}, help={
            "fast_period": "T_α, the feedback's period (the scheduler's tick) [s]",
            "slow_period": "T_β, the feedforward's period, a whole multiple of fast_period [s]",
            "Kv": f"K_v of s = ė + K_v e + K_p ∫e (LKC 4): {GAIN} [1/s]",
            "Kp": f"K_p of the same surface: {GAIN} [1/s²]",
            "ks": "k_s of the feedback's -k_s s term (LKC 24-27) [1/s]",
            "ko": "k_o of the smoothed switching term -k_o s / (‖s‖ + Δ) [rad/s²]",
            "Delta": "Δ of the smoothed switching term [rad/s]",
            "gamma": "γ, the target bound on ‖s‖ (recorded for the report, not used by the law) [rad/s]",
            "precompute": "tabulate the feedforward for every slow tick at construction"})},
}

class ControllerEntry(Check):
    """A ``[[controllers]]`` table, checked against its kind's keys."""

    def __call__(self, path, v):
        if not isinstance(v, dict):
            raise ScenarioError(f"{path}: must be a table, got {v!r}")
        kind = v.get("kind")
        if isinstance(kind, str) and kind not in CONTROLLER_KEYS and registry.is_external(kind):
            return registry.check_table(v, path, Table(UNCERTAINTY_KEYS))
        if not isinstance(kind, str) or kind not in CONTROLLER_KEYS:
            raise ScenarioError(f"{path}.kind: must be one of {sorted(CONTROLLER_KEYS)}, 'package.module:Class' "
                                f"or an installed entry point of {registry.GROUP!r}, got {kind!r}")
        out = Table(CONTROLLER_KEYS[kind])(path, v)
        if kind == "computed-torque" and (out["bandwidth"] is None) == (out["Kv"] is None or out["Kp"] is None):
            raise ScenarioError(f"{path}: give either bandwidth or both Kv and Kp")
        return out

    def schema(self):
        """Discriminated by ``kind``: an editor checks a table against its own kind's keys only (``if kind is
        ... then``), so a typo is reported as that key, never as a mismatch with every other kind."""
        branches = []
        for kind, keys in CONTROLLER_KEYS.items():
            s = Table(keys).schema()
            s["properties"]["kind"] = {"const": kind, "description": CONTROLLER_KINDS[kind]}
            branches.append({"if": {"properties": {"kind": {"const": kind}}, "required": ["kind"]}, "then": s})
        for kind, target in sorted(registry.installed().items()):  # an installed kind: its constructor's keys
            try:
                params, any_key = registry.parameters(registry.resolve(kind))
            except ScenarioError:
                continue  # not importable here: still accepted by name, checked when loaded
            props = {k: ({"description": f"{target}'s parameter"} if d is inspect.Parameter.empty else
                         {"description": f"{target}'s parameter (default {d!r})"}) for k, d in params.items()}
            props.update(kind={"const": kind}, name=COMMON["name"].check.schema(),
                         uncertainty=Table(UNCERTAINTY_KEYS).schema())
            branches.append({"if": {"properties": {"kind": {"const": kind}}, "required": ["kind"]},
                             "then": {"type": "object", "properties": props,
                                      "additionalProperties": bool(any_key)}})
        kinds = list(CONTROLLER_KEYS) + sorted(registry.installed())
        # a name (a typo is reported against the names), or a class of your own, 'package.module:Class'
        kind = {"type": "string", "if": {"not": {"pattern": registry.KIND.pattern}}, "then": {"enum": kinds},
                "description": f"{COMMON['kind'].help}; or a controller class of your own, "
                               f"'package.module:Class', or an installed entry point of {registry.GROUP!r} "
                               "(experiments.registry)"}
        return {"type": "object", "required": ["kind"], "properties": {"kind": kind}, "allOf": branches}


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
            "rotors": Key(FILE_PATH, None, "with urdf: an SRDF whose rotor_params give joints a rotor inertia "
                                           "and gear ratio, the armature inertia x ratio² (a URDF holds none), "
                                           "relative to the scenario file"),
            "check_physical": Key(BOOLEAN, True, "refuse a file whose bodies are not physical (false: load a "
                                                 "published table as it is)")}

    def __call__(self, path, v):
        if isinstance(v, dict) and isinstance(v.get("model"), str) and v["model"] not in BUNDLED:
            raise ScenarioError(f"{path}.model: must be one of {sorted(BUNDLED)}, got {v['model']!r}")
        out = Table(self.keys)(path, v)
        given = [k for k in ROBOT_SOURCES if out[k] is not None]
        if len(given) != 1:
            raise ScenarioError(f"{path}: give exactly one of {', '.join(ROBOT_SOURCES)} (got {given or 'none'})")
        if out["rotors"] is not None and out["urdf"] is None:
            raise ScenarioError(f"{path}.rotors: only with urdf (an MJCF holds its joints' armature, a bundled or "
                                f"example arm has its own; got {given[0]})")
        return out

    def schema(self):
        s = Table(self.keys).schema()
        s["oneOf"] = [{"required": [k]} for k in ROBOT_SOURCES]
        return s


TRAJECTORY_KEYS = {
    "kind": Key(Choice(("lkc", "quintic", "cycloidal", "sinusoid", "sequence", "cartesian")), REQUIRED,
                "lkc: LKC section 4's 2-s motion (3 joints); quintic, cycloidal: start to end in duration; "
                "sinusoid: offset + amplitude sin(2π frequency t + phase); sequence: waypoints; cartesian: a "
                "frame through positions (inverse kinematics, robosmc.cartesian)"),
    "start": Key(ArrayOf(NUMBER), None, "quintic, cycloidal: the start, one per joint; cartesian: the "
                                        "configuration the motion starts from [rad]"),
    "end": Key(ArrayOf(NUMBER), None, "quintic, cycloidal: the end, one per joint [rad]"),
    "duration": Key(MOTION_TIME, None, "quintic, cycloidal: the motion's time; sinusoid: its span (default 1) "
                                       "[s]"),
    "offset": Key(ArrayOf(NUMBER), None, "sinusoid: the mean position, one per joint [rad]"),
    "amplitude": Key(ArrayOf(NUMBER), None, "sinusoid: one per joint [rad]"),
    "frequency": Key(ArrayOf(NONNEG), None, "sinusoid: one per joint [Hz]"),
    "phase": Key(ArrayOf(NUMBER), None, "sinusoid: one per joint (default 0) [rad]"),
    "period": Key(POSITIVE, None, "sinusoid: the motion repeats with this period (every frequency makes whole "
                                  "cycles in it): what a cyclic suction table needs [s]"),
    "waypoints": Key(Rows(NUMBER), None, "sequence: the positions to pass, a row of one per joint each [rad]"),
    "durations": Key(ArrayOf(MOTION_TIME), None, "sequence: each segment's time, one fewer than the waypoints "
                                                 "(equal waypoints: a dwell); cartesian: one per position, with "
                                                 "time_scaling = \"given\" [s]"),
    "frame": Key(STRING, None, "cartesian: the frame moved (default: the robot's tip_frame); its tube is "
                               "stated unless tool.frame names another"),
    "positions": Key(ArrayOf(POINT), None, "cartesian: the waypoints after the start, [x, y, z] each, world [m]"),
    "orientations": Key(ArrayOf(ArrayOf(NUMBER, 4)), None, "cartesian: the frame's quaternion [w, x, y, z] at "
                                                           "each position (default: the start's held) [1]"),
    "orientation": Key(BOOLEAN, True, "cartesian: follow the orientation too (false: the position alone)"),
    "path": Key(Choice(("line", "joint")), "line", "cartesian: a straight line of the frame between waypoints, "
                                                   "or of the joints"),
    "time_scaling": Key(Choice(("given", "toppra")), "given", "cartesian: the durations given, or TOPP-RA's "
                                                              "time-optimal timing under the limits, made smooth"),
    "velocity_limits": Key(Vector(POSITIVE), None, "cartesian with toppra: per joint (default: the file's) "
                                                   "[rad/s]"),
    "acceleration_limits": Key(Vector(POSITIVE), None, "cartesian with toppra: per joint (required) [rad/s²]"),
    "time_factor": Key(Num(1.0), 1.0, "cartesian with toppra: the timing slowed by this factor [1]"),
    "smoothing": Key(POSITIVE, 0.05, "cartesian with toppra: the bump's width that makes the timing smooth [s]"),
    **from_signature(Sequence, {"profile": Choice(("quintic", "cycloidal"))},
                     help={"profile": "sequence: every segment's stop-to-stop profile"}),
    "check_limits": Key(BOOLEAN, True, "refuse a motion beyond the robot's position, velocity or torque limits "
                                       "before any run (robosmc.feasibility)"),
}
MODE = {"joint": Key(COUNT, REQUIRED, "the joint, 1-based [count]"), **from_signature(StructuralMode, {
    "frequency": POSITIVE, "damping_ratio": NONNEG, "motor_inertia": POSITIVE}, help={
        "frequency": "ν, the rotor's resonance against a locked link [Hz]",
        "damping_ratio": "ζ of the mode [1]", "motor_inertia": "J_m, the rotor's inertia [kg·m²]"})}
SINE = {"joint": Key(COUNT, REQUIRED, "the joint, 1-based [count]"),
        "amplitude": Key(NUMBER, REQUIRED, "[N·m]"), "frequency": Key(NONNEG, REQUIRED, "[Hz]"),
        "phase": Key(NUMBER, 0.0, "[rad]")}
PLANT_KEYS = {
    "engine": Key(Choice(("pinocchio", "mujoco")), "pinocchio", "mujoco: the MuJoCo model file is the truth"),
    "mujoco_model": Key(FILE_PATH, None, "default: the robot's own file"),
    **from_signature(MujocoPlant, {"mujoco_integrator": Choice(("RK4", "implicitfast", "Euler")),
                                   "mujoco_timestep": POSITIVE, "armature": Vector(NONNEG),
                                   "damping": Vector(NONNEG)},
                     rename={"mujoco_integrator": "integrator", "mujoco_timestep": "timestep"}, help={
                         "mujoco_integrator": "engine = \"mujoco\": MuJoCo's integrator",
                         "mujoco_timestep": "engine = \"mujoco\": MuJoCo's step (default the file's) [s]",
                         "armature": "engine = \"mujoco\": the joints' armature in place of the file's [kg·m²]",
                         "damping": "engine = \"mujoco\": the joints' damping in place of the file's "
                                    "[N·m·s/rad]"}),
    "perturbation": Key(Table(FACTORS), {}, "factors on the model's parameters: the true robot"),
    "random": Key(Table(BOUNDS), None, "seeded draw of the factors (in place of perturbation)"),
    "payload": Key(MASS, 0.0, "at the tip, unknown to the controllers [kg]"),
    "payload_offset": Key(POINT, [0.0, 0.0, 0.0], "the payload's point in the tip frame [m]"),
    "pickup": Key(Table({"time": Key(NONNEG, REQUIRED, "when the gripper closes, on the controllers' tick grid "
                                                       "[s]"),
                         "payload": Key(MASS, REQUIRED, "the mass picked up then, added to payload [kg]")}),
                  None, "a payload picked up during the run (a pick and place): the plant carries payload before "
                        "time and payload + pickup.payload from then on"),
    "file_friction": Key(BOOLEAN, True, "the robot file's friction in the plant, and viscous_friction / "
                                        "coulomb_friction on top of it; false: only those"),
    "file_limits": Key(BOOLEAN, True, "the robot file's torque limits, where torque_limits is not given"),
    **from_signature(Plant, {
        "viscous_friction": Vector(NONNEG), "coulomb_friction": Vector(NONNEG), "coulomb_velocity_scale": POSITIVE,
        "torque_limits": Vector(POSITIVE), "actuator_lag": NONNEG, "delay_samples": COUNT,
        "position_noise": Vector(NOISE), "velocity_noise": Vector(NOISE),
        "position_quantization": Vector(NONNEG), "initial_torque": Vector(NUMBER)}, help={
            "viscous_friction": "viscous friction, one for all joints or one per joint [N·m·s/rad]",
            "coulomb_friction": "Coulomb friction, one for all joints or one per joint [N·m]",
            "coulomb_velocity_scale": "v_s of the smoothed Coulomb law tanh(q̇ / v_s) [rad/s]",
            "torque_limits": "the commanded torque saturates here (default: the file's, file_limits) [N·m]",
            "actuator_lag": "time constant of a first-order lag on the torque, 0 for none [s]",
            "delay_samples": "transport delay of the command in whole controller samples [count]",
            "position_noise": "standard deviation of Gaussian noise on the measured position [rad]",
            "velocity_noise": "standard deviation of Gaussian noise on the measured velocity [rad/s]",
            "position_quantization": "encoder resolution, 0 for none [rad]",
            "initial_torque": "the torque acting before the first command arrives (delay, lag) [N·m]"}),
    "modes": Key(ArrayOf(Table(MODE)), [], "structural modes: a flexible transmission on the given joints"),
    "disturbance": Key(ArrayOf(Table(SINE)), [], "sinusoidal torques amplitude sin(2π frequency t + phase)"),
}
SIMULATION_KEYS = from_signature(simulate, {"substeps": Num(1, integer=True),
                                            "integrator": Choice(("rk4", "solve_ivp")),
                                            "ivp_method": Choice(("DOP853", "RK45", "LSODA", "Radau", "BDF")),
                                            "ivp_rtol": POSITIVE, "ivp_atol": POSITIVE}, help={
    "substeps": "RK4 steps per controller tick [count]",
    "integrator": "rk4: fixed steps; solve_ivp: SciPy's adaptive integrator",
    "ivp_method": "solve_ivp's method (LSODA or a stiff one where friction makes the arm stiff)",
    "ivp_rtol": "solve_ivp's relative tolerance [1]",
    "ivp_atol": "solve_ivp's absolute tolerance, on the angles and velocities [rad, rad/s]"})
SCENARIO = Table({
    "name": Key(STRING, "scenario", "the run's name in summary.json and the reports"),
    "duration": Key(POSITIVE, REQUIRED, "simulated time [s]"),
    "seed": Key(COUNT, 0, "seeds the run's noise and disturbances [count]"),
    "settle_time": Key(NONNEG, 0.0, "the metrics ..._after_settle start here, after the transient [s]"),
    "robot": Key(RobotEntry(), REQUIRED, "the robot: a bundled model, an example-robot-data arm, or a file"),
    "trajectory": Key(Table(TRAJECTORY_KEYS), REQUIRED, "the desired motion"),
    "plant": Key(Table(PLANT_KEYS), {}, "the simulated robot: what it has that the controllers may not know"),
    "simulation": Key(Table(SIMULATION_KEYS), {}, "how the plant is integrated"),
    "controllers": Key(ArrayOf(ControllerEntry()), REQUIRED, "the controllers, each run on the same plant"),
    "tool": Key(Table({"frame": Key(STRING, None, "the frame whose origin is the tool point: each certified run "
                                                  "states a guaranteed tube around its desired path (none: no "
                                                  "tube)")}), {},
                "the tool whose error in metres is bounded from the joints' certificate (docs/theory.md §6)"),
    "outputs": Key(Table({"figures": Key(BOOLEAN, True, "write the figures (errors.png, ...)"),
                          "results": Key(BOOLEAN, True, "write each run's full result (results/)")}), {},
                   "what a run writes beside summary.json"),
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
    """Read and validate a TOML scenario; relative file paths (``robot.urdf``, ``robot.mjcf``, ``robot.rotors``,
    ``plant.mujoco_model``) are resolved against its folder."""
    p = Path(path)
    sc = validate(read_toml(p, "scenario file"))
    for section, k in (("robot", "urdf"), ("robot", "mjcf"), ("robot", "rotors"), ("plant", "mujoco_model")):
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


def controller_labels(sc: dict) -> list[str]:
    """Each controller's label in a validated scenario: its ``name``, else its kind and 1-based position
    (``"suction 2"``), the names runs and sweeps select it by."""
    return [c["name"] or f"{c['kind']} {i + 1}" for i, c in enumerate(sc["controllers"])]


def check_joints(sc: dict, n: int) -> None:
    """The per-joint values of a validated scenario against the robot's ``n`` joints (one :class:`ScenarioError`
    naming the key), before anything is built."""
    _joint_lengths(PLANT_KEYS, "plant", sc["plant"], n)
    for i, c in enumerate(sc["controllers"]):
        if c["kind"] in CONTROLLER_KEYS:  # an external kind's values are its constructor's to check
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


