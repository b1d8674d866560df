"""The plant: what the real robot has that the controller's model lacks.

``Plant`` = the true rigid-body model (usually a
:class:`~robosmc.models.Perturbation` of the nominal one) plus, each
optional:

- per-joint viscous friction ``b q̇`` and Coulomb friction
  ``F_c tanh(q̇ / v_s)``, smoothed over a stated velocity scale ``v_s`` so
  that a fixed-step integrator handles it honestly (the smoothed law is a
  stiff term of slope ``F_c / v_s``: RK4 at step ``h`` needs
  ``h F_c / (v_s R_ii) < 2.7``, which the simulator does not check);
- an external disturbance torque ``d(t, q, q̇, rng)``, evaluated once per
  control tick at the sampled state and held over the tick;
- torque saturation at ``±torque_limits`` of the command;
- a first-order actuator lag ``T_a τ̇_a = τ_cmd - τ_a``;
- a transport delay of a whole number of controller samples (applied by
  the simulator's scheduler);
- a structural mode per joint: the actuator drives a rotor of inertia
  ``J_m`` joined to the link by a spring ``k`` and damper ``c``;
  ``k = J_m (2πν)²``, ``c = 2ζ sqrt(k J_m)`` so that ``ν`` (Hz) and ``ζ``
  are the rotor's resonance against a locked link (the free-link
  resonance is higher, ``ν sqrt(1 + J_m / R_ii)``). It adds two states per
  joint; the sensor measures the link side (non-collocated), the case that
  really limits the bandwidth;
- sensor noise (Gaussian, from the run's seeded generator) and position
  quantisation.

State layout: ``x = [q, q̇, θ_m, ω_m, τ_a]`` (rotor states only for joints
with a mode, ``τ_a`` only with a lag). At ``t = 0`` each rotor is deflected
so that the spring holds the true gravity load at ``q0`` (a static start)
and ``τ_a`` starts at ``initial_torque``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from numba import njit
import pinocchio as pin

from ..errors import InvalidParameter, as_vector, check_positive
from ..models import RobotModel, file_torque_limits
from ..uncertainty import friction_torque
from .protocol import ODEPlant

Disturbance = Callable[[float, np.ndarray, np.ndarray, np.random.Generator], np.ndarray]


@dataclass(frozen=True)
class StructuralMode:
    """A rotor-spring-link resonance on one joint.

    Parameters
    ----------
    frequency : float
        ν (Hz), ``> 0``: the rotor's resonance against a locked link.
    damping_ratio : float
        ζ, ``>= 0``.
    motor_inertia : float
        J_m (kg·m²), ``> 0``.
    """

    frequency: float
    damping_ratio: float = 0.05
    motor_inertia: float = 0.01

    def __post_init__(self) -> None:
        check_positive("frequency", self.frequency)
        check_positive("damping_ratio", self.damping_ratio, allow_zero=True)
        check_positive("motor_inertia", self.motor_inertia)

    @property
    def stiffness(self) -> float:
        """k = J_m (2πν)² (N·m/rad)."""
        return self.motor_inertia * (2 * np.pi * self.frequency) ** 2

    @property
    def damping(self) -> float:
        """c = 2ζ sqrt(k J_m) (N·m·s/rad)."""
        return 2 * self.damping_ratio * np.sqrt(self.stiffness * self.motor_inertia)


def _opt_vector(name: str, value, n: int, *, nonneg: bool = True) -> np.ndarray:
    a = np.zeros(n) if value is None else as_vector(name, value, n)
    if nonneg and np.any(a < 0):
        raise InvalidParameter(f"{name} must be >= 0, got {a.tolist()}")
    return a


@njit(cache=True)
def _too_fast(x, n, limit):
    """Whether some joint velocity ``x[n:2n]`` is above ``limit`` in magnitude or not a number."""
    for i in range(n, 2 * n):
        if not abs(x[i]) <= limit:
            return True
    return False


@dataclass(frozen=True, eq=False)
class Plant(ODEPlant):
    """The simulated robot (see the module docstring for every term).

    Parameters
    ----------
    model : RobotModel
        True rigid-body dynamics.
    viscous_friction, coulomb_friction : array_like or None
        Per joint (N·m·s/rad, N·m), ``>= 0``; ``None`` means zero. Use
        :meth:`from_file` for the values in the description file.
    coulomb_velocity_scale : float
        ``v_s`` (rad/s) of the smoothed Coulomb law, ``> 0``.
    torque_limits : array_like or None
        Saturation of the commanded torque (N·m), ``> 0``; ``None``: none.
    actuator_lag : float
        Time constant ``T_a`` (s) of a first-order lag, ``0`` for none.
    delay_samples : int
        Transport delay in whole controller samples, ``>= 0``.
    modes : sequence of (StructuralMode or None), or None
        One entry per joint.
    disturbance : callable or None
        ``d(t, q, qd, rng) -> (n,)`` torque (N·m), sampled per tick.
    position_noise, velocity_noise : float or array_like
        Standard deviations (rad, rad/s) of Gaussian sensor noise.
    position_quantization : float or array_like
        Encoder resolution (rad); ``0`` for none.
    initial_torque : array_like or None
        Torque acting before the first command arrives (delay, lag); zero
        by default.
    max_speed : float
        A joint speed above this (rad/s) counts as divergence.

    Examples
    --------
    >>> from robosmc.models import load
    >>> plant = Plant(load("lkc3"), viscous_friction=0.01, delay_samples=1)
    >>> plant.state_size
    6
    """

    model: RobotModel
    viscous_friction: Optional[object] = None
    coulomb_friction: Optional[object] = None
    coulomb_velocity_scale: float = 0.01
    torque_limits: Optional[object] = None
    actuator_lag: float = 0.0
    delay_samples: int = 0
    modes: Optional[tuple] = None
    disturbance: Optional[Disturbance] = None
    position_noise: object = 0.0
    velocity_noise: object = 0.0
    position_quantization: object = 0.0
    initial_torque: Optional[object] = None
    max_speed: float = 1e3
    _mode_idx: np.ndarray = field(init=False, repr=False)
    _k: np.ndarray = field(init=False, repr=False)
    _c: np.ndarray = field(init=False, repr=False)
    _J: np.ndarray = field(init=False, repr=False)
    _model: RobotModel = field(init=False, repr=False)
    _flags: tuple = field(init=False, repr=False)
    _no_disturbance: np.ndarray = field(init=False, repr=False)
    _scale: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.model.n
        setattr_ = object.__setattr__
        setattr_(self, "_model", self.model.copy())
        setattr_(self, "viscous_friction", _opt_vector("viscous_friction", self.viscous_friction, n))
        setattr_(self, "coulomb_friction", _opt_vector("coulomb_friction", self.coulomb_friction, n))
        check_positive("coulomb_velocity_scale", self.coulomb_velocity_scale)
        if self.torque_limits is not None:
            lim = as_vector("torque_limits", self.torque_limits, n)
            if np.any(lim <= 0):
                raise InvalidParameter(f"torque_limits must be > 0 N·m, got {lim.tolist()}")
            setattr_(self, "torque_limits", lim)
        check_positive("actuator_lag", self.actuator_lag, allow_zero=True)
        if not (isinstance(self.delay_samples, (int, np.integer)) and self.delay_samples >= 0):
            raise InvalidParameter(f"delay_samples must be a whole number >= 0, got {self.delay_samples!r}")
        modes = tuple(self.modes) if self.modes is not None else (None,) * n
        if len(modes) != n:
            raise InvalidParameter(f"modes has {len(modes)} entries, expected {n} (one per joint, None for rigid)")
        for i, md in enumerate(modes):
            if md is not None and not isinstance(md, StructuralMode):
                raise InvalidParameter(f"modes[{i}] must be a StructuralMode or None, got {type(md).__name__}")
        setattr_(self, "modes", modes)
        idx = np.array([i for i, md in enumerate(modes) if md is not None], dtype=int)
        setattr_(self, "_mode_idx", idx)
        setattr_(self, "_k", np.array([modes[i].stiffness for i in idx]))
        setattr_(self, "_c", np.array([modes[i].damping for i in idx]))
        setattr_(self, "_J", np.array([modes[i].motor_inertia for i in idx]))
        if self.disturbance is not None and not callable(self.disturbance):
            raise InvalidParameter("disturbance must be callable d(t, q, qd, rng) -> (n,)")
        setattr_(self, "position_noise", _opt_vector("position_noise", self.position_noise, n))
        setattr_(self, "velocity_noise", _opt_vector("velocity_noise", self.velocity_noise, n))
        setattr_(self, "position_quantization", _opt_vector("position_quantization", self.position_quantization, n))
        setattr_(self, "initial_torque", _opt_vector("initial_torque", self.initial_torque, n, nonneg=False))
        check_positive("max_speed", self.max_speed)
        setattr_(self, "_scale", np.full(n, float(self.coulomb_velocity_scale)))  # v_s per joint, for friction_torque
        zero = np.zeros(n)
        zero.setflags(write=False)
        setattr_(self, "_no_disturbance", zero)  # the simulator's d when there is none: rhs skips adding it
        # constants of the 1 kHz paths, computed once:
        # (n, n_modes, has lag, has friction, is noisy, is quantised)
        setattr_(self, "_flags", (
            n,
            int(idx.size),
            self.actuator_lag > 0,
            bool(np.any(self.viscous_friction > 0) or np.any(self.coulomb_friction > 0)),
            bool(np.any(self.position_noise > 0) or np.any(self.velocity_noise > 0)),
            bool(np.any(self.position_quantization > 0)),
        ))

    @classmethod
    def from_file(cls, model: RobotModel, **options) -> "Plant":
        """A plant with what the description file says: its friction and its torque limits.

        ``model.viscous_friction``, ``model.coulomb_friction`` and
        :func:`file_torque_limits` (``None`` where the file gives none);
        ``options`` are further :class:`Plant` fields (``delay_samples=1``, ...).

        Parameters
        ----------
        model : RobotModel
            The true model, with the friction and limits read from its file.
        **options
            Other fields of :class:`Plant`.
        """
        return cls(model, **{"viscous_friction": model.viscous_friction, "coulomb_friction": model.coulomb_friction,
                             "torque_limits": file_torque_limits(model), **options})

    # ----- layout ------------------------------------------------------
    @property
    def n(self) -> int:
        return self._flags[0]

    @property
    def n_modes(self) -> int:
        return self._flags[1]

    @property
    def state_size(self) -> int:
        return 2 * self.n + 2 * self.n_modes + (self.n if self.actuator_lag > 0 else 0)

    @property
    def n_recorded(self) -> int:
        """Width of the recorded ``q`` (the joints)."""
        return self._flags[0]

    #: :meth:`record` is ``x[:2n]`` (the simulator's fast path)
    records_state = True

    def record(self, t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the result stores for state ``x``: link ``(q, q̇)``."""
        n = self._flags[0]
        return x[:n], x[n : 2 * n]

    @property
    def zero_disturbance(self) -> np.ndarray:
        """The (read-only) zero disturbance the simulator passes when the plant has none."""
        return self._no_disturbance

    def failure(self, x: np.ndarray) -> str | None:
        """``None`` while ``x`` is admissible, else why not (non-finite, too fast)."""
        n = self._flags[0]
        if not _too_fast(x, n, self.max_speed):
            # NaN compares False; a non-finite position, rotor or lag state reaches the joint
            # velocities within the same RK4 step, so checking them is enough
            return None
        return f"q = {x[:n]}, qd = {x[n:2 * n]} (non-finite or |qd| > max_speed = {self.max_speed} rad/s)"

    def describe(self) -> dict:
        """Plain-JSON description (for ``summary.json`` params)."""
        return {
            "model": self.model.name,
            "viscous_friction": self.viscous_friction.tolist(),
            "coulomb_friction": self.coulomb_friction.tolist(),
            "coulomb_velocity_scale": self.coulomb_velocity_scale,
            "torque_limits": None if self.torque_limits is None else self.torque_limits.tolist(),
            "actuator_lag": self.actuator_lag,
            "delay_samples": int(self.delay_samples),
            "modes": [None if m is None else vars(m) for m in self.modes],
            "disturbance": None if self.disturbance is None else getattr(self.disturbance, "__name__", "callable"),
            "position_noise": self.position_noise.tolist(),
            "velocity_noise": self.velocity_noise.tolist(),
            "position_quantization": self.position_quantization.tolist(),
        }

    def initial_state(self, q0, qd0=None) -> np.ndarray:
        """Full state at ``t = 0`` for link position ``q0`` and velocity ``qd0``."""
        n = self.n
        q0 = as_vector("q0", q0, n)
        qd0 = np.zeros(n) if qd0 is None else as_vector("qd0", qd0, n)
        parts = [q0, qd0]
        if self.n_modes:
            i = self._mode_idx
            load = self._model.gravity(q0)[i]
            parts += [q0[i] + load / self._k, qd0[i]]
        if self.actuator_lag > 0:
            parts.append(self.initial_torque.copy())
        return np.concatenate(parts)

    # ----- fast paths used by the simulator ----------------------------
    def saturate(self, tau: np.ndarray) -> np.ndarray:
        if self.torque_limits is None:
            return tau
        return np.clip(tau, -self.torque_limits, self.torque_limits)

    def measure(self, x: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Sensor reading ``(q, q̇)`` of the link side, with noise and quantisation."""
        n, _, _, _, noisy, quantised = self._flags
        q = x[:n]
        qd = x[n : 2 * n]
        if noisy:
            q = q + self.position_noise * rng.standard_normal(n)
            qd = qd + self.velocity_noise * rng.standard_normal(n)
        if quantised:
            res = self.position_quantization
            q = np.where(res > 0, np.round(q / np.where(res > 0, res, 1.0)) * res, q)
        return q.copy(), qd.copy()

    def sample_disturbance(self, t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The disturbance torque for the tick at ``t`` (``disturbance(t, q, qd, rng)``)."""
        n = self._flags[0]
        return self.disturbance(t, x[:n], x[n : 2 * n], rng)

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Friction torque opposing motion, ``b q̇ + F_c tanh(q̇ / v_s)``: the law the controllers compensate
        (:func:`robosmc.uncertainty.friction_torque`), with the plant's own coefficients."""
        return friction_torque(self.viscous_friction, self.coulomb_friction, self._scale, qd)

    def rhs(self, t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``ẋ`` for the held actuator command ``tau`` and disturbance ``d`` (time-invariant: ``t`` unused)."""
        n, m, lag, has_friction, _, _ = self._flags
        q = x[:n]
        qd = x[n : 2 * n]
        tau_in = x[2 * n + 2 * m :] if lag else tau
        if m:
            i = self._mode_idx
            th = x[2 * n : 2 * n + m]
            om = x[2 * n + m : 2 * n + 2 * m]
            spring = self._k * (th - q[i]) + self._c * (om - qd[i])
            tau_joint = tau_in.copy()
            tau_joint[i] = spring
        else:
            tau_joint = tau_in
        load = tau_joint if d is self._no_disturbance else tau_joint + d
        if has_friction:
            load = load - self.friction(qd)
        qdd = pin.aba(self._model.pin_model, self._model.data, q, qd, load)
        parts = [qd, qdd]
        if m:
            parts += [om, (tau_in[i] - spring) / self._J]
        if lag:
            parts.append((tau - tau_in) / self.actuator_lag)
        return np.concatenate(parts)
