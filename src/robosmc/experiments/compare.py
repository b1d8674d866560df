"""``robosmc compare DIR ...``: the controllers of one or more sweep folders side by side.

Per controller and level of the sweeps' first axis: the median of a metric
(``max_error`` by default: its largest joint) and its spread (min, max) over
the plants and draws there, how many runs diverged (counted as infinite,
never dropped), how often it was the best of the controllers on the same run
(the same point and draw: the same plant), and the median certificate where
the controller states one. A folder's controllers keep their labels; the same
label in two folders is told apart by the folder's name.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from .sweep import METRIC_COLUMNS, SCALAR_METRICS, read_table

__all__ = ["Comparison", "compare"]

#: the metrics a comparison takes: per-joint lists (their largest joint) and scalars
METRICS = tuple(k for k in METRIC_COLUMNS if k not in ("predicted_bound", "final_bound")) + tuple(
    k for k, _ in SCALAR_METRICS if k not in ("certificate_restarts",)) + ("chattering",)


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` found.

    Attributes
    ----------
    metric : str
    axis : str or None
        The first axis of the sweeps (``None``: one level, ``"all"``).
    levels : dict
        Per controller, per level: ``{"median", "min", "max", "runs", "diverged"}``.
    wins : dict
        Per controller, the runs (point and draw) where it was the best, ties shared.
    certificates : dict
        Per controller that states one: the median over its runs of its largest joint's certificate (rad) and
        the median certified share.
    failed : int
        Rows that failed (refused or could not run), counted apart.
    """

    metric: str
    axis: str | None
    levels: dict
    wins: dict
    certificates: dict
    failed: int

    def text(self) -> str:
        lines = [f"{self.metric} per controller{f' and {self.axis}' if self.axis else ''}: median [min, max] over "
                 f"runs (diverged runs count as inf)"]
        for ctrl, by in self.levels.items():
            for level, s in by.items():
                diverged = f", {s['diverged']} diverged" if s["diverged"] else ""
                lines.append(f"  {ctrl:28s} {str(level):>10s}  {s['median']:.4g} [{s['min']:.4g}, {s['max']:.4g}]"
                             f"  {s['runs']} runs{diverged}")
        total = sum(self.wins.values())
        lines.append("best on the same run (point and draw): " + ", ".join(
            f"{c} {w:g} of {total:g}" for c, w in sorted(self.wins.items(), key=lambda kv: -kv[1])))
        for c, cert in self.certificates.items():
            lines.append(f"certificate of {c}: median {cert['median_certificate']:.4g} rad, certified share "
                         f"{cert['median_certified_share']:.3g}")
        if self.failed:
            lines.append(f"{self.failed} rows failed (refused or not run): not in the numbers above")
        return "\n".join(lines)

    def plot(self, path: str | Path) -> Path:
        """The median against the level, the spread shaded, per controller (a PNG)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4))
        for k, (ctrl, by) in enumerate(self.levels.items()):
            keys = list(by)
            xs = keys if all(isinstance(x, (int, float)) for x in keys) else list(range(len(keys)))
            med = [by[x]["median"] for x in keys]
            ax.semilogy(xs, med, "o-", color=f"C{k}", label=ctrl)
            ax.fill_between(xs, [by[x]["min"] for x in keys], [by[x]["max"] for x in keys], color=f"C{k}",
                            alpha=0.2)
        ax.set_xlabel(self.axis or "")
        ax.set_ylabel(f"{self.metric} (median, range)")
        ax.set_title(f"{self.metric} per controller")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return Path(path)


def _value(row: dict, metric: str) -> float:
    if row["diverged"]:
        return float("inf")
    v = row[metric]
    if v is None:
        return float("nan")
    return float(max(v)) if isinstance(v, (list, tuple, np.ndarray)) else float(v)


def compare(dirs, metric: str = "max_error") -> Comparison:
    """The controllers of the sweep folders ``dirs`` side by side (module docstring).

    Parameters
    ----------
    dirs : sequence of str or Path
        Sweep output folders (each with its ``table/``).
    metric : str
        One of :data:`METRICS`.
    """
    if metric not in METRICS:
        raise InvalidParameter(f"metric must be one of {list(METRICS)}, got {metric!r}")
    dirs = [Path(d) for d in dirs]
    if not dirs:
        raise InvalidParameter("compare needs at least one sweep folder")
    tables = {d: read_table(d).to_pylist() for d in dirs}
    labels = [(d, r["controller"]) for d, rows in tables.items() for r in rows]
    twice = {c for _, c in labels if len({d for d, c2 in labels if c2 == c}) > 1}
    rows, failed = [], 0
    for d, table in tables.items():
        for r in table:
            if r["failed"]:
                failed += 1
                continue
            rows.append({**r, "label": f"{d.name}: {r['controller']}" if r["controller"] in twice else
                         r["controller"], "run": (str(d), r["run_id"])})
    if not rows:
        raise InvalidParameter(f"no finished run to compare in {[str(d) for d in dirs]} ({failed} failed)")
    axes = sorted(json.loads(rows[0]["point"]))
    axis = axes[0] if axes else None
    levels: dict = {}
    for r in rows:
        level = json.loads(r["point"])[axis] if axis else "all"
        levels.setdefault(r["label"], {}).setdefault(json.dumps(level), []).append(_value(r, metric))
    out = {c: {json.loads(k): _stats(v) for k, v in sorted(by.items(), key=lambda kv: _order(kv[0]))}
           for c, by in levels.items()}
    return Comparison(metric, axis, out, _wins(rows, metric), _certificates(rows), failed)


def _order(key: str):
    v = json.loads(key)
    return (0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v))


def _stats(values: list) -> dict:
    a = np.array(values, dtype=float)
    finite = a[~np.isnan(a)]
    return {"median": float(np.median(finite)) if finite.size else float("nan"),
            "min": float(finite.min()) if finite.size else float("nan"),
            "max": float(finite.max()) if finite.size else float("nan"), "runs": int(a.size),
            "diverged": int(np.isinf(a).sum())}


def _wins(rows: list, metric: str) -> dict:
    """Per controller, the runs where its metric was the smallest of the controllers on that run (ties share)."""
    by_run: dict = {}
    for r in rows:
        by_run.setdefault(r["run"], []).append((r["label"], _value(r, metric)))
    wins = {r["label"]: 0.0 for r in rows}
    for entries in by_run.values():
        best = min(v for _, v in entries)
        top = [c for c, v in entries if v == best]
        for c in top:
            wins[c] += 1.0 / len(top)
    return wins


def _certificates(rows: list) -> dict:
    out = {}
    for label in dict.fromkeys(r["label"] for r in rows):
        mine = [r for r in rows if r["label"] == label and r.get("predicted_bound")]
        if mine:
            out[label] = {"median_certificate": float(np.median([max(r["predicted_bound"]) for r in mine])),
                          "median_certified_share": float(np.median([r["certified_share"] or 0.0 for r in mine]))}
    return out
