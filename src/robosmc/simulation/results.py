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

_ARRAYS = ("t", "q", "qd", "q_d", "qd_d", "tau", "tau_applied")


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything one closed-loop run produced (see the module docstring)."""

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

    def __post_init__(self) -> None:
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
        """Write ``path.npz`` (arrays) and ``path.json`` (flags and meta)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        arrays.update({f"signal:{k}": v for k, v in self.signals.items()})
        npz = p.with_suffix(".npz")
        np.savez_compressed(npz, **arrays)
        js = p.with_suffix(".json")
        js.write_text(
            json.dumps(
                {"success": self.success, "message": self.message, "diverged_at": self.diverged_at, "meta": self.meta},
                indent=1,
            )
        )
        return npz, js

    @classmethod
    def load(cls, path: str | Path) -> "SimulationResult":
        """Read what :meth:`save` wrote."""
        p = Path(path)
        npz, js = p.with_suffix(".npz"), p.with_suffix(".json")
        for f in (npz, js):
            if not f.is_file():
                raise InvalidParameter(f"result file {str(f)!r} does not exist")
        with np.load(npz) as z:
            arrays = {k: z[k] for k in _ARRAYS}
            signals = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("signal:")}
        info = json.loads(js.read_text())
        return cls(**arrays, signals=signals, success=info["success"], message=info["message"],
                   diverged_at=info["diverged_at"], meta=info["meta"])


def metrics(result: SimulationResult, *, settle_time: float = 0.0) -> dict:
    """Summary metrics of a run.

    Parameters
    ----------
    settle_time : float
        Samples with ``t >= settle_time`` count as "after the transient".

    Returns
    -------
    dict
        ``max_error``, ``rms_error`` (per joint, rad, whole run);
        ``max_error_after_settle``, ``rms_error_after_settle``;
        ``max_torque`` (per joint, N·m, commanded);
        ``effort``: ``∫ ‖τ‖² dt`` (N²·m²·s);
        ``chattering``: the total variation of the commanded torque per
        second, ``Σ_k ‖τ_{k+1} - τ_k‖₁ / duration`` (N·m/s). A smooth
        command on a smooth trajectory has a small, step-independent value;
        a switching command adds about ``2 × amplitude × switching rate``.
        ``chattering_per_joint`` splits the sum by joint;
        ``predicted_bound``: per joint, the maximum after settling of the
        controller's ``"precision_bound"`` signal (``None`` if it states none);
        ``bound_violations``: number of samples after settling where some
        ``|e_i|`` exceeded its bound at that time (0 if no bound);
        ``layer_violations`` (sliding controllers, which record ``"s_over_Phi"``):
        samples after settling where some ``|s_i| > Φ_i``;
        ``diverged``, ``diverged_at``.
    """
    t = result.t
    e = result.e
    T = result.period
    after = t >= settle_time
    out: dict = {}

    def per_joint(a: np.ndarray, f) -> list[float] | None:
        return [float(x) for x in f(a)] if a.shape[0] else None

    out["max_error"] = per_joint(e, lambda a: np.abs(a).max(axis=0))
    out["rms_error"] = per_joint(e, lambda a: np.sqrt((a**2).mean(axis=0)))
    out["max_error_after_settle"] = per_joint(e[after], lambda a: np.abs(a).max(axis=0))
    out["rms_error_after_settle"] = per_joint(e[after], lambda a: np.sqrt((a**2).mean(axis=0)))
    out["max_torque"] = per_joint(result.tau, lambda a: np.abs(a).max(axis=0))
    out["effort"] = float((result.tau**2).sum() * T)
    duration = max(t.size * T, T) if t.size else 1.0
    tv = np.abs(np.diff(result.tau, axis=0)).sum(axis=0) / duration if t.size > 1 else np.zeros(result.tau.shape[1])
    out["chattering"] = float(tv.sum())
    out["chattering_per_joint"] = [float(x) for x in tv]
    bound = result.signals.get("precision_bound")
    if bound is not None and bound.shape == e.shape and np.any(after):
        out["predicted_bound"] = [float(x) for x in bound[after].max(axis=0)]
        out["bound_violations"] = int(np.any(np.abs(e[after]) > bound[after], axis=1).sum())
    else:
        out["predicted_bound"] = None
        out["bound_violations"] = 0
    ratio = result.signals.get("s_over_Phi")
    if ratio is not None and ratio.shape[0] == t.size:
        # a sliding controller's layers: |s_i| > Φ_i after settling means the declared uncertainty did not hold
        out["layer_violations"] = int(np.any(np.abs(ratio[after]) > 1.0, axis=1).sum())
    out["diverged"] = not result.success
    out["diverged_at"] = result.diverged_at
    return out
