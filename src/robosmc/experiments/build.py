"""A validated scenario (:mod:`robosmc.experiments.scenario`) turned into objects.

:func:`build` makes the robot model, the plant (Pinocchio or MuJoCo), the
trajectory and every controller; an error raised while building names the
scenario key it comes from.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..controllers import (PD, AdaptiveSliding, ComputedTorque, EstimatingSuction, LKCController, as_controller,
                           SuctionController,
                           SuperTwisting)
from ..errors import InvalidParameter, RobosmcError
from ..feasibility import degrees_hint, motion_problems
from ..models import Perturbation, RobotModel, file_torque_limits, from_mjcf, from_urdf, load
from ..models.third_party import ROBOTS as EXAMPLE_ROBOTS, ROTORS, example_robot, example_robot_path
from ..simulation import PayloadChange, Plant, StructuralMode
from ..trajectories import Cycloidal, Quintic, Sequence, Sinusoid, lkc_trajectory
from ..design.certifiable import Refusal, largest_certifiable, printed_factor
from ..cartesian import cartesian_trajectory
from ..design.tool_tip import ToolFrame
from ..estimation import shrunk_to
from ..uncertainty import ModelUncertainty, NominalFriction, UncertaintyTooLarge, direction_part
from . import registry
from .budget import KIND_ONLY, Budget, check_budget
from .designs import DesignCache, fingerprint
from .schema import ScenarioError, defaults_of
from .scenario import CONTROLLER_KEYS, check_joints, controller_labels

@dataclass
class Built:
    """A scenario turned into objects."""

    model: RobotModel
    plant: Plant
    trajectory: object
    controllers: dict
    perturbation: Perturbation
    # label -> Refusal: suction controllers whose declaration was refused
    refused: dict = field(default_factory=dict)
    # the [tool] frame whose tube each certified run states (design.tool_tip.ToolFrame), or None
    tool: object = None


def build_robot(r: dict, plant: dict | None = None) -> RobotModel:
    """The robot model of a ``[robot]`` table; in a MuJoCo scenario of a bundled robot (``plant``'s engine
    ``"mujoco"``, no ``mujoco_model`` of its own), the bundled MuJoCo export MuJoCo simulates, read by Pinocchio:
    the export differs from the URDF where MuJoCo needs every body strictly physical (lkc3's rods carry 1e-6
    kg m² about their axes), and a controller told the URDF would not be told that difference."""
    if r["model"] is not None:
        if plant is not None and plant["engine"] == "mujoco" and plant["mujoco_model"] is None:
            from ..models import bundled_path

            export = bundled_path(r["model"]).with_name(f"mujoco_{r['model']}.xml")
            if export.is_file():  # else the plant is refused, naming the missing export
                return from_mjcf(export, name=r["model"], tip_frame=r["tip_frame"])
        return load(r["model"], tip_frame=r["tip_frame"])
    if r.get("example") is not None:  # a dynamics-only copy of the package's URDF (models.third_party)
        return example_robot(r["example"], tip_frame=r["tip_frame"])[0]
    if r["urdf"] is not None:
        return from_urdf(r["urdf"], tip_frame=r["tip_frame"], check_physical=r["check_physical"],
                         continuous=r["continuous"], rotors=r["rotors"])
    return from_mjcf(r["mjcf"], tip_frame=r["tip_frame"], check_physical=r["check_physical"])


def _example_tip(robot: dict) -> str | None:
    """The payload's body of an ``example-robot-data`` arm (its last link), else ``None`` (the file's own)."""
    return EXAMPLE_ROBOTS[robot["example"]][2] if robot.get("example") else None


def build_trajectory(tr: dict, model: RobotModel, path: str = "trajectory"):
    """The trajectory of a ``[trajectory]`` table for ``model`` (a Cartesian motion is solved on its
    kinematics, :func:`~robosmc.cartesian.cartesian_trajectory`)."""
    kind, n = tr["kind"], model.n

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
                        None if tr["phase"] is None else tuple(tr["phase"]), tr["duration"] or 1.0, tr["period"])
    if kind == "cartesian":
        need("start", "positions")
        return cartesian_trajectory(
            model, tr["start"], tr["positions"], frame=tr["frame"], orientations=tr["orientations"],
            orientation=tr["orientation"], durations=tr["durations"], time_scaling=tr["time_scaling"],
            path=tr["path"], velocity_limits=tr["velocity_limits"], acceleration_limits=tr["acceleration_limits"],
            time_factor=tr["time_factor"], smoothing=tr["smoothing"])
    need("waypoints", "durations")
    return Sequence(tuple(map(tuple, tr["waypoints"])), tuple(tr["durations"]), tr["profile"])


class SinusoidalDisturbance:
    """``d_j(t) = Σ amplitude sin(2π frequency t + phase)`` on the listed joints (picklable)."""

    def __init__(self, n: int, terms: list[dict]) -> None:
        self.n, self.terms = n, terms

    @property
    def amplitude_bound(self):
        """``Σ |amplitude|`` per joint: the largest torque it applies (N m)."""
        out = np.zeros(self.n)
        for term in self.terms:
            out[term["joint"] - 1] += abs(term["amplitude"])
        return out

    def __call__(self, t, q, qd, rng):
        d = np.zeros(self.n)
        for term in self.terms:
            d[term["joint"] - 1] += term["amplitude"] * np.sin(2 * np.pi * term["frequency"] * t + term["phase"])
        return d


def build_mujoco_plant(pl: dict, robot: dict, model: RobotModel, path: str = "plant") -> tuple:
    """A :class:`~robosmc.simulation.MujocoPlant` for ``engine = "mujoco"``: the file's bodies, perturbed by the
    table's factors or seeded draw as a Pinocchio plant would be (the payload is MuJoCo's own body)."""
    from ..models import bundled_path
    from ..simulation import MujocoPlant

    for key, default in (("modes", []), ("disturbance", []), ("actuator_lag", 0.0), ("torque_limits", None),
                         ("viscous_friction", None), ("coulomb_friction", None)):
        if pl[key] not in (default,):  # the MuJoCo file's own friction, damping and actuator ranges are the truth
            raise ScenarioError(f"{path}.{key}: not supported with engine = 'mujoco' (the model file's own values "
                                f"apply; edit the file, or plant.damping / plant.armature)")
    full = build_perturbation(pl, model.n, path)  # the file's bodies perturbed; the payload is MuJoCo's own body
    if full.armature:
        raise ScenarioError(f"{path}.random.armature: not supported with engine = 'mujoco' (give the rotor "
                            f"inertia as plant.armature)")
    links = Perturbation(full.mass, full.com, full.inertia, full.length, 0.0, full.payload_offset)
    file = pl["mujoco_model"] or robot["mjcf"] or robot["urdf"]
    if file is None and robot.get("example") is not None:
        file = str(example_robot_path(robot["example"]))
    if file is None:
        file = str(bundled_path(robot["model"]).with_name(f"mujoco_{robot['model']}.xml"))
    n = model.n
    # the robot's URDF read by MuJoCo lacks the rotors' armature an SRDF gave the model (a plant file of its own,
    # plant.mujoco_model, keeps its own)
    rotors = pl["mujoco_model"] is None and (robot.get("example") in ROTORS or robot.get("rotors") is not None)
    try:
        plant = MujocoPlant(file, integrator=pl["mujoco_integrator"], timestep=pl["mujoco_timestep"],
                           payload=full.payload, payload_offset=tuple(np.broadcast_to(pl["payload_offset"], (3,))),
                           tip_body=robot["tip_frame"] or _example_tip(robot),
                           armature=np.broadcast_to(pl["armature"], (n,)) if pl["armature"] is not None
                           else model.armature if rotors else None,
                           damping=None if pl["damping"] is None else np.broadcast_to(pl["damping"], (n,)),
                           delay_samples=pl["delay_samples"], perturbation=links,
                           position_noise=pl["position_noise"], velocity_noise=pl["velocity_noise"],
                           position_quantization=pl["position_quantization"],
                           initial_torque=pl["initial_torque"] or None)
    except RobosmcError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    return plant, full


def build_perturbation(pl: dict, n: int, path: str = "plant") -> Perturbation:
    """The true robot's perturbation of a ``[plant]`` table: explicit factors, or a seeded draw; with its
    payload."""
    if pl["random"] is not None:
        rnd = pl["random"]
        g = np.random.default_rng(rnd["seed"])
        pert = Perturbation.random(n, g, mass=rnd["mass"], com=rnd["com"],
                                   inertia=rnd["inertia"], length=rnd["length"], payload=tuple(rnd["payload"]),
                                   payload_offset=tuple(np.broadcast_to(pl["payload_offset"], (3,))))
        if rnd["links"] > 0:  # the whole parameter vector of each link by one factor
            if rnd["links"] >= 1:
                raise ScenarioError(f"{path}.random.links: must be < 1, got {rnd['links']}")
            f = g.uniform(1 - rnd["links"], 1 + rnd["links"], n)
            pert = Perturbation(tuple(np.multiply(pert.mass, f)), pert.com, tuple(np.multiply(pert.inertia, f)),
                                pert.length, pert.payload, pert.payload_offset)
        if rnd["armature"] > 0:  # each joint's rotor inertia by its own factor (drawn after the links')
            if rnd["armature"] >= 1:
                raise ScenarioError(f"{path}.random.armature: must be < 1, got {rnd['armature']}")
            a = g.uniform(1 - rnd["armature"], 1 + rnd["armature"], n)
            pert = Perturbation(pert.mass, pert.com, pert.inertia, pert.length, pert.payload, pert.payload_offset,
                                tuple(a))
        if pl["payload"]:
            pert = Perturbation(pert.mass, pert.com, pert.inertia, pert.length, pert.payload + pl["payload"],
                                pert.payload_offset, pert.armature)
    else:
        f = pl["perturbation"]
        pert = Perturbation.uniform(n, mass=f.get("mass", 1.0), com=f.get("com", 1.0),
                                    inertia=f.get("inertia", 1.0),
                                    length=f.get("length", 1.0), payload=pl["payload"],
                                    payload_offset=tuple(np.broadcast_to(pl["payload_offset"], (3,))))
    return pert


def build_plant(pl: dict, model: RobotModel, seed_path: str = "plant") -> tuple[Plant, Perturbation]:
    """The plant of a ``[plant]`` table, and the perturbation that made its true model."""
    n = model.n
    if pl["armature"] is not None or pl["damping"] is not None:
        raise ScenarioError(f"{seed_path}.armature/damping: only with engine = 'mujoco'")
    pert = build_perturbation(pl, n, seed_path)
    true = pert.apply(model)
    modes = [None] * n
    for i, m in enumerate(pl["modes"]):
        if not 1 <= m["joint"] <= n:
            raise ScenarioError(f"{seed_path}.modes[{i}].joint: must be in 1..{n}, got {m['joint']}")
        modes[m["joint"] - 1] = StructuralMode(m["frequency"], m["damping_ratio"], m["motor_inertia"])
    for i, d in enumerate(pl["disturbance"]):
        if not 1 <= d["joint"] <= n:
            raise ScenarioError(f"{seed_path}.disturbance[{i}].joint: must be in 1..{n}, got {d['joint']}")
    file = pl["file_friction"]
    limits = pl["torque_limits"] or (file_torque_limits(true) if pl["file_limits"] else None)
    extra = {k: 0.0 if pl[k] is None else pl[k] for k in ("viscous_friction", "coulomb_friction")}
    plant = Plant(true, viscous_friction=np.add(extra["viscous_friction"], true.viscous_friction if file else 0.0),
                  coulomb_friction=np.add(extra["coulomb_friction"], true.coulomb_friction if file else 0.0),
                  coulomb_velocity_scale=pl["coulomb_velocity_scale"], torque_limits=limits,
                  actuator_lag=pl["actuator_lag"], delay_samples=pl["delay_samples"], modes=tuple(modes),
                  disturbance=SinusoidalDisturbance(n, pl["disturbance"]) if pl["disturbance"] else None,
                  position_noise=pl["position_noise"], velocity_noise=pl["velocity_noise"],
                  position_quantization=pl["position_quantization"], initial_torque=pl["initial_torque"] or None)
    return plant, pert


def build_uncertainty(u: dict, model: RobotModel) -> ModelUncertainty:
    """The declaration of a ``[controllers.uncertainty]`` table."""
    common = dict(payload=u["payload"], payload_offset=tuple(np.broadcast_to(u["payload_offset"], (3,))),
                  viscous=u["viscous"], coulomb=u["coulomb"], disturbance=u["disturbance"],
                  file_friction=u["file_friction"], friction_margin=u["friction_margin"])
    make = ModelUncertainty.links if u["kind"] == "links" else ModelUncertainty.intervals
    own = {k: u[k] if u.get(k) is not None else defaults_of(make)[k]  # a key of one kind only: unset unless given
           for k in KIND_ONLY[u["kind"]]}
    unc = make(model, u["inertia"], **own, **common) if u["kind"] == "links" else make(model, inertia=u["inertia"],
                                                                                        **own, **common)
    unc = unc if u.get("box") is None else _within_box(unc, u["box"])
    pieces = u.get("pieces", 1)
    if pieces > 1 and unc.payload == 0:
        raise ScenarioError(f"uncertainty.pieces = {pieces} splits the payload's interval, and "
                            f"uncertainty.payload is 0: declare a payload (> 0 kg) or leave pieces at 1")
    return unc if pieces == 1 else unc.in_pieces(pieces)


def scaled_box(u: dict, model: RobotModel, factor: float, part: str | None = None) -> list:
    """A ``[controllers.uncertainty]`` table's ``box`` with the half-widths of ``part``'s directions (every
    direction's: ``None``) times ``factor`` about the same centres: the declared-from-data set made smaller (its
    prior's keys stay, or the box would move with them)."""
    if not 0 <= factor <= 1:
        raise InvalidParameter(f"a declared-from-data box can only be made smaller (factor in [0, 1]), got "
                               f"{factor!r}: widen the prior and declare again")
    labels = build_uncertainty({**u, "box": None}, model).labels
    box = np.asarray(u["box"], dtype=float)
    mid, half = box.mean(axis=1), 0.5 * (box[:, 1] - box[:, 0])
    f = np.array([factor if part in (None, direction_part(lab)) else 1.0 for lab in labels])
    return np.column_stack([mid - f * half, mid + f * half]).tolist()


def _within_box(unc: ModelUncertainty, box) -> ModelUncertainty:
    """``unc`` shrunk to a ``box`` table (``[lo, hi]`` per direction, :func:`~robosmc.estimation.shrunk_to`)."""
    box = np.asarray(box, dtype=float)
    m = unc.weights.size
    if box.shape != (m, 2):
        raise ScenarioError(f"uncertainty.box: must have one [lo, hi] row per declared direction ({m}: "
                            f"{list(unc.labels)}), got shape {box.shape}")
    if np.any(box[:, 0] < -1) or np.any(box[:, 1] > 1) or np.any(box[:, 0] > box[:, 1]):
        raise ScenarioError(f"uncertainty.box: each row must satisfy -1 <= lo <= hi <= 1, got {box.tolist()}")
    return shrunk_to(unc, box[:, 0], box[:, 1], word="identified")


def build_suction(c: dict, model: RobotModel, traj, horizon: float, designs: DesignCache | None = None,
                  key: str | None = None, unc: ModelUncertainty | None = None):
    """A suction controller, or, when its declaration is refused, the :class:`~robosmc.design.Refusal` with the
    largest declaration that would certify (the other controllers of the scenario still run).

    ``designs``: where a design (or refusal) made for the same ``key``
    (:func:`~robosmc.experiments.designs.fingerprint`)
    is reused from, and this one kept. ``unc``: the declaration to design for, instead of the table's."""
    known = designs.get(key) if designs is not None else None
    if isinstance(known, Refusal):
        return known
    unc = build_uncertainty(c["uncertainty"], model) if unc is None else unc
    try:
        if c["estimation"] is not None:  # its designs follow the estimate: none is shared
            e = c["estimation"]
            # each redesign tabulates the motion (past its end a tick's gains are computed on line, which keeps
            # redesigns short), but never beyond the run: a run shorter than its motion tabulates the run alone,
            # within the work budget's estimate (a 5e5-s motion in a 0.01-s run asked for 26 GiB)
            return EstimatingSuction(unc, traj, horizon=min(horizon, traj.duration), bandwidth=c["bandwidth"],
                                     period=c["period"], surface=c["surface"],
                                     gains=c["gains"], bounds=c["bounds"], balance=c["balance"], eta=c["eta"],
                                     scaling=c["scaling"], structure=c["structure"] or None,
                                     structural_frequency=c["structural_frequency"],
                                     sampling_delay=c["sampling_delay"], vacuous_tolerance=c["vacuous_tolerance"],
                                     acceleration_max=e["acceleration_max"], discretisation=e["discretisation"],
                                     shrink=e["shrink"], redesign_period=e["redesign_period"],
                                     events=tuple(e["events"]), reopen=e["reopen"])
        ctrl = SuctionController(unc, traj, bandwidth=c["bandwidth"], period=c["period"], surface=c["surface"],
                                 gains=c["gains"], bounds=c["bounds"], balance=c["balance"], eta=c["eta"],
                                 scaling=c["scaling"], structure=c["structure"] or None,
                                 horizon=None if c["cyclic"] else horizon, cyclic=c["cyclic"],
                                 structural_frequency=c["structural_frequency"],
                                 sampling_delay=c["sampling_delay"], vacuous_tolerance=c["vacuous_tolerance"],
                                 design=known)
    except UncertaintyTooLarge as exc:
        refusal = largest_certifiable(unc, traj, period=c["period"], bounds=c["bounds"],
                                      structure=c["structure"] or None, scaling=c["scaling"],
                                      bandwidth=c["bandwidth"], delay=c["sampling_delay"])
        if refusal is None:  # the search (every stride-th tick) did not meet the state the controller refused at
            raise ScenarioError(f"refused: {exc} (no smaller certifiable declaration was found)") from exc
        if designs is not None:
            designs.put(key, refusal)
        return refusal
    if designs is not None and known is None:
        designs.put(key, ctrl.design)
    return ctrl


def uncertified_suction(c: dict, model: RobotModel, traj, horizon: float, refusal: Refusal):
    """A refused suction controller run for comparison (``on_refusal = "uncertified"``): designed for the
    largest certifiable declaration, ``refusal.largest_scale`` times the declared one, and marked
    ``uncertified`` (its run states no certificate: the plant may lie outside that smaller set)."""
    c = {**c, "estimation": None}
    ctrl = build_suction(c, model, traj, horizon, unc=build_uncertainty(c["uncertainty"], model).scaled(
        refusal.largest_scale))
    ctrl.uncertified = (f"designed for {printed_factor(refusal.largest_scale)}x the declared set, which was "
                        f"refused ({refusal.term}); no certificate is stated for the declared set")
    return ctrl


def build_controller(c: dict, model: RobotModel, traj, horizon: float, path: str,
                     designs: DesignCache | None = None,
                     key: str | None = None):
    """One controller of a ``[[controllers]]`` table; errors name the table. ``designs``, ``key``: a suction
    controller's shared design (:func:`build_suction`)."""
    kind = c["kind"]
    try:
        if kind not in CONTROLLER_KEYS:  # an external kind (experiments.registry), checked by the loader
            unc = build_uncertainty(c["uncertainty"], model) if c.get("uncertainty") is not None else None
            try:
                return as_controller(registry.make(c, model, traj, horizon, unc))  # the contract's path
            except (RobosmcError, ArithmeticError, np.linalg.LinAlgError):
                raise
            except Exception as exc:  # the user's constructor: its own message, where it came from
                raise ScenarioError(f"{path}: {kind} raised {type(exc).__name__}: {exc}") from exc
        if kind == "pd":
            return PD(model, traj, bandwidth=c["bandwidth"], period=c["period"],
                      gravity_compensation=c["gravity_compensation"])
        if kind == "computed-torque":
            return ComputedTorque(model, traj, bandwidth=c["bandwidth"], period=c["period"],
                                  integral=c["integral"],
                                  Kv=c["Kv"], Kp=c["Kp"], Ki=c["Ki"],
                                  friction=NominalFriction.of_file(model) if c["file_friction"] else None)
        if kind == "suction":
            return build_suction(c, model, traj, horizon, designs, key)
        if kind == "adaptive":
            return AdaptiveSliding(build_uncertainty(c["uncertainty"], model), traj, bandwidth=c["bandwidth"],
                                   period=c["period"], adaptation_rate=c["adaptation_rate"],
                                   dead_zone=c["dead_zone"], samples=c["samples"])
        if kind == "super-twisting":
            return SuperTwisting(build_uncertainty(c["uncertainty"], model), traj, bandwidth=c["bandwidth"],
                                 period=c["period"], L=c["L"], k1=c["k1"], k2=c["k2"])
        return LKCController(model, traj, fast_period=c["fast_period"], slow_period=c["slow_period"], Kv=c["Kv"],
                             Kp=c["Kp"], ks=c["ks"], ko=c["ko"], Delta=c["Delta"], gamma=c["gamma"],
                             precompute=c["precompute"], horizon=horizon)
    except RobosmcError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    except (ArithmeticError, np.linalg.LinAlgError) as exc:  # the design's numbers left the representable range
        raise ScenarioError(f"{path}: its design overflowed ({type(exc).__name__}: {exc}); check the scale of its "
                            f"numbers and of the trajectory's") from exc


def check_motion(sc: dict, model: RobotModel, traj) -> None:
    """A desired motion the robot cannot follow (:func:`robosmc.feasibility.motion_problems`, against the file's
    position and velocity limits and the torque limits the plant applies) is refused before any run, naming the
    joint, the time and the limit, and what to change."""
    pl = sc["plant"]
    limits = pl["torque_limits"] or (file_torque_limits(model) if pl["file_limits"] else None)
    found = motion_problems(model, traj, limits, until=sc["duration"])
    if found:
        more = f" ({len(found) - 1} more: {'; '.join(str(p) for p in found[1:3])})" if len(found) > 1 else ""
        raise ScenarioError(f"trajectory: no controller can follow this motion on {model.name}: {found[0]}"
                            f"{more}{degrees_hint(found)}; change the motion, or set "
                            f"trajectory.check_limits = false to run it anyway")


def _plant_of(sc: dict, model: RobotModel) -> tuple:
    """The scenario's plant and its perturbation; with ``plant.pickup``, the plant that picks the payload up then
    (:class:`~robosmc.simulation.PayloadChange`: the same links, the payload added from that time on)."""
    pl = sc["plant"]

    def make(table):
        if table["engine"] == "mujoco":
            return build_mujoco_plant(table, sc["robot"], model)
        return build_plant(table, model)

    plant, pert = make(pl)
    if pl["pickup"] is None:
        return plant, pert
    after, _ = make(dict(pl, payload=pl["payload"] + pl["pickup"]["payload"]))
    return PayloadChange(plant, after, pl["pickup"]["time"]), pert


def build(sc: dict, budget: Budget | None = None, designs: DesignCache | None = None, *,
          only=None) -> Built:
    """Objects from a validated scenario; errors name the key they come from. The work the scenario asks for is
    checked against ``budget`` (:func:`~robosmc.experiments.budget.check_budget`) once the robot is known,
    before any controller tabulates its design. ``designs``: suction designs shared with other scenarios
    (a sweep's other plants; :class:`~robosmc.experiments.designs.DesignCache`). ``only``: the labels of the
    controllers to build (the others are neither built nor designed); default all."""
    labels = controller_labels(sc)
    if only is not None:
        unknown = [x for x in only if x not in labels]
        if unknown or not only:
            raise ScenarioError(f"controllers to run: {unknown or 'none'} not among the scenario's {labels}")
    try:
        model = build_robot(sc["robot"], sc["plant"])
    except RobosmcError as exc:
        raise ScenarioError(f"robot: {exc}") from exc
    check_joints(sc, model.n)
    check_budget(sc, model.n, budget)
    key = "tool.frame" if sc["tool"]["frame"] else "trajectory.frame"
    try:
        frame = sc["tool"]["frame"] or (sc["trajectory"]["frame"] or model.tip_frame
                                         if sc["trajectory"]["kind"] == "cartesian" else None)
        tool = None if frame is None else ToolFrame(model, frame)  # a Cartesian motion's frame by default
    except RobosmcError as exc:
        raise ScenarioError(f"{key}: {exc}") from exc
    try:
        traj = build_trajectory(sc["trajectory"], model)
    except ScenarioError:
        raise
    # e.g. a constructor's own check: the message names the parameter
    except (RobosmcError, ArithmeticError) as exc:
        raise ScenarioError(f"trajectory: {exc}") from exc
    try:
        plant, pert = _plant_of(sc, model)
    except ScenarioError:
        raise
    except RobosmcError as exc:
        raise ScenarioError(f"plant: {exc}") from exc
    if sc["trajectory"]["check_limits"]:
        check_motion(sc, model, traj)
    ctrls, refused = {}, {}
    for i, (c, label) in enumerate(zip(sc["controllers"], labels)):
        if only is not None and label not in only:
            continue
        if label in ctrls:
            raise ScenarioError(f"controllers[{i}].name: {label!r} is used twice")
        if label in refused:
            raise ScenarioError(f"controllers[{i}].name: {label!r} is used twice")
        key = fingerprint(sc, c) if designs is not None and c["kind"] == "suction" else None
        made = build_controller(c, model, traj, sc["duration"], f"controllers[{i}]", designs, key)
        if isinstance(made, Refusal):
            refused[label] = made
            if c["kind"] == "suction" and c["on_refusal"] == "uncertified" and made.largest_scale > 0:
                ctrls[f"{label} (uncertified)"] = uncertified_suction(c, model, traj, sc["duration"], made)
        else:
            ctrls[label] = made
    return Built(model=model, plant=plant, trajectory=traj, controllers=ctrls, perturbation=pert, refused=refused,
                 tool=tool)
