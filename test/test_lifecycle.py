"""Start-up and shut-down of each node: bad parameters, SIGINT and SIGTERM."""
from __future__ import annotations

import signal
import time

import pytest
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from hydrofdi_ros.nodes.common import command_line_parameters, command_line_value
from hydrofdi_ros.nodes.parameter_overrides import given_parameters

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


@pytest.mark.parametrize('name, args, named', [
    ('plant_simulator', ('-p', 'sample_period:=1.0', '-p', 'duration:=1.0'),
     'duration (1 s) must hold at least two samples'),
    ('recorder', ('-p', 'topics:=actuator/position'),
     "topics must be a list of topic names, got 'actuator/position'"),
    ('recorder', ('-p', 'topics:=[actuator/position, "bad name"]'),
     "topics: 'bad name' is not a valid topic name"),
    ('recorder', ('-p', "topics:=['']"), "topics: '' is not a valid topic name"),
    ('recorder', ('-p', 'output:=.'), 'output: '),
    ('bag_player', ('-p', 'topics:=[1abc]', '-p', 'bag:=absent'),
     "topics: '1abc' is not a valid topic name"),
], ids=['short flight', 'topics not a list', 'bad topic name', 'no topic name',
        'an existing output', 'bad topic to play'])
def test_bad_values_of_valid_types_stop_the_node_naming_the_parameter(
        start_node, tmp_path, name, args, named):
    """In range one by one, not together (a flight of one sample); topics that are no names."""
    output = ('-p', f'output:={tmp_path / "bag"}') if name == 'recorder' else ()
    process = start_node(name, *output, *args)     # a later -p output wins
    assert process.wait(60) == 2
    assert named in process.output()
    assert 'Traceback' not in process.output()


@pytest.mark.parametrize('name, args, named', [
    ('plant_simulator', ('-p', 'sample_period:=abc'),
     "sample_period must be a number in [0.001, 1], got 'abc'"),
    ('plant_simulator', ('-p', 'seed:=1.5'),
     'seed must be an integer in [0, 2147483647], got 1.5'),
    ('detector', ('-p', 'use_dynamic_pressure:=maybe'),
     "use_dynamic_pressure must be true or false, got 'maybe'"),
    ('fault_model', ('-p', "actuator_id:=''"), 'actuator_id must not be empty'),
], ids=['text for a number', 'number for an integer', 'text for a boolean', 'no joint name'])
def test_a_wrong_typed_value_over_a_parameter_file_stops_the_node(start_node, name, args,
                                                                  named):
    """
    -p of another type than the parameter file's (which the nodes are started with).

    rcl drops such a -p silently, and the node ran on the file's value with exit code 0.
    """
    process = start_node(name, *args)
    assert process.wait(60) == 2
    assert named in process.output()
    assert 'Traceback' not in process.output()


def test_command_line_values_are_read_as_rcl_reads_them():
    """The nodes' reading of -p texts (command_line_value) against rcl's own, in this process."""
    texts = ['abc', '1.5', '10', '-3', '0x10', '010', '1e-3', '.5', 'inf', 'true', 'On', 'no',
             'N', "'5'", '"x y"', '/tmp/bag', 'roll', '1_000', '0b101', ' true']
    argv = ['node', '--ros-args', '-r', '__ns:=/left',
            *[a for k, text in enumerate(texts) for a in ('-p', f'p{k}:={text}')],
            '-p', 'reader:mine:=1', '-p', 'other:theirs:=2', '--', '-p', 'after:=3']
    context = Context()
    rclpy.init(args=argv, context=context)
    try:
        node = rclpy.create_node('reader', context=context)
        given = command_line_parameters(node, argv)
        # In a namespace rcl takes no node-prefixed -p (at the root, this node's only).
        assert given == {f'p{k}': text for k, text in enumerate(texts)}
        assert node.declare_parameter('mine', None, ParameterDescriptor(
            dynamic_typing=True)).value is None
        for k, text in enumerate(texts):
            value = node.declare_parameter(f'p{k}', None, ParameterDescriptor(
                dynamic_typing=True)).value
            ours = command_line_value(text)
            assert (type(ours), ours) == (type(value), value), text
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_the_overrides_read_for_a_node_are_those_rclpy_gives_it(tmp_path):
    """Parameter files' node entries matched as rclpy matches them (wildcards, nesting), and -p."""
    entries = ['/**', '/left/*', '/*/reader', '/left/reader', 'reader', '/reader', '/**/reader',
               '/left/**', '/right/reader', '/*', '/left/reader/*', '/left/read', 'left/reader']
    files = []
    for k, entry in enumerate(entries):
        path = tmp_path / f'{k}.yaml'
        path.write_text(f'{entry}:\n  ros__parameters:\n    f{k}: 1\n    ns{k}:\n      inner: 2\n')
        files += ['--params-file', str(path)]
    nested = tmp_path / 'nested.yaml'
    nested.write_text('left:\n  reader:\n    ros__parameters:\n      nested: 1\n'
                      'right:\n  reader:\n    ros__parameters:\n      elsewhere: 1\n')
    argv = ['node', '--ros-args', '-r', '__ns:=/left', *files, '--params-file', str(nested),
            '-p', 'given:=1', '-p', 'reader:mine:=1', '-p', 'other:theirs:=2']
    context = Context()
    rclpy.init(args=argv, context=context)
    try:
        node = rclpy.create_node('reader', context=context,
                                 automatically_declare_parameters_from_overrides=True)
        bare = rclpy.create_node('bare', context=context, use_global_arguments=False)
        rclpy_gives = set(node.list_parameters([], 0).names) - set(
            bare.list_parameters([], 0).names)    # use_sim_time, and rclpy's others
        assert {'f0', 'ns0.inner', 'nested', 'given'} <= rclpy_gives
        assert not {'f8', 'elsewhere', 'mine', 'theirs'} & rclpy_gives
        assert given_parameters(node, argv) == rclpy_gives
        node.destroy_node()
        bare.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_a_misspelt_override_is_warned_of_and_other_nodes_parameters_are_not(
        start_node, probe, tmp_path):
    """-p and /** entries a node does not declare: near one it does, and another node's."""
    typo = tmp_path / 'typo.yaml'
    typo.write_text('/**:\n  ros__parameters:\n    treshold: 30.0\n    dynamic_pressure: 9000.0\n'
                    '/fault_model:\n  ros__parameters:\n    confirmation_tim: 1.0\n')
    process = start_node('detector', '--params-file', str(typo), '-p', 'use_sim_tim:=false')
    deadline = time.monotonic() + 30
    while 'detector' not in probe.get_node_names():
        assert time.monotonic() < deadline and process.proc.poll() is None, process.output()
        time.sleep(0.1)
    assert process.stop() == 0
    output = process.output()
    assert 'treshold is not a parameter of this node, ignored (did you mean threshold?)' in output
    assert 'use_sim_tim is not a parameter of this node, ignored (did you mean use_sim_time?)' in (
        output)
    assert 'dynamic_pressure' not in output and 'confirmation_tim' not in output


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


def test_air_data_is_refused_for_a_preset_that_takes_none(start_node, probe):
    """use_dynamic_pressure with the paper preset: no start-up, and no set at run time."""
    process = start_node('detector', '-p', 'preset:=paper', '-p', 'use_dynamic_pressure:=true')
    assert process.wait(60) == 2
    assert 'use_dynamic_pressure needs the tuned preset' in process.output()
    assert 'Traceback' not in process.output()

    process = start_node('detector', '-p', 'preset:=paper')
    client = AsyncParameterClient(probe, 'detector')
    assert client.wait_for_services(30)
    future = client.set_parameters([Parameter('use_dynamic_pressure', value=True)])
    rclpy.spin_until_future_complete(probe, future, timeout_sec=30)
    result = future.result().results[0]
    assert not result.successful and 'needs the tuned preset' in result.reason
    future = client.set_parameters([Parameter('use_dynamic_pressure', value=False)])
    rclpy.spin_until_future_complete(probe, future, timeout_sec=30)
    assert future.result().results[0].successful
    assert process.proc.poll() is None
    assert process.stop() == 0
