"""Small controllers used by the tests: open-loop torques and call counters."""

from __future__ import annotations

import numpy as np

from robosmc.controllers import Controller
from robosmc.simulation import is_due, tick_ratios


class OpenLoop(Controller):
    """``τ(t) = f(t)``: ignores the state."""

    name = "open-loop"

    def __init__(self, n, period, f=None):
        super().__init__(n, (period,))
        self.f = f or (lambda t: np.zeros(n))

    def _step(self, t, q, qd):
        return np.asarray(self.f(t), dtype=float)


class TwoRate(Controller):
    """Records the tick times of a fast and a slow loop; zero torque."""

    name = "two-rate"

    def __init__(self, n, fast, slow):
        super().__init__(n, (fast, slow))
        self.ratio = tick_ratios(self.periods)[1]
        self._reset()

    def _reset(self):
        self.fast_times, self.slow_times = [], []

    def _step(self, t, q, qd):
        self.fast_times.append(t)
        if is_due(self.tick, self.ratio):
            self.slow_times.append(t)
        self.log.record("tick", [self.tick])
        return np.zeros(self.n)


def assert_claims(summary: dict, expected: dict) -> None:
    """Every claim of a reproduction has the value the test expects (``True``, or ``(False, "why")`` for one the
    runs do not support), and carries the numbers it compared (``claim_details``): no claim unchecked, none
    without its comparison."""
    got = summary["claims"]
    assert set(got) == set(expected), (sorted(set(got) ^ set(expected)))
    for name, want in expected.items():
        value = want[0] if isinstance(want, tuple) else want
        detail = summary["claim_details"][name]
        assert got[name] is value and detail["holds"] is value, (name, detail["detail"])
        assert detail["detail"] and detail["values"] is not None, name


def _md_cells(line: str) -> int:
    import re

    return len(re.split(r"(?<!\\)\|", line.strip())) - 2  # "| a | b |" -> 2 (a "\|" inside a cell is escaped)


def assert_reports_render(folder) -> None:
    """``report.md`` and ``report.html`` of an output folder: every table row has a cell per heading, a run
    name's parts in their own columns (no " | " in a cell), and ``runs.csv`` lists every run."""
    import csv
    import json
    import re
    from pathlib import Path

    folder = Path(folder)
    lines = (folder / "report.md").read_text().splitlines() + [""]
    block: list[str] = []
    tables = 0
    for line in lines:
        if line.startswith("|"):
            block.append(line)
            continue
        if block:
            head = _md_cells(block[0])
            assert all(_md_cells(row) == head for row in block[2:]), (folder, block[0])
            tables += 1
        block = []
    page = (folder / "report.html").read_text()
    for table in re.findall(r"<table.*?</table>", page, flags=re.S):
        head = len(re.findall(r"<th>", table))
        rows = [len(re.findall(r"<td", row)) for row in re.findall(r"<tr>(.*?)</tr>", table.split("<tbody>")[1])]
        assert rows and all(r == head for r in rows), folder
    if "<h2>Runs</h2>" in page:  # the runs table: a name's parts in separate cells
        table = re.search(r"<table.*?</table>", page.split("<h2>Runs</h2>")[1], flags=re.S).group(0)
        assert " | " not in "".join(re.findall(r"<td[^>]*>(.*?)</td>", table)), folder
    summary = json.loads((folder / "summary.json").read_text())
    if summary.get("runs"):
        with (folder / "runs.csv").open() as f:
            rows = list(csv.reader(f))
        assert len(rows) == len(summary["runs"]) + 1 and len({len(r) for r in rows}) == 1, folder
    assert tables or not summary.get("runs"), folder
