"""tweenkit.values: one validator per kind of option value, naming its source."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tweenkit.errors import BadValue, UsageError
from tweenkit.values import boolean, non_negative, one_of, positive, shown, shown_key, strings


@pytest.mark.parametrize("bad", [0, -30, math.nan, math.inf, True, "30", None, [1], 10 ** 400 * -1])
def test_positive_refuses(bad):
    with pytest.raises(BadValue) as info:
        positive(bad, "`fps`")
    assert isinstance(info.value, UsageError)
    assert info.value.name == "`fps`" and info.value.problem.startswith("must be a positive number, got ")
    assert str(info.value) == f"`fps` {info.value.problem}"


def test_positive_and_non_negative_accept_numbers():
    assert positive(30, "x") == 30.0 and positive(np.float32(2.5), "x") == 2.5
    assert non_negative(0, "x") == 0.0 and non_negative(180, "x", at_most=180) == 180.0
    with pytest.raises(BadValue, match=r"^`max_angle_deg` must be at most 180 degrees, got 180.5$"):
        non_negative(180.5, "`max_angle_deg`", at_most=180, unit="degrees")
    with pytest.raises(BadValue, match="must be a non-negative number, got nan"):
        non_negative(math.nan, "x")
    with pytest.raises(BadValue, match="must be a positive number, got 1000"):  # too large for a float
        positive(10 ** 400, "x")


def test_one_of_boolean_strings():
    assert one_of("xzy", "o", ("XYZ", "XZY"), fold=str.upper) == "XZY"
    with pytest.raises(BadValue, match=r"^`method` must be one of a, b, got 'A'$"):
        one_of("A", "`method`", ("a", "b"))
    with pytest.raises(BadValue) as info:
        one_of(3, "`severity`", ("error",), entry="CODE")
    assert str(info.value) == "`severity` CODE must be one of error, got 3" and info.value.entry == "CODE"
    assert boolean(False, "s") is False
    with pytest.raises(BadValue, match="must be true or false, got 1"):
        boolean(1, "s")
    assert strings("A", "n", "codes") == ["A"] and strings(("A", "B"), "n", "codes") == ["A", "B"]
    with pytest.raises(BadValue, match=r"must be a list of codes, got \[1\]"):
        strings([1], "n", "codes")


def test_shown_is_bounded_and_escaped():
    assert shown(True) == "true" and shown(math.nan) == "nan" and shown("a") == "'a'"
    assert len(shown("x" * 10 ** 6)) < 80 and len(shown(list(range(10 ** 5)))) < 80
    deep = {}
    for _ in range(10_000):  # deeper than repr() survives
        deep = {"a": deep}
    assert len(shown(deep)) < 80
    assert shown("\x1b[2J\u202e") == "'\\x1b[2J\\u202e'"
    assert shown_key("max-angle") == "max-angle" and shown_key("TWEENKIT_*") == "TWEENKIT_*"
    assert shown_key("\x1b") == "'\\x1b'" and shown_key("a b") == "'a b'"
