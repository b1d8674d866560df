"""What the user knows about the robot, turned into the bounds suction control needs.

A :class:`ModelUncertainty` describes a *set* of possible true robots
around a nominal model, through the inertial parameters ``θ`` that ``R`` and
``h`` are linear in (``τ = Y(q, q̇, q̈) θ``, the joint-torque regressor):

    θ_true = θ̂ + Σ_d c_d w_d φ_d,   |c_d| <= 1,

with directions ``φ_d`` and half-widths ``w_d``. Three declarations build
one:

- :meth:`ModelUncertainty.links`: "link l's inertias known within r_l"
  (docs/theory.md §3): link l's whole parameter vector is ``(1 + δ_l)`` times the
  model's, ``|δ_l| <= r_l`` (one direction per link, ``φ = θ̂_l``);
- :meth:`ModelUncertainty.intervals`: physical intervals per link on mass
  (relative), centre of mass (absolute, m) and rotational inertia
  (relative), enclosed by interval arithmetic in a box of the 10 standard
  parameters per link (one direction per parameter);
- either with a payload mass in ``[0, m_max]`` at a stated point of the tip
  body: the nominal model carries ``m_max / 2`` there (the recentring that
  halves the bound) and one more direction of half-width ``m_max / 2``.

Friction (``b_max |q̇| + F_c,max``) and an external disturbance bound add
to ``Δh⁺``; so may any other torque bound (``extra_torque``), e.g. the
motion of another subsystem in a decoupled design.

Because ``R`` and ``h`` are linear in ``θ``, the componentwise bounds

    |ΔR_ij| <= Σ_d w_d |R_d,ij|,     |Δh_i| <= Σ_d w_d |h_d,i| + friction + disturbance

(``R_d``, ``h_d``: mass matrix and bias of direction ``φ_d``) are exact for
the set: each is attained at a vertex ``c_d = ±1``. With ``ΔR = R̂ - R``,
``Δh = ĥ - h`` (estimate minus true, docs/theory.md §1).

The closed-loop bounds that suction control needs (``β_min``, ``Δ_ij``,
``|R⁻¹Δh|``) are algorithms over this data: :mod:`robosmc.design.bounds`
(docs/theory.md §3.2). This module only declares the set and draws members
of it.
"""

from __future__ import annotations

from functools import cached_property
from dataclasses import dataclass, field, replace
from typing import Callable, NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from .errors import InvalidParameter, RobosmcError, as_vector
from .models import Perturbation, RobotModel
from .models.loaders import check_bodies
from .models.robot import model_with_parameters

#: the parts of a declaration that :meth:`ModelUncertainty.scaled` can scale alone
COMPONENTS = ("links", "payload", "friction", "disturbance", "armature")


class UncertaintyTooLarge(RobosmcError, ValueError):
    """The declared uncertainty breaks a condition the controller needs (S85 (40), (45)).

    Parameters
    ----------
    message : str
        What failed, with the numbers.
    term : str
        Which condition: ``"spectral_radius_P"`` (ρ(P) >= 1: R⁻¹R̂ cannot be
        bounded), ``"beta_min"`` (condition (45)), ``"remark1"`` (the gain
        system not guaranteed admissible, scaling off) or ``"A5"`` (not
        admissible at a state, scaling off).
    joint : int or None
        The binding joint (1-based), where one is.
    """

    def __init__(self, message: str, *, term: str = "", joint: int | None = None) -> None:
        super().__init__(message)
        self.term, self.joint = term, joint


def _per_link(name: str, value, n: int, *, upper: float | None = None) -> np.ndarray:
    a = as_vector(name, value, n)
    if np.any(a < 0) or (upper is not None and np.any(a >= upper)):
        rng = f"in [0, {upper:g})" if upper is not None else ">= 0"
        raise InvalidParameter(f"{name} must be {rng} per joint, got {a.tolist()}")
    return a


def _link_bounds(model: RobotModel, inertia, armature: float, armature_range):
    """Checked ``r`` and rotor ranges of :meth:`ModelUncertainty.links`, and the model recentred on half of
    any unknown rotor inertia (the controller's model carries ``a_j / 2``)."""
    n = model.n
    r = _per_link("inertia", inertia, n, upper=1.0)
    if not (np.isfinite(armature) and 0 <= armature < 1):
        raise InvalidParameter(f"armature must be in [0, 1), got {armature!r}")
    arange = _per_link("armature_range", armature_range, n)
    if np.any(arange > 0):
        pm = pin.Model(model.pin_model)
        pm.armature = np.array(pm.armature) + arange / 2
        model = RobotModel(pm, name=model.name, tip_frame=model.tip_frame)
    return model, r, arange


def _link_directions(model: RobotModel, r: np.ndarray, armature: float, arange: np.ndarray):
    """The directions of :meth:`ModelUncertainty.links`: per joint rotor range, per link θ̂_l, relative
    armature."""
    n = model.n
    theta = model.parameters()
    P = theta.size
    dirs, w, labels = [], [], []
    for j in range(n):
        if arange[j] > 0:
            phi = np.zeros(P)
            phi[10 * n + j] = 1.0
            dirs.append(phi)
            w.append(arange[j] / 2)
            labels.append(f"armature {j + 1} (0..{arange[j]:g} kg m^2)")
    for l in range(n):
        if r[l] > 0:
            phi = np.zeros(P)
            phi[10 * l : 10 * l + 10] = theta[10 * l : 10 * l + 10]
            dirs.append(phi)
            w.append(r[l])
            labels.append(f"link {l + 1} (x(1 +- {r[l]:g}))")
    if armature > 0 and np.any(model.armature > 0):
        phi = np.zeros(P)
        phi[10 * n :] = model.armature
        dirs.append(phi)
        w.append(armature)
        labels.append(f"armature (x(1 +- {armature:g}))")
    return dirs, w, labels


PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def _parameter_box(I, rm: float, ac: float, rI: float) -> list[tuple[float, float]]:
    """Intervals enclosing one body's 10 standard parameters ``[m, m c, I_O]`` (Pinocchio's order).

    ``m ∈ m̂(1 ± rm)``, each ``c_k`` within ``± ac``, each ``I_c,ab`` within ``± rI |I_c,ab|``;
    ``I_O = I_c + m (cᵀc 1 - c cᵀ)`` by interval products and squares.
    """
    M = (I.mass * (1 - rm), I.mass * (1 + rm))
    c = [(float(I.lever[k]) - ac, float(I.lever[k]) + ac) for k in range(3)]
    Ic = np.array(I.inertia)
    Ir = {(a, b): (Ic[a, b] - rI * abs(Ic[a, b]), Ic[a, b] + rI * abs(Ic[a,
                                                                         b])) for a in range(3) for b in range(3)}
    mc = [_interval_product(M, c[k]) for k in range(3)]
    sq = [_interval_square(c[k]) for k in range(3)]

    def diag(a, b, k):  # I_O,aa = I_c,aa + m (c_b² + c_k²)
        p = _interval_product(M, (sq[b][0] + sq[k][0], sq[b][1] + sq[k][1]))
        return Ir[(a, a)][0] + p[0], Ir[(a, a)][1] + p[1]

    def off(a, b):  # I_O,ab = I_c,ab - m c_a c_b
        p = _interval_product(M, _interval_product(c[a], c[b]))
        return Ir[(a, b)][0] - p[1], Ir[(a, b)][1] - p[0]

    return [M, *mc, diag(0, 1, 2), off(0, 1), diag(1, 0, 2), off(0, 2), off(1, 2), diag(2, 0, 1)]


def _interval_product(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return min(p), max(p)


def _interval_square(a: tuple[float, float]) -> tuple[float, float]:
    lo, hi = a
    sq = (lo * lo, hi * hi)
    return (0.0 if lo <= 0 <= hi else min(sq)), max(sq)


@dataclass(frozen=True)
class LinkScaling:
    """How :meth:`ModelUncertainty.links` declared the set: what a draw of a true robot varies.

    Attributes
    ----------
    inertia : (n,) array
        ``r_l``: link l's whole parameter vector within ``(1 ± r_l)``.
    armature : float
        Relative bound on the reflected rotor inertias.
    armature_range : (n,) array
        Absolute rotor inertia ranges ``[0, a_j]`` (kg·m²).
    """

    inertia: np.ndarray
    armature: float
    armature_range: np.ndarray
    kind = "links"

    @property
    def relative(self) -> float | None:
        """One ``r`` for every link (what the ``"paper"`` bounds need), else ``None``."""
        r = self.inertia
        return float(r[0]) if np.all(r == r[0]) else None

    def describe(self) -> dict:
        return {"r": self.inertia.tolist(), "armature": self.armature,
                "armature_range": self.armature_range.tolist()}

    def draw(self, base: RobotModel, rng: np.random.Generator, scale: float, payload: float,
             offset: tuple) -> RobotModel:
        """A true robot: every link scaled by one factor in ``1 ± scale r_l``, rotor inertias likewise."""
        n = base.n
        delta = scale * rng.uniform(-1, 1, n) * self.inertia
        if np.any(delta <= -1):
            raise InvalidParameter(f"scale {scale} makes a link factor <= 0")
        true = Perturbation.uniform(n, mass=1 + delta, inertia=1 + delta, payload=payload,
                                    payload_offset=offset).apply(base, name=f"{base.name} (drawn)")
        arange = self.armature_range
        if (self.armature and np.any(base.armature > 0)) or np.any(arange > 0):
            m = pin.Model(true.pin_model)
            arm = base.armature - arange / 2  # the armature as loaded
            m.armature = arm * (1 + scale * rng.uniform(-1, 1) * self.armature) + \
                np.clip(arange / 2 * (1 + scale * rng.uniform(-1, 1, n)), 0, None)
            true = RobotModel(m, name=true.name, tip_frame=true.tip_frame)
        return true


@dataclass(frozen=True)
class PhysicalIntervals:
    """How :meth:`ModelUncertainty.intervals` declared the set (per link: relative mass, absolute
    centre of mass in m, relative inertia).

    Attributes
    ----------
    mass : (n,) array
        Relative mass bound per link.
    com : (n,) array
        Absolute centre-of-mass bound per link (m).
    inertia : (n,) array
        Relative bound on the inertia about the centre of mass.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    kind = "intervals"
    relative = None

    def describe(self) -> dict:
        return {"mass": self.mass.tolist(), "com": self.com.tolist(), "inertia": self.inertia.tolist()}

    def draw(self, base: RobotModel, rng: np.random.Generator, scale: float, payload: float,
             offset: tuple) -> RobotModel:
        """A true robot with every link's mass, centre of mass and inertia drawn in its interval."""
        m = pin.Model(base.pin_model)
        for l in range(base.n):
            I = m.inertias[l + 1]
            mass = I.mass * (1 + scale * rng.uniform(-1, 1) * self.mass[l])
            lever = np.array(I.lever) + scale * rng.uniform(-1, 1, 3) * self.com[l]
            Ic = np.array(I.inertia) * (1 + scale * rng.uniform(-1, 1) * self.inertia[l])
            m.inertias[l + 1] = pin.Inertia(max(mass, 0.0), lever, Ic)
        true = RobotModel(m, name=f"{base.name} (drawn)", tip_frame=base.tip_frame)
        if payload:
            true = Perturbation.uniform(base.n, payload=payload, payload_offset=offset).apply(true, name=true.name)
        return true


@njit(cache=True)
def friction_torque(viscous, coulomb, velocity_scale, qd):
    """``f̂(q̇) = b̂ q̇ + F̂_c tanh(q̇/v_s)`` per joint (N·m): the compensated friction (docs/theory.md §3.2)."""
    return viscous * qd + coulomb * np.tanh(qd / velocity_scale)


@njit(cache=True)
def friction_error_rising(viscous, coulomb, margin, speed):
    """``m (b̂|q̇| + F̂_c)`` at ``|q̇| = speed``: the part of :func:`friction_error` that grows with the speed (the
    coefficients' margin)."""
    return margin * (viscous * speed + coulomb)


@njit(cache=True)
def friction_error_falling(coulomb, velocity_scale, margin, speed):
    """``F̂_c (1 - tanh(|q̇|/v_s))`` at ``|q̇| = speed``: the part of :func:`friction_error` that falls with the
    speed (a Coulomb shape between ``tanh(q̇/v_s)`` and ``sgn``; with the rising part's ``m F̂_c`` the Coulomb
    error's exact worst case, docs/theory.md §3.2). ``margin`` is not used: kept so every friction term takes the
    same arguments."""
    return coulomb * (1 - np.tanh(speed / velocity_scale))


@njit(cache=True)
def friction_error(viscous, coulomb, velocity_scale, margin, qd):
    """``|f - f̂| <= m (b̂|q̇| + F̂_c) + F̂_c (1 - tanh(|q̇|/v_s))`` per joint (N·m; theory §3.2):
    :func:`friction_error_rising` plus :func:`friction_error_falling`; the Coulomb part, ``F̂_c (1 + m -
    tanh(|q̇|/v_s))``, is attained (``F_c = (1 + m) F̂_c`` with ``sgn`` at low speed, ``(1 - m) F̂_c`` with
    ``tanh`` where ``tanh`` is near 1)."""
    a = np.abs(qd)
    return friction_error_rising(viscous, coulomb, margin, a) + friction_error_falling(coulomb, velocity_scale,
                                                                                      margin, a)


class TorqueTerms(NamedTuple):
    """What :func:`torque_error` needs besides ``q̇``: a declaration's bounds beyond its model and its modelled
    friction (:attr:`ModelUncertainty.torque_terms`), per joint.

    Attributes
    ----------
    viscous_max, coulomb_max, disturbance : (n,) arrays
        ``b_max``, ``F_c,max``, ``d``: friction beyond the model and the disturbance (N·m·s/rad, N·m, N·m).
    viscous, coulomb, velocity_scale : (n,) arrays
        ``b̂``, ``F̂_c``, ``v_s`` of the modelled friction (:class:`NominalFriction`).
    margin : float
        ``m``, its declared relative error.
    """

    viscous_max: np.ndarray
    coulomb_max: np.ndarray
    disturbance: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    velocity_scale: np.ndarray
    margin: float


@njit(cache=True)
def beyond_model(terms, speed):
    """``b_max |q̇| + F_c,max + d`` at ``|q̇| = speed``: the friction beyond the model and the disturbance
    (N·m)."""
    return terms.viscous_max * speed + terms.coulomb_max + terms.disturbance


@njit(cache=True)
def torque_error(terms, qd):
    """``d_max = b_max |q̇| + F_c,max + d + |f - f̂|``: :func:`beyond_model` and the modelled friction's error
    (:func:`friction_error`; zero where nothing is modelled), per joint (N·m); ``terms``: :class:`TorqueTerms`."""
    return beyond_model(terms, np.abs(qd)) + friction_error(terms.viscous, terms.coulomb, terms.velocity_scale,
                                                            terms.margin, qd)


@dataclass(frozen=True)
class NominalFriction:
    """The joint friction the controller models (the robot file's, by default) and its declared margin.

    The controller adds ``f̂(q̇) = b̂ q̇ + F̂_c tanh(q̇/v_s)`` to its ``ĥ``; the true
    friction ``b q̇ + F_c σ(q̇)`` is declared to have ``|b - b̂| <= m b̂`` and
    ``|F_c - F̂_c| <= m F̂_c``, with a Coulomb shape ``σ`` between
    ``tanh(q̇/v_s)`` and ``sgn(q̇)`` (the plant's smoothed law at the same
    scale, or an ideal one). Then (docs/theory.md §3.2)
    ``|f - f̂| <= m (b̂|q̇| + F̂_c) + F̂_c (1 - tanh(|q̇|/v_s))``, its Coulomb part exact.

    Attributes
    ----------
    viscous : (n,) array
        ``b̂`` (N·m·s/rad).
    coulomb : (n,) array
        ``F̂_c`` (N·m).
    margin : float
        ``m``, the declared relative error of both.
    velocity_scale : float or (n,) array
        ``v_s`` (rad/s) of the compensating law (per joint after :meth:`for_sampling`).
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    margin: float = 0.25
    velocity_scale: float | np.ndarray = 0.01

    @classmethod
    def of_file(cls, model: RobotModel, margin: float = 0.0) -> "NominalFriction":
        """The robot file's friction (``model.viscous_friction``, ``model.coulomb_friction``).

        Parameters
        ----------
        model : RobotModel
            The robot whose file gives the friction.
        margin : float
            Its declared relative error ``m`` (``>= 0``).

        Examples
        --------
        >>> from robosmc.models import load
        >>> NominalFriction.of_file(load("puma560")).coulomb.round(1).tolist()  # the geared PUMA's, N m
        [26.0, 10.6, 6.4, 1.1, 0.9, 0.6]
        """
        return _nominal_friction(model, True, margin)

    @cached_property
    def active(self) -> bool:
        """Whether any friction is modelled (computed once: the value is immutable)."""
        return bool(np.any(self.viscous > 0) or np.any(self.coulomb > 0))

    @cached_property
    def _scale(self) -> np.ndarray:
        """``v_s`` per joint (contiguous, for the compiled formulas)."""
        return np.ascontiguousarray(np.broadcast_to(np.asarray(self.velocity_scale, dtype=float),
                                                    self.viscous.shape))

    def torque(self, qd: np.ndarray) -> np.ndarray:
        """``f̂(q̇)``, the friction the controller compensates (N·m): :func:`friction_torque`."""
        return friction_torque(self.viscous, self.coulomb, self._scale, np.asarray(qd, dtype=float))

    def error_bound(self, qd: np.ndarray) -> np.ndarray:
        """``|f - f̂| <= m (b̂|q̇| + F̂_c) + F̂_c (1 - tanh(|q̇|/v_s))`` (N·m): :func:`friction_error`."""
        return friction_error(self.viscous, self.coulomb, self._scale, float(self.margin), np.asarray(qd,
                                                                                                      dtype=float))

    def for_sampling(self, window: float, mobility: np.ndarray) -> "NominalFriction":
        """The same friction with each joint's ``v_s`` raised so that the held compensation is resolved.

        The compensation's slope at rest, ``F̂_c / v_s``, acts through the
        oldest command still applied, ``θ = T + D`` earlier (``window``): its
        change over θ is one of the terms the hold and delay's cover bounds
        (docs/theory.md §3.3), ``|R̂⁻¹| (φ |q̈|)`` with ``φ_j = θ F̂_c,j / v_s,j``
        and ``|q̈|`` about ``4 k̄``, so it feeds the gains with a loop gain
        below ``4 Σ_j |R̂⁻¹|_ij φ_j``. With ``m_j = max_i |R̂⁻¹|_ij`` (``mobility``,
        its largest over the motion), ``v_s,j = max(v_s, 16 n θ F̂_c,j m_j)``
        keeps every row sum at 1/4 (a stiffer compensation chatters and breaks
        the continuous-time argument: ``reproduce certificates``, the xArm7's
        and Z1's wrists). The error bound grows with ``v_s`` and stays valid:
        a plant's ``σ`` between ``tanh(q̇/v)`` (``v <= v_s``) and ``sgn`` is also
        between ``tanh(q̇/v_s)`` and ``sgn``.

        Parameters
        ----------
        window : float
            ``θ`` (s): the control period plus the declared delay.
        mobility : (n,) array
            ``max_i |R̂⁻¹|_ij`` per joint j (1/(kg·m²)), the largest on the motion.
        """
        n = self.coulomb.shape[0]
        v = np.maximum(self.velocity_scale, 16.0 * n * window * self.coulomb * np.asarray(mobility, dtype=float))
        return NominalFriction(self.viscous, self.coulomb, self.margin, v)

    def slope(self) -> np.ndarray:
        """``b̂ + F̂_c / v_s`` per joint: the compensation's largest slope (N·m·s/rad), at rest."""
        return self.viscous + self.coulomb / self.velocity_scale

    def describe(self) -> dict:
        return {"viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(), "margin": self.margin,
                "velocity_scale": np.broadcast_to(self.velocity_scale, self.viscous.shape).tolist()}


def _nominal_friction(model: RobotModel, file_friction: bool, margin: float) -> NominalFriction:
    if not (np.isfinite(margin) and margin >= 0):
        raise InvalidParameter(f"friction_margin must be a finite number >= 0, got {margin!r}")
    if file_friction:
        return NominalFriction(model.viscous_friction, model.coulomb_friction, float(margin))
    return NominalFriction(np.zeros(model.n), np.zeros(model.n), float(margin))


def direction_part(label: str) -> str:
    """The declared part a direction belongs to, by its label's first word: ``payload``, ``armature``, else
    ``links`` (:meth:`ModelUncertainty.scaled`'s parts).

    Parameters
    ----------
    label : str
        One of :attr:`ModelUncertainty.labels`.
    """
    first = label.split()[0] if label.split() else ""
    return first if first in ("payload", "armature") else "links"


@dataclass(frozen=True, eq=False)
class ModelUncertainty:
    """A declared set of true robots around ``nominal`` (see the module docstring): immutable data.

    Build it with :meth:`links` or :meth:`intervals`; do not call directly.

    Attributes
    ----------
    nominal : RobotModel
        The controller's model (with half the payload when one is declared).
    base : RobotModel
        The model as loaded (no payload; with half of any ``armature_range``).
    directions : (P, m) array
        Parameter-space directions ``φ_d`` (P = 11 n: 10 per link, then armature).
    weights : (m,) array
        Half-widths ``w_d``.
    labels : tuple of str
        One per direction.
    declaration : LinkScaling or PhysicalIntervals
        What was declared (and so what a drawn true robot varies).
    payload : float
        ``m_max`` (kg) of the payload interval ``[0, m_max]``.
    payload_offset : tuple of float
        Its point in the tip frame (m).
    viscous, coulomb, disturbance : (n,) arrays
        Friction and disturbance bounds not in the model (N·m·s/rad, N·m, N·m).
    extra_torque : callable or None
        ``(q, qd, t) -> (n,)`` further torque bound.
    extra_acceleration : callable or None
        ``(q, qd, t) -> (n,)`` bound (rad/s²) on a further error of the law's
        acceleration ``u`` (it enters ``R⁻¹Δh`` as ``(I + Q)`` times it, without
        the ``|R̂⁻¹|`` of a torque): set by a controller for the sampling and
        delay it covers (:mod:`robosmc.design.delay`); not carried by :meth:`scaled`.
    within : tuple or None
        ``(lo, hi)`` when the set was shrunk to that box of a wider declaration's coordinates and re-centred on
        it (:func:`robosmc.estimation.shrunk_to`: estimated or identified); :meth:`scaled` and :meth:`sample`
        then keep its centre.
    pieces : int
        The rigorous bounds split the payload's interval into this many equal pieces and take the largest over
        them (:func:`robosmc.design.bounds.piecewise_bounds`, docs/theory.md §3.2): the same set, bounded less
        conservatively where the payload is heavy beside the arm, at ``pieces`` times the cost. 1 (default):
        the box whole. Set it with :meth:`in_pieces`.
    friction : NominalFriction
        The friction the controller models and compensates (by default the
        robot file's, with a declared ±25%); ``viscous``/``coulomb`` bound
        friction beyond it.
    torque_terms : TorqueTerms
        The bounds beyond the model and the modelled friction, as
        :func:`torque_error` takes them (derived).
    """

    nominal: RobotModel
    base: RobotModel
    directions: np.ndarray
    weights: np.ndarray
    labels: tuple[str, ...]
    declaration: LinkScaling | PhysicalIntervals
    payload: float = 0.0
    payload_offset: tuple = (0.0, 0.0, 0.0)
    viscous: np.ndarray | None = None
    coulomb: np.ndarray | None = None
    disturbance: np.ndarray | None = None
    extra_torque: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None = None
    friction: NominalFriction | None = None
    extra_acceleration: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None = None
    within: tuple | None = None
    pieces: int = 1
    theta: np.ndarray = field(init=False, repr=False)
    link_directions: np.ndarray = field(init=False, repr=False)
    armature_matrices: np.ndarray = field(init=False, repr=False)
    spatial: tuple | None = field(init=False, repr=False)
    torque_terms: TorqueTerms = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.nominal.n
        set_ = object.__setattr__
        for name in ("viscous", "coulomb", "disturbance"):
            v = getattr(self, name)
            set_(self, name, _per_link(name, 0.0 if v is None else v, n))
        if self.extra_torque is not None and not callable(self.extra_torque):
            raise InvalidParameter("extra_torque must be callable (q, qd, t) -> (n,) torque bound")
        if self.friction is None:
            set_(self, "friction", NominalFriction(np.zeros(n), np.zeros(n)))
        set_(self, "theta", self.nominal.parameters())
        set_(self, "directions", np.array(self.directions, dtype=float))
        set_(self, "weights", np.array(self.weights, dtype=float))
        arm = self.directions[10 * n :]
        # θ̂ (P,), the link part of the directions (10 n, m), the armature part of every R_d (m, n, n)
        # and, when every direction lives on one body, (body per direction, its 6x6 spatial inertia)
        set_(self, "link_directions", self.directions[: 10 * n].copy())
        set_(self, "armature_matrices", np.ascontiguousarray(np.einsum("jd,ij->dij", arm, np.eye(n))))
        set_(self, "spatial", _spatial_directions(self.directions, n))
        if isinstance(self.pieces, bool) or not isinstance(self.pieces, (int, np.integer)) or self.pieces < 1:
            raise InvalidParameter(f"pieces must be an integer >= 1, got {self.pieces!r}")
        if self.pieces > 1 and not any(direction_part(lab) == "payload" for lab in self.labels):
            raise InvalidParameter(f"pieces = {self.pieces} splits the payload's interval, and this declaration "
                                   f"has no payload: declare one (payload > 0) or leave pieces at 1")
        set_(self, "pieces", int(self.pieces))
        f = self.friction
        set_(self, "torque_terms", TorqueTerms(*(np.array(v, dtype=float) for v in (
            self.viscous, self.coulomb, self.disturbance, f.viscous, f.coulomb, f._scale)), float(f.margin)))

    @property
    def relative(self) -> float | None:
        """The one relative bound ``r`` of a :meth:`links` declaration, else ``None``."""
        return self.declaration.relative

    @property
    def loaded(self) -> RobotModel:
        """The model as the user gave it (``base`` less the half of any ``armature_range`` it carries)."""
        d = self.declaration
        if isinstance(d, LinkScaling) and np.any(d.armature_range > 0):
            pm = pin.Model(self.base.pin_model)
            pm.armature = np.array(pm.armature) - d.armature_range / 2
            return RobotModel(pm, name=self.base.name, tip_frame=self.base.tip_frame)
        return self.base

    def in_pieces(self, pieces: int) -> "ModelUncertainty":
        """The same set, its payload's interval split into ``pieces`` for the rigorous bounds (:attr:`pieces`).

        Examples
        --------
        >>> from robosmc.models import load
        >>> ModelUncertainty.links(load("lkc3"), 0.1, payload=0.5).in_pieces(4).pieces
        4
        """
        return replace(self, pieces=pieces)

    def scaled(self, factor: float, component: str | None = None) -> "ModelUncertainty":
        """The same declaration with every bound (or one ``component``'s) times ``factor``.

        Parameters
        ----------
        factor : float
            ``>= 0``; 1 gives the declaration back.
        component : {None, "links", "payload", "friction", "disturbance", "armature"}
            ``None`` scales all; ``"links"`` the link bounds (``inertia``, or
            ``mass``/``com``/``inertia`` of intervals), ``"friction"`` the
            viscous and Coulomb bounds together, ``"armature"`` the relative
            and absolute rotor-inertia bounds.

        Examples
        --------
        >>> from robosmc.models import load
        >>> unc = ModelUncertainty.links(load("lkc3"), 0.2, payload=0.4)
        >>> float(unc.scaled(0.5).payload), unc.scaled(0.5, "payload").declaration.inertia.tolist()
        (0.2, [0.2, 0.2, 0.2])
        """
        if component not in (None,) + COMPONENTS:
            raise InvalidParameter(f"component must be None or one of {COMPONENTS}, got {component!r}")
        if not (np.isfinite(factor) and factor >= 0):
            raise InvalidParameter(f"factor must be a finite number >= 0, got {factor!r}")

        def f(name):
            return factor if component in (None, name) else 1.0

        if self.within is not None:
            return self._scaled_about_centre(f)
        d = self.declaration
        common = dict(payload=self.payload * f("payload"), payload_offset=self.payload_offset,
                      viscous=self.viscous * f("friction"), coulomb=self.coulomb * f("friction"),
                      disturbance=self.disturbance * f("disturbance"), extra_torque=self.extra_torque,
                      file_friction=bool(self.friction.active),
                      friction_margin=self.friction.margin * f("friction"))
        if isinstance(d, LinkScaling):
            out = ModelUncertainty.links(self.loaded, d.inertia * f("links"), armature=d.armature * f("armature"),
                                         armature_range=d.armature_range * f("armature"), **common)
        else:
            out = ModelUncertainty.intervals(self.loaded, mass=d.mass * f("links"), com=d.com * f("links"),
                                             inertia=d.inertia * f("links"), **common)
        return out if self.pieces == 1 or out.payload == 0 else out.in_pieces(self.pieces)

    def _scaled_about_centre(self, f) -> "ModelUncertainty":
        """:meth:`scaled` of a shrunk set (:attr:`within`): each direction's half-width times its part's factor
        (a label's first word says its part: ``payload``, ``armature``, else ``links``), about the same centre."""
        part = [direction_part(lab) for lab in self.labels]
        fr = self.friction
        friction = NominalFriction(fr.viscous, fr.coulomb, margin=fr.margin * f("friction"),
                                   velocity_scale=fr.velocity_scale)
        factor = np.array([f(p) for p in part])
        lo, hi = (np.asarray(v, dtype=float) for v in self.within)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * factor
        return replace(self, weights=self.weights * factor, friction=friction, within=(mid - half, mid + half),
                       viscous=self.viscous * f("friction"), coulomb=self.coulomb * f("friction"),
                       disturbance=self.disturbance * f("disturbance"))

    # ----- declarations -------------------------------------------------
    @classmethod
    def links(
        cls,
        model: RobotModel,
        inertia=0.1,
        *,
        payload: float = 0.0,
        payload_offset=(0.0, 0.0, 0.0),
        armature: float = 0.0,
        armature_range=0.0,
        viscous=0.0,
        coulomb=0.0,
        disturbance=0.0,
        extra_torque=None,
        file_friction: bool = True,
        friction_margin: float = 0.25,
    ) -> "ModelUncertainty":
        """Link l's whole inertial-parameter vector within ``(1 ± r_l)`` of the model's.

        Parameters
        ----------
        model : RobotModel
            The model as known (without payload).
        inertia : float or (n,) array
            ``r_l`` in ``[0, 1)``, per link or one for all.
        payload : float
            ``m_max`` (kg) of a payload in ``[0, m_max]`` at ``payload_offset``
            (m, tip frame); the nominal carries ``m_max / 2``.
        armature : float
            Relative bound on the reflected rotor inertias.
        armature_range : float or (n,) array
            Absolute: a rotor inertia in ``[0, a_j]`` (kg·m²) the model does not
            have; the nominal carries ``a_j / 2`` (recentred), one direction per joint.
        viscous, coulomb, disturbance : float or (n,) array
            Bounds on friction beyond the modelled one (N·m·s/rad, N·m) and on an external torque (N·m).
        file_friction : bool
            Model the robot file's joint friction (``model.viscous_friction``,
            ``model.coulomb_friction``): the controller compensates it and
            declares it known to ``friction_margin``. ``False`` models none
            (say so explicitly; the file's friction is then undeclared unless
            ``viscous``/``coulomb`` cover it).
        friction_margin : float
            Declared relative error of the modelled friction (default ±25%).
        extra_torque : callable or None
            ``(q, qd, t) -> (n,)`` further torque bound added to ``Δh⁺``.
        payload_offset : (3,) array
            The payload's point in the tip frame (m).

        Examples
        --------
        >>> from robosmc.models import load
        >>> unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.5)
        >>> bool(unc.nominal.parameters()[20] > load("lkc3").parameters()[20])  # link 3 carries 0.25 kg
        True
        """
        model, r, arange = _link_bounds(model, inertia, armature, armature_range)
        dirs, w, labels = _link_directions(model, r, armature, arange)
        return cls._build(model, dirs, w, labels, LinkScaling(r, float(armature), arange), payload, payload_offset,
                          dict(viscous=viscous, coulomb=coulomb, disturbance=disturbance,
                               extra_torque=extra_torque,
                               friction=_nominal_friction(model, file_friction, friction_margin)))

    @classmethod
    def intervals(
        cls,
        model: RobotModel,
        *,
        mass=0.1,
        com=0.0,
        inertia=0.1,
        payload: float = 0.0,
        payload_offset=(0.0, 0.0, 0.0),
        viscous=0.0,
        coulomb=0.0,
        disturbance=0.0,
        extra_torque=None,
        file_friction: bool = True,
        friction_margin: float = 0.25,
    ) -> "ModelUncertainty":
        """Physical intervals per link, enclosed in a box of the 10 standard parameters.

        Parameters
        ----------
        mass : float or (n,) array
            Relative: ``m ∈ m̂ (1 ± r_m)``, ``r_m ∈ [0, 1)``.
        com : float or (n,) array
            Absolute (m): each centre-of-mass coordinate within ``± a`` of the model's.
        inertia : float or (n,) array
            Relative: each entry of the inertia about the centre of mass within ``± r_I |I_ab|``.
        payload, payload_offset, viscous, coulomb, disturbance, extra_torque, file_friction, friction_margin
            As in :meth:`links`.
        model : RobotModel
            The model as known (without payload).

        Notes
        -----
        Per link, the standard parameters are ``m``, ``m c`` and the inertia
        about the joint frame origin ``I_O = I_c + m (cᵀc 1 - c cᵀ)``. Interval
        products and squares enclose each one; the box's half-width per
        parameter is the larger distance from the model's value to an end
        of its interval (a symmetric box around the model, containing the
        enclosure).
        """
        n = model.n
        rm = _per_link("mass", mass, n, upper=1.0)
        ac = _per_link("com", com, n)
        rI = _per_link("inertia", inertia, n, upper=1.0)
        theta = model.parameters()
        dirs, w, labels = [], [], []
        for l in range(n):
            for k, (lo, hi) in enumerate(_parameter_box(model.pin_model.inertias[l + 1], rm[l], ac[l], rI[l])):
                t0 = theta[10 * l + k]
                half = max(hi - t0, t0 - lo, 0.0)
                if half > 0:
                    phi = np.zeros(theta.size)
                    phi[10 * l + k] = 1.0
                    dirs.append(phi)
                    w.append(half)
                    labels.append(f"link {l + 1} {PARAMETER_NAMES[k]}")
        return cls._build(model, dirs, w, labels, PhysicalIntervals(rm, ac, rI), payload, payload_offset,
                          dict(viscous=viscous, coulomb=coulomb, disturbance=disturbance,
                               extra_torque=extra_torque,
                               friction=_nominal_friction(model, file_friction, friction_margin)))

    @classmethod
    def _build(cls, model, dirs, w, labels, declaration, payload, offset, fields) -> "ModelUncertainty":
        """Add the payload direction (recentring the nominal) and assemble the declaration."""
        nominal, extra = cls._payload(model, payload, offset)
        dirs, w, labels = dirs + extra[0], w + extra[1], labels + extra[2]
        P = 11 * model.n
        return cls(nominal=nominal, base=model, directions=np.array(dirs).T.reshape(P, len(dirs)),
                   weights=np.array(w),
                   labels=tuple(labels), declaration=declaration, payload=payload, payload_offset=tuple(offset),
                   **fields)

    @staticmethod
    def _payload(model: RobotModel, payload: float, offset) -> tuple[RobotModel, tuple[list, list, list]]:
        if not (np.isfinite(payload) and payload >= 0):
            raise InvalidParameter(f"payload must be a finite mass >= 0 kg, got {payload!r}")
        if payload == 0:
            return model, ([], [], [])
        nominal = Perturbation.uniform(model.n, payload=payload / 2, payload_offset=offset).apply(
            model, name=f"{model.name} (+{payload / 2:g} kg payload)")
        frame = model.pin_model.frames[model.pin_model.getFrameId(model.tip_frame)]
        at = frame.placement.act(np.array(offset, dtype=float))
        j = int(frame.parentJoint) - 1
        phi = np.zeros(11 * model.n)
        phi[10 * j : 10 * j + 10] = pin.Inertia(1.0, at, np.zeros((3, 3))).toDynamicParameters()
        return nominal, ([phi], [payload / 2], [f"payload 0..{payload:g} kg"])

    # ----- describing ---------------------------------------------------
    @property
    def n(self) -> int:
        return self.nominal.n

    def describe(self) -> dict:
        """Plain-JSON description (for ``summary.json`` params)."""
        return {
            "kind": self.declaration.kind,
            "directions": list(self.labels),
            "half_widths": self.weights.tolist(),
            "viscous": self.viscous.tolist(),
            "coulomb": self.coulomb.tolist(),
            "disturbance": self.disturbance.tolist(),
            "extra_torque": self.extra_torque is not None,
            "extra_acceleration": self.extra_acceleration is not None,
            "nominal_friction": self.friction.describe(),
            **self.declaration.describe(),
            "payload": self.payload,
            "payload_offset": self.payload_offset,
            **({} if self.within is None else {"within": {"lower": np.asarray(self.within[0]).tolist(),
                                                          "upper": np.asarray(self.within[1]).tolist()}}),
        }

    # ----- the set's members ----------------------------------------------
    def parameters(self, c) -> np.ndarray:
        """``θ̂ + Σ_d c_d w_d φ_d`` for coefficients ``c`` in ``[-1, 1]``."""
        c = as_vector("c", c, self.weights.size)
        if np.any(np.abs(c) > 1):
            raise InvalidParameter("coefficients c must lie in [-1, 1]")
        return self.theta + self.directions @ (c * self.weights)

    def sample(self, rng: np.random.Generator, *, scale: float = 1.0) -> RobotModel:
        """A physically consistent true robot drawn uniformly inside the set.

        ``scale > 1`` widens every interval by that factor: a plant *outside*
        the declared set, to show a guarantee failing.
        """
        if not isinstance(rng, np.random.Generator):
            raise InvalidParameter(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if self.within is not None:  # a shrunk set: uniform in its own coordinates, about its centre
            theta = self.theta + (self.directions * self.weights) @ (scale * rng.uniform(-1, 1, self.weights.size))
            robot = model_with_parameters(self.nominal, theta, name=f"{self.base.name} (drawn)")
            check_bodies(robot)  # a box of standard parameters can hold non-physical points: refused, not used
            return robot
        half = self.payload / 2
        m_pay = half * (1 + np.clip(scale * rng.uniform(-1, 1), -1, None)) if self.payload else 0.0
        return self.declaration.draw(self.base, rng, scale, m_pay, self.payload_offset)

    def acceleration_bound(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0) -> np.ndarray:
        """``extra_acceleration`` at ``(q, q̇, t)`` (rad/s²), zeros when there is none."""
        if self.extra_acceleration is None:
            return np.zeros(self.n)
        return np.asarray(self.extra_acceleration(q, qd, t), dtype=float)

    def torque_bound(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0) -> np.ndarray:
        """``d_max``: the modelled friction's error, friction beyond it ``b_max |q̇| + F_c,max``, the
        disturbance and any ``extra_torque`` (N·m): :func:`torque_error` plus :meth:`extra_torque_bound`."""
        d = torque_error(self.torque_terms, np.asarray(qd, dtype=float))
        x = self.extra_torque_bound(q, qd, t)
        return d if x is None else d + x

    def extra_torque_bound(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0) -> np.ndarray | None:
        """``extra_torque(q, q̇, t)``, checked (n finite values >= 0), or ``None`` when none is declared."""
        if self.extra_torque is None:
            return None
        x = np.asarray(self.extra_torque(q, qd, t), dtype=float)
        if x.shape != (self.n,) or not np.all(np.isfinite(x)) or np.any(x < 0):
            raise InvalidParameter(f"extra_torque must return {self.n} finite values >= 0, got {x}")
        return x


def spatial_inertia(theta: np.ndarray) -> np.ndarray:
    """The 6x6 spatial inertia (linear first) of 10 dynamic parameters ``[m, mc, I_O]``; linear in them.

    Parameters
    ----------
    theta : (10,) array
        ``[m, m c, I_O]`` in Pinocchio's order.
    """
    m, mc = theta[0], theta[1:4]
    ixx, ixy, iyy, ixz, iyz, izz = theta[4:10]
    S = np.array([[0.0, -mc[2], mc[1]], [mc[2], 0.0, -mc[0]], [-mc[1], mc[0], 0.0]])
    IO = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return np.block([[m * np.eye(3), -S], [S, IO]])


def _spatial_directions(directions: np.ndarray, n: int):
    """For directions that each touch one body: (body index per direction, spatial inertia per direction)."""
    m = directions.shape[1]
    bodies, I6 = np.zeros(m, dtype=int), np.zeros((m, 6, 6))
    for d in range(m):
        touched = [l for l in range(n) if np.any(directions[10 * l : 10 * l + 10, d] != 0)]
        if len(touched) > 1:
            return None
        if touched:
            bodies[d] = touched[0]
            I6[d] = spatial_inertia(directions[10 * touched[0] : 10 * touched[0] + 10, d])
    return bodies, I6
