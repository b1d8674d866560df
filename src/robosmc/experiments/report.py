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


def _cell(x) -> str:
    """A table cell: a pipe inside a value would split the cell (escaped)."""
    return str(x).replace("|", "\\|")


def _certificate(r: dict) -> str:
    """The stated certificate, each vacuous joint marked."""
    bound, vac = r.get("predicted_bound"), r.get("vacuous")
    if bound is None:
        return "None"
    return "[" + ", ".join(_fmt(b) + (" (vacuous)" if vac and vac[i] else "") for i, b in enumerate(bound)) + "]"


def _refusals(summary: dict) -> list[str]:
    lines = []
    for label, r in (summary.get("refused") or {}).items():
        lines += [f"### {label}: refused ({r['term']}{', joint ' + str(r['joint']) if r.get('joint') else ''})", "",
                  r["message"], "", f"- largest certifiable declaration: {r['largest_scale']:.3g} x the declared one"]
        lines += [f"- {part} alone: up to {c['factor']:.3g} x ({c['value']})"
                  for part, c in r["largest_component"].items()]
        lines += [f"- {r['bandwidth_note']}", ""]
    return (["## Refused controllers (the others ran)", ""] + lines) if lines else []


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
    lines += _refusals(summary)
    runs = summary.get("runs", [])
    if runs:
        lines += ["## Runs", "", "| run | max error (rad) | certificate (rad) | violations | undeclared effects | "
                  "chattering | diverged |", "|---|---|---|---|---|---|---|"]
        for r in runs[:200]:
            und = r.get("undeclared")
            und = "-" if und is None else ("none" if not und else "; ".join(
                f"{u['kind']} j{u['joint']}" if u.get("joint") else u["kind"] for u in und))
            lines.append(f"| {_cell(r['name'])} | {_fmt(r.get('max_error'))} | {_certificate(r)} | "
                         f"{r.get('bound_violations')} | {_cell(und)} | {_fmt(r.get('chattering'))} | "
                         f"{r.get('diverged')} |")
        if len(runs) > 200:
            lines.append(f"| ... {len(runs) - 200} more in summary.json | | | | | | |")
        lines.append("")
    figures = sorted(p.name for p in out.glob("*.png"))
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{name}]({name})" for name in figures]
        lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
