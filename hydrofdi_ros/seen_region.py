"""
The seen region of a load reference: where, and how fast, it has seen the rod move, each way.

The tuned statistic's signature model (:mod:`.tuned_statistic`) is linear in
its load parameters and fitted on past data; beyond the motions it was fitted on it
extrapolates, and the error of extrapolating a misspecified model is not in
the fit's covariance. Measured: a first step 3 mm beyond the positions the
reference had seen moving that way was predicted 3-4 times too large (the
soft and the leaky plants, paper grid at 0.01 s, 13 kN, 8 mm: false alarms);
a stroke at 26 mm/s, 2.5 times the fastest the reference had seen that way,
had its nuisance predicted at 66-115 µm where the flight had 4-12 µm (our
plant, random seed 107, a 0.01 s roll: a false alarm).

The region is, per direction of motion, the interval of the positions x̄ of
the reference's samples moving faster than SEEN_SPEED that way, widened by
SEEN_MARGIN of its length on each side, and the speeds from SEEN_SPEED to the
fastest of them, widened by SPEED_MARGIN of that interval (about twice the
fastest). It is kept per 1 s block of the reference, for a fixed number of
blocks (the reference's memory), so that it forgets with the reference. Within
OFFSET_MARGIN of the positions (the speeds as above) a motion beyond the region
is still tested, against the part of the load that does not depend on the
position.
"""
from __future__ import annotations

import numpy as np

#: Speed (m/s) above which a sample counts as moving, up (v > 0) or down.
SEEN_SPEED = 1e-3
#: Widening of each direction's position interval, as a fraction of its length.
SEEN_MARGIN = 0.1
#: Widening of each direction's position interval (as a fraction of its length) within which a
#: motion beyond the region is still tested, against the load's position-independent part
#: only (see tuned_statistic.POSITION_LOAD_ERROR); SEEN_MARGIN turns that off.
OFFSET_MARGIN = 0.5
#: Widening of each direction's speed interval (SEEN_SPEED to the fastest seen), as a
#: fraction of its length. 0.1 cost detections on our plant's random seeds 7 and 17 (SNR
#: >= 10 within 10 s 19 -> 18 of 19, 14 -> 13 of 16: post-fault strokes faster than any
#: before); 1.0 none of them, and it still stops the 2.7x stroke of seed 107.
SPEED_MARGIN = 1.0
#: (lo, hi, fastest) up, then (lo, hi, fastest) down, of a block with no motion: contains
#: nothing.
EMPTY = (np.inf, -np.inf, -np.inf, np.inf, -np.inf, -np.inf)


def block_range(used: np.ndarray, xbar: np.ndarray, v: np.ndarray) -> tuple:
    """Return (lo, hi, fastest) of a block's used samples moving up, then down."""
    out = []
    for moving in (used & (v > SEEN_SPEED), used & (v < -SEEN_SPEED)):
        out += [np.where(moving, xbar, np.inf).min(axis=0),
                np.where(moving, xbar, -np.inf).max(axis=0),
                np.where(moving, abs(v), -np.inf).max(axis=0)]
    return tuple(out)


def merge_ranges(a: tuple, b: tuple) -> tuple:
    """Return the (lo, hi, fastest) ranges of two blocks' samples together."""
    return tuple(np.minimum(p, q) if j % 3 == 0 else np.maximum(p, q)
                 for j, (p, q) in enumerate(zip(a, b)))


class SeenRegion:
    """The positions and speeds a reference has seen, each way, over its last ``blocks``."""

    def __init__(self, shape: tuple[int, ...], blocks: int) -> None:
        # Per block, newest last: (lo, hi, fastest) up, then (lo, hi, fastest) down.
        empty = np.reshape(EMPTY, (6,) + (1,) * len(shape))
        self._blocks = np.repeat(empty[None], blocks, axis=0) + np.zeros(shape)
        self.bounds = self.offset_bounds = tuple(self._blocks[0])

    def add(self, block: tuple) -> None:
        """Add a block that joins the reference (from :func:`block_range`); drop the oldest."""
        self._blocks[:-1] = self._blocks[1:]
        self._blocks[-1] = block
        lows, highs = self._blocks[:, 0::3].min(axis=0), self._blocks[:, 1::3].max(axis=0)
        fastest = self._blocks[:, 2::3].max(axis=0)
        fast_up, fast_down = fastest + SPEED_MARGIN * (fastest - SEEN_SPEED)
        self.bounds, self.offset_bounds = (
            (lo_up[()], hi_up[()], fast_up[()], lo_down[()], hi_down[()], fast_down[()])
            for (lo_up, lo_down), (hi_up, hi_down) in (
                (lows - m * (highs - lows), highs + m * (highs - lows))
                for m in (SEEN_MARGIN, OFFSET_MARGIN)))

    def contains(self, xbar: np.ndarray, v: np.ndarray, offset: bool = False) -> np.ndarray:
        """
        Return whether the motion (position x̄, speed v) lies in the region (or is slow).

        With ``offset``, in the region widened by OFFSET_MARGIN instead.
        """
        lo_up, hi_up, fast_up, lo_down, hi_down, fast_down = (
            self.offset_bounds if offset else self.bounds)
        inside_up = (xbar >= lo_up) & (xbar <= hi_up) & (v <= fast_up)
        inside_down = (xbar >= lo_down) & (xbar <= hi_down) & (-v <= fast_down)
        return (inside_up | (v <= SEEN_SPEED)) & (inside_down | (v >= -SEEN_SPEED))
