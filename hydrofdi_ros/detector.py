"""
The streaming disconnection detector: one object for the nodes and the offline tools.

:class:`StreamingDetector` takes one paired sample (stamp t, measured
position x, command u, Fault Model position x_M) at a time, any batch shape,
with O(1) work per sample. Around a pluggable decision statistic it does what
every method shares:

* the steady-state gate of Remark 1: the actuator is *in motion* while the
  Fault Model's speed |dx_M/dt| (from the command and the model, never from
  the measurement or a ground truth) exceeded ``motion_threshold`` within the
  last ``motion_hold`` seconds; no decision is taken otherwise, and the
  statistic is told when motion restarts (the paper's statistic resets its
  integrators then);
* confirmation: the statistic's raw alarm must hold for ``confirmation_time``
  of consecutive active samples that count (built in per preset and sample
  period, :data:`DEFAULT_CONFIRMATION_TIMES`), and the statistic must confirm
  it (both always for ``paper`` and ``residual``), before the flag d (eq. 28)
  rises;
* air data: with ``use_dynamic_pressure``, every sample comes with the dynamic
  pressure q (Pa), which the statistic is given (``dynamic_pressure(q)``, the
  tuned one scales the load by it; the others take none);
* latching: a disconnection is permanent, so the confirmed flag stays up
  until :meth:`StreamingDetector.reset`;
* gaps: a sample more than GAP_FACTOR periods after the previous one follows a
  gap, which the statistic is told of (``gap()``). The missing sample may have
  been a lost command, which the Fault Model then missed: it held the command
  before over the gap, and is off by up to the command's change across it (plus
  the recent command rate over the gap, for a reversal) times
  1 - e^{-K·(gap - period)} (7.8 mm for a lost 10 mm step at 0.1 s, 1.4 mm at
  0.01 s), an error that decays with the loop. Until that bound is below
  SETTLED_ERROR the samples settle (at most MAX_SETTLING, and none while
  settling took more than MAX_SETTLING_SHARE of the last SETTLING_MEMORY): no
  decision is taken (they neither count towards the confirmation nor break
  it), and a statistic with ``settle()`` (the tuned one) is fed
  each of them as not to be trusted (its regressors run on, it adds no
  evidence and learns nothing), one without is not fed. One lost command of
  the example roll at 0.1 s raised the flag 0.4 s later, on a connected
  surface, before the samples settled. Nothing settles when the command did not
  move across the gap (at rest), nor when the caller says the Fault Model took
  the lost samples' commands (``commands_in_gap``: a position lost, its command
  not; the node and the offline tools know it). A batch settles as one (its
  elements share their stamps, so their gaps): on the bound of the largest.
* a sample period that changes: once the latest stamp spacings are at a new
  regular rate (:class:`.sample_period.PeriodWatch`, which also measures the
  stamps' jitter), the detector starts again on their period (over a set one
  too), its settings taken again for it (a built-in one for the new period;
  one set stays, and a threshold set is said to be for another); the flag
  stays up. Kept on the old period, nominal random flights (seed 5) at 0.01 s
  turned 0.1 s at 60 s false-alarmed in 13 of 40.

Statistics (``preset``): ``paper`` (eqs. 26-27, :mod:`.paper_statistic`),
``tuned`` (:mod:`.tuned_statistic`, the default everywhere) and ``residual``
(the classical eq. 19, :mod:`.residual_baseline`). A statistic is any object
with ``update(x, u, x_m, restart) -> StatisticOutput`` built by a factory
``(actuator, config, sample_period)``; register new ones in
:data:`STATISTICS`.
"""
from __future__ import annotations

import math
import sys
from collections import deque
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np

from .fault_model import loop_gain
from .paper_statistic import PaperStatistic
from .parameters import ActuatorParameters, ParameterSpec, check_choice, validate_fields
from .residual_baseline import ResidualStatistic
from .sample_period import (GAP_FACTOR, PERIOD_SPACINGS, NewPeriod, PeriodWatch, derived_period,
                            jitter_warning, nearest)
from .statistic import DecisionStatistic
from .tuned_statistic import TunedStatistic
from .window import SlidingVariance

STATE_NAMES = ('warming_up', 'idle', 'monitoring', 'fault')
#: A missing sample is reported to the statistic only within this many such
#: spacings in a row: more in a row means the sample period is wrong, not dropouts.
MAX_GAPS_IN_ROW = 3
#: Fault Model error (m) below which the samples after a gap count again (see
#: StreamingDetector._settling_time): the smallest sensor noise of the class. An error
#: below σ, decaying with the loop, adds at most about 2 to the tuned CUSUM at 0.01 s
#: (a² / 2 per sample, a < 1, over its decay) and 0.5 at 0.1 s, against levels of 20.
SETTLED_ERROR = 20e-6
#: Longest settling after one gap, s: a safety net (the built-in actuator needs 0.6 s after
#: a lost 10 mm step at 0.1 s).
MAX_SETTLING = 2.0
#: Largest share of the last SETTLING_MEMORY seconds spent settling: beyond it a gap
#: starts no settling (counted), so that a lossy link (every third sample lost) cannot
#: keep the detector from deciding.
MAX_SETTLING_SHARE = 0.2
SETTLING_MEMORY = 10.0
#: Commands remembered for the error bound: a lost command beyond its neighbours (at a
#: reversal) moved at most as fast as the changes between the last ones.
COMMAND_MEMORY = 6
#: Relative distance from a tabulated sample period within which its built-in settings
#: count as calibrated (see untabulated_period_warning).
TABULATED_TOLERANCE = 0.01
WARMING_UP, IDLE, MONITORING, FAULT = range(4)


@dataclass(frozen=True)
class DetectorConfig:
    """
    Detector parameters (ROS parameter names).

    A threshold of 0 means unset (see :func:`resolve_threshold`).
    """

    preset: str = 'tuned'
    sample_period: float = 0.0
    threshold: float = 0.0
    tuned_threshold: float = 0.0
    paper_threshold: float = 0.0
    residual_threshold: float = 0.0
    confirmation_time: float = -1.0
    motion_threshold: float = 2e-4
    motion_hold: float = 2.0
    prefilter_order: int = 50
    window: float = 2.0
    noise_std: float = 0.0
    noise_memory: float = 10.0
    reference_delay: float = 3.0
    reference_memory: float = 60.0
    load_significance: float = 15.0
    reference_min: float = 9.0
    tracking_threshold: float = -1.0
    confirmation_margin: float = -1.0
    use_dynamic_pressure: bool = False

    def __post_init__(self) -> None:
        check_choice('preset', self.preset, PRESETS)
        validate_fields(self, DETECTOR_PARAMETER_SPECS, integers=('prefilter_order',),
                        booleans=DETECTOR_BOOLEANS)

    def to_mapping(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'DetectorConfig':
        """Build from a mapping (unknown keys ignored); preset defaults fill the rest."""
        names = {f.name for f in fields(cls)}
        given = {k: v for k, v in values.items() if k in names}
        preset = given.get('preset', cls.preset)
        return cls(**{**detector_defaults(preset), **given})


DETECTOR_PARAMETER_SPECS: dict[str, ParameterSpec] = {
    'sample_period': ParameterSpec(0.0, 10.0, 'sample period, s (0: from the stamps; stamps'
                                   ' at a new rate override it)'),
    'threshold': ParameterSpec(0.0, 1e12, 'decision threshold of the active preset (0: the'
                               ' preset\'s own threshold below)'),
    'tuned_threshold': ParameterSpec(0.0, 1e12, 'CUSUM level h of the tuned preset (0: built-in'
                                     ' calibration)'),
    'paper_threshold': ParameterSpec(0.0, 1e12, 'th of eq. (28) for the paper preset, J^2 (0:'
                                     ' built-in Remark 2 calibration)'),
    'residual_threshold': ParameterSpec(0.0, 1e12, 'th of the classical residual, m (0:'
                                        ' built-in calibration)'),
    'confirmation_time': ParameterSpec(-1.0, 60.0, 'time the raw alarm must hold, s (-1:'
                                       ' built-in for the preset and sample period)'),
    'motion_threshold': ParameterSpec(0.0, 1.0, 'Fault Model speed that counts as motion, m/s'),
    'motion_hold': ParameterSpec(0.0, 600.0, 'time motion keeps the detector active, s'),
    'prefilter_order': ParameterSpec(0, 10000, 'order of the moving-average FIR prefilter'),
    'window': ParameterSpec(1e-3, 600.0, 'window T of eqs. (26)-(27), s'),
    'noise_std': ParameterSpec(0.0, 1.0, 'sensor noise std, m (0: estimated online)'),
    'noise_memory': ParameterSpec(0.1, 1e5, 'memory of the online noise estimate, s'),
    'reference_delay': ParameterSpec(0.0, 600.0,
                                     'age of the data the load reference is made of, s'),
    'reference_memory': ParameterSpec(1.0, 1e5, 'memory of the load reference, s'),
    'load_significance': ParameterSpec(0.0, 1e9, 'chi-square the load reference needs to be used'),
    'reference_min': ParameterSpec(0.0, 1e5, 'data the load reference needs to be used'
                                   ' (seconds, weighted by the reference memory)'),
    'tracking_threshold': ParameterSpec(-1.0, 1.0, 'tracking error |u - x_M| below which a'
                                        ' sample adds no evidence but in a slow stroke (tuned),'
                                        ' m (-1: built-in for the sample period)'),
    'confirmation_margin': ParameterSpec(-1.0, 100.0, 'multiple of the level S must reach to'
                                         ' confirm a raw alarm (tuned; -1: built-in for the'
                                         ' sample period)'),
    'use_dynamic_pressure': ParameterSpec(0, 1, 'take the dynamic pressure (air data) with'
                                          ' every sample: the load is scaled by it (tuned)'),
}

#: The detector parameters that are true or false (the others are numbers).
DETECTOR_BOOLEANS = ('use_dynamic_pressure',)

#: Preset defaults (the paper's filter and window for ``paper`` and ``residual``).
PRESET_DEFAULTS: dict[str, dict[str, Any]] = {
    'paper': {'prefilter_order': 50, 'window': 2.0},
    'residual': {'prefilter_order': 50},
    'tuned': {},
}
#: Calibrated thresholds per preset and sample period (s), from
#: `hydrofdi calibrate --simulate` (calibration.calibrate_simulated, our plant,
#: docs/detector.md). An unset (0) threshold takes the entry of the nearest sample period.
DEFAULT_THRESHOLDS: dict[str, dict[float, float]] = {
    'paper': {0.1: 2.54e-6, 0.01: 1.96e-5},
    'residual': {0.1: 2.64e-6, 0.01: 2.79e-6},
    'tuned': {0.1: 19.7, 0.01: 22.0},
}


#: Built-in ``confirmation_time`` per preset and sample period (s), s. At 0.01 s the tuned
#: statistic crosses its level before a fault on ten of eleven plants' paper grids, for up
#: to 0.26 s (bursts of model error in the fast strokes of large high-load rolls): 0.5 s
#: leaves about twice that, where 0.3 s left 0.05 s of margin (docs/detector.md). At 0.1 s the
#: tuned statistic stays below its level, and the other presets keep 0.3 s everywhere.
DEFAULT_CONFIRMATION_TIMES: dict[str, dict[float, float]] = {
    'paper': {0.1: 0.3, 0.01: 0.3},
    'residual': {0.1: 0.3, 0.01: 0.3},
    'tuned': {0.1: 0.3, 0.01: 0.5},
}

#: Built-in ``confirmation_margin`` per sample period (s) of the tuned preset: a raw alarm
#: confirms only with S at least this many times the level, since time above the level is
#: no evidence where S does not move. A sample the test leaves out (near rest, unseen
#: motion) leaves S as it is, so a burst of model error that stops just above the level
#: stays there through a rest (random seed 41, condition 67: 1.08 times the level, frozen
#: for 1.7 s); and a misfit can hold S just above the level for longer than the confirmation
#: (P10 on random seed 61, condition 247: 1.03-1.09 times it for 0.53 s). Both at 0.01 s,
#: both false alarms without the margin, which was chosen with them in view; at 0.1 s the
#: statistic stays below its level before a fault, and 1.25 there cost 4 of 39 detections
#: within 10 s at 5 <= SNR < 10 on the paper grid (docs/detector.md). A sample the test
#: leaves out counts towards the confirmation time only with S at the margin (the
#: statistic's ``counts``): random seed 137, condition 260, held S at 1.19 times the level
#: through 1.3 s of rest, then met the margin for three samples (a false alarm). What 1.0
#: at 0.01 s would buy, and the false alarms it would add: docs/detector.md (known limits).
DEFAULT_CONFIRMATION_MARGINS: dict[float, float] = {0.1: 1.0, 0.01: 1.25}

#: Built-in ``tracking_threshold`` per sample period (s), m. A near-rest stretch where the
#: signature model misfits gives ten times the spurious evidence per second at 0.01 s as at
#: 0.1 s: on plants the detector was not tuned to, it false-alarmed at 0.01 s without the
#: exclusion (5 of 1800 runs) and never at 0.1 s (0 of 1944 grid runs on the same plants).
#: 0.1 mm until the constant regressor counted as load; 0.05 mm since (docs/detector.md); a sample
#: near rest in a slow stroke is tested (tuned_statistic.STILL_COMMAND).
DEFAULT_TRACKING_THRESHOLDS: dict[float, float] = {0.1: 0.0, 0.01: 5e-5}


def nearest_period(table: Mapping[float, float], sample_period: float) -> float:
    """Return the entry of ``table`` (keyed by sample period) nearest to ``sample_period``."""
    return table[nearest(table, sample_period)]


def untabulated_period_warning(config: DetectorConfig, sample_period: float) -> str | None:
    """
    Say so when ``config`` takes the built-in threshold of another sample period.

    Thresholds are calibrated at 0.1 and 0.01 s; at another period (beyond
    TABULATED_TOLERANCE) the nearest one's is used, which no nominal flight at that
    period has checked (the other built-in settings are taken from it too, as
    design choices). None when the period is tabulated or the threshold is given.
    """
    near = nearest(DEFAULT_THRESHOLDS[config.preset], sample_period)
    # Exactly 1 % off counts as tabulated (0.101 - 0.1 is 0.0010000000000000009 in floats).
    if (abs(sample_period - near) <= TABULATED_TOLERANCE * near * (1.0 + 1e-9)
            or max(config.threshold, getattr(config, f'{config.preset}_threshold')) > 0.0):
        return None
    return (f'no built-in {config.preset} threshold for a sample period of {sample_period:g} s:'
            f' that of {near:g} s is used, unchecked at {sample_period:g} s; calibrate for'
            ' it (hydrofdi calibrate) and run with that file')


def stamp_jitter_warning(detector: 'StreamingDetector') -> str | None:
    """Say so when the detector's stamps jitter by more than STAMP_JITTER of its period."""
    return jitter_warning(detector.stamp_jitter, detector.sample_period)


def period_change_warning(detector: 'StreamingDetector', first: bool = False,
                          origin: float = 0.0) -> str | None:
    """
    Say so when the stamps' spacing moved off the detector's period (latest or first change).

    ``origin`` (s) is added to the detector's stamps for the stamp said (the node feeds
    seconds since its first sample, and says the stamp in epoch seconds).
    """
    change = detector.first_period_change if first else detector.period_change
    if change is None:
        return None
    start, before, after, number = change
    config = detector.config
    source = (('set' if config.sample_period else 'taken from the first stamps') if number == 1
              else 'taken from the stamps')
    # A threshold set is for the period set, or else the first one the detector took.
    meant = config.sample_period or detector.first_period_change[1]
    threshold_set = any(v > 0.0 for v in (config.threshold,
                                          getattr(config, f'{config.preset}_threshold')))
    return (f'the detector ran at a sample period of {before:g} s ({source}), but the stamps'
            f' are {after:g} s apart from about {start - detector.first_stamp:.1f} s after'
            f' the first sample (stamp {start + origin:.1f} s): the sample period changes,'
            f' and the detector starts again at {after:g} s (change {number}): split the bag,'
            ' or check the rig\'s sample rate'
            + ('; the threshold set was for another period'
               if threshold_set and abs(after - meant) > TABULATED_TOLERANCE * meant else ''))


def default_threshold(preset: str, sample_period: float) -> float:
    """Return the calibrated threshold of ``preset`` for the nearest tabulated sample period."""
    return nearest_period(DEFAULT_THRESHOLDS[preset], sample_period)


def resolve_threshold(config: DetectorConfig, sample_period: float) -> float:
    """
    Return the threshold in use.

    ``threshold`` if set (> 0), else ``<preset>_threshold`` if set, else the built-in default.
    """
    for value in (config.threshold, getattr(config, f'{config.preset}_threshold')):
        if value > 0.0:
            return value
    return default_threshold(config.preset, sample_period)


def detector_defaults(preset: str = 'tuned') -> dict[str, Any]:
    """Every detector parameter's default for ``preset``."""
    check_choice('preset', preset, PRESETS)
    base = {f.name: f.default for f in fields(DetectorConfig)}
    return {**base, **PRESET_DEFAULTS[preset], 'preset': preset}


class DetectorOutput(NamedTuple):
    """One sample's outputs (arrays of the batch shape, numpy scalars for a single actuator)."""

    energy_difference: np.ndarray  #: ΔE_S (eq. 26), J
    residual: np.ndarray  #: the preset's decision statistic (eq. 27's r for ``paper``)
    fault: np.ndarray
    state: np.ndarray  #: index into STATE_NAMES
    level: np.ndarray  #: the level the residual is compared with (NaN while warming up)
    #: r = Var(|ΔE_S|) over the last ``window`` (eq. 27) of every preset's ΔE_S, reset as
    #: the paper's where motion restarts: INTERFACE.md's ``detector/residual``
    energy_variance: np.ndarray


#: The state code at index 4·latched + 2·ready + active.
_STATE_CODES = np.array([FAULT if latched else (MONITORING if active else IDLE) if ready
                        else WARMING_UP
                        for latched in (0, 1) for ready in (0, 1) for active in (0, 1)])
#: numpy integers: with numpy bools, index arithmetic stays on numpy's fast scalar path.
_FOUR, _TWO = np.int64(4), np.int64(2)
#: Seconds since motion before any: finite, so that multiplying by False gives 0.
_NEVER = sys.float_info.max


def _floats(value: Any) -> np.ndarray:
    """Return ``value`` as float64: an array, or a numpy scalar for a scalar (fast arithmetic)."""
    return np.asarray(value, dtype=float)[()]


class PeriodError(ValueError):
    """The stamps held while warming up give no sample period (see StreamingDetector.update)."""


def _larger(a: float | None, b: float | None) -> float | None:
    """Return the larger of two measurements, either of which may be missing (None)."""
    return b if a is None else a if b is None else max(a, b)


class StreamingDetector:
    """Gate + statistic + confirmation + latch, sample by sample (see module doc)."""

    def __init__(self, actuator: ActuatorParameters, config: DetectorConfig | None = None) -> None:
        self.actuator = actuator
        self.config = config or DetectorConfig()
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new flight, or the clock jumped backwards)."""
        self._period = self.config.sample_period or None
        # The spacings the period was derived from (a set one: none, exact).
        self._period_spacings = math.inf
        #: Samples that settled after a gap, and gaps that started no settling (see
        #: MAX_SETTLING_SHARE): for the node's diagnostics.
        self.settling_samples = 0
        self.unsettled_gaps = 0
        #: Samples in motion (Remark 1's gate open: the Fault Model faster than
        #: motion_threshold, or within motion_hold of it), per element of a batch.
        self.moving_samples: Any = 0
        #: (stamp it starts at, s; the period before, s; the new one, s; its number) of
        #: the latest change of the sample period (_period_changed), or None; the same of
        #: the first; and how many.
        self.period_change: tuple[float, float, float, int] | None = None
        self.first_period_change: tuple[float, float, float, int] | None = None
        self.period_changes = 0
        #: The stamp of the first sample taken (s), or None: the warnings say times from it,
        #: so that the node (epoch stamps) and a bag (seconds into it) say the same.
        self.first_stamp: float | None = None
        #: The periods (s) the detector ran at before the current one, each with the
        #: largest stamp jitter (s) measured at it (None if never): for the offline warnings.
        self.earlier_periods: dict[float, float | None] = {}
        self._warm_up()

    def _warm_up(self) -> None:
        """Warm up from the next sample: the period, if not known, and the statistic."""
        self._stat: DecisionStatistic | None = None
        self._first: list[tuple] = []
        self._watch: PeriodWatch | None = None

    @property
    def sample_period(self) -> float | None:
        return self._period

    @property
    def jitter_by_period(self) -> dict[float, float | None]:
        """Return every period run at (the current one last), with its largest stamp jitter."""
        periods = dict(self.earlier_periods)
        if self._period is not None:
            periods[self._period] = _larger(periods.pop(self._period, None), self.stamp_jitter)
        return periods

    @property
    def stamp_jitter(self) -> float | None:
        """Return the stamps' jitter at the current period (s; :attr:`PeriodWatch.jitter`)."""
        return None if self._watch is None else self._watch.jitter

    def _start(self, x: np.ndarray) -> None:
        c, ts = self.config, self._period
        built_in = {'tracking_threshold': DEFAULT_TRACKING_THRESHOLDS,
                    'confirmation_time': DEFAULT_CONFIRMATION_TIMES[c.preset],
                    'confirmation_margin': DEFAULT_CONFIRMATION_MARGINS}
        # A negative value selects the built-in one of the nearest tabulated period.
        c = replace(c, threshold=resolve_threshold(c, ts), **{
            name: value if (value := getattr(c, name)) >= 0.0 else nearest_period(table, ts)
            for name, table in built_in.items()})
        self.threshold, self.confirmation_time = c.threshold, c.confirmation_time
        self._stat = STATISTICS[c.preset](self.actuator, c, ts)
        # The paper's own statistic is eq. 27's r: not computed twice.
        self._energy_variance = (None if c.preset == 'paper'
                                 else SlidingVariance(max(1, int(round(c.window / ts)))))
        self._watch = PeriodWatch(ts, self._period_spacings, DEFAULT_THRESHOLDS[c.preset])
        shape = np.shape(x)
        self._xm_prev: np.ndarray | None = None
        self._since_motion = np.full(shape, _NEVER)[()]
        self._active = np.zeros(shape, dtype=bool)[()]
        self._count = np.zeros(shape, dtype=int)[()]
        self._latched = np.zeros(shape, dtype=bool)[()]
        self._n_confirm = max(1, int(round(c.confirmation_time / ts)))
        self._motion_step = c.motion_threshold * ts
        self._motion_hold = c.motion_hold
        self._t_prev: float | None = None
        self._gaps_in_row = 0
        self._settle_left = 0
        self._settle_share = 0.0
        self._share_alpha = min(1.0, ts / SETTLING_MEMORY)
        self._commands: deque = deque(maxlen=COMMAND_MEMORY)
        self._gap_pending = False
        self._last: DetectorOutput | None = None
        self._on_gap = getattr(self._stat, 'gap', None)
        self._on_jitter = getattr(self._stat, 'take_stamp_jitter', None)
        self._on_settle = getattr(self._stat, 'settle', None)
        self._on_air = getattr(self._stat, 'dynamic_pressure', None)

    def update(self, t: float, x: Any, u: Any, x_m: Any,
               dynamic_pressure: Any = None, commands_in_gap: int = 0) -> DetectorOutput:
        """
        Take the paired sample of stamp ``t`` (s) and return the outputs at ``t``.

        Without a configured ``sample_period``, the first PERIOD_SPACINGS + 1
        samples are held (warming up) and the period is the median of their
        spacings, which one early or late stamp does not skew, refined by the
        stamps' slope, or the tabulated one it is within jitter of
        (:func:`.sample_period.derived_period`); stamps that
        give none raise :class:`PeriodError`, and the next sample starts warming
        up again. Stamps at a new regular rate start it again on their period
        (:class:`.sample_period.PeriodWatch`), the flag kept up.
        ``dynamic_pressure`` (Pa, at least 0) is needed with
        ``use_dynamic_pressure`` and ignored without. ``commands_in_gap``: how many
        commands the Fault Model took after the previous sample and before this one
        (samples lost, but not their commands): when they fill a gap, x_M is exact
        across it and nothing settles.
        """
        x, u, x_m = _floats(x), _floats(u), _floats(x_m)
        q = None
        if self.config.use_dynamic_pressure:
            if dynamic_pressure is None:
                raise ValueError('use_dynamic_pressure is set: every sample needs its'
                                 ' dynamic pressure')
            q = _floats(dynamic_pressure)
            if not np.all(np.isfinite(q) & (q >= 0.0)):
                raise ValueError(f'dynamic pressure must be finite and at least 0 Pa, got {q}')
        if self.first_stamp is None:
            self.first_stamp = t
        if self._stat is not None:
            return self._step(t, x, u, x_m, q, commands_in_gap)
        self._first.append((t, x, u, x_m, q, commands_in_gap))
        if self._period is None:
            if len(self._first) <= PERIOD_SPACINGS:
                return self._idle_output(x)
            spacing = np.diff([sample[0] for sample in self._first])
            period = derived_period(spacing, DEFAULT_THRESHOLDS[self.config.preset])
            if not (np.all(spacing > 0.0) and period > 0.0):
                self._first = []        # warm up again from the next sample
                raise PeriodError('stamps must increase, at least 1 µs apart in the median, to'
                                  ' derive the sample period; the samples held are dropped')
            self._period, self._period_spacings = period, PERIOD_SPACINGS
        self._start(x)
        for sample in self._first:
            out = self._step(*sample)
        self._first = []
        return out

    def _idle_output(self, x: np.ndarray) -> DetectorOutput:
        zero = np.zeros(np.shape(x))
        return DetectorOutput(zero, zero, np.zeros(np.shape(x), dtype=bool),
                              np.full(np.shape(x), WARMING_UP), np.full(np.shape(x), np.nan),
                              zero)

    def _settling_time(self, u: np.ndarray, x_m: np.ndarray, spacing: float) -> float:
        """
        Seconds after a gap of ``spacing`` until the Fault Model is within SETTLED_ERROR.

        Bound of its error from the commands lost in the gap, each within the command
        after the gap plus the recent command rate r over the lost time τ (a reversal):
        E = (|Δu| + r τ) (1 - e^{-K₀ τ}), τ = spacing - period (K₀ the small-error loop
        gain, the fastest). Two Fault Model trajectories approach each other at
        dv/de = K(e)³ / K₀² (eq. 18), e at most reach = |u - x_M| + E, after staying
        saturated for t_sat = (reach - e_sat) / v_sat at most:
        t = t_sat + ln(E / SETTLED_ERROR) / (K(min(reach, e_sat))³ / K₀²), at most
        MAX_SETTLING.
        """
        a = self.actuator
        k0 = a.loop_gain
        lost = max(spacing - self._period, 0.0)
        recent = np.array(self._commands)
        rate = float(np.max(abs(np.diff(recent, axis=0)), initial=0.0)) / self._period
        error = (float(np.max(abs(u - recent[-1]))) + rate * lost) * -math.expm1(-k0 * lost)
        if not error > SETTLED_ERROR:
            return 0.0
        # The true Fault Model may be up to ``error`` further out than this one.
        reach = float(np.max(abs(u - x_m))) + error
        saturated = max(reach - a.saturation_error, 0.0)
        slowest = float(loop_gain(a, min(reach, a.saturation_error))) ** 3 / k0 ** 2
        return min(saturated / a.saturation_speed + math.log(error / SETTLED_ERROR) / slowest,
                   MAX_SETTLING)

    def _new_period(self, change: NewPeriod) -> None:
        """Record a change of the sample period (the watch's), and warm up on the new one."""
        self.period_changes += 1
        self.period_change = (change.start, self._period, change.period, self.period_changes)
        self.first_period_change = self.first_period_change or self.period_change
        self.earlier_periods[self._period] = _larger(self.earlier_periods.get(self._period),
                                                     self.stamp_jitter)
        self._warm_up()
        self._period, self._period_spacings = change.period, change.spacings

    def _step(self, t: float, x: np.ndarray, u: np.ndarray, x_m: np.ndarray,
              q: np.ndarray | None, commands_in_gap: int) -> DetectorOutput:
        # A missing sample (a dropout, a rejected message, a lost command): the statistic is
        # told, so that it does not differentiate across the gap, and the samples settle
        # unless the Fault Model took every lost sample's command.
        if self._t_prev is not None:
            spacing = t - self._t_prev
            gap = spacing > GAP_FACTOR * self._period
            change = self._watch.take(self._t_prev, spacing)
            if self._on_jitter is not None:
                self._on_jitter(self._watch.jitter_estimate)
            if change is not None:
                # Start again on the stamps' period, the flag kept: this sample is the first.
                latched = self._latched
                self._new_period(change)
                self._start(x)
                self._latched = latched
                return self._step(t, x, u, x_m, q, commands_in_gap)
            self._gaps_in_row = self._gaps_in_row + 1 if gap else 0
            if gap and self._gaps_in_row <= MAX_GAPS_IN_ROW:
                lost = round(spacing / self._period) - 1
                settle = (self._settling_time(u, x_m, spacing) if commands_in_gap < lost
                          else 0.0)
                if settle > 0.0 and self._settle_share > MAX_SETTLING_SHARE:
                    self.unsettled_gaps += 1
                elif settle > 0.0:
                    # In samples, so that the node (epoch stamps) and offline tools agree.
                    self._settle_left = max(self._settle_left,
                                            math.ceil(settle / self._period - 1e-9))
                self._gap_pending = True
        self._t_prev = t
        self._commands.append(u)
        # Selections by multiplying with booleans: exact, and cheap on numpy scalars (np.where
        # and Python-int arithmetic on numpy bools cost ~0.5-1 µs each on them).
        if self._xm_prev is not None:
            moving = abs(x_m - self._xm_prev) > self._motion_step
            self._since_motion = (self._since_motion + self._period) * np.logical_not(moving)
        self._xm_prev = x_m
        active = self._since_motion <= self._motion_hold
        self.moving_samples = self.moving_samples + active
        settling = self._settle_left > 0
        self._settle_share += self._share_alpha * (settling - self._settle_share)
        if settling:
            self._settle_left -= 1
            self.settling_samples += 1
            if self._on_settle is None:
                # A statistic that cannot settle is not fed: told of the gap when it resumes.
                return self._last._replace(state=_STATE_CODES[_FOUR * self._latched + active])
        if self._gap_pending and self._on_gap is not None:
            self._on_gap()
        self._gap_pending = False
        restart = active & np.logical_not(self._active)
        self._active = active
        if q is not None and self._on_air is not None:
            self._on_air(q)
        if settling:
            self._on_settle()
        out = self._stat.update(x, u, x_m, restart)
        if self._energy_variance is None:
            variance = out.residual
        else:
            self._energy_variance.reset(restart)
            variance = self._energy_variance.update(np.abs(out.energy_difference))
        # A settling sample neither counts towards the confirmation nor breaks it.
        if not settling:
            self._count = (self._count + out.counts) * (active & out.ready & out.alarm)
            # A new object each sample (never updated in place), so outputs need no copy.
            self._latched = self._latched | ((self._count >= self._n_confirm) & out.confirms)
        ready = out.ready & (not settling)
        state = _STATE_CODES[_FOUR * self._latched + _TWO * ready + active]
        self._last = DetectorOutput(out.energy_difference, out.residual, self._latched, state,
                                    out.level, variance)
        return self._last


def run_detector(detector: StreamingDetector, t: np.ndarray, x: np.ndarray, u: np.ndarray,
                 x_m: np.ndarray, dynamic_pressure: np.ndarray | None = None,
                 commands_in_gap: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """
    Run the detector in batch form: feed arrays (..., n) sample by sample.

    ``dynamic_pressure`` (Pa, the shape of x) is the air data, used with the
    detector's ``use_dynamic_pressure``. ``commands_in_gap`` (n integers) counts
    the commands the Fault Model took before each sample since the one before it
    (see :meth:`StreamingDetector.update`). Return the outputs stacked on the last axis.
    """
    signals = (x, u, x_m) if dynamic_pressure is None else (x, u, x_m, dynamic_pressure)
    # Iterating over the sample axis gives numpy scalars for 1-D input, views otherwise.
    columns = (np.moveaxis(np.asarray(v), -1, 0) for v in signals)
    t = np.asarray(t, dtype=float).tolist()
    taken = ([0] * len(t) if commands_in_gap is None
             else np.asarray(commands_in_gap, dtype=int).tolist())
    outs = [detector.update(tk, *sample, commands_in_gap=nk)
            for tk, nk, *sample in zip(t, taken, *columns, strict=True)]
    if not outs:
        raise ValueError('run_detector needs at least one sample')
    return {name: np.ascontiguousarray(np.moveaxis(np.array(column), 0, -1))
            for name, column in zip(DetectorOutput._fields, zip(*outs))}


def make_detector(actuator: ActuatorParameters, preset: str = 'tuned',
                  sample_period: float | None = None, **params: Any) -> StreamingDetector:
    """
    Build a detector with ``preset``'s defaults, overridden by ``params``.

    ``params`` has the ROS parameter names.
    """
    values = {**detector_defaults(preset), **params, 'preset': preset}
    if sample_period is not None:
        values['sample_period'] = sample_period
    return StreamingDetector(actuator, DetectorConfig.from_mapping(values))


#: Decision statistics by preset name: factories ``(actuator, config, sample_period)``.
STATISTICS: dict[str, Callable[..., DecisionStatistic]] = {
    'tuned': TunedStatistic, 'paper': PaperStatistic, 'residual': ResidualStatistic}
PRESETS = tuple(STATISTICS)
