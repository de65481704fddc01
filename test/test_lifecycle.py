"""Start-up and shut-down of each node: bad parameters, SIGINT and SIGTERM."""
from __future__ import annotations

import signal
import time

import pytest

NODES = ('plant_simulator', 'fault_model', 'detector')
#: Keeps the plant simulator up (a short flight, then it stays).
PLANT_ARGS = ('-p', 'duration:=3.0', '-p', 'keep_alive:=true')


def node_args(name: str) -> tuple[str, ...]:
    return PLANT_ARGS if name == 'plant_simulator' else ()


@pytest.mark.parametrize('name', NODES)
def test_bad_parameter_file_stops_the_node_naming_the_parameter(start_node, tmp_path, name):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    piston_area: 5.0\n')
    process = start_node(name, *node_args(name), '--params-file', str(bad))
    assert process.wait(60) == 2
    output = process.output()
    assert 'piston_area = 5.0 is out of range [1e-06, 1]' in output
    assert 'Traceback' not in output


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('name', NODES)
def test_signal_stops_the_node_cleanly(start_node, probe, name, sig):
    process = start_node(name, *node_args(name))
    deadline = time.monotonic() + 30
    while name not in probe.get_node_names():
        assert time.monotonic() < deadline and process.proc.poll() is None, process.output()
        time.sleep(0.1)
    assert process.stop(sig) == 0
    assert 'Traceback' not in process.output()
