"""The interface between :class:`~.detector.StreamingDetector` and a decision statistic."""
from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np


class StatisticOutput(NamedTuple):
    """What a decision statistic returns for one sample."""

    energy_difference: np.ndarray  #: ΔE_S (eq. 26), J
    residual: np.ndarray           #: the decision statistic r
    alarm: np.ndarray              #: raw (unconfirmed) decision
    ready: np.ndarray              #: the statistic has enough data to decide
    level: np.ndarray              #: the level r is compared with at this sample
    #: a raw alarm held for the confirmation time may raise the flag at this sample
    #: (default: always)
    confirms: np.ndarray | bool = True
    #: the sample counts towards the confirmation time (default: always)
    counts: np.ndarray | bool = True


class DecisionStatistic(Protocol):
    """
    A decision rule behind :class:`StreamingDetector`.

    It may also have a method ``gap()``, called before a sample whose
    predecessor is missing (stamps more than 1.5 sample periods apart), and
    ``settle()``, called before each sample of the settling time after a gap
    (detector.SETTLED_ERROR): a sample that must add no evidence and join no
    reference, since the Fault Model may be off after a lost command.
    """

    def update(self, x: np.ndarray, u: np.ndarray, x_m: np.ndarray,
               restart: np.ndarray) -> StatisticOutput:
        """Take one sample; ``restart`` marks where motion restarts after a rest."""
