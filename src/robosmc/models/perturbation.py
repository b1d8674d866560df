"""Perturbed models: the true plant as a scaled copy of the nominal model.

The controller keeps the nominal model; the plant gets
``perturbation.apply(nominal)``. Per link ``j`` (the body moved by joint
``j``) a :class:`Perturbation` scales

- the mass ``m_j`` by ``mass[j]`` (centre of mass and rotational inertia
  about it unchanged),
- the centre-of-mass offset ``c_j`` by ``com[j]``,
- the inertia tensor about the centre of mass by ``inertia[j]``,
- the link length by ``length[j]``: the translation of every joint and
  frame attached to link ``j`` (the next joint, the tool frame),

and adds a payload point mass at ``payload_offset`` in the tip frame;
``armature`` (optional) scales each joint's rotor inertia, the reflected
motor inertia of a geared arm (an inertia parameter like the links').
Scaling mass, first moment and inertia together by ``1 + δ`` scales the
link's whole inertial-parameter vector (docs/theory.md §3: "link l's inertias
known within r_l").

Every factor must be positive, so a scaled body stays physically consistent
(positive mass, inertia positive semidefinite with the triangle inequality);
:func:`check_physical` verifies it on the result for every body that was
consistent in the nominal model.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter, ModelError, as_vector
from .robot import RobotModel


def _factors(name: str, value, n: int) -> tuple[float, ...]:
    a = as_vector(name, value, n)
    if np.any(a <= 0):
        raise InvalidParameter(f"{name} factors must be > 0, got {a.tolist()}")
    return tuple(float(x) for x in a)


def _bound(name: str, r: float) -> float:
    r = float(r)
    if not (0.0 <= r < 1.0):
        raise InvalidParameter(f"{name} relative bound must be in [0, 1), got {r}")
    return r


@dataclass(frozen=True)
class Perturbation:
    """Multiplicative factors per link plus a payload point mass.

    Build with :meth:`uniform` or :meth:`random`; apply with :meth:`apply`.

    Parameters
    ----------
    mass, com, inertia, length : tuple of float
        One positive factor per link (length ``n``).
    payload : float
        Point mass (kg) added to the tip body, ``>= 0``.
    payload_offset : tuple of float
        Its position (m) in the tip frame.
    armature : tuple of float
        One positive factor per joint on the model's rotor inertia, or empty
        (unchanged).

    Examples
    --------
    >>> import numpy as np
    >>> from robosmc.models import load, Perturbation
    >>> arm = load("lkc3")
    >>> p = Perturbation.uniform(arm.n, mass=1.01, com=1.01, inertia=1.01, length=1.01, payload=0.5)
    >>> plant_model = p.apply(arm)
    >>> q = Perturbation.random(arm.n, np.random.default_rng(0), mass=0.1)
    """

    mass: tuple[float, ...]
    com: tuple[float, ...]
    inertia: tuple[float, ...]
    length: tuple[float, ...]
    payload: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    armature: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.mass)
        for name in ("mass", "com", "inertia", "length"):
            object.__setattr__(self, name, _factors(name, getattr(self, name), n))
        if len(self.armature):
            object.__setattr__(self, "armature", _factors("armature", self.armature, n))
        if not (np.isfinite(self.payload) and self.payload >= 0):
            raise InvalidParameter(f"payload must be a finite mass >= 0 kg, got {self.payload}")
        object.__setattr__(self, "payload_offset", tuple(as_vector("payload_offset", self.payload_offset, 3)))

    @property
    def n(self) -> int:
        return len(self.mass)

    @classmethod
    def uniform(
        cls,
        n: int,
        *,
        mass=1.0,
        com=1.0,
        inertia=1.0,
        length=1.0,
        payload: float = 0.0,
        payload_offset=(0.0, 0.0, 0.0),
    ) -> "Perturbation":
        """Explicit factors, each a scalar (every link) or a length-``n`` vector.

        Parameters
        ----------
        n : int
            Number of links.
        mass, com, inertia, length : float or (n,) array
            Factors on each link's mass, centre of mass, rotational inertia and length.
        payload : float
            A point mass (kg) at the tip.
        payload_offset : (3,) array
            Its point in the tip frame (m).
        """
        return cls(
            mass=_factors("mass", mass, n),
            com=_factors("com", com, n),
            inertia=_factors("inertia", inertia, n),
            length=_factors("length", length, n),
            payload=float(payload),
            payload_offset=tuple(payload_offset),
        )

    @classmethod
    def random(
        cls,
        n: int,
        rng: np.random.Generator,
        *,
        mass: float = 0.0,
        com: float = 0.0,
        inertia: float = 0.0,
        length: float = 0.0,
        payload: tuple[float, float] = (0.0, 0.0),
        payload_offset=(0.0, 0.0, 0.0),
    ) -> "Perturbation":
        """Factors drawn independently and uniformly from ``[1 - r, 1 + r]``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The only source of randomness (same seed, same draw).
        mass, com, inertia, length : float
            Relative bounds ``r`` in ``[0, 1)``.
        payload : (float, float)
            Interval (kg) the payload mass is drawn from uniformly.
        n : int
            Number of links.
        payload_offset : (3,) array
            The payload's point in the tip frame (m).
        """
        if not isinstance(rng, np.random.Generator):
            raise InvalidParameter(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        lo, hi = (float(x) for x in payload)
        if not (0 <= lo <= hi):
            raise InvalidParameter(f"payload interval must satisfy 0 <= low <= high, got {payload}")
        draws = {}
        for name, r in (("mass", mass), ("com", com), ("inertia", inertia), ("length", length)):
            r = _bound(name, r)
            draws[name] = tuple(rng.uniform(1 - r, 1 + r, size=n)) if r > 0 else (1.0,) * n
        m = float(rng.uniform(lo, hi)) if hi > lo else lo
        return cls(**draws, payload=m, payload_offset=tuple(payload_offset))

    def to_dict(self) -> dict:
        """Plain-JSON form (for ``summary.json`` params)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    def apply(self, model: RobotModel, *, name: str | None = None) -> RobotModel:
        """Return a new, perturbed :class:`RobotModel`; ``model`` is unchanged.

        Parameters
        ----------
        model : RobotModel
            The nominal model.
        name : str or None
            A label for the true model.
        """
        if model.n != self.n:
            raise InvalidParameter(f"perturbation is for {self.n} links, model {model.name!r} has {model.n}")
        m = pin.Model(model.pin_model)
        if self.armature:
            m.armature = np.asarray(m.armature, dtype=float) * np.asarray(self.armature)
        for j in range(1, m.njoints):
            k = j - 1
            I = m.inertias[j]
            m.inertias[j] = pin.Inertia(I.mass * self.mass[k], I.lever * self.com[k], I.inertia * self.inertia[k])
            L = self.length[k]
            if L != 1.0:
                for c in range(j + 1, m.njoints):
                    if m.parents[c] == j:
                        P = m.jointPlacements[c]
                        m.jointPlacements[c] = pin.SE3(P.rotation, P.translation * L)
                for i in range(len(m.frames)):
                    f = m.frames[i]
                    if f.parentJoint == j and f.type != pin.FrameType.JOINT:
                        f.placement = pin.SE3(f.placement.rotation, f.placement.translation * L)
                        m.frames[i] = f
        out = RobotModel(m, name=name or f"{model.name}*", tip_frame=model.tip_frame)
        if self.payload > 0:
            frame = out.pin_model.frames[out.pin_model.getFrameId(out.tip_frame)]
            at = frame.placement.act(np.array(self.payload_offset))
            j = int(frame.parentJoint)
            m2 = pin.Model(out.pin_model)
            m2.inertias[j] = m2.inertias[j] + pin.Inertia(self.payload, at, np.zeros((3, 3)))
            out = RobotModel(m2, name=out.name, tip_frame=out.tip_frame)
        # a perturbation must not break a body the nominal model had consistent
        check_physical(out, allowed=set(physical_violations(model)))
        return out


def physical_violations(model: RobotModel, *, rtol: float = 1e-9) -> dict[str, str]:
    """Bodies that are not physically consistent, joint name -> reason.

    Consistent: mass ``>= 0`` (zero is accepted because published tables
    give it to a body whose mass never enters the dynamics), the rotational
    inertia about the centre of mass symmetric positive semidefinite, and
    its principal moments obeying the triangle inequality
    ``I_a + I_b >= I_c``. ``rtol`` (relative to the largest moment) absorbs
    rounding: the slender rods of ``lkc3`` sit exactly on the boundary.
    Published tables are not always consistent: the PUMA 560's link 1 has
    only its moment about its own axis (the one that enters the dynamics),
    and its link 3's principal moments 0.0125 + 0.066 < 0.086 kg·m².

    Parameters
    ----------
    model : RobotModel
        The model to check.
    rtol : float
        Relative tolerance of the inequalities.
    """
    m = model.pin_model
    bad: dict[str, str] = {}
    for j in range(1, m.njoints):
        I = m.inertias[j]
        Ic = np.array(I.inertia)
        name = m.names[j]
        if not (np.isfinite(Ic).all() and np.isfinite(I.mass)):
            bad[name] = f"mass {I.mass} kg or inertia {np.diag(Ic).tolist()} not finite"
            continue
        scale = max(np.abs(Ic).max(), 1e-300)
        ev = scale * np.linalg.eigvalsh(0.5 * (Ic / scale + Ic.T / scale))  # scaled: 1e308 would overflow
        a, b, c = np.sort(ev)
        if not I.mass >= 0:
            bad[name] = f"mass {I.mass} kg, expected >= 0"
        elif np.abs(Ic - Ic.T).max() > rtol * scale:
            bad[name] = "inertia tensor is not symmetric"
        elif ev.min() < -rtol * scale:
            bad[name] = f"inertia tensor not positive semidefinite, eigenvalues {ev}"
        elif a + b < c - rtol * scale:
            bad[name] = f"principal moments {ev} break the triangle inequality"
    return bad


def check_physical(model: RobotModel, *, allowed: frozenset[str] | set[str] = frozenset()) -> None:
    """Raise :class:`ModelError` if a body not named in ``allowed`` is inconsistent.

    See :func:`physical_violations` for what consistent means.

    Parameters
    ----------
    model : RobotModel
        The model to check.
    allowed : set of str
        Body names allowed to violate (e.g. as published).
    """
    for name, why in physical_violations(model).items():
        if name not in allowed:
            raise ModelError(f"model {model.name!r}, link of joint {name!r}: {why}")
