"""The start-up-friendly array helpers equal numpy's own functions."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tweenkit.model.arrays import median, ranges, sorted_unique

_finite = st.floats(-1e6, 1e6, allow_nan=False, width=64)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.integers(-50, 50), max_size=60), st.lists(_finite, max_size=60))
def test_sorted_unique_equals_np_unique(ints, floats):
    for values in (np.array(ints, dtype=np.int64), np.array(floats, dtype=np.float64)):
        got = sorted_unique(values)
        assert got.dtype == values.dtype and np.array_equal(got, np.unique(values))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(_finite, min_size=1, max_size=60))
def test_median_equals_np_median(values):
    assert median(np.array(values)) == float(np.median(np.array(values)))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(-50, 50), st.integers(0, 6)), max_size=12))
def test_ranges_concatenates_the_aranges(pairs):
    starts = np.array([s for s, _ in pairs], dtype=np.int64)
    counts = np.array([c for _, c in pairs], dtype=np.int64)
    want = np.concatenate([np.arange(s, s + c) for s, c in pairs] + [np.zeros(0, dtype=np.int64)])
    assert np.array_equal(ranges(starts, counts), want)
