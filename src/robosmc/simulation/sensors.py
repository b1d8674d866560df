"""Between a manipulator plant and its controller: what the sensors measure and what the actuators apply.

Every manipulator plant (:class:`~robosmc.simulation.Plant`, the
Pinocchio one, and :class:`~robosmc.simulation.MujocoPlant`) holds one
:class:`Sensors` and one :class:`Actuators` value, so that a noise, an
encoder resolution, a torque limit or a delay acts the same way whatever
engine integrates the arm, and is checked the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..errors import InvalidParameter, as_vector


def per_joint(name: str, value, n: int, *, nonneg: bool = True) -> np.ndarray:
    """``value`` as ``(n,)`` floats (``None``: zeros), ``>= 0`` unless ``nonneg=False``; the error names
    ``name``."""
    a = np.zeros(n) if value is None else as_vector(name, value, n)
    if nonneg and np.any(a < 0):
        raise InvalidParameter(f"{name} must be >= 0, got {a.tolist()}")
    return a


@dataclass(frozen=True)
class Sensors:
    """The link-side measurement: Gaussian noise (from the run's seeded generator) and position quantisation.

    Build it with :meth:`of`.

    Attributes
    ----------
    position_noise, velocity_noise : (n,) arrays
        Standard deviations (rad, rad/s).
    position_quantization : (n,) array
        Encoder resolution (rad); 0 for none.
    """

    position_noise: np.ndarray
    velocity_noise: np.ndarray
    position_quantization: np.ndarray
    noisy: bool = field(init=False)  # some noise is on (computed once: measure runs every tick)
    quantised: bool = field(init=False)  # some resolution is set

    def __post_init__(self) -> None:
        object.__setattr__(self, "noisy", bool(np.any(self.position_noise > 0) or np.any(self.velocity_noise > 0)))
        object.__setattr__(self, "quantised", bool(np.any(self.position_quantization > 0)))

    @classmethod
    def of(cls, n: int, *, position_noise=0.0, velocity_noise=0.0, position_quantization=0.0) -> "Sensors":
        """Checked sensors for ``n`` joints (each value one for all joints or one per joint, ``>= 0``).

        Parameters
        ----------
        n : int
            Joints.
        position_noise, velocity_noise : float or (n,) array
            Standard deviations (rad, rad/s).
        position_quantization : float or (n,) array
            Encoder resolution (rad).
        """
        return cls(per_joint("position_noise", position_noise, n), per_joint("velocity_noise", velocity_noise, n),
                   per_joint("position_quantization", position_quantization, n))

    def measure(self, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The reading of the link state ``(q, q̇)``: new arrays.

        Parameters
        ----------
        q, qd : (n,) arrays
            The true link state.
        rng : numpy.random.Generator
            The run's generator (the noise).
        """
        n = q.shape[0]
        if self.noisy:
            q = q + self.position_noise * rng.standard_normal(n)
            qd = qd + self.velocity_noise * rng.standard_normal(n)
        if self.quantised:
            res = self.position_quantization
            q = np.where(res > 0, np.round(q / np.where(res > 0, res, 1.0)) * res, q)
        return q.copy(), qd.copy()

    def describe(self) -> dict:
        return {"position_noise": self.position_noise.tolist(), "velocity_noise": self.velocity_noise.tolist(),
                "position_quantization": self.position_quantization.tolist()}


@dataclass(frozen=True)
class Actuators:
    """What reaches the joints: the command delayed by whole samples (the scheduler holds it), saturated.

    Build it with :meth:`of`.

    Attributes
    ----------
    torque_limits : (n,) array or None
        Saturation of the commanded torque (N·m), ``> 0`` (``inf`` where a joint has none); ``None``: none.
    delay_samples : int
        Transport delay in whole controller samples.
    initial_torque : (n,) array
        The torque acting before the first command arrives (N·m).
    """

    torque_limits: np.ndarray | None
    delay_samples: int
    initial_torque: np.ndarray

    @classmethod
    def of(cls, n: int, *, torque_limits=None, delay_samples: int = 0, initial_torque=None,
           unlimited_joints: bool = False) -> "Actuators":
        """Checked actuators for ``n`` joints.

        Parameters
        ----------
        n : int
            Joints.
        torque_limits : float, (n,) array or None
            ``> 0`` (N·m).
        delay_samples : int
            ``>= 0``.
        initial_torque : (n,) array or None
            Default zeros.
        unlimited_joints : bool
            Accept ``inf`` for a joint without a limit (a model file's; a user gives finite limits).
        """
        if torque_limits is not None:
            torque_limits = as_vector("torque_limits", torque_limits, n, finite=not unlimited_joints)
            if np.any(np.isnan(torque_limits)) or np.any(torque_limits <= 0):
                raise InvalidParameter(f"torque_limits must be > 0 N·m, got {torque_limits.tolist()}")
        if not (isinstance(delay_samples, (int, np.integer)) and delay_samples >= 0):
            raise InvalidParameter(f"delay_samples must be a whole number >= 0, got {delay_samples!r}")
        return cls(torque_limits, int(delay_samples), per_joint("initial_torque", initial_torque, n, nonneg=False))

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators can apply (``tau`` itself where there are no limits)."""
        if self.torque_limits is None:
            return tau
        return np.clip(tau, -self.torque_limits, self.torque_limits)

    def describe(self) -> dict:
        return {"torque_limits": None if self.torque_limits is None else self.torque_limits.tolist(),
                "delay_samples": self.delay_samples}


@njit(cache=True)
def _failed(x, n, limit):
    """Whether some link position or velocity ``x[:2n]`` is not a number, or a velocity is above ``limit``."""
    for i in range(n):
        if not abs(x[i]) < np.inf:
            return True
    for i in range(n, 2 * n):
        if not abs(x[i]) <= limit:
            return True
    return False


def link_failure(x: np.ndarray, n: int, max_speed: float) -> str | None:
    """``None`` while the link state ``x[:2n] = (q, q̇)`` is finite and every ``|q̇_i| <= max_speed``, else
    why not."""
    if not _failed(x, n, max_speed):
        return None
    return f"q = {x[:n]}, qd = {x[n:2 * n]} (non-finite or |qd| > max_speed = {max_speed} rad/s)"


def link_state(q0, qd0, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(q0, q̇0)`` checked as ``(n,)`` vectors (``q̇0`` zeros when ``None``)."""
    q0 = as_vector("q0", q0, n)
    return q0, (np.zeros(n) if qd0 is None else as_vector("qd0", qd0, n))
