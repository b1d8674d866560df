"""Claims that can fail: empty selections are false, floats are compared with a margin, the numbers are kept."""

from __future__ import annotations

import math

import pytest

from robosmc.experiments.claims import compare, every, fact, some, split


def test_an_empty_selection_is_false_and_says_so():
    for make in (every, some):
        c = make([], what="suction runs inside the set")
        assert c.holds is False and "empty selection" in c.detail and c.values == {"count": 0}


def test_a_margin_is_a_factor_in_either_direction():
    assert compare(1.3, ">", 1.0, margin=1.2, what="x").holds
    assert not compare(1.1, ">", 1.0, margin=1.2, what="x").holds  # larger, but not by the margin
    assert compare(0.8, "<", 1.0, margin=1.2, what="x").holds  # 0.8 * 1.2 = 0.96 < 1
    assert not compare(0.9, "<", 1.0, margin=1.2, what="x").holds
    assert not compare(1.0, ">", 1.0, what="x").holds and not compare(1.0, "<", 1.0, what="x").holds  # strict


def test_the_compared_numbers_are_written_next_to_the_verdict():
    c = compare(2.0e-5, ">", 1.6e-5, margin=1.2, what="error at 50 ms vs 10 ms")
    assert c.values == {"a": 2.0e-5, "b": 1.6e-5, "margin": 1.2, "ratio": pytest.approx(1.25)}
    assert "2e-05 > 1.6e-05 x 1.2" in c.detail and "ratio 1.25" in c.detail


@pytest.mark.parametrize("a, b", [(None, 1.0), (1.0, None), (math.nan, 1.0), (1.0, math.inf)])
def test_a_missing_or_non_finite_value_is_false(a, b):
    assert not compare(a, "<", b, what="x").holds
    assert not compare(a, ">", b, what="x").holds


def test_every_and_some_quote_what_fails_or_holds():
    items = [compare(1.0, "<", 2.0, what="first"), compare(3.0, "<", 2.0, what="second")]
    e, s = every(items, what="both"), some(items, what="either")
    assert not e.holds and "1 of 2 fail" in e.detail and "second" in e.detail
    assert s.holds and "first" in s.detail
    assert every(items[:1], what="one").detail.startswith("one: first: 1 < 2")  # few: each comparison quoted


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="margin >= 1"):
        compare(1.0, "<", 2.0, margin=0.5, what="x")
    with pytest.raises(ValueError, match="op must be"):
        compare(1.0, "<=", 2.0, what="x")


def test_summary_fields_from_claims():
    flags, details = split({"a": fact(True, "a holds", x=1), "b": False})
    assert flags == {"a": True, "b": False} and details == {"a": {"holds": True, "detail": "a holds",
                                                                  "values": {"x": 1}}}
