"""Shared pieces of every experiment: run entries and ``summary.json``.

The shape is fixed by ``docs/outputs.md`` (a public interface: keep the names,
add freely, never rename). Saved results are :mod:`robosmc.experiments.results_io`'s
(re-exported here).
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .. import __version__
from ..simulation import SimulationResult, metrics
from .claims import Claim, split
from .report import write_report
from .results_io import RESULTS_INDEX, SavedRun, load_results, save_results

__all__ = ["RESULTS_INDEX", "SavedRun", "load_results", "run_entry", "save_results", "write_summary"]

def _plain(x):
    """JSON-safe copy: arrays to lists, numpy scalars to Python ones, non-finite to None."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    return x


def run_entry(
    name: str,
    result: SimulationResult,
    *,
    robot: str,
    controller: str,
    params: dict,
    settle_time: float,
    law: str | None = None,
    payload: float | None = None,
    T_beta: float | None = None,
    outside_declared_bounds: bool = False,
    expect_violation: bool = False,
    extra: dict | None = None,
) -> dict:
    """One ``runs[*]`` entry of ``summary.json`` (docs/outputs.md) from a result and its metrics.

    ``extra``: experiment-specific fields added to the entry.
    """
    m = metrics(result, settle_time=settle_time)
    entry = {
        "name": name,
        "robot": robot,
        "controller": controller,
        "law": law,
        "params": {**params, "settle_time": settle_time, "simulation": result.meta},
        "payload": payload,
        "T_beta": T_beta,
        "outside_declared_bounds": outside_declared_bounds,
        "expect_violation": expect_violation,
    }
    entry.update(m.to_dict())
    entry.update(extra or {})
    return _plain(entry)


def write_summary(out: Path, experiment: str, runs: list[dict], claims: dict[str, "bool | Claim"], *,
                  fields: dict | None = None, report: bool = True) -> Path:
    """Write ``out/summary.json`` (docs/outputs.md) and, with ``report``, ``report.md`` and ``report.html``
    (``robosmc report DIR`` writes them later); return the summary's path.

    ``claims``: by name, a :class:`~robosmc.experiments.claims.Claim` (its
    boolean goes to ``claims``, its detail and numbers to ``claim_details``)
    or a plain boolean. ``fields``: experiment-specific top-level fields (e.g.
    ``crossing_point``).
    """
    out.mkdir(parents=True, exist_ok=True)
    flags, details = split(claims)
    summary = {
        "experiment": experiment,
        "robosmc_version": __version__,
        "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "claims": flags,
        "claim_details": details,
        "runs": runs,
        **_plain(fields or {}),
    }
    path = out / "summary.json"
    path.write_text(json.dumps(summary, indent=1))
    if report:
        write_report(out)
    return path
