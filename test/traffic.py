"""
Publish synthetic INTERFACE.md traffic with real rclpy (run as a child process).

    python test/traffic.py NAMESPACE SAMPLES RATE [FAULT_AT [clock]]

Waits until every publisher is matched (the recorder under test is up), then
publishes SAMPLES ticks at RATE Hz: command and position JointState with the
same stamp (sample k has stamp k/RATE s after the wall time at the start),
position[0] = k·TICK (command -k·TICK), the
fault model answer (0.5·k·TICK), and the Bool ground truth and decision (true from tick
FAULT_AT). With ``clock``, the stamps start at 100 s and each tick is
preceded by its ``/clock``. Prints ``published N`` when done.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Header

from hydrofdi_ros.nodes.common import LATCHED_QOS, SIGNAL_QOS, ns_to_stamp

#: Position of tick k, m per tick: within an actuator's stroke (measurement.PLAUSIBLE_STROKE)
#: for fewer than 10 000 ticks.
TICK = 1e-5


def main() -> int:
    namespace, samples, rate = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    fault_at = int(sys.argv[4]) if len(sys.argv) > 4 else samples + 1
    sim_time = sys.argv[5:] == ['clock']
    rclpy.init()
    node = rclpy.create_node('traffic', namespace=namespace or '/')
    joints = {t: node.create_publisher(JointState, t, SIGNAL_QOS)
              for t in ('actuator/command', 'actuator/position', 'fault_model/position')}
    bools = {t: node.create_publisher(Bool, t, LATCHED_QOS)
             for t in ('plant/disconnected', 'detector/fault')}
    clock = node.create_publisher(Clock, '/clock', SIGNAL_QOS) if sim_time else None
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not all(
            p.get_subscription_count() for p in [*joints.values(), *bools.values(), clock] if p):
        time.sleep(0.05)
    time.sleep(0.5)
    start, base_ns = time.monotonic(), 100 * 10**9 if sim_time else time.time_ns()
    for k in range(samples):
        stamp = ns_to_stamp(base_ns + round(k * 1e9 / rate))
        if clock is not None:
            clock.publish(Clock(clock=stamp))
        for topic, pub in joints.items():
            value = TICK * {'actuator/command': -k, 'actuator/position': k}.get(topic, 0.5 * k)
            pub.publish(JointState(header=Header(stamp=stamp), name=['left_aileron'],
                                   position=[float(value)]))
        if k % 10 == 0 or k == fault_at:
            for pub in bools.values():
                pub.publish(Bool(data=k >= fault_at))
        time.sleep(max(0.0, start + (k + 1) / rate - time.monotonic()))
    print('published', samples, flush=True)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
