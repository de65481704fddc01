"""
Vectorised CDR decoding of the few contract messages the offline tools read.

Only what the evaluator needs is decoded: the stamp and the actuator's position
of a ``sensor_msgs/msg/JointState`` (its one position, or in a message of several
joints the named joint's), the value of a ``std_msgs/msg/Bool``, and the
stamp and pressure of a ``sensor_msgs/msg/FluidPressure`` (the air data, few
messages: through rosbags).
Messages of one byte length and one layout (frame id, joint names) are decoded
together with numpy; any other message (big-endian, other layout) goes through
``rosbags``' own deserialiser, so the result is always what rosbags gives.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np
from rosbags.typesys import Stores, get_typestore

from .measurement import joint_index

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
BOOL = 'std_msgs/msg/Bool'
FLUID_PRESSURE = 'sensor_msgs/msg/FluidPressure'
_LITTLE_ENDIAN = b'\x00\x01'
_U32 = struct.Struct('<I')


class _Layout:
    """
    Offsets of a little-endian JointState, from one message's bytes.

    ``checks`` are the offsets of every length field that fixes the layout;
    ``names`` the byte span of the joint names, which must be equal too when there
    are several joints; ``position`` the offset of the position of ``joint`` (see
    :func:`decode_joint_states`), or None when there is none; ``unnamed`` whether
    none is the actuator's (no position at all, or none of this joint).
    """

    __slots__ = ('checks', 'names', 'position', 'unnamed')

    def __init__(self, raw: bytes, joint: str | None) -> None:
        checks = [12]
        pos = 16 + _U32.unpack_from(raw, 12)[0]          # after frame_id
        pos += -pos % 4
        checks.append(pos)
        joints = _U32.unpack_from(raw, pos)[0]
        pos += 4
        start = pos
        names: list[str] = []
        for _ in range(joints):
            checks.append(pos)
            size = _U32.unpack_from(raw, pos)[0]          # with its terminating NUL
            names.append(raw[pos + 4:pos + 3 + size].decode('utf-8', 'replace'))
            pos += 4 + size
            pos += -pos % 4
        checks.append(pos)
        count = _U32.unpack_from(raw, pos)[0]
        pos += 4
        pos += -(pos - 4) % 8                             # CDR aligns from after its header
        self.checks = checks
        self.names = (start, checks[-1]) if count > 1 else (0, 0)
        index = joint_index(names, count, joint)
        self.position = None if index is None else pos + 8 * index
        self.unnamed = index is None


def _stack(raws: Sequence[bytes], index: np.ndarray, length: int) -> np.ndarray:
    """Stack the messages ``raws[index]`` (all ``length`` bytes) as an (n, length) uint8 array."""
    return np.frombuffer(b''.join([raws[i] for i in index]), np.uint8).reshape(len(index), length)


def _field(rows: np.ndarray, offset: int, dtype: str) -> np.ndarray:
    size = np.dtype(dtype).itemsize
    return np.ascontiguousarray(rows[:, offset:offset + size]).view(dtype)[:, 0]


def _slow_joint_state(raw: bytes, joint: str | None) -> tuple[int, float, bool]:
    msg = TYPESTORE.deserialize_cdr(raw, JOINT_STATE)
    stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    index = joint_index(msg.name, len(msg.position), joint)
    return (stamp, float('nan') if index is None else float(msg.position[index]), index is None)


def decode_joint_states(raws: Sequence[bytes], joint: str | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Decode each message's header.stamp (ns, int64) and the actuator's position (float64).

    The position is a message's only one (of at most one name); in a message of one
    position per name, that of the one named ``joint``; else NaN. The third array
    marks the messages without the actuator's position (none at all, or none of
    ``joint``), as the nodes' ``joint_value`` refuses them.
    """
    n = len(raws)
    stamps = np.empty(n, np.int64)
    positions = np.empty(n, np.float64)
    unnamed = np.zeros(n, bool)
    lengths = np.fromiter(map(len, raws), np.int64, n)
    slow: list[int] = []
    for length in np.unique(lengths).tolist():
        index = np.flatnonzero(lengths == length)
        first = raws[index[0]]
        if length < 24 or first[:2] != _LITTLE_ENDIAN:
            slow.extend(index.tolist())
            continue
        layout = _Layout(first, joint)
        rows = _stack(raws, index, length)
        same = (rows[:, :4] == rows[0, :4]).all(axis=1)
        for offset in layout.checks:
            same &= (rows[:, offset:offset + 4] == rows[0, offset:offset + 4]).all(axis=1)
        begin, end = layout.names
        same &= (rows[:, begin:end] == rows[0, begin:end]).all(axis=1)
        slow.extend(index[~same].tolist())
        rows, index = rows[same], index[same]
        stamps[index] = (_field(rows, 4, '<i4').astype(np.int64) * 10**9
                         + _field(rows, 8, '<u4'))
        positions[index] = (np.nan if layout.position is None
                            else _field(rows, layout.position, '<f8'))
        unnamed[index] = layout.unnamed
    for i in slow:
        stamps[i], positions[i], unnamed[i] = _slow_joint_state(raws[i], joint)
    return stamps, positions, unnamed


def decode_bools(raws: Sequence[bytes]) -> np.ndarray:
    """Decode ``data`` of each ``std_msgs/msg/Bool`` (one byte after the CDR header)."""
    return np.fromiter((raw[4] != 0 for raw in raws), bool, len(raws))


def decode_fluid_pressures(raws: Sequence[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """(header.stamp in ns as int64, fluid_pressure in Pa as float64) per message."""
    msgs = [TYPESTORE.deserialize_cdr(raw, FLUID_PRESSURE) for raw in raws]
    return (np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs],
                     np.int64),
            np.array([m.fluid_pressure for m in msgs], np.float64))
