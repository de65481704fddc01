"""Fault Model node: x_M (eq. 18) for each command sample, with the command's stamp."""
from __future__ import annotations

import copy

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..command_stamps import HOLD, RESTART, RESUME, SKIP, CommandStamps
from ..fault_model import FaultModel
from ..measurement import DEFAULT_ACTUATOR_ID
from ..parameters import ACTUATOR_PARAMETER_SPECS, ActuatorParameters
from .common import (ACTUATOR_ID_SPEC, NS_PER_S, SIGNAL_QOS, declare_parameters, joint_state,
                     joint_value, log_at_exit, run_node, stamp_to_ns)
from .status import Level, StatusReporter

#: A skipped command keeps the status at WARN for this long (s, steady clock).
PROBLEM_HOLD_S = 2.0


class FaultModelNode(Node):
    """
    Subscribe ``actuator/command``, publish ``fault_model/position``.

    Commands that are not valid contract samples, or whose stamp is not after
    the previous one, are skipped (with a throttled warning) and counted on
    ``/diagnostics``; two commands in a row stamped more than a second before
    the previous one, the second after the first (a bag restarted), restart the
    model, one alone does not, and the old stream going on undoes the restart
    (:mod:`hydrofdi_ros.command_stamps`).
    """

    node_name = 'fault_model'

    def __init__(self) -> None:
        super().__init__(self.node_name)
        actuator = declare_parameters(self, ACTUATOR_PARAMETER_SPECS,
                                      ActuatorParameters().to_mapping(), self._configure)
        self._actuator_id: str = declare_parameters(
            self, {'actuator_id': ACTUATOR_ID_SPEC},
            {'actuator_id': DEFAULT_ACTUATOR_ID})['actuator_id']
        self._configure(actuator)
        self._counters = {'commands': 0, 'bad messages': 0, 'stamps not after the previous': 0,
                          'restarts': 0, 'restarts undone': 0}
        self._problem = ''
        self._problem_ns = 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        namespace = self.get_namespace().strip('/')
        self._status = StatusReporter(
            self, f'hydrofdi_ros fault model: {namespace or self._actuator_id}',
            self._actuator_id, self._level,
            lambda: {k: str(v) for k, v in self._counters.items()}
            | {'last problem': self._problem or 'none'},
            lambda: self._links)
        self._pub = self.create_publisher(JointState, 'fault_model/position', SIGNAL_QOS,
                                          **self._status.publisher_events())
        self._links = (self.create_subscription(JointState, 'actuator/command', self._on_command,
                                                SIGNAL_QOS, **self._status.subscription_events()),
                       self._pub)

    def _configure(self, actuator: dict) -> None:
        """(Re)build the model from the actuator parameters; the state restarts."""
        self._model = FaultModel(ActuatorParameters.from_mapping(actuator))
        # Kept per restart that may be undone: the model before it, and its commands count.
        self._stamps: CommandStamps[tuple[int, float], tuple[FaultModel, int]] = CommandStamps()

    def _level(self) -> Level:
        """Level and message of the status now."""
        if self._problem and (self._steady.now().nanoseconds - self._problem_ns
                              <= PROBLEM_HOLD_S * NS_PER_S):
            return DiagnosticStatus.WARN, self._problem
        return DiagnosticStatus.OK, 'modelling' if self._counters['commands'] else 'no command yet'

    def _skip(self, counter: str, why: str) -> None:
        self._counters[counter] += 1
        self._problem, self._problem_ns = why, self._steady.now().nanoseconds
        self.get_logger().warn(why, throttle_duration_sec=1.0)
        self._status.changed()

    def _say(self, problem: str) -> None:
        self._problem, self._problem_ns = problem, self._steady.now().nanoseconds
        self.get_logger().warn(problem)

    def _on_command(self, msg: JointState) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        try:
            u = joint_value(msg, self._actuator_id, named=False)
        except ValueError as error:
            self._skip('bad messages', f'command skipped: {error}')
            return
        last = self._stamps.last
        verdict = self._stamps.take(stamp_ns, (stamp_ns, u), self._kept)
        if verdict.kind == SKIP:
            self._skip('stamps not after the previous',
                       'command skipped: stamp not after the previous one')
            return
        if verdict.kind == HOLD:
            self._skip('stamps not after the previous',
                       f'command skipped: stamp {(last - stamp_ns) / NS_PER_S:.3f} s before the'
                       ' previous one (held: the model restarts if the next command follows'
                       ' it)')
            return
        if verdict.kind == RESTART:
            self._counters['stamps not after the previous'] -= 1    # the held one is taken
            self._counters['restarts'] += 1
            self._say('command stamps jumped backwards: model restarted')
            self._model.reset()
        elif verdict.kind == RESUME:
            # The commands since its restart were strays: counted as skipped, as offline.
            self._model, commands = verdict.kept
            self._counters['restarts undone'] += 1
            self._counters['stamps not after the previous'] += (self._counters['commands']
                                                                - commands)
            self._counters['commands'] = commands
            self._say('the command stamps from before the restart go on: model restored')
        for stamp, command in verdict.commands:
            x_m = self._model.update(command, stamp / 1e9)
            self._pub.publish(joint_state(stamp, self._actuator_id, x_m))
            self._counters['commands'] += 1
        self._status.changed()

    def _kept(self) -> tuple[FaultModel, int]:
        """Return the stream before a restart, should it go on: the model, its commands count."""
        return copy.deepcopy(self._model), self._counters['commands']

    def destroy_node(self) -> None:
        """Log what was done with the commands, then destroy the node."""
        log_at_exit(self, '; '.join(f'{k} {v}' for k, v in self._counters.items()))
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the Fault Model node."""
    return run_node(FaultModelNode, args)
