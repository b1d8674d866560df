"""``report.html``: one self-contained interactive page per run, sweep or reproduction.

Built from what the command saved (``summary.json``, ``results/``, the
sweep table's rows in the summary): nothing is simulated. At the top, as in
``report.md``: the claims, refused controllers, runs with undeclared effects
or vacuous certificates, and the headline numbers. Then the figures of
:mod:`robosmc.interactive`: for saved runs, per robot, the time series on one
axis with the arm in 3D; for sweeps, every draw as a point against the swept
axis; for runs with certificates, error against certificate. A reproduction
made of parts (the flagship) shows each part's figures in the same page.
plotly.js is inline once, so the file opens with no network.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import pinocchio as pin

from .. import interactive as ia
from .results_io import load_results
from .tables import RUN_ROWS, claim_rows, flagged_runs, headline, in_words, refusal_blocks, run_columns, run_rows

def _table(header, rows, cls=None) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td{' class=' + repr(c[1]) if isinstance(c, tuple) else ''}>"
                                    f"{html.escape(str(c[0] if isinstance(c, tuple) else c))}</td>" for c in row)
                   + "</tr>" for row in rows)
    attribute = " class=" + repr(cls) if cls else ""
    return f"<table{attribute}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _marked(sentence: str) -> str:
    """One of :func:`~robosmc.experiments.tables.in_words`' Markdown bullets as HTML: escaped, ``**x**`` bold."""
    text = html.escape(sentence.removeprefix("- "))
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", text)


def _top(summary: dict) -> list[str]:
    """The page's head: claims, refusals, flagged runs, headline numbers (the facts of ``report.md``)."""
    body = [f"<h1>{html.escape(str(summary.get('experiment', 'run')))}</h1>",
            f"<p>robosmc {html.escape(str(summary.get('robosmc_version', '?')))}, "
            f"{html.escape(str(summary.get('created', '')))}</p>",
            "<h2>In words</h2><ul class='words'>" + "".join(f"<li>{_marked(s)}</li>" for s in in_words(summary))
            + "</ul>"]
    claims = claim_rows(summary)
    if claims:
        body += ["<h2>Claims (computed from the runs)</h2>",
                 _table(("claim", "holds", "compared"), [(k, ("yes", "yes") if v else ("NO", "no"), detail)
                                                         for k, v, detail in claims])]
    blocks = refusal_blocks(summary)
    if blocks:
        body.append("<h2>Refused controllers (the others ran)</h2>")
        for head, message, items in blocks:
            body += [f"<div class='note'><b>{html.escape(head)}</b><p>{html.escape(message)}</p><ul>"
                     + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul></div>"]
    flagged = flagged_runs(summary)
    for key, heading in (("undeclared", "Undeclared effects (the plant has them, the controller was not told; "
                                        "these runs test no certificate)"),
                         ("vacuous", "Vacuous certificates"),
                         ("outside", "Runs made to leave the declared set (not failures: what became of each "
                                     "certificate)")):
        if flagged[key]:
            shown, more = flagged[key][:50], len(flagged[key]) - 50
            body += [f"<h2>{heading}</h2><div class='note'><details{' open' if len(shown) <= 10 else ''}>"
                     f"<summary>{len(flagged[key])} run(s)</summary><ul>"
                     + "".join(f"<li>{html.escape(x)}</li>" for x in shown)
                     + (f"<li>... {more} more in summary.json</li>" if more > 0 else "") + "</ul></details></div>"]
    head = headline(summary)
    if head:
        body += ["<h2>Headline numbers and settings</h2>", _table(("field", "value"), head)]
    return body


def _entry_for(summary: dict, label: str) -> dict | None:
    for r in summary.get("runs", []):
        if r.get("name") == label or str(r.get("name", "")).endswith(f" | {label}"):
            return r
    return None


def _display_runs(out: Path, summary: dict) -> dict[str, list]:
    """The saved runs as :class:`~robosmc.interactive.DisplayRun`, grouped by robot (or joint count)."""
    groups, models = {}, {}
    for run in load_results(out):
        model = None
        if run.robot is not None:
            if run.robot not in models:
                text = run.folder / "models" / f"{run.robot}.txt"
                models[run.robot] = None
                if text.is_file():
                    m = pin.Model()
                    m.loadFromString(text.read_text())
                    models[run.robot] = m if m.nq == run.result.q.shape[1] else None
            model = models[run.robot]
        entry = _entry_for(summary, run.label) or {}
        key = run.robot or f"{run.result.q.shape[1]} joints"
        groups.setdefault(key, []).append(ia.DisplayRun(run.label, run.result, model, run.tip_frame,
                                                        entry.get("payload"), entry.get("controller")))
    return groups


def _point_text(r: dict, point: dict) -> str:
    return (f"{html.escape(str(r['name']))}<br>controller: {html.escape(str(r.get('controller')))}<br>"
            + "<br>".join(f"{html.escape(str(k))} = {html.escape(json.dumps(v, default=str))[:80]}"
                          for k, v in point.items()))


def _sweep_points(summary: dict, axes: list | None) -> tuple[list, str, list] | None:
    """Points of a sweep: from ``s85-fig5`` (uncertainty level, per robot and λ) or from ``robosmc sweep``
    (the first axis, grouped by controller and the other axes); ``None`` if the runs are no sweep."""
    runs = [r for r in summary.get("runs",
                                   []) if not r.get("failed") and not (r.get("params") or {}).get("failed")]
    fig5 = [r for r in runs if r.get("uncertainty_level") is not None]
    points = []
    if fig5:
        for r in fig5:
            p = r["params"]
            points.append({"group": f"{r['robot']} λ={p.get('lambda'):g} {r['controller']}",
                           "x": 100 * r["uncertainty_level"], "y": None if r["diverged"] else max(r["max_error"]),
                           "text": _point_text(r, p)})
        marks = [{"x": 100 * c["crossing_point"], "text": f"α {k}"} for k,
                 c in (summary.get("curves") or {}).items()
                 if c.get("crossing_point") is not None]
        return points, "inertia uncertainty half-width r (%)", marks
    swept = [r for r in runs if isinstance((r.get("params") or {}).get("point"), dict) and r["params"]["point"]]
    if not swept:
        return None
    keys = list(swept[0]["params"]["point"])
    axis = next((a for a in (axes or []) if a in keys), sorted(keys)[0])
    for r in swept:
        point = r["params"]["point"]
        x = point.get(axis)
        rest = ", ".join(f"{k}={json.dumps(v, default=str)[:30]}" for k, v in point.items() if k != axis)
        points.append({"group": r["controller"] + (f" ({rest})" if rest else ""),
                       "x": x if isinstance(x, (int, float)) and not isinstance(x, bool) else json.dumps(x),
                       "y": None if r["diverged"] else max(r["max_error"]),
                       "text": _point_text(r, {**point, "draw": r["params"].get("draw"),
                                               "seed": r["params"].get("seed")})})
    return points, axis, []


def _certificate_points(summary: dict) -> list[dict]:
    points = []
    for r in summary.get("runs", []):
        bound, err = r.get("predicted_bound"), r.get("max_error_after_settle")
        if not bound or not err or r.get("diverged"):
            continue
        for j, (b, e) in enumerate(zip(bound, err)):
            if b is not None and e is not None and b > 0 and e > 0:
                points.append({"group": str(r.get("controller")), "bound": b, "error": e,
                               "text": f"{html.escape(str(r['name']))}<br>joint {j + 1}: error {e:.4g} rad, "
                                       f"certificate {b:.4g} rad ({100 * e / b:.1f}%)"})
    return points


def _figures(out: Path, summary: dict, prefix: str) -> list[str]:
    """The interactive figures of one output folder (ids prefixed by ``prefix``)."""
    body = []
    groups = _display_runs(out, summary)
    for k, (robot, runs) in enumerate(groups.items()):
        body += [f"<h2>Time series: {html.escape(robot)}</h2>",
                 "<p>One joint at a time (the dropdown); click a legend entry to show or hide a run. "
                 + ("The arm: the desired motion as a grey ghost, each run solid; ▶ plays it, the slider moves "
                    "the arm and the cursor on every panel.</p>" if runs[0].kinematics is not None else "</p>"),
                 ia.figure_html(ia.run_figure(runs, title=f"{summary.get('experiment', '')}: {robot}"),
                                f"{prefix}runs-{k}")]
    if not groups and "scenario" in summary:
        body.append("<p class='note'>No time series: the runs' results were not saved "
                    "(a scenario's <code>outputs.results = true</code> saves them).</p>")
    tubes = [r for runs in groups.values() for r in runs if "tool_desired" in r.result.signals]
    if tubes:
        body += ["<h2>The tool's tube</h2><p>The desired tool path (grey), each run's guaranteed tube (rings, "
                 "where its certificate holds) and its measured path; beside it, the tube's radius (dashed) and "
                 "the measured tool error. Zoom in: the tube is millimetres about a path of decimetres.</p>",
                 ia.figure_html(ia.tube_figure(tubes[:6], title=f"{summary.get('experiment', '')}: the tool"),
                                f"{prefix}tube")]
    sweep_json = out / "sweep.json"
    axes = list(json.loads(sweep_json.read_text()).get("axes", {})) if sweep_json.is_file() else None
    sweep = _sweep_points(summary, axes)
    if sweep and sweep[0]:
        points, axis, marks = sweep
        body += ["<h2>Sweep</h2><p>Every draw is a point (hover: its run and parameters); lines: the mean over "
                 "draws; crosses at the top: diverged runs.</p>",
                 ia.figure_html(ia.sweep_figure(points, x_label=axis, title="max |e| against " + axis,
                                                marks=marks),
                                f"{prefix}sweep")]
    cert = _certificate_points(summary)
    if cert:
        body += ["<h2>Error against certificate</h2>",
                 ia.figure_html(ia.certificate_figure(cert,
                                                      title="largest error after settling vs its certificate, "
                                                              "per run and joint"), f"{prefix}certificate")]
    return body


def _runs_table(summary: dict) -> list[str]:
    rows = run_rows(summary)
    if not rows:
        return []
    more = len(summary["runs"]) - len(rows)
    return ["<h2>Runs</h2>", _table(run_columns(summary), rows)] + (
        [f"<p>The first {RUN_ROWS} of {len(summary['runs'])} runs; every run: runs.csv, beside this file.</p>"]
        if more > 0 else [])


def write_report_html(out: Path) -> Path:
    """Write ``out/report.html`` from ``out/summary.json`` and the saved results; return its path."""
    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    parts = summary.get("parts") or {}
    body = _top(summary) + ([] if parts else _figures(out, summary, ""))  # the parts' figures show their runs
    for k, (name, rel) in enumerate(parts.items()):
        part = (out / rel).parent
        if (part / "summary.json").is_file():
            sub = json.loads((part / "summary.json").read_text())
            body += [f"<h1 id='part-{k}'>Part: {html.escape(name)}</h1>"] + _figures(part, sub, f"part{k}-")
    body += _runs_table(summary)
    path = out / "report.html"
    path.write_text(ia.html_document(f"robosmc: {summary.get('experiment', 'run')}", body), encoding="utf-8")
    return path


__all__ = ["write_report_html"]
