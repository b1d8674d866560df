"""What the user knows about the robot, turned into the bounds suction control needs.

A :class:`ModelUncertainty` describes a *set* of possible true robots
around a nominal model, through the inertial parameters ``θ`` that ``R`` and
``h`` are linear in (``τ = Y(q, q̇, q̈) θ``, the joint-torque regressor):

    θ_true = θ̂ + Σ_d c_d w_d φ_d,   |c_d| <= 1,

with directions ``φ_d`` and half-widths ``w_d``. Three declarations build
one:

- :meth:`ModelUncertainty.links`: "link l's inertias known within r_l"
  (SPEC §3): link l's whole parameter vector is ``(1 + δ_l)`` times the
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
``Δh = ĥ - h`` (estimate minus true, SPEC §1).

The closed loop ``q̈ = R⁻¹R̂ u + R⁻¹Δh`` (S85 eq. 38) needs bounds that
involve the true ``R⁻¹``; :meth:`ModelUncertainty.closed_loop` gives them
three ways (``method``):

``"rigorous"`` (default, SPEC §3)
    ``E = R̂⁻¹ΔR`` obeys ``|E| <= P = Σ_d w_d |R̂⁻¹ R_d|``; if ``ρ(P) < 1``,
    ``|R⁻¹R̂ - I| <= Q = P (I - P)⁻¹`` and
    ``|R⁻¹Δh| <= (I + Q)(Σ_d w_d |R̂⁻¹ h_d| + |R̂⁻¹| d_max)``.
``"first-order"``
    the paper's §3.3 practice: ``L_i`` estimated from ``R̂⁻¹``,
    ``Q = |R̂⁻¹| ΔR⁺`` and ``|R̂⁻¹| Δh⁺`` with the exact ``ΔR⁺, Δh⁺`` above.
``"paper"``
    also the paper's shortcut ``ΔR⁺ ≈ r R̂⁺``, ``Δh⁺ ≈ r ĥ⁺ + d_max`` for
    "inertias known to r" (``links`` with one r; payload then ignored).

``Q``'s diagonal gives ``β_i^min = 1 - Q_ii``, ``β_i^max = 1 + Q_ii`` (eq. 46),
its off-diagonal ``Δ_ij`` (A1); the vector bounds ``(L_i⁺)ᵀΔh⁺``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pinocchio as pin

from .errors import InvalidParameter, RobosmcError, as_vector
from .models import Perturbation, RobotModel

METHODS = ("rigorous", "first-order", "paper")


class UncertaintyTooLarge(RobosmcError, ValueError):
    """The declared uncertainty breaks a condition the controller needs (S85 (40), (45))."""


@dataclass(frozen=True)
class ClosedLoopBounds:
    """Bounds on ``R⁻¹R̂ - I`` and ``R⁻¹Δh`` at one state.

    Attributes
    ----------
    Q : (n, n) array
        ``|R⁻¹R̂ - I| <= Q`` componentwise (diagonal: ``1 - β_min``; off: ``Δ_ij``).
    dh : (n,) array
        ``|R⁻¹Δh| <= dh``.
    spectral_radius : float
        ``ρ(P)`` or an upper bound of it (the smaller of the max row and
        column sums, when that is already < 1); rigorous method only, else ``nan``.
    """

    Q: np.ndarray
    dh: np.ndarray
    spectral_radius: float

    @property
    def beta_min(self) -> np.ndarray:
        return 1.0 - np.diag(self.Q)

    @property
    def beta_max(self) -> np.ndarray:
        return 1.0 + np.diag(self.Q)


def _per_link(name: str, value, n: int, *, upper: float | None = None) -> np.ndarray:
    a = as_vector(name, value, n)
    if np.any(a < 0) or (upper is not None and np.any(a >= upper)):
        rng = f"in [0, {upper:g})" if upper is not None else ">= 0"
        raise InvalidParameter(f"{name} must be {rng} per joint, got {a.tolist()}")
    return a


def _interval_product(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return min(p), max(p)


def _interval_square(a: tuple[float, float]) -> tuple[float, float]:
    lo, hi = a
    sq = (lo * lo, hi * hi)
    return (0.0 if lo <= 0 <= hi else min(sq)), max(sq)


@dataclass(frozen=True, eq=False)
class ModelUncertainty:
    """A declared set of true robots around ``nominal`` (see the module docstring).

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
    """

    nominal: RobotModel
    base: RobotModel
    directions: np.ndarray
    weights: np.ndarray
    labels: tuple[str, ...]
    kind: str
    relative: float | None = None
    viscous: np.ndarray | None = None
    coulomb: np.ndarray | None = None
    disturbance: np.ndarray | None = None
    extra_torque: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None = None
    sampler: dict = field(default_factory=dict)
    _theta: np.ndarray = field(init=False, repr=False)
    _split: tuple = field(init=False, repr=False)
    _spatial: tuple | None = field(init=False, repr=False)
    _zero: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.nominal.n
        set_ = object.__setattr__
        for name in ("viscous", "coulomb", "disturbance"):
            v = getattr(self, name)
            set_(self, name, _per_link(name, 0.0 if v is None else v, n))
        if self.extra_torque is not None and not callable(self.extra_torque):
            raise InvalidParameter("extra_torque must be callable (q, qd, t) -> (n,) torque bound")
        set_(self, "_theta", self.nominal.parameters())
        set_(self, "directions", np.array(self.directions, dtype=float))
        set_(self, "weights", np.array(self.weights, dtype=float))
        # the link part of the directions, and the constant armature part of every R_d
        arm = self.directions[10 * n :]
        set_(self, "_split", (self.directions[: 10 * n].copy(),
                              np.einsum("jd,ij->dij", arm, np.eye(n)) if arm.size else 0.0))
        set_(self, "_spatial", _spatial_directions(self.directions, n))
        set_(self, "_zero", np.zeros(n))  # q̈ = 0 for the bias regressor (read only)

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
            Bounds on friction not in the model (N·m·s/rad, N·m) and on an
            external torque (N·m), per joint.
        extra_torque : callable or None
            ``(q, qd, t) -> (n,)`` further torque bound added to ``Δh⁺``.

        Examples
        --------
        >>> from robosmc.models import load
        >>> unc = ModelUncertainty.links(load("lkc3"), 0.1, payload=0.5)
        >>> bool(unc.nominal.parameters()[20] > load("lkc3").parameters()[20])  # link 3 carries 0.25 kg
        True
        """
        n = model.n
        r = _per_link("inertia", inertia, n, upper=1.0)
        if not (np.isfinite(armature) and 0 <= armature < 1):
            raise InvalidParameter(f"armature must be in [0, 1), got {armature!r}")
        arange = _per_link("armature_range", armature_range, n)
        if np.any(arange > 0):  # recentre: the controller's model carries half the unknown rotor inertia
            pm = pin.Model(model.pin_model)
            pm.armature = np.array(pm.armature) + arange / 2
            model = RobotModel(pm, name=model.name, tip_frame=model.tip_frame)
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
        return cls._build(model, dirs, w, labels, "links", payload, payload_offset,
                          dict(relative=float(r[0]) if np.all(r == r[0]) else None, viscous=viscous, coulomb=coulomb,
                               disturbance=disturbance, extra_torque=extra_torque),
                          {"r": r, "armature": armature, "armature_range": arange})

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
        payload, payload_offset, viscous, coulomb, disturbance, extra_torque
            As in :meth:`links`.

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
        m_ = model.pin_model
        theta = model.parameters()
        P = theta.size
        dirs, w, labels = [], [], []
        names = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
        for l in range(n):
            I = m_.inertias[l + 1]
            M = (I.mass * (1 - rm[l]), I.mass * (1 + rm[l]))
            c = [(float(I.lever[k]) - ac[l], float(I.lever[k]) + ac[l]) for k in range(3)]
            Ic = np.array(I.inertia)
            Ir = {(a, b): (Ic[a, b] - rI[l] * abs(Ic[a, b]), Ic[a, b] + rI[l] * abs(Ic[a, b]))
                  for a in range(3) for b in range(3)}
            mc = [_interval_product(M, c[k]) for k in range(3)]
            sq = [_interval_square(c[k]) for k in range(3)]

            def diag(a, b, k):  # I_O,aa = I_c,aa + m (c_b² + c_k²)
                s = (sq[b][0] + sq[k][0], sq[b][1] + sq[k][1])
                p = _interval_product(M, s)
                return Ir[(a, a)][0] + p[0], Ir[(a, a)][1] + p[1]

            def off(a, b):  # I_O,ab = I_c,ab - m c_a c_b
                p = _interval_product(M, _interval_product(c[a], c[b]))
                return Ir[(a, b)][0] - p[1], Ir[(a, b)][1] - p[0]

            box = [M, *mc, diag(0, 1, 2), off(0, 1), diag(1, 0, 2), off(0, 2), off(1, 2), diag(2, 0, 1)]
            for k, (lo, hi) in enumerate(box):
                t0 = theta[10 * l + k]
                half = max(hi - t0, t0 - lo, 0.0)
                if half > 0:
                    phi = np.zeros(P)
                    phi[10 * l + k] = 1.0
                    dirs.append(phi)
                    w.append(half)
                    labels.append(f"link {l + 1} {names[k]}")
        return cls._build(model, dirs, w, labels, "intervals", payload, payload_offset,
                          dict(viscous=viscous, coulomb=coulomb, disturbance=disturbance, extra_torque=extra_torque),
                          {"mass": rm, "com": ac, "inertia": rI})

    @classmethod
    def _build(cls, model, dirs, w, labels, kind, payload, offset, fields, sampler) -> "ModelUncertainty":
        """Add the payload direction (recentring the nominal) and assemble the declaration."""
        nominal, extra = cls._payload(model, payload, offset)
        dirs, w, labels = dirs + extra[0], w + extra[1], labels + extra[2]
        P = 11 * model.n
        return cls(nominal=nominal, base=model, directions=np.array(dirs).T.reshape(P, len(dirs)), weights=np.array(w),
                   labels=tuple(labels), kind=kind, **fields,
                   sampler={**sampler, "payload": payload, "payload_offset": tuple(offset)})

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
            "kind": self.kind,
            "directions": list(self.labels),
            "half_widths": self.weights.tolist(),
            "viscous": self.viscous.tolist(),
            "coulomb": self.coulomb.tolist(),
            "disturbance": self.disturbance.tolist(),
            "extra_torque": self.extra_torque is not None,
            **{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.sampler.items()},
        }

    # ----- the set's members ----------------------------------------------
    def parameters(self, c) -> np.ndarray:
        """``θ̂ + Σ_d c_d w_d φ_d`` for coefficients ``c`` in ``[-1, 1]``."""
        c = as_vector("c", c, self.weights.size)
        if np.any(np.abs(c) > 1):
            raise InvalidParameter("coefficients c must lie in [-1, 1]")
        return self._theta + self.directions @ (c * self.weights)

    def sample(self, rng: np.random.Generator, *, scale: float = 1.0) -> RobotModel:
        """A physically consistent true robot drawn uniformly inside the set.

        ``scale > 1`` widens every interval by that factor: a plant *outside*
        the declared set, to show a guarantee failing.
        """
        if not isinstance(rng, np.random.Generator):
            raise InvalidParameter(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        s = self.sampler
        n = self.n
        base = self.base
        m_pay = s["payload"] / 2 * (1 + np.clip(scale * rng.uniform(-1, 1), -1, None)) if s["payload"] else 0.0
        if self.kind == "links":
            delta = scale * rng.uniform(-1, 1, n) * s["r"]
            if np.any(delta <= -1):
                raise InvalidParameter(f"scale {scale} makes a link factor <= 0")
            true = Perturbation.uniform(n, mass=1 + delta, inertia=1 + delta, payload=m_pay,
                                        payload_offset=s["payload_offset"]).apply(base, name=f"{base.name} (drawn)")
            arange = s.get("armature_range", np.zeros(n))
            if (s["armature"] and np.any(base.armature > 0)) or np.any(arange > 0):
                m = pin.Model(true.pin_model)
                arm = base.armature - arange / 2  # the armature as loaded
                m.armature = arm * (1 + scale * rng.uniform(-1, 1) * s["armature"]) + \
                    np.clip(arange / 2 * (1 + scale * rng.uniform(-1, 1, n)), 0, None)
                true = RobotModel(m, name=true.name, tip_frame=true.tip_frame)
            return true
        m = pin.Model(base.pin_model)
        for l in range(n):
            I = m.inertias[l + 1]
            mass = I.mass * (1 + scale * rng.uniform(-1, 1) * s["mass"][l])
            lever = np.array(I.lever) + scale * rng.uniform(-1, 1, 3) * s["com"][l]
            Ic = np.array(I.inertia) * (1 + scale * rng.uniform(-1, 1) * s["inertia"][l])
            m.inertias[l + 1] = pin.Inertia(max(mass, 0.0), lever, Ic)
        true = RobotModel(m, name=f"{base.name} (drawn)", tip_frame=base.tip_frame)
        if m_pay:
            true = Perturbation.uniform(n, payload=m_pay, payload_offset=s["payload_offset"]).apply(true,
                                                                                                   name=true.name)
        return true

    # ----- bounds ---------------------------------------------------------
    def direction_terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``R_d(q)`` (m, n, n) and ``h_d(q, q̇)`` (m, n) of every direction (the fast path).

        When every direction lives on one body (all the declarations here),
        ``R_d = J_lᵀ I_d J_l`` with the body's local Jacobian ``J_l`` (one
        ``computeJointJacobians`` for all bodies) and the direction's spatial
        inertia ``I_d`` (linear in the 10 parameters), plus the armature part;
        ``h_d = Y(q, q̇, 0) φ_d`` from one regressor call. Otherwise, and as
        the reference a test compares with, :meth:`direction_terms_regressor`.
        """
        if self._spatial is None:
            return self.direction_terms_regressor(q, qd)
        J, h_d = self.jacobian_terms(q, qd)
        bodies, I6 = self._spatial
        Jd = J[bodies]  # (m, 6, n)
        R_d = Jd.transpose(0, 2, 1) @ (I6 @ Jd) + self._split[1]  # batched J_lᵀ I_d J_l
        return np.ascontiguousarray(R_d), h_d

    def jacobian_terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every body's local Jacobian ``(n, 6, n)`` and every direction's ``h_d`` ``(m, n)`` at ``(q, q̇)``."""
        model = self.nominal
        n = model.n
        pm, data = model.pin_model, model._data
        zero = self._zero
        h_d = np.ascontiguousarray((pin.computeJointTorqueRegressor(pm, data, q, qd, zero) @ self._split[0]).T)
        pin.computeJointJacobians(pm, data, q)
        J = np.empty((n, 6, n))
        for j in range(n):
            J[j] = pin.getJointJacobian(pm, data, j + 1, pin.LOCAL)
        return J, h_d

    def direction_terms_regressor(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``R_d(q)`` (m, n, n) and ``h_d(q, q̇)`` (m, n) of every direction, from the regressor.

        Column j of every ``R_d`` is ``(Y(q, 0, e_j) - Y(q, 0, 0)) φ_d`` (the
        regressor is affine in q̈); ``h_d = Y(q, q̇, 0) φ_d``. The armature part
        of ``φ_d`` contributes ``diag(φ_d,arm)`` to ``R_d`` and nothing to ``h_d``.
        """
        model = self.nominal
        n = model.n
        pm, data = model.pin_model, model._data
        zero = np.zeros(n)
        links, arm = self._split
        Y0 = pin.computeJointTorqueRegressor(pm, data, q, zero, zero).copy()
        h_d = np.ascontiguousarray((pin.computeJointTorqueRegressor(pm, data, q, qd, zero) @ links).T)
        Yacc = np.empty((n, n, links.shape[0]))
        e = np.zeros(n)
        for j in range(n):
            e[j] = 1.0
            Yacc[j] = pin.computeJointTorqueRegressor(pm, data, q, zero, e)
            e[j] = 0.0
        Yacc -= Y0
        R_d = np.ascontiguousarray(np.tensordot(Yacc, links, axes=(2, 0)).transpose(2, 1, 0) + arm)  # (m, i, j)
        return R_d, h_d

    def torque_bound(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0) -> np.ndarray:
        """``d_max``: friction ``b_max |q̇| + F_c,max``, disturbance and any ``extra_torque`` (N·m)."""
        d = self.viscous * np.abs(qd) + self.coulomb + self.disturbance
        if self.extra_torque is not None:
            x = np.asarray(self.extra_torque(q, qd, t), dtype=float)
            if x.shape != (self.n,) or not np.all(np.isfinite(x)) or np.any(x < 0):
                raise InvalidParameter(f"extra_torque must return {self.n} finite values >= 0, got {x}")
            d = d + x
        return d

    def delta_bounds(self, q, qd, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Exact componentwise ``ΔR⁺`` (n, n) and ``Δh⁺`` (n,) over the declared set at ``(q, q̇)``."""
        q = as_vector("q", q, self.n)
        qd = as_vector("qd", qd, self.n)
        R_d, h_d = self.direction_terms(q, qd)
        w = self.weights
        return np.tensordot(w, np.abs(R_d), 1), np.abs(h_d).T @ w + self.torque_bound(q, qd, t)

    def closed_loop(self, q, qd, t: float = 0.0, *, method: str = "rigorous",
                    M: np.ndarray | None = None, h: np.ndarray | None = None,
                    M_used: np.ndarray | None = None) -> ClosedLoopBounds:
        """Bounds on ``R⁻¹R̂ - I`` and ``R⁻¹Δh`` at ``(q, q̇)`` (see the module docstring).

        ``M``, ``h``: the nominal ``R̂(q)``, ``ĥ(q, q̇)`` if the caller has them
        already. ``M_used``: the inertia matrix the controller actually uses
        when it is a simplification of the nominal one (e.g. block-diagonal,
        :func:`block_diagonal`); its known difference ``N = M_used - R̂`` joins
        the uncertainty: ``E = M_used⁻¹ (M_used - R)`` obeys
        ``|E| <= |M_used⁻¹ N| + Σ_d w_d |M_used⁻¹ R_d|``, and ``R̂`` is replaced
        by ``M_used`` everywhere above.

        Raises
        ------
        UncertaintyTooLarge
            If ``ρ(P) >= 1`` (rigorous) or some ``β_i^min <= 0`` (condition (45)).
        """
        if method not in METHODS:
            raise InvalidParameter(f"method must be one of {METHODS}, got {method!r}")
        model = self.nominal
        M = model._M(q).copy() if M is None else M
        N = None if M_used is None else M_used - M
        Linv = np.linalg.inv(M if M_used is None else M_used)
        Labs = np.abs(Linv)
        d_max = self.torque_bound(q, qd, t)
        rho = float("nan")
        if method == "paper":
            if self.relative is None:
                raise InvalidParameter("method 'paper' needs a links() declaration with one relative bound r")
            hh = model._h(q, qd) if h is None else h
            r = self.relative
            Q = Labs @ (r * np.abs(M) + (0.0 if N is None else np.abs(N)))
            dh = Labs @ (r * np.abs(hh) + d_max)
        else:
            R_d, h_d = self.direction_terms(q, qd)
            w = self.weights
            if method == "first-order":
                Q = Labs @ (np.tensordot(w, np.abs(R_d), 1) + (0.0 if N is None else np.abs(N)))
                dh = Labs @ (np.abs(h_d).T @ w + d_max)
            else:
                P = np.tensordot(w, np.abs(Linv @ R_d), 1)  # Σ_d w_d |R̂⁻¹ R_d|
                if N is not None:
                    P = P + np.abs(Linv @ N)
                rho = float(min(P.sum(axis=1).max(), P.sum(axis=0).max()))  # bounds ρ(P) for P >= 0
                if rho >= 1:
                    rho = float(np.max(np.abs(np.linalg.eigvals(P))))
                if rho >= 1:
                    raise UncertaintyTooLarge(
                        f"declared inertia uncertainty too large at q = {np.round(q, 4).tolist()}: the spectral "
                        f"radius of P = sum_d w_d |R^-1 R_d| is {rho:.3g} >= 1, so R^-1 R_hat cannot be bounded")
                Q = P @ np.linalg.inv(np.eye(model.n) - P)
                dh = (np.eye(model.n) + Q) @ (np.abs(Linv @ h_d.T) @ w + Labs @ d_max)
        bmin = 1.0 - np.diag(Q)
        if np.any(bmin <= 0):
            i = int(np.argmin(bmin))
            raise UncertaintyTooLarge(
                f"joint {i + 1}: beta_min = {bmin[i]:.3g} <= 0 at q = {np.round(q, 4).tolist()}; condition (45) "
                f"L_i^T R_hat_i > 0 cannot be guaranteed (declared uncertainty too large, method {method!r})")
        return ClosedLoopBounds(Q=Q, dh=dh, spectral_radius=rho)


def spatial_inertia(theta: np.ndarray) -> np.ndarray:
    """The 6x6 spatial inertia (linear first) of 10 dynamic parameters ``[m, mc, I_O]``; linear in them."""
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


def block_diagonal(M: np.ndarray, groups) -> np.ndarray:
    """``M`` with every entry coupling two different ``groups`` of joints set to zero.

    The simplified inertia of a decoupled design (S85 §3.1): e.g. groups
    ``[(0, 1, 2), (3, 4, 5)]`` for a wrist-partitioned arm.
    """
    out = np.zeros_like(M)
    for g in groups:
        ix = np.ix_(g, g)
        out[ix] = M[ix]
    return out
