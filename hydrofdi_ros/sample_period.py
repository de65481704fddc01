"""
The sample period from the stamps: derived, watched for a change, its jitter measured.

The Fault Model (eq. 18) and the tuned statistic integrate from stamp to stamp,
and every built-in setting is per sample period, so the detector needs the
period the samples were taken at, which the stamps say only through their
jitter, lost samples and, on a rig, a rate that may change mid-flight:

* :func:`derived_period`: the period of a run of spacings (at warm-up, at a
  change, offline on a whole flight): their median, refined by the stamps'
  slope within the jitter's error, snapped to a tabulated period that error
  explains;
* :class:`PeriodWatch`: the latest spacings against the period in use, which
  tells a new regular rate (the detector then starts again on it) and
  measures the stamps' jitter over the spacings that leave its window;
* :func:`jitter_warning`: what a large jitter does to x_M.

Plain numpy, no ROS; seconds throughout.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Iterable, NamedTuple

import numpy as np

#: Stamp spacing, in sample periods, beyond which a sample counts as missing.
GAP_FACTOR = 1.5
#: Stamp spacings that give the sample period when it is not configured (derived_period).
PERIOD_SPACINGS = 10
#: The sample periods with built-in settings (the detector's tables are keyed by them).
TABULATED_PERIODS = (0.1, 0.01)
#: Decimals (of a second) of a period derived from stamps: absolute float stamps carry
#: ~1e-7 s of rounding, which must not make the node's period differ from the offline one.
PERIOD_DECIMALS = 6
#: The latest stamp spacings checked against the detector's period (every PERIOD_CHECK
#: spacings; rounded to PERIOD_DECIMALS, so that the node's epoch stamps and a bag's agree),
#: and what makes them a new sample period (the detector starts again,
#: period_change_warning): their median more than PERIOD_CHANGE off the period, and beyond
#: PERIOD_CHANGE_Z standard errors of the two (stamps jittered by 20 % of the period moved
#: the median of 50 spacings more than 10 % in 5 of 10 000 checks, 30 % in 51; the period
#: derived from 10 jittered spacings is off by more); their median absolute deviation under
#: PERIOD_SPREAD of the median, and at least PERIOD_NEAR of them within PERIOD_CHANGE of
#: it: a new rate is regular, even with stamps jittered by 20 % of it (a deviation of 0.19
#: of the median, 28 % of the spacings near it), while samples lost at random, or every
#: third, spread the spacings over multiples of the period, a median between two of them
#: (60-70 % lost: told 10-22 times an hour at 0.01 s without PERIOD_NEAR).
PERIOD_WINDOW = 50
PERIOD_CHECK = 10
PERIOD_CHANGE = 0.1
PERIOD_CHANGE_Z = 6.0
PERIOD_SPREAD = 0.25
PERIOD_NEAR = 0.2
#: Stamp jitter, as a share of the sample period, beyond which the stamps are warned about
#: (jitter_warning), and the spacings (no gap, out of the period-change window) it is
#: measured over first.
STAMP_JITTER = 0.05
JITTER_SPACINGS = 100
#: Standard errors of the spacings' median within which a period derived from stamps is
#: taken for the nearest tabulated one: the stamps' jitter explains the difference
#: (derived_period); never further than PERIOD_SNAP_LIMIT (relative) from it.
PERIOD_JITTER_Z = 3.0
PERIOD_SNAP_LIMIT = 0.05
#: Largest distance, in stamps, of the pairs whose slopes give a period, and the stamps
#: beyond which they are thinned out (_stamp_line).
SLOPE_LAG = 10
SLOPE_STAMPS = 10_000
#: Share of the stamps' RMS about the line, counted one period a spacing, below which the
#: count with lost samples must bring it to be taken: a lost sample is a step of a whole
#: period there, while extra periods fit jitter alone a little better (at 1, a 0.1 s clock
#: jittered by 20 % gave a period other than 0.1 s in 15 % of starts, at 0.5 in 2.5 %).
LOSSY_FIT = 0.5
#: The standard error of the median of n spacings is MEDIAN_ERROR s/√n, s their standard
#: deviation, SPREAD_PER_DEVIATION times their median absolute deviation (Gaussian jitter).
MEDIAN_ERROR = 1.2533
SPREAD_PER_DEVIATION = 1.4826


def nearest(periods: Iterable[float], period: float) -> float:
    """Return the one of ``periods`` (s) nearest to ``period`` (s), by their ratio."""
    return min(periods, key=lambda p: abs(math.log(p / period)))


def _stamp_line(elapsed: np.ndarray, periods: np.ndarray) -> tuple[float, float]:
    """
    Fit stamps ``elapsed`` (s) to the periods they are counted at: (spread, slope).

    The slope is the median over the pairs of stamps at most SLOPE_LAG apart
    (Theil-Sen, local), of every stamp up to SLOPE_STAMPS of them and evenly
    chosen beyond; the spread is the RMS of those stamps about the line (a
    miscounted period is a step in it).
    """
    step = max(1, elapsed.size // SLOPE_STAMPS)
    elapsed, periods = elapsed[::step], periods[::step]
    slopes = [(elapsed[lag:] - elapsed[:-lag]) / (periods[lag:] - periods[:-lag])
              for lag in range(1, min(SLOPE_LAG, elapsed.size - 1) + 1)]
    slope = float(np.median(np.concatenate(slopes)))
    return float(np.std(elapsed - slope * periods)), slope


def derived_period(spacing: np.ndarray, tabulated: Iterable[float] = TABULATED_PERIODS) -> float:
    """
    Return the sample period of stamps ``spacing`` (s) apart (rounded to PERIOD_DECIMALS).

    Their median, which a lost sample or one early or late stamp leaves alone,
    refined within the jitter's error of it (PERIOD_JITTER_Z of the median's
    standard errors, 1.2533 s/√n, s 1.4826 times the spacings' median absolute
    deviation) by the slope of the stamps against the periods they are at
    (:func:`_stamp_line`): counted one per spacing, or, when that fits them
    worse by far (LOSSY_FIT), each spacing as the whole number of medians
    nearest to it, at least one (lost samples). The nearest of the ``tabulated``
    periods (those with built-in settings) is taken within that error and
    PERIOD_SNAP_LIMIT of it. Ten spacings of a 0.01 s clock jittered by 1 ms (a
    driver stamping on receipt) gave a median more than 1 % off in 74 % of
    starts, and a period other than 0.01 s in 11.6 % with the median alone, in
    0.3 % refined; of a 0.1 s clock jittered by 20 %, 41 % and 2.5 %. Stamps
    without jitter give their median, whatever it is.
    """
    spacing = np.round(spacing, PERIOD_DECIMALS)
    median = float(np.median(spacing))
    if not median > 0.0:
        return round(median, PERIOD_DECIMALS)       # no period (the caller says so)
    error = (PERIOD_JITTER_Z * MEDIAN_ERROR * SPREAD_PER_DEVIATION
             * float(np.median(np.abs(spacing - median))) / math.sqrt(len(spacing)))
    period = median
    if error > 0.0 and np.all(np.isfinite(spacing)):
        elapsed = np.concatenate(([0.0], np.cumsum(spacing)))
        spans = np.maximum(np.rint(spacing / median), 1.0)
        _, slope = regular = _stamp_line(elapsed, np.arange(elapsed.size, dtype=float))
        if np.any(spans > 1.0):     # else the count with lost samples is this one
            lossy = _stamp_line(elapsed, np.concatenate(([0.0], np.cumsum(spans))))
            if lossy[0] < LOSSY_FIT * regular[0]:
                slope = lossy[1]
        if slope > 0.0 and abs(slope - median) <= error:
            period = slope
    near = nearest(tabulated, period)
    off = abs(period - near)
    if off <= error and off <= PERIOD_SNAP_LIMIT * near:
        return near
    return round(period, PERIOD_DECIMALS)


def jitter_warning(jitter: float | None, period: float) -> str | None:
    """
    Say so when stamps ``period`` (s) apart jitter by more than STAMP_JITTER of it.

    The Fault Model integrates from stamp to stamp as if they were the sampling
    instants, so x_M errs by about the speed times a stamp's error: nominal flights
    of the random set (seed 7) at 0.1 s, their stamps jittered by 20-40 % of the
    period, false-alarmed in 6 of 2592 (six draws; none of 2592 at 5-15 %, with the
    reference weighting such samples out, tuned_statistic; ``scripts/losses.py
    jitterP``, docs/results.md). None below it, or before ``jitter`` (s) is known.
    """
    if jitter is None or jitter <= STAMP_JITTER * period:
        return None
    return (f'the stamps jitter by {jitter * 1e3:.3g} ms rms, {jitter / period:.0%} of the'
            f' {period:g} s sample period: if the samples are taken at regular instants, stamp'
            ' them then (INTERFACE.md); the Fault Model takes the stamps for the sampling'
            ' instants, and x_M errs by the speed times a stamp\'s error (nominal flights'
            ' jittered by 20-40 % false-alarmed)')


class NewPeriod(NamedTuple):
    """A new sample period the stamps are at (:meth:`PeriodWatch.take`)."""

    start: float        #: the stamp the new rate starts at, s
    period: float       #: s
    spacings: int       #: the spacings it was derived from


class PeriodWatch:
    """
    The latest stamp spacings against a sample period: a new period, and the jitter.

    ``period`` (s) is the one in use, derived from ``spacings`` spacings (inf for
    a period set, exact), which its own error is counted from; a new one snaps to
    the ``tabulated`` periods as :func:`derived_period` does.
    """

    def __init__(self, period: float, spacings: float = math.inf,
                 tabulated: Iterable[float] = TABULATED_PERIODS) -> None:
        self.period = period
        self._spacings_behind = spacings
        self._tabulated = tuple(tabulated)
        # The latest spacings, the stamps they start at, and spacings since the last check.
        self._window: deque[float] = deque()
        self._window_stamps: deque[float] = deque()
        self._unchecked = 0
        # The spacings (no gap) out of the window, less the period: sum, sum of squares, count.
        self._offsets, self._squares, self._spacings = 0.0, 0.0, 0
        # Spacings taken, and the window's jitter estimate, due again at that many.
        self._taken, self._early, self._early_due = 0, 0.0, 0

    @property
    def jitter(self) -> float | None:
        """
        Return the stamps' jitter, s: the standard deviation of the spacings over √2.

        Over the spacings that are no gap and have left the window (independent
        jitter σ on each stamp spreads the spacings by √2 σ; a period other than
        this one is no jitter); None before JITTER_SPACINGS of them.
        """
        n = self._spacings
        if n < JITTER_SPACINGS:
            return None
        return math.sqrt(max(self._squares / n - (self._offsets / n) ** 2, 0.0) / 2)

    @property
    def jitter_estimate(self) -> float:
        """
        Return :attr:`jitter` once known, before it the window's: 0 if it cannot tell yet.

        The window's is robust: SPREAD_PER_DEVIATION times the median absolute deviation
        of its spacings (no gap) from the period, over √2, from 10 of them on, taken
        again every PERIOD_CHECK spacings.
        """
        jitter = self.jitter
        if jitter is not None:
            return jitter
        if self._taken >= self._early_due:     # every PERIOD_CHECK spacings once found
            window = np.array(self._window)
            window = window[window <= GAP_FACTOR * self.period]
            self._early = (SPREAD_PER_DEVIATION * float(np.median(abs(window - self.period)))
                           / math.sqrt(2.0) if window.size >= 10 else 0.0)
            self._early_due = self._taken + (PERIOD_CHECK if window.size >= 10 else 1)
        return self._early

    def take(self, start: float, spacing: float) -> NewPeriod | None:
        """
        Take the spacing (s) after stamp ``start`` (s); return a new period the stamps are at.

        The spacing it pushes out of the window counts towards the jitter.
        Every PERIOD_CHECK spacings the window is checked (see PERIOD_WINDOW;
        :meth:`_new_period`).
        """
        self._window.append(round(spacing, PERIOD_DECIMALS))
        self._window_stamps.append(start)
        self._unchecked += 1
        self._taken += 1
        if len(self._window) > PERIOD_WINDOW:
            old = self._window.popleft()
            self._window_stamps.popleft()
            if old <= GAP_FACTOR * self.period:
                offset = old - self.period
                self._offsets += offset
                self._squares += offset * offset
                self._spacings += 1
        if len(self._window) == PERIOD_WINDOW and self._unchecked >= PERIOD_CHECK:
            return self._new_period()
        return None

    def _new_period(self) -> NewPeriod | None:
        """
        Return the window's sample period if it is a new one, else None.

        New: see PERIOD_WINDOW (a stamp jitter moves the median of n spacings by
        about 1.2533 s/√n, s their spread, 1.4826 times their median absolute
        deviation: :func:`derived_period`; the period's own error counts, from the
        spacings it was derived from). The new rate starts after the window's last
        spacing within PERIOD_CHANGE of the old period (leaving PERIOD_SPACINGS at
        least), and its period is that of the spacings from there (none if that is
        the old period again).
        """
        self._unchecked = 0
        window = np.array(self._window)
        median = float(np.median(window))
        distance = abs(window - median)
        deviation = float(np.median(distance))
        off = abs(median - self.period)
        error = MEDIAN_ERROR * SPREAD_PER_DEVIATION * deviation * math.sqrt(
            1.0 / window.size + 1.0 / self._spacings_behind)
        if (off <= PERIOD_CHANGE * self.period or off <= PERIOD_CHANGE_Z * error
                or deviation >= PERIOD_SPREAD * median
                or np.count_nonzero(distance <= PERIOD_CHANGE * median)
                < PERIOD_NEAR * window.size):
            return None
        old = np.flatnonzero(abs(window - self.period) <= PERIOD_CHANGE * self.period)
        first = min(int(old[-1]) + 1 if old.size else 0, window.size - PERIOD_SPACINGS)
        period = derived_period(window[first:], self._tabulated)
        # None either when the latest spacings are back at the old rate (a change told
        # too late: every tenth sample lost for 29 spacings, then none).
        if not period > 0.0 or abs(period - self.period) <= PERIOD_CHANGE * self.period:
            return None
        return NewPeriod(self._window_stamps[first], period, window.size - first)
