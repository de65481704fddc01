"""
Synthetic flights written straight to a rosbag2/MCAP directory (no ROS).

A stand-in for "a bag made by another tool": every sample is logged at its
sample time, through the ``rosbags`` writer, with the INTERFACE.md topics
under a chosen namespace. Used by the tests and the read benchmark.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from .bag_reader import AIR_DATA
from .cdr import BOOL, FLUID_PRESSURE, JOINT_STATE, TYPESTORE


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


def _header(stamp_ns: int) -> object:
    """Return a ``std_msgs/msg/Header`` stamped ``stamp_ns``, without a frame."""
    t = TYPESTORE.types
    return t['std_msgs/msg/Header'](
        stamp=t['builtin_interfaces/msg/Time'](*divmod(stamp_ns, 10**9)), frame_id='')


def joint_state(stamp_ns: int, name: str, position: float) -> bytes:
    """CDR bytes of a one-joint ``sensor_msgs/msg/JointState``."""
    msg = TYPESTORE.types[JOINT_STATE](
        header=_header(stamp_ns), name=[name], position=np.array([position], dtype=np.float64),
        velocity=np.empty(0), effort=np.empty(0))
    return bytes(TYPESTORE.serialize_cdr(msg, JOINT_STATE))


def fluid_pressure(stamp_ns: int, pressure: float) -> bytes:
    """CDR bytes of a ``sensor_msgs/msg/FluidPressure`` (the air data), Pa."""
    msg = TYPESTORE.types[FLUID_PRESSURE](header=_header(stamp_ns),
                                          fluid_pressure=float(pressure), variance=0.0)
    return bytes(TYPESTORE.serialize_cdr(msg, FLUID_PRESSURE))


def boolean(value: bool) -> bytes:
    """CDR bytes of a ``std_msgs/msg/Bool``."""
    return bytes(TYPESTORE.serialize_cdr(TYPESTORE.types[BOOL](data=value), BOOL))


@dataclass(frozen=True)
class BagSignals:
    """Per-sample arrays to write, each message logged at its sample stamp."""

    stamps_ns: np.ndarray
    command: np.ndarray
    position: np.ndarray
    fault_model: np.ndarray | None = None
    """x_M on ``fault_model/position`` (None: no such topic)."""
    disconnected: np.ndarray | None = None
    """Ground truth per sample; written on ``plant/disconnected`` once a second and when
    it changes (None: no such topic)."""
    online_fault: np.ndarray | None = None
    """The online detector's flag per sample on ``detector/fault`` (None: no such topic)."""
    decisions: np.ndarray | None = None
    """The online detector's flag per sample on ``detector/decisions``, this project's
    extension of INTERFACE.md v1 (None: no such topic, as in a bag of another tool); when
    shorter than the samples, those of the last samples (a recorder subscribed late)."""
    dynamic_pressure: np.ndarray | None = None
    """The air data per sample on ``air_data/dynamic_pressure``, Pa, another extension
    (None: no such topic; NaN: no message at that sample)."""


def write_bag(path: Path | str, signals: BagSignals, actuator: str = 'left_aileron',
              namespaces: tuple[str, ...] = ('',)) -> Path:
    """Write ``signals`` under each namespace (e.g. ``''`` or ``'/left_aileron'``)."""
    path = Path(path)
    s = signals
    stamps = s.stamps_ns.tolist()
    second = ((s.stamps_ns - s.stamps_ns[0]) // 10**9).tolist()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for ns in namespaces:
            def conn(topic: str, msgtype: str, present: object = True):  # noqa: ANN202
                return (None if present is None else
                        writer.add_connection(f'{ns}/{topic}', msgtype, typestore=TYPESTORE))
            position = conn('actuator/position', JOINT_STATE)
            command = conn('actuator/command', JOINT_STATE)
            model = conn('fault_model/position', JOINT_STATE, s.fault_model)
            truth = conn('plant/disconnected', BOOL, s.disconnected)
            fault = conn('detector/fault', BOOL, s.online_fault)
            decisions = conn('detector/decisions', BOOL, s.decisions)
            air = conn(AIR_DATA, FLUID_PRESSURE, s.dynamic_pressure)
            missed = 0 if s.decisions is None else len(stamps) - len(s.decisions)
            for k, stamp in enumerate(stamps):
                if air is not None and not np.isnan(s.dynamic_pressure[k]):
                    writer.write(air, stamp, fluid_pressure(stamp, s.dynamic_pressure[k]))
                writer.write(command, stamp, joint_state(stamp, actuator, s.command[k]))
                writer.write(position, stamp, joint_state(stamp, actuator, s.position[k]))
                if model is not None:
                    writer.write(model, stamp, joint_state(stamp, actuator, s.fault_model[k]))
                if truth is not None and (k == 0 or second[k] != second[k - 1]
                                          or s.disconnected[k] != s.disconnected[k - 1]):
                    writer.write(truth, stamp, boolean(bool(s.disconnected[k])))
                if fault is not None:
                    writer.write(fault, stamp, boolean(bool(s.online_fault[k])))
                if decisions is not None and k >= missed:
                    writer.write(decisions, stamp, boolean(bool(s.decisions[k - missed])))
    return path


def write_synthetic_flight(path: Path | str, flight: SyntheticFlight = SyntheticFlight(),
                           namespaces: tuple[str, ...] = ('',)) -> Path:
    """Write ``flight`` under each namespace (e.g. ``''`` or ``'/left_aileron'``)."""
    stamps = flight.stamps_ns()
    u, x = flight.signals()
    fault_ns = (None if flight.ground_truth_time is None
                else flight.start_ns + int(flight.ground_truth_time * 1e9))
    truth = None
    if flight.ground_truth:
        truth = np.zeros(len(stamps), bool) if fault_ns is None else stamps >= fault_ns
    return write_bag(path, BagSignals(stamps, u, x, fault_model=u if flight.fault_model else None,
                                      disconnected=truth),
                     flight.actuator, namespaces)
