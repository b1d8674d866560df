"""When a declaration is refused: why, and the largest declaration that would certify.

The suction controller refuses a declared set when, somewhere on the
desired trajectory, ``R⁻¹R̂`` cannot be bounded (``ρ(P) >= 1``), condition
(45) fails (``β_min <= 0``), or, with Remark 2's scaling off, the gain
system is not guaranteed admissible (docs/theory.md §3), or the sampling
and delay it covers feed the gains with a loop gain of 1 or more
(:func:`robosmc.design.delay.loop_gain`). Every one of these
conditions gets worse as the declared set grows (``P`` and ``Q`` are
increasing in every half-width), so certifiability is monotone in a common
scale factor of the declaration and in the scale of each of its parts:
:func:`largest_certifiable` finds the largest factors by bisection.

λ plays no part in the first three: ``ρ(P)``, ``β_min`` and Remark 1's test
depend on the set and on the motion, not on the bandwidth, so no choice of
λ turns such a refusal into a certificate (:attr:`Refusal.bandwidth_note`
says so). The delay's loop gain is linear in λ: its refusal names the λ
below which it passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameter, check_positive
from ..trajectories import Trajectory
from ..uncertainty import COMPONENTS, ModelUncertainty, UncertaintyTooLarge, direction_part
from .delay import delay_check, round_down
from .suction import desired_rows, remark2_scale, resolved_friction

BANDWIDTH_NOTE = ("no bandwidth certifies it: rho(P), beta_min and the Remark 1 test depend on the declared set "
                  "and the motion, not on lambda")
DELAY_NOTE = ("a lower lambda certifies it: the delay's loop gain rises with lambda (the message names the "
              "lambda, checked)")


@dataclass(frozen=True)
class Refusal:
    """Why a declaration was refused, and the largest one that certifies.

    Attributes
    ----------
    message : str
        The refusal, with its numbers.
    term : str
        The binding condition (see :class:`~robosmc.uncertainty.UncertaintyTooLarge`).
    joint : int or None
        The binding joint (1-based), where one is.
    largest_scale : float
        The largest ``s ∈ [0, 1]`` such that the whole declaration times ``s`` certifies.
    largest_component : dict
        Per declared part (``links``, ``payload``, ``friction``, ...), the
        largest factor on that part alone (the others as declared) and the
        value it gives; parts the declaration does not have are left out.
    tolerance : float
        Relative width of the bisection bracket: ``1.05 x`` a reported factor is refused.
    bandwidth_note : str
        Whether another λ would help.
    """

    message: str
    term: str
    joint: int | None
    largest_scale: float
    largest_component: dict = field(default_factory=dict)
    tolerance: float = 0.01
    bandwidth_note: str = BANDWIDTH_NOTE

    def to_dict(self) -> dict:
        """Plain JSON (``summary.json``'s ``refused`` entries)."""
        return dict(vars(self))

    def summary(self) -> str:
        """Lines for the command line and ``report.md``."""
        where = f" (joint {self.joint})" if self.joint else ""
        lines = [f"refused: {self.term}{where}: {self.message}",
                 f"  largest certifiable declaration: {printed_factor(self.largest_scale)} x the declared one"]
        for part, c in self.largest_component.items():
            lines.append(f"  {part} alone (the rest as declared): up to {printed_factor(c['factor'])} x, i.e. "
                         f"{with_units(part, c['value'])}")
        lines.append(f"  {self.bandwidth_note}")
        return "\n".join(lines)


def refusal_of(unc: ModelUncertainty, trajectory: Trajectory, *, period: float, bounds: str = "rigorous",
               structure=None, scaling: str = "auto", stride: int = 1, bandwidth=None,
               delay: float = 0.0) -> UncertaintyTooLarge | None:
    """The refusal the suction controller would raise for ``unc`` on ``trajectory`` (``None`` if it certifies).

    The checks are the controller's own (:func:`~robosmc.design.desired_gain` at every ``stride``-th
    tick, Remark 1's test when ``scaling="off"``, and, given ``bandwidth``, the loop gain of the sampling
    and delay it covers, :func:`robosmc.design.delay.loop_gain`).

    Parameters
    ----------
    unc : ModelUncertainty
        The declared set.
    trajectory : Trajectory
        The desired motion.
    period : float
        The control period (s): the ticks checked.
    bounds : {"rigorous", "first-order", "paper"}
        How R⁻¹ is bounded.
    structure : sequence of joint groups or None
        A decoupled design.
    scaling : {"auto", "off"}
        Remark 2's scaling.
    stride : int
        Check every ``stride``-th tick (1: every tick, as the controller does).
    bandwidth : float, (n,) array or None
        λ (rad/s); ``None`` skips the delay check.
    delay : float
        The declared delay (s) beyond the hold.
    """
    T = check_positive("period", period)
    ticks = int(np.floor(trajectory.duration / T + 1e-9)) + 1
    t = np.arange(0, ticks, max(int(stride), 1)) * T
    unc = resolved_friction(unc, trajectory, T + delay)  # as the controller resolves it
    try:
        rows = desired_rows(unc, trajectory, t, np.full(unc.n, 0.1), bounds, structure)
    except UncertaintyTooLarge as exc:
        return exc
    try:
        rho = remark2_scale(float(rows["rho"].max()), scaling)  # the controller's Remark 2 ρ
    except UncertaintyTooLarge as exc:
        return exc
    if bandwidth is None:
        return None
    lam = np.broadcast_to(np.asarray(bandwidth, dtype=float), (unc.n,))
    fr = unc.friction
    comp = None if not fr.active else (np.abs(rows["inverse"]), (T + delay) * np.broadcast_to(fr.slope(),
                                                                                              (unc.n,)),
                                       np.abs(rows["qdd_d"]))
    return delay_check(rows["sens"], rows["G"], lam, T + delay, rho, comp)


def _largest_factor(make, certifies, tolerance: float) -> float:
    """The largest factor in [0, 1] for which ``certifies(make(factor))`` (bisection; 1 refused, monotone)."""
    if not certifies(make(0.0)):
        return 0.0
    lo, hi = 0.0, 1.0
    while hi - lo > tolerance * max(lo, 1e-3):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if certifies(make(mid)) else (lo, mid)
    return lo


def largest_certifiable(unc: ModelUncertainty, trajectory: Trajectory, *, period: float, bounds: str = "rigorous",
                        structure=None, scaling: str = "auto", tolerance: float = 0.01,
                        stride: int = 10, bandwidth=None, delay: float = 0.0) -> Refusal | None:
    """The refusal of ``unc`` with the largest certifiable declaration, or ``None`` if ``unc`` certifies.

    Bisection on the scale of the whole declaration and, the others as
    declared, on each declared part; each bracket closes to ``tolerance``
    relative. The search checks every ``stride``-th tick; every reported
    factor is then verified at every tick (and lowered if that fails).

    Parameters
    ----------
    unc, trajectory, period, bounds, structure, scaling, bandwidth, delay
        As in :func:`refusal_of`.
    tolerance : float
        Relative bracket width, in (0, 0.5).
    stride : int
        Ticks between the states checked while searching.

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.trajectories import lkc_trajectory
    >>> r = largest_certifiable(ModelUncertainty.links(load("lkc3"), 0.15, payload=0.5), lkc_trajectory(),
    ...                         period=0.01)
    >>> 0 < r.largest_scale < 1 and r.term in ("beta_min", "spectral_radius_P")
    True
    """
    if not 0 < tolerance < 0.5:
        raise InvalidParameter(f"tolerance must be in (0, 0.5), got {tolerance!r}")
    kw = dict(period=period, bounds=bounds, structure=structure, scaling=scaling, bandwidth=bandwidth, delay=delay)
    exc = refusal_of(unc, trajectory, **kw)
    if exc is None:
        return None

    def verified(make):
        factor = _largest_factor(make, lambda u: refusal_of(u, trajectory, stride=stride, **kw) is None, tolerance)
        while factor > 0 and refusal_of(make(factor), trajectory, **kw) is not None:
            factor *= 1 - tolerance  # the coarse search missed a refusing tick
        return float(factor)

    parts = {}
    for part in COMPONENTS:
        if _declared(unc, part):
            f = verified(lambda s, part=part: unc.scaled(s, part))
            parts[part] = {"factor": f, "value": _value(unc.scaled(f, part), part)}
    note = DELAY_NOTE if exc.term == "delay" else BANDWIDTH_NOTE
    return Refusal(message=str(exc), term=exc.term, joint=exc.joint,
                   largest_scale=verified(lambda s: unc.scaled(s)),
                   largest_component=parts, tolerance=tolerance, bandwidth_note=note)


#: the unit of each declared value (:func:`_value`'s keys)
UNITS = {"payload": "kg", "inertia": "relative half-width", "mass": "relative half-width", "com": "m",
         "viscous": "N m s/rad", "coulomb": "N m", "friction_margin": "relative", "disturbance": "N m",
         "armature": "relative half-width",
         "armature_range": "kg m^2", "box_half_widths": "x, the prior's coordinates"}


def with_units(part: str, value) -> str:
    """A declared part's value(s) with their units, rounded down to 3 digits (what the user would declare)."""
    def show(v):
        v = np.atleast_1d(np.asarray(v, dtype=float))
        out = [round_down(x, 3)[0] for x in v]
        return f"{out[0]:g}" if len(out) == 1 else str([float(f"{x:g}") for x in out])

    if not isinstance(value, dict):
        return f"{show(value)} {UNITS.get(part, '')}".strip()
    return ", ".join(f"{k} {show(v)} {UNITS[k]}" for k, v in value.items())


def printed_factor(factor: float) -> str:
    """A factor as printed: rounded down to 3 significant digits, so the factor read as printed certifies too
    (certifiability is monotone in it, module docstring)."""
    return f"{round_down(factor, 3)[0]:g}"


def _declared(unc: ModelUncertainty, part: str) -> bool:
    v = _value(unc, part)
    return any(np.any(np.asarray(x) > 0) for x in (v.values() if isinstance(v, dict) else [v]))


def _value(unc: ModelUncertainty, part: str):
    """The declared value(s) of one part, as plain JSON (of a set shrunk to a box, its directions' half-widths in
    the prior's coordinates: its prior's keys no longer say how wide it is)."""
    d = unc.declaration
    if unc.within is not None and part in ("links", "payload", "armature"):
        lo, hi = unc.within
        return {"box_half_widths": [float(0.5 * (b - a)) for a, b, lab in zip(lo, hi, unc.labels)
                                    if direction_part(lab) == part]}
    if part == "payload":
        return float(unc.payload)
    if part == "friction":
        return {"viscous": unc.viscous.tolist(), "coulomb": unc.coulomb.tolist()}
    if part == "disturbance":
        return unc.disturbance.tolist()
    if part == "armature":
        return ({"armature": d.armature, "armature_range": d.armature_range.tolist()}
                if d.kind == "links" else {"armature": 0.0})
    if d.kind == "links":
        return {"inertia": d.inertia.tolist()}
    return {"mass": d.mass.tolist(), "com": d.com.tolist(), "inertia": d.inertia.tolist()}
