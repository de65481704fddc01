"""
Streaming moving-average FIR filter (equal tap weights), O(1) per sample.

The paper filters the position and the command with a low-pass FIR of order
50 with equal coefficients (Sec. 4): y_k = (1/(N+1)) Σ_{j=0..N} x_{k-j}.
Until N+1 samples have arrived the mean is over the samples seen so far.
"""
from __future__ import annotations

import numpy as np

from .window import SlidingSum


class MovingAverage:
    """Moving average over the last ``order + 1`` samples, any batch shape."""

    def __init__(self, order: int) -> None:
        self._sum = SlidingSum(int(order) + 1)

    @property
    def full(self) -> np.ndarray:
        return self._sum.full

    def update(self, x: np.ndarray) -> np.ndarray:
        total, count = self._sum.update(x)
        return total / count
