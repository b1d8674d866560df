"""Guaranteed (set-membership) estimation of the declared uncertain parameters (docs/theory.md §5.3).

A :class:`~robosmc.uncertainty.ModelUncertainty` declares the true
parameter vector as ``θ = θ̂_0 + D x`` with ``D = [w_d φ_d]`` and every
``|x_d| <= 1`` (a box). Over one sampling interval ``[t_0, t_1]`` of length
``T`` the actuators hold one torque ``τ̄`` (the zero-order hold, after any
delay and saturation), so the exact average of the equation of motion is

    τ̄ = (1/T) ∫ (R(q) q̈ + h(q, q̇)) dt + (1/T) ∫ (f(q̇) + d) dt.

Its rigid-body part is linear in θ. With the interval's midpoint ``q_m =
(q_0 + q_1)/2``, ``q̇_m = (q̇_0 + q̇_1)/2`` and its *exact* mean acceleration
``ā = (q̇_1 - q̇_0)/T``, ``Y(q_m, q̇_m, ā) θ`` is that average to ``O(T²)``
(the midpoint rule: the residual measured at 1 kHz on the LKC arm was
2.6e-6 N·m); a declared ``discretisation`` bound ``ε`` covers it. The
friction and disturbance part is enclosed, per joint, from the declared
bounds over the velocities the joint can have had in the interval: with a
declared ``acceleration_max`` ``a``, ``q̇(t)`` lies in ``[(q̇_0 + q̇_1 -
aT)/2, (q̇_0 + q̇_1 + aT)/2]`` (the tent of slope ``a`` through both ends;
the premise ``|q̇_1 - q̇_0| <= aT`` is checked and an interval where it fails
is not used). Every joint then gives a strip

    L_i <= (Y D)_i x <= U_i,

and the estimate is the box ``[lo, hi]`` (in ``x``) tightened by every strip
in turn by interval constraint propagation: for each direction ``j``,
``a_j x_j ∈ [L - Σ_{k≠j} max a_k x_k, U - Σ_{k≠j} min a_k x_k]`` over the box.
Every ``x`` consistent with all the measurements so far stays in the box
(theory §5.3 proves it), at O(n m) per tick for ``m`` directions.

Excitation: direction ``j`` shrinks at a tick where its torque ``|a_ij|``
is large against the row's width, ``U_i - L_i`` plus ``Σ_{k≠j} |a_ik| (hi_k
- lo_k)``: the payload is resolved while a joint holds it against gravity
or accelerates it, and the friction and disturbance bounds set the floor
(``|x_j|`` can shrink to about ``(U - L)/|a_ij|``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
from numba import njit

from .errors import InvalidParameter, as_vector, check_positive
from .models import RobotModel
from .models.robot import model_with_parameters
from .uncertainty import (ModelUncertainty, beyond_model, friction_error_falling, friction_error_rising,
                          friction_torque)

__all__ = ["ROUNDING", "SetMembershipEstimator", "coordinates", "interval_load", "midpoint_rows",
           "model_with_parameters", "parameter_blocks", "shrunk_to", "tighten"]

#: the strips' bounds are widened by this relative amount (and 1e-12 absolute) for the rounding of their sums
ROUNDING = 1e-12


@njit(cache=True)
def tighten(lo, hi, A, L, U):
    """Tighten the box ``[lo, hi]`` (in place) by the strips ``L_i <= A_i x <= U_i``; the number of empty results.

    One pass over the rows; per row and direction the interval of ``a_j
    x_j`` left by the row's bounds and the others' ranges (module
    docstring). A direction whose interval would be empty is left as it
    was and counted (the strip contradicts the box: a premise failed).

    Parameters
    ----------
    lo, hi : (m,) arrays
        The box, tightened in place.
    A : (n, m) array
        The strips' rows.
    L, U : (n,) arrays
        Their bounds.
    """
    n, m = A.shape
    empty = 0
    for i in range(n):
        smax, smin = 0.0, 0.0
        for j in range(m):
            a = A[i, j]
            if a >= 0:
                smax += a * hi[j]
                smin += a * lo[j]
            else:
                smax += a * lo[j]
                smin += a * hi[j]
        slack = ROUNDING * (abs(smax) + abs(smin) + abs(L[i]) + abs(U[i])) + 1e-12
        for j in range(m):
            a = A[i, j]
            if a == 0.0:
                continue
            if a > 0:
                top, bot = a * hi[j], a * lo[j]
            else:
                top, bot = a * lo[j], a * hi[j]
            upper = U[i] - (smin - bot) + slack  # a_j x_j <= U - Σ_{k≠j} min
            lower = L[i] - (smax - top) - slack  # a_j x_j >= L - Σ_{k≠j} max
            if a > 0:
                new_lo, new_hi = lower / a, upper / a
            else:
                new_lo, new_hi = upper / a, lower / a
            new_lo, new_hi = max(lo[j], new_lo), min(hi[j], new_hi)
            if new_lo > new_hi:
                empty += 1
                continue
            # the sums follow the narrowed direction (still an outer bound: the others' ranges only shrink)
            if a > 0:
                smax += a * (new_hi - hi[j])
                smin += a * (new_lo - lo[j])
            else:
                smax += a * (new_lo - lo[j])
                smin += a * (new_hi - hi[j])
            lo[j], hi[j] = new_lo, new_hi
    return empty


@njit(cache=True)
def interval_load(v0, v1, reach, terms):
    """``(F_lo, F_hi)`` per joint: bounds on the mean of ``f(q̇(t)) + d`` over an interval (N·m).

    ``q̇(t)`` lies in ``[(v0 + v1 - reach)/2, (v0 + v1 + reach)/2]`` (reach =
    ``a T``); ``f̂`` (:func:`~robosmc.uncertainty.friction_torque`) is
    increasing in ``q̇``, its error is a part increasing in ``|q̇|``
    (:func:`~robosmc.uncertainty.friction_error_rising`) plus a part
    decreasing in it (:func:`~robosmc.uncertainty.friction_error_falling`),
    and the friction beyond the model and the disturbance
    (:func:`~robosmc.uncertainty.beyond_model`) increase with ``|q̇|``: each
    is taken at its worst over the hull.

    Parameters
    ----------
    v0, v1 : (n,) arrays
        The velocities at the interval's ends (rad/s).
    reach : (n,) array
        ``a T`` (rad/s).
    terms : TorqueTerms
        ``ModelUncertainty.torque_terms``: the bounds beyond the model and the modelled friction.
    """
    c = 0.5 * (v0 + v1)
    half = 0.5 * reach
    v_lo, v_hi = c - half, c + half
    top = np.maximum(np.abs(v_lo), np.abs(v_hi))
    bottom = np.where((v_lo <= 0) & (v_hi >= 0), 0.0, np.minimum(np.abs(v_lo), np.abs(v_hi)))
    b, F, v_s, m = terms.viscous, terms.coulomb, terms.velocity_scale, terms.margin
    spread = (friction_error_rising(b, F, m, top) + friction_error_falling(F, v_s, m, bottom)
              + beyond_model(terms, top))
    return friction_torque(b, F, v_s, v_lo) - spread, friction_torque(b, F, v_s, v_hi) + spread


def parameter_blocks(uncertainty: ModelUncertainty) -> tuple:
    """``(D_links, D_arm, θ_links, θ_arm)``: the link and armature rows of ``D = [w_d φ_d]`` and of ``θ̂_0``
    (the regressor's two blocks, :func:`midpoint_rows`).

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declaration.
    """
    n = uncertainty.n
    D = uncertainty.directions * uncertainty.weights
    theta = uncertainty.theta
    return (np.ascontiguousarray(D[: 10 * n]), np.ascontiguousarray(D[10 * n:]), theta[: 10 * n].copy(),
            theta[10 * n:].copy())


def midpoint_rows(model: RobotModel, blocks: tuple, q0, qd0, q1, qd1, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, c)`` with ``Y(q_m, q̇_m, ā) θ = A x + c`` for ``θ = θ̂_0 + D x`` (module docstring): the midpoint
    rule's average of ``R q̈ + h`` over an interval of length ``T`` from ``(q0, q̇0)`` to ``(q1, q̇1)``, ``ā =
    (q̇1 - q̇0)/T`` its exact mean acceleration.

    ``Y = [Pinocchio's regressor, diag(ā)]`` (:meth:`~robosmc.models.RobotModel.regressor`).

    Parameters
    ----------
    model : RobotModel
        The kinematics (its data is the scratch space).
    blocks : tuple
        The link and armature rows of ``D`` and of ``θ̂_0`` (:func:`parameter_blocks`).
    q0, qd0, q1, qd1 : (n,) arrays
        The state at the interval's ends.
    T : float
        Its length (s).
    """
    a_mean = (qd1 - qd0) / T
    Y = pin.computeJointTorqueRegressor(model.pin_model, model.data, 0.5 * (q0 + q1), 0.5 * (qd0 + qd1), a_mean)
    D_links, D_arm, th_links, th_arm = blocks
    return Y @ D_links + a_mean[:, None] * D_arm, Y @ th_links + a_mean * th_arm


def shrunk_to(uncertainty: ModelUncertainty, lo, hi, *, word: str = "estimated") -> ModelUncertainty:
    """``uncertainty`` re-centred on the box ``lo <= x <= hi`` of its coordinates and shrunk to it: nominal
    ``θ̂_0 + D (lo + hi)/2``, half-widths ``w_d (hi_d - lo_d)/2``, each label saying so (``word``); every other
    bound as declared. Its members are exactly the box's.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declaration whose directions ``x`` are.
    lo, hi : (m,) arrays
        The box, within ``[-1, 1]`` per direction.
    word : str
        What the labels call the box ("estimated", "identified").
    """
    m = uncertainty.weights.size
    lo, hi = as_vector("lo", lo, m), as_vector("hi", hi, m)
    if np.any(lo < -1) or np.any(hi > 1) or np.any(lo > hi):
        raise InvalidParameter(f"the box must satisfy -1 <= lo <= hi <= 1 per direction, got lo {lo.tolist()}, "
                               f"hi {hi.tolist()}")
    D = uncertainty.directions * uncertainty.weights
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    nominal = model_with_parameters(uncertainty.nominal, uncertainty.theta + D @ mid,
                                    name=f"{uncertainty.base.name} ({word})")
    labels = tuple(f"{lab} ({word}: x in [{a:.3g}, {b:.3g}])" for lab, a, b in zip(uncertainty.labels, lo, hi))
    return replace(uncertainty, nominal=nominal, weights=uncertainty.weights * half, labels=labels,
                   within=(lo.copy(), hi.copy()))


def coordinates(uncertainty: ModelUncertainty, model: RobotModel) -> np.ndarray:
    """The coordinates ``x`` of ``model`` in ``uncertainty``'s box, ``θ = θ̂_0 + D x`` (least squares; exact for a
    member of the set, whose ``|x_d| <= 1``): the truth an estimate must contain.

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declaration.
    model : RobotModel
        A robot with the same kinematics.
    """
    D = uncertainty.directions * uncertainty.weights
    return np.linalg.lstsq(D, model.parameters() - uncertainty.theta, rcond=None)[0]


class SetMembershipEstimator:
    """The box of parameter coordinates consistent with every measurement so far (module docstring).

    Parameters
    ----------
    uncertainty : ModelUncertainty
        The declaration: its box (``|x_d| <= 1`` around ``θ̂_0``), its
        modelled friction and the bounds on friction beyond it and on the
        disturbance. An ``extra_torque`` bound (a function of the state) is
        refused: it cannot be enclosed over an interval; fold it into
        ``disturbance``.
    period : float
        ``T`` (s): the interval between two measurements.
    acceleration_max : float or (n,) array
        ``a`` (rad/s², ``> 0``): a bound on ``|q̈_i|`` inside an interval
        (the tent that encloses the velocities, module docstring). An
        interval whose mean acceleration exceeds it is not used and is
        counted in :attr:`premise_failures`.
    discretisation : float, (n,) array or None
        ``ε`` (N·m, ``>= 0``): the bound on the midpoint rule's residual.
        Default ``(T / 1 ms)² (1e-3 |τ̄_i| + 1e-3 N·m)`` per joint and
        interval: the residual is ``O(T²)``, and this is 400x the one
        measured at 1 kHz on the LKC arm (2.6e-6 N·m) and on the Panda
        (tests/test_estimation.py checks it on a run).

    Examples
    --------
    >>> from robosmc.models import load
    >>> unc = ModelUncertainty.links(load("lkc3"), 0.05, payload=0.5)
    >>> est = SetMembershipEstimator(unc, 1e-3, acceleration_max=200.0)
    >>> est.lower.tolist(), est.upper.tolist()
    ([-1.0, -1.0, -1.0, -1.0], [1.0, 1.0, 1.0, 1.0])
    """

    def __init__(self, uncertainty: ModelUncertainty, period: float, *, acceleration_max,
                 discretisation=None) -> None:
        if not isinstance(uncertainty, ModelUncertainty):
            raise InvalidParameter(f"uncertainty must be a ModelUncertainty, got {type(uncertainty).__name__}")
        if uncertainty.extra_torque is not None:
            raise InvalidParameter("set-membership estimation cannot enclose a state-dependent extra_torque bound "
                                   "over a sampling interval: declare it as a constant disturbance instead")
        n = uncertainty.n
        self.uncertainty = uncertainty
        self.period = check_positive("period", period)
        self.acceleration_max = as_vector("acceleration_max", acceleration_max, n)
        if np.any(self.acceleration_max <= 0):
            raise InvalidParameter(f"acceleration_max must be > 0 rad/s^2 per joint, got "
                                   f"{self.acceleration_max.tolist()}")
        if discretisation is None:
            self.discretisation = None
        else:
            self.discretisation = as_vector("discretisation", discretisation, n)
            if np.any(self.discretisation < 0):
                raise InvalidParameter(f"discretisation must be >= 0 N·m per joint, got "
                                       f"{self.discretisation.tolist()}")
        self.model = uncertainty.nominal.copy()  # the kinematics of the regressor (its parameters are not used)
        self.D = np.ascontiguousarray(uncertainty.directions * uncertainty.weights)
        self.theta0 = uncertainty.theta.copy()
        self._blocks = parameter_blocks(uncertainty)
        self._terms = uncertainty.torque_terms
        self.reset()

    # ----- state ----------------------------------------------------------
    def reset(self) -> None:
        """Back to the declared box, no measurement used."""
        m = self.D.shape[1]
        self._lo, self._hi = -np.ones(m), np.ones(m)
        self.used = 0  # intervals whose strips were applied
        self.premise_failures = 0  # intervals skipped: mean acceleration above acceleration_max
        self.contradictions = 0  # direction updates a strip would have emptied (a declared bound does not hold)

    @property
    def lower(self) -> np.ndarray:
        """``lo`` (m,): the box's lower ends in ``x`` (copy)."""
        return self._lo.copy()

    @property
    def upper(self) -> np.ndarray:
        """``hi`` (m,): the box's upper ends in ``x`` (copy)."""
        return self._hi.copy()

    @property
    def labels(self) -> tuple[str, ...]:
        return self.uncertainty.labels

    def contains(self, x, *, tolerance: float = 1e-9) -> bool:
        """Whether coordinates ``x`` lie in the box (within ``tolerance``, for ``x`` from a least-squares fit)."""
        x = as_vector("x", x, self._lo.size)
        return bool(np.all(x >= self._lo - tolerance) and np.all(x <= self._hi + tolerance))

    def reopen(self, directions) -> None:
        """Return ``directions`` (indices, or labels containing a given word such as ``"payload"``) to ``[-1, 1]``:
        the parameter changed (a payload picked up or released) and the old measurements no longer bind it."""
        idx = self._indices(directions)
        self._lo[idx], self._hi[idx] = -1.0, 1.0

    def _indices(self, directions) -> list[int]:
        if isinstance(directions, str):
            directions = (directions,)
        idx = []
        for d in directions:
            if isinstance(d, str):
                hit = [k for k, lab in enumerate(self.labels) if d in lab]
                if not hit:
                    raise InvalidParameter(f"no declared direction is labelled with {d!r}; labels: "
                                           f"{list(self.labels)}")
                idx += hit
            elif isinstance(d, (int, np.integer)) and 0 <= d < self._lo.size:
                idx.append(int(d))
            else:
                raise InvalidParameter(f"a direction must be a label word or an index in 0..{self._lo.size - 1}, "
                                       f"got {d!r}")
        return idx

    # ----- one interval -------------------------------------------------------
    def strips(self, q0, qd0, q1, qd1, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(A, L, U)``: the strips ``L <= A x <= U`` of the interval from ``(q0, q̇0)`` to ``(q1, q̇1)``
        under the
        held torque ``tau``; ``None`` when its mean acceleration exceeds ``acceleration_max``."""
        T = self.period
        reach = self.acceleration_max * T
        if np.any(np.abs(qd1 - qd0) > reach):
            return None
        A, c = midpoint_rows(self.model, self._blocks, q0, qd0, q1, qd1, T)
        F_lo, F_hi = interval_load(qd0, qd1, reach, self._terms)
        eps = self.discretisation_bound(tau)
        return A, tau - c - F_hi - eps, tau - c - F_lo + eps

    def discretisation_bound(self, tau) -> np.ndarray:
        """``ε`` per joint (N·m) for an interval under the held torque ``tau``: the declared ``discretisation``,
        or the default ``(T / 1 ms)² (1e-3 |τ| + 1e-3)``; the slack each strip keeps for what the midpoint rule
        and a plant engine's own discretisation move the measured average (checked by
        :func:`~robosmc.simulation.undeclared`, kind ``discretisation``)."""
        if self.discretisation is not None:
            return self.discretisation
        return (self.period / 1e-3) ** 2 * (1e-3 * np.abs(np.asarray(tau, dtype=float)) + 1e-3)

    def update(self, q0, qd0, q1, qd1, tau) -> bool:
        """Use one interval (module docstring): tighten the box by its ``n`` strips; ``False`` if it was skipped.

        Parameters
        ----------
        q0, qd0 : (n,) arrays
            The measured state at the interval's start.
        q1, qd1 : (n,) arrays
            At its end, one ``period`` later.
        tau : (n,) array
            The torque the actuators held over it (N·m): after delay and saturation.
        """
        s = self.strips(q0, qd0, q1, qd1, tau)
        if s is None:
            self.premise_failures += 1
            return False
        A, L, U = s
        self.contradictions += int(tighten(self._lo, self._hi, np.ascontiguousarray(A), L, U))
        self.used += 1
        return True

    def rehearse(self, q0, qd0, q1, qd1, tau) -> None:
        """:meth:`update`'s arithmetic on one interval, on copies of the box: nothing changes (a runtime loop's
        rehearsal of the next tick, :meth:`~robosmc.controllers.EstimatingSuction.rehearse`)."""
        s = self.strips(q0, qd0, q1, qd1, tau)
        if s is not None:
            tighten(self._lo.copy(), self._hi.copy(), np.ascontiguousarray(s[0]), s[1], s[2])

    # ----- what is known now ---------------------------------------------------
    def uncertainty_now(self) -> ModelUncertainty:
        """The declaration re-centred on the box and shrunk to it (:func:`shrunk_to`): every other bound as
        declared. Its members are exactly the box's."""
        return shrunk_to(self.uncertainty, self._lo, self._hi)

    def describe(self) -> dict:
        return {"kind": "set-membership (box)", "directions": list(self.labels),
                "lower": self._lo.tolist(), "upper": self._hi.tolist(),
                "acceleration_max": self.acceleration_max.tolist(),
                "discretisation": ("(T/1ms)^2 (1e-3 |tau| + 1e-3) N·m" if self.discretisation is None
                                   else self.discretisation.tolist()),
                "intervals_used": self.used, "premise_failures": self.premise_failures,
                "contradictions": self.contradictions}
