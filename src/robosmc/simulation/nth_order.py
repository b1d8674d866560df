"""Plants of the form ``x_j^(n_j) = f_j(X, t) + b_j(X, t) u_j + d_j`` (S85 eqs. 1, 11).

The true system of S85 §2, for the sliding controllers of
:mod:`robosmc.controllers.sliding`, run by the same sampled-data scheduler
and results as the manipulators. The state ``X`` is the channels' states
stacked, ``[x_1, ẋ_1, ..., x_1^(n_1-1), x_2, ...]``; ``f`` and ``b`` are
the user's true functions of ``(X, t)`` (time-varying parameters live in
their ``t`` dependence) and return one value per channel; the disturbance
``d(t, X, rng)`` is sampled once per control tick and held (``rng`` is the
run's seeded generator).

Unmodeled dynamics, each optional:

- an input structural mode per channel, a second-order filter on ``u``,
  ``ü_a + 2ζω u̇_a + ω² u_a = ω² u`` with ``ω = 2πν`` (the §2.3.1 example's
  5 Hz mode); it adds two states per channel;
- a transport delay of whole samples and input saturation (scheduler and
  :meth:`saturate`, as for manipulators);
- Gaussian measurement noise on ``X``.

The result's ``q`` is ``X`` and ``qd`` is ``Ẋ`` at the start of each tick
(its top derivatives from the true dynamics with the applied input), so
``result.e`` is the error vector ``X̃`` when the trajectory is a
:class:`~robosmc.trajectories.StateTrajectory`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ..errors import InvalidParameter, as_vector, check_positive
from .protocol import ODEPlant

StateFunction = Callable[[np.ndarray, float], object]


@dataclass(frozen=True)
class InputMode:
    """A lightly damped second-order filter on one channel's input (Hz, ratio).

    Parameters
    ----------
    frequency : float
        ν (Hz).
    damping_ratio : float
        ζ.
    """

    frequency: float
    damping_ratio: float = 0.05

    def __post_init__(self) -> None:
        check_positive("frequency", self.frequency)
        check_positive("damping_ratio", self.damping_ratio, allow_zero=True)


@dataclass(frozen=True, eq=False)
class NthOrderPlant(ODEPlant):
    """The true n-th order system (see the module docstring).

    Parameters
    ----------
    orders : tuple of int
        ``n_j >= 1`` per channel.
    f : callable
        ``f(X, t) -> (m,)``: the true drift of each channel's top derivative.
    b : callable or float or array_like
        ``b(X, t) -> (m,)``, the true input gains (nonzero); a constant is allowed.
    disturbance : callable or None
        ``d(t, X, rng) -> (m,)``, sampled per tick.
    input_modes : tuple of (InputMode or None), or None
    delay_samples : int
    input_limits : array_like or None
        Saturation of each input (its own unit), ``> 0``.
    state_noise : float or array_like
        Standard deviation of the noise on each measured state entry.
    initial_input : array_like or None
        The input before the first command arrives (delay, mode filter).
    max_state : float
        ``|X|`` above this counts as divergence.

    Examples
    --------
    >>> import numpy as np
    >>> plant = NthOrderPlant(orders=(2,), f=lambda X, t: [-X[0] ** 3], b=1.0)
    >>> plant.rhs(0.0, np.array([1.0, 0.5]), np.array([2.0]), np.zeros(1))
    array([0.5, 1. ])
    """

    orders: tuple[int, ...]
    f: StateFunction
    b: object = 1.0
    disturbance: Optional[Callable] = None
    input_modes: Optional[tuple] = None
    delay_samples: int = 0
    input_limits: Optional[object] = None
    state_noise: object = 0.0
    initial_input: Optional[object] = None
    max_state: float = 1e6
    _top: np.ndarray = field(init=False, repr=False)
    _modes: tuple = field(init=False, repr=False)
    _no_disturbance: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        orders = tuple(self.orders)
        if not orders or any(not (isinstance(o, (int, np.integer)) and o >= 1) for o in orders):
            raise InvalidParameter(f"orders must be whole numbers >= 1, one per channel, got {self.orders!r}")
        set_(self, "orders", tuple(int(o) for o in orders))
        m = len(orders)
        if not callable(self.f):
            raise InvalidParameter("f must be callable f(X, t) -> (m,)")
        if not callable(self.b):
            b = as_vector("b", self.b, m)
            if np.any(b == 0):
                raise InvalidParameter(f"b must be nonzero, got {b.tolist()}")
            set_(self, "b", lambda X, t, _b=b: _b)
        if self.disturbance is not None and not callable(self.disturbance):
            raise InvalidParameter("disturbance must be callable d(t, X, rng) -> (m,)")
        modes = tuple(self.input_modes) if self.input_modes is not None else (None,) * m
        if len(modes) != m or any(md is not None and not isinstance(md, InputMode) for md in modes):
            raise InvalidParameter(f"input_modes must have {m} entries, each an InputMode or None")
        set_(self, "input_modes", modes)
        set_(self, "_modes", tuple(
            (j, 2 * np.pi * md.frequency, md.damping_ratio) for j, md in enumerate(modes) if md is not None))
        if not (isinstance(self.delay_samples, (int, np.integer)) and self.delay_samples >= 0):
            raise InvalidParameter(f"delay_samples must be a whole number >= 0, got {self.delay_samples!r}")
        if self.input_limits is not None:
            lim = as_vector("input_limits", self.input_limits, m)
            if np.any(lim <= 0):
                raise InvalidParameter(f"input_limits must be > 0, got {lim.tolist()}")
            set_(self, "input_limits", lim)
        noise = as_vector("state_noise", self.state_noise, sum(orders))
        if np.any(noise < 0):
            raise InvalidParameter(f"state_noise must be >= 0, got {noise.tolist()}")
        set_(self, "state_noise", noise)
        set_(self, "initial_input", np.zeros(m) if self.initial_input is None
             else as_vector("initial_input", self.initial_input, m))
        check_positive("max_state", self.max_state)
        set_(self, "_top", np.cumsum(orders) - 1)  # index of each channel's highest state derivative
        zero = np.zeros(len(orders))
        zero.setflags(write=False)
        set_(self, "_no_disturbance", zero)

    # ----- layout ------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of inputs (channels)."""
        return len(self.orders)

    @property
    def n_recorded(self) -> int:
        """Length of the state ``X`` (``Σ n_j``)."""
        return int(sum(self.orders))

    @property
    def initial_torque(self) -> np.ndarray:
        """The input acting before the first command arrives: ``initial_input`` (the plant protocol's name)."""
        return self.initial_input

    @property
    def state_size(self) -> int:
        return self.n_recorded + 2 * len(self._modes)

    #: the record is ``(X, Ẋ)``, not a slice of the state
    records_state = False

    @property
    def zero_disturbance(self) -> np.ndarray:
        """The (read-only) zero disturbance the simulator passes when the plant has none."""
        return self._no_disturbance

    def describe(self) -> dict:
        """Plain-JSON description (for ``summary.json`` params)."""
        return {
            "orders": list(self.orders),
            "input_modes": [None if md is None else vars(md) for md in self.input_modes],
            "delay_samples": int(self.delay_samples),
            "input_limits": None if self.input_limits is None else self.input_limits.tolist(),
            "state_noise": self.state_noise.tolist(),
        }

    def initial_state(self, X0, Xd0=None) -> np.ndarray:
        """Full state for initial ``X0`` (``Xd0`` is ignored: ``X`` holds the derivatives)."""
        X0 = as_vector("q0", X0, self.n_recorded)
        extra = [[self.initial_input[j], 0.0] for j, _, _ in self._modes]
        return np.concatenate([X0] + [np.array(e) for e in extra])

    # ----- scheduler interface ---------------------------------------
    def saturate(self, u: np.ndarray) -> np.ndarray:
        if self.input_limits is None:
            return u
        return np.clip(u, -self.input_limits, self.input_limits)

    def measure(self, x: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray]:
        """The measured state ``(X,)`` (one argument for the controller's ``step(t, X)``)."""
        X = x[: self.n_recorded]
        if np.any(self.state_noise > 0):
            X = X + self.state_noise * rng.standard_normal(X.size)
        return (X.copy(),)

    def sample_disturbance(self, t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.disturbance(t, x[: self.n_recorded], rng)

    def record(self, t: float, x: np.ndarray, u: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(X, Ẋ)`` at the start of the tick, ``Ẋ`` with the applied input."""
        N = self.n_recorded
        return x[:N], self.rhs(t, x, u, d)[:N]

    def failure(self, x: np.ndarray) -> str | None:
        X = x[: self.n_recorded]
        if math.isfinite(x.sum()) and np.abs(X).max() <= self.max_state:
            return None
        return f"X = {X} (non-finite or |X| > max_state = {self.max_state})"

    def rhs(self, t: float, x: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``ẋ`` at time ``t`` for the held input ``u`` and disturbance ``d``."""
        N = self.n_recorded
        X = x[:N]
        u_a = np.array(u, dtype=float)
        dx = np.empty_like(x)
        for k, (j, w, z) in enumerate(self._modes):
            ua, uad = x[N + 2 * k], x[N + 2 * k + 1]
            dx[N + 2 * k] = uad
            dx[N + 2 * k + 1] = w * w * (u[j] - ua) - 2 * z * w * uad
            u_a[j] = ua
        dx[:N] = np.concatenate([X[1:], [0.0]])  # shift: x^(i)' = x^(i+1) within a channel
        top = self._top
        dx[top] = np.asarray(self.f(X, t), dtype=float) + np.asarray(self.b(X, t), dtype=float) * u_a + d
        return dx
