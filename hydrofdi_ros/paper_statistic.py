"""
The paper's decision statistic, exactly as published (eqs. 26-28, Sec. 4).

* x, u and x_M pass the same moving-average FIR prefilter (order 50: Sec. 4
  filters the position and the command; the Fault Model output is filtered
  alike so that the two energies stay comparable);
* ΔE_S(t) = ∫_{t-T}^{t} [P(u - x) - P(u - x_M)] dτ, P(e) = K(e) K_IN K_p e² (eq. 26);
* r = Var(|ΔE_S|) over the last T (eq. 27);
* raw decision d = 1 when r < th (eq. 28); the integrators are reset when
  motion restarts after a rest (Remark 1), and r is ready once both windows
  are full again.
"""
from __future__ import annotations

import numpy as np

from .energy import input_power
from .parameters import ActuatorParameters
from .prefilter import MovingAverage
from .statistic import StatisticOutput
from .window import SlidingSum, SlidingVariance


class PaperStatistic:
    """Var(|ΔE_S|) over a window T, with the paper's FIR prefilter."""

    def __init__(self, actuator: ActuatorParameters, config, sample_period: float) -> None:
        self.actuator = actuator
        self.threshold = config.threshold
        self.period = sample_period
        n = max(1, int(round(config.window / sample_period)))
        self._filters = [MovingAverage(config.prefilter_order) for _ in range(3)]
        self._energy = SlidingSum(n)
        self._variance = SlidingVariance(n)

    def update(self, x: np.ndarray, u: np.ndarray, x_m: np.ndarray,
               restart: np.ndarray) -> StatisticOutput:
        xf, uf, xmf = (f.update(v) for f, v in zip(self._filters, (x, u, x_m)))
        for w in (self._energy, self._variance):
            w.reset(restart)
        power = input_power(self.actuator, uf - xf) - input_power(self.actuator, uf - xmf)
        de, _ = self._energy.update(power * self.period)
        r = self._variance.update(np.abs(de))
        ready = self._filters[0].full & self._energy.full & self._variance.full
        return StatisticOutput(de, r, r < self.threshold, ready, r * 0.0 + self.threshold)
