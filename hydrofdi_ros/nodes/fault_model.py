"""Fault Model node: x_M (eq. 18) for each command sample, with the command's stamp."""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..fault_model import FaultModel
from ..parameters import ACTUATOR_PARAMETER_SPECS, ActuatorParameters
from .common import (ACTUATOR_ID_SPEC, DEFAULT_ACTUATOR_ID, RESTART_JUMP_NS, SIGNAL_QOS,
                     declare_parameters, joint_state, joint_value, run_node, stamp_to_ns)


class FaultModelNode(Node):
    """
    Subscribe ``actuator/command``, publish ``fault_model/position``.

    Commands that are not valid contract samples, or whose stamp is not after
    the previous one, are skipped (with a throttled warning); a stamp that
    jumps backwards by more than a second (a bag restarted) restarts the model.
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
        self._pub = self.create_publisher(JointState, 'fault_model/position', SIGNAL_QOS)
        self.create_subscription(JointState, 'actuator/command', self._on_command, SIGNAL_QOS)

    def _configure(self, actuator: dict) -> None:
        """(Re)build the model from the actuator parameters; the state restarts."""
        self._model = FaultModel(ActuatorParameters.from_mapping(actuator))
        self._last_ns: int | None = None

    def _on_command(self, msg: JointState) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        try:
            u = joint_value(msg, self._actuator_id)
        except ValueError as error:
            self.get_logger().warn(f'command skipped: {error}', throttle_duration_sec=1.0)
            return
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            if stamp_ns > self._last_ns - RESTART_JUMP_NS:
                self.get_logger().warn('command skipped: stamp not after the previous one',
                                       throttle_duration_sec=1.0)
                return
            self.get_logger().warn('command stamps jumped backwards: model restarted')
            self._model.reset()
        self._last_ns = stamp_ns
        x_m = self._model.update(u, stamp_ns / 1e9)
        self._pub.publish(joint_state(stamp_ns, self._actuator_id, x_m))


def main(args: list[str] | None = None) -> int:
    """Run the Fault Model node."""
    return run_node(FaultModelNode, args)
