"""
Bag player: a bag's messages, raw, on their recorded topics with the recorded timing.

    ros2 run hydrofdi_ros bag_player --ros-args -p bag:=runs/flight1 -p rate:=2.0

Parameters: ``bag`` (a directory or one ``.mcap`` file; an incomplete bag of a killed recorder is
played from what :mod:`hydrofdi_ros.bag_storage` recovers), ``rate`` (factor
on the recorded log-time spacing; 0 = as fast as possible), ``publish_clock``
(publish ``/clock`` from the log times, instead of any recorded ``/clock``),
``topics`` (the recorded topics to play, by relative or full name; all by
default), ``namespace`` (move the contract topics of the bag's one namespace there;
empty: as recorded), ``wait_timeout`` (s to wait for every topic to have a
subscriber) and ``start_delay`` (s more before the first message).

Nothing is lost by pacing: publishers are reliable and keep-all, as the
contract's subscribers are, and ``rate`` 0 plays at ``max_rate`` messages per
second (default 5000, which a Python subscriber keeps up with; waiting for
DDS acknowledgements instead is paced by the writer's heartbeat period, about
3 s with Fast DDS). At the end the player waits until every subscriber has
acknowledged every message, then exits 0.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock

from ..bag_reader import AIR_DATA, BagError, bag_namespaces, normalise_namespace, split_topic
from ..bag_storage import RawBag, open_bag
from ..parameters import ParameterError, ParameterSpec
from .bag_topics import message_class, topic_profile
from .common import FinishingNode, declare_parameters, declare_topics, ns_to_stamp, run_node

ACK_TIMEOUT = Duration(seconds=10)
Schedule = tuple[np.ndarray, np.ndarray, list[bytes]]
"""Log times (ns), publisher index and CDR bytes of every message, in log-time order."""

SPECS = {
    'bag': ParameterSpec(0, 0, 'bag to play: a rosbag2 directory or an .mcap file'),
    'rate': ParameterSpec(0.0, 1000.0, 'playback speed factor (0: as fast as possible)'),
    'max_rate': ParameterSpec(1.0, 1e6, 'messages per second when rate is 0'),
    'publish_clock': ParameterSpec(0, 1, 'publish /clock from the log times'),
    'namespace': ParameterSpec(0, 0, 'namespace for the contract topics (empty: as recorded)'),
    'wait_timeout': ParameterSpec(0.0, 3600.0, 'time to wait for subscribers, s'),
    'start_delay': ParameterSpec(0.0, 60.0, 'delay before the first message, s'),
}
DEFAULTS = {'bag': '', 'rate': 1.0, 'max_rate': 5000.0, 'publish_clock': False, 'namespace': '',
            'wait_timeout': 5.0, 'start_delay': 0.5}


class BagPlayer(FinishingNode):
    """Publishes every message of a bag in log-time order, then finishes."""

    node_name = 'bag_player'

    def __init__(self) -> None:
        super().__init__(self.node_name)
        self.params = declare_parameters(self, SPECS, DEFAULTS)
        # Which recorded topics to play, by relative name ('actuator/position') or
        # full name ('/clock'); [''] (the default) plays them all.
        self.topics = {t for t in declare_topics(self, [''], "topics to play ('': all)",
                                                 every=True) if t}
        if not self.params['bag']:
            raise ParameterError('bag must name a bag directory or .mcap file (-p bag:=DIR)')
        try:
            with open_bag(self.params['bag']) as bag:
                self.outputs, order = self._prepare(bag)
        except BagError as error:
            raise ParameterError(f'bag: {error}') from None
        self.log_ns, self.topic_index, self.data = order
        self.clock_pub = (self.create_publisher(Clock, '/clock', topic_profile('/clock'))
                          if self.params['publish_clock'] else None)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._play, daemon=True)
        self.thread.start()

    def _prepare(self, bag: RawBag) -> tuple[list[Publisher], Schedule]:
        """One publisher per playable topic, and the messages merged in log-time order."""
        for warning in bag.warnings:
            self.get_logger().warning(warning)
        target = self.params['namespace']
        namespaces = bag_namespaces(bag.topics)
        if target and len(namespaces) > 1:
            raise BagError(f'{bag.path}: namespace remap needs a bag of one namespace'
                           f' (it has {", ".join(ns or "/" for ns in namespaces)})')
        skip = {'/clock'} if self.params['publish_clock'] else set()
        raw = bag.messages(t for t in bag.topics if t not in skip)
        publishers, stamps, index, data = [], [], [], []
        for name, topic in raw.items():
            parts = split_topic(name)
            if self.topics and name not in self.topics and (parts is None
                                                            or parts[1] not in self.topics):
                continue
            # The actuator's contract topics and the air data move; another system's do not.
            moves = (parts is not None and bool(target)
                     and (parts[0] in namespaces or parts[1] == AIR_DATA))
            out = f'{normalise_namespace(target)}/{parts[1]}' if moves else name
            try:
                cls = message_class(topic.msgtype)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f'{name}: type {topic.msgtype!r} unknown; not played')
                continue
            index.append(np.full(len(topic.log_ns), len(publishers)))
            publishers.append(self.create_publisher(cls, out, topic_profile(
                parts[1] if parts else name)))
            stamps.append(topic.log_ns)
            data.extend(topic.data)
        if not publishers:
            raise BagError(f'{bag.path}: no playable topic')
        log_ns = np.concatenate(stamps)
        order = np.argsort(log_ns, kind='stable')
        return publishers, (log_ns[order], np.concatenate(index)[order],
                            [data[i] for i in order])

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.params['wait_timeout']
        while not self.stopping.is_set() and time.monotonic() < deadline:
            if all(p.get_subscription_count() for p in self.outputs):
                break
            time.sleep(0.02)
        alone = [p.topic_name for p in self.outputs if not p.get_subscription_count()]
        if alone:
            self.get_logger().info(f'playing without subscribers on: {", ".join(alone)}')
        self.stopping.wait(self.params['start_delay'])
        # A live node publishes it too (the Fault Model's x_M, the detector's outputs): its
        # subscribers get both (the detector counts the recorded x_M as duplicates).
        shared = [p.topic_name for p in self.outputs
                  if self.count_publishers(p.topic_name) > 1]
        if shared:
            self.get_logger().warning(
                f'other publishers on: {", ".join(shared)}; into live nodes, play their'
                ' inputs only (-p "topics:=[actuator/position, actuator/command,'
                ' plant/disconnected, air_data/dynamic_pressure]")')

    def _play(self) -> None:
        self._wait_for_subscribers()
        rate = self.params['rate']
        first = int(self.log_ns[0]) if len(self.log_ns) else 0
        start = time.monotonic()
        last_clock = None
        for k, (log_ns, topic) in enumerate(zip(self.log_ns.tolist(), self.topic_index.tolist())):
            if self.stopping.is_set():
                return
            due = (log_ns - first) / 1e9 / rate if rate > 0 else k / self.params['max_rate']
            delay = start + due - time.monotonic()
            if delay > 0:
                self.stopping.wait(delay)
            if self.clock_pub is not None and log_ns != last_clock:
                self.clock_pub.publish(Clock(clock=ns_to_stamp(log_ns)))
                last_clock = log_ns
            self.outputs[topic].publish(self.data[k])
        for publisher in self.outputs:
            publisher.wait_for_all_acked(ACK_TIMEOUT)
        self.get_logger().info(f'played {len(self.log_ns)} messages of {self.params["bag"]}')
        self.finish(0)

    def destroy_node(self) -> None:
        """Stop the playing thread before the publishers go."""
        self.stopping.set()
        self.thread.join(timeout=2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script ``bag_player``."""
    return run_node(BagPlayer, args)


if __name__ == '__main__':
    raise SystemExit(main())
