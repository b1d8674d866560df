"""The plant: what the real robot has that the controller's model lacks.

``Plant`` = the true rigid-body model (usually a
:class:`~robosmc.models.Perturbation` of the nominal one) plus, each
optional:

- per-joint viscous friction ``b q̇`` and Coulomb friction
  ``F_c tanh(q̇ / v_s)``, smoothed over a stated velocity scale ``v_s`` so
  that a fixed-step integrator handles it honestly (the smoothed law is a
  stiff term of slope ``F_c / v_s``: RK4 at step ``h`` needs
  ``h F_c / (v_s R_ii) < 2.7``: :func:`~robosmc.simulation.undeclared` measures
  the run's integration near rest, kind ``integration``, and
  :func:`~robosmc.simulation.resolving_integration` finds one that resolves it);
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
from typing import Callable, NamedTuple, Optional

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter, check_positive
from ..models import RobotModel, file_torque_limits
from ..uncertainty import friction_torque
from .protocol import ODEPlant
from .sensors import Actuators, Sensors, link_failure, link_state, per_joint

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


class _Layout(NamedTuple):
    """What the 1 kHz paths of a :class:`Plant` branch on, computed once."""

    n: int  # joints
    n_modes: int  # joints with a structural mode
    lag: bool  # an actuator lag
    friction: bool  # any friction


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
    sensors: Sensors = field(init=False, repr=False)
    actuators: Actuators = field(init=False, repr=False)
    _mode_idx: np.ndarray = field(init=False, repr=False)
    _k: np.ndarray = field(init=False, repr=False)
    _c: np.ndarray = field(init=False, repr=False)
    _J: np.ndarray = field(init=False, repr=False)
    _model: RobotModel = field(init=False, repr=False)
    _layout: _Layout = field(init=False, repr=False)
    _no_disturbance: np.ndarray = field(init=False, repr=False)
    _scale: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.model.n
        setattr_ = object.__setattr__
        setattr_(self, "_model", self.model.copy())
        setattr_(self, "viscous_friction", per_joint("viscous_friction", self.viscous_friction, n))
        setattr_(self, "coulomb_friction", per_joint("coulomb_friction", self.coulomb_friction, n))
        check_positive("coulomb_velocity_scale", self.coulomb_velocity_scale)
        act = Actuators.of(n, torque_limits=self.torque_limits, delay_samples=self.delay_samples,
                           initial_torque=self.initial_torque)
        setattr_(self, "actuators", act)
        setattr_(self, "torque_limits", act.torque_limits)
        setattr_(self, "initial_torque", act.initial_torque)
        check_positive("actuator_lag", self.actuator_lag, allow_zero=True)
        self._set_modes(n)
        if self.disturbance is not None and not callable(self.disturbance):
            raise InvalidParameter("disturbance must be callable d(t, q, qd, rng) -> (n,)")
        sensors = Sensors.of(n, position_noise=self.position_noise, velocity_noise=self.velocity_noise,
                             position_quantization=self.position_quantization)
        setattr_(self, "sensors", sensors)
        for name in ("position_noise", "velocity_noise", "position_quantization"):
            setattr_(self, name, getattr(sensors, name))
        check_positive("max_speed", self.max_speed)
        # v_s per joint, for friction_torque
        setattr_(self, "_scale", np.full(n, float(self.coulomb_velocity_scale)))
        # the simulator's d when there is none: rhs skips it
        setattr_(self, "_no_disturbance", _read_only_zeros(n))
        setattr_(self, "_layout", _Layout(
            n, int(self._mode_idx.size), self.actuator_lag > 0,
            bool(np.any(self.viscous_friction > 0) or np.any(self.coulomb_friction > 0))))

    def _set_modes(self, n: int) -> None:
        """The structural modes, checked, and their stiffness, damping and rotor inertia per moded joint."""
        modes = tuple(self.modes) if self.modes is not None else (None,) * n
        if len(modes) != n:
            raise InvalidParameter(f"modes has {len(modes)} entries, expected {n} (one per joint, None for rigid)")
        for i, md in enumerate(modes):
            if md is not None and not isinstance(md, StructuralMode):
                raise InvalidParameter(f"modes[{i}] must be a StructuralMode or None, got {type(md).__name__}")
        idx = np.array([i for i, md in enumerate(modes) if md is not None], dtype=int)
        setattr_ = object.__setattr__
        setattr_(self, "modes", modes)
        setattr_(self, "_mode_idx", idx)
        setattr_(self, "_k", np.array([modes[i].stiffness for i in idx]))
        setattr_(self, "_c", np.array([modes[i].damping for i in idx]))
        setattr_(self, "_J", np.array([modes[i].motor_inertia for i in idx]))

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
        return cls(model, **{"viscous_friction": model.viscous_friction,
                             "coulomb_friction": model.coulomb_friction,
                             "torque_limits": file_torque_limits(model), **options})

    # ----- layout ------------------------------------------------------
    @property
    def n(self) -> int:
        return self._layout.n

    @property
    def n_modes(self) -> int:
        return self._layout.n_modes

    @property
    def state_size(self) -> int:
        return 2 * self.n + 2 * self.n_modes + (self.n if self.actuator_lag > 0 else 0)

    @property
    def n_recorded(self) -> int:
        """Width of the recorded ``q`` (the joints)."""
        return self._layout.n

    #: :meth:`record` is ``x[:2n]`` (the simulator's fast path)
    records_state = True

    def record(self, t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the result stores for state ``x``: link ``(q, q̇)``."""
        n = self._layout.n
        return x[:n], x[n : 2 * n]

    @property
    def zero_disturbance(self) -> np.ndarray:
        """The (read-only) zero disturbance the simulator passes when the plant has none."""
        return self._no_disturbance

    def failure(self, x: np.ndarray) -> str | None:
        """``None`` while ``x`` is admissible, else why not (non-finite, too fast). A non-finite rotor or lag
        state reaches the joint velocities within the same RK4 step, so checking the link state is enough."""
        return link_failure(x, self._layout.n, self.max_speed)

    def describe(self) -> dict:
        """Plain-JSON description (for ``summary.json`` params)."""
        return {
            "model": self.model.name,
            "viscous_friction": self.viscous_friction.tolist(),
            "coulomb_friction": self.coulomb_friction.tolist(),
            "coulomb_velocity_scale": self.coulomb_velocity_scale,
            "torque_limits": self.actuators.describe()["torque_limits"],
            "actuator_lag": self.actuator_lag,
            "delay_samples": self.actuators.delay_samples,
            "modes": [None if m is None else vars(m) for m in self.modes],
            "disturbance": None if self.disturbance is None else getattr(self.disturbance, "__name__", "callable"),
            **self.sensors.describe(),
        }

    def initial_state(self, q0, qd0=None) -> np.ndarray:
        """Full state at ``t = 0`` for link position ``q0`` and velocity ``qd0``."""
        q0, qd0 = link_state(q0, qd0, self.n)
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
        """The torque the actuators apply (:class:`~robosmc.simulation.sensors.Actuators`)."""
        return self.actuators.saturate(tau)

    def measure(self, x: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Sensor reading ``(q, q̇)`` of the link side, with noise and quantisation
        (:class:`~robosmc.simulation.sensors.Sensors`)."""
        n = self._layout.n
        return self.sensors.measure(x[:n], x[n : 2 * n], rng)

    def sample_disturbance(self, t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The disturbance torque for the tick at ``t`` (``disturbance(t, q, qd, rng)``)."""
        n = self._layout.n
        return self.disturbance(t, x[:n], x[n : 2 * n], rng)

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Friction torque opposing motion, ``b q̇ + F_c tanh(q̇ / v_s)``: the law the controllers compensate
        (:func:`robosmc.uncertainty.friction_torque`), with the plant's own coefficients."""
        return friction_torque(self.viscous_friction, self.coulomb_friction, self._scale, qd)

    def rhs(self, t: float, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``ẋ`` for the held actuator command ``tau`` and disturbance ``d`` (time-invariant: ``t`` unused)."""
        n, m, lag, has_friction = self._layout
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


def _read_only_zeros(n: int) -> np.ndarray:
    """The zero disturbance a plant hands the simulator when it has none: read-only, so that it is never
    written."""
    zero = np.zeros(n)
    zero.setflags(write=False)
    return zero
