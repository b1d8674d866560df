"""The tables of a report, from a ``summary.json``: claims, refusals, headline numbers, runs (and ``runs.csv``).

``report.md`` (:mod:`robosmc.experiments.report`) and ``report.html``
(:mod:`robosmc.experiments.report_html`) lay out the same rows.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from ..design.certifiable import printed_factor


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.3g}"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def cell(x) -> str:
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
        items = [f"largest certifiable declaration: {printed_factor(r['largest_scale'])} x the declared one"]
        items += [f"{part} alone: up to {printed_factor(c['factor'])} x ({c['value']})" for part,
                  c in r["largest_component"].items()]
        blocks.append((f"{label}: refused ({r['term']}{', joint ' + str(r['joint']) if r.get('joint') else ''})",
                       r["message"], items + [r["bandwidth_note"]]))
    return blocks


def claim_rows(summary: dict) -> list[tuple[str, bool, str]]:
    """Each claim: its name, verdict and what it compared (``claim_details``; "-" where none was written)."""
    details = summary.get("claim_details") or {}
    return [(k, bool(v), (details.get(k) or {}).get("detail", "-")) for k,
            v in (summary.get("claims") or {}).items()]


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


def _certified(r: dict) -> str:
    """A run's certificate in words: ``"certified 100% of the ticks, 0 violations at certified ticks"``, or with
    where it ended: ``"...; void from t = 0.47 s: saturation on joint 2"`` and, where it was, when it was
    proven again (``", proven again at t = 0.48 s"``; ``-``: no certificate)."""
    share = r.get("certified_share")
    if share is None:
        return "-"
    text = f"certified {100 * share:.3g}% of the ticks, {r.get('violations_while_valid', 0)} violations at " \
           f"certified ticks"
    causes = r.get("certificate_void_causes") or []
    if causes:
        c = causes[0]
        where = f" on joint {c['joint']}" if c.get("joint") else ""
        more = f" (and {len(causes) - 1} later)" if len(causes) > 1 else ""
        again = f", proven again at t = {_fmt(c['until'])} s" if c.get("until") is not None else ""
        text += f"; void from t = {_fmt(c['t'])} s: {c['cause'].replace('_', ' ')}{where}{again}{more}"
    return text


#: rows of the runs table in a report (every run: ``runs.csv``)
RUN_ROWS = 200


def _name_columns(summary: dict) -> list[str]:
    """Headers of a run name's parts (``"robot | plant | controller"``: one column each): the experiment's
    ``run_name_parts``, numbered ones beyond them."""
    k = max((len(str(r.get("name", "")).split(" | ")) for r in summary.get("runs", [])), default=1)
    given = list(summary.get("run_name_parts") or ["run"])
    return (given + [f"run ({i + 1})" for i in range(len(given), k)])[:max(k, 1)]


def run_columns(summary: dict) -> list[str]:
    """The runs table's header: the name's parts, then the metrics with their units (``error_units``: one per
    entry of the error lists, e.g. rad and rad/s for an n-th order system's derivatives)."""
    unit = ", ".join(summary.get("error_units") or ["rad"])
    return _name_columns(summary) + (["controller"] if _controller_column(summary) else []) + [
        f"max error ({unit})", f"certificate ({unit})", "bound violations",
                                     "certified", "layer exits", "undeclared effects", "chattering (N·m/s)",
                                     "diverged"]


def _controller_column(summary: dict) -> bool:
    """Whether the runs table needs a ``controller`` column of its own: the run names do not carry it as a part
    (lkc-fig3's ``"lkc payload=0 T_beta=0.01"``) and the runs name their controller."""
    return "controller" not in _name_columns(summary) and any(r.get("controller") for r in summary.get("runs", []))


def run_rows(summary: dict, limit: int | None = RUN_ROWS) -> list[tuple[str, ...]]:
    """The runs table's rows (:func:`run_columns`), at most ``limit`` (``None``: every run)."""
    k = len(_name_columns(summary))
    own = _controller_column(summary)
    rows = []
    for r in summary.get("runs", [])[:limit]:
        parts = str(r["name"]).split(" | ", k - 1)
        rows.append((*parts, *[""] * (k - len(parts)), *([str(r.get("controller") or "-")] if own else []),
                     _fmt(r.get("max_error")), _certificate(r),
                     str(r.get("bound_violations")), _certified(r), str(r.get("layer_violations", "-")),
                     _undeclared(r),
                     _fmt(r.get("chattering")), str(r.get("diverged"))))
    return rows


def write_runs_csv(out: Path, summary: dict) -> Path | None:
    """``out/runs.csv``: the runs table with every run (the reports list the first :data:`RUN_ROWS`)."""
    if not summary.get("runs"):
        return None
    path = out / "runs.csv"
    axes = _axes(summary)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(run_columns(summary) + axes)
        for r, row in zip(summary["runs"], run_rows(summary, None)):
            point = _point(r)
            w.writerow([*row, *(_axis_value(point.get(a)) for a in axes)])
    return path


def _point(r: dict) -> dict:
    """A sweep run's axis values (``params.point``, with its draw), else ``{}``."""
    params = r.get("params") or {}
    point = params.get("point")
    if not isinstance(point, dict):
        return {}
    return {**point, "draw": params.get("draw")}


def _axes(summary: dict) -> list[str]:
    """The sweep's axes (and ``draw``), in the order they first appear, as ``runs.csv``'s last columns: one value
    per cell, ready for a dataframe (issue 28, item 6)."""
    out: list[str] = []
    for r in summary.get("runs", []):
        out += [k for k in _point(r) if k not in out]
    return out


def _axis_value(v) -> str:
    """A plain number or string as itself; a list (a per-joint axis) as JSON."""
    return "" if v is None else json.dumps(v) if isinstance(v, (list, dict)) else str(v)


#: top-level summary fields that are not headline numbers (shown elsewhere, or too big)
_NOT_HEADLINE = {"experiment", "robosmc_version", "created", "claims", "claim_details", "runs", "refused",
                 "scenario",
                 "curves", "parts", "figures", "run_figures", "run_name_parts", "error_units"}


def headline(summary: dict) -> list[tuple[str, str]]:
    """Scalar and short top-level fields (crossing point, ε, settings...), as text."""
    rows = []
    for k, v in summary.items():
        if k in _NOT_HEADLINE:
            continue
        text = json.dumps(v, default=str) if isinstance(v, (dict,
                                                            list)) else (_fmt(v) if v is not None else "None")
        rows.append((k, text if len(text) <= 400 else text[:400] + " ..."))
    return rows


def flagged_runs(summary: dict) -> dict[str, list[str]]:
    """The runs with an undeclared effect, those with a vacuous certificate (joints named), and those made on
    purpose to leave the declared set (``expect_violation`` or ``outside_declared_bounds``: not failures), each
    with what became of its certificate, by name."""
    runs = summary.get("runs", [])
    return {"undeclared": [f"{r['name']}: {_undeclared(r)}" for r in runs if r.get("undeclared")],
            "outside": [f"{r['name']}: {_certified(r)}" for r in runs
                        if r.get("expect_violation") or r.get("outside_declared_bounds")],
            "vacuous": [f"{r['name']}: joint(s) {[i + 1 for i, v in enumerate(r['vacuous']) if v]} above "
                        f"{_fmt(r.get('vacuous_tolerance'))} "
                        f"rad" for r in runs if r.get("vacuous") and any(r["vacuous"])]}


def in_words(summary: dict) -> list[str]:
    """What a summary says, in a few plain sentences before any table (issue 28, item 5): what ran, what is
    guaranteed and whether it held, what did not hold and why, and what was refused or expected to fail."""
    runs = [r for r in summary.get("runs", []) if not r.get("failed")]
    failed = [r for r in summary.get("runs", []) if r.get("failed")]
    controllers = sorted({str(r.get("controller")) for r in runs if r.get("controller")})
    robots = sorted({str(r.get("robot")) for r in runs if r.get("robot")})
    out = [f"- **What ran**: {_count(len(runs), 'run')} of {', '.join(controllers) or 'no controller'}"
           + (f" on {', '.join(robots)}" if robots else "") + (f"; {len(failed)} failed to run" if failed else "")
           + "."]
    stated = [r for r in runs if r.get("predicted_bound") is not None]
    if stated:
        inside = [r for r in stated if not r.get("outside_declared_bounds")]
        bad = [r for r in inside if r.get("violations_while_valid")]
        shares = [r["certified_share"] for r in inside if r.get("certified_share") is not None]
        span = (f"{100 * min(shares):.3g}%" if min(shares) == max(shares) else
                f"{100 * min(shares):.3g}% to {100 * max(shares):.3g}%") if shares else ""
        low = f", certified on {span} of their ticks after settling" if shares else ""
        out.append(f"- **What is guaranteed**: {_count(len(stated), 'run')} state a precision certificate; of the "
                   f"{len(inside)} inside their declared set, {len(bad)} violate it at a certified tick{low}.")
    else:
        out.append("- **What is guaranteed**: no run states a precision certificate (baselines only).")
    claims = summary.get("claims", {})
    details = summary.get("claim_details", {})
    wrong = [k for k, v in claims.items() if not v]
    if claims:
        out.append(f"- **Claims**: {len(claims) - len(wrong)} of {len(claims)} hold"
                   + ("." if not wrong else "; not: " + "; ".join(
                       f"{k} ({details.get(k, {}).get('detail', '')[:160]})" for k in wrong) + "."))
    outside = [r for r in runs if r.get("outside_declared_bounds") or r.get("expect_violation")]
    if outside:
        out.append(f"- **Expected to leave their certificate** (plants outside the declared set, shown so): "
                   f"{_count(len(outside), 'run')}, {sum(1 for r in outside if r.get('bound_violations'))} of "
                   f"them do.")
    diverged = [r for r in runs if r.get("diverged") and r not in outside]
    if diverged:
        out.append(f"- **Diverged**: {', '.join(str(r['name']) for r in diverged[:5])}"
                   + (f" and {len(diverged) - 5} more" if len(diverged) > 5 else "") + ".")
    refused = summary.get("refused") or {}
    if refused:
        out.append(f"- **Refused designs**: {', '.join(refused)} (why, and what would certify: below).")
    uncertified = [r for r in runs if r.get("uncertified")]
    if uncertified:
        out.append("- **Run uncertified, for comparison**: " + "; ".join(
            f"{str(r['name']).split(' | ')[-1]} ({r['uncertified']})" for r in uncertified) + ".")
    return out


def _count(k: int, noun: str) -> str:
    """``"1 run"``, ``"3 runs"``."""
    return f"{k} {noun}" + ("" if k == 1 else "s")
