"""What the summaries of the operations share (:class:`~tweenkit.operations.resample.ResampleSummary`,
:class:`~tweenkit.operations.reduce.ReduceSummary`)."""
from __future__ import annotations


class KeyCounts:
    """``keys_in`` and ``keys_out``: the key counts summed over ``self.channels`` (each channel
    record carries its own ``keys_in`` and ``keys_out``)."""

    @property
    def keys_in(self) -> int:
        return sum(c.keys_in for c in self.channels)

    @property
    def keys_out(self) -> int:
        return sum(c.keys_out for c in self.channels)
