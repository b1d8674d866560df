"""Saved runs: each run's full result beside the summary, with its robot's kinematics (what ``report.html`` reads).

``DIR/results/<stem>.npz|json`` per run (:meth:`~robosmc.simulation.SimulationResult.save`),
``DIR/results/index.json`` (label -> stem, robot, tip frame) and, once per
robot, ``DIR/results/models/<robot>.txt``.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from ..models import RobotModel
from ..simulation import SimulationResult

#: ``DIR/results/index.json``: label -> result file stem and robot (what ``report.html`` reads)
RESULTS_INDEX = "index.json"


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
