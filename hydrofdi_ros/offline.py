"""
Offline evaluation and calibration of the detector on recorded bags.

A bag is replayed through the very objects the nodes run: the Fault Model
(:class:`FaultModel`, driven by the command samples at their stamps) and the
streaming detector (:func:`make_detector` with the parameter file's settings;
its sample period comes from the stamps unless the file sets it). Scoring
follows :mod:`.evaluation`: with ground truth (``plant/disconnected``), the
fault time is the first true message; a flag before it, or in a bag whose
truth never turns true, is a false alarm. Times are seconds on the bag clock
from the first sample fed, as the detector node counts them.

When the bag holds the online detector's decisions, its messages are matched
to the samples the node fed (position, command and Fault Model all present),
one message per sample in log-time order, and compared with the offline
decision. They are read from ``detector/decisions`` (an extension of
INTERFACE.md v1: keep-all, so a recorder gets every decision) when the bag
has it, else from ``detector/fault`` (the latched depth-1 state of v1: a
recorder that lagged may have missed decisions, which shows as fewer
messages than fed samples, and shifts the match of those after the miss);
:attr:`OnlineAgreement.topic` says which.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .bag_reader import DECISIONS, BagError, FlightRecord, read_flight
from .bag_storage import MCAP
from .calibration import Flight, PeriodChangeError, calibrate_simulated, calibrate_threshold
from .detector import (PRESETS, PeriodError, StreamingDetector, period_change_warning,
                       run_detector, untabulated_period_warning)
from .evaluation import RunScore, first_alarm, summarise
from .fault_model import FaultModel
from .params_file import ToolParameters
from .plant import PlantParameters
from .sample_period import PERIOD_SPACINGS, derived_period, jitter_warning

#: Samples per detector call, so that a long bag reports progress.
CHUNK = 20_000
#: Relative difference of the file's sample period from the stamps' that is warned about.
PERIOD_TOLERANCE = 0.01
#: x and x_M further apart in time than this (s), fitted over the flight's motion, are warned
#: about: commands stamped apart from the positions they drove. Nominal flights of seeds 7 and
#: 11 on our plant and P10-P12 fit at most 23 ms (the loop's lag and the load's signature); a
#: command stamped one sample late at 0.1 s, 77-112 ms.
STAMP_OFFSET = 0.06
#: Speed of x_M (m/s) above which a sample enters that fit, and the fit's significance (its
#: delay over its standard error) below which it says nothing.
STAMP_OFFSET_SPEED = 1e-3
STAMP_OFFSET_Z = 10.0
#: A stop of the paired samples longer than this (s) is warned about: a recorder paused, a
#: link lost, or two recordings in one bag (files that do not overlap, _check_splits).
LONG_GAP = 5.0

Progress = Callable[[int, int], None]


def is_bag(path: Path) -> bool:
    """
    Tell whether ``path`` is a bag.

    That is, a rosbag2 directory (it holds ``metadata.yaml`` or MCAP files: a killed
    recorder's bag) or a single MCAP file.
    """
    if path.is_file():
        return path.suffix == MCAP
    return path.is_dir() and ((path / 'metadata.yaml').exists() or any(path.glob('*' + MCAP)))


def find_bags(paths: Iterable[Path | str]) -> list[Path]:
    """Each path if it is a bag, else the bags directly inside it (sorted by name)."""
    bags: list[Path] = []
    for path in map(Path, paths):
        if is_bag(path):
            bags.append(path)
            continue
        if not path.is_dir():
            what = 'not a bag' if path.exists() else 'no such bag'
            raise BagError(f'{path}: {what} (a rosbag2 directory or an {MCAP} file)')
        inside = sorted(p for p in path.iterdir() if is_bag(p))
        if not inside:
            raise BagError(f'{path}: neither a bag nor a folder of bags')
        bags.extend(inside)
    return bags


def fault_model_positions(flight: FlightRecord, params: ToolParameters) -> np.ndarray:
    """
    Return x_M at each paired sample.

    As the Fault Model node computes it: driven by every command sample at
    its stamp, paired with a position or not (a missing position sample must
    not change the command the model follows).
    """
    model = FaultModel(params.actuator)
    every = np.array([model.update(u, t) for u, t in
                      zip(flight.commands.tolist(), flight.commands_t.tolist())], dtype=float)
    # commands_t ascends; each paired stamp is one of them.
    return every[np.searchsorted(flight.commands_t, flight.t)]


@dataclass
class FlightRun:
    """The Fault Model and detector outputs of one flight, and the detector's settings."""

    x_m: np.ndarray
    outputs: dict[str, np.ndarray]
    threshold: float | None
    confirmation_time: float | None
    sample_period: float | None
    motion_threshold: float
    """The detector's ``motion_threshold`` (m/s): below it, no decision (Remark 1)."""
    moving_samples: int
    """The samples the detector took to be in motion (its gate open)."""
    untabulated: tuple[str, ...] = ()
    """The warnings that the built-in threshold of another sample period is used, one per
    such period the detector ran at (:func:`.detector.untabulated_period_warning`)."""
    jitter: tuple[str, ...] = ()
    """The warnings that the stamps jitter, one per period the detector ran at with stamps
    that jitter (:func:`.sample_period.jitter_warning`)."""
    period_changes: tuple[str, ...] = ()
    """The warnings that the sample period changes: at the first change, and at the latest
    if it changed more than once (:func:`.detector.period_change_warning`)."""


def run_flight(flight: FlightRecord, params: ToolParameters,
               progress: Progress | None = None) -> FlightRun:
    """Run the Fault Model and the streaming detector over ``flight``, sample by sample."""
    x_m = fault_model_positions(flight, params)
    taken = flight.commands_in_gap
    detector = params.make_detector()
    air = detector.config.use_dynamic_pressure
    if air and flight.dynamic_pressure is None:
        raise BagError(f'{flight.name}: use_dynamic_pressure is set but the bag has no air data')
    n = len(flight.t)
    chunks = []
    for start in range(0, n, CHUNK):
        part = slice(start, start + CHUNK)
        try:
            chunks.append(run_detector(detector, flight.t[part], flight.position[part],
                                       flight.command[part], x_m[part],
                                       flight.dynamic_pressure[part] if air else None,
                                       taken[part]))
        except PeriodError as error:
            raise BagError(f'{flight.name}: {error}') from None
        if progress:
            progress(min(start + CHUNK, n), n)
    outputs = {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}
    # Resolved when the detector starts, so unset on a flight too short to start it.
    period = detector.sample_period
    periods, config = detector.jitter_by_period, detector.config
    return FlightRun(x_m, outputs, getattr(detector, 'threshold', None),
                     getattr(detector, 'confirmation_time', None), period,
                     config.motion_threshold, int(detector.moving_samples),
                     _said(untabulated_period_warning(config, p) for p in periods),
                     _said(jitter_warning(j, p) for p, j in periods.items()),
                     _period_change_warnings(detector))


def _said(warnings: Iterable[str | None]) -> tuple[str, ...]:
    return tuple(w for w in warnings if w)


def _period_change_warnings(detector: StreamingDetector) -> tuple[str, ...]:
    """Warn of the first change of the sample period, and of the latest if there were more."""
    changes = detector.period_changes
    return tuple(period_change_warning(detector, first) for first in (True, False)[:changes])


@dataclass
class OnlineAgreement:
    """The recorded online flags against the offline decisions of the same samples."""

    compared: int
    fraction: float
    first_disagreement_time: float | None
    messages: int
    fed_samples: int
    topic: str
    """Relative name of the topic the online flags came from: ``detector/decisions``,
    or ``detector/fault`` in a bag without it."""

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))


def online_agreement(flight: FlightRecord, fault: np.ndarray) -> OnlineAgreement | None:
    """
    Compare the recorded online decisions with ``fault``.

    Those of ``flight.online_topic`` (``detector/decisions``, else ``detector/fault``):
    one message per fed sample, in log order. ``detector/decisions`` is keep-all but
    volatile: fewer messages than fed samples lost their first ones (a recorder that
    subscribed late) or their last ones (a recorder stopped or killed: a bag cut short
    keeps samples whose decisions came after its end), whichever puts the first
    decision's log time nearer its sample's feeding (``flight.fed_t``).
    """
    if flight.online_fault is None:
        return None
    fed = (np.arange(len(flight.t)) if flight.fault_model_position is None
           else np.flatnonzero(np.isfinite(flight.fault_model_position)))
    fed_count = len(fed)
    n = min(fed_count, len(flight.online_fault))
    first = 0       # detector/fault: any of them lost, matched from the first
    if flight.online_topic == DECISIONS and 0 < n < fed_count:
        # Lost first (a late subscriber) or last (cut short): whose sample was fed nearer
        # the first decision's log time (log times tie on a coarse clock, so no other).
        first = min((0, fed_count - n), key=lambda k: abs(
            flight.online_fault_t[0] - flight.fed_t[fed[k]]))
    fed = fed[first:first + n]
    same = flight.online_fault[:n] == fault[fed]
    differ = np.flatnonzero(~same)
    return OnlineAgreement(
        compared=n, fraction=float(same.mean()) if n else math.nan,
        first_disagreement_time=float(flight.t[fed[differ[0]]]) if differ.size else None,
        messages=len(flight.online_fault), fed_samples=fed_count, topic=flight.online_topic)


def _agreement_warnings(flight: FlightRecord, online: OnlineAgreement | None) -> list[str]:
    """Warn when the recorded decisions are not one per fed sample, as the agreement takes."""
    if online is None:
        return []
    many = online.messages > online.fed_samples
    few = online.topic != DECISIONS and 2 * online.messages < online.fed_samples
    if not (many or few):
        return []
    why = ('messages recorded twice, or samples the online detector was fed and the offline'
           ' run is not (warned about above)' if many else 'published on change only?')
    return [f'{flight.name}: {online.messages} {online.topic} messages for {online.fed_samples}'
            f' fed samples ({why}): matched message by message, the online agreement does not'
            ' say whether the decisions agree']


@dataclass
class BagEvaluation:
    """The offline outcome of one bag."""

    path: Path
    flight: FlightRecord
    run: FlightRun
    score: RunScore
    preset: str
    online: OnlineAgreement | None
    warnings: list[str] = field(default_factory=list)
    decided: bool = True
    """Whether the detector could decide: it took a sample period and the Fault Model
    moved (else no decision was possible, and the bag is not scored)."""

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON record (INTERFACE of ``hydrofdi evaluate --json``)."""
        s, f = self.score, self.flight
        flagged = s.first_alarm_time is not None
        known = s.faulty is not None
        return {
            'bag': self.path.name, 'path': str(self.path), 'namespace': f.namespace or '/',
            'faulty': s.faulty, 'fault_time': s.fault_time,
            'detected': s.detected if known else flagged,
            'detection_time': s.detection_time, 'false_alarm': s.false_alarm if known else None,
            'first_alarm_time': s.first_alarm_time,
            'preset': self.preset, 'threshold': self.run.threshold,
            'confirmation_time': self.run.confirmation_time,
            'sample_period': self.run.sample_period, 'samples': len(f.t),
            'duration': float(f.t[-1] - f.t[0]) if len(f.t) else 0.0,
            'online_agreement': self.online.to_dict() if self.online else None,
            'decided': self.decided, 'warnings': self.warnings,
        }


def _period_warnings(flight: FlightRecord, run: FlightRun, params: ToolParameters) -> list[str]:
    """Warn of an untabulated period, of jittery stamps, and of stamps spaced otherwise."""
    if len(flight.t) < 2 or run.sample_period is None:
        return []
    found = [f'{flight.name}: {w}' for w in run.untabulated + run.jitter]
    spacing = np.diff(flight.t)
    stops = np.flatnonzero(spacing > LONG_GAP)
    if stops.size:
        k = int(stops[np.argmax(spacing[stops])])
        found.append(f'{flight.name}: the paired samples stop for {spacing[k]:.6g} s after'
                     f' {flight.t[k]:.1f} s ({stops.size} stop{"s" * (stops.size > 1)} over'
                     f' {LONG_GAP:g} s): a recorder paused, a link lost, or two recordings in'
                     ' one bag (evaluate them apart); the detector takes it for lost samples')
    stamps, given = float(np.median(spacing)), params.detector.get('sample_period')
    if given and abs(given - stamps) > PERIOD_TOLERANCE * stamps:
        found.append(f'{flight.name}: the parameter file sets sample_period = {given:g} s'
                     f' but the stamps are {stamps:g} s apart')
    found += [f'{flight.name}: {w}' for w in run.period_changes]   # the detector's own check
    return found


def _too_few_for_a_period(samples: int) -> str:
    return (f'{samples} paired samples, too few for the detector to take its sample period'
            f' from their stamps ({PERIOD_SPACINGS + 1} needed)')


def decidable(run: FlightRun) -> str | None:
    """
    Say why the detector could take no decision on a flight, or None if it could.

    It needs a sample period from the stamps, and motion: a Fault Model speed above
    ``motion_threshold`` (Remark 1's gate). A flight that moves but ends before a
    statistic is ready (the paper's prefilter) could be decided: a miss is a miss.
    """
    if run.sample_period is None:
        return _too_few_for_a_period(len(run.x_m))
    threshold = run.motion_threshold
    if not run.moving_samples:
        return (f'the Fault Model never moved faster than motion_threshold ({threshold:g} m/s):'
                ' at rest the detector takes no decision (Remark 1)')
    return None


def stamp_offset(t: np.ndarray, x: np.ndarray, x_m: np.ndarray) -> float | None:
    """
    Return the delay (s) of x behind x_M over the flight's motion, or None if not significant.

    Least squares of x - x_M on -dx_M/dt and a constant over the samples moving faster
    than STAMP_OFFSET_SPEED: x(t) ≈ x_M(t - τ). Negative: x ahead of x_M, as when
    each command is stamped later than the positions it drove.
    """
    if len(t) < 3:
        return None
    v = np.gradient(x_m, t)
    moving = np.abs(v) > STAMP_OFFSET_SPEED
    if moving.sum() < 20:
        return None
    regressors = np.column_stack([-v[moving], np.ones(int(moving.sum()))])
    y = (x - x_m)[moving]
    coef, *_ = np.linalg.lstsq(regressors, y, rcond=None)
    residual = y - regressors @ coef
    variance = float(residual @ residual) / (len(y) - 2)
    se = math.sqrt(np.linalg.inv(regressors.T @ regressors)[0, 0] * variance)
    return float(coef[0]) if abs(coef[0]) > STAMP_OFFSET_Z * se else None


def _stamp_warnings(flight: FlightRecord, run: FlightRun) -> list[str]:
    """Warn when x and x_M are further apart in time than the loop explains."""
    tau = stamp_offset(flight.t, flight.position, run.x_m)
    if tau is None or abs(tau) <= STAMP_OFFSET:
        return []
    side = 'behind' if tau > 0 else 'ahead of'
    return [f'{flight.name}: the positions run {abs(tau) * 1e3:.0f} ms {side} x_M over the'
            f' flight, where the loop explains a few ms: commands stamped apart from the'
            ' positions they drove (a command stamped one sample late?); INTERFACE.md stamps'
            ' both with the sample time, and the detector loses the load\'s signature in'
            ' that misfit']


def score_flight(flight: FlightRecord, fault: np.ndarray) -> RunScore:
    """Score the decisions against the bag's ground truth (faulty None without one)."""
    faulty = flight.ground_truth_time is not None if flight.has_ground_truth else None
    return RunScore(faulty=faulty, fault_time=flight.ground_truth_time,
                    first_alarm_time=first_alarm(flight.t, fault))


def evaluate_bag(path: Path | str, params: ToolParameters, namespace: str | None = None,
                 progress: Progress | None = None) -> BagEvaluation:
    """Read, replay and score one bag."""
    path = Path(path)
    flight = read_flight(path, namespace, params.air_data, params.actuator_id,
                         params.pairing_queue)
    run = run_flight(flight, params, progress)
    fault = run.outputs['fault']
    online = online_agreement(flight, fault)
    why = decidable(run)
    undecided = [f'{flight.name}: the detector could take no decision: {why}; not scored'
                 ] if why else []
    return BagEvaluation(path=path, flight=flight, run=run, score=score_flight(flight, fault),
                         preset=params.preset, online=online,
                         warnings=(flight.warnings + _period_warnings(flight, run, params)
                                   + _agreement_warnings(flight, online)
                                   + _stamp_warnings(flight, run) + undecided),
                         decided=why is None)


def summary(evaluations: Sequence[BagEvaluation], failed: int = 0) -> dict[str, Any]:
    """
    Return the paper's table over the bags that have a ground truth, with bag counts.

    A bag on which the detector took no decision (too short, no motion) is not scored.
    """
    scored = [e.score for e in evaluations if e.score.faulty is not None and e.decided]
    return {**summarise(scored), 'bags': len(evaluations), 'scored_bags': len(scored),
            'undecided_bags': sum(not e.decided for e in evaluations), 'failed_bags': failed}


# Calibration ------------------------------------------------------------------


def sample_period_of(flight: FlightRecord) -> float:
    """
    Return the sample period of the flight's stamps, from all their spacings.

    Not the detector's from its first ones: stamps jittered by 10 % of the
    period gave a period off enough for the rest to be told a new one in 3 of
    100 flights of 120 s, and calibrate would refuse such a bag.
    """
    if len(flight.t) < PERIOD_SPACINGS + 1:
        raise BagError(f'{flight.name}: {_too_few_for_a_period(len(flight.t))}')
    return derived_period(np.diff(flight.t))


def nominal_flight(path: Path | str, params: ToolParameters,
                   namespace: str | None = None) -> tuple[FlightRecord, Flight]:
    """Read a nominal bag as a calibration flight (t, x, u, x_M); refuse a faulty one."""
    flight = read_flight(path, namespace, params.air_data, params.actuator_id,
                         params.pairing_queue)
    if flight.ground_truth_time is not None:
        raise BagError(f'{path}: the ground truth says the surface disconnects at'
                       f' {flight.ground_truth_time:.3f} s; calibrate takes nominal flights only')
    return flight, (flight.t, flight.position, flight.command,
                    fault_model_positions(flight, params), flight.dynamic_pressure,
                    flight.commands_in_gap)


def calibrate_bags(paths: Sequence[Path | str], params: ToolParameters,
                   namespace: str | None = None,
                   progress: Progress | None = None) -> dict[str, Any]:
    """
    Thresholds of every preset from nominal bags, as a flat parameter mapping.

    The result holds the actuator parameters, the detector parameters the
    input set (except thresholds, which it replaces), ``<preset>_threshold``
    for each preset and the common ``sample_period``.
    """
    flights, periods = [], {}
    for i, path in enumerate(paths):
        record, flight = nominal_flight(path, params, namespace)
        flights.append(flight)
        periods[record.name] = params.detector.get('sample_period') or sample_period_of(record)
        if progress:
            progress(i + 1, len(paths))
    if len({round(p, 6) for p in periods.values()}) > 1:
        listing = ', '.join(f'{name} {p:g} s' for name, p in periods.items())
        raise BagError(f'the bags have different sample periods ({listing}); calibrate per'
                       ' sample period')
    period = next(iter(periods.values()))
    detector = _calibration_detector(params, period)
    try:
        thresholds = {f'{preset}_threshold': float(calibrate_threshold(
            flights, params.actuator, preset, detector)) for preset in PRESETS}
    except PeriodChangeError as error:
        raise BagError(f'{paths[error.flight]}: {error}') from None
    return {**params.actuator.to_mapping(), **detector, **thresholds}


def calibrate_plant(params: ToolParameters, sample_period: float,
                    plant: PlantParameters | None = None, n: int = 60,
                    seed: int = 9001) -> dict[str, Any]:
    """
    Thresholds of every preset from simulated nominal flights on ``plant``.

    The built-in calibration (:func:`.calibration.calibrate_simulated`: ``n``
    random nominal flights for ``tuned``, the Remark 2 flight for the others)
    on another plant model, as the flat parameter mapping of :func:`calibrate_bags`.
    """
    detector = _calibration_detector(params, sample_period)
    values = calibrate_simulated(params.actuator, PRESETS, (sample_period,), n, seed, plant,
                                 detector)
    thresholds = {f'{preset}_threshold': float(v[sample_period]) for preset, v in values.items()}
    return {**params.actuator.to_mapping(), **detector, **thresholds}


#: The detector parameters a calibration sets: the decision thresholds (``threshold`` and one
#: per preset); ``motion_threshold`` and ``tracking_threshold`` are settings it runs with.
CALIBRATED = frozenset({'threshold'} | {f'{preset}_threshold' for preset in PRESETS})


def _calibration_detector(params: ToolParameters, sample_period: float) -> dict[str, Any]:
    """Return the detector parameters a calibration runs with: the given ones but thresholds."""
    kept = {k: v for k, v in params.detector.items() if k not in CALIBRATED}
    return {**kept, 'sample_period': sample_period}
