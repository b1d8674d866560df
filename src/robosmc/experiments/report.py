"""``report.md``: the figures of a run, sweep or reproduction with its key numbers.

Written next to ``summary.json`` by every command; ``robosmc report DIR``
writes it again (and, where the results were saved, the figures too)
without simulating.
"""

from __future__ import annotations

import json
from pathlib import Path


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.3g}"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def write_report(out: Path) -> Path:
    """Write ``out/report.md`` from ``out/summary.json`` and the PNG figures in ``out``."""
    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    lines = [f"# {summary.get('experiment', 'run')}", "",
             f"robosmc {summary.get('robosmc_version', '?')}, {summary.get('created', '')}", ""]
    claims = summary.get("claims", {})
    if claims:
        lines += ["## Claims (computed from the runs)", "", "| claim | holds |", "|---|---|"]
        lines += [f"| {k} | {'yes' if v else 'NO'} |" for k, v in claims.items()]
        lines.append("")
    runs = summary.get("runs", [])
    if runs:
        lines += ["## Runs", "", "| run | max error (rad) | certificate (rad) | violations | chattering | diverged |",
                  "|---|---|---|---|---|---|"]
        for r in runs[:200]:
            lines.append(f"| {r['name']} | {_fmt(r.get('max_error'))} | {_fmt(r.get('predicted_bound'))} | "
                         f"{r.get('bound_violations')} | {_fmt(r.get('chattering'))} | {r.get('diverged')} |")
        if len(runs) > 200:
            lines.append(f"| ... {len(runs) - 200} more in summary.json | | | | | |")
        lines.append("")
    figures = sorted(p.name for p in out.glob("*.png"))
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{name}]({name})" for name in figures]
        lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
