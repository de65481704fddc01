"""The rod position sensor: Gaussian noise, optional quantisation, and what a reading is."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Largest |position| (m) of a reading: the rod position, the command and x_M. Control-surface
#: actuators stroke tens of millimetres; a value beyond a metre is a broken message (a value
#: in the wrong unit, garbage), which would otherwise drive the energy terms to overflow.
MAX_READING = 1.0

#: Largest |position| (m) that is not warned about: control-surface actuators stroke tens of
#: millimetres, so values beyond it were most likely sent in millimetres (INTERFACE.md: metres).
PLAUSIBLE_STROKE = 0.1

#: Nanoseconds per second: stamps are integer nanoseconds (``builtin_interfaces/Time``).
NS_PER_S = 1_000_000_000

#: A stamp this far (ns) before the latest one means the source restarted (a clock reset, a
#: bag replayed again): the nodes restart their models there, the offline tools refuse it.
RESTART_JUMP_NS = NS_PER_S

#: The actuator's joint name in JointState messages (``actuator_id``) unless set: the nodes'
#: default, and the offline tools' for picking it out of messages of several joints.
DEFAULT_ACTUATOR_ID = 'actuator'


def joint_index(names: Sequence[str], positions: int, joint: str | None) -> int | None:
    """
    Return which of a JointState's ``positions`` is the actuator's, or None if none is.

    The only one, of at most one name; in a message of one position per name (a
    ``ros2_control`` joint state broadcaster's), that of the one name ``joint``. The
    nodes (``joint_value``) and the offline decoding (``cdr``) share this rule.
    """
    if positions == 1 and len(names) <= 1:
        return 0
    if positions > 1 and len(names) == positions and joint is not None and names.count(joint) == 1:
        return list(names).index(joint)
    return None


def is_reading(value: np.ndarray | float) -> np.ndarray | bool:
    """Return whether ``value`` (m) can be a position reading: finite, within ±MAX_READING."""
    return np.abs(value) <= MAX_READING


def measure(position: np.ndarray, noise_std: float | np.ndarray, quantisation: float | np.ndarray,
            rng: np.random.Generator) -> np.ndarray:
    """
    Noisy, quantised samples y = q·round((x + n)/q), n ~ N(0, σ²); q = 0 means none.

    ``noise_std`` and ``quantisation`` (m) broadcast against the leading axis of
    ``position`` (one value per flight condition).
    """
    x = np.asarray(position, dtype=float)
    shape = (-1,) + (1,) * (x.ndim - 1)
    sigma = (np.reshape(np.asarray(noise_std, dtype=float), shape) if np.ndim(noise_std)
             else noise_std)
    q = (np.reshape(np.asarray(quantisation, dtype=float), shape) if np.ndim(quantisation)
         else quantisation)
    y = x + sigma * rng.standard_normal(x.shape)
    q = np.broadcast_to(q, y.shape)
    return np.where(q > 0.0, np.round(y / np.where(q > 0.0, q, 1.0)) * q, y)
