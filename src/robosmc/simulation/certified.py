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
  not applied),
- at a joint's range on a plant that has ranges (``plant_joint_limit``, a
  MuJoCo file's: the limit's constraint torque is in no declaration), or
- a layer exit: the measured ``|s_i| > Φ_i`` (``s_over_Phi``), the premise
  every bound of a sliding controller rests on, contradicted by the data.

A certificate begins at the first tick and again where the controller says
a new one starts (``certificate_restart``, e.g. an estimating controller's
design certified on a new set). A certificate voided by anything but a
layer exit is **proven again** at the first tick that ends a window of
``w + 1`` ticks with no premise failing (``w``: the controller's
``delay_window``, the oldest command acting, so that every command acting
then was covered), provided the measured ``|s| <= Φ`` held at every tick
since the certificate began: the bound rests on ``|s| <= Φ`` alone (the
error's filter, docs/theory.md §2.3), which the data then show, and from
that tick on the premises hold again. A layer exit voids it to the end of
the run (or to the controller's next restart): the error the exit left is
not in the bound. Every run metric about the certificate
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


def limit_ticks(result) -> np.ndarray:
    """``(N,)``: where the plant's joint range acted on some joint (``plant_joint_limit``, recorded by
    :func:`~robosmc.simulation.simulate` for a plant that has ranges)."""
    N = result.t.size
    engaged = result.signals.get("plant_joint_limit")
    if engaged is None or engaged.shape[0] != N:
        return np.zeros(N, dtype=bool)
    return np.any(engaged > 0, axis=1)


def broken_ticks(result) -> np.ndarray:
    """``(N,)``: where a premise failed at that tick (the controller's void mark, a saturated torque, a joint's
    range acting, or a measured ``s`` outside the layer)."""
    N = result.t.size
    broken = (np.asarray(result.saturated) > 0) | layer_exits(result) | limit_ticks(result)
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


def delay_window(result) -> int:
    """``w``: the controller's ``delay_window`` (the oldest command acting, in ticks) from the run's meta, else
    1 (one hold)."""
    ctrl = (getattr(result, "meta", None) or {}).get("controller") or {}
    return max(int(ctrl.get("delay_window", 1)), 1)


def _walk(result) -> tuple[np.ndarray, list[tuple[int, int | None]]]:
    """``(mask, breaks)``: the certified ticks (module docstring), tick by tick, and each interruption of a
    certificate as ``(first broken tick, tick it was proven again or None)``."""
    N = result.t.size
    broken, exits, restart = broken_ticks(result), layer_exits(result), restart_ticks(result)
    w = delay_window(result)
    mask = np.zeros(N, dtype=bool)
    breaks: list[list] = []
    alive, exited, clean = False, False, 0
    for k in range(N):
        if restart[k]:
            alive, exited, clean = True, False, w + 1
        exited = exited or bool(exits[k])
        if broken[k]:
            if alive:
                breaks.append([k, None])
            alive, clean = False, 0
            continue
        clean += 1
        if not alive and not exited and clean > w and breaks and breaks[-1][1] is None:
            alive = True  # proven again: w + 1 clean ticks, and never out of the layer since it began
            breaks[-1][1] = k
        mask[k] = alive
    return mask, [(a, b) for a, b in breaks]


def certified_ticks(result) -> np.ndarray | None:
    """``(N,)`` booleans: the ticks where the stated bound is certified (see the module docstring); ``None``
    when the run states no bound.

    Parameters
    ----------
    result : SimulationResult
        The run (its ``precision_bound``, ``certificate_void``, ``certificate_restart`` and ``s_over_Phi``
        signals, its ``saturated`` ticks and its controller's ``delay_window``).

    Examples
    --------
    >>> import numpy as np
    >>> from robosmc.simulation import SimulationResult
    >>> t, z = np.arange(8) * 1e-3, np.zeros((8, 1))
    >>> void = np.zeros((8, 1)); void[2] = 1.0  # a premise fails at tick 2
    >>> def run(s_over_phi):
    ...     return SimulationResult(t=t, q=z, qd=z, q_d=z, qd_d=z, tau=z, tau_applied=z, success=True, message="",
    ...                             signals={"precision_bound": z + 1.0, "certificate_void": void,
    ...                                      "s_over_Phi": s_over_phi})
    >>> inside = z + 0.5  # |s| / Φ: never out of the layer
    >>> certified_ticks(run(inside)).astype(int).tolist()  # proven again after w + 1 = 2 clean ticks (w = 1)
    [1, 1, 0, 0, 1, 1, 1, 1]
    >>> inside[3] = 1.5  # a layer exit after the failure: void to the end
    >>> certified_ticks(run(inside)).astype(int).tolist()
    [1, 1, 0, 0, 0, 0, 0, 0]
    """
    if not _states_bound(result):
        return None
    return _walk(result)[0]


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
        ``"saturation"``, ``"joint_limit"`` (the plant's joint range acted), ``"layer_exit"`` (a measured
        ``|s_i| > Φ_i``), ``"declaration_contradicted"`` (an
        estimator's data falsified the declared set),
        ``"delay_premise"``, ``"provisional_design"`` or ``"controller"`` (a void the controller marked for a
        reason it did not record: a torque beyond the limits it knows, Remark 2's scaling, a state it cannot
        bound).
    until : float or None
        The tick (s) at which the same certificate was proven again (module docstring), or ``None``.
    """

    t: float
    joint: int | None
    cause: str
    until: float | None = None

    def to_dict(self) -> dict:
        return dict(vars(self))

    def __str__(self) -> str:
        where = f" on joint {self.joint}" if self.joint else ""
        again = "" if self.until is None else f", proven again at t = {self.until:.6g} s"
        return f"{self.cause.replace('_', ' ')} at t = {self.t:.6g} s{where}{again}"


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
    """Each interruption of a certificate: its first broken tick and why (the saturation first, then the
    causes the controller recorded) and when it was proven again, if it was, in time order; ``[]`` where none
    was broken.

    Parameters
    ----------
    result : SimulationResult
        The run.
    """
    if not _states_bound(result):
        return []
    return [VoidCause(float(result.t[k]), *_why(result, k), None if again is None else float(result.t[again]))
            for k, again in _walk(result)[1]]


def _why(result, k: int) -> tuple[int | None, str]:
    if result.saturated[k] > 0:
        return _saturated_joint(result, k), "saturation"
    sig = result.signals
    if limit_ticks(result)[k]:
        return int(np.argmax(sig["plant_joint_limit"][k])) + 1, "joint_limit"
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
