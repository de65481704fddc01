"""
Pairing of the detector's inputs by exact stamp, in stamp order (no ROS).

Eq. 26 compares the energy intake of the actuator and of the Fault Model at one
instant: it needs x, u and x_M of one sample. They come on three streams
(``actuator/position``, ``actuator/command``, ``fault_model/position``), each
in stamp order (a publisher sends in order, DDS keeps it) but interleaved as
they arrive, and, with air data, the dynamic pressure at its own rate.
:class:`StampPairing` turns that into the detector's input: each sample whose
three inputs share one ``header.stamp``, once, in stamp order.

- A sample waits for its partners until they cannot come any more (a later
  stamp of the missing input came, or more than ``queue_limit`` samples wait);
  then it is dropped and counted as unpaired, once: its partners coming later
  are neither counted again nor fed (a repeat of one is a duplicate).
- A dropped sample whose x_M came was integrated by the Fault Model from its
  command: the next fed sample tells how many (``commands_in_gap``), so the
  detector need not settle after that gap (docs/detector.md).
- A stamp at or before the last one handed out (whatever the detector then
  made of it) is a duplicate or out of order. One more than
  :data:`~.measurement.RESTART_JUMP_NS` before it may start a new stream (a
  bag replayed again): it is held, and once a sample of such stamps is
  complete the pairing restarts there, and says so. Until then it counts as
  out of order (no longer once the restart takes it), and the next sample
  handed out forgets it: one stray message
  (a stamp left at 0, an old message sent again) does not reset the
  detector.
- With air data, a sample waits until air data stamped at or after it came,
  and is fed with the latest stamped at or before it (none: dropped, unpaired).
  Air data stamped more than RESTART_JUMP_NS before the latest is held apart,
  counted as out of order: a restart takes it up (a new stream's air data
  comes first), the next sample handed out forgets it (a stray).
- When the streams end (a bag's end), :meth:`StampPairing.finish` drops what
  still waits.

The detector node validates each message's value and feeds what comes out
here to :class:`~.detector.StreamingDetector`; the offline reader
(:func:`~.bag_reader.read_flight`) feeds a bag's messages in their arrival order.
"""
from __future__ import annotations

import heapq
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from .measurement import NS_PER_S, RESTART_JUMP_NS
from .parameters import ParameterSpec

#: Index of each input in a sample: x, u, x_M.
POSITION, COMMAND, FAULT_MODEL = range(3)
#: The detector node's ``pairing_queue`` (and the offline reader's): its default and range.
PAIRING_QUEUE = 1000
PAIRING_QUEUE_SPEC = ParameterSpec(1, 100000, 'samples waiting for their partners, at most')


class PairedSample(NamedTuple):
    """One sample for the detector: stamp (ns), x, u, x_M (m), q (Pa, or None)."""

    stamp: int
    x: float
    u: float
    x_m: float
    q: float | None
    commands_in_gap: int
    """Commands of the samples dropped since the last fed one that the Fault Model took."""


@dataclass
class PairingCounts:
    """The input the pairing did not feed, by why."""

    duplicates: int = 0
    out_of_order: int = 0
    unpaired: int = 0
    no_air_data: int = 0
    """Of the unpaired, the samples complete but for the air data."""
    restarts: int = 0


@dataclass
class Step:
    """What one input brought: a restart first (if any), the samples now complete, problems."""

    restart: str | None = None
    samples: list[PairedSample] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


class StampPairing:
    """Pairs x, u and x_M by exact stamp and hands them out in stamp order."""

    def __init__(self, names: Sequence[str], air_name: str, queue_limit: int,
                 air_data: bool = False) -> None:
        """``names``: the three inputs' (x, u, x_M) and the air data's, for the problems."""
        self._names = tuple(names)
        self._air_name = air_name
        self._queue_limit = queue_limit
        self._air_data = air_data
        self.counts = PairingCounts()
        self._pending: dict[int, list[float | None]] = {}
        self._order: list[int] = []                # heap of the pending stamps
        self._latest = [-1] * len(self._names)     # newest stamp of each input
        self._air: deque[tuple[int, float]] = deque()   # (stamp, q), stamps ascending
        # Air data stamped over RESTART_JUMP_NS before the latest: a new stream's if the
        # samples restart (queue_limit at most), else strays; stamps ascending.
        self._air_back: deque[tuple[int, float]] = deque()
        self._last_fed: int | None = None
        # Samples dropped since the last fed one: the inputs that came for each (the
        # latest queue_limit of them; of those before, the commands the Fault Model took).
        self._dropped: dict[int, list[bool]] = {}
        self._taken_before = 0
        # Inputs stamped over RESTART_JUMP_NS before the last fed sample: a new stream once
        # one of their samples is complete (queue_limit samples at most).
        self._back: dict[int, list[float | None]] = {}

    @property
    def air_data(self) -> bool:
        """Whether samples wait for air data; switching forgets the air data kept."""
        return self._air_data

    @air_data.setter
    def air_data(self, enabled: bool) -> None:
        if enabled != self._air_data:
            self._air.clear()           # air data kept before a switch is not the latest
            self._air_back.clear()
        self._air_data = enabled

    @property
    def latest_air(self) -> float | None:
        """Return the newest dynamic pressure kept (Pa), None if none."""
        return self._air[-1][1] if self._air else None

    @property
    def held(self) -> int:
        """Return the samples held: waiting, dropped or held back (3 queue_limit at most)."""
        return len(self._pending) + len(self._dropped) + len(self._back)

    def add(self, index: int, stamp: int, value: float) -> Step:
        """Take input ``index`` (0 x, 1 u, 2 x_M) of the sample stamped ``stamp`` (ns)."""
        step = Step()
        name = self._names[index]
        if self._last_fed is not None and stamp <= self._last_fed:
            if stamp < self._last_fed - RESTART_JUMP_NS:
                return self._hold_back(index, stamp, value, step)
            self._reject(step, 'duplicates' if stamp == self._last_fed else 'out_of_order',
                         f'{name}: stamp {stamp / NS_PER_S:.9f} s already passed')
            return step
        came = self._dropped.get(stamp)
        if came is not None:                    # a late partner of a dropped sample
            if came[index]:
                self._reject(step, 'duplicates', f'{name}: stamp {stamp / NS_PER_S:.9f} s twice')
            came[index] = True
            return step
        slot = self._pending.get(stamp)
        if slot is None:
            if stamp < self._latest[index]:
                self._reject(step, 'out_of_order',
                             f'{name}: stamp {stamp / NS_PER_S:.9f} s out of order')
                return step
            slot = self._pending[stamp] = [None] * len(self._names)
            heapq.heappush(self._order, stamp)
        elif slot[index] is not None:
            self._reject(step, 'duplicates', f'{name}: stamp {stamp / NS_PER_S:.9f} s twice')
            return step
        slot[index] = value
        self._latest[index] = max(self._latest[index], stamp)
        self._flush(step)
        return step

    def _hold_back(self, index: int, stamp: int, value: float, step: Step) -> Step:
        """Hold an input stamped long before the last fed sample; restart once one is complete."""
        name = self._names[index]
        slot = self._back.setdefault(stamp, [None] * len(self._names))
        if slot[index] is not None:
            self._reject(step, 'duplicates', f'{name}: stamp {stamp / NS_PER_S:.9f} s twice')
            return step
        slot[index] = value
        if None in slot:
            self._reject(step, 'out_of_order', f'{name}: stamp {stamp / NS_PER_S:.9f} s is'
                         f' {(self._last_fed - stamp) / NS_PER_S:.3f} s before the last fed'
                         ' sample: held (a new stream if a sample completes there)')
            if len(self._back) > self._queue_limit:
                del self._back[next(iter(self._back))]
            return step
        # The held inputs near it were the new stream's: not out of order after all (those
        # further off stay counted, and are forgotten).
        near = {s: held for s, held in self._back.items() if abs(s - stamp) <= RESTART_JUMP_NS}
        self.counts.out_of_order -= sum(v is not None for held in near.values()
                                        for v in held) - 1
        step.restart = self._restart(stamp)
        for early in sorted(near):
            self._pending[early] = near[early]
            heapq.heappush(self._order, early)
            for i, v in enumerate(near[early]):
                if v is not None:
                    self._latest[i] = max(self._latest[i], early)
        self._flush(step)
        return step

    def add_air(self, stamp: int, q: float) -> Step:
        """Take the dynamic pressure ``q`` (Pa) stamped ``stamp`` (ns); kept only with air data."""
        step = Step()
        if not self._air_data:
            return step
        if not self._air or stamp > self._air[-1][0]:
            self._air.append((stamp, q))
            self._flush(step)
        elif stamp >= self._air[-1][0] - RESTART_JUMP_NS:
            self._reject(step, 'out_of_order', f'{self._air_name}: stamp'
                         f' {stamp / NS_PER_S:.9f} s already passed')
        elif self._air_back and stamp <= self._air_back[-1][0] and (
                stamp >= self._air_back[-1][0] - RESTART_JUMP_NS):
            self._reject(step, 'out_of_order', f'{self._air_name}: stamp'
                         f' {stamp / NS_PER_S:.9f} s not after the one held before it')
        else:
            if self._air_back and stamp <= self._air_back[-1][0]:
                self._air_back.clear()          # jumped back again: those held were strays
            self._air_back.append((stamp, q))
            if len(self._air_back) > self._queue_limit:
                self._air_back.popleft()
            self._reject(step, 'out_of_order', f'{self._air_name}: stamp'
                         f' {stamp / NS_PER_S:.9f} s is'
                         f' {(self._air[-1][0] - stamp) / NS_PER_S:.3f} s before the latest:'
                         ' held (a new stream\'s if the samples restart)')
        return step

    def finish(self) -> Step:
        """Drop the samples still waiting, as unpaired: the streams ended (a bag's end)."""
        step = Step()
        self._flush(step, ended=True)
        return step

    def _reject(self, step: Step, counter: str, why: str) -> None:
        setattr(self.counts, counter, getattr(self.counts, counter) + 1)
        step.problems.append(why)

    def _restart(self, stamp: int) -> str:
        """Start afresh: the stamps went back (a bag replayed again)."""
        self.counts.restarts += 1
        why = (f'stamps jumped back from {self._last_fed / NS_PER_S:.3f} s to'
               f' {stamp / NS_PER_S:.3f} s: detector reset')
        self._pending.clear()
        self._order.clear()
        self._latest = [-1] * len(self._names)
        # Air data of the new stream may have come first (it is published first).
        self.counts.out_of_order -= len(self._air_back)
        self._air, self._air_back = self._air_back, deque()
        self._last_fed = None
        self._back = {}
        self._forget_dropped()
        return why

    def _air_at(self, stamp: int) -> float | None:
        """Return the latest dynamic pressure stamped at or before ``stamp`` (None: none came)."""
        while len(self._air) > 1 and self._air[1][0] <= stamp:
            self._air.popleft()
        return self._air[0][1] if self._air and self._air[0][0] <= stamp else None

    def _flush(self, step: Step, ended: bool = False) -> None:
        """Hand out the complete samples in stamp order; drop those that cannot complete."""
        air = self._air_data
        while self._order:
            stamp = self._order[0]
            slot = self._pending[stamp]
            # With air data, a sample waits for air data stamped at or after it.
            waiting = air and not (self._air and self._air[-1][0] >= stamp)
            q = self._air_at(stamp) if air and not waiting else None
            if None in slot or waiting or (air and q is None):
                absent = [i for i, v in enumerate(slot) if v is None]
                if (not ended and len(self._order) <= self._queue_limit
                        and all(self._latest[i] < stamp for i in absent)
                        and (absent or waiting)):
                    return
                missing = [self._names[i] for i in absent]
                if not missing:                 # complete but for the air data
                    self.counts.no_air_data += 1
                    why = ' (the streams ended)' if ended else ' (queue full)'
                    missing.append(self._air_name + (' stamped at or after it' + why
                                                     if waiting else ' stamped at or before it'))
                self._drop(stamp, [v is not None for v in slot])
                self._reject(step, 'unpaired', f'sample {stamp / NS_PER_S:.9f} s dropped: no '
                             + ', '.join(missing))
            else:
                step.samples.append(PairedSample(stamp, *slot, q, self._taken()))
                self._last_fed = stamp
                if self._back or self._air_back:    # the stream goes on: what was held
                    self._back.clear()              # back was stray
                    self._air_back.clear()
            heapq.heappop(self._order)
            del self._pending[stamp]

    def _drop(self, stamp: int, came: list[bool]) -> None:
        """Remember a dropped sample's inputs, for its late partners (queue_limit at most)."""
        self._dropped[stamp] = came
        if len(self._dropped) > self._queue_limit:
            oldest = next(iter(self._dropped))
            self._taken_before += self._dropped.pop(oldest)[FAULT_MODEL]

    def _taken(self) -> int:
        """Commands the Fault Model took since the last fed sample, forgotten once told."""
        if not self._dropped:
            return 0
        taken = self._taken_before + sum(came[FAULT_MODEL] for came in self._dropped.values())
        self._forget_dropped()
        return taken

    def _forget_dropped(self) -> None:
        self._dropped.clear()
        self._taken_before = 0
