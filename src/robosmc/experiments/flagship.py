"""The flagship run (``make demo``): the LKC Fig. 3 grid and a reduced Slotine Fig. 5 sweep.

A newcomer's first command shows both papers' headline results, in a few
minutes on 2 cores: ``DIR/lkc-fig3/`` (the hybrid multirate controller on
the full payload x T_β grid, its stability conditions) and ``DIR/s85-fig5/``
(computed torque against decoupled suction control over inertia
uncertainty 0-40%, one draw per level, λ = 20 and 40 rad/s, the crossing
point α). ``DIR/summary.json`` gathers both experiments' claims and runs;
``DIR/report.md`` embeds their figures.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from . import lkc_fig3, s85_fig5
from .claims import Claim
from .common import write_summary


def run(out: Path) -> Path:
    """Run both parts and write the combined summary and report; return its path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parts = {
        "lkc-fig3": lkc_fig3.run(out / "lkc-fig3"),
        "s85-fig5": s85_fig5.run(out / "s85-fig5", **s85_fig5.REDUCED, workers=2),
    }
    claims, runs, extra = {}, [], {}
    for name, path in parts.items():
        s = json.loads(Path(path).read_text())
        details = s.get("claim_details") or {}
        claims.update({f"{name}: {k}": Claim(v, details[k]["detail"], details[k]["values"]) if k in details else v
                       for k, v in s["claims"].items()})
        runs += [{**r, "name": f"{name} | {r['name']}"} for r in s["runs"]]
        for fig in s.get("figures", []):
            shutil.copyfile(Path(path).parent / fig, out / f"{name}_{fig}")
    extra["crossing_point"] = json.loads(Path(parts["s85-fig5"]).read_text())["crossing_point"]
    return write_summary(out, "flagship", runs, claims, fields=dict(run_name_parts=["part", "run", "controller"],
                         parts={k: str(Path(v).relative_to(out)) for k, v in parts.items()},
                         **extra))
