"""
Latency of one sample through the detector node, against a bare relay.

This process plays the plant and the Fault Model: it publishes x, u and x_M
of one stamp at 20 Hz and times the ``detector/fault`` that answers. The same
is done with a relay process that only republishes a Bool when the three
messages of a stamp have come. Prints median and p99 of both and their ratio.
"""
from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(100, 200)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from hydrofdi_ros.fault_model import simulate_fault_model  # noqa: E402
from hydrofdi_ros.nodes.common import (LATCHED_QOS, SIGNAL_QOS, joint_state,  # noqa: E402
                                       run_node, sec_to_ns, stamp_to_ns)
from hydrofdi_ros.parameters import ActuatorParameters  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ('actuator/position', 'actuator/command', 'fault_model/position')
N = 400
PERIOD = 0.05


class Relay(Node):
    """Forward: a Bool on ``detector/fault`` once a stamp's three inputs are in."""

    node_name = 'relay'

    def __init__(self) -> None:
        super().__init__(self.node_name)
        self._seen: dict[int, int] = {}
        self._pub = self.create_publisher(Bool, 'detector/fault', LATCHED_QOS)
        for topic in INPUTS:
            self.create_subscription(JointState, topic, self._on_input, SIGNAL_QOS)

    def _on_input(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        self._seen[stamp] = self._seen.get(stamp, 0) + 1
        if self._seen[stamp] == len(INPUTS):
            del self._seen[stamp]
            self._pub.publish(Bool(data=False))


def measure(command: list[str]) -> np.ndarray:
    """Start ``command`` and return the latencies of N samples, s."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = rclpy.create_node('latency')
    pubs = [node.create_publisher(JointState, topic, SIGNAL_QOS) for topic in INPUTS]
    answers: list[float] = []
    node.create_subscription(Bool, 'detector/fault', lambda _: answers.append(time.perf_counter()),
                             SIGNAL_QOS)
    while not (all(p.get_subscription_count() for p in pubs)
               and node.count_publishers('detector/fault')):
        rclpy.spin_once(node, timeout_sec=0.1)
    time.sleep(1.0)
    t = np.arange(N) * 0.1
    u = 0.004 * np.sin(t)
    x_m = simulate_fault_model(ActuatorParameters(), u, t)
    latencies = []
    for k in range(N):
        before = len(answers)
        sent = time.perf_counter()
        for pub, value in zip(pubs, (x_m[k] * 0.9, u[k], x_m[k])):
            pub.publish(joint_state(sec_to_ns(t[k]), 'actuator', value))
        while len(answers) == before and time.perf_counter() - sent < 2.0:
            rclpy.spin_once(node, timeout_sec=0.001)
        latencies.append(answers[-1] - sent)
        time.sleep(PERIOD)
    process.send_signal(2)
    process.wait(20)
    node.destroy_node()
    return np.array(latencies)


def main() -> None:
    """Measure the detector and the relay; print the figures."""
    if sys.argv[1:2] == ['--relay']:
        sys.exit(run_node(Relay, sys.argv[2:]))
    rclpy.init()
    files = ['--params-file', str(ROOT / 'config' / 'actuator.yaml'),
             '--params-file', str(ROOT / 'config' / 'detector.yaml')]
    detector = measure([str(Path(sys.executable).parent / 'detector'), '--ros-args', *files])
    relay = measure([sys.executable, __file__, '--relay'])
    rclpy.try_shutdown()
    for name, values in (('detector', detector), ('relay', relay)):
        print(f'{name}: median {np.median(values) * 1e3:.3f} ms,'
              f' p99 {np.percentile(values, 99) * 1e3:.3f} ms')
    print(f'ratio detector / relay: median {np.median(detector) / np.median(relay):.2f},'
          f' p99 {np.percentile(detector, 99) / np.percentile(relay, 99):.2f}')


if __name__ == '__main__':
    main()
