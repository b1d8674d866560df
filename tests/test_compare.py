"""``robosmc compare``: medians, spreads, wins on the same run and certificates, computed by hand on small tables."""

from __future__ import annotations

import json
import math

import pytest

from robosmc.cli import main
from robosmc.errors import InvalidParameter
from robosmc.experiments.compare import compare
from robosmc.experiments.sweep import table_schema, write_rows


def row(run_id, point, controller, err, *, diverged=False, failed=False, bound=None, share=None):
    return {"run_id": run_id, "point": json.dumps(point), "draw": 0, "seed": 0, "controller": controller,
            "failed": failed, "message": "", "diverged": diverged, "max_error": None if failed else [err, err / 2],
            "predicted_bound": bound, "certified_share": share, "bound_violations": 0, "chattering": 0.0}


@pytest.fixture
def folders(tmp_path):
    """Two payload levels, two plants each; "a" wins three runs, "b" one, and diverges once; one row failed."""
    runs = {("r1", 0.0): (0.1, 0.2), ("r2", 0.0): (0.3, 0.2), ("r3", 1.0): (0.2, 0.4), ("r4", 1.0): (0.5, None)}
    points = [{"payload": p} for (_, p) in runs]
    schema = table_schema(points)
    for (rid, p), (a, b) in runs.items():
        rows = [row(rid, {"payload": p}, "a", a, bound=[0.6, 0.6], share=1.0),
                row(rid, {"payload": p}, "b", b if b is not None else 0.0, diverged=b is None)]
        write_rows(tmp_path / "s1" / "table", rid, rows, schema, {"payload": p})
    write_rows(tmp_path / "s1" / "table", "r5", [row("r5", {"payload": 1.0}, "", 0.0, failed=True)], schema,
               {"payload": 1.0})
    return tmp_path / "s1"


def test_the_numbers_are_the_ones_computed_by_hand(folders):
    c = compare([folders])
    assert c.axis == "payload" and c.failed == 1
    assert c.levels["a"][0.0] == {"median": 0.2, "min": 0.1, "max": 0.3, "runs": 2, "diverged": 0}
    assert c.levels["a"][1.0]["median"] == pytest.approx(0.35)
    b1 = c.levels["b"][1.0]
    assert b1["diverged"] == 1 and math.isinf(b1["max"]) and b1["runs"] == 2  # counted, never dropped
    # r1: a (0.1 < 0.2); r2: b (0.2 < 0.3); r3: a; r4: a (b diverged)
    assert c.wins == {"a": 3.0, "b": 1.0}
    assert c.certificates == {"a": {"median_certificate": 0.6, "median_certified_share": 1.0}}
    text = c.text()
    assert "a 3 of 4" in text and "1 rows failed" in text


def test_the_same_label_in_two_folders_is_told_apart_and_bad_input_is_refused(folders, tmp_path, capsys):
    import shutil

    shutil.copytree(folders, tmp_path / "s2")
    c = compare([folders, tmp_path / "s2"])
    assert {"s1: a", "s2: a", "s1: b", "s2: b"} == set(c.levels)
    assert main(["compare", str(folders), "--out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").stat().st_size > 0 and "best on the same run" in capsys.readouterr().out
    with pytest.raises(InvalidParameter, match="metric must be one of"):
        compare([folders], "max_errors")
