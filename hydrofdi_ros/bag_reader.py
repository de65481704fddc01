"""
One monitored actuator's flight, read from a rosbag2/MCAP bag (no ROS needed).

:func:`read_flight` finds the INTERFACE.md topics by their relative names under
the bag's namespace, pairs position and command samples by their exact
``header.stamp`` as the detector node pairs them (:mod:`.pairing`, fed the
messages in arrival order), and returns a :class:`FlightRecord` of numpy arrays. Times
are seconds on the bag clock from the first fed sample's stamp, as the detector node
counts them (its first sample is at 0, and its flag at the time the node says). The online
detector's decisions come from ``detector/decisions`` (this project's
extension of INTERFACE.md v1: one message per fed sample, none dropped) when
the bag holds any, else from ``detector/fault`` (older bags, bags of other
tools; its latched depth-1 publisher may have replaced some decisions before
the recorder took them). The air data ``air_data/dynamic_pressure`` (an
extension too, optional, read only for a detector that takes it) gives each
paired sample the latest dynamic pressure stamped at or before it, as the
detector node pairs it. Recovery of
incomplete bags (killed recorder) is done by :mod:`hydrofdi_ros.bag_storage`
and reported in ``FlightRecord.warnings``.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .bag_storage import BagError, RawBag, RawTopic, open_bag
from .cdr import (BOOL, FLUID_PRESSURE, JOINT_STATE, TYPESTORE, decode_bools,
                  decode_fluid_pressures, decode_joint_states)
from .command_stamps import CONFIRM, HOLD, RESUME, CommandStamps
from .measurement import (DEFAULT_ACTUATOR_ID, MAX_READING, PLAUSIBLE_STROKE,
                          RESTART_JUMP_NS, is_reading)
from .pairing import PAIRING_QUEUE, PairedSample, StampPairing

__all__ = ['BagError', 'FlightRecord', 'read_flight', 'bag_namespaces', 'split_topic',
           'normalise_namespace', 'CONTRACT_TOPICS', 'DECISIONS']

POSITION = 'actuator/position'
COMMAND = 'actuator/command'
FAULT_MODEL = 'fault_model/position'
DISCONNECTED = 'plant/disconnected'
FAULT = 'detector/fault'
DECISIONS = 'detector/decisions'
STATISTIC = 'detector/statistic'
AIR_DATA = 'air_data/dynamic_pressure'

CONTRACT_TOPICS: dict[str, str] = {
    POSITION: JOINT_STATE,
    COMMAND: JOINT_STATE,
    FAULT_MODEL: JOINT_STATE,
    'detector/energy_difference': 'std_msgs/msg/Float64',
    'detector/residual': 'std_msgs/msg/Float64',
    FAULT: BOOL,
    DECISIONS: BOOL,
    STATISTIC: 'std_msgs/msg/Float64',
    DISCONNECTED: BOOL,
    AIR_DATA: FLUID_PRESSURE,
}
"""The namespaced topics of INTERFACE.md, and its extensions ``detector/decisions``,
``detector/statistic`` and ``air_data/dynamic_pressure`` (relative name -> type)."""
OPTIONAL_TOPICS = frozenset({AIR_DATA})
"""Contract topics a setup may well lack (an actuator rig without air data)."""


@dataclass
class FlightRecord:
    """Paired samples and events of one actuator; times in s from ``start_ns``."""

    name: str
    namespace: str
    start_ns: int
    """The first fed sample's stamp (ns, on the log times' clock): every time's origin."""
    t: np.ndarray
    position: np.ndarray
    command: np.ndarray
    fault_model_position: np.ndarray | None
    ground_truth_time: float | None
    has_ground_truth: bool
    online_fault_t: np.ndarray | None
    online_fault: np.ndarray | None
    commands_t: np.ndarray
    """Stamps (s) of the command samples the Fault Model node integrates, paired or not:
    in arrival order, each after all before it (so ascending)."""
    commands: np.ndarray
    """The command at each of ``commands_t``."""
    commands_in_gap: np.ndarray
    """Per paired sample, the commands the Fault Model took for the samples dropped since the
    one before (:attr:`~.pairing.PairedSample.commands_in_gap`)."""
    unpaired: dict[str, int] = field(default_factory=dict)
    """Samples of each JointState topic that were not fed: positions and commands the pairing
    took but dropped, x_M of no fed sample's stamp (commands skipped for their stamp, as the
    Fault Model node skips them, positions repeating a stamp or stamped before one fed, and
    x_M repeating a stamp are warned about, not counted)."""
    warnings: list[str] = field(default_factory=list)
    online_topic: str | None = None
    """Relative name of the topic ``online_fault`` was read from (``detector/decisions``
    or ``detector/fault``), None without either."""
    dynamic_pressure: np.ndarray | None = None
    """Pa, per paired sample: the latest air data stamped at or before it; None unless read
    (``read_flight``'s ``air_data``)."""
    fed_t: np.ndarray | None = None
    """Per paired sample, the log time (s from ``start_ns``) the detector node could feed it
    at: that of the message that completed it, which its online decision is logged after."""


def split_topic(topic: str) -> tuple[str, str] | None:
    """(namespace, relative name) of a contract topic (namespace '' for the root), else None."""
    for rel in CONTRACT_TOPICS:
        if topic.endswith('/' + rel):
            return topic[:-len(rel) - 1], rel
    return None


def bag_namespaces(topics: Iterable[str]) -> list[str]:
    """
    Namespaces ('' for the root) of the actuators in a bag, sorted.

    Those with an ``actuator/position`` topic, the one every evaluation needs, so
    that another system's topics that end in a contract name (``/vision/detector/
    residual``) count for none; in a bag without any, those of every contract topic
    (to name what is missing). Never the air data's: it may be one source for the
    aircraft, at the root.
    """
    parts = _actuator_topics(topics)
    return sorted({ns for ns, rel in parts if rel == POSITION} or {ns for ns, _ in parts})


def _actuator_topics(topics: Iterable[str]) -> list[tuple[str, str]]:
    """(namespace, relative name) of the contract topics but the air data."""
    return [p for p in map(split_topic, topics) if p is not None and p[1] != AIR_DATA]


def normalise_namespace(namespace: str) -> str:
    """``'left_aileron'``, ``'/left_aileron/'`` -> ``'/left_aileron'``; the root is ``''``."""
    return '/' + namespace.strip('/') if namespace.strip('/') else ''


def _choose_namespace(bag: RawBag, namespace: str | None) -> str:
    found = bag_namespaces(bag.topics)
    listing = ', '.join(ns or '/' for ns in found) or 'none'
    if namespace is not None:
        ns = normalise_namespace(namespace)
        if ns not in found:
            what = ('no ' + POSITION if any(n == ns for n, _ in _actuator_topics(bag.topics))
                    else 'no contract topic')
            raise BagError(f'{bag.path}: {what} under namespace {ns or "/"}'
                           f' (namespaces in the bag: {listing})')
        return ns
    if len(found) > 1:
        raise BagError(f'{bag.path}: several actuator namespaces ({listing});'
                       ' name one (--namespace)')
    return found[0] if found else ''


def _topic(bag: RawBag, raw: dict[str, RawTopic], name: str, rel: str) -> RawTopic | None:
    """
    Return the messages of a contract topic; None if it is absent or empty.

    Empty: a recorder's connection for a topic nobody published (a rig without the
    simulator's ground truth, a detector without ``detector/decisions``).
    """
    if not _has_messages(raw, name):
        return None
    if raw[name].msgtype not in ('', CONTRACT_TOPICS[rel]):
        raise BagError(f'{bag.path}: topic {name} is {raw[name].msgtype},'
                       f' expected {CONTRACT_TOPICS[rel]}')
    return raw[name]


def _samples(bag: RawBag, name: str, topic: RawTopic, warnings: list[str],
             joint: str, needed: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (stamps ns, the actuator's positions, log times ns) of a JointState topic.

    A message's one position is the actuator's; in one of several joints, that of
    ``joint`` (see :func:`~.cdr.decode_joint_states`). Samples without it, and those
    whose position is not a reading (:func:`~.measurement.is_reading`: not finite, or
    beyond ±MAX_READING), are dropped, as the nodes reject them. A ``needed`` topic
    (the position, the command) of which most samples are no reading (millimetres?),
    or whose stamps mostly repeat, is a BagError.
    """
    try:
        stamps, values, unnamed = decode_joint_states(topic.data, joint)
    except Exception as exc:  # noqa: BLE001  (rosbags raises many kinds on bad CDR)
        raise BagError(f'{bag.path}: topic {name} holds a message that is not a valid'
                       f' JointState ({type(exc).__name__})') from None
    if unnamed.any():
        first = TYPESTORE.deserialize_cdr(topic.data[int(np.argmax(unnamed))], JOINT_STATE)
        if len(first.position):
            problem = (f'{bag.path}: {int(unnamed.sum())} {name} messages without one position'
                       f' per joint name and exactly one joint {joint!r} (the first: names'
                       f' {list(first.name)}, {len(first.position)} positions)')
            hint = ('name the actuator\'s joint (actuator_id in --params, or --actuator-id)')
        else:
            problem = (f'{bag.path}: {int(unnamed.sum())} {name} messages carry no position'
                       f' (the first: names {list(first.name)}, {len(first.velocity)}'
                       f' velocities, {len(first.effort)} efforts)')
            hint = 'INTERFACE.md puts the actuator\'s position in JointState.position'
        if unnamed.all() and needed:
            raise BagError(f'{problem}; that is every one: {hint}')
        warnings.append(problem + ' (dropped)')
    keep = is_reading(values)
    bad = ~keep & ~unnamed
    if bad.any():
        problem = (f'{bag.path}: {int(bad.sum())} of the {int((~unnamed).sum())} {name}'
                   f' samples have a position that is not a reading (not finite, or beyond'
                   f' ±{MAX_READING:g} m)')
        if needed and 2 * bad.sum() > (~unnamed).sum():
            raise BagError(problem + '; INTERFACE.md gives positions in metres: millimetres?')
        warnings.append(problem + ' (dropped)')
    largest = float(np.max(np.abs(values[keep]), initial=0.0))
    if largest > PLAUSIBLE_STROKE:
        warnings.append(f'{bag.path}: {name} reaches {largest:g} m, beyond a control-surface'
                        ' actuator\'s stroke: INTERFACE.md gives positions in metres'
                        ' (millimetres?)')
    distinct = len(np.unique(stamps[keep])) if needed else 0
    if needed and 2 * distinct < keep.sum():
        raise BagError(f'{bag.path}: {name} has {distinct} distinct'
                       f' header.stamp values in {int(keep.sum())} samples: stamps not set, or'
                       ' each message recorded several times (the detector pairs and times'
                       ' the samples by their stamps)')
    return stamps[keep], values[keep], topic.log_ns[keep]


#: Largest difference (ns) between the log times and the stamps of the samples that is taken
#: for receipt latency (one clock); beyond it the samples are moved onto the log times' clock
#: (a rig's from 0 and a recorder's epoch, machines whose clocks are not synchronised).
CLOCK_TOLERANCE_NS = 100_000_000
#: Share of the samples that must be logged within CLOCK_TOLERANCE_NS of their stamps for
#: the two to be one clock, and how late (ns) the others may be logged before it is warned
#: about: a recorder on simulated time at 20x logs them up to 0.2 s off, before or after
#: (its clock a /clock message behind); one that falls behind, seconds late.
ONE_CLOCK_SHARE = 0.01
LATE_LOG_NS = 1_000_000_000
#: Share of the samples at each end of log time - stamp left out of its spread (strays).
STRAY_SHARE = 0.01
#: Relative difference of the rates of the two clocks beyond which the log times are mapped
#: onto the stamps' by a line (a bag played faster than it was recorded, logged on a wall
#: clock); crystals differ by 1e-5.
CLOCK_RATE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class _Clocks:
    """How the samples' stamps and the log times map onto each other (both ns)."""

    shift: int
    """Added to the stamps to put them on the log times' clock (0: one clock; at another
    rate, the first sample at its log time)."""
    rate: float = 1.0
    """Log time per stamp time."""
    log_at_stamp_zero: int = 0
    """Where a line of that rate puts stamp 0 on the log clock (a rate other than 1)."""

    def stamp_time(self, log: int) -> int:
        """Return the time on the stamps' clock, shifted, of a message logged at ``log``."""
        if self.rate == 1.0:
            return log
        return round((log - self.log_at_stamp_zero) / self.rate) + self.shift


def _clocks(bag: RawBag, name: str, stamps: np.ndarray, log: np.ndarray,
            warnings: list[str]) -> _Clocks:
    """
    How the ``stamps`` and ``log`` times of the fed position samples map (:class:`_Clocks`).

    The unstamped topics (ground truth, decisions) are placed by their log times. One
    clock, when the median log time - stamp is within CLOCK_TOLERANCE_NS (receipt
    latency), or ONE_CLOCK_SHARE of them are and the rest spread over more than
    LATE_LOG_NS (a recorder that fell behind a run faster than real time, warned
    about: the truth may be as far off; a steady offset is a second clock). Else the stamps run
    on another clock, and the median of log time - stamp maps them (which assumes the
    truth was logged as late as the samples: warned about), or, at another rate (beyond
    CLOCK_RATE_TOLERANCE), the line through them maps the log times back onto the
    stamps' clock; log times that stray from the line by more than LATE_LOG_NS (but
    for STRAY_SHARE) follow no clock of the stamps' (warned about; the median maps them).
    """
    if not len(stamps):
        return _Clocks(0)
    # In integers: as floats, epoch nanoseconds lose 256 ns.
    order = np.argsort(stamps, kind='stable')
    stamps, log = stamps[order], log[order]
    late = log - stamps
    ranked = np.sort(late)
    median = int(ranked[len(ranked) // 2])
    # The spread of all but STRAY_SHARE at each end: one stray sample moves no decision.
    low, high = (int(ranked[round(q * (len(ranked) - 1))]) for q in (STRAY_SHARE, 1 - STRAY_SHARE))
    near = np.count_nonzero(np.abs(late) <= CLOCK_TOLERANCE_NS)
    fell_behind = near >= ONE_CLOCK_SHARE * len(late) and high - low > LATE_LOG_NS
    if abs(median) <= CLOCK_TOLERANCE_NS or fell_behind:
        _unreliable(bag, name, low, high, warnings)
        return _Clocks(0)
    # The slope between the stamps a half flight apart, robust to strays.
    half = len(stamps) // 2
    rate = (float(np.median((log[half:2 * half] - log[:half])
                            / (stamps[half:2 * half] - stamps[:half])))
            if half and np.all(stamps[half:2 * half] > stamps[:half]) else 1.0)
    rate = 1.0 if not rate > 0.0 or abs(rate - 1.0) <= CLOCK_RATE_TOLERANCE else rate
    zero = int(np.median(log - rate * stamps))
    off = np.sort(np.abs(log - zero - rate * stamps))
    if off[round((1 - STRAY_SHARE) * (len(off) - 1))] > LATE_LOG_NS:
        # No line holds them: the median, as for two clocks at one rate, said unreliable.
        _unreliable(bag, name, low, high, warnings)
        rate = 1.0
    if rate == 1.0:
        warnings.append(f'{bag.path}: the {name} stamps and log times differ by'
                        f' {median / 1e9:.6g} s (two clocks, or samples logged late); the'
                        ' samples are placed on the log times\' clock, with the ground truth'
                        ' and the decisions: detection times hold if the truth was logged as'
                        ' late as the samples')
        return _Clocks(median)
    warnings.append(f'{bag.path}: the {name} stamps run {1 / rate:.4g} times as fast as the log'
                    ' times (a bag played at another rate than it was recorded, logged on'
                    ' another clock?); the ground truth is placed on the stamps\' clock by'
                    ' the line through them: detection times hold if the truth was logged'
                    ' as late as the samples')
    # Times are said from the first sample's log time on, as on one clock.
    return _Clocks(int(log[0] - stamps[0]), rate, zero)


def _unreliable(bag: RawBag, name: str, low: int, high: int, warnings: list[str]) -> None:
    """Warn when samples were logged more than LATE_LOG_NS off their stamps (``low``, ``high``)."""
    if max(-low, high) > LATE_LOG_NS:
        warnings.append(f'{bag.path}: the {name} samples were logged {low / 1e9:+.3g} to'
                        f' {high / 1e9:+.3g} s off their stamps (a recorder that fell behind'
                        ' a run faster than real time, or log times on no clock of the'
                        ' stamps\'): the ground truth, placed by its log time, may be as far'
                        ' off, and with it the detection time or a false alarm')


def _events(bag: RawBag, name: str, topic: RawTopic) -> tuple[np.ndarray, np.ndarray]:
    """(log times ns, values) of a Bool topic."""
    try:
        return topic.log_ns, decode_bools(topic.data)
    except IndexError:
        raise BagError(f'{bag.path}: topic {name} holds a message that is not a valid'
                       ' Bool') from None


def _jumps_back(stamps: np.ndarray, arrival: np.ndarray,
                partners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    (arrival indices, stamps, latest stamps before) of the paired samples that jump back.

    In ``arrival`` order, a sample whose stamp is one of ``partners`` and more than
    RESTART_JUMP_NS before the latest such stamp before it.
    """
    at = arrival[np.isin(stamps[arrival], partners)]
    latest = np.maximum.accumulate(stamps[at])
    back = np.flatnonzero(stamps[at][1:] < latest[:-1] - RESTART_JUMP_NS) + 1
    return at[back], stamps[at][back], latest[back - 1]


def _refuse_restarts(bag: RawBag, name: str, pos: tuple[np.ndarray, np.ndarray, np.ndarray],
                     cmd: tuple[np.ndarray, np.ndarray]) -> None:
    """
    Refuse a bag whose samples' stamps jump back more than RESTART_JUMP_NS on both topics.

    ``pos``: the positions' (stamps, log times, arrival order); ``cmd``: the commands'
    (stamps, arrival order). Stamps (two or more) that jump back, against the latest
    paired one before them (in arrival order), on the positions and the commands alike:
    a rig's clock reset, a bag replayed again, or else the recorder's clock stepped back.
    Either way two runs of stamps that one evaluation cannot place, so a BagError. One
    topic's strays (an old message sent again, a stamp left at 0), and one old sample,
    are no restart, in the nodes either.
    """
    at, back, latest = _jumps_back(pos[0], pos[2], cmd[0])
    both = np.flatnonzero(np.isin(back, _jumps_back(cmd[0], cmd[1], pos[0])[1]))
    if both.size > 1:                   # one old sample sent again: held in the nodes
        k = int(both[0])
        raise BagError(f'{bag.path}: the {name} stamps jump back'
                       f' {(latest[k] - back[k]) / 1e9:.6g} s at the sample logged'
                       f' {(pos[1][at[k]] - bag.start_ns) / 1e9:.6g} s into the bag, against'
                       ' its log times (the rig\'s clock reset, a bag replayed again, or the'
                       ' recorder\'s clock stepped back), and the commands\' with them: two'
                       ' runs of stamps one evaluation cannot place: split the bag')


def _repeats(bag: RawBag, name: str, stamps: np.ndarray, warnings: list[str]) -> int:
    """Count the samples that repeat the stamp of one before them (warned: the first is taken)."""
    repeated = len(stamps) - len(np.unique(stamps))
    if repeated:
        warnings.append(_repeat_warning(bag, name, repeated))
    return repeated


def _repeat_warning(bag: RawBag, name: str, repeated: int) -> str:
    return (f'{bag.path}: {repeated} {name} samples repeat the stamp of one before them'
            ' (a message recorded twice?); the first is taken')


def _match(stamps: np.ndarray, other: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, int]:
    """
    ``values`` of ``other`` at each of ``stamps`` (NaN if absent), and the unmatched count.

    Of several ``other`` of one stamp the first is taken; the rest are not unmatched.
    """
    unique, first = np.unique(other, return_index=True)
    at = np.clip(np.searchsorted(unique, stamps), 0, max(len(unique) - 1, 0))
    hit = unique[at] == stamps if len(unique) else np.zeros(len(stamps), bool)
    out = np.full(len(stamps), np.nan)
    out[hit] = values[first[at[hit]]]
    return out, len(unique) - int(hit.sum())


def _nearest_offset(stamps: np.ndarray, other: np.ndarray) -> int:
    """Median (ns) of the signed offset from each of ``stamps`` to the nearest of ``other``."""
    other = np.sort(other)
    at = np.clip(np.searchsorted(other, stamps), 1, max(len(other) - 1, 1))
    below, above = other[at - 1], other[np.minimum(at, len(other) - 1)]
    nearest = np.where(np.abs(above - stamps) < np.abs(stamps - below), above, below)
    return int(np.sort(nearest - stamps)[len(stamps) // 2])


def _arrival_order(stamps: np.ndarray, log: np.ndarray) -> np.ndarray:
    """
    Order of arrival: by log time, and among messages logged at one time by stamp.

    A recorder's coarse (simulated) clock logs several at one time, stored in any order;
    a publisher sends them in stamp order, and DDS keeps it.
    """
    return np.lexsort((stamps, log))


def _integrated(bag: RawBag, name: str, stamps: np.ndarray, log: np.ndarray) -> np.ndarray:
    """
    Return the indices of the commands (in arrival order) the Fault Model node integrates.

    Its rule, :class:`~.command_stamps.CommandStamps`: a command stamped at or before
    the previous one is skipped, and so are strays from long before (a restart the old
    stream undoes, or one still undone-able at the bag's end). Where the node's restart
    holds (the new stream passed the old one's end in order), a BagError: one
    evaluation cannot place two runs of stamps.
    """
    # Kept per restart: (the held command's index, the stamp jumped from, the commands taken).
    rule: CommandStamps[int, tuple[int, int, int]] = CommandStamps()
    taken: list[int] = []
    held = 0
    for k, stamp in enumerate(stamps.tolist()):
        last = rule.last
        verdict = rule.take(stamp, k, lambda: (held, last, len(taken)))
        if verdict.kind == HOLD:
            held = k
        elif verdict.kind == RESUME:
            del taken[verdict.kept[2]:]         # the strays since the restart
        elif verdict.kind == CONFIRM:           # a restart confirmed: it holds
            k, last, _ = verdict.kept
            raise BagError(f'{bag.path}: the {name} stamps jump back'
                           f' {(last - stamps[k]) / 1e9:.6g} s at the message logged'
                           f' {(log[k] - bag.start_ns) / 1e9:.6g} s into the bag, where the'
                           ' Fault Model node restarts (the rig\'s clock reset, or a bag'
                           ' replayed again): split the bag')
        taken += verdict.commands
    if rule.oldest_kept is not None:            # strays at the end: left out
        del taken[rule.oldest_kept[2]:]
    return np.array(taken, dtype=int)


def _air_samples(bag: RawBag, name: str, topic: RawTopic,
                 warnings: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (stamps ns, dynamic pressures Pa, log times ns) of the air data.

    A pressure that is not finite and non-negative is left out, as the node rejects it.
    """
    try:
        q_stamps, q = decode_fluid_pressures(topic.data)
    except Exception as exc:  # noqa: BLE001  (rosbags raises many kinds on bad CDR)
        raise BagError(f'{bag.path}: topic {name} holds a message that is not a valid'
                       f' FluidPressure ({type(exc).__name__})') from None
    valid = np.isfinite(q) & (q >= 0.0)
    if not valid.all():
        warnings.append(f'{bag.path}: {int((~valid).sum())} {name} messages without a finite,'
                        ' non-negative pressure (left out)')
    return q_stamps[valid], q[valid], topic.log_ns[valid]


#: What is fed to the pairing, and the order of a tie (one log time and one stamp).
_X, _U, _XM, _AIR = range(4)
_Signal = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(stamps ns, values, log times ns) of one input."""


@dataclass
class _Paired:
    """The samples the detector node feeds, paired from a bag's messages, and what was not."""

    stamps: np.ndarray
    position: np.ndarray
    command: np.ndarray
    dynamic_pressure: np.ndarray | None
    commands_in_gap: np.ndarray
    rejected: np.ndarray
    """Per input (x, u, x_M, air data): duplicate or out-of-order stamps, left out."""
    duplicates: np.ndarray
    """Per input: of those, stamps equal to one before."""
    no_air_data: tuple[int, int]
    """Samples complete but for the air data: dropped in the bag, and waiting at its end."""
    fed_log: np.ndarray
    """Per sample, the log time (ns) of the message that made the node feed it."""


def _pair(bag: RawBag, names: dict[str, str], signals: Sequence[_Signal | None],
          queue_limit: int) -> _Paired:
    """
    Pair the messages as the detector node pairs them (:class:`~.pairing.StampPairing`).

    ``signals``: x, u, x_M and the air data (None: not used). They are fed in arrival
    order across the topics: by log time, then stamp, then in that order. A stamp jump
    back, where the node restarts, is a BagError (two runs of stamps one evaluation
    cannot place: a rig's clock reset, a bag replayed again, or the recorder's clock
    stepped back).
    """
    parts = [(k, s) for k, s in enumerate(signals) if s is not None]
    kinds = np.concatenate([np.full(len(s[0]), k) for k, s in parts])
    stamps, values, logs = (np.concatenate([s[i] for _, s in parts]) for i in range(3))
    order = np.lexsort((kinds, stamps, logs))
    air = signals[_AIR] is not None
    pairing = StampPairing([names[POSITION], names[COMMAND], names[FAULT_MODEL]],
                           names.get(AIR_DATA, AIR_DATA), queue_limit, air)
    counts = pairing.counts
    fed: list[PairedSample] = []
    fed_log: list[int] = []
    rejected, duplicates = np.zeros(4, int), np.zeros(4, int)
    for kind, stamp, value, log in zip(kinds[order].tolist(), stamps[order].tolist(),
                                       values[order].tolist(), logs[order].tolist()):
        before = counts.duplicates, counts.out_of_order
        step = pairing.add_air(stamp, value) if kind == _AIR else pairing.add(kind, stamp, value)
        if step.problems:
            duplicates[kind] += counts.duplicates - before[0]
            rejected[kind] += counts.duplicates + counts.out_of_order - sum(before)
        if step.restart is not None:
            raise BagError(f'{bag.path}: the {names[(POSITION, COMMAND, FAULT_MODEL)[kind]]}'
                           f' stamps jump back {(fed[-1].stamp - stamp) / 1e9:.6g} s at the'
                           f' sample logged {(log - bag.start_ns) / 1e9:.6g} s into the bag,'
                           ' against its log times (the rig\'s clock reset, a bag replayed'
                           ' again, or the recorder\'s clock stepped back); the detector node'
                           ' restarts there: split the bag')
        fed.extend(step.samples)
        fed_log.extend([log] * len(step.samples))
    dropped = counts.no_air_data
    fed.extend(rest := pairing.finish().samples)
    fed_log.extend([int(logs.max(initial=0))] * len(rest))     # fed at the bag's end
    stamp, x, u, _, q, gap = list(zip(*fed)) or [()] * len(PairedSample._fields)
    return _Paired(np.array(stamp, dtype=np.int64), np.array(x, dtype=float),
                   np.array(u, dtype=float), np.array(q, dtype=float) if air else None,
                   np.array(gap, dtype=int), rejected, duplicates,
                   (dropped, counts.no_air_data - dropped), np.array(fed_log, dtype=np.int64))


def _has_messages(raw: dict[str, RawTopic], name: str) -> bool:
    return name in raw and bool(raw[name].data)


def _ground_truth_topic(bag: RawBag, raw: dict[str, RawTopic], ns: str, notes: list[str]) -> str:
    """
    Return the ground truth's topic: the namespace's, else the root's (the only actuator).

    INTERFACE.md names are relative, but a rig may remap its actuator and not its
    simulator's truth; in a bag of several actuators the root's is no one's (noted).
    """
    name, root = f'{ns}/{DISCONNECTED}', f'/{DISCONNECTED}'
    if (not ns or _has_messages(raw, name) or not _has_messages(raw, root)
            or bag.topics.get(root) != CONTRACT_TOPICS[DISCONNECTED]):
        return name
    # The actuators: every namespace with a contract topic, the root with a position.
    owners = {n for n, rel in _actuator_topics(bag.topics) if n or rel == POSITION}
    if owners != {ns}:
        notes.append(f'{bag.path}: the ground truth is at the root ({root}) and the bag has'
                     f' several actuators: not taken as {ns}\'s (no ground truth)')
        return name
    notes.append(f'{bag.path}: the ground truth is at the root ({root}), the actuator under'
                 f' {ns}: taken as its (the bag\'s only actuator)')
    return root


def read_flight(bag_path: Path | str, namespace: str | None = None,
                air_data: bool = False, joint: str = DEFAULT_ACTUATOR_ID,
                queue_limit: int = PAIRING_QUEUE) -> FlightRecord:
    """
    Read the flight of the actuator in ``namespace`` (or the bag's only one).

    ``joint`` (the nodes' ``actuator_id``, default ``actuator`` as theirs) picks the
    actuator's position in messages of several joints (a joint state broadcaster's);
    messages of one joint are read whatever its name, so that bags of other tools
    evaluate.

    ``air_data`` (the detector's ``use_dynamic_pressure``): the bag must hold the
    dynamic pressure, under the namespace or else at the root (one source for the
    aircraft), and the paired samples the detector node would not feed are dropped:
    those with no air data stamped at or before them, and those still waiting at the
    bag's end (or when the pairing queue fills) for air data stamped at or after them.
    Without it the air data is not read. The ground truth may be at the root too, for
    the bag's only actuator (:func:`_ground_truth_topic`).

    The samples are those the detector node feeds: the bag's messages go, in arrival
    order, through its pairing (:class:`~.pairing.StampPairing`, ``queue_limit`` its
    ``pairing_queue``, :func:`_pair`): x, u and the bag's x_M, or, when the bag has none
    or its stamps are not the commands' (unset, another clock), x_M standing in at each
    command the Fault Model node integrates, as if it answered at once. Stamps that
    jump back more than a second on the positions and the commands alike (two runs of
    stamps), and commands where the Fault Model node restarts for good, are a BagError;
    strays stamped that far back (old messages sent again) are left out, as the nodes
    leave them out.
    """
    with open_bag(bag_path) as bag:
        ns = _choose_namespace(bag, namespace)
        read = (POSITION, COMMAND, FAULT_MODEL, DISCONNECTED, FAULT, DECISIONS)
        names = {rel: f'{ns}/{rel}' for rel in read + ((AIR_DATA,) if air_data else ())}
        # The root's air data and ground truth stand in for an empty or absent namespace's.
        roots = [f'/{rel}' for rel in (DISCONNECTED, AIR_DATA) if rel in names]
        raw = bag.messages([*names.values(), *roots])
        if (air_data and not _has_messages(raw, names[AIR_DATA])
                and _has_messages(raw, f'/{AIR_DATA}')):
            names[AIR_DATA] = f'/{AIR_DATA}'
        notes: list[str] = []
        names[DISCONNECTED] = _ground_truth_topic(bag, raw, ns, notes)
        topics = {rel: _topic(bag, raw, name, rel) for rel, name in names.items()}
        warnings = list(bag.warnings) + notes
    for rel in (POSITION, COMMAND):
        if topics[rel] is None:
            raise BagError(f'{bag.path}: the bag has no topic {names[rel]}'
                           if names[rel] not in bag.topics else
                           f'{bag.path}: topic {names[rel]} holds no message')
    if air_data and topics[AIR_DATA] is None:
        where = names[AIR_DATA] + (f' nor /{AIR_DATA}' if ns else '')
        raise BagError(f'{bag.path}: the bag has no topic {where} (use_dynamic_pressure is set)')
    pos_stamps, pos, pos_log = _samples(bag, names[POSITION], topics[POSITION], warnings,
                                        joint)
    cmd_stamps, cmd, cmd_log = _samples(bag, names[COMMAND], topics[COMMAND], warnings, joint)
    # In arrival order: the refusal of two runs of stamps, then the commands the Fault Model
    # node integrates (its CommandStamps rule: _integrated).
    arrival = _arrival_order(cmd_stamps, cmd_log)
    _refuse_restarts(bag, names[POSITION],
                     (pos_stamps, pos_log, _arrival_order(pos_stamps, pos_log)),
                     (cmd_stamps, arrival))
    cmd_stamps, cmd, cmd_log = cmd_stamps[arrival], cmd[arrival], cmd_log[arrival]
    every = _integrated(bag, names[COMMAND], cmd_stamps, cmd_log)
    every_stamp = cmd_stamps[every]
    if len(every) < len(cmd_stamps):
        warnings.append(f'{bag.path}: {len(cmd_stamps) - len(every)} {names[COMMAND]} messages'
                        ' stamped no later than one before them (skipped, as the Fault Model'
                        ' node skips them)')
    # x_M: the bag's, when its stamps are the commands' (the node feeds a sample once its x_M
    # came, whenever that is); else a stand-in at each command the Fault Model node
    # integrates, logged with it. Offline, the Fault Model runs again on those commands
    # (offline.fault_model_positions): the bag's x_M only paces the pairing.
    model_signal = recorded = None
    if topics[FAULT_MODEL] is not None:
        model_signal = _samples(bag, names[FAULT_MODEL], topics[FAULT_MODEL], warnings, joint,
                                needed=False)
        # Mostly distinct stamps (not unset), mostly the commands' (not another clock).
        distinct = np.unique(model_signal[0])
        answers = int(np.isin(distinct, every_stamp).sum())
        recorded = 0 < len(model_signal[0]) <= 2 * len(distinct) <= 4 * answers
        if not recorded:
            warnings.append(f'{bag.path}: {answers} distinct stamps of the'
                            f' {len(model_signal[0])} {names[FAULT_MODEL]} samples are a'
                            ' command\'s (INTERFACE.md copies the command\'s): the samples are'
                            ' paired as if x_M answered each command at once')
    stand_in = (every_stamp, np.zeros(len(every)), cmd_log[every])
    air = _air_samples(bag, names[AIR_DATA], topics[AIR_DATA], warnings) if air_data else None
    paired = _pair(bag, names, [(pos_stamps, pos, pos_log), (cmd_stamps, cmd, cmd_log),
                                model_signal if recorded else stand_in, air], queue_limit)
    stamps = paired.stamps
    if paired.duplicates[_X]:
        warnings.append(_repeat_warning(bag, names[POSITION], int(paired.duplicates[_X])))
    for kind, rel in ((_X, POSITION), (_XM, FAULT_MODEL)):
        if late := int(paired.rejected[kind] - paired.duplicates[kind]):
            warnings.append(f'{bag.path}: {late} {names[rel]} samples stamped before one fed'
                            ' before them (out of order; left out, as the detector node leaves'
                            ' them out)')
    if paired.rejected[_AIR]:
        warnings.append(f'{bag.path}: {int(paired.rejected[_AIR])} {names[AIR_DATA]} messages'
                        ' stamped no later than one before them (left out)')
    no_air = sum(paired.no_air_data)
    unpaired = {rel: n - int(paired.rejected[kind]) - len(stamps) - no_air
                for rel, kind, n in ((POSITION, _X, len(pos_stamps)),
                                     (COMMAND, _U, len(cmd_stamps)))}
    model = None
    if model_signal is not None:
        model, unpaired[FAULT_MODEL] = _match(stamps, model_signal[0], model_signal[1])
        _repeats(bag, names[FAULT_MODEL], model_signal[0], warnings)
        if np.isnan(model).any():
            warnings.append(f'{bag.path}: {int(np.isnan(model).sum())} paired samples have no'
                            f' {names[FAULT_MODEL]} sample (NaN there)')
    # How far the stamps of the positions without a command are from the commands' (near:
    # jitter, a clock); the other unpaired ones had one, in the wrong order for the node.
    lone = np.setdiff1d(pos_stamps, every_stamp)
    near = (f' (the nearest {names[COMMAND]} stamps are a median'
            f' {_nearest_offset(lone, every_stamp) / 1e9:+.6g} s off theirs; INTERFACE.md pairs'
            ' x and u by equal stamps)' if len(lone) and len(every_stamp) else '')
    if (late := unpaired[POSITION] - len(lone)) > 0:
        near += (f' ({late} of them have a command of their stamp, but were dropped as the'
                 ' detector node drops them: an input out of order, too late, or missing x_M)')
    if not len(stamps):
        if no_air:
            raise BagError(f'{bag.path}: no paired sample has valid {names[AIR_DATA]} data'
                           ' stamped at or before it')
        raise BagError(f'{bag.path}: no {names[POSITION]} sample has the stamp of a'
                       f' {names[COMMAND]} sample' + near)
    if no_air:
        warnings.append(f'{bag.path}: paired samples dropped, as the detector node drops them:'
                        f' {paired.no_air_data[0]} for want of valid {names[AIR_DATA]} data'
                        ' (none stamped at or before them, or the pairing queue full before'
                        f' one stamped at or after them came), {paired.no_air_data[1]} waiting'
                        ' at the bag\'s end for one stamped at or after them')
    for rel, count in unpaired.items():
        if count:
            warnings.append(f'{bag.path}: {count} {names[rel]} samples unpaired'
                            + (near if rel == POSITION else ''))
    fed_positions = np.isin(pos_stamps, stamps)
    clocks = _clocks(bag, names[POSITION], pos_stamps[fed_positions], pos_log[fed_positions],
                     warnings)
    shift = clocks.shift
    # Seconds from the first fed sample's stamp, as the detector node counts them.
    start = int(stamps[0]) + shift
    truth_time = None
    if topics[DISCONNECTED] is not None:
        log, value = _events(bag, names[DISCONNECTED], topics[DISCONNECTED])
        if value.any():
            first = int(np.argmax(value))
            truth_time = (clocks.stamp_time(int(log[first])) - start) / 1e9
            if not value[first:].all():
                again = first + int(np.argmin(value[first:]))
                warnings.append(f'{bag.path}: the ground truth {names[DISCONNECTED]} turns'
                                f' false again {(log[again] - log[first]) / 1e9:.6g} s after'
                                ' it turned true (a disconnection is permanent): the first'
                                ' true is taken')
    fault_t = fault = None
    # Every decision if the bag has them. A recorder subscribed to detector/decisions while
    # the detector did not publish it (an older one, another tool's) leaves it empty: absent.
    online = None
    if topics[DECISIONS] is not None:
        online = DECISIONS
    elif topics[FAULT] is not None:
        online = FAULT
    if online is not None:
        log, fault = _events(bag, names[online], topics[online])
        fault_t = (log - start) / 1e9
    return FlightRecord(
        name=bag.path.name, namespace=ns, start_ns=start,
        t=(stamps + shift - start) / 1e9, position=paired.position, command=paired.command,
        commands_t=(every_stamp + shift - start) / 1e9, commands=cmd[every],
        commands_in_gap=paired.commands_in_gap,
        fault_model_position=model, ground_truth_time=truth_time,
        has_ground_truth=topics[DISCONNECTED] is not None,
        online_fault_t=fault_t, online_fault=fault, unpaired=unpaired, warnings=warnings,
        online_topic=online, dynamic_pressure=paired.dynamic_pressure,
        fed_t=(paired.fed_log - start) / 1e9)
