"""``report.md``: the figures of a run, sweep or reproduction with its key numbers.

Written next to ``summary.json`` by every command; ``robosmc report DIR``
writes it again (and, where the results were saved, the figures too)
without simulating.
"""

from __future__ import annotations

import json
from pathlib import Path

from .tables import cell, claim_rows, headline, in_words, refusal_blocks, run_columns, run_rows, write_runs_csv


def _refusals(summary: dict) -> list[str]:
    lines = []
    for head, message, items in refusal_blocks(summary):
        lines += [f"### {head}", "", message, ""] + [f"- {item}" for item in items] + [""]
    return (["## Refused controllers (the others ran)", ""] + lines) if lines else []


def write_report(out: Path) -> Path:
    """Write ``out/report.md`` from ``out/summary.json`` and the PNG figures in ``out``, and ``report.html``
    (:mod:`robosmc.experiments.report_html`, interactive); return the ``report.md`` path."""
    from .report_html import write_report_html  # Plotly is loaded only when a report is written

    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    lines = [f"# {summary.get('experiment', 'run')}", "",
             f"robosmc {summary.get('robosmc_version', '?')}, {summary.get('created', '')}", ""]
    lines += ["## In words", "", *in_words(summary), ""]
    claims = claim_rows(summary)
    if claims:
        lines += ["## Claims (computed from the runs)", "", "| claim | holds | compared |", "|---|---|---|"]
        lines += [f"| {cell(k)} | {'yes' if v else 'NO'} | {cell(detail)} |" for k, v, detail in claims]
        lines.append("")
    lines += _refusals(summary)
    head = headline(summary)
    if head:
        lines += ["## Headline numbers and settings", "", "| field | value |", "|---|---|"]
        lines += [f"| {cell(k)} | {cell(v)} |" for k, v in head]
        lines.append("")
    rows, columns = run_rows(summary), run_columns(summary)
    if rows:
        lines += ["## Runs", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
        more = len(summary["runs"]) - len(rows)
        lines += ["", f"The first {len(rows)} of {len(summary['runs'])} runs; every run: [runs.csv](runs.csv)."
                  if more > 0 else "Also in [runs.csv](runs.csv)."]
        lines.append("")
    write_runs_csv(out, summary)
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
