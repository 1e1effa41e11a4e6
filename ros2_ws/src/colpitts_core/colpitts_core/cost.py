"""The cost of section 5: total sum of squares, eq. (14).

TSS = sum_i integral |e_i(t)|^2 dt over the controlled part of the run, by the
trapezoid rule over the step points from the first active step k0 to t_f:

    TSS = sum_{k=k0}^{N-1} h/2 * (|e_k|^2 + |e_{k+1}|^2)

``StreamingTSS`` gives the same figure, to the bit, from states that come a
chunk at a time (a run's publish logs as they grow), in bounded memory.
"""

from __future__ import annotations

from collections.abc import Generator

import numpy as np

PAIRWISE_BLOCK = 128  # numpy's PW_BLOCKSIZE: pairwise summation sums blocks of at most this many values directly


def squared_error_norms(master: np.ndarray, slave: np.ndarray) -> np.ndarray:
    """|e_k|^2 for e = master - slave; shapes (N+1, 3) -> (N+1,)."""
    error = np.asarray(master, dtype=float) - np.asarray(slave, dtype=float)
    return np.einsum("ki,ki->k", error, error)


def tss(master: np.ndarray, slave: np.ndarray, *, dt: float, start_step: int = 0) -> float:
    """TSS of eq. (14) from step ``start_step`` to the last step.

    Parameters
    ----------
    master, slave : ndarray, shape (N+1, 3)
        States at the step points t_k = k * dt.
    dt : float
        Step size h.
    start_step : int
        First controlled step k0; the integral runs over [t_k0, t_N].
    """
    q = squared_error_norms(master, slave)[start_step:]
    return float(0.5 * dt * np.sum(q[:-1] + q[1:]))


def _pairwise_tree(n: int) -> Generator[int, float, float]:
    """numpy's pairwise summation of n > 0 values as a coroutine: yields the length of each block it sums
    directly, in order, is sent that block's sum, and returns the total. The split (halves, the first a multiple
    of 8 long) depends on n only."""
    if n <= PAIRWISE_BLOCK:
        return (yield n)
    half = n // 2
    half -= half % 8
    left = yield from _pairwise_tree(half)
    right = yield from _pairwise_tree(n - half)
    return left + right


def _block_sum(values: list[float]) -> float:
    """numpy's sum of one block (at most ``PAIRWISE_BLOCK`` values): below 8 values one after the other, else 8
    interleaved partial sums (value i goes to partial i mod 8) combined in pairs, then the values left over one
    after the other."""
    if len(values) < 8:
        total = 0.0
        for value in values:
            total += value
        return total
    partial = values[:8]
    whole = len(values) - len(values) % 8
    for i in range(8, whole, 8):
        for j in range(8):
            partial[j] += values[i + j]
    a, b, c, d, e, f, g, h = partial
    total = ((a + b) + (c + d)) + ((e + f) + (g + h))
    for value in values[whole:]:
        total += value
    return total


class PairwiseSum:
    """The sum of ``n`` float64 values given in order, in chunks of any size, equal bit for bit to ``np.sum`` of
    their array (numpy's pairwise summation of a contiguous float64 array, whose order depends on n only).

    Memory: one block (at most ``PAIRWISE_BLOCK`` values) and one partial sum per level of the tree
    (log2(n / 128) of them), however large n.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self._tree = _pairwise_tree(n) if n > 0 else None
        self._block_length = next(self._tree) if n > 0 else 0
        self._block: list[float] = []
        self._total: float | None = None if n > 0 else 0.0

    def add(self, values: np.ndarray) -> None:
        """Add the next values (shape (m,)); ValueError past the n announced."""
        values = np.asarray(values, dtype=float).tolist()
        start = 0
        while start < len(values):
            if self._total is not None:
                raise ValueError(f"a pairwise sum of {self.n} values was given more")
            take = self._block_length - len(self._block)
            self._block += values[start : start + take]
            start += take
            if len(self._block) == self._block_length:
                try:
                    self._block_length = self._tree.send(_block_sum(self._block))
                except StopIteration as done:
                    self._total = 0.0 + done.value  # np.sum adds to its identity, 0.0 (-0.0 + 0.0 is 0.0)
                self._block = []

    @property
    def total(self) -> float:
        """The sum, once all n values were added (ValueError before)."""
        if self._total is None:
            raise ValueError(f"a pairwise sum of {self.n} values has not been given them all")
        return self._total


class StreamingTSS:
    """``tss(master, slave, dt=dt)`` of ``n_states`` states given as their |e_k|^2 (``squared_error_norms``) in
    chunks, equal to it bit for bit: the same trapezoid terms, summed in ``np.sum``'s order (``PairwiseSum``)."""

    def __init__(self, *, dt: float, n_states: int) -> None:
        self._dt = dt
        self._sum = PairwiseSum(n_states - 1)
        self._last: np.ndarray = np.zeros(0)  # the |e|^2 of the last state so far: the next term's first half

    def add(self, squared_norms: np.ndarray) -> None:
        """Add the |e_k|^2 of the next states, shape (m,)."""
        q = np.concatenate((self._last, squared_norms))
        if len(q) > 1:
            self._sum.add(q[:-1] + q[1:])
        self._last = q[-1:]

    @property
    def total(self) -> float:
        """The TSS, once every state was added."""
        return float(0.5 * self._dt * self._sum.total)


def divergence_step(master: np.ndarray, slave: np.ndarray) -> int | None:
    """The first step k whose |e_k|^2 is not finite (the run diverged there), or None; shapes (N+1, 3)."""
    with np.errstate(over="ignore", invalid="ignore"):
        bad = np.flatnonzero(~np.isfinite(squared_error_norms(master, slave)))
    return int(bad[0]) if bad.size else None


def divergence_message(step: int, dt: float) -> str:
    """How a diverged run is reported, everywhere: ``diverged at step N (t = ... s)``."""
    return f"diverged at step {step} (t = {step * dt:.6f} s)"
