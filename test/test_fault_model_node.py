"""The Fault Model node alone, fed by this test over DDS."""
from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState

from hydrofdi_ros.fault_model import FaultModel
from hydrofdi_ros.nodes.common import SIGNAL_QOS, joint_state
from hydrofdi_ros.nodes.status import matched_counts
from hydrofdi_ros.parameters import ActuatorParameters

from conftest import spin_until
from test_detector_node import ACTUATOR_ID, among_other_joints, bad_messages, counters

PERIOD_NS = 10_000_000


def test_fault_model_node_reports_its_links_and_counts_bad_commands(start_node, probe):
    node = start_node('fault_model')
    commands = probe.create_publisher(JointState, 'actuator/command', SIGNAL_QOS)
    x_m: list[float] = []
    probe.create_subscription(JointState, 'fault_model/position',
                              lambda m: x_m.append(m.position[0]), SIGNAL_QOS)
    statuses: list[DiagnosticStatus] = []
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: statuses.extend(m.status), 100)

    def latest(predicate, timeout: float = 10.0) -> DiagnosticStatus:
        start = len(statuses)
        assert spin_until(probe, lambda: any(predicate(s) for s in statuses[start:]), timeout), (
            [(s.level, s.message, counters(s)) for s in statuses[-2:]])
        return next(s for s in reversed(statuses) if predicate(s))

    # Both ends of both links, as the node sees them: what the plant simulator waits for.
    status = latest(lambda s: matched_counts(s)[1] == {
        ('publishers', '/actuator/command'): 1, ('subscribers', '/fault_model/position'): 1})
    assert matched_counts(status)[0] == '/fault_model'
    assert status.name == f'hydrofdi_ros fault model: {ACTUATOR_ID}'
    assert status.hardware_id == ACTUATOR_ID

    # Good commands: x_M of the core's streaming Fault Model, one per command.
    u = 2e-3 * np.sin(np.arange(260) * 0.1)
    for k in range(30):
        commands.publish(joint_state(k * PERIOD_NS, ACTUATOR_ID, u[k]))
    assert spin_until(probe, lambda: len(x_m) == 30, 20), len(x_m)

    # Contract violations and a stamp not after the previous: skipped, counted, WARN.
    for msg in bad_messages(30 * PERIOD_NS):
        commands.publish(msg)
    commands.publish(joint_state(29 * PERIOD_NS, ACTUATOR_ID, u[29]))
    status = latest(lambda s: counters(s)['bad messages'] == '7'
                    and counters(s)['stamps not after the previous'] == '1')
    assert status.level == DiagnosticStatus.WARN
    assert 'skipped' in status.message

    # Good commands afterwards go on from the same state, the odd ones without a joint name
    # (INTERFACE.md names the joint on the position only), every fourth among other joints.
    for k in range(30, 60):
        msg = joint_state(k * PERIOD_NS, ACTUATOR_ID, u[k])
        if k % 2:
            msg.name = []
        commands.publish(among_other_joints(msg) if k % 4 == 0 else msg)
    assert spin_until(probe, lambda: len(x_m) == 60, 20), len(x_m)
    model = FaultModel(ActuatorParameters())
    np.testing.assert_array_equal(x_m, [model.update(u[k], k * PERIOD_NS / 1e9)
                                        for k in range(60)])
    status = latest(lambda s: counters(s)['commands'] == '60' and s.level == DiagnosticStatus.OK,
                    15)
    assert status.message == 'modelling'

    # One command from more than a second before (a stamp left at 0): skipped and held, the
    # model goes on (reset, it would integrate from 0 s and leave x_M off after it).
    for k in range(60, 250):
        commands.publish(joint_state(k * PERIOD_NS, ACTUATOR_ID, u[k]))
        if k == 200:
            commands.publish(joint_state(0, ACTUATOR_ID, 9e-3))
    assert spin_until(probe, lambda: len(x_m) == 250, 20), len(x_m)
    np.testing.assert_array_equal(x_m[60:], [model.update(u[k], k * PERIOD_NS / 1e9)
                                             for k in range(60, 250)])
    # Two in a row (a bag replayed again, or two old messages): the model restarts with both,
    for k in range(2):
        commands.publish(joint_state(k * PERIOD_NS, ACTUATOR_ID, u[k]))
    assert spin_until(probe, lambda: len(x_m) == 252, 20), len(x_m)
    fresh = FaultModel(ActuatorParameters())
    assert x_m[250:] == [fresh.update(u[k], k * PERIOD_NS / 1e9) for k in range(2)]
    status = latest(lambda s: counters(s)['restarts'] == '1')
    assert counters(status)['stamps not after the previous'] == '2'
    # and the old stream going on undoes it: x_M as if the two never came (the detector,
    # which did not restart, gets the x_M it expects).
    for k in range(250, 260):
        commands.publish(joint_state(k * PERIOD_NS, ACTUATOR_ID, u[k]))
    assert spin_until(probe, lambda: len(x_m) == 262, 20), len(x_m)
    np.testing.assert_array_equal(x_m[252:], [model.update(u[k], k * PERIOD_NS / 1e9)
                                              for k in range(250, 260)])
    latest(lambda s: counters(s)['restarts undone'] == '1')
    assert node.proc.poll() is None
    assert node.stop() == 0
    # The two count as skipped commands, as offline (bag_reader leaves them out).
    assert ('commands 260; bad messages 7; stamps not after the previous 4; restarts 1;'
            ' restarts undone 1' in node.output()), node.output()
