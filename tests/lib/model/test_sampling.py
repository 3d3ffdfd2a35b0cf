"""The dense sample set: exact keys and midpoints, the grid without their near-duplicates."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tweenkit.model.sampling import DENSE_RATE, GRID_MERGE, dense_times


def test_float32_keys_on_the_grid_are_one_sample_each():
    keys = (np.arange(31) / 30.0).astype(np.float32)     # 30 fps over 1 s, as files store them
    t = dense_times([keys])
    assert len(t) == 241                                   # the 240 Hz grid, nothing twice
    assert np.isin(keys.astype(np.float64), t).all()       # every key at its own (float32) time
    mids = 0.5 * (keys[1:].astype(np.float64) + keys[:-1])
    assert np.isin(mids, t).all()
    assert np.diff(t).min() > 0.9 / DENSE_RATE


def test_keys_off_the_grid_keep_the_grid():
    keys = np.array([0.0, 0.301, 1.0])                     # 0.301 s is 72.24 grid steps
    t = dense_times([keys])
    grid = np.linspace(0.0, 1.0, 241)
    assert np.isin(grid, t).all() and np.isin(keys, t).all()
    assert np.isin([0.1505, 0.6505], t).all()              # the midpoints, off the grid too
    assert len(t) == 241 + 3


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.floats(0.0, 20.0, allow_nan=False), min_size=2, max_size=40))
def test_every_key_and_midpoint_stays_and_no_grid_gap_opens(raw):
    keys = np.unique(np.asarray(raw, dtype=np.float32).astype(np.float64))
    t = dense_times([keys])
    assert np.isin(keys, t).all()
    if len(keys) > 1:
        assert np.isin(0.5 * (keys[1:] + keys[:-1]), t).all()
    # Every grid point has a sample within GRID_MERGE of a step: dropping one loses nothing.
    lo, hi = keys.min(), keys.max()
    grid = np.linspace(lo, hi, max(int(np.ceil((hi - lo) * DENSE_RATE)), 1) + 1)
    near = np.abs(t[np.clip(np.searchsorted(t, grid), 0, len(t) - 1)] - grid)
    near = np.minimum(near, np.abs(t[np.clip(np.searchsorted(t, grid) - 1, 0, len(t) - 1)] - grid))
    assert near.max() <= GRID_MERGE / DENSE_RATE


def test_no_grid():
    assert np.array_equal(dense_times([np.array([0.0, 1.0, 3.0])], rate=0.0), [0.0, 0.5, 1.0, 2.0, 3.0])
