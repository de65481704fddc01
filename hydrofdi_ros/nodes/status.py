"""
A node's status on ``/diagnostics``, and what it says of the node's matched links.

Each hydrofdi_ros node that takes input publishes one ``DiagnosticStatus`` at
about 1 Hz and whenever its level or message changes. Besides the node's own
key/values, the status names the node (``node``: its fully qualified name)
and, for each of its subscriptions and signal publishers, how many endpoints
DDS has matched with it (``publishers matched: <topic>``, ``subscribers
matched: <topic>``, full topic names). A link is up only once both of its ends
have matched each other: a publisher that sees its subscriber does not mean the
subscriber has matched the publisher yet (each side matches on the discovery
data it receives), and a volatile subscriber loses what was sent before. The
plant simulator waits for these keys before its first sample
(``wait_for_pipeline``).
"""
from __future__ import annotations

from typing import Callable, Collection, Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

PERIOD_S = 1.0
NODE_KEY = 'node'
PUBLISHERS_MATCHED = 'publishers matched: '
SUBSCRIBERS_MATCHED = 'subscribers matched: '

Level = tuple[bytes, str]
"""A status's level (DiagnosticStatus.OK, ...) and message."""
Counts = dict[tuple[str, str], int]
"""Matched counts keyed by (``'publishers'`` or ``'subscribers'``, full topic name)."""
Ends = tuple[list[str], list[str]]
"""A topic's publishers and subscribers, one node name per endpoint."""


class StatusReporter:
    """
    Publish one node's status on ``/diagnostics``.

    ``level()`` gives the level and message now, ``values()`` the node's own
    key/values; ``links()`` the subscriptions and publishers whose matching the
    status reports (called at each publication: a node may subscribe late).
    """

    def __init__(self, node: Node, name: str, hardware_id: str, level: Callable[[], Level],
                 values: Callable[[], Mapping[str, str]],
                 links: Callable[[], Iterable[Subscription | Publisher]]) -> None:
        self._node, self._name, self._hardware_id = node, name, hardware_id
        self._level, self._values, self._links = level, values, links
        self._shown: Level | None = None
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        node.create_timer(PERIOD_S, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def subscription_events(self) -> dict:
        """
        Keyword arguments for ``create_subscription``: publish on every match change.

        The plant simulator waits for the matched counts, so each goes out at once.
        """
        return {'event_callbacks': SubscriptionEventCallbacks(matched=lambda _: self.publish())}

    def publisher_events(self) -> dict:
        """Keyword arguments for ``create_publisher``: publish on every match change."""
        return {'event_callbacks': PublisherEventCallbacks(matched=lambda _: self.publish())}

    def changed(self) -> None:
        """Publish now if the level or the message changed since the last status."""
        if self._level() != self._shown:
            self.publish()

    def publish(self) -> None:
        """Publish the status now."""
        level, message = self._shown = self._level()
        values = {NODE_KEY: self._node.get_fully_qualified_name(), **self._values()}
        for link in self._links():
            if isinstance(link, Subscription):
                values[PUBLISHERS_MATCHED + link.topic_name] = str(link.get_publisher_count())
            else:
                values[SUBSCRIBERS_MATCHED + link.topic_name] = str(link.get_subscription_count())
        status = DiagnosticStatus(level=level, name=self._name, message=message,
                                  hardware_id=self._hardware_id,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(array)


def matched_counts(status: DiagnosticStatus) -> tuple[str, Counts]:
    """
    Return the node a status is from ('' if it does not say) and its matched counts.

    Counts are keyed by (``'publishers'`` or ``'subscribers'``, full topic name).
    """
    node, counts = '', {}
    for kv in status.values:
        if kv.key == NODE_KEY:
            node = kv.value
        for kind, prefix in (('publishers', PUBLISHERS_MATCHED),
                             ('subscribers', SUBSCRIBERS_MATCHED)):
            if kv.key.startswith(prefix) and kv.value.isdigit():
                counts[kind, kv.key[len(prefix):]] = int(kv.value)
    return node, counts


def topic_ends(topic: str, publishers: Iterable[str], subscribers: Iterable[str],
               reports: Mapping[str, Counts]) -> Ends:
    """
    Return ``topic``'s ends: those of the graph, and those that only a report names.

    A node's endpoints are discovered one by one: a node may be in the graph
    with some of its endpoints and not yet others. Its report lists all its
    links, so a reporting node whose report names a link on ``topic`` counts
    as an end of it even before the graph shows that endpoint.
    """
    ends: Ends = (list(publishers), list(subscribers))
    for names, kind in zip(ends, ('subscribers', 'publishers')):
        names += sorted(node for node, counts in reports.items()
                        if (kind, topic) in counts and node not in names)
    return ends


def unmatched_links(me: str, ends: Mapping[str, Ends], reports: Mapping[str, Counts],
                    own: Mapping[str, int], settled: Collection[str]) -> list[str]:
    """
    Return the links not yet matched both ways, as ``node (kind of topic)``.

    ``ends`` are each topic's ends (:func:`topic_ends`), ``reports`` the
    counts of the nodes that report (:func:`matched_counts`), ``own`` the
    subscribers matched by ``me``'s own publishers, per topic. A node that
    does not report a link (no report, or one without that link: another
    project's detector) is taken as matched once it is in ``settled``.
    """
    missing = []
    for topic, (publishers, subscribers) in ends.items():
        for kind, nodes, needed in (('publishers', subscribers, len(publishers)),
                                    ('subscribers', publishers, len(subscribers))):
            for node in dict.fromkeys(nodes):
                count = reports.get(node, {}).get((kind, topic))
                if node == me or (count is None and node in settled):
                    continue
                if count is None or count < needed:
                    missing.append(f'{node} ({kind} of {topic})')
        if topic in own and own[topic] < len(subscribers):
            missing.append(f'{me} (subscribers of {topic})')
    return missing
