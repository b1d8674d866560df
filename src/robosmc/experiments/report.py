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


def refusal_blocks(summary: dict) -> list[tuple[str, str, list[str]]]:
    """Each refused controller: a heading, the refusal's message and what would work (one line each)."""
    blocks = []
    for label, r in (summary.get("refused") or {}).items():
        items = [f"largest certifiable declaration: {r['largest_scale']:.3g} x the declared one"]
        items += [f"{part} alone: up to {c['factor']:.3g} x ({c['value']})" for part, c in r["largest_component"].items()]
        blocks.append((f"{label}: refused ({r['term']}{', joint ' + str(r['joint']) if r.get('joint') else ''})",
                       r["message"], items + [r["bandwidth_note"]]))
    return blocks


def _refusals(summary: dict) -> list[str]:
    lines = []
    for head, message, items in refusal_blocks(summary):
        lines += [f"### {head}", "", message, ""] + [f"- {item}" for item in items] + [""]
    return (["## Refused controllers (the others ran)", ""] + lines) if lines else []


def _joints(js: list[int]) -> str:
    """Joint numbers, runs of consecutive ones as ranges: ``[1, 2, 3, 5]`` -> ``"j1-3,5"``."""
    parts, start = [], None
    for k, j in enumerate(js):
        if start is None:
            start = j
        if k + 1 == len(js) or js[k + 1] != j + 1:
            parts.append(f"{start}" if start == j else f"{start}-{j}")
            start = None
    return "j" + ",".join(parts)


def _undeclared(r: dict) -> str:
    """A run's undeclared effects, one entry per kind with its joints (``"coulomb_friction j1-6; delay"``)."""
    und = r.get("undeclared")
    if und is None:
        return "-"
    kinds: dict[str, list[int]] = {}
    for u in und:
        kinds.setdefault(u["kind"], []).extend([u["joint"]] if u.get("joint") else [])
    return "; ".join(f"{k} {_joints(sorted(set(js)))}" if js else k for k, js in kinds.items()) or "none"


RUN_COLUMNS = ("run", "max error (rad)", "certificate (rad)", "violations", "undeclared effects", "chattering",
               "diverged")
#: rows of the runs table in a report (the rest: summary.json)
RUN_ROWS = 200


def run_rows(summary: dict) -> list[tuple[str, ...]]:
    """The runs table's rows (:data:`RUN_COLUMNS`), at most :data:`RUN_ROWS`."""
    return [(r["name"], _fmt(r.get("max_error")), _certificate(r), str(r.get("bound_violations")), _undeclared(r),
             _fmt(r.get("chattering")), str(r.get("diverged"))) for r in summary.get("runs", [])[:RUN_ROWS]]


def flagged_runs(summary: dict) -> dict[str, list[str]]:
    """The runs with an undeclared effect, and those with a vacuous certificate (joints named), by name."""
    runs = summary.get("runs", [])
    return {"undeclared": [f"{r['name']}: {_undeclared(r)}" for r in runs if r.get("undeclared")],
            "vacuous": [f"{r['name']}: joint(s) {[i + 1 for i, v in enumerate(r['vacuous']) if v]} above "
                        f"{_fmt(r.get('vacuous_tolerance'))} rad" for r in runs if r.get("vacuous") and any(r["vacuous"])]}


def write_report(out: Path) -> Path:
    """Write ``out/report.md`` from ``out/summary.json`` and the PNG figures in ``out``, and ``report.html``
    (:mod:`robosmc.experiments.report_html`, interactive); return the ``report.md`` path."""
    from .report_html import write_report_html  # Plotly is loaded only when a report is written

    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    lines = [f"# {summary.get('experiment', 'run')}", "",
             f"robosmc {summary.get('robosmc_version', '?')}, {summary.get('created', '')}", ""]
    claims = summary.get("claims", {})
    if claims:
        lines += ["## Claims (computed from the runs)", "", "| claim | holds |", "|---|---|"]
        lines += [f"| {_cell(k)} | {'yes' if v else 'NO'} |" for k, v in claims.items()]
        lines.append("")
    lines += _refusals(summary)
    rows = run_rows(summary)
    if rows:
        lines += ["## Runs", "", "| " + " | ".join(RUN_COLUMNS) + " |", "|" + "---|" * len(RUN_COLUMNS)]
        lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
        more = len(summary["runs"]) - len(rows)
        if more > 0:
            lines.append(f"| ... {more} more in summary.json |" + " |" * (len(RUN_COLUMNS) - 1))
        lines.append("")
    figures = sorted(p.name for p in out.glob("*.png"))
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{name}]({name})" for name in figures]
        lines.append("")
    lines.append("Interactive: [report.html](report.html) (zoom, hover, the arm in 3D).")
    path = out / "report.md"
    path.write_text("\n".join(lines))
    write_report_html(out)
    return path
