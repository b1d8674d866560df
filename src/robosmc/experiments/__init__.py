"""Reproductions and studies, each ``run(out: Path) -> Path`` writing ``out/summary.json``.

``EXPERIMENTS`` maps the names ``robosmc reproduce NAME`` accepts to them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from . import demo, flagship, lkc_fig3, mujoco_validation, s85_fig5, s85_manipulator, s85_sec2

EXPERIMENTS: dict[str, Callable[[Path], Path]] = {
    "demo": demo.run,
    "s85-sec2": s85_sec2.run,
    "s85-manipulator": s85_manipulator.run,
    "lkc-fig3": lkc_fig3.run,
    "s85-fig5": s85_fig5.run,
    "flagship": flagship.run,
    "mujoco-validation": mujoco_validation.run,
}

__all__ = ["EXPERIMENTS"]
