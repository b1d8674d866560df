"""Simulation results and the metrics computed from them.

A :class:`SimulationResult` is one frozen object holding every sampled
signal, time first: ``t`` (N,), ``q``, ``qd`` (true plant state at the
ticks), ``q_d``, ``qd_d`` (desired), ``tau`` (as commanded),
``tau_applied`` (after delay and saturation), the controller's internal
``signals`` (recorded as they were computed), ``success`` and ``message``.
``save``/``load`` use one ``.npz`` for arrays and one ``.json`` for the rest.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from .certified import broken_ticks, certified_ticks, restart_ticks, void_causes

_ARRAYS = ("t", "q", "qd", "q_d", "qd_d", "tau", "tau_applied", "saturated")


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


def _files(path: str | Path) -> tuple[Path, Path]:
    """``path.npz`` and ``path.json``: the suffixes are added (a base name with a dot, ``"payload 0.3"``, keeps
    it), or replace a ``.npz``/``.json`` the caller gave."""
    p = Path(path)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".npz"), p.with_name(p.name + ".json")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything one closed-loop run produced (see the module docstring).

    Attributes
    ----------
    t : (N,) array
        Tick times (s).
    q, qd : (N, n) arrays
        The plant's state just before each tick.
    q_d, qd_d : (N, n) arrays
        The desired state at the ticks.
    tau : (N, n) array
        The commanded torque.
    tau_applied : (N, n) array
        The torque the actuators applied (delayed, saturated).
    signals : dict of arrays
        The controller's recorded signals, time-first.
    success : bool
        False if the run diverged.
    message : str
        Why it stopped early.
    diverged_at : float or None
        Time of the divergence (s).
    meta : dict
        Periods, integrator, seed, the controller's and the plant's descriptions.
    saturated : (N,) array
        1 at a tick whose applied torque the actuators clipped (a torque limit
        was reached), else 0: a certificate holds only up to the first one.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    success: bool = True
    message: str = ""
    diverged_at: float | None = None
    meta: dict = field(default_factory=dict)
    saturated: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.saturated is None:
            object.__setattr__(self, "saturated", np.zeros(np.shape(self.t)[0]))
        for k in _ARRAYS:
            object.__setattr__(self, k, _frozen(getattr(self, k)))
        object.__setattr__(self, "signals", {k: _frozen(v) for k, v in self.signals.items()})

    @property
    def e(self) -> np.ndarray:
        """Tracking error ``q - q_d`` (N, n)."""
        return self.q - self.q_d

    @property
    def ed(self) -> np.ndarray:
        """Velocity error ``q̇ - q̇_d`` (N, n)."""
        return self.qd - self.qd_d

    @property
    def period(self) -> float:
        return float(self.meta.get("period", self.t[1] - self.t[0] if self.t.size > 1 else 0.0))

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``path.npz`` (arrays) and ``path.json`` (flags and meta).

        Parameters
        ----------
        path : str or Path
            Base path: ``.npz`` (arrays) and ``.json`` (the rest) are written beside it.
        """
        npz, js = _files(path)
        npz.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        arrays.update({f"signal:{k}": v for k, v in self.signals.items()})
        np.savez_compressed(npz, **arrays)
        js.write_text(
            json.dumps(
                {"success": self.success, "message": self.message, "diverged_at": self.diverged_at,
                 "meta": self.meta},
                indent=1,
            )
        )
        return npz, js

    @classmethod
    def load(cls, path: str | Path) -> "SimulationResult":
        """Read what :meth:`save` wrote.

        Parameters
        ----------
        path : str or Path
            What :meth:`save` was given.
        """
        npz, js = _files(path)
        for f in (npz, js):
            if not f.is_file():
                raise InvalidParameter(f"result file {str(f)!r} does not exist")
        with np.load(npz) as z:
            arrays = {k: z[k] for k in _ARRAYS if k in z.files}  # files from before ``saturated``: none
            signals = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("signal:")}
        info = json.loads(js.read_text())
        return cls(**arrays, signals=signals, success=info["success"], message=info["message"],
                   diverged_at=info["diverged_at"], meta=info["meta"])


@dataclass(frozen=True)
class Metrics:
    """Summary metrics of a run (:func:`metrics`); :meth:`to_dict` gives the ``summary.json`` fields.

    Attributes
    ----------
    max_error, rms_error : list of float or None
        Per joint (rad), the whole run.
    max_error_after_settle, rms_error_after_settle : list of float or None
        Per joint (rad), samples with ``t >= settle_time``.
    max_torque : list of float or None
        Per joint (N·m), commanded.
    effort : float
        ``∫ ‖τ‖² dt`` (N²·m²·s).
    chattering : float
        The total variation of the commanded torque per second,
        ``Σ_k ‖τ_{k+1} - τ_k‖₁ / duration`` (N·m/s). A smooth command on a
        smooth trajectory has a small, step-independent value; a switching
        command adds about ``2 × amplitude × switching rate``.
    chattering_per_joint : list of float
        The same sum split by joint.
    predicted_bound : list of float or None
        Per joint, the maximum after settling of the controller's
        ``"precision_bound"`` signal (``None`` if it states none).
    bound_violations : int
        Samples after settling where some ``|e_i|`` exceeded its bound at that time (0 if no bound).
    layer_violations : int or None
        Sliding controllers (which record ``"s_over_Phi"``): samples after
        settling where some ``|s_i| > Φ_i``; ``None`` for the others.
    diverged : bool
    diverged_at : float or None
        Time (s) of the divergence.
    saturated_ticks : int
        Ticks at which a torque limit clipped the applied torque.
    certificate_void_from : float or None
        Time (s) from which the stated certificate no longer holds: the first
        saturated tick, or the first tick the controller marked void; ``None``
        if never (or no certificate).
    violations_while_valid : int
        Samples (the whole run, the transient too) where some ``|e_i|``
        exceeded its bound at a tick the run certifies (:func:`~robosmc.simulation.certified.certified_ticks`:
        no premise failed since the certificate last began); 0 inside the
        declared set.
    certified_share : float or None
        The share of the samples after settling that are certified (``None``:
        no certificate; 0.0 when no sample is after settling).
    certified_share_end : float or None
        The same over the last fifth of the run.
    first_certified_at : float or None
        The first certified tick (s).
    final_bound : list of float or None
        Per joint, the certificate (``"precision_bound"``) at the run's last tick if that tick is certified,
        else ``None``: where an estimating controller's certificate ends, which ``predicted_bound`` (the
        largest after settling) does not show.
    certificate_restarts : int
        How many times a new certificate began after the first tick (an
        estimating controller's redesigns on a certified set).
    certificate_void_causes : list of dict
        Each certificate's end, ``{t, joint, cause}`` (:class:`~robosmc.simulation.certified.VoidCause`), in
        time order.
    """

    max_error: list | None
    rms_error: list | None
    max_error_after_settle: list | None
    rms_error_after_settle: list | None
    max_torque: list | None
    effort: float
    chattering: float
    chattering_per_joint: list
    predicted_bound: list | None
    bound_violations: int
    layer_violations: int | None
    diverged: bool
    diverged_at: float | None
    saturated_ticks: int = 0
    certificate_void_from: float | None = None
    violations_while_valid: int = 0
    certified_share: float | None = None
    certified_share_end: float | None = None
    first_certified_at: float | None = None
    final_bound: list | None = None
    certificate_restarts: int = 0
    certificate_void_causes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """Plain JSON fields (``layer_violations`` only where there are layers)."""
        out = dict(vars(self))
        if out["layer_violations"] is None:
            del out["layer_violations"]
        return out


def metrics(result: SimulationResult, *, settle_time: float = 0.0) -> Metrics:
    """Summary metrics of a run (every field: :class:`Metrics`).

    Parameters
    ----------
    result : SimulationResult
        The run.
    settle_time : float
        Samples with ``t >= settle_time`` count as "after the transient".

    Examples
    --------
    >>> from robosmc.models import load
    >>> from robosmc.controllers import PD
    >>> from robosmc.simulation import Plant, simulate
    >>> from robosmc.trajectories import lkc_trajectory
    >>> arm, traj = load("lkc3"), lkc_trajectory()
    >>> m = metrics(simulate(Plant(arm), PD(arm, traj, bandwidth=20.0, period=1e-3), traj, duration=0.1))
    >>> len(m.max_error), m.diverged
    (3, False)
    """
    t, e, T = result.t, result.e, result.period
    after = t >= settle_time

    def per_joint(a: np.ndarray, f) -> list[float] | None:
        return [float(x) for x in f(a)] if a.shape[0] else None

    def peak(a):
        return np.abs(a).max(axis=0)

    def rms(a):
        return np.sqrt((a**2).mean(axis=0))

    duration = max(t.size * T, T) if t.size else 1.0
    tv = np.abs(np.diff(result.tau,
                        axis=0)).sum(axis=0) / duration if t.size > 1 else np.zeros(result.tau.shape[1])
    bound = result.signals.get("precision_bound")
    predicted, violations = None, 0
    if bound is not None and bound.shape == e.shape and np.any(after):
        predicted = [float(x) for x in bound[after].max(axis=0)]
        violations = int(np.any(np.abs(e[after]) > bound[after], axis=1).sum())
    void = _void_from(result, bound is not None)
    cert = _certificate(result, after, bound if bound is not None and bound.shape == e.shape else None)
    ratio = result.signals.get("s_over_Phi")
    # a sliding controller's layers: |s_i| > Φ_i after settling means the declared uncertainty did not hold
    layers = int(np.any(np.abs(ratio[after]) > 1.0, axis=1).sum()) if ratio is not None and \
        ratio.shape[0] == t.size else None
    return Metrics(
        max_error=per_joint(e, peak), rms_error=per_joint(e, rms), max_error_after_settle=per_joint(e[after],
                                                                                                    peak),
        rms_error_after_settle=per_joint(e[after], rms), max_torque=per_joint(result.tau, peak),
        effort=float((result.tau**2).sum() * T), chattering=float(tv.sum()),
        chattering_per_joint=[float(x) for x in tv], predicted_bound=predicted, bound_violations=violations,
        layer_violations=layers, diverged=not result.success, diverged_at=result.diverged_at,
        saturated_ticks=int(result.saturated.sum()), certificate_void_from=void, **cert)


def _void_from(result: SimulationResult, has_certificate: bool) -> float | None:
    """The first tick at which a certificate stops holding: saturation, or the controller's own void flag."""
    if not has_certificate:
        return None
    flags = broken_ticks(result)
    return float(result.t[np.argmax(flags)]) if flags.any() else None


def _certificate(result: SimulationResult, after: np.ndarray, bound: np.ndarray | None) -> dict:
    """The metrics of the certified ticks (:func:`~robosmc.simulation.certified.certified_ticks`)."""
    ok = certified_ticks(result) if bound is not None else None
    if ok is None:
        return {"violations_while_valid": 0}
    t, e = result.t, result.e
    late = t >= t[0] + 0.8 * (t[-1] - t[0]) if t.size else after
    share = (lambda m: float(ok[m].mean()) if m.any() else 0.0)
    counted = ok  # every certified tick, the transient's too: the bound is stated at every tick
    return {"violations_while_valid": int(np.any(np.abs(e[counted]) > bound[counted], axis=1).sum()),
            "certified_share": share(after), "certified_share_end": share(late),
            "first_certified_at": float(t[np.argmax(ok)]) if ok.any() else None,
            "final_bound": [float(x) for x in bound[-1]] if t.size and ok[-1] else None,
            "certificate_restarts": int(restart_ticks(result)[1:].sum()),
            "certificate_void_causes": [c.to_dict() for c in void_causes(result)]}
