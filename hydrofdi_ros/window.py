"""
Sliding-window sums over a ring buffer, O(1) per sample.

The running sum is recomputed exactly from the buffer each time the ring
wraps (amortised O(1)), so rounding does not drift over hours of samples.
"""
from __future__ import annotations

import numpy as np


class SlidingSum:
    """Sum of the last ``length`` values (arrays of any batch shape)."""

    def __init__(self, length: int) -> None:
        if length < 1:
            raise ValueError(f'window length must be at least 1 sample, got {length}')
        self.length = int(length)
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Empty the window, everywhere or where ``mask`` is true."""
        if mask is None or getattr(self, '_buf', None) is None:
            self._buf: np.ndarray | None = None
            self._sum: np.ndarray | None = None
            self._i = 0
            self.count: np.ndarray | int = 0
            return
        if not mask.any():  # the usual case, called every sample: keep the numpy scalars
            return
        self._buf = np.where(mask, 0.0, self._buf)
        self._sum = np.where(mask, 0.0, self._sum)
        self.count = np.where(mask, 0, self.count)

    def update(self, value: np.ndarray) -> tuple[np.ndarray, int]:
        """Add a value; return (sum over the window, number of values in it since reset)."""
        value = np.asarray(value, dtype=float)[()]  # a numpy scalar for a scalar: fast arithmetic
        if self._buf is None:
            self._buf = np.zeros((self.length,) + value.shape)
            self._sum = np.zeros(value.shape)[()]
        self._sum = self._sum + value - self._buf[self._i]
        self._buf[self._i] = value
        self._i += 1
        if self._i == self.length:
            self._i = 0
            self._sum = self._buf.sum(axis=0)
        self.count = self.count + (self.count < self.length)  # min(count + 1, length), no ufunc
        return self._sum, self.count

    @property
    def full(self) -> np.ndarray:
        """Where the window holds ``length`` values since its last reset."""
        return np.asarray(self.count) == self.length


class SlidingVariance:
    """Variance of the last ``length`` values: mean of the squares less the squared mean."""

    def __init__(self, length: int) -> None:
        self._sums = SlidingSum(length), SlidingSum(length)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Empty the window, everywhere or where ``mask`` is true."""
        for window in self._sums:
            window.reset(mask)

    def update(self, value: np.ndarray) -> np.ndarray:
        """Add a value; return the variance of the values in the window since reset."""
        value = np.asarray(value, dtype=float)[()]
        s1, n = self._sums[0].update(value)
        s2, _ = self._sums[1].update(value * value)
        mean = s1 / n
        return np.maximum(s2 / n - mean * mean, 0.0)

    @property
    def full(self) -> np.ndarray:
        """Where the window holds ``length`` values since its last reset."""
        return self._sums[0].full
