"""Which ticks of a run are certified, and why the others are not.

A controller that states a precision bound (the ``precision_bound``
signal) certifies ``|e_i(t)| <= B_i(t)`` only while every premise of its
proof has held since the certificate began (docs/theory.md §3.2). A premise
that fails at one tick voids it *from* that tick, not at that tick alone:
the error a saturated torque or a violated delay premise leaves behind
outlives the tick. So a tick is certified when the run states a bound there
and, since the certificate last began, no tick was

- marked void by the controller (``certificate_void``: a torque beyond the
  limits it knows, the delay premise, Remark 2's scaling, a state it cannot
  bound, a provisional design, a declaration the data contradicted),
- saturated by the plant's actuators (the command the proof assumed was
  not applied), or
- a layer exit: the measured ``|s_i| > Φ_i`` (``s_over_Phi``), the premise
  every bound of a sliding controller rests on, contradicted by the data.

A certificate begins at the first tick and again where the controller says
a new one starts (``certificate_restart``, e.g. an estimating controller's
design certified on a new set): a void certificate is never revived by
itself. Every run metric about the certificate
(:func:`~robosmc.simulation.metrics`) is computed from this one mask, so no
metric can read clean while a tick marked certified violates its bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _column(signals: dict, name: str, N: int) -> np.ndarray | None:
    """A one-column signal as ``(N,)`` booleans (``> 0``), or ``None`` if the run has none of that length."""
    a = signals.get(name)
    if a is None or a.shape[0] != N:
        return None
    return np.asarray(a).reshape(N, -1)[:, 0] > 0


#: a measured ``|s_i| / Φ_i`` above ``1 + LAYER_TOLERANCE`` is a layer exit (rounding of ``s`` and Φ: 1e-9)
LAYER_TOLERANCE = 1e-9


def layer_exits(result) -> np.ndarray:
    """``(N,)``: where the measured ``s`` lies outside the boundary layer on some joint (``s_over_Phi``): the
    certificate's own premise ``|s| <= Φ`` contradicted by the data."""
    N = result.t.size
    ratio = result.signals.get("s_over_Phi")
    if ratio is None or ratio.shape[0] != N:
        return np.zeros(N, dtype=bool)
    with np.errstate(invalid="ignore"):
        return np.any(np.abs(ratio) > 1.0 + LAYER_TOLERANCE, axis=1)


def broken_ticks(result) -> np.ndarray:
    """``(N,)``: where a premise failed at that tick (the controller's void mark, a saturated torque, or a
    measured ``s`` outside the layer)."""
    N = result.t.size
    broken = (np.asarray(result.saturated) > 0) | layer_exits(result)
    marked = _column(result.signals, "certificate_void", N)
    return broken | marked if marked is not None else broken


def restart_ticks(result) -> np.ndarray:
    """``(N,)``: where a certificate begins (the first tick, and the controller's ``certificate_restart``)."""
    N = result.t.size
    restart = _column(result.signals, "certificate_restart", N)
    restart = np.zeros(N, dtype=bool) if restart is None else restart.copy()
    if N:
        restart[0] = True
    return restart


def certified_ticks(result) -> np.ndarray | None:
    """``(N,)`` booleans: the ticks where the stated bound is certified (see the module docstring); ``None``
    when the run states no bound.

    Parameters
    ----------
    result : SimulationResult
        The run (its ``precision_bound``, ``certificate_void`` and ``certificate_restart`` signals and its
        ``saturated`` ticks).

    Examples
    --------
    >>> import numpy as np
    >>> from robosmc.simulation import SimulationResult
    >>> t, z = np.arange(6) * 1e-3, np.zeros((6, 1))
    >>> void = np.array([[0.0], [0.0], [1.0], [0.0], [0.0], [0.0]])  # a premise fails at tick 2
    >>> restart = np.array([[0.0], [0.0], [0.0], [0.0], [1.0], [0.0]])  # a new certificate from tick 4
    >>> r = SimulationResult(t=t, q=z, qd=z, q_d=z, qd_d=z, tau=z, tau_applied=z, success=True, message="",
    ...                      signals={"precision_bound": z + 1.0, "certificate_void": void,
    ...                               "certificate_restart": restart})
    >>> certified_ticks(r).astype(int).tolist()
    [1, 1, 0, 0, 1, 1]
    """
    if not _states_bound(result):
        return None
    broken = broken_ticks(result).astype(np.int64)
    restart = restart_ticks(result)
    segment = np.cumsum(restart) - 1  # which certificate each tick belongs to
    before = np.cumsum(broken) - broken  # broken ticks strictly before each tick
    since = before - before[np.flatnonzero(restart)][segment]  # ... since its certificate began
    return (since == 0) & (broken == 0)


def _states_bound(result) -> bool:
    """Whether the run states a precision bound at every tick (``precision_bound``)."""
    bound = result.signals.get("precision_bound")
    return bound is not None and bound.shape[0] == result.t.size


@dataclass(frozen=True)
class VoidCause:
    """Why a certificate stopped holding.

    Attributes
    ----------
    t : float
        The first tick (s) at which a premise failed.
    joint : int or None
        The joint (1-based), or ``None`` for the whole arm (or where it is not recorded).
    cause : str
        ``"saturation"``, ``"layer_exit"`` (a measured ``|s_i| > Φ_i``), ``"declaration_contradicted"`` (an
        estimator's data falsified the declared set),
        ``"delay_premise"``, ``"provisional_design"`` or ``"controller"`` (a void the controller marked for a
        reason it did not record: a torque beyond the limits it knows, Remark 2's scaling, a state it cannot
        bound).
    """

    t: float
    joint: int | None
    cause: str

    def to_dict(self) -> dict:
        return dict(vars(self))

    def __str__(self) -> str:
        where = f" on joint {self.joint}" if self.joint else ""
        return f"{self.cause.replace('_', ' ')} at t = {self.t:.6g} s{where}"


def _saturated_joint(result, k: int) -> int | None:
    """The joint whose applied torque sat on its limit at tick ``k`` (the plant's limits from the run's meta),
    or ``None`` where they are not recorded."""
    limits = (result.meta.get("plant") or {}).get("torque_limits")
    if limits is None:
        return None
    lim = np.asarray(limits, dtype=float)
    at = np.abs(result.tau_applied[k]) >= lim * (1 - 1e-12)
    return int(np.argmax(at)) + 1 if at.any() else None


def void_causes(result) -> list[VoidCause]:
    """Each certificate's end: per certificate that was broken, the first broken tick and why (the saturation
    first, then the causes the controller recorded), in time order; ``[]`` where none was broken.

    Parameters
    ----------
    result : SimulationResult
        The run.
    """
    if not _states_bound(result):
        return []
    broken = broken_ticks(result)
    segment = np.cumsum(restart_ticks(result)) - 1
    out = []
    for c in np.unique(segment[broken]):
        k = int(np.flatnonzero(broken & (segment == c))[0])
        out.append(VoidCause(float(result.t[k]), *_why(result, k)))
    return out


def _why(result, k: int) -> tuple[int | None, str]:
    if result.saturated[k] > 0:
        return _saturated_joint(result, k), "saturation"
    sig = result.signals
    if layer_exits(result)[k]:
        return int(np.argmax(np.abs(sig["s_over_Phi"][k]))) + 1, "layer_exit"
    contradicted = sig.get("declaration_contradicted")
    if contradicted is not None and contradicted.shape[0] == result.t.size and contradicted[k, 0] > 0:
        return None, "declaration_contradicted"
    guaranteed = sig.get("guaranteed")
    if guaranteed is not None and guaranteed.shape[0] == result.t.size and guaranteed[k, 0] == 0:
        return None, "provisional_design"
    ratio = sig.get("delay_premise_ratio")
    if ratio is not None and ratio.shape[0] == result.t.size and np.max(ratio[k]) > 1.0:
        return int(np.argmax(ratio[k])) + 1, "delay_premise"
    return None, "controller"
