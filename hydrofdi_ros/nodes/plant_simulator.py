"""
Plant simulator node: plays a precomputed flight, sample by sample, at its time.

The flight (measured position, command, ground truth) comes from
:func:`hydrofdi_ros.scenario.simulate`, computed at start-up, so a run is
deterministic for a seed. With ``publish_clock`` the node also publishes
``/clock`` (simulated time: stamps are the sample times from 0); otherwise the
stamps are the start-up time plus the sample times. ``time_scale`` sets the
speed: 1 real time, 2 twice as fast, 0 as fast as the subscribers take the
samples (the signal QoS is keep-all, so nothing is lost). The node exits by
itself when the flight is over, unless ``keep_alive`` is set.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Bool

from ..bag_reader import AIR_DATA, DECISIONS
from ..parameters import ACTUATOR_PARAMETER_SPECS, ActuatorParameters, ParameterSpec
from ..manoeuvres import MANOEUVRES
from ..measurement import DEFAULT_ACTUATOR_ID
from ..plant import PLANT_PARAMETER_SPECS, PlantParameters
from ..scenario import LOAD_FORMS, SCENARIO_PARAMETER_SPECS, Scenario, simulate
from .common import (ACTUATOR_ID_SPEC, LATCHED_QOS, NS_PER_S, SIGNAL_QOS,
                     ChoiceSpec, FinishingNode, declare_parameters, joint_state, ns_to_stamp,
                     run_node, sec_to_ns)
from .status import Ends, matched_counts, topic_ends, unmatched_links

#: The scenario's parameters: the numeric ones of the core and its two choices.
SCENARIO_SPECS = {
    'manoeuvre': ChoiceSpec(0, 0, 'shape of the command', MANOEUVRES),
    'load_form': ChoiceSpec(0, 0, 'form of the aerodynamic load', LOAD_FORMS),
    **SCENARIO_PARAMETER_SPECS,
}
NODE_PARAMETER_SPECS = {
    'actuator_id': ACTUATOR_ID_SPEC,
    'time_scale': ParameterSpec(0.0, 1e6, 'flight speed against real time: 1 real time,'
                                ' >1 faster, 0 as fast as the subscribers take it'),
    'publish_clock': ParameterSpec(0, 1, 'publish /clock with the sample times (simulated time)'),
    'wait_for_pipeline': ParameterSpec(0, 1, 'start only once a fault model and a detector'
                                       ' are up and every link of the pipeline is matched'
                                       ' both ways'),
    'keep_alive': ParameterSpec(0, 1, 'stay up when the flight is over'),
    'load_rate': PLANT_PARAMETER_SPECS['load_rate'],
}
NODE_DEFAULTS = {'actuator_id': DEFAULT_ACTUATOR_ID, 'time_scale': 1.0, 'publish_clock': False,
                 'wait_for_pipeline': False, 'keep_alive': False, 'load_rate': 0.0}

#: Samples published per timer tick when running as fast as possible.
BATCH = 50
#: The pipeline's signal topics: a link is up once both of its ends have matched each other.
PIPELINE_TOPICS = ('actuator/position', 'actuator/command', 'fault_model/position')
#: The topics whose links the plant waits for: the pipeline's; the air data, which a
#: detector with ``use_dynamic_pressure`` and a recorder otherwise lose from the start (CI
#: once lost a recorder the first 1.9 s of it; a detector always subscribes to it, so the
#: plant need not know whether it takes it); and the decisions, which a recorder keeps one
#: by one for the offline agreement. ΔE_S and r, for plots only, are not waited for.
WAITED_TOPICS = (*PIPELINE_TOPICS, AIR_DATA, DECISIONS)
#: A detector publishes this (INTERFACE.md).
DECISION_TOPIC = 'detector/fault'
#: Grace for a node on those topics that does not report its matching on /diagnostics
#: (``ros2 topic echo``, another project's recorder): it is taken as matched this long after
#: it is first seen.
#: DDS matches each side of a link on its own discovery data, and a volatile subscriber
#: loses what was sent before: with 0.5 s, under load on two cores, a detector without the
#: report missed up to the first 98 samples in 3 of 38 live-record runs.
SETTLE_S = 2.0
#: How often the plant checks the pipeline, and logs what it still waits for.
CHECK_S = 0.05
WAIT_LOG_S = 5.0
ACK_TIMEOUT = Duration(seconds=10)


def full_name(name: str, namespace: str) -> str:
    """Return a node's fully qualified name from its name and namespace."""
    return namespace.rstrip('/') + '/' + name


def end_name(end: TopicEndpointInfo) -> str:
    """Return the fully qualified name of the node of a graph endpoint."""
    return full_name(end.node_name, end.node_namespace)


def pipeline_present(ends: Mapping[str, Ends], detectors: Iterable[str]) -> bool:
    """
    Return whether a fault model and a detector are up, with every input subscribed.

    ``ends`` are the pipeline topics' ends (relative names, :func:`.status.topic_ends`),
    ``detectors`` the publishers of the decision. A fault model publishes x_M and
    subscribes the command; a detector publishes the decision and subscribes all
    three signals. A recorder subscribes them too: counting subscribers alone, it
    would stand in for a detector that the plant has not discovered yet.
    """
    detectors = list(detectors)
    models = ends['fault_model/position'][0]
    return bool(detectors and models) and all(
        node in ends['actuator/command'][1] for node in models) and all(
        node in ends[topic][1] for node in detectors for topic in PIPELINE_TOPICS)


class PlantSimulator(FinishingNode):
    """
    Publish ``actuator/position``, ``actuator/command`` and ``plant/disconnected``.

    And the air data ``air_data/dynamic_pressure`` (the scenario's dynamic
    pressure, scaled by max(0, 1 + ``load_rate``·t) with the whole load: a
    flight that decelerates; an extension of INTERFACE.md v1).
    """

    node_name = 'plant_simulator'

    def __init__(self) -> None:
        super().__init__(self.node_name)
        actuator = declare_parameters(self, ACTUATOR_PARAMETER_SPECS,
                                      ActuatorParameters().to_mapping())
        scenario = declare_parameters(self, SCENARIO_SPECS,
                                      dataclasses.asdict(Scenario()))
        options = declare_parameters(self, NODE_PARAMETER_SPECS, NODE_DEFAULTS)
        self._flight = simulate(Scenario.from_mapping(scenario),
                                ActuatorParameters.from_mapping(actuator),
                                PlantParameters(load_rate=options['load_rate']))
        self._actuator_id: str = options['actuator_id']
        self._time_scale: float = options['time_scale']
        self._publish_clock: bool = options['publish_clock']
        self._wait_for_pipeline: bool = options['wait_for_pipeline']
        self._keep_alive: bool = options['keep_alive']

        self._position_pub = self.create_publisher(JointState, 'actuator/position', SIGNAL_QOS)
        self._command_pub = self.create_publisher(JointState, 'actuator/command', SIGNAL_QOS)
        self._truth_pub = self.create_publisher(Bool, 'plant/disconnected', LATCHED_QOS)
        self._air_pub = self.create_publisher(FluidPressure, AIR_DATA, SIGNAL_QOS)
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', 10)
                           if self._publish_clock else None)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._next = 0
        self._disconnected: bool | None = None
        self._start_ns: int | None = None
        self._stamp_offset_ns = 0 if self._publish_clock else self.get_clock().now().nanoseconds
        self._reports: dict[str, dict[tuple[str, str], int]] = {}
        self._first_seen_ns: dict[str, int] = {}
        self._wait_logged_ns = 0
        self._next_check_ns = 0
        if self._wait_for_pipeline:
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        period = (self._flight.t[1] - self._flight.t[0]) if len(self._flight.t) > 1 else 0.01
        self._timer = self.create_timer(period / self._time_scale if self._time_scale else 0.0,
                                        self._tick, clock=self._steady)
        fault = float(self._flight.fault_time)
        self.get_logger().info(
            f'{len(self._flight.t)} samples over {self._flight.t[-1]:g} s, '
            + (f'disconnection at {fault:g} s' if math.isfinite(fault) else 'no disconnection')
            + f', time scale {self._time_scale:g}')

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            node, counts = matched_counts(status)
            if node:
                self._reports[node] = counts

    def _waiting_for(self, now_ns: int) -> list[str]:
        """
        Return the links of the pipeline not yet matched both ways (empty: ready).

        Needs a fault model and a detector, and, on each of WAITED_TOPICS, every
        subscriber to have matched every publisher and every publisher every
        subscriber, by its report on /diagnostics (:mod:`.status`); this node's
        own publishers are asked directly, and a node that does not report is
        taken as matched SETTLE_S after it is first seen. The ends are those of
        the graph and of the reports of the nodes in it (:func:`.status.topic_ends`).
        """
        alive = {full_name(name, namespace)
                 for name, namespace in self.get_node_names_and_namespaces()}
        reports = {node: counts for node, counts in self._reports.items() if node in alive}
        ends, full = {}, {}
        for relative in WAITED_TOPICS:
            topic = self.resolve_topic_name(relative)
            ends[relative] = full[topic] = topic_ends(
                topic, [end_name(e) for e in self.get_publishers_info_by_topic(topic)],
                [end_name(e) for e in self.get_subscriptions_info_by_topic(topic)], reports)
        for names in (names for pair in ends.values() for names in pair):
            for node in names:
                self._first_seen_ns.setdefault(node, now_ns)
        settled = {node for node, first in self._first_seen_ns.items()
                   if now_ns - first >= SETTLE_S * NS_PER_S}
        detectors = [end_name(e) for e in self.get_publishers_info_by_topic(
            self.resolve_topic_name(DECISION_TOPIC))]
        missing = [] if pipeline_present(ends, detectors) else ['a fault model and a detector']
        own = {pub.topic_name: pub.get_subscription_count()
               for pub in (self._position_pub, self._command_pub, self._air_pub)}
        return missing + unmatched_links(self.get_fully_qualified_name(), full, reports, own,
                                         settled)

    def _ready(self, now_ns: int) -> bool:
        if not self._wait_for_pipeline:
            return True
        if now_ns < self._next_check_ns:
            return False
        self._next_check_ns = now_ns + int(CHECK_S * NS_PER_S)
        missing = self._waiting_for(now_ns)
        if missing and now_ns - self._wait_logged_ns >= WAIT_LOG_S * NS_PER_S:
            self._wait_logged_ns = now_ns
            self.get_logger().info('waiting for the pipeline: ' + ', '.join(sorted(set(missing))))
        if not missing:
            self.get_logger().info('pipeline matched: the flight starts')
        return not missing

    def _tick(self) -> None:
        now_ns = self._steady.now().nanoseconds
        if self._start_ns is None:
            if not self._ready(now_ns):
                return
            self._start_ns = now_ns
        t = self._flight.t
        if self._time_scale:
            due = (now_ns - self._start_ns) / NS_PER_S * self._time_scale
            end = self._next
            while end < len(t) and t[end] <= due:
                end += 1
        else:
            end = min(self._next + BATCH, len(t))
        for k in range(self._next, end):
            self._publish_sample(k)
        self._next = end
        if self._next == len(t):
            self._end_of_flight()

    def _publish_sample(self, k: int) -> None:
        flight = self._flight
        stamp_ns = self._stamp_offset_ns + sec_to_ns(flight.t[k])
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=ns_to_stamp(stamp_ns)))
        disconnected = bool(flight.disconnected[k])
        if disconnected != self._disconnected:
            self._truth_pub.publish(Bool(data=disconnected))
            self._disconnected = disconnected
        # The air data first: a detector that takes it feeds a sample once it has come.
        air = FluidPressure(fluid_pressure=float(flight.dynamic_pressure[k]))
        air.header.stamp = ns_to_stamp(stamp_ns)
        self._air_pub.publish(air)
        self._command_pub.publish(joint_state(stamp_ns, self._actuator_id, flight.command[k]))
        self._position_pub.publish(joint_state(stamp_ns, self._actuator_id, flight.position[k]))

    def _end_of_flight(self) -> None:
        self._timer.cancel()
        for pub in (self._air_pub, self._command_pub, self._position_pub, self._truth_pub):
            pub.wait_for_all_acked(ACK_TIMEOUT)
        self.get_logger().info(f'flight over: {len(self._flight.t)} samples published')
        if not self._keep_alive:
            self.finish(0)


def main(args: list[str] | None = None) -> int:
    """Run the plant simulator node."""
    return run_node(PlantSimulator, args)
