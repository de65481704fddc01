"""
Speed-up over real time of the pipeline on simulated time, as fast as possible.

Starts the detector, the Fault Model and the plant simulator as processes (as
scripts/pipeline.sh does) for a 60 s flight and prints the speed-up, from the
first to the last detector output, and over the plant's whole run (which
includes its start-up simulation of the flight).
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

import rclpy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from hydrofdi_ros.nodes.common import SIGNAL_QOS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
DURATION = 60.0
N_SAMPLES = 600


def start(name: str, *args: str) -> subprocess.Popen:
    """Start a node with the project's parameter files."""
    files = ['--params-file', str(ROOT / 'config' / 'actuator.yaml')]
    own = ROOT / 'config' / f'{name}.yaml'
    if own.exists():
        files += ['--params-file', str(own)]
    return subprocess.Popen([str(BIN / name), '--ros-args', *files, '-p', 'use_sim_time:=true',
                             *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> None:
    """Run the benchmark and print its figures."""
    rclpy.init()
    node = rclpy.create_node('pipeline_speed')
    stamps: list[float] = []
    node.create_subscription(Float64, 'detector/energy_difference',
                             lambda _: stamps.append(time.monotonic()), SIGNAL_QOS)
    others = [start('detector'), start('fault_model')]
    t0 = time.monotonic()
    plant = start('plant_simulator', '-p', 'time_scale:=0.0', '-p', 'publish_clock:=true',
                  '-p', 'wait_for_pipeline:=true', '-p', f'duration:={DURATION}')
    while len(stamps) < N_SAMPLES and time.monotonic() - t0 < 300:
        rclpy.spin_once(node, timeout_sec=0.1)
    plant.wait(60)
    t_end = time.monotonic()
    for process in others:
        process.send_signal(2)
        process.wait(20)
    streaming = stamps[-1] - stamps[0]
    print(f'samples through the detector: {len(stamps)} of {N_SAMPLES}')
    print(f'streaming: {streaming:.2f} s for {DURATION:g} s of flight:'
          f' {DURATION / streaming:.0f}x real time')
    print(f'whole plant run (with start-up simulation): {t_end - t0:.2f} s:'
          f' {DURATION / (t_end - t0):.1f}x real time')
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
