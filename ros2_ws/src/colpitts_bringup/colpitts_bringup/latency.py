"""Latency percentiles of a run of any length in bounded memory: a histogram of whole microseconds.

A latency counts as v = its magnitude rounded to a whole microsecond. Below 2^16 µs (65.536 ms) every v has a bin of
its own; above, v falls in a bin 2^s µs wide, s = bitlength(v) - 16 (each octave [2^(15+s), 2^(16+s)) µs has
2^15 bins). The counts are kept in pages of 2^15 (256 KiB), each made when first hit: one per octave of latency
seen, so two for latencies below 65 ms and 40 at most for any below 2^53 µs (as many again for negative
latencies, binned by their magnitude).

A percentile is numpy's (linear interpolation between order statistics, ``np.percentile``'s default) of the
values as their bins stand for them (v itself below 65.536 ms, else the bin's middle): it is within 0.5 µs of
``np.percentile`` of the latencies themselves below 65.536 ms, and within 0.5 µs + 2^-16 of the value above
(rounding keeps the order, so each order statistic moves by at most its own bin's error). The maximum is exact:
the caller keeps it.
"""

from __future__ import annotations

import numpy as np

SIGNIFICANT_BITS = 16
PAGE_BINS = 1 << (SIGNIFICANT_BITS - 1)


def _bin_index(us: np.ndarray) -> np.ndarray:
    """The bin of each whole-microsecond value ``us`` (int64, >= 0): v itself below 2^16, else
    (s + 1) 2^15 + the top 15 bits after the leading one (v >> s)."""
    bit_length = np.frexp(us.astype(np.float64))[1]  # exact for v < 2^53; frexp(0) gives 0
    shift = np.maximum(bit_length - SIGNIFICANT_BITS, 0)
    return shift * PAGE_BINS + (us >> shift)


def _bin_value(index: int) -> float:
    """The microseconds bin ``index`` stands for: its only value, or the middle of its values."""
    shift = max(index // PAGE_BINS - 1, 0)
    lowest = (index - shift * PAGE_BINS) << shift
    return lowest + ((1 << shift) - 1) / 2


def _order_statistic(pages: dict[int, np.ndarray], rank: int) -> float:
    """The microseconds of the ``rank``-th smallest value (from 0) counted in ``pages``."""
    before = 0
    for page in sorted(pages):
        cumulative = before + np.cumsum(pages[page])
        if cumulative[-1] > rank:
            return _bin_value(page * PAGE_BINS + int(np.searchsorted(cumulative, rank, side="right")))
        before = int(cumulative[-1])
    raise ValueError(f"rank {rank} of {before} values")


def _count(pages: dict[int, np.ndarray], us: np.ndarray) -> None:
    """Count the whole-microsecond values ``us`` (int64, >= 0) into ``pages``."""
    if not us.size:
        return
    index = _bin_index(us)
    page_of = index // PAGE_BINS
    for page in range(int(page_of.min()), int(page_of.max()) + 1):  # one or two, mostly
        if not np.any(page_of == page):
            continue
        if page not in pages:
            pages[page] = np.zeros(PAGE_BINS, dtype=np.int64)
        np.add.at(pages[page], index[page_of == page] - page * PAGE_BINS, 1)


class LatencyHistogram:
    """Counts of latencies (ms) in whole-microsecond bins; ``percentile`` as ``np.percentile`` to the resolution
    above. A latency may be negative (under a transport delay the slave may finish step k before the master
    releases M_k): those are binned by their magnitude, apart."""

    def __init__(self) -> None:
        self._pages: dict[int, np.ndarray] = {}  # latencies >= 0
        self._negative_pages: dict[int, np.ndarray] = {}  # the magnitudes of those < 0
        self._negative = 0
        self.count = 0

    def add(self, latency_ms: np.ndarray) -> None:
        """Count latencies, shape (m,), finite (ValueError otherwise)."""
        us = np.rint(np.asarray(latency_ms, dtype=float) * 1e3)
        if not np.all(np.isfinite(us)):
            raise ValueError(f"a latency must be finite, got {float(us[~np.isfinite(us)][0]) / 1e3!r} ms")
        negative = us < 0
        _count(self._pages, us[~negative].astype(np.int64))
        _count(self._negative_pages, -us[negative].astype(np.int64))
        self._negative += int(np.count_nonzero(negative))
        self.count += len(us)

    def _order_statistic(self, rank: int) -> float:
        """The microseconds of the ``rank``-th smallest latency counted, from 0 (the negative ones first, the
        largest magnitude first)."""
        if rank < self._negative:
            return -_order_statistic(self._negative_pages, self._negative - 1 - rank)
        return _order_statistic(self._pages, rank - self._negative)

    def percentile(self, q: float) -> float | None:
        """The ``q``-th percentile (0..100) in ms, None if nothing was counted."""
        if self.count == 0:
            return None
        position = (self.count - 1) * q / 100
        low = int(np.floor(position))
        below = self._order_statistic(low)
        above = self._order_statistic(min(low + 1, self.count - 1))
        return (below + (above - below) * (position - low)) / 1e3
