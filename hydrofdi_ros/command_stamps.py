"""
Which commands the Fault Model integrates, by their stamps (no ROS).

The Fault Model (eq. 18) integrates each command from its stamp to the next;
a command stamped at or before the previous one cannot be integrated and is
skipped. A jump back of more than :data:`~.measurement.RESTART_JUMP_NS` may
be a new stream (a bag replayed again, a rig's clock reset), or one stray
message (a stamp left at 0, an old message sent again): the command is held,
and the model restarts only when the next command follows it (stamped after
it, still that far before the previous one). A stray does not reset the
model, which would then integrate from its stamp and leave x_M off for the
samples after it. The Fault Model node applies this rule as commands arrive;
the offline reader applies it to a bag's commands in their arrival order.
"""
from __future__ import annotations

from typing import Generic, TypeVar

from .measurement import RESTART_JUMP_NS

T = TypeVar('T')

#: Verdicts on a command: integrate it; skip it (stamped at or before the previous one,
#: within RESTART_JUMP_NS); hold it (stamped further back); restart with the held one and it.
TAKE, SKIP, HOLD, RESTART = 'take', 'skip', 'hold', 'restart'


class CommandStamps(Generic[T]):
    """The rule above, one command at a time; ``payload`` is what the caller integrates."""

    def __init__(self) -> None:
        self._last: int | None = None
        self._held: tuple[int, T] | None = None

    @property
    def last(self) -> int | None:
        """Return the stamp (ns) of the last command taken, None before the first."""
        return self._last

    def take(self, stamp: int, payload: T) -> tuple[str, list[T]]:
        """Return the verdict on the command stamped ``stamp`` (ns), and what to integrate."""
        if self._last is None or stamp > self._last:
            self._last, self._held = stamp, None
            return TAKE, [payload]
        if stamp > self._last - RESTART_JUMP_NS:
            return SKIP, []
        held = self._held
        if held is not None and held[0] < stamp:
            self._last, self._held = stamp, None
            return RESTART, [held[1], payload]
        self._held = (stamp, payload)
        return HOLD, []
