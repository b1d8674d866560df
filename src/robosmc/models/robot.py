"""The robot model: rigid-body dynamics ``R(q) q̈ + h(q, q̇) = τ`` (S85 eq. 33).

A :class:`RobotModel` holds constants (a Pinocchio model); every algorithm is
Pinocchio's. ``h`` here is Coriolis, centripetal and gravity only: joint
friction read from a description file is kept as data
(:attr:`RobotModel.viscous_friction`, :attr:`RobotModel.coulomb_friction`)
and applied by the plant, never silently by the model.

The named methods (``mass_matrix``, ``bias``, ...) check their arguments;
the short math-named ones (``M``, ``h``, ``rnea``, ``aba``) skip the checks
for the 1 kHz paths of controllers and plants, which validate once at
construction. Every one returns a new array.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter, ModelError, as_vector


def _last_moving_body(m: pin.Model) -> str:
    """The last frame carried by the last joint (a body that moves), not a dummy frame on the base."""
    last = m.njoints - 1
    on_last = [f for f in m.frames if f.parentJoint == last]
    bodies = [f for f in on_last if f.type == pin.FrameType.BODY]
    return (bodies or on_last)[-1].name


@dataclass(frozen=True, eq=False)
class RobotModel:
    """An immutable rigid-body manipulator model over a Pinocchio model.

    Parameters
    ----------
    pin_model : pinocchio.Model
        Copied on construction, so the caller's object may change freely.
        Every joint must have one degree of freedom (revolute or prismatic).
    name : str
        A label carried into results.
    tip_frame : str or None
        Name of the frame that carries a payload; ``None`` picks the frame
        ``"tool"`` if the model has one, else the last body carried by the
        last joint (never a dummy frame on the base).

    Notes
    -----
    The model keeps one Pinocchio ``Data`` as scratch space, so one
    ``RobotModel`` must not be used from two threads at once; use
    :meth:`copy` for another workspace.

    Examples
    --------
    >>> from robosmc.models import load
    >>> arm = load("planar2")
    >>> arm.n
    2
    >>> arm.mass_matrix([0.1, 0.2]).shape
    (2, 2)
    """

    pin_model: pin.Model
    name: str = "robot"
    tip_frame: str | None = None
    _data: pin.Data = field(init=False, repr=False, compare=False)
    _lower: tuple | None = field(init=False, repr=False, compare=False)
    _fresh: bool = field(init=False, repr=False, compare=False)
    zero: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = pin.Model(self.pin_model)
        if m.nq != m.nv:
            unbounded = [m.names[j] for j in range(1, m.njoints) if "RUB" in m.joints[j].shortname()]
            fix = (f"; the continuous joints {unbounded} load as revolute within ±2π (the same dynamics) with "
                   f"from_urdf(path, continuous=\"revolute\"), scenario key robot.continuous = \"revolute\""
                   if unbounded else "")
            raise ModelError(
                f"model {self.name!r} has nq={m.nq} != nv={m.nv}: free joints, floating bases and "
                f"continuous (unbounded) joints are not supported{fix}"
            )
        for j in range(1, m.njoints):
            if m.joints[j].nq != 1:
                raise ModelError(
                    f"model {self.name!r}: joint {m.names[j]!r} has {m.joints[j].nq} degrees of freedom; "
                    "only 1-DOF revolute or prismatic joints are supported"
                )
        if m.nv == 0:
            raise ModelError(f"model {self.name!r} has no joints")
        tip = self.tip_frame
        if tip is None:
            tip = "tool" if m.existFrame("tool") else _last_moving_body(m)
        elif not m.existFrame(tip):
            raise InvalidParameter(f"tip_frame {tip!r} is not a frame of model {self.name!r}")
        elif sum(f.name == tip for f in m.frames) > 1:
            kinds = sorted({str(f.type).rsplit(".", 1)[-1] for f in m.frames if f.name == tip})
            raise InvalidParameter(f"tip_frame {tip!r} names several frames of model {self.name!r} "
                                   f"({', '.join(kinds)}: a link and a joint of one name); name a link that no "
                                   f"joint shares, e.g. "
                                   f"{_last_moving_body(m)!r}")
        elif m.frames[m.getFrameId(tip)].parentJoint == 0:
            raise InvalidParameter(f"tip_frame {tip!r} of model {self.name!r} is on the fixed base, not on "
                                   f"a moving "
                                   f"body (a payload there would move nothing; e.g. {_last_moving_body(m)!r})")
        object.__setattr__(self, "pin_model", m)
        object.__setattr__(self, "tip_frame", tip)
        object.__setattr__(self, "_data", m.createData())
        # Pinocchio 3+ fills the whole matrix in crba; older versions only the upper triangle.
        # Check once, so the 1 kHz path symmetrises only when it has to.
        data = self._data
        q_test = np.linspace(0.1, 0.7, m.nq)
        M = pin.crba(m, data, q_test)
        full = np.array_equal(M, M.T) and (m.nv == 1 or np.any(np.tril(M, -1) != 0) or not np.any(np.triu(M, 1)))
        object.__setattr__(self, "_lower", None if full else np.tril_indices(m.nv, -1))
        # These bindings return a new array per call (Pinocchio 4's do); if a version hands out the workspace's
        # buffer instead, the fast paths copy, so that every caller may keep what it gets.
        again = pin.crba(m, data, q_test)
        object.__setattr__(self, "_fresh", bool(M.flags.owndata and not np.shares_memory(M, again)))
        zero = np.zeros(m.nv)
        zero.flags.writeable = False
        object.__setattr__(self, "zero", zero)  # a read-only zero joint vector (e.g. q̈ = 0 in a regressor call)

    # ----- constants -------------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return int(self.pin_model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.pin_model.names[1:])

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint position limits (rad or m)."""
        return np.array(self.pin_model.lowerPositionLimit, dtype=float)

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint position limits (rad or m)."""
        return np.array(self.pin_model.upperPositionLimit, dtype=float)

    @property
    def velocity_limits(self) -> np.ndarray:
        return np.array(self.pin_model.velocityLimit, dtype=float)

    @property
    def torque_limits(self) -> np.ndarray:
        """Symmetric joint torque limits (N·m) from the description file."""
        return np.array(self.pin_model.effortLimit, dtype=float)

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia per joint (kg·m²), already inside ``mass_matrix``."""
        return np.array(self.pin_model.armature, dtype=float)

    @property
    def viscous_friction(self) -> np.ndarray:
        """Viscous friction per joint (N·m·s/rad) read from the file; not in ``bias``."""
        return np.array(self.pin_model.damping, dtype=float)

    @property
    def coulomb_friction(self) -> np.ndarray:
        """Coulomb friction per joint (N·m) read from the file; not in ``bias``."""
        return np.array(self.pin_model.friction, dtype=float)

    def copy(self) -> "RobotModel":
        """The same model with its own scratch workspace."""
        return RobotModel(self.pin_model, name=self.name, tip_frame=self.tip_frame)

    def __reduce__(self):  # pickle through the constructor (Data is scratch space)
        return (RobotModel, (self.pin_model, self.name, self.tip_frame))

    # ----- checked public algorithms ---------------------------------
    def _check(self, name: str, value) -> np.ndarray:
        return as_vector(name, value, self.n)

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix ``R(q)`` (S85 eq. 33), symmetric, armature included."""
        return self.M(self._check("q", q))

    def bias(self, q, qd) -> np.ndarray:
        """``h(q, q̇) = C(q, q̇) q̇ + g(q)``, equal to ``inverse_dynamics(q, qd, 0)``."""
        return self.h(self._check("q", q), self._check("qd", qd))

    def gravity(self, q) -> np.ndarray:
        """Gravity torque ``g(q)``."""
        return pin.computeGeneralizedGravity(self.pin_model, self._data, self._check("q", q)).copy()

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """Coriolis matrix ``C(q, q̇)`` with ``Ṙ - 2C`` skew-symmetric."""
        return pin.computeCoriolisMatrix(
            self.pin_model, self._data, self._check("q", q), self._check("qd", qd)
        ).copy()

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """``τ = R(q) q̈ + h(q, q̇)`` by recursive Newton-Euler."""
        return self.rnea(self._check("q", q), self._check("qd", qd), self._check("qdd", qdd))

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """``q̈ = R(q)⁻¹ (τ - h(q, q̇))`` by the articulated-body algorithm."""
        return self.aba(self._check("q", q), self._check("qd", qd), self._check("tau", tau))

    def regressor(self, q, qd, qdd) -> np.ndarray:
        """Joint-torque regressor ``Y`` with ``inverse_dynamics(q, qd, qdd) == Y @ parameters()``.

        The first ``10 n`` columns are Pinocchio's (10 inertial parameters per
        link: mass, first moment ``m c``, inertia about the joint frame
        origin); the last ``n`` columns, ``diag(q̈)``, multiply the armature.
        """
        q, qd, qdd = self._check("q", q), self._check("qd", qd), self._check("qdd", qdd)
        Y = pin.computeJointTorqueRegressor(self.pin_model, self._data, q, qd, qdd)
        return np.hstack([Y, np.diag(qdd)])

    def parameters(self) -> np.ndarray:
        """Inertial-parameter vector matching :meth:`regressor` (length ``11 n``)."""
        m = self.pin_model
        links = [m.inertias[j].toDynamicParameters() for j in range(1, m.njoints)]
        return np.concatenate(links + [np.array(m.armature, dtype=float)])

    def tip_jacobian(self, q) -> np.ndarray:
        """Translational Jacobian (3, n) of the tip frame's origin, world-aligned axes."""
        q = self._check("q", q)
        fid = self.pin_model.getFrameId(self.tip_frame)
        J = pin.computeFrameJacobian(self.pin_model, self._data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        return J[:3].copy()

    def energy(self, q, qd) -> float:
        """Kinetic plus potential energy (J), armature included in the kinetic part."""
        q, qd = self._check("q", q), self._check("qd", qd)
        kinetic = 0.5 * qd @ self.M(q) @ qd
        pin.forwardKinematics(self.pin_model, self._data, q)
        return float(kinetic + pin.computePotentialEnergy(self.pin_model, self._data, q))

    # ----- unchecked fast paths (1 kHz loops) ------------------------
    @property
    def data(self) -> pin.Data:
        """This model's Pinocchio workspace (scratch space: one thread at a time)."""
        return self._data

    def M(self, q: np.ndarray) -> np.ndarray:
        """``R(q)`` without argument checks; a new array (the caller may keep it)."""
        M = pin.crba(self.pin_model, self._data, q)
        if not self._fresh:
            M = M.copy()
        il = self._lower
        if il is not None:  # this Pinocchio fills the upper triangle only
            M[il] = M.T[il]
        return M

    def h(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``h(q, q̇)`` without argument checks; a new array."""
        h = pin.nonLinearEffects(self.pin_model, self._data, q, qd)
        return h if self._fresh else h.copy()

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics without argument checks; a new array."""
        tau = pin.rnea(self.pin_model, self._data, q, qd, qdd)
        return tau if self._fresh else tau.copy()

    def aba(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics without argument checks; a new array."""
        qdd = pin.aba(self.pin_model, self._data, q, qd, tau)
        return qdd if self._fresh else qdd.copy()


def file_torque_limits(model: RobotModel) -> np.ndarray | None:
    """The description file's torque limits (N·m; URDF ``effort``, MJCF actuator ranges, as Pinocchio reads
    them), or ``None`` when some joint has none (a limit that is not finite and > 0).

    Parameters
    ----------
    model : RobotModel
    """
    lim = model.torque_limits
    return lim.copy() if lim.size and np.all(np.isfinite(lim)) and np.all(lim > 0) else None


def model_with_parameters(model: RobotModel, theta: np.ndarray, *, name: str | None = None) -> RobotModel:
    """``model`` with its inertial parameters (and armature) replaced by ``theta``; kinematics unchanged.

    Parameters
    ----------
    model : RobotModel
        The kinematics.
    theta : (11 n,) array
        :meth:`~robosmc.models.RobotModel.parameters` order.
    name : str or None
        The new model's name.
    """
    n = model.n
    theta = as_vector("theta", theta, 11 * n)
    pm = pin.Model(model.pin_model)
    for j in range(1, pm.njoints):
        v = theta[10 * (j - 1): 10 * j]
        if v[0] > 0:
            pm.inertias[j] = pin.Inertia.FromDynamicParameters(v)
        else:  # a massless body (the PUMA's first link): no centre of mass to divide by, its inertia is I_O
            I = np.array([[v[4], v[5], v[7]], [v[5], v[6], v[8]], [v[7], v[8], v[9]]])
            pm.inertias[j] = pin.Inertia(0.0, np.zeros(3), I)
    pm.armature = np.array(theta[10 * n:], dtype=float)
    return RobotModel(pm, name=name or f"{model.name} (re-centred)", tip_frame=model.tip_frame)
