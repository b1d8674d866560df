"""Suction designs shared by every plant of a sweep: computed once per declaration and motion, kept on disk.

A suction controller's off-line design (:class:`~robosmc.controllers.SuctionDesign`:
the covered table of ``k(X_d)`` and Remark 2's ρ) depends on the robot
model, the motion, the controller's table and the horizon, never on the
plant. A sweep over plants would compute the same design for every draw
(0.2-2 s each); :class:`DesignCache` computes it once and keeps it in
memory and in ``DIR/designs/<fingerprint>.npz``, where every worker (local
processes or a Dask cluster sharing the folder) and a resumed sweep find
it. A refused declaration is kept the same way (``<fingerprint>.json``).

The fingerprint is the SHA-1 of the scenario's ``[robot]`` table (with the
robot file's content), ``[trajectory]``, ``duration`` and the controller's
table, and of robosmc's own source: a design made by other code, or for
anything else, is never reused. Files are written under a temporary name
and renamed, so a reader sees a whole file or none; an unreadable one is
recomputed.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from functools import lru_cache
from pathlib import Path

from ..controllers import SuctionDesign
from ..design import Refusal


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-1 of every source file of the installed robosmc package (paths and contents)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _file_digest(path) -> str | None:
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def fingerprint(scenario: dict, controller: dict) -> str:
    """What a suction design depends on, hashed: robot (and its file), trajectory, duration, controller, code.

    Parameters
    ----------
    scenario : dict
        A validated scenario.
    controller : dict
        One of its ``controllers`` tables.
    """
    robot = dict(scenario["robot"])
    for key in ("urdf", "mjcf"):
        if robot.get(key):
            robot[f"{key}_sha1"] = _file_digest(robot[key])
    what = {"robot": robot, "trajectory": scenario["trajectory"], "duration": scenario["duration"],
            "controller": {k: v for k, v in controller.items() if k != "name"}, "code": code_fingerprint()}
    return hashlib.sha1(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()


class DesignCache:
    """Suction designs and refusals by :func:`fingerprint`, in memory and, with ``folder``, on disk.

    Parameters
    ----------
    folder : path or None
        Where designs are kept (created on first write); ``None``: memory only.

    Attributes
    ----------
    hits, misses : int
        Designs found and designs computed (this object's lookups).
    """

    def __init__(self, folder: str | Path | None = None) -> None:
        self.folder = None if folder is None else Path(folder)
        self._memory: dict[str, SuctionDesign | Refusal] = {}
        self.hits = self.misses = 0

    def get(self, key: str) -> SuctionDesign | Refusal | None:
        """The design or refusal kept under ``key``, or ``None``."""
        found = self._memory.get(key)
        if found is None and self.folder is not None:
            found = self._read(key)
            if found is not None:
                self._memory[key] = found
        if found is None:
            self.misses += 1
        else:
            self.hits += 1
        return found

    def put(self, key: str, value: SuctionDesign | Refusal) -> None:
        """Keep ``value`` under ``key`` (and write it to the folder)."""
        self._memory[key] = value
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / f".{key}.{uuid.uuid4().hex}.tmp"
        if isinstance(value, Refusal):
            tmp.write_text(json.dumps(value.to_dict()))
            os.replace(tmp, self.folder / f"{key}.json")
        else:
            with open(tmp, "wb") as f:
                value.save(f)
            os.replace(tmp, self.folder / f"{key}.npz")

    def _read(self, key: str) -> SuctionDesign | Refusal | None:
        npz, js = self.folder / f"{key}.npz", self.folder / f"{key}.json"
        try:
            if npz.is_file():
                return SuctionDesign.load(npz)
            if js.is_file():
                return Refusal(**json.loads(js.read_text()))
        except (OSError, ValueError, KeyError, TypeError):  # a damaged file: computed again (and rewritten)
            return None
        return None
