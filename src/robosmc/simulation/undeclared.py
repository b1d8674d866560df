"""What the plant has that the controller was not told: listed per joint and kind, never silent.

A certificate holds for the set its controller declared (docs/theory.md
§3.2); an effect of the plant outside that set voids it. :func:`undeclared`
compares a plant with what a controller was told and lists every such
effect: friction (viscous and Coulomb, or MuJoCo's damping and
frictionloss) above the declared bounds, rotor inertia outside the declared
range, a transport delay beyond the declared ``sampling_delay`` (the
suction certificate covers the hold and the declared delay,
:mod:`robosmc.design.delay`; a controller that declares none is told of
none), structural modes
below the declared lowest one (or any, if none was declared), an actuator
lag, torque saturation below the limits the controller knows (it voids its
certificate where its command exceeds them), sensor noise and quantisation, and an external
disturbance above the declared bound, joint limits of a MuJoCo plant that the
desired motion reaches (``joint_limit``: the limit's constraint force then
acts on the arm; a limit the run itself reaches voids the certificate there,
:mod:`~robosmc.simulation.certified`), a MuJoCo plant whose own integration
(time step, integrator, constraint-based friction) moves the arm from the
continuous motion by more than the controller's margin η absorbs
(``integration``), and true inertial parameters outside the declared box:
read from a Pinocchio plant (``inertial_parameters``: the true parameter
vector is not ``θ̂ + Σ_d c_d w_d φ_d`` for any ``|c_d| <= 1``, a bounded
least-squares fit, residual beyond rounding), and tested through the
dynamics of any other plant, MuJoCo's or a user's
(``rigid_body_dynamics``: its ``R(q) q̈ + h(q, q̇)`` at sampled states
against ``Y(q, q̇, q̈) θ`` over the same box; the payload's mass and
point and the bodies all enter it; the armature is compared on its own; a payload change,
:class:`~robosmc.simulation.PayloadChange`, is checked in each phase). Controllers that declare nothing
(PD, computed torque, LKC) are told none of it: every effect is listed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter
from .pickup import PayloadChange

#: the kinds of effect :func:`undeclared` reports
KINDS = ("inertial_parameters", "rigid_body_dynamics", "joint_limit", "viscous_friction", "coulomb_friction",
         "armature", "delay", "structural_mode", "actuator_lag",
         "saturation", "sensor_noise", "quantization", "disturbance", "integration", "discretisation")


@dataclass(frozen=True)
class Undeclared:
    """One effect of the plant the controller was not told of.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    joint : int or None
        The joint (1-based), or ``None`` for the whole arm (delay).
    plant : float
        The plant's value (its unit: N·m·s/rad, N·m, kg·m², s, Hz, ...); for
        friction and rotor inertia, its deviation from the controller's model;
        for ``inertial_parameters``, the largest residual of the link's parameters; for
        ``rigid_body_dynamics``, the largest torque (N·m) on the joint that no member of the declared set
        explains at the sampled states (``nan``: the plant could not be checked).
    declared : float
        What the controller declared (0 when nothing).
    """

    kind: str
    joint: int | None
    plant: float
    declared: float

    def to_dict(self) -> dict:
        """Plain JSON: a value that is not a finite number (an unbounded disturbance, an unchecked plant) is
        ``None``."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in vars(self).items()}

    def __str__(self) -> str:
        where = f"joint {self.joint}" if self.joint else "all joints"
        return f"{self.kind} on {where}: plant {self.plant:.4g}, declared {self.declared:.4g}"


def _told(controller) -> dict:
    """What a controller declared: per joint friction, disturbance, rotor range; delay; lowest mode."""
    n = controller.n
    unc = getattr(controller, "uncertainty", None)
    zero = np.zeros(n)
    if unc is None:
        model = getattr(controller, "model", None)
        fr = getattr(controller, "friction", None)  # computed torque with the file's friction compensated
        known = (zero, zero) if fr is None else (fr.viscous, fr.coulomb)
        return {"viscous": zero, "coulomb": zero, "viscous_model": known[0], "coulomb_model": known[1],
                "disturbance": zero,
                "armature": (None if model is None else model.armature, zero), "delay": 0.0, "mode": None,
                "limits": None}
    d = unc.declaration
    half = d.armature_range / 2 if d.kind == "links" else zero
    rel = (d.armature if d.kind == "links" else 0.0) * unc.nominal.armature
    fr = unc.friction  # the modelled friction: the plant's may differ from it by the margin plus the extra bounds
    return {"viscous": unc.viscous + fr.margin * fr.viscous, "coulomb": unc.coulomb + fr.margin * fr.coulomb,
            "viscous_model": fr.viscous, "coulomb_model": fr.coulomb, "disturbance": unc.disturbance,
            "armature": (unc.nominal.armature, half + rel), "delay": float(getattr(controller,
                                                                                   "sampling_delay", 0.0)),
            "mode": getattr(controller, "structural_frequency", None),
            "limits": getattr(controller, "torque_limits", None)}


def _plant_effects(plant) -> dict:
    """What the plant has, per joint, in the same terms (``Plant`` or ``MujocoPlant``)."""
    n = plant.n
    zero = np.zeros(n)
    mujoco = hasattr(plant, "model") and hasattr(plant.model, "dof_damping")
    if mujoco:
        m = plant.model
        viscous, coulomb = np.array(m.dof_damping, dtype=float), np.array(m.dof_frictionloss, dtype=float)
        armature = np.array(m.dof_armature, dtype=float)
        modes, lag, quant = [], 0.0, zero
    else:
        viscous, coulomb = plant.viscous_friction, plant.coulomb_friction
        armature = plant.model.armature
        modes = [(j + 1, md.frequency) for j, md in enumerate(plant.modes) if md is not None]
        lag, quant = plant.actuator_lag, plant.position_quantization
    disturbance = getattr(plant.disturbance, "amplitude_bound", None)
    return {"viscous": viscous, "coulomb": coulomb, "armature": armature, "modes": modes, "lag": lag,
            "quantization": quant, "noise": np.maximum(plant.position_noise, plant.velocity_noise),
            "limits": plant.torque_limits, "disturbance": disturbance,
            "has_disturbance": plant.disturbance is not None}


def box_residual(D: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``b - D x`` at the least-squares ``x`` in the box ``|x_i| <= 1``: what of ``b`` the set ``{D x}`` misses.

    The unconstrained least-squares point when it lies in the box (the
    problem is convex, so it is then the bounded optimum too, and SciPy,
    0.2 s to import, is not needed); else SciPy's bounded least squares.
    """
    x = np.linalg.lstsq(D, b, rcond=None)[0]
    if np.abs(x).max(initial=0.0) > 1.0:
        from scipy.optimize import lsq_linear

        x = lsq_linear(D, b, bounds=(-1.0, 1.0), method="bvls", tol=1e-14).x
    return b - D @ x


def _declared_box(controller):
    """``(θ̂, D W)`` of what ``controller`` declared of the links' parameters (the first ``10 n`` of
    :meth:`~robosmc.models.RobotModel.parameters`; the armature is compared on its own): its set's, or its
    model's point (``D W = None``)."""
    unc = getattr(controller, "uncertainty", None)
    if unc is None:
        return controller.model.parameters()[: 10 * controller.n], None
    links = 10 * unc.n
    return unc.theta[:links], (unc.link_directions * unc.weights if unc.weights.size else None)


def _outside_set(plant, controller) -> list[Undeclared]:
    """The plant's inertial parameters outside the declared box: read from a Pinocchio plant (per link, the
    worst residual), tested through the dynamics of any other plant that can give them
    (:func:`_outside_dynamics`)."""
    if not hasattr(controller, "model"):
        return []
    true_model = getattr(plant, "model", None)
    if true_model is None or not hasattr(true_model, "parameters"):
        return _outside_dynamics(plant, controller)
    theta = true_model.parameters()[: 10 * plant.n]
    nominal, box = _declared_box(controller)
    resid = theta - nominal if box is None else box_residual(box, theta - nominal)
    n = plant.n
    out = []
    for l in range(n):
        r = np.abs(resid[10 * l : 10 * l + 10]).max()
        scale = max(np.abs(theta[10 * l : 10 * l + 10]).max(), 1e-12)
        if r > 1e-9 * scale:
            out.append(Undeclared("inertial_parameters", l + 1, float(r), 0.0))
    return out


#: sampled states of :func:`_outside_dynamics` (each gives n equations in the 11 n parameters: 40 states are
#: more than three equations per parameter)
DYNAMICS_SAMPLES = 40
#: the torque no member of the declared set explains, relative to the largest sampled torque, above which it is
#: reported: two engines agree to 1e-12 of it (tests/test_mujoco.py), a 1 g payload on a 1 kg arm is 1e-3
DYNAMICS_RTOL = 1e-8


def dynamics_states(controller, samples: int = DYNAMICS_SAMPLES, seed: int = 0):
    """``(q, q̇, q̈)`` rows, ``(samples, n)`` each, where :func:`_outside_dynamics` compares a plant with the
    declared set: uniform over the desired motion's range of each joint widened by 0.5 rad, and speeds and
    accelerations up to the motion's largest plus 1 (rad/s, rad/s²); seeded, so a report is reproducible."""
    n = controller.n
    rng = np.random.default_rng(seed)
    traj = getattr(controller, "trajectory", None)
    if traj is None:
        lo, hi, v, a = -np.pi * np.ones(n), np.pi * np.ones(n), np.ones(n), np.ones(n)
    else:
        q_d, qd_d, qdd_d = traj.evaluate(np.linspace(0.0, traj.duration, 200))
        lo, hi = q_d.min(axis=0) - 0.5, q_d.max(axis=0) + 0.5
        v, a = np.abs(qd_d).max(axis=0) + 1.0, np.abs(qdd_d).max(axis=0) + 1.0
    return (rng.uniform(lo, hi, (samples, n)), rng.uniform(-v, v, (samples, n)), rng.uniform(-a, a, (samples, n)))


def _outside_dynamics(plant, controller) -> list[Undeclared]:
    """``rigid_body_dynamics``: per joint, the torque of ``plant.rigid_body_torque`` (``R q̈ + h`` of its bodies,
    no armature or friction) that no links' parameter vector of the declared box explains at the sampled states
    (:func:`dynamics_states`); the plant's payload (its mass and point) and its bodies' masses, centres and
    inertias all enter it, and so does a kinematics other than the controller's. A plant that cannot give that
    torque is reported as not checked (``plant = nan``), never passed."""
    n = plant.n
    if not hasattr(plant, "rigid_body_torque"):
        return [Undeclared("rigid_body_dynamics", None, float("nan"), 0.0)]
    model = controller.model
    nominal, box = _declared_box(controller)
    Q, V, A = dynamics_states(controller)
    Y = np.vstack([model.regressor(q, v, a)[:, : 10 * n] for q, v, a in zip(Q, V, A)])
    tau = np.concatenate([plant.rigid_body_torque(q, v, a) for q, v, a in zip(Q, V, A)])
    b = tau - Y @ nominal
    resid = (b if box is None else box_residual(Y @ box, b)).reshape(-1, n)
    worst = np.abs(resid).max(axis=0)
    tol = DYNAMICS_RTOL * max(np.abs(tau).max(), 1e-12)
    return [Undeclared("rigid_body_dynamics", j + 1, float(worst[j]), 0.0) for j in range(n) if worst[j] > tol]


def integration_states(controller, samples: int = DYNAMICS_SAMPLES, seed: int = 0):
    """``(q, q̇, q̈)`` rows where :func:`_integration` measures a plant's one-tick error: the states of
    :func:`dynamics_states`, and as many more on the desired path at rest (``q̇ = 0``) with accelerations
    drawn over the same range: a run starts and stops at rest, where the smoothed Coulomb law is stiffest and
    a step beyond RK4's stability shows (a state at rest holding still would not show it)."""
    q, v, a = dynamics_states(controller, samples, seed)
    traj = getattr(controller, "trajectory", None)
    rest = (q[:, :] if traj is None else traj.evaluate(np.linspace(0.0, traj.duration, samples))[0])
    a_rest = np.random.default_rng(seed + 1).uniform(-1.0, 1.0, a.shape) * np.abs(a).max(axis=0)
    return np.vstack([q, rest]), np.vstack([v, np.zeros_like(v)]), np.vstack([a, a_rest])


def _held_torque(plant, q, v, a) -> np.ndarray:
    """The rigid body's torque for ``(q, q̇, q̈)``: the plant's own (MuJoCo) or its model's."""
    if hasattr(plant, "rigid_body_torque"):
        return plant.rigid_body_torque(q, v, a)
    return plant.model.inverse_dynamics(q, v, a)


def _integration(plant, controller, integration=None) -> list[Undeclared]:
    """``integration``: per joint, the plant's one-tick integration error as an acceleration
    (``plant.integration_error``: a MuJoCo file's time step and integrator, constraint-based friction included,
    or the ``integration`` a Pinocchio plant is run with, :class:`~robosmc.simulation.protocol.Integration`,
    ``None`` for :func:`~robosmc.simulation.simulate`'s default, each against a finer one) at the states of
    :func:`integration_states` (the rigid body's torque for each state held), where it exceeds the controller's
    margin η (rad/s²): the sliding condition absorbs an acceleration error below η, not one above. A plant
    without ``integration_error`` or a rigid-body ``model`` (an n-th order system,
    :class:`~robosmc.simulation.NthOrderPlant`), one whose step does not divide the period (which
    :func:`~robosmc.simulation.simulate` refuses) or a controller without η is not checked here."""
    eta = getattr(controller, "eta", None)
    if not hasattr(plant, "integration_error") or eta is None or not hasattr(plant, "model"):
        return []
    eta = np.broadcast_to(np.asarray(eta, dtype=float), (plant.n,))
    T = controller.periods[0]
    if hasattr(plant, "steps_per_tick"):
        try:
            plant.steps_per_tick(T)
        except InvalidParameter:  # a step that does not divide the period: simulate() refuses the pair
            return []
        measure = plant.integration_error
    else:
        from .protocol import Integration

        how = Integration() if integration is None else integration
        measure = lambda q, v, tau, T: plant.integration_error(q, v, tau, T, how)  # noqa: E731
    states = list(zip(*integration_states(controller)))
    held = [_held_torque(plant, q, v, a) for q, v, a in states]
    errors = np.array([measure(q, v, tau, T) for (q, v, _), tau in zip(states, held)])
    worst = errors.max(axis=0)
    out = [Undeclared("integration", j + 1, float(worst[j]), float(eta[j])) for j in range(plant.n)
           if worst[j] > eta[j]]
    return out + _discretisation(controller, states, held, errors)


def _discretisation(controller, states, held, errors) -> list[Undeclared]:
    """``discretisation``: for a controller that estimates its parameters from measured intervals (an
    estimator with ``discretisation_bound``), the plant's one-tick integration error as a torque, ``|R̂(q)|
    |Δq̇| / T`` (N·m, the nominal inertia), against the estimator's slack ``ε`` for that tick's torque: an engine
    whose discrete step moves the measured mean acceleration by more makes a strip exclude the truth. Per joint,
    the state with the largest excess (plant: that torque error, declared: ``ε`` there). It is the engine's part
    alone; ``ε`` also covers the midpoint rule's ``O(T²)`` residual of the continuous motion."""
    est = getattr(controller, "estimator", None)
    if est is None or not hasattr(est, "discretisation_bound"):
        return []
    worst: dict = {}
    for (q, _, _), tau, err in zip(states, held, errors):
        with np.errstate(invalid="ignore"):  # an unstable step's infinite error stays infinite
            torque = np.nan_to_num(np.abs(est.model.mass_matrix(q)) @ err, nan=np.inf)
        eps = np.broadcast_to(est.discretisation_bound(tau), torque.shape)
        for j in np.flatnonzero(torque > eps):
            if j not in worst or torque[j] - eps[j] > worst[j][0] - worst[j][1]:
                worst[j] = (float(torque[j]), float(eps[j]))
    return [Undeclared("discretisation", int(j) + 1, *worst[j]) for j in sorted(worst)]


#: the RK4 substeps per control period :func:`resolving_integration` tries, in order, before ``solve_ivp``
SUBSTEPS = (1, 2, 5, 10, 20)
#: the stiff solver :func:`resolving_integration` falls back on: method, rtol, atol
STIFF_SOLVER = ("LSODA", 1e-6, 1e-9)


def resolving_integration(plant, controller, *, substeps=SUBSTEPS, stiff=STIFF_SOLVER) -> dict:
    """How to integrate a Pinocchio ``plant`` so that it is a faithful truth for ``controller`` (no
    ``integration`` in :func:`undeclared`): the fewest RK4 ``substeps`` that resolve it, else SciPy's stiff
    ``solve_ivp`` method ``stiff``. Returned as :func:`~robosmc.simulation.simulate`'s keywords, e.g.
    ``{"integrator": "rk4", "substeps": 1}``; pass them on with ``simulate(..., **found)`` and to
    :func:`undeclared` as ``integration=Integration.from_options(found)``.

    Parameters
    ----------
    plant : Plant
        The Pinocchio plant (an ODE plant with ``integration_error``).
    controller : Controller
        A controller with a margin ``eta`` (a suction controller).
    substeps : sequence of int
        The RK4 substeps per tick to try, fewest first.
    stiff : (str, float, float)
        ``solve_ivp``'s method, rtol and atol, tried last.

    Raises
    ------
    InvalidParameter
        If neither resolves it, with the error of the last tried.
    """
    from .protocol import Integration

    found: list = []
    tries = [{"integrator": "rk4", "substeps": int(k)} for k in substeps]
    tries.append({"integrator": "solve_ivp", "ivp_method": stiff[0], "ivp_rtol": stiff[1], "ivp_atol": stiff[2]})
    for options in tries:
        found = _integration(plant, controller, Integration.from_options(options))
        if not found:
            return options
    raise InvalidParameter(f"no integration tried resolves this plant for the controller (RK4 with {substeps[-1]} "
                           f"substeps per tick, solve_ivp {stiff[0]}): {'; '.join(str(u) for u in found)}; try "
                           f"more substeps, a tighter solve_ivp, or a larger margin eta")


#: the MuJoCo steps per control period :func:`resolving_timestep` tries, in order
STEPS_PER_TICK = (1, 2, 5, 10, 20, 40, 50, 100)


def resolving_timestep(path, controller, *, steps=STEPS_PER_TICK, **plant_kw) -> float:
    """The largest MuJoCo time step ``T/k`` (``k`` from ``steps``, ``T`` the controller's period) at which the
    file's plant moves the arm from the continuous motion by less than the controller's margin η absorbs (no
    ``integration`` in :func:`undeclared`): the step at which that file is a faithful truth for this controller.

    Parameters
    ----------
    path : path
        The MJCF (or URDF) file.
    controller : Controller
        A controller with a margin ``eta`` (a suction controller).
    steps : sequence of int
        The steps per period to try, fewest first.
    **plant_kw
        Passed to :class:`~robosmc.simulation.MujocoPlant` (payload, tip body, ...).

    Raises
    ------
    InvalidParameter
        If no step of ``steps`` resolves it, with the error at the finest.
    """
    from .mujoco_plant import MujocoPlant

    T = controller.periods[0]
    found = []
    for k in steps:
        found = [u for u in _integration(MujocoPlant(path, timestep=T / k, **plant_kw), controller)]
        if not found:
            return T / k
    raise InvalidParameter(f"{path}: no MuJoCo time step down to T/{steps[-1]} = {T / steps[-1]:.3g} s resolves "
                           f"the file for this controller: {'; '.join(str(u) for u in found)}; try a finer step, "
                           f"or a larger margin eta")


def _limits_reached(plant, controller) -> list[Undeclared]:
    """Joints whose desired motion leaves a MuJoCo plant's joint range (plant: the largest excursion, rad)."""
    m = getattr(plant, "model", None)
    traj = getattr(controller, "trajectory", None)
    if m is None or not hasattr(m, "jnt_limited") or traj is None:
        return []
    q_d = traj.evaluate(np.linspace(0.0, traj.duration, 400))[0]
    out = []
    for k in range(plant.n):
        j = int(m.dof_jntid[k])
        if m.jnt_limited[j]:
            lo, hi = m.jnt_range[j]
            over = max(float(lo - q_d[:, k].min()), float(q_d[:, k].max() - hi))
            if over > 0:
                out.append(Undeclared("joint_limit", k + 1, over, 0.0))
    return out


def _each_phase(plant: PayloadChange, controller, rtol: float, integration=None) -> list[Undeclared]:
    """:func:`undeclared` of each phase's plant, the larger of two reports of one effect kept (``nan``, not
    checked, wins)."""
    found: dict = {}
    for phase in (plant.before, plant.after):
        for u in undeclared(phase, controller, rtol=rtol, integration=integration):
            key = (u.kind, u.joint)
            if key not in found or not u.plant <= found[key].plant:
                found[key] = u
    return list(found.values())


def undeclared(plant, controller, *, rtol: float = 1e-9, integration=None) -> list[Undeclared]:
    """Every effect of ``plant`` outside what ``controller`` declared (see the module docstring).

    Parameters
    ----------
    plant : Plant, MujocoPlant or PayloadChange
        The simulated manipulator (a payload change: both phases' plants, each checked).
    controller : Controller
        Its declaration is read from ``uncertainty``, ``sampling_delay`` and
        ``structural_frequency`` where it has them; otherwise it declared nothing.
    rtol : float
        Relative slack before a plant value counts as above a declared bound (rounding).
    integration : Integration or None
        How a Pinocchio plant is integrated in the run (:func:`~robosmc.simulation.simulate`'s ``integrator``
        and ``substeps``; ``None``: its default, RK4 at one step per tick); a MuJoCo plant integrates itself.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.controllers import ComputedTorque
    >>> from robosmc.simulation import Plant
    >>> from robosmc.trajectories import lkc_trajectory
    >>> arm = load("lkc3")
    >>> [str(u) for u in undeclared(Plant(arm, delay_samples=1), ComputedTorque(arm, lkc_trajectory(),
    ...                                                           bandwidth=10.0, period=1e-3))]
    ['delay on all joints: plant 0.001, declared 0']
    """
    if isinstance(plant, PayloadChange):
        return _each_phase(plant, controller, rtol, integration)
    return (_outside_set(plant, controller) + _limits_reached(plant, controller)
            + _integration(plant, controller, integration) + _beyond_declared(plant, controller, rtol))


def _beyond_declared(plant, controller, rtol: float) -> list[Undeclared]:
    """The plant's friction, rotor inertia, delay, modes, lag, saturation, sensors and disturbance against what
    the controller declared of each (:func:`undeclared`'s scalar and per-joint effects)."""
    told, has = _told(controller), _plant_effects(plant)
    out: list[Undeclared] = []

    def above(kind, plant_values, declared):
        for j, (p, d) in enumerate(zip(plant_values, declared)):
            if p > d * (1 + rtol) + 1e-15:
                out.append(Undeclared(kind, j + 1, float(p), float(d)))

    # friction: the plant's deviation from what the controller models, against what it declared of it
    above("viscous_friction", np.abs(has["viscous"] - told["viscous_model"]), told["viscous"])
    above("coulomb_friction", np.abs(has["coulomb"] - told["coulomb_model"]), told["coulomb"])
    if has["armature"] is not None:
        nominal, half = told["armature"]
        nominal = np.zeros(plant.n) if nominal is None else nominal
        above("armature", np.abs(has["armature"] - nominal), half)
    delay = plant.delay_samples * controller.periods[0]
    if delay > told["delay"] + 1e-12:  # the certificate covers the hold and the declared delay (design.delay);
        out.append(Undeclared("delay", None, float(delay), told["delay"]))  # 1e-12 s: rounding of k T
    for j, f in has["modes"]:
        if told["mode"] is None or f < told["mode"] * (1 - rtol):
            out.append(Undeclared("structural_mode", j, float(f), float(told["mode"] or 0.0)))
    if has["lag"] > 0:
        out += [Undeclared("actuator_lag", j + 1, float(has["lag"]), 0.0) for j in range(plant.n)]
    if has["limits"] is not None:
        known = told["limits"]  # limits the controller knows (and voids its certificate at) are declared
        out += [Undeclared("saturation", j + 1, float(v), 0.0 if known is None else float(known[j]))
                for j, v in enumerate(has["limits"]) if known is None or v < known[j] * (1 - rtol)]
    above("sensor_noise", has["noise"], np.zeros(plant.n))
    above("quantization", has["quantization"], np.zeros(plant.n))
    if has["has_disturbance"]:
        bound = has["disturbance"] if has["disturbance"] is not None else np.full(plant.n, np.inf)
        above("disturbance", bound, told["disturbance"])
    return out


def undeclared_in_file(path, controller, **stated) -> list[Undeclared]:
    """What a robot known from a model file and a few stated facts has that ``controller`` was not told: the
    same report as :func:`undeclared`, for a plant robosmc did not build.

    The file (MJCF, or a URDF MuJoCo can compile) is read by MuJoCo, not by Pinocchio, so the report does not
    share a reader with the controller's model; MuJoCo's rigid-body dynamics are compared with the declared set
    at sampled states (``rigid_body_dynamics``), its damping, friction loss and armature with the declared
    friction and rotor inertia.

    Parameters
    ----------
    path : str or Path
        The robot's model file.
    controller : Controller
        What was declared.
    **stated
        What else is known of the real robot, as :class:`~robosmc.simulation.MujocoPlant` takes it:
        ``payload`` (kg) and ``payload_offset`` (m, in ``tip_body``'s frame), ``tip_body``, ``armature``,
        ``damping``, ``delay_samples``, ``perturbation``, ``position_noise``, ...

    Examples
    --------
    >>> from robosmc.controllers import SuctionController
    >>> from robosmc.models import bundled_path, from_mjcf
    >>> from robosmc.trajectories import lkc_trajectory
    >>> from robosmc.uncertainty import ModelUncertainty
    >>> path = bundled_path("lkc3").with_name("mujoco_lkc3.xml")
    >>> unc = ModelUncertainty.links(from_mjcf(path), 0.05, payload=0.05)
    >>> ctrl = SuctionController(unc, lkc_trajectory(), bandwidth=20.0, period=1e-3, horizon=0.05)
    >>> undeclared_in_file(path, ctrl, payload=0.04)
    []
    >>> sorted({u.kind for u in undeclared_in_file(path, ctrl, payload=0.2)})
    ['rigid_body_dynamics']
    """
    from .mujoco_plant import MujocoPlant

    return undeclared(MujocoPlant(path, **stated), controller)
