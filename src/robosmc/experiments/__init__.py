"""Reproductions and studies, each ``run(out: Path) -> Path`` writing ``out/summary.json``.

``EXPERIMENTS`` maps the names ``robosmc reproduce NAME`` accepts to them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from . import demo

EXPERIMENTS: dict[str, Callable[[Path], Path]] = {
    "demo": demo.run,
}

__all__ = ["EXPERIMENTS"]
