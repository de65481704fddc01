"""
Which commands the Fault Model integrates, by their stamps (no ROS).

The Fault Model (eq. 18) integrates each command from its stamp to the next;
a command stamped at or before the previous one cannot be integrated and is
skipped. A jump back of more than :data:`~.measurement.RESTART_JUMP_NS` may
be a new stream (a bag replayed again, a rig's clock reset) or stray
messages (a stamp left at 0, old messages sent again):

- one such command is held; the model restarts only when the next command
  follows it (stamped after it), with both;
- the restart can be undone until the new stream passes the old stream's
  last stamp in order: a command stamped after that, more than
  :data:`RESUME_SPACINGS` of the old stream's last spacing after the new
  stream's last stamp (the old stream goes on, after old messages sent
  again), resumes the old stream, as if the others never came; one stamped
  closer confirms the restart for good. What the caller kept at the restart
  (its model) comes back with the verdict, to restore or let go. Restarts
  within a restart stack up; a command resumes the latest stream it follows.
  A new stream that passes the old one's end after a gap, or at a sample
  period over RESUME_SPACINGS times the old one's, resumes it too (wrongly:
  x_M off for a few loop time constants).

Strays do not reset the model, which would then integrate from their stamps
and leave x_M off for the samples after them, while the detector, which
restarts only on a complete sample of such stamps (:mod:`.pairing`), went
on: a false fault flag. The Fault Model node applies the rule as commands
arrive; the offline reader applies it to a bag's commands in arrival order.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from .measurement import RESTART_JUMP_NS

T = TypeVar('T')
S = TypeVar('S')

#: Verdicts on a command: integrate it; skip it (stamped at or before the previous one,
#: within RESTART_JUMP_NS); hold it (stamped further back); restart with the held one and
#: it; resume the stream from before a restart (the caller restores what it kept) with it;
#: integrate it, which confirms a restart for good (what was kept at it is let go).
TAKE, SKIP, HOLD, RESTART, RESUME, CONFIRM = 'take', 'skip', 'hold', 'restart', 'resume', 'confirm'
#: A command that passes the old stream's end resumes it if it is more than this many of the
#: old stream's last spacing after the new stream's last stamp (a burst of old commands
#: ending just before the old stream's end, then the old stream: a jump), else the restart
#: holds (a new stream passing in order).
RESUME_SPACINGS = 2.0


@dataclass(frozen=True)
class Verdict(Generic[T, S]):
    """What to do with a command: ``kind``, the payloads to integrate, what was kept."""

    kind: str
    commands: list[T]
    kept: S | None = None
    """On RESUME, the caller's state kept at the restart undone, to restore; on CONFIRM,
    the one kept at the restart confirmed; else None."""


@dataclass(frozen=True)
class _Before(Generic[S]):
    """The stream before an undone-able restart: its last stamp and spacing (ns), the state."""

    last: int
    spacing: int
    kept: S


class CommandStamps(Generic[T, S]):
    """The rule above, one command at a time; ``payload`` is what the caller integrates."""

    def __init__(self) -> None:
        self._last: int | None = None
        self._held: tuple[int, T] | None = None
        self._spacing = RESTART_JUMP_NS          # between the last two commands taken
        # The streams before each undone-able restart, oldest first; their last stamps
        # descend (a new stream is stamped before the one it left).
        self._before: list[_Before[S]] = []

    @property
    def last(self) -> int | None:
        """Return the stamp (ns) of the last command taken, None before the first."""
        return self._last

    @property
    def depth(self) -> int:
        """Return the restarts that may still be undone."""
        return len(self._before)

    @property
    def oldest_kept(self) -> S | None:
        """Return the state kept at the oldest restart that may still be undone, None if none."""
        return self._before[0].kept if self._before else None

    def take(self, stamp: int, payload: T, keep: Callable[[], S]) -> Verdict[T, S]:
        """
        Return the verdict on the command stamped ``stamp`` (ns).

        ``keep`` is called at a restart, before the caller restarts: what it returns (the
        model, say) comes back with the RESUME that undoes that restart.
        """
        last = self._last
        if last is None or stamp > last:
            if last is not None:
                self._spacing = stamp - last
            self._last, self._held = stamp, None
            passed = next((i for i, before in enumerate(self._before) if stamp > before.last),
                          None)
            if passed is None:
                return Verdict(TAKE, [payload])
            before = self._before[passed]
            del self._before[passed:]           # resumed (a jump), or confirmed (in order)
            jump = self._spacing > RESUME_SPACINGS * before.spacing
            return Verdict(RESUME if jump else CONFIRM, [payload], before.kept)
        if stamp > last - RESTART_JUMP_NS:
            return Verdict(SKIP, [])
        held = self._held
        if held is not None and held[0] < stamp:
            self._before.append(_Before(last, self._spacing, keep()))
            self._spacing = stamp - held[0]
            self._last, self._held = stamp, None
            return Verdict(RESTART, [held[1], payload])
        self._held = (stamp, payload)
        return Verdict(HOLD, [])
