"""
Recorder: the contract topics, as received (raw CDR), to a rosbag2/MCAP directory.

    ros2 run hydrofdi_ros recorder --ros-args -r __ns:=/left_aileron -p output:=runs/flight1

Parameters: ``topics`` (default: every INTERFACE.md topic of the node's
namespace and the extensions ``detector/decisions`` and
``air_data/dynamic_pressure``, plus ``/diagnostics`` and ``/clock``), ``output`` (bag directory,
must not exist; default ``rosbag2_<date>-<time>``), ``split_duration`` (s of log
time per MCAP file), ``flush_period`` (s, steady clock), ``wait_timeout`` (s).

The contract topics are subscribed at start-up (their types are known), so a
publisher that waits for its subscribers (the plant simulator, the test rigs)
sees the recorder before its first sample; other topics are subscribed as soon
as they appear in the graph. Topics still without a publisher after
``wait_timeout`` are logged (but the air data, which a rig may lack), and
again at the end with the count per topic.

Status: ``/diagnostics`` carries the recorder's status (:mod:`.status`): the
bag's path, the messages recorded per topic and its matched links, so that the
plant simulator starts as soon as the recorder has matched it; WARN once
topics are still unmatched after ``wait_timeout``. The recorder records
``/diagnostics``, so its bag holds its own statuses too.

Log time is the node's clock at receipt (simulated time with use_sim_time;
messages received before the first ``/clock`` are logged at its time).
SIGINT or SIGTERM closes the bag (``metadata.yaml`` written) and exits 0.

Loss bound on SIGKILL: every file but the last is complete; the last one
keeps all its chunks but the open one, which is closed and written to the OS
every ``flush_period`` (and at 64 KiB). A SIGKILL thus loses the messages
received in the last ``flush_period`` (0.25 s by default), plus those still
queued in DDS; :mod:`hydrofdi_ros.bag_reader` recovers the rest.
"""
from __future__ import annotations

import time

import rclpy.logging
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness
from rosbags.interfaces import QosReliability, QosTime
from rosbags.rosbag2.errors import WriterError

from ..bag_reader import CONTRACT_TOPICS, OPTIONAL_TOPICS, split_topic
from ..bag_writer import SplitWriter
from ..cdr import TYPESTORE
from ..parameters import ParameterError, ParameterSpec
from .bag_topics import GLOBAL_TOPICS, message_class, topic_profile
from .common import declare_parameters, declare_topics, run_node
from .status import Level, StatusReporter

DEFAULT_TOPICS = [*CONTRACT_TOPICS, *GLOBAL_TOPICS]

SPECS = {
    'output': ParameterSpec(0, 0, 'bag directory to create (default rosbag2_<date>-<time>)'),
    'split_duration': ParameterSpec(0.1, 86400.0, 'log time per MCAP file, s'),
    'flush_period': ParameterSpec(0.01, 10.0, 'period of chunk flushes (steady clock), s'),
    'wait_timeout': ParameterSpec(0.0, 3600.0, 'time to wait for every topic to be matched, s'),
}
DEFAULTS = {'output': '', 'split_duration': 60.0, 'flush_period': 0.25, 'wait_timeout': 10.0}


def _expected(names: list[str]) -> list[str]:
    """``names`` but the optional contract topics (a rig may lack them: no warning)."""
    return [n for n in names if (split_topic(n) or ('', ''))[1] not in OPTIONAL_TOPICS]


def rosbags_qos(profile: QoSProfile) -> Qos:
    """Convert a rclpy QoS profile to rosbags. form (for ``offered_qos_profiles``)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory(profile.history.value), profile.depth,
               QosReliability(profile.reliability.value), QosDurability(profile.durability.value),
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


class Recorder(Node):
    """Subscribes raw to ``topics`` and writes every message to a :class:`SplitWriter`."""

    node_name = 'recorder'

    def __init__(self) -> None:
        super().__init__(self.node_name)
        params = declare_parameters(self, SPECS, DEFAULTS)
        self.topics = declare_topics(self, DEFAULT_TOPICS, 'topics to record')
        output = params['output'] or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        try:
            self.writer = SplitWriter(output, split_duration=params['split_duration'])
            self.writer.open()
        except WriterError as error:     # an existing bag, a path that cannot be made
            raise ParameterError(f'output: {error}') from None
        self.counts: dict[str, int] = {}
        self.early: list[tuple[Connection, bytes]] = []
        self.matched: set[str] = set()
        self.unmatched: list[str] = []
        self.pending = {self.resolve_topic_name(t): t for t in self.topics}
        self.deadline = time.monotonic() + params['wait_timeout']
        self.links: list[Subscription] = []
        self.status = StatusReporter(
            self, f'hydrofdi_ros recorder: {self.get_namespace().rstrip("/") or self.get_name()}',
            '', self._level, lambda: {'output': str(self.writer.path)}
            | {f'messages: {t}': str(n) for t, n in self.counts.items()},
            lambda: self.links)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.flush_timer = self.create_timer(params['flush_period'], self._tick, clock=steady)
        self._discover()
        self.get_logger().info(f'recording {len(self.topics)} topics to {self.writer.path}')

    def _tick(self) -> None:
        self._write_early(self.get_clock().now().nanoseconds)
        self.writer.flush()
        self._discover()

    def _discover(self) -> None:
        """Subscribe to every topic whose type is known; report the unmatched at the deadline."""
        graph = dict(self.get_topic_names_and_types())
        for name, given in list(self.pending.items()):
            relative = None if given.startswith('/') else given
            msgtype = (CONTRACT_TOPICS.get(relative) if relative else None) or GLOBAL_TOPICS.get(
                name) or next(iter(graph.get(name, [])), None)
            if msgtype is not None:
                del self.pending[name]
                self._subscribe(name, msgtype, relative or name)
        for name in self.counts:
            if name not in self.matched and self.count_publishers(name):
                self.matched.add(name)
        if self.deadline is not None and time.monotonic() >= self.deadline:
            self.deadline = None
            never = _expected(sorted(set(self.counts) - self.matched) + sorted(self.pending))
            if never:
                self.unmatched = never
                self.get_logger().warning(f'no publisher matched yet: {", ".join(never)}')
                self.status.changed()

    def _level(self) -> Level:
        never = [t for t in self.unmatched if t not in self.matched]
        if never:
            return DiagnosticStatus.WARN, f'no publisher matched yet: {", ".join(never)}'
        return DiagnosticStatus.OK, f'recording {len(self.counts)} topics'

    def _subscribe(self, name: str, msgtype: str, relative: str) -> None:
        if msgtype not in TYPESTORE.types:
            self.get_logger().error(f'{name}: type {msgtype} unknown to rosbags; not recorded')
            return
        profile = topic_profile(relative)
        connection = self.writer.add_connection(name, msgtype, typestore=TYPESTORE,
                                                offered_qos_profiles=[rosbags_qos(profile)])
        self.counts[name] = 0
        self.links.append(self.create_subscription(
            message_class(msgtype), name, lambda data, c=connection: self._write(c, data),
            profile, raw=True, **self.status.subscription_events()))

    def _write(self, connection: Connection, data: bytes) -> None:
        self.counts[connection.topic] += 1
        self.matched.add(connection.topic)
        now = self.get_clock().now().nanoseconds
        if not now:                 # simulated time, before the first /clock
            self.early.append((connection, data))
            return
        self._write_early(now)
        self.writer.write(connection, now, data)

    def _write_early(self, now: int) -> None:
        """Log the messages held for want of a clock at ``now`` (if there is a clock now)."""
        if now and self.early:
            for connection, data in self.early:
                self.writer.write(connection, now, data)
            self.early.clear()

    def destroy_node(self) -> None:
        """Close the bag (metadata.yaml) and log what was recorded."""
        if self.writer.storage is not None:
            for connection, data in self.early:      # no clock ever came
                self.writer.write(connection, 0, data)
            self.writer.close()
            recorded = ', '.join(f'{t}: {n}' for t, n in self.counts.items())
            # The context may be shut down (SIGINT): log without the node's rosout publisher.
            logger = rclpy.logging.get_logger(f'{self.get_name()}.bag')
            logger.info(f'closed {self.writer.path}; messages recorded: {recorded}')
            never = _expected(sorted(t for t in self.counts if t not in self.matched)
                              + sorted(self.pending))
            if never:
                logger.warning(f'never matched: {", ".join(never)}')
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script ``recorder``."""
    return run_node(Recorder, args)


if __name__ == '__main__':
    raise SystemExit(main())
