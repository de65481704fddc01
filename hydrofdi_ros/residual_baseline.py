"""
The classical output residual r = |x - x_M| (eq. 19), for comparison.

x and x_M pass the paper's moving-average prefilter; the raw decision is
r < th (after a disconnection the actuator follows the Fault Model), taken
only while the actuator is in motion and confirmed like every statistic.
"""
from __future__ import annotations

import numpy as np

from .parameters import ActuatorParameters
from .prefilter import MovingAverage
from .statistic import StatisticOutput


class ResidualStatistic:
    """|x_f - x_M,f| against a threshold."""

    def __init__(self, actuator: ActuatorParameters, config, sample_period: float) -> None:
        self.threshold = config.threshold
        self._fx = MovingAverage(config.prefilter_order)
        self._fm = MovingAverage(config.prefilter_order)

    def update(self, x: np.ndarray, u: np.ndarray, x_m: np.ndarray,
               restart: np.ndarray) -> StatisticOutput:
        r = np.abs(self._fx.update(x) - self._fm.update(x_m))
        return StatisticOutput(np.full(np.shape(r), np.nan), r, r < self.threshold, self._fx.full,
                               r * 0.0 + self.threshold)
