"""Integrators for the plant between ticks (torque held constant).

- :func:`rk4` : classical fixed-step Runge-Kutta 4 (global error O(h⁴)),
  ``substeps`` steps per tick;
- :func:`solve_ivp_interval` : SciPy's adaptive ``solve_ivp`` over one tick,
  for reference runs (slow, tight tolerances).

Both integrate ``ẋ = f(t, x)`` (SciPy's argument order) on one tick
interval; the simulator restarts them at every tick because the held
torque jumps there.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numba import njit

RHS = Callable[[float, np.ndarray], np.ndarray]


def rk4(f: RHS, t0: float, x: np.ndarray, h: float, substeps: int = 1, args: tuple = ()) -> np.ndarray:
    """Advance ``x`` from ``t0`` by ``substeps`` RK4 steps of ``h / substeps``; ``f(t, x, *args)``.

    Parameters
    ----------
    f : callable
        ``f(t, x, *args) -> ẋ``.
    t0 : float
        Start time (s).
    x : array
        The state at t0.
    h : float
        The interval (s).
    substeps : int
        Steps in it.
    args : tuple
        Extra arguments of f.

    Examples
    --------
    >>> import numpy as np
    >>> x = rk4(lambda t, x: -x, 0.0, np.array([1.0]), 0.1, substeps=10)
    >>> bool(abs(x[0] - np.exp(-0.1)) < 1e-9)
    True
    """
    dt = h / substeps
    half = 0.5 * dt
    x = np.asarray(x, dtype=float)
    for i in range(substeps):
        t = t0 + i * dt
        k1 = f(t, x, *args)
        k2 = f(t + half, _stage(x, half, k1), *args)
        k3 = f(t + half, _stage(x, half, k2), *args)
        k4 = f(t + dt, _stage(x, dt, k3), *args)
        x = _combine(x, dt / 6.0, k1, k2, k3, k4)
    return x


@njit(cache=True)
def _stage(x, a, k):
    """``x + a k``, a Runge-Kutta stage's argument (one compiled call: NumPy's two temporaries cost more at 1
    kHz)."""
    return x + a * k


@njit(cache=True)
def _combine(x, a, k1, k2, k3, k4):
    """``x + a (k1 + 2 k2 + 2 k3 + k4)``, RK4's step (one compiled loop instead of seven NumPy operations)."""
    y = np.empty_like(x)
    for i in range(x.shape[0]):
        y[i] = x[i] + a * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return y


class _TooManyEvaluations(Exception):
    """Raised inside ``solve_ivp`` to stop it (its own ``max_step`` cannot bound the work)."""


def solve_ivp_interval(
    f: RHS, t0: float, x: np.ndarray, h: float, *, method: str = "DOP853", rtol: float = 1e-10,
    atol: float = 1e-12, args: tuple = (), max_evaluations: int = 20_000,
) -> np.ndarray:
    """Advance ``x`` from ``t0`` by ``h`` with SciPy's adaptive ``solve_ivp``; ``f(t, x, *args)``.

    Parameters
    ----------
    f : callable
        ``f(t, x, *args) -> ẋ``.
    t0 : float
        Start time (s).
    x : array
        The state at t0.
    h : float
        The interval (s).
    method : str
        ``solve_ivp``'s method.
    rtol, atol : float
        Its tolerances.
    args : tuple
        Extra arguments of f.
    max_evaluations : int
        The most right-hand-side evaluations over the interval; more (a stiff
        plant for an explicit method) ends the run as a numerical failure.

    Raises
    ------
    FloatingPointError
        When ``solve_ivp`` fails or needs more than ``max_evaluations`` (the
        simulator reports it as a divergence at that tick).
    """
    from scipy.integrate import solve_ivp  # lazily: scipy.integrate (and scipy.optimize) cost ~0.17 s to import
    count = [0]

    def counted(t, y, *a):
        count[0] += 1
        if count[0] > max_evaluations:
            raise _TooManyEvaluations
        return f(t, y, *a)

    try:
        sol = solve_ivp(counted, (t0, t0 + h), x, method=method, rtol=rtol, atol=atol, args=args or None)
    except _TooManyEvaluations:
        raise FloatingPointError(f"solve_ivp ({method}) needed more than {max_evaluations} evaluations over "
                                 f"[{t0:.6g}, {t0 + h:.6g}] s: a stiff plant for this method (use an implicit "
                                 f"method, or rk4 with more substeps)") from None
    if not sol.success:
        raise FloatingPointError(f"solve_ivp ({method}) failed at t = {t0:.6g} s: {sol.message}")
    return sol.y[:, -1]
