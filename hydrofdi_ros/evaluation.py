"""
Scoring of detector runs: the paper's table and the detectability map.

A run is scored from its first confirmed flag. In a faulty run the detection
time is that flag's time minus the fault time t_f; a flag before t_f, or any
flag in a nominal run, is a false alarm. Rates (as fractions):

* ``detection_rate``: faulty runs flagged at or after t_f with no flag before;
* ``missed_detection_rate``: 1 - detection_rate (over faulty runs);
* ``false_alarm_rate``: runs with a false alarm, over all runs;
* ``within_requirement_rate``: faulty runs detected within 10 s of t_f;
* mean and max detection time over the detected runs.

The detectability map bins the runs by their signature-to-noise ratio over 5 s,
SNR = δ_rms·sqrt(5 s / sample period)/σ (δ_rms = RMS(x - x_M) of the
noise-free flight before the fault).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

import numpy as np

REQUIREMENT = 10.0
SNR_BINS = ((0.0, 2.0), (2.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, math.inf))


@dataclass(frozen=True)
class RunScore:
    """The outcome of one detector on one run (times in s on the run's clock)."""

    faulty: bool | None
    fault_time: float | None
    first_alarm_time: float | None
    snr: float = math.nan

    @property
    def false_alarm(self) -> bool:
        if self.first_alarm_time is None:
            return False
        return not self.faulty or self.first_alarm_time < self.fault_time

    @property
    def detected(self) -> bool:
        return bool(self.faulty) and self.first_alarm_time is not None and not self.false_alarm

    @property
    def detection_time(self) -> float | None:
        return self.first_alarm_time - self.fault_time if self.detected else None

    def to_dict(self) -> dict:
        return {**asdict(self), 'detected': self.detected, 'false_alarm': self.false_alarm,
                'detection_time': self.detection_time}


def first_alarm(t: np.ndarray, fault: np.ndarray) -> float | None:
    """Time of the first true sample of ``fault``, or None."""
    idx = np.flatnonzero(fault)
    return float(t[idx[0]]) if idx.size else None


def summarise(scores: Sequence[RunScore]) -> dict:
    """
    Return the paper's table over ``scores``.

    Rates are fractions, times in s; None when empty.
    """
    faulty = [s for s in scores if s.faulty]
    times = [s.detection_time for s in faulty if s.detected]
    n_f = len(faulty)
    rate = (sum(s.detected for s in faulty) / n_f) if n_f else None
    return {
        'runs': len(scores),
        'faulty_runs': n_f,
        'detection_rate': rate,
        'missed_detection_rate': None if rate is None else 1.0 - rate,
        'false_alarm_rate': (sum(s.false_alarm for s in scores) / len(scores)) if scores else None,
        'false_alarms': sum(s.false_alarm for s in scores),
        'within_requirement_rate': (sum(t <= REQUIREMENT for t in times) / n_f) if n_f else None,
        'mean_detection_time': float(np.mean(times)) if times else None,
        'max_detection_time': float(np.max(times)) if times else None,
    }


def snr_bins(scores: Sequence[RunScore]) -> list[dict]:
    """:func:`summarise` per SNR bin (the detectability map)."""
    out = []
    for lo, hi in SNR_BINS:
        # The open top bin takes SNR = inf (a noise-free sensor); NaN (unknown) is in no bin.
        inside = [s for s in scores if lo <= s.snr and (s.snr < hi or math.isinf(hi))]
        label = f'< {hi:g}' if lo == 0 else (f'>= {lo:g}' if math.isinf(hi) else f'{lo:g}-{hi:g}')
        out.append({'snr_bin': label, 'snr_low': lo, 'snr_high': None if math.isinf(hi) else hi,
                    **summarise(inside)})
    return out


def _fmt(value, percent: bool = False) -> str:
    if value is None:
        return '-'
    return f'{100 * value:.1f} %' if percent else f'{value:.2f}'


def markdown_table(rows: Iterable[tuple[str, dict]]) -> str:
    """Return a Markdown table of (label, summary) rows."""
    lines = ['| | runs | detection | missed | false alarms | within 10 s '
             '| mean t_d (s) | max t_d (s) |',
             '|---|---|---|---|---|---|---|---|']
    for label, s in rows:
        lines.append(f"| {label} | {s['runs']} | {_fmt(s['detection_rate'], True)} | "
                     f"{_fmt(s['missed_detection_rate'], True)} | "
                     f"{_fmt(s['false_alarm_rate'], True)} ({s['false_alarms']}) | "
                     f"{_fmt(s['within_requirement_rate'], True)} | "
                     f"{_fmt(s['mean_detection_time'])} | {_fmt(s['max_detection_time'])} |")
    return '\n'.join(lines)
