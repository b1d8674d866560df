"""MuJoCo as an independent plant (optional: ``pip install robosmc[mujoco]``).

:class:`MujocoPlant` steps a MuJoCo model under the same sampled-data
scheduler and result types as :class:`~robosmc.simulation.Plant`: the
scheduler hands it the held torque for each tick and it advances itself
with MuJoCo's own integrator (``"RK4"`` or ``"implicitfast"``) and time step,
``period / timestep`` steps per tick (a whole number, or an error).

What it does to the file, and why:

- actuation is disabled and the joint torques are written to
  ``qfrc_applied`` (menagerie-style arms ship position servos that must not
  act); a model with actuators gets a warning naming how many;
- contacts are disabled (the collision geometry of a description is not
  part of the control problem here);
- joint armature, damping and friction loss act as the file says;
- the torque limits are the file's ``actuatorfrcrange`` or ``ctrlrange`` of
  the joint's motor, else none;
- a payload is a body added at the tip through ``MjSpec``, a point mass
  (no inertia of its own), and a perturbation scales the file's bodies there
  too (before compiling);
- a principal inertia of 0 in the file, which MuJoCo refuses, is raised to
  ``BOUND_INERTIA`` (1e-12 kg·m²) and said (``bounded_inertia``);

Refused with a clear error: free joints and floating bases, tendons and
equality constraints (the controller's Pinocchio model cannot represent
them), and a time step that does not divide the control period.
"""

from __future__ import annotations

import copy

import warnings
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter, ModelError, as_vector, check_positive
from ..timing import whole_ratio
from .protocol import FINE, Integration, Stepper  # FINE: integration_error's reference, one for both engines
from .sensors import Actuators, Sensors, link_failure, link_state

INTEGRATORS = {"RK4": "mjINT_RK4", "implicitfast": "mjINT_IMPLICITFAST", "Euler": "mjINT_EULER"}
#: (kg·m²) the least principal inertia MuJoCo is given where a file has 0, which MuJoCo refuses (its compiler's
#: boundinertia; the plant's ``bounded_inertia``): 1e-12 times a rad/s² is far below undeclared()'s floor
BOUND_INERTIA = 1e-12


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ModelError("MuJoCo is not installed: pip install 'robosmc[mujoco]'") from exc
    return mujoco


class MujocoPlant:
    """A MuJoCo model as the plant.

    Parameters
    ----------
    path : str or Path
        An MJCF (or URDF) file MuJoCo can compile.
    integrator : {"RK4", "implicitfast", "Euler"}
    timestep : float or None
        MuJoCo's step (s); default the file's.
    payload : float
        Mass (kg) of a body added at the tip (``tip_body``, default the body of
        the site ``tool`` or the last body), at ``payload_offset`` in its frame.
    tip_body : str or None
    armature, damping : float or (n,) array, optional
        Override the file's joint armature (kg·m²) and damping (N·m·s/rad).
    perturbation : Perturbation or None
        Per-link mass, centre-of-mass and inertia factors applied to the
        file's bodies (the true robot differs from the file as a
        :class:`~robosmc.models.Perturbation` makes a Pinocchio model differ).
    delay_samples, disturbance, position_noise, velocity_noise, position_quantization, initial_torque
        As for :class:`~robosmc.simulation.Plant` (the same
        :class:`~robosmc.simulation.sensors.Sensors` and
        :class:`~robosmc.simulation.sensors.Actuators`).
    max_speed : float
        A joint speed above this (rad/s) counts as divergence.
    payload_offset : (3,) array
        The payload's point in the tip body's frame (m).

    Examples
    --------
    >>> from robosmc.models import bundled_path
    >>> plant = MujocoPlant(bundled_path("lkc3").with_name("mujoco_lkc3.xml"), timestep=1e-3)
    >>> plant.n
    3
    """

    def __init__(self, path, *, integrator: str = "RK4", timestep: float | None = None, payload: float = 0.0,
                 payload_offset=(0.0, 0.0, 0.0), tip_body: str | None = None, armature=None, damping=None,
                 delay_samples: int = 0, perturbation=None, disturbance=None, position_noise=0.0,
                 velocity_noise=0.0, position_quantization=0.0, initial_torque=None,
                 max_speed: float = 1e3) -> None:
        mj = _mujoco()
        self.path = Path(path)
        if not self.path.is_file():
            raise ModelError(f"MuJoCo model file {str(self.path)!r} does not exist")
        if integrator not in INTEGRATORS:
            raise InvalidParameter(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
        m = self._compile(mj, perturbation, payload, payload_offset, tip_body)
        m.opt.disableflags |= int(mj.mjtDisableBit.mjDSBL_ACTUATION) | int(mj.mjtDisableBit.mjDSBL_CONTACT)
        m.opt.integrator = int(getattr(mj.mjtIntegrator, INTEGRATORS[integrator]))
        if timestep is not None:
            m.opt.timestep = check_positive("timestep", timestep)
        if armature is not None:  # rotor inertia the controller may not know
            m.dof_armature[:] = as_vector("armature", armature, m.nv)
        if damping is not None:
            m.dof_damping[:] = as_vector("damping", damping, m.nv)
        self._mj, self.model, self.data = mj, m, mj.MjData(m)
        self._scratch = None  # rigid_body_torque's own MjData, made when first asked
        self._fine = None  # integration_error's finer model and scratch data, made when first asked
        self.integrator = integrator
        self._n = n = int(m.nv)
        self.actuators = Actuators.of(n, torque_limits=self._limits(), delay_samples=delay_samples,
                                      initial_torque=initial_torque, unlimited_joints=True)
        self.sensors = Sensors.of(n, position_noise=position_noise, velocity_noise=velocity_noise,
                                  position_quantization=position_quantization)
        self.delay_samples, self.initial_torque = self.actuators.delay_samples, self.actuators.initial_torque
        self.torque_limits = self.actuators.torque_limits
        self.position_noise, self.velocity_noise = self.sensors.position_noise, self.sensors.velocity_noise
        self.position_quantization = self.sensors.position_quantization
        if disturbance is not None and not callable(disturbance):
            raise InvalidParameter("disturbance must be callable d(t, q, qd, rng) -> (n,)")
        self.disturbance = disturbance
        self.max_speed = check_positive("max_speed", max_speed)
        self.payload = float(payload)
        self.zero_disturbance = np.zeros(n)
        self.zero_disturbance.setflags(write=False)

    def _compile(self, mj, perturbation, payload: float, payload_offset, tip_body):
        """The file read (its missing meshes dropped where the dynamics do not need them), perturbed, with the
        payload body added, compiled and checked for what the controller's model cannot represent."""
        try:
            spec = mj.MjSpec.from_file(str(self.path))
        except Exception as exc:  # MuJoCo raises ValueError / RuntimeError with its own message
            raise ModelError(f"MuJoCo cannot read {str(self.path)!r}: {exc}") from exc
        self.dropped_meshes = _drop_missing_meshes(spec, self.path, mj)  # meshes do not enter the dynamics
        # a principal inertia of 0 (a thin rod's about its axis: finger_edu's lower link), which Pinocchio takes
        # and MuJoCo refuses: raised to BOUND_INERTIA and said (a torque of 1e-12 times the acceleration)
        self.bounded_inertia = BOUND_INERTIA if _zero_principal_inertia(spec) else 0.0
        if self.bounded_inertia:
            spec.compiler.boundinertia = self.bounded_inertia
        if perturbation is not None:  # on the file's bodies, before the payload joins them
            _perturb(spec, perturbation)
        if payload:
            check_positive("payload", payload)
            name, at = self._tip(spec, tip_body)
            body = spec.body(name)
            if body is None:
                raise InvalidParameter(f"tip_body {name!r} is neither a body nor a site of {self.path.name}")
            site_pos, site_rot = at if isinstance(at, tuple) else (at, np.eye(3))
            pos = site_pos + site_rot @ as_vector("payload_offset", payload_offset, 3)  # offset in the tip frame
            # a point mass, as declared (ModelUncertainty's payload): a body without joints may have no inertia,
            # and the 1e-9 kg·m² it had was a torque no declaration covers (3e-9 N·m on the ASR arm)
            body.add_body(name="robosmc_payload", pos=pos.tolist(), ipos=[0.0, 0.0, 0.0], mass=float(payload),
                          inertia=[0.0, 0.0, 0.0])
        try:
            m = spec.compile()
        except Exception as exc:
            raise ModelError(f"MuJoCo cannot compile {str(self.path)!r}: {exc}") from exc
        free = [j for j in range(m.njnt) if m.jnt_type[j] in (mj.mjtJoint.mjJNT_FREE, mj.mjtJoint.mjJNT_BALL)]
        if free or m.nq != m.nv:
            raise ModelError(f"{self.path.name}: free/ball joints or floating bases are not supported "
                             f"(nq = {m.nq}, nv = {m.nv}, {len(free)} such joints)")
        if m.ntendon or m.neq:
            raise ModelError(f"{self.path.name}: {m.ntendon} tendons and {m.neq} equality constraints cannot be "
                             "represented by the controller's model; remove them")
        if m.nu:
            warnings.warn(f"{self.path.name}: {m.nu} actuators are disabled; torques go to qfrc_applied",
                          stacklevel=3)
        return m

    @staticmethod
    def _tip(spec, tip_body: str | None = None):
        """The tip body and the payload point's placement in it: ``tip_body`` a body (its origin) or a site (its
        pose); by default the site ``tool``, else the origin of the body of the last joint (the last moving
        body, never a dummy body on the base)."""
        from scipy.spatial.transform import Rotation

        if tip_body is not None and spec.body(tip_body) is not None:
            return tip_body, (np.zeros(3), np.eye(3))
        for site in spec.sites:
            if site.name == (tip_body or "tool"):
                w, x, y, z = site.quat
                return site.parent.name, (np.array(site.pos, dtype=float), Rotation.from_quat([x, y, z,
                                                                                               w]).as_matrix())
        if tip_body is not None:
            return tip_body, (np.zeros(3), np.eye(3))  # neither: refused by the caller
        m = spec.copy().compile()
        return m.body(int(m.jnt_bodyid[m.njnt - 1])).name, (np.zeros(3), np.eye(3))

    def _limits(self):
        m = self.model
        lim = np.full(self._n, np.inf)
        for j in range(m.njnt):
            if m.jnt_actfrclimited[j]:
                lim[m.jnt_dofadr[j]] = max(abs(m.jnt_actfrcrange[j, 0]), abs(m.jnt_actfrcrange[j, 1]))
        return None if np.all(np.isinf(lim)) else lim

    # ----- the scheduler's plant interface ----------------------------------
    @property
    def n(self) -> int:
        return self._n

    @property
    def n_recorded(self) -> int:
        return self._n

    @property
    def state_size(self) -> int:
        return 2 * self._n

    def describe(self) -> dict:
        """Plain-JSON description (for ``summary.json`` params)."""
        out = {"engine": "mujoco", "file": self.path.name, "integrator": self.integrator,
               "armature": self.model.dof_armature.tolist(), "damping": self.model.dof_damping.tolist(),
               "timestep": float(self.model.opt.timestep), "payload": self.payload,
               "delay_samples": self.delay_samples, "torque_limits": self.actuators.describe()["torque_limits"],
               "dropped_meshes": list(self.dropped_meshes), "bounded_inertia": self.bounded_inertia}
        if self.sensors.noisy or self.sensors.quantised:
            out.update(self.sensors.describe())
        return out

    def rigid_body_torque(self, q, qd, qdd) -> np.ndarray:
        """``R(q) q̈ + h(q, q̇)`` of the compiled model's bodies: no armature (``dof_armature``), damping,
        friction loss or applied force; in a scratch ``MjData`` (the run's state is not touched). What
        :func:`~robosmc.simulation.undeclared.undeclared` compares with the declared set."""
        mj, m = self._mj, self.model
        if self._scratch is None:
            self._scratch = mj.MjData(m)
        d = self._scratch
        d.qpos[:], d.qvel[:] = as_vector("q", q, self._n), as_vector("qd", qd, self._n)
        mj.mj_forward(m, d)
        M = np.zeros((self._n, self._n))
        mj.mj_fullM(m, d, M)
        M[np.diag_indices(self._n)] -= m.dof_armature
        return M @ as_vector("qdd", qdd, self._n) + d.qfrc_bias

    def integration_error(self, q, qd, tau, period: float) -> np.ndarray:
        """``(n,)`` rad/s²: how far this plant's own integration of one tick (its time step and integrator, the
        torque ``tau`` held) moves the arm from the continuous motion, as an acceleration: ``|Δq̇|/T``
        against RK4 at a twentieth of the time step (``T = period``; a scratch
        ``MjData``, the run's state is not touched). The engine's discretisation, constraint-based friction
        (``frictionloss``) included: what :func:`~robosmc.simulation.undeclared` compares with a controller's
        margin η."""
        mj, steps = self._mj, self.steps_per_tick(period)
        if self._fine is None:
            fine = copy.deepcopy(self.model)
            fine.opt.timestep = self.model.opt.timestep / FINE
            fine.opt.integrator = int(mj.mjtIntegrator.mjINT_RK4)
            self._fine = (fine, mj.MjData(fine), mj.MjData(self.model))
        fine, d_fine, d_own = self._fine
        out = []
        for m, d, k in ((self.model, d_own, steps), (fine, d_fine, steps * FINE)):
            d.qpos[:], d.qvel[:] = as_vector("q", q, self._n), as_vector("qd", qd, self._n)
            d.qfrc_applied[:] = as_vector("tau", tau, self._n)
            d.time = 0.0
            for _ in range(k):
                mj.mj_step(m, d)
            out.append((d.qpos.copy(), d.qvel.copy()))
        (q1, v1), (q2, v2) = out
        return np.abs(v1 - v2) / period

    def limit_engaged(self, q: np.ndarray) -> np.ndarray:
        """``(N, n)`` booleans: where a recorded position ``q`` (``(N, n)``) engages a joint's range, MuJoCo's
        limit constraint (active when ``q - lo`` or ``hi - q`` is below the joint's ``margin``): a torque on the
        arm that no declaration covers. Contacts are off in this plant (``mjDSBL_CONTACT``), so they never act."""
        m = self.model
        q = np.asarray(q, dtype=float).reshape(-1, self._n)
        out = np.zeros(q.shape, dtype=bool)
        for k in range(self._n):
            j = int(m.dof_jntid[k])
            if m.jnt_limited[j]:
                lo, hi = m.jnt_range[j]
                out[:, k] = (q[:, k] - lo < m.jnt_margin[j]) | (hi - q[:, k] < m.jnt_margin[j])
        return out

    def initial_state(self, q0, qd0=None) -> np.ndarray:
        return np.concatenate(link_state(q0, qd0, self._n))

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators apply (:class:`~robosmc.simulation.sensors.Actuators`)."""
        return self.actuators.saturate(tau)

    def measure(self, x, rng):
        """Sensor reading ``(q, q̇)`` with noise and quantisation
        (:class:`~robosmc.simulation.sensors.Sensors`)."""
        n = self._n
        return self.sensors.measure(x[:n], x[n:], rng)

    def sample_disturbance(self, t, x, rng):
        n = self._n
        return self.disturbance(t, x[:n], x[n:], rng)

    #: :meth:`record` is ``x`` itself (the simulator's fast path)
    records_state = True

    def record(self, t, x, tau, d):
        n = self._n
        return x[:n], x[n:]

    def failure(self, x):
        """``None`` while ``x`` is finite and no joint is faster than ``max_speed``, else why not."""
        return link_failure(x, self._n, self.max_speed)

    def steps_per_tick(self, period: float) -> int:
        """``period / timestep``, a whole number (or :class:`InvalidParameter` with the numbers)."""
        return whole_ratio(period, float(self.model.opt.timestep), name="control period")

    def stepper(self, period: float, integration: Integration) -> Stepper:
        """MuJoCo's own steps over one tick (``integration`` is not used: the plant's integrator is).

        Raises now, before any run, if the MuJoCo time step does not divide ``period``.
        """
        steps = self.steps_per_tick(period)
        n, mj, m, data = self._n, self._mj, self.model, self.data

        def advance(t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> np.ndarray:
            data.qpos[:] = x[:n]
            data.qvel[:] = x[n:]
            data.time = t
            data.qfrc_applied[:] = tau + d
            for _ in range(steps):
                mj.mj_step(m, data)
            return np.concatenate([data.qpos, data.qvel])

        return advance


def _zero_principal_inertia(spec) -> bool:
    """Whether a body of the file states an inertia with a principal moment of 0 (or below): its
    ``fullinertia`` ``(ixx, iyy, izz, ixy, ixz, iyz)`` where given, else its diagonal."""
    for body in spec.bodies:
        full = np.asarray(body.fullinertia, dtype=float)
        if np.all(np.isfinite(full)):
            xx, yy, zz, xy, xz, yz = full
            moments = np.linalg.eigvalsh([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        else:
            moments = np.asarray(body.inertia, dtype=float)
        if body.explicitinertial and body.mass > 0 and moments.min() <= 0.0:
            return True
    return False


def _drop_missing_meshes(spec, path: Path, mj) -> tuple[str, ...]:
    """Remove, in place, the mesh geoms whose files are missing, where the dynamics do not need them; their names.

    A mesh's geometry enters only contacts (off here) and, where a body has
    no ``<inertial>`` (or the file sets ``inertiafromgeom="true"``), its
    inertia. So a missing mesh file is dropped with its geoms when every
    body using it states its inertia, the same answer Pinocchio gives (it
    reads the ``<inertial>`` and never opens a mesh); otherwise a
    :class:`ModelError` names the mesh and the body that needs it.
    """
    base = path.parent / (spec.meshdir or spec.compiler.meshdir or "")
    missing = {me.name for me in spec.meshes if me.file and not (base / me.file).is_file()}  # / keeps an absolute
    if not missing:
        return ()
    from_geoms = spec.compiler.inertiafromgeom == mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    for geom in list(spec.geoms):
        if geom.meshname in missing:
            body = geom.parent
            if from_geoms or not body.explicitinertial:
                why = "the file sets inertiafromgeom true" if from_geoms else "the body has no <inertial>"
                raise ModelError(f"{path.name}: mesh {geom.meshname!r} (file missing) gives body "
                                 f"{body.name!r} its "
                                 f"inertia ({why}): supply the mesh file, or give the body an <inertial>")
            spec.delete(geom)
    for me in list(spec.meshes):
        if me.name in missing:
            spec.delete(me)
    return tuple(sorted(missing))


def _perturb(spec, perturbation) -> None:
    """Apply a :class:`~robosmc.models.Perturbation`'s link factors to the file's bodies in an ``MjSpec``, in
    place.

    The body that carries joint k and every body welded to it (no joint of
    its own, below it) get ``mass * f_m`` and inertia ``* f_I`` (about their
    centres of mass); the joint's body gets its centre of mass ``* f_c`` (a
    link that is several welded bodies refuses ``f_c != 1``: no single lever
    to scale). Every such body with geoms must state its inertia
    (``<inertial>``): one computed from geoms is not the file's number to
    scale; a body with neither is a massless frame and is left alone. Length factors
    and the perturbation's payload are refused here (the payload is the
    plant's own ``payload``).
    """
    joints = [b for b in spec.bodies if len(b.joints)]
    if perturbation.n != len(joints):
        raise InvalidParameter(f"perturbation is for {perturbation.n} links, the MuJoCo model has {len(joints)} "
                               "jointed bodies")
    if any(f != 1.0 for f in perturbation.length) or perturbation.payload or perturbation.armature:
        raise InvalidParameter("perturbation: length factors, rotor-inertia factors and a payload are not applied "
                               "to a MuJoCo model (use the plant's payload and plant.armature)")
    for k, b in enumerate(joints):
        welded = _welded(b)
        if welded and perturbation.com[k] != 1.0:
            names = ", ".join(repr(c.name) for c in [b] + welded)
            raise InvalidParameter(f"perturbation.com[{k}]: joint {k + 1} carries {len(welded) + 1} welded "
                                   f"bodies ({names}); its centre of mass cannot be scaled as one lever: leave "
                                   f"com[{k}] at 1 (mass and inertia factors still apply to every one of them), "
                                   f"merge the bodies into one with a single <inertial> in the file, or run the "
                                   f"Pinocchio plant (plant.engine = \"pinocchio\"), which scales the link as one")
        for c in [b] + welded:
            if not c.explicitinertial:
                if len(c.geoms):
                    raise InvalidParameter(f"perturbation: body {c.name!r} has no <inertial> (its inertia would "
                                           "come from its geoms); give it one to perturb it")
                continue  # a massless frame (no inertial, no geoms): nothing to scale
            c.mass = c.mass * perturbation.mass[k]
            c.inertia = np.asarray(c.inertia) * perturbation.inertia[k]
            c.fullinertia = np.asarray(c.fullinertia) * perturbation.inertia[k]
        b.ipos = np.asarray(b.ipos) * perturbation.com[k]


def _welded(body) -> list:
    """The bodies hanging from ``body`` through bodies without joints (depth first)."""
    out = []
    for c in body.bodies:
        if not len(c.joints):
            out += [c] + _welded(c)
    return out