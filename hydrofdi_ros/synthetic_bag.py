"""Synthetic flights written straight to a rosbag2/MCAP directory (no ROS).

A stand-in for "a bag made by another tool": every sample is logged at its
sample time, through the ``rosbags`` writer, with the INTERFACE.md topics
under a chosen namespace. Used by the tests and the read benchmark.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
BOOL = 'std_msgs/msg/Bool'


@dataclass(frozen=True)
class SyntheticFlight:
    """What to write: a sine command, a lagging noisy position, optional extras."""

    duration: float = 10.0
    rate: float = 100.0
    start_ns: int = 1_700_000_000_000_000_000
    actuator: str = 'left_aileron'
    fault_model: bool = True
    ground_truth_time: float | None = None
    """Seconds from the start at which ``plant/disconnected`` turns true (None: never)."""
    ground_truth: bool = True
    """Write the ``plant/disconnected`` topic at all (1 Hz plus the instant of the fault)."""

    def stamps_ns(self) -> np.ndarray:
        """Sample stamps, ns."""
        n = int(round(self.duration * self.rate))
        return self.start_ns + np.round(np.arange(n) * (1e9 / self.rate)).astype(np.int64)

    def signals(self) -> tuple[np.ndarray, np.ndarray]:
        """(command u, measured position x) at each stamp, m."""
        t = (self.stamps_ns() - self.start_ns) / 1e9
        u = 0.01 * np.sin(2 * np.pi * 0.5 * t)
        x = 0.01 * np.sin(2 * np.pi * 0.5 * (t - 0.07)) + 1e-5 * np.cos(37.0 * t)
        return u, x


def joint_state(stamp_ns: int, name: str, position: float) -> bytes:
    """CDR bytes of a one-joint ``sensor_msgs/msg/JointState``."""
    t = TYPESTORE.types
    msg = t[JOINT_STATE](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](*divmod(stamp_ns, 10**9)),
            frame_id=''),
        name=[name], position=np.array([position], dtype=np.float64),
        velocity=np.empty(0), effort=np.empty(0))
    return bytes(TYPESTORE.serialize_cdr(msg, JOINT_STATE))


def boolean(value: bool) -> bytes:
    """CDR bytes of a ``std_msgs/msg/Bool``."""
    return bytes(TYPESTORE.serialize_cdr(TYPESTORE.types[BOOL](data=value), BOOL))


def write_synthetic_flight(path: Path | str, flight: SyntheticFlight = SyntheticFlight(),
                           namespaces: tuple[str, ...] = ('',)) -> Path:
    """Write ``flight`` under each namespace (e.g. ``''`` or ``'/left_aileron'``)."""
    path = Path(path)
    stamps = flight.stamps_ns()
    u, x = flight.signals()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for ns in namespaces:
            def conn(topic: str, msgtype: str):  # noqa: ANN202
                return writer.add_connection(f'{ns}/{topic}', msgtype, typestore=TYPESTORE)
            position = conn('actuator/position', JOINT_STATE)
            command = conn('actuator/command', JOINT_STATE)
            model = conn('fault_model/position', JOINT_STATE) if flight.fault_model else None
            truth = conn('plant/disconnected', BOOL) if flight.ground_truth else None
            fault_ns = (None if flight.ground_truth_time is None
                        else flight.start_ns + int(flight.ground_truth_time * 1e9))
            for k, stamp in enumerate(stamps.tolist()):
                writer.write(command, stamp, joint_state(stamp, flight.actuator, u[k]))
                writer.write(position, stamp, joint_state(stamp, flight.actuator, x[k]))
                if model is not None:
                    writer.write(model, stamp, joint_state(stamp, flight.actuator, u[k]))
                if truth is not None and (k % int(flight.rate) == 0 or (
                        fault_ns is not None and stamps[k - 1] < fault_ns <= stamp)):
                    writer.write(truth, stamp, boolean(fault_ns is not None and stamp >= fault_ns))
    return path
