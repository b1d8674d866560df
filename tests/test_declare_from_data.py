"""The declare-from-data reproduction (MuJoCo truths, about 4 minutes: make test-long). Its parts are tested fast in
tests/test_identification.py; here the claims are checked as computed from its runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosmc.experiments import declare_from_data

from .helpers import assert_claims, assert_reports_render


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    pytest.importorskip("mujoco")
    out = tmp_path_factory.mktemp("declare")
    declare_from_data.run(out)
    return out, json.loads((out / "summary.json").read_text())


@pytest.mark.long
def test_the_declaration_found_encloses_the_truth_and_certifies_it(summary):
    out, s = summary
    assert_claims(s, {"declaration_encloses_the_truth": True, "held_back_logs_not_contradicted": True,
                      "widths_shrink_as_logs_are_added": True, "design_on_declaration_certifies_the_truth": True,
                      "declaration_certifies_tighter_than_the_prior": True})
    assert_reports_render(out)
    for arm, d in s["arms"].items():
        box = d["identification"]["directions"]
        x = np.array(d["truth_coordinates"])
        lo, hi = np.array([b["lower"] for b in box]), np.array([b["upper"] for b in box])
        assert np.all(lo - 1e-9 <= x) and np.all(x <= hi + 1e-9)  # the summary's own numbers agree with the claim
        w = np.array(d["widths_per_log_count"])
        assert np.all(np.diff(w, axis=0) <= 1e-12) and w[-1].sum() < w[0].sum()
        assert d["held_back"]["encloses"] and d["held_back"]["first"] is None
    by = {r["name"]: r for r in s["runs"]}
    for arm in declare_from_data.ARMS:
        declared, prior = by[f"{arm} | suction, declared from data"], by[f"{arm} | suction, prior"]
        assert declared["violations_while_valid"] == 0 and declared["certified_share"] == 1.0
        assert all(e <= b for e, b in zip(declared["max_error_after_settle"], declared["predicted_bound"]))
        assert max(declared["predicted_bound"]) < max(prior["predicted_bound"])
