"""Shared pieces of every experiment: run entries and ``summary.json``.

The shape is fixed by ``docs/outputs.md`` (a public interface: keep the names,
add freely, never rename).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping

import numpy as np

from .. import __version__
from ..models import RobotModel
from ..simulation import SimulationResult, metrics
from .claims import Claim, split
from .report import write_report

#: ``DIR/results/index.json``: label -> result file stem and robot (what ``report.html`` reads)
RESULTS_INDEX = "index.json"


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


def _slug(name: str) -> str:
    """A file name for a run's label: the label itself where it is a safe name, else its safe part and a
    hash of the whole (so that two labels never share a file, and a label always gets the same one)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_.")[:80] or "run"
    return safe if safe == name else f"{safe}-{hashlib.sha1(name.encode('utf-8', 'replace')).hexdigest()[:8]}"


def save_results(out: Path, results: Mapping[str, SimulationResult],
                 model: RobotModel | Mapping[str, RobotModel] | None) -> None:
    """Save each run's full result under ``out/results`` with the robot's kinematics, for ``report.html``.

    Writes ``<stem>.npz|json`` per run (:meth:`SimulationResult.save`),
    ``index.json`` (label -> stem, robot name, tip frame) and, once per robot,
    ``models/<robot>.txt``: the Pinocchio model as text
    (``pinocchio.Model.saveToString``), so that the 3D view needs no robot file.

    Parameters
    ----------
    out : Path
        The output directory.
    results : mapping of str to SimulationResult
        The runs, by label.
    model : RobotModel, mapping of str to RobotModel, or None
        The robot of every run, or each run's (by the same labels); ``None``
        for systems that are no robot (no 3D view).
    """
    folder = Path(out) / "results"
    (folder / "models").mkdir(parents=True, exist_ok=True)
    index_path = folder / RESULTS_INDEX
    index = json.loads(index_path.read_text()) if index_path.is_file() else {}
    for label, res in results.items():
        arm = model if model is None or isinstance(model, RobotModel) else model[label]
        stem = _slug(label)
        res.save(folder / stem)
        robot = None if arm is None else _slug(arm.name)
        text = folder / "models" / f"{robot}.txt"
        if arm is not None and not text.is_file():
            text.write_text(arm.pin_model.saveToString())
        index[label] = {"file": stem, "robot": robot, "tip_frame": None if arm is None else arm.tip_frame}
    index_path.write_text(json.dumps(index, indent=1))


@dataclass(frozen=True)
class SavedRun:
    """One run saved by :func:`save_results`: its label, result, robot name and tip frame, and the folder
    holding the robot's kinematics (``models/<robot>.txt``)."""

    label: str
    result: SimulationResult
    robot: str | None
    tip_frame: str | None
    folder: Path


def load_results(out: Path) -> list[SavedRun]:
    """The runs saved in ``out/results``, in the order they were saved.

    Files saved without an index (before it existed) are read too, labelled by
    their file names, with no robot.
    """
    folder = Path(out) / "results"
    if not folder.is_dir():
        return []
    index_path = folder / RESULTS_INDEX
    index = json.loads(index_path.read_text()) if index_path.is_file() else {}
    known = {v["file"] for v in index.values()}
    runs = [SavedRun(label, SimulationResult.load(folder / v["file"]), v.get("robot"), v.get("tip_frame"), folder)
            for label, v in index.items() if (folder / f"{v['file']}.npz").is_file()]
    runs += [SavedRun(p.stem, SimulationResult.load(p.with_suffix("")), None, None, folder)
             for p in sorted(folder.glob("*.npz")) if p.stem not in known]
    return runs


def write_summary(out: Path, experiment: str, runs: list[dict], claims: dict[str, "bool | Claim"], *,
                  fields: dict | None = None) -> Path:
    """Write ``out/summary.json`` (docs/outputs.md) and ``report.md``; return the summary's path.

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
    write_report(out)
    return path
