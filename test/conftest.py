"""Test fixtures: one ROS domain per run, node processes, and a probe node."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

# One domain for the whole run, chosen before rclpy starts and inherited by the
# node processes; discovery stays on this machine.
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(100, 200)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CONFIG = ROOT / 'config'


class NodeProcess:
    """A hydrofdi_ros node started as a process with the project's parameter files."""

    def __init__(self, name: str, *ros_args: str, log: Path,
                 params_files: tuple[Path, ...] | None = None) -> None:
        if params_files is None:
            own = CONFIG / f'{name}.yaml'
            params_files = (CONFIG / 'actuator.yaml',) + ((own,) if own.exists() else ())
        files = [a for f in params_files for a in ('--params-file', str(f))]
        self.log = log
        self._out = open(self.log, 'w')
        self.proc = subprocess.Popen([str(BIN / name), '--ros-args', *files, *ros_args],
                                     stdout=self._out, stderr=subprocess.STDOUT)

    def wait(self, timeout: float = 60.0) -> int:
        """Wait for the process to end; return its exit code."""
        try:
            return self.proc.wait(timeout)
        finally:
            self._out.close()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
        """Send ``sig`` (when still running) and return the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def output(self) -> str:
        """All the process printed so far."""
        return self.log.read_text()


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start node processes (output logged in the test's directory); kill any left running."""
    started: list[NodeProcess] = []

    def start(name: str, *ros_args: str, **kwargs) -> NodeProcess:
        log = tmp_path / f'{name}-{len(started)}.log'
        process = NodeProcess(name, *ros_args, log=log, **kwargs)
        started.append(process)
        return process

    yield start
    for process in started:
        if process.proc.poll() is None:
            process.proc.kill()
            process.wait()


@pytest.fixture
def probe() -> Iterator[Node]:
    """Give a test node in this process, on the run's domain."""
    rclpy.init()
    node = rclpy.create_node('probe')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def spin_until(node: Node, condition: Callable[[], bool], timeout: float = 30.0) -> bool:
    """Spin ``node`` until ``condition()`` holds or ``timeout`` (s) passes."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True
