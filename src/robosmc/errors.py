"""Exceptions raised by robosmc, and the argument checks that raise them.

Every check names the argument, the value it got and what is accepted, so
that bad input fails before any long computation with a message a user can
act on (``"q0 has shape (3,), expected (2,)"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


class RobosmcError(Exception):
    """Base class of every robosmc error."""


class InvalidParameter(RobosmcError, ValueError):
    """An argument is out of range, of the wrong shape, or not finite."""


class ModelError(RobosmcError, ValueError):
    """A robot description cannot be loaded or is not supported."""


class SimulationDiverged(RobosmcError, RuntimeError):
    """The plant state became non-finite or left the admissible region.

    Attributes
    ----------
    t : float
        Time (s) of the last tick at which the state was checked.
    state : numpy.ndarray
        The full plant state at that time (rigid ``q, qd`` first).
    """

    def __init__(self, message: str, *, t: float, state: np.ndarray) -> None:
        super().__init__(message)
        self.t = float(t)
        self.state = np.array(state, dtype=float, copy=True)


def as_vector(name: str, value: Any, n: int | None = None, *, finite: bool = True) -> np.ndarray:
    """Return ``value`` as a float vector of length ``n`` (a scalar is broadcast).

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : array_like
        A scalar (broadcast) or a vector.
    n : int or None
        The expected length.
    finite : bool
        Refuse NaN and inf.

    Raises
    ------
    InvalidParameter
        If the shape is not ``(n,)`` (or scalar) or an entry is not finite.
    """
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"{name} must be numeric, got {value!r}") from exc
    if a.ndim == 0 and n is not None:
        a = np.full(n, float(a))
    if a.ndim != 1 or (n is not None and a.shape[0] != n):
        expected = f"({n},)" if n is not None else "(k,)"
        raise InvalidParameter(f"{name} has shape {a.shape}, expected {expected}")
    if finite and not np.all(np.isfinite(a)):
        raise InvalidParameter(f"{name} must be finite, got {a}")
    return a


def as_matrix(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    """Return ``value`` as a finite float matrix of the given shape.

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : array_like
        The value.
    shape : (int, int)
        The expected shape.
    """
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"{name} must be numeric, got {value!r}") from exc
    if a.shape != shape:
        raise InvalidParameter(f"{name} has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidParameter(f"{name} must be finite")
    return a


def check_whole(name: str, value: Any, least: int) -> int:
    """Return ``value`` as an int, checked a whole number ``>= least`` (a bool is not one).

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : int
        The value.
    least : int
        The smallest accepted.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise InvalidParameter(f"{name} must be a whole number >= {least}, got {value!r}")
    return int(value)


def check_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, checked ``> 0`` (or ``>= 0``) and finite.

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : float
        The value.
    allow_zero : bool
        Accept 0.
    """
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"{name} must be a number, got {value!r}") from exc
    ok = v >= 0 if allow_zero else v > 0
    if not (ok and np.isfinite(v)):
        rng = ">= 0" if allow_zero else "> 0"
        raise InvalidParameter(f"{name} must be finite and {rng}, got {value!r}")
    return v
