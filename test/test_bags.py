"""Bags end to end: recorder, reader, recovery, player (real rclpy, DDS and MCAP)."""
from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from typing import Callable
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(100, 200)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode  # noqa: E402

from hydrofdi_ros import bag_reader  # noqa: E402
from hydrofdi_ros.bag_reader import COMMAND, BagError, read_flight  # noqa: E402
from hydrofdi_ros.bag_storage import open_bag  # noqa: E402
from hydrofdi_ros.bag_writer import SplitWriter  # noqa: E402
from hydrofdi_ros.cdr import BOOL, FLUID_PRESSURE, JOINT_STATE, TYPESTORE  # noqa: E402
from hydrofdi_ros.cdr import decode_bools  # noqa: E402
from hydrofdi_ros.cdr import decode_joint_states  # noqa: E402
from hydrofdi_ros.cli import main  # noqa: E402
from hydrofdi_ros.offline import evaluate_bag, find_bags  # noqa: E402
from hydrofdi_ros.params_file import ToolParameters  # noqa: E402
from hydrofdi_ros.synthetic_bag import BagSignals, SyntheticFlight, fluid_pressure  # noqa: E402
from hydrofdi_ros.synthetic_bag import boolean, joint_state  # noqa: E402
from hydrofdi_ros.synthetic_bag import write_bag, write_synthetic_flight  # noqa: E402
from traffic import TICK  # noqa: E402

HERE = Path(__file__).parent
PYTHON = sys.executable
FLUSH_PERIOD = 0.25


def assert_decoding_matches_rosbags(bag_path: Path, joint: str = 'actuator') -> None:
    """Check that the numpy CDR decoding gives what rosbags gives, message by message."""
    with open_bag(bag_path) as bag:
        raw = bag.messages(list(bag.topics))
    for topic in raw.values():
        if topic.msgtype == JOINT_STATE:
            stamps, values, _ = decode_joint_states(topic.data, joint)
            msgs = [TYPESTORE.deserialize_cdr(d, JOINT_STATE) for d in topic.data]
            assert stamps.tolist() == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                                       for m in msgs]
            assert values.tolist() == [float(m.position[0] if len(m.position) == 1 else
                                             m.position[list(m.name).index(joint)])
                                       for m in msgs]
        elif topic.msgtype == BOOL:
            assert decode_bools(topic.data).tolist() == [
                TYPESTORE.deserialize_cdr(d, BOOL).data for d in topic.data]


def ticks(values: np.ndarray) -> list[int]:
    """Return positions of the synthetic traffic as the ticks they stand for (k·TICK m)."""
    return np.round(np.asarray(values) / TICK).astype(int).tolist()


def start_recorder(output: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [PYTHON, '-m', 'hydrofdi_ros.nodes.recorder', '--ros-args', '-p', f'output:={output}',
         '-p', 'wait_timeout:=2.0', '-p', f'flush_period:={FLUSH_PERIOD}', *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def publish(namespace: str, samples: int, rate: float = 100.0, fault_at: int | None = None,
            clock: bool = False) -> subprocess.Popen:
    fault_at = samples + 1 if fault_at is None else fault_at
    args = [PYTHON, str(HERE / 'traffic.py'), namespace, str(samples), str(rate), str(fault_at)]
    return subprocess.Popen(args + (['clock'] if clock else []), stdout=subprocess.PIPE,
                            text=True)


def stop(process: subprocess.Popen, sig: int) -> tuple[int, str]:
    process.send_signal(sig)
    out, _ = process.communicate(timeout=20)
    return process.returncode, out or ''


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_the_bag_on_signal(tmp_path: Path, sig: int) -> None:
    bag = tmp_path / 'flight'
    recorder = start_recorder(bag, '-r', '__ns:=/left_aileron')
    traffic = publish('/left_aileron', 300, fault_at=150)
    assert traffic.wait(timeout=60) == 0
    code, log = stop(recorder, sig)
    assert code == 0, log
    assert (bag / 'metadata.yaml').is_file()
    assert 'messages recorded: /left_aileron/actuator/position: 300' in log
    assert ('never matched: /clock, /left_aileron/detector/decisions,'
            ' /left_aileron/detector/energy_difference') in log

    files = sorted(bag.glob('*.mcap'))
    total = 0
    for file in files:
        with file.open('rb') as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic for c in summary.channels.values()}
        assert '/left_aileron/actuator/position' in topics
        assert '/left_aileron/detector/decisions' in topics      # recorded, but empty
        assert {s.name for s in summary.schemas.values()} >= {JOINT_STATE, BOOL}
        total += summary.statistics.message_count
    with Reader(bag) as reader:
        statuses = [TYPESTORE.deserialize_cdr(data, c.msgtype).status[0]
                    for c, _, data in reader.messages() if c.topic == '/diagnostics']
        assert reader.message_count == total == 3 * 300 + 2 * 30 + len(statuses)
        assert sum(1 for _ in reader.messages()) == total
    # The recorder's own statuses: it reports its links (the plant simulator waits for them).
    assert statuses and {s.name for s in statuses} == {'hydrofdi_ros recorder: /left_aileron'}
    values = [{kv.key: kv.value for kv in status.values} for status in statuses]
    assert values[-1]['node'] == '/left_aileron/recorder' and values[-1]['output'] == str(bag)
    matched = [v['publishers matched: /left_aileron/actuator/position'] for v in values]
    assert matched[-1] == '0' and '1' in matched      # the publisher came, and went
    assert values[-1]['messages: /left_aileron/actuator/position'] == '300'
    assert statuses[-1].level == 1      # WARN: topics unmatched at wait_timeout, still none

    flight = read_flight(bag)
    assert flight.namespace == '/left_aileron' and flight.name == 'flight'
    assert ticks(flight.position) == list(range(300))
    assert ticks(flight.command) == [-k for k in range(300)]
    assert ticks(2 * flight.fault_model_position) == list(range(300))
    assert np.allclose(np.diff(flight.t), 0.01, atol=1e-9)
    assert flight.unpaired == {'actuator/position': 0, 'actuator/command': 0,
                               'fault_model/position': 0}
    assert flight.has_ground_truth and flight.ground_truth_time is not None
    # No message on detector/decisions (traffic.py is a v1 detector): read detector/fault.
    assert flight.online_topic == 'detector/fault'
    assert flight.online_fault.sum() == 15 and not flight.online_fault[:15].any()
    assert flight.warnings == []
    assert_decoding_matches_rosbags(bag)


def test_recorder_logs_simulated_time(tmp_path: Path) -> None:
    bag = tmp_path / 'sim'
    recorder = start_recorder(bag, '-p', 'use_sim_time:=true')
    traffic = publish('', 200, fault_at=100, clock=True)
    assert traffic.wait(timeout=60) == 0
    assert stop(recorder, signal.SIGINT)[0] == 0
    with Reader(bag) as reader:
        assert 100 * 10**9 <= reader.start_time and reader.end_time < 103 * 10**9
    flight = read_flight(bag)
    assert ticks(flight.position) == list(range(200))
    assert flight.t[0] == pytest.approx(0.0, abs=0.02)
    assert flight.ground_truth_time == pytest.approx(1.0, abs=0.05)


def test_sigkill_loses_at_most_the_open_chunk(tmp_path: Path) -> None:
    bag = tmp_path / 'killed'
    recorder = start_recorder(bag, '-p', 'split_duration:=1.0')
    traffic = publish('', 800)
    assert traffic.stdout is not None
    time.sleep(5.0)
    kill_ns = time.time_ns()
    recorder.kill()
    recorder.wait(timeout=10)
    assert traffic.wait(timeout=60) == 0
    assert not (bag / 'metadata.yaml').exists()
    assert len(list(bag.glob('*.mcap'))) >= 2

    flight = read_flight(bag)
    assert any('no metadata.yaml' in w for w in flight.warnings)
    k = ticks(flight.position)
    assert k == list(range(len(k)))                   # a gap-free prefix of the run
    last_stamp_ns = flight.start_ns + int(flight.t[-1] * 1e9)
    lost_s = (kill_ns - last_stamp_ns) / 1e9
    print(f'SIGKILL: {len(k)} samples recovered, last {lost_s:.3f} s before the kill lost')
    assert lost_s < FLUSH_PERIOD + 0.25            # the open chunk, plus DDS/scheduling slack
    assert_decoding_matches_rosbags(bag)


def cut_bag(path: Path) -> Path:
    """Write a 1000-sample bag with small chunks whose only file is cut in half."""
    with SplitWriter(path, chunk_bytes=4096) as writer:
        pos = writer.add_connection('/actuator/position', JOINT_STATE, typestore=TYPESTORE)
        cmd = writer.add_connection('/actuator/command', JOINT_STATE, typestore=TYPESTORE)
        for k in range(1000):
            stamp = 10**18 + k * 10**7
            writer.write(pos, stamp, joint_state(stamp, 'a', k * TICK))
            writer.write(cmd, stamp, joint_state(stamp, 'a', -k * TICK))
    file = path / f'{path.name}_0.mcap'
    file.write_bytes(file.read_bytes()[:file.stat().st_size // 2])
    return file


def test_truncated_bag_recovers_complete_chunks(tmp_path: Path) -> None:
    bag = tmp_path / 'cut'
    file = cut_bag(bag)
    flight = read_flight(bag)                      # metadata.yaml present, file cut
    assert 300 < len(flight.t) < 700
    assert ticks(flight.position) == list(range(len(flight.t)))
    assert any('rosbags cannot open' in w for w in flight.warnings)
    assert any(str(file) in w and 'incomplete' in w for w in flight.warnings)
    assert_decoding_matches_rosbags(bag)


@pytest.mark.parametrize('damage, problem', [
    (lambda data: data[:60], 'truncated or damaged before its first complete message'),
    (lambda data: b'GARBAGE!' + data[8:], 'not an MCAP file'),
])
def test_unreadable_file_is_a_one_line_error(tmp_path: Path, damage, problem: str) -> None:
    bag = write_synthetic_flight(tmp_path / 'bad', SyntheticFlight(duration=1.0))
    file = bag / 'bad.mcap'
    file.write_bytes(damage(file.read_bytes()))
    with pytest.raises(BagError) as error:
        read_flight(bag)
    assert str(file) in str(error.value) and problem in str(error.value)
    assert '\n' not in str(error.value)


def test_bag_missing_a_needed_topic(tmp_path: Path) -> None:
    bag = tmp_path / 'no_command'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/aileron/actuator/position', JOINT_STATE,
                                     typestore=TYPESTORE)
        writer.write(conn, 10**18, joint_state(10**18, 'a', 1.0))
    with pytest.raises(BagError, match=r'no_command: the bag has no topic '
                                       r'/aileron/actuator/command$'):
        read_flight(bag)


def test_flights_recorded_one_per_file_in_one_folder_are_not_one_bag(tmp_path: Path) -> None:
    """Two flights from one start time, their files copied into one folder: refused, named."""
    folder = tmp_path / 'flights'
    folder.mkdir()
    for name, fault in (('first', 1.0), ('second', None)):
        bag = write_synthetic_flight(tmp_path / name, SyntheticFlight(
            duration=5.0, ground_truth_time=fault))
        shutil.copy(bag / f'{name}.mcap', folder / f'{name}.mcap')
    with pytest.raises(BagError, match=r'flights: its files first.mcap and second.mcap overlap'
                                       r' by 4\.99 s of log time \(/actuator/command\): not'
                                       r' the splits of one recording; flights recorded one'
                                       r' per file\? Give'):
        read_flight(folder)
    for name, fault in (('first', 1.0), ('second', None)):   # each file is a bag
        flight = read_flight(folder / f'{name}.mcap')
        assert len(flight.t) == 500 and flight.ground_truth_time == fault
    # Splits of one recording whose topics log on clocks of their own (the signals at their
    # stamps from 1 s, another topic at epoch times): read as one.
    splits = tmp_path / 'splits'
    splits.mkdir()
    for part in range(2):
        bag = tmp_path / f'part_{part}'
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            pos, cmd = (writer.add_connection(f'/actuator/{t}', JOINT_STATE,
                                              typestore=TYPESTORE)
                        for t in ('position', 'command'))
            other = writer.add_connection('/other', BOOL, typestore=TYPESTORE)
            for k in range(100 * part, 100 * part + 100):
                stamp = 10**9 + k * 10**7
                writer.write(pos, stamp, joint_state(stamp, 'a', k * TICK))
                writer.write(cmd, stamp, joint_state(stamp, 'a', k * TICK))
                writer.write(other, 1_700_000_000 * 10**9 + k * 10**7, boolean(False))
        shutil.copy(bag / f'part_{part}.mcap', splits / f'splits_{part}.mcap')
    assert ticks(read_flight(splits).position) == list(range(200))


def test_topics_recorded_without_messages_are_absent(tmp_path: Path) -> None:
    """A recorder's connections for topics nobody published: no truth, x_M computed."""
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    empty = {'/plant/disconnected', '/detector/decisions', '/detector/fault',
             '/fault_model/position'}
    bag = tmp_path / 'rig'
    with Reader(source) as reader, Writer(bag, version=9,
                                          storage_plugin=StoragePlugin.MCAP) as writer:
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=TYPESTORE)
               for c in reader.connections}
        for connection, log_ns, data in reader.messages():
            if connection.topic not in empty:
                writer.write(out[connection.id], log_ns, data)
    result, shipped = evaluate_bag(bag, ToolParameters()), evaluate_bag(source, ToolParameters())
    assert not result.flight.has_ground_truth and result.score.faulty is None
    assert result.online is None and result.flight.fault_model_position is None
    assert np.array_equal(result.run.outputs['fault'], shipped.run.outputs['fault'])
    assert not result.warnings, result.warnings
    for topic in ('position', 'command'):
        bare = tmp_path / f'no_{topic}'
        with Writer(bare, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            for name in ('position', 'command'):
                connection = writer.add_connection(f'/actuator/{name}', JOINT_STATE,
                                                   typestore=TYPESTORE)
                for k in range(20 if name != topic else 0):
                    writer.write(connection, 10**9 + k, joint_state(10**9 + k, 'a', 0.0))
        with pytest.raises(BagError, match=f'topic /actuator/{topic} holds no message$'):
            read_flight(bare)


def test_positions_without_a_position_are_said_to_be(tmp_path: Path) -> None:
    """Velocities only: the message says so, not 'millimetres'."""
    bag = tmp_path / 'velocity'
    message = TYPESTORE.types[JOINT_STATE]
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos, cmd = (writer.add_connection(f'/actuator/{t}', JOINT_STATE, typestore=TYPESTORE)
                    for t in ('position', 'command'))
        for k in range(20):
            stamp = 10**18 + k * 10**7
            header = TYPESTORE.types['std_msgs/msg/Header'](
                stamp=TYPESTORE.types['builtin_interfaces/msg/Time'](*divmod(stamp, 10**9)),
                frame_id='')
            writer.write(pos, stamp, TYPESTORE.serialize_cdr(message(
                header=header, name=['actuator'], position=np.empty(0), velocity=np.ones(1),
                effort=np.empty(0)), JOINT_STATE))
            writer.write(cmd, stamp, joint_state(stamp, 'a', 0.0))
    with pytest.raises(BagError, match=r'20 /actuator/position messages carry no position'
                                       r' \(the first: names \[.actuator.\], 1 velocities,'
                                       r' 0 efforts\); that is every one: INTERFACE.md puts'):
        read_flight(bag)


def test_stamps_that_jump_back_against_the_log_times_are_refused(tmp_path: Path) -> None:
    """A clock reset (> 1 s back), the rig's or the recorder's, is two runs of stamps."""
    n, ts = 400, 10**7
    u = 1e-3 * np.sin(np.arange(n) * 0.05)

    def write(bag: Path, stamp_back: int = 0, log_back: int = 0, command_back: int = 0,
              swap: tuple[int, int] | None = None) -> Path:
        # Every 10 ms; from sample 200 on the rig's stamps (or the recorder's log times, or
        # the commands' stamps alone) are that many samples behind; ``swap``: two positions
        # arrive in each other's place.
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            pos, cmd = (writer.add_connection(f'/actuator/{t}', JOINT_STATE,
                                              typestore=TYPESTORE)
                        for t in ('position', 'command'))
            for k in range(n):
                log = 10**18 + ts * (k - (log_back if k >= 200 else 0))
                stamp = 10**18 + ts * (k - (stamp_back if k >= 200 else 0))
                back = command_back if k >= 200 else 0
                writer.write(cmd, log, joint_state(stamp - ts * back, 'a', u[k]))
                j = dict([swap, swap[::-1]]).get(k, k) if swap else k
                writer.write(pos, log, joint_state(stamp + (j - k) * ts, 'a', u[j]))
        return bag

    # Out of order by a sample: the position stamped 100 came after 101's, which dropped
    # sample 100 (no position) in the detector node; offline too.
    flight = read_flight(write(tmp_path / 'late', swap=(100, 101)))
    assert len(flight.t) == n - 1 and flight.commands_in_gap[100] == 1
    np.testing.assert_array_equal(flight.position, np.delete(u, 100))
    assert any('1 /actuator/position samples unpaired (1 of them have a command of their stamp,'
               ' but were dropped as the detector node drops them' in w
               for w in flight.warnings), flight.warnings
    for name, back in (('rig', {'stamp_back': 150}), ('recorder', {'log_back': 150})):
        with pytest.raises(BagError, match=r'/actuator/position stamps jump back 1.49 s at the'
                                           r' sample logged .* into the bag, against its log'
                                           r' times \(the rig.s clock reset'):
            read_flight(write(tmp_path / name, **back))
    # The commands' clock alone reset: the Fault Model node restarts for good once the new
    # commands pass the old ones' end, in order (at sample 350).
    with pytest.raises(BagError, match=r'/actuator/command stamps jump back 1.49 s at the'
                                       r' message logged 2 s into the bag, where the Fault'
                                       r' Model node restarts'):
        read_flight(write(tmp_path / 'commands', command_back=150))


def test_old_messages_sent_again_are_left_out_as_the_nodes_leave_them_out(
        tmp_path: Path) -> None:
    """
    Old messages from 1.9 s before: no restart, in the nodes or offline.

    An old position; two old commands in a row (the Fault Model restarts, and undoes it
    when the stream goes on); an old sample (position and command); two old commands
    at the bag's end (a restart still undone-able).
    """
    n, ts = 300, 10**7
    u = 1e-3 * np.sin(np.arange(n) * 0.05)
    bag = tmp_path / 'strays'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos, cmd = (writer.add_connection(f'/actuator/{t}', JOINT_STATE, typestore=TYPESTORE)
                    for t in ('position', 'command'))
        for k in range(n):
            stamp = 10**18 + ts * k
            writer.write(cmd, stamp, joint_state(stamp, 'a', u[k]))
            writer.write(pos, stamp, joint_state(stamp, 'a', u[k]))
            strays = {200: [(pos, 10)], 250: [(cmd, 60), (cmd, 61)],
                      270: [(pos, 80), (cmd, 80)], n - 1: [(cmd, 100), (cmd, 101)]}
            for topic, j in strays.get(k, []):
                old = 10**18 + ts * j
                writer.write(topic, stamp + 1, joint_state(old, 'a', 9e-3))
    flight = read_flight(bag)
    np.testing.assert_array_equal(flight.position, u)
    np.testing.assert_array_equal(flight.commands, u)
    assert any('2 /actuator/position samples stamped before one fed before them' in w
               for w in flight.warnings), flight.warnings
    assert any('5 /actuator/command messages stamped no later than one before them' in w
               for w in flight.warnings), flight.warnings


def test_commands_that_lag_beyond_the_pairing_queue_are_dropped_as_the_node_drops_them(
        tmp_path: Path) -> None:
    """Commands logged 10 samples after their positions: a queue of 5 cannot wait for them."""
    n, ts = 100, 10**7
    bag = tmp_path / 'lag'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos, cmd = (writer.add_connection(f'/actuator/{t}', JOINT_STATE, typestore=TYPESTORE)
                    for t in ('position', 'command'))
        for k in range(n + 10):
            stamp = 10**18 + ts * k
            if k < n:
                writer.write(pos, stamp, joint_state(stamp, 'a', 0.0))
            if k >= 10:
                writer.write(cmd, stamp + 1, joint_state(stamp - 10 * ts, 'a', 0.0))
    assert len(read_flight(bag).t) == n
    short = evaluate_bag(bag, ToolParameters.from_flat({'pairing_queue': 5}))
    assert 0 < len(short.flight.t) < n
    assert any('/actuator/position samples unpaired' in w for w in short.warnings)


def test_an_x_m_stamped_apart_from_the_commands_does_not_pace_the_pairing(
        tmp_path: Path) -> None:
    """Another tool's Fault Model stamping x_M with its own clock: paired on the commands."""
    n, ts = 50, 10**7
    bag = tmp_path / 'own_clock'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos, cmd, model = (writer.add_connection(f'/{t}', JOINT_STATE, typestore=TYPESTORE)
                           for t in ('actuator/position', 'actuator/command',
                                     'fault_model/position'))
        for k in range(n):
            stamp = 10**18 + ts * k
            writer.write(pos, stamp, joint_state(stamp, 'a', 0.0))
            writer.write(cmd, stamp, joint_state(stamp, 'a', 0.0))
            writer.write(model, stamp + 1, joint_state(stamp + 1000, 'a', 0.0))
    record = read_flight(bag)
    assert len(record.t) == n and np.isnan(record.fault_model_position).all()
    assert any('0 distinct stamps of the 50 /fault_model/position samples are a command\'s' in w
               for w in record.warnings), record.warnings


def test_a_ground_truth_that_turns_false_again_is_warned_about(tmp_path: Path) -> None:
    n = 400
    truth = np.zeros(n, bool)
    truth[100:150] = truth[250:] = True
    bag = write_bag(tmp_path / 'toggle', BagSignals(
        10**18 + 10**7 * np.arange(n), np.zeros(n), np.zeros(n), disconnected=truth))
    flight = read_flight(bag)
    assert flight.ground_truth_time == pytest.approx(1.0)
    assert any('the ground truth /plant/disconnected turns false again 0.5 s after it turned'
               ' true (a disconnection is permanent)' in w for w in flight.warnings)


def test_player_refuses_an_unreadable_bag_in_one_line(tmp_path: Path) -> None:
    run = subprocess.run([PYTHON, '-m', 'hydrofdi_ros.nodes.bag_player', '--ros-args', '-p',
                          f'bag:={tmp_path / "absent"}'], capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 2
    assert 'absent: not a bag (a rosbag2 directory or an .mcap file)' in run.stderr
    assert 'Traceback' not in run.stderr


def test_namespaces(tmp_path: Path) -> None:
    one = write_synthetic_flight(tmp_path / 'one', SyntheticFlight(duration=2.0),
                                 namespaces=('/left_aileron',))
    assert read_flight(one).namespace == '/left_aileron'
    assert read_flight(one, 'left_aileron').namespace == '/left_aileron'
    with pytest.raises(BagError, match='no contract topic under namespace /right_aileron'
                                       r' \(namespaces in the bag: /left_aileron\)'):
        read_flight(one, '/right_aileron')

    both = write_synthetic_flight(tmp_path / 'both', SyntheticFlight(
        duration=2.0, ground_truth_time=1.0), namespaces=('/left_aileron', '/right_aileron'))
    with pytest.raises(BagError, match=r'several actuator namespaces \(/left_aileron, '
                                       r'/right_aileron\)'):
        read_flight(both)
    right = read_flight(both, namespace='right_aileron')
    assert right.namespace == '/right_aileron' and len(right.t) == 200
    assert right.ground_truth_time == pytest.approx(1.0)
    assert_decoding_matches_rosbags(both)


def test_a_root_ground_truth_is_the_only_actuators(tmp_path: Path) -> None:
    """A rig remapped into a namespace, its simulator's truth left at the root."""
    def write(bag: Path, namespaces: tuple[str, ...], truths: tuple[str, ...] = ('',),
              truth_type: str = BOOL, silent: tuple[str, ...] = ()) -> Path:
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            signals = [writer.add_connection(f'{ns}/actuator/{topic}', JOINT_STATE,
                                             typestore=TYPESTORE)
                       for ns in namespaces for topic in ('position', 'command')]
            truth = {ns: writer.add_connection(f'{ns}/plant/disconnected', truth_type,
                                               typestore=TYPESTORE) for ns in truths}
            text = TYPESTORE.types['std_msgs/msg/String'](data='on')
            for k in range(100):
                stamp = 10**18 + k * 10**7
                for connection in signals:
                    writer.write(connection, stamp, joint_state(stamp, 'a', k * TICK))
                for n, (ns, connection) in enumerate(truth.items()):
                    if ns in silent:
                        continue
                    if truth_type != BOOL:
                        writer.write(connection, stamp, TYPESTORE.serialize_cdr(text, truth_type))
                    elif k in (0, 60 + 10 * n):
                        writer.write(connection, stamp, boolean(k > 0))
        return bag

    one = read_flight(write(tmp_path / 'one', ('/left_aileron',)))
    assert one.has_ground_truth and one.ground_truth_time == pytest.approx(0.6)
    assert any('ground truth is at the root (/plant/disconnected), the actuator under'
               ' /left_aileron: taken' in w for w in one.warnings), one.warnings
    # The recorder's empty connection of the namespace's own truth does not hide the root's.
    empty = read_flight(write(tmp_path / 'empty', ('/left_aileron',), ('', '/left_aileron'),
                              silent=('/left_aileron',)))
    assert empty.ground_truth_time == pytest.approx(0.6), empty.warnings
    # The namespace's own truth comes first; the root's is not the root actuator's alone.
    own = read_flight(write(tmp_path / 'own', ('/left_aileron',), ('', '/left_aileron')))
    assert own.ground_truth_time == pytest.approx(0.7) and not own.warnings, own.warnings
    for name, namespaces, truths in (('two', ('/left_aileron', '/right_aileron'), ('',)),
                                     ('root', ('', '/right_aileron'), ('',)),
                                     ('other', ('/right_aileron',), ('', '/left_aileron'))):
        two = read_flight(write(tmp_path / name, namespaces, truths), 'right_aileron')
        assert not two.has_ground_truth and two.ground_truth_time is None, name
        assert any('several actuators: not taken as /right_aileron' in w
                   for w in two.warnings), (name, two.warnings)
    # A root topic of that name but another type is not a ground truth (nor an error).
    other = read_flight(write(tmp_path / 'string', ('/left_aileron',),
                              truth_type='std_msgs/msg/String'))
    assert not other.has_ground_truth and not other.warnings, other.warnings


def test_other_systems_topics_named_like_the_contract_make_no_namespace(tmp_path: Path) -> None:
    """A camera's ``detector/fault`` (another type) is not a second actuator's."""
    bag = tmp_path / 'aircraft'
    string = TYPESTORE.types['std_msgs/msg/String']
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos = writer.add_connection('/left_aileron/actuator/position', JOINT_STATE,
                                    typestore=TYPESTORE)
        cmd = writer.add_connection('/left_aileron/actuator/command', JOINT_STATE,
                                    typestore=TYPESTORE)
        other = writer.add_connection('/camera/detector/fault', 'std_msgs/msg/String',
                                      typestore=TYPESTORE)
        for k in range(20):
            stamp = 10**18 + k * 10**7
            writer.write(pos, stamp, joint_state(stamp, 'a', k * TICK))
            writer.write(cmd, stamp, joint_state(stamp, 'a', -k * TICK))
            text = TYPESTORE.serialize_cdr(string(data='person'), 'std_msgs/msg/String')
            writer.write(other, stamp, text)
    record = read_flight(bag)
    assert record.namespace == '/left_aileron' and len(record.t) == 20
    with pytest.raises(BagError, match='no actuator/position under namespace /camera'):
        read_flight(bag, 'camera')


def test_stamps_on_another_clock_than_the_log_times(tmp_path: Path) -> None:
    """A rig stamping from 0, a recorder logging epoch times: one clock, with a warning."""
    bag = tmp_path / 'rig_clock'
    epoch, latency = 1_734_000_000 * 10**9, 2_000_000
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos = writer.add_connection('/actuator/position', JOINT_STATE, typestore=TYPESTORE)
        cmd = writer.add_connection('/actuator/command', JOINT_STATE, typestore=TYPESTORE)
        truth = writer.add_connection('/plant/disconnected', BOOL, typestore=TYPESTORE)
        for k in range(200):
            stamp, log = k * 10**7, epoch + k * 10**7 + latency
            writer.write(pos, log, joint_state(stamp, 'a', 0.0))
            writer.write(cmd, log, joint_state(stamp, 'a', 0.0))
            if k in (0, 150):
                writer.write(truth, log, boolean(k == 150))
    record = read_flight(bag)
    assert any('stamps and log times differ by 1.734e+09 s (two clocks' in w
               for w in record.warnings), record.warnings
    assert record.t[0] == 0.0 and record.t[-1] == pytest.approx(1.99)
    assert record.ground_truth_time == pytest.approx(record.t[150])


@pytest.mark.parametrize('offset', [0.95, 0.3, -0.08])
def test_a_recorder_clock_ahead_of_the_rig(tmp_path: Path, offset: float) -> None:
    """Log times off the stamps by under a second: beyond 0.1 s another clock, within, latency."""
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    expected = evaluate_bag(source, ToolParameters())
    bag = rewrite_with_rosbags(source, tmp_path / 'ahead', log_offset_ns=round(offset * 1e9))
    result = evaluate_bag(bag, ToolParameters())
    assert expected.score.detection_time == pytest.approx(1.9)
    other_clock = abs(offset) > 0.1
    assert result.score.detection_time == pytest.approx(1.9 if other_clock else 1.9 - offset)
    assert np.array_equal(result.run.outputs['fault'], expected.run.outputs['fault'])
    warned = any(f'differ by {offset:g} s (two clocks, or samples logged late)' in w
                 for w in result.warnings)
    assert warned == other_clock, result.warnings


def test_samples_logged_late_by_a_recorder_that_fell_behind(tmp_path: Path) -> None:
    """
    One clock, the samples logged up to 5 s late (a run faster than real time), the truth not.

    The median offset (2.5 s) was taken for a second clock and moved the samples by it:
    the fault was detected 4.4 s after it instead of 1.9 s.
    """
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    start = evaluate_bag(source, ToolParameters()).flight.start_ns

    def late(topic: str, log_ns: int) -> int:
        into = (log_ns - start) / 60e9          # the backlog grows, then clears at the end
        return log_ns if topic == '/plant/disconnected' else log_ns + round(
            5e9 * min(into, 1.0 - into) * 2)

    result = evaluate_bag(rewrite_with_rosbags(source, tmp_path / 'late', log_time=late),
                          ToolParameters())
    assert result.score.detection_time == pytest.approx(1.9)
    assert any('s off their stamps (a recorder that fell behind' in w
               for w in result.warnings), result.warnings


def test_a_bag_played_ten_times_as_fast_and_logged_on_a_wall_clock(tmp_path: Path) -> None:
    """
    The stamps a replay's (original), the log times a wall clock's, 10 s of them a minute.

    Moved by the median offset, the truth was 27 s off the samples: a false alarm.
    """
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    expected = evaluate_bag(source, ToolParameters())
    start, wall = expected.flight.start_ns, 1_734_000_000 * 10**9
    result = evaluate_bag(rewrite_with_rosbags(
        source, tmp_path / 'fast', log_time=lambda _, log_ns: wall + (log_ns - start) // 10),
        ToolParameters())
    assert result.score.detection_time == pytest.approx(expected.score.detection_time, abs=1e-3)
    assert np.array_equal(result.run.outputs['fault'], expected.run.outputs['fault'])
    assert any('stamps run 10 times as fast as the log times' in w
               for w in result.warnings), result.warnings


def test_decisions_recorded_twice_are_said_to_make_the_agreement_meaningless(
        tmp_path: Path) -> None:
    """Not one recorded decision per fed sample: the agreement figure is warned about."""
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    bag = rewrite_with_rosbags(source, tmp_path / 'twice', twice='/detector/decisions')
    result = evaluate_bag(bag, ToolParameters())
    assert result.online.messages == 1200 and result.online.fed_samples == 600
    assert any('1200 detector/decisions messages for 600 fed samples (messages recorded twice'
               in w
               for w in result.warnings), result.warnings
    shipped = evaluate_bag(source, ToolParameters())
    assert not any('online agreement' in w for w in shipped.warnings)
    # Positions recorded twice: duplicates, said so, not unpaired; the same decisions.
    bag = rewrite_with_rosbags(source, tmp_path / 'positions', twice='/actuator/position')
    result = evaluate_bag(bag, ToolParameters())
    assert any('600 /actuator/position samples repeat the stamp of one before them' in w
               for w in result.warnings), result.warnings
    assert not any('unpaired' in w for w in result.warnings), result.warnings
    assert np.array_equal(result.run.outputs['fault'], shipped.run.outputs['fault'])
    # So are x_M recorded twice.
    bag = rewrite_with_rosbags(source, tmp_path / 'models', twice='/fault_model/position')
    result = evaluate_bag(bag, ToolParameters())
    assert any('600 /fault_model/position samples repeat the stamp of one before them' in w
               for w in result.warnings), result.warnings
    assert not any('unpaired' in w for w in result.warnings), result.warnings
    assert result.flight.unpaired.get('fault_model/position') == 0
    np.testing.assert_array_equal(result.flight.fault_model_position,
                                  shipped.flight.fault_model_position)


def test_commands_of_one_log_time_are_taken_in_stamp_order(tmp_path: Path) -> None:
    """Ties of a coarse recorder clock, stored in another order: the same flight."""
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    expected = evaluate_bag(source, ToolParameters())
    bag = rewrite_with_rosbags(source, tmp_path / 'ties', reverse_ties=True)
    with open_bag(bag) as raw:
        log = raw.messages(['/actuator/command'])['/actuator/command'].log_ns
    assert (np.diff(log) == 0).sum() > 50            # the shipped bag's simulated-time ties
    result = evaluate_bag(bag, ToolParameters())
    assert np.array_equal(result.flight.command, expected.flight.command)
    assert np.array_equal(result.run.outputs['fault'], expected.run.outputs['fault'])
    assert result.warnings == expected.warnings
    air = ToolParameters(detector={'use_dynamic_pressure': True})
    expected, result = evaluate_bag(source, air), evaluate_bag(bag, air)
    assert np.array_equal(result.flight.dynamic_pressure, expected.flight.dynamic_pressure)
    assert np.array_equal(result.run.outputs['fault'], expected.run.outputs['fault'])
    assert result.warnings == expected.warnings


def test_stamps_that_nearly_match_are_said_to(tmp_path: Path) -> None:
    """Commands stamped 2 ms after the positions pair none: the error says how far off."""
    some = [1 if k % 3 else 0 for k in range(20)]          # 1 ns late, but every third
    for name, late in (('late', [2_000_000] * 20), ('some', some)):
        with Writer(tmp_path / name, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            pos = writer.add_connection('/actuator/position', JOINT_STATE, typestore=TYPESTORE)
            cmd = writer.add_connection('/actuator/command', JOINT_STATE, typestore=TYPESTORE)
            for k in range(20):
                stamp = 10**18 + k * 10**7
                writer.write(pos, stamp, joint_state(stamp, 'a', 0.0))
                writer.write(cmd, stamp, joint_state(stamp + late[k], 'a', 0.0))
    with pytest.raises(BagError, match=r'no /actuator/position sample has the stamp of a'
                       r' /actuator/command sample \(the nearest /actuator/command stamps are a'
                       r' median \+0.002 s off theirs; INTERFACE.md pairs x and u by equal'):
        read_flight(tmp_path / 'late')
    record = read_flight(tmp_path / 'some')
    assert len(record.t) == 7
    assert any('13 /actuator/position samples unpaired (the nearest /actuator/command stamps'
               ' are a median +1e-09 s off theirs' in w for w in record.warnings), record.warnings


def test_commands_out_of_order_are_skipped_and_said_so(tmp_path: Path) -> None:
    """A repeated and a late command are skipped as the Fault Model node skips them."""
    bag = tmp_path / 'late'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos = writer.add_connection('/actuator/position', JOINT_STATE, typestore=TYPESTORE)
        cmd = writer.add_connection('/actuator/command', JOINT_STATE, typestore=TYPESTORE)
        for k in range(20):
            stamp = 10**18 + k * 10**7
            writer.write(pos, stamp, joint_state(stamp, 'a', 0.0))
            writer.write(cmd, stamp, joint_state(stamp, 'a', 0.0))
            if k in (5, 9):                # the same stamp again, then one from before
                old = stamp if k == 5 else stamp - 3 * 10**7
                writer.write(cmd, stamp, joint_state(old, 'a', 1.0))
    record = read_flight(bag)
    assert len(record.t) == 20 and not record.command.any()
    assert any('2 /actuator/command messages stamped no later than one before them (skipped'
               in w for w in record.warnings), record.warnings
    assert record.unpaired[COMMAND] == 0 and not any('unpaired' in w for w in record.warnings)


def test_bag_of_another_tool(tmp_path: Path) -> None:
    flight = SyntheticFlight(duration=3.0, fault_model=False, ground_truth=False)
    bag = write_synthetic_flight(tmp_path / 'rig', flight)
    record = read_flight(bag)
    u, x = flight.signals()
    assert record.start_ns == flight.start_ns and record.namespace == ''
    assert np.array_equal(record.t, (flight.stamps_ns() - flight.start_ns) / 1e9)
    assert np.allclose(record.t, np.arange(300) * 0.01, rtol=0, atol=1e-12)
    assert np.array_equal(record.command, u) and np.array_equal(record.position, x)
    assert record.fault_model_position is None and record.online_fault is None
    assert record.online_topic is None
    assert not record.has_ground_truth and record.ground_truth_time is None
    assert record.warnings == []
    assert_decoding_matches_rosbags(bag)


#: Topics whose messages of one log time ``reverse_ties`` stores in the reverse order.
TIED = ('/actuator/command', '/air_data/dynamic_pressure')


def rewrite_with_rosbags(source: Path, target: Path, storage: StoragePlugin = StoragePlugin.MCAP,
                         compression: CompressionMode = CompressionMode.NONE,
                         joints: tuple[str, ...] = (), log_offset_ns: int = 0,
                         reverse_ties: bool = False, twice: str = '',
                         log_time: Callable[[str, int], int] | None = None) -> Path:
    """
    Copy the bag ``source`` with the rosbags writer in another storage or compression.

    With ``joints`` (the actuator's name among others), each position and command
    carries every joint, as a joint state broadcaster publishes them; every log time
    is moved by ``log_offset_ns`` (a recorder whose clock is off the rig's), or made
    ``log_time(topic, log_ns)``; with
    ``reverse_ties``, commands and air data of one log time are stored in the reverse order; the
    messages of the topic ``twice`` are recorded twice.
    """
    writer = Writer(target, version=9, storage_plugin=storage)
    if compression != CompressionMode.NONE:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    with Reader(source) as reader, writer:
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=TYPESTORE,
                                           offered_qos_profiles=c.ext.offered_qos_profiles)
               for c in reader.connections}
        stored = list(reader.messages())
        if reverse_ties:
            stored = [stored[i] for i in sorted(range(len(stored)), key=lambda i: (
                stored[i][1], -i if stored[i][0].topic in TIED else i))]
        for connection, log_ns, data in stored:
            if joints and connection.topic in ('/actuator/position', '/actuator/command'):
                msg = TYPESTORE.deserialize_cdr(data, JOINT_STATE)
                others = 1e-3 * np.arange(1, len(joints) + 1) * (log_ns % 7)
                msg.position = np.where([j == msg.name[0] for j in joints], msg.position[0],
                                        others)
                msg.name, msg.velocity, msg.effort = list(joints), others, -others
                data = TYPESTORE.serialize_cdr(msg, JOINT_STATE)
            for _ in range(2 if connection.topic == twice else 1):
                writer.write(out[connection.id], log_time(connection.topic, log_ns)
                             if log_time else log_ns + log_offset_ns, data)
    return target


def rewrite_with_mcap(source: Path, target: Path, compression: CompressionType) -> Path:
    """Copy the bag ``source`` into one MCAP file of the mcap library's writer (no metadata)."""
    target.mkdir()
    with Reader(source) as reader, (target / 'flight.mcap').open('wb') as stream:
        writer = McapWriter(stream, compression=compression, chunk_size=64 * 1024)
        writer.start(profile='ros2', library='a test rig')
        channels = {c.id: writer.register_channel(c.topic, 'cdr', writer.register_schema(
            c.msgtype, 'ros2msg', c.msgdef.data.encode())) for c in reader.connections}
        for connection, log_ns, data in reader.messages():
            writer.add_message(channels[connection.id], log_time=log_ns, data=data,
                               publish_time=log_ns)
        writer.finish()
    return target


@pytest.mark.parametrize('form', ['file compression', 'message compression',
                                  'chunk compression', 'sqlite3', 'lz4 chunks',
                                  'one file', 'one file in a folder'])
def test_bags_in_the_forms_other_tools_write(tmp_path: Path, form: str) -> None:
    """Compressed, sqlite3 and single-file bags give the samples of the shipped bag."""
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    expected = read_flight(source)
    if form == 'lz4 chunks':
        bag = rewrite_with_mcap(source, tmp_path / 'rig', CompressionType.LZ4)
    elif form.startswith('one file'):
        (tmp_path / 'rig').mkdir()
        bag = Path(shutil.copy(source / 'faulty_roll_0.mcap', tmp_path / 'rig' / 'flight.mcap'))
        if form.endswith('folder'):
            bag = bag.parent
    else:
        storage, mode = {
            'file compression': (StoragePlugin.MCAP, CompressionMode.FILE),
            'message compression': (StoragePlugin.MCAP, CompressionMode.MESSAGE),
            'chunk compression': (StoragePlugin.MCAP, CompressionMode.STORAGE),
            'sqlite3': (StoragePlugin.SQLITE3, CompressionMode.NONE)}[form]
        bag = rewrite_with_rosbags(source, tmp_path / 'copy', storage, mode)
    assert find_bags([bag]) == [bag]
    record = read_flight(bag)
    for field in ('t', 'position', 'command', 'fault_model_position', 'online_fault_t',
                  'online_fault'):
        assert np.array_equal(getattr(record, field), getattr(expected, field)), field
    assert record.ground_truth_time == expected.ground_truth_time
    assert record.online_topic == expected.online_topic
    if form == 'one file':
        assert record.warnings == []
    if form == 'message compression':       # its files alone: rosbags decompresses, not mcap
        with pytest.raises(BagError, match='rosbag2 message compression'):
            read_flight(bag / 'copy.mcap')


def test_a_joint_state_broadcasters_bag_gives_the_actuators_joint(tmp_path: Path) -> None:
    """Positions and commands of several joints: the ``actuator_id`` one is read, else none."""
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll'
    expected = evaluate_bag(source, ToolParameters())
    assert expected.flight.name and ToolParameters().actuator_id == 'actuator'
    bag = rewrite_with_rosbags(source, tmp_path / 'rig', joints=('elevator', 'actuator', 'rudder'))
    assert_decoding_matches_rosbags(bag)
    result = evaluate_bag(bag, ToolParameters())
    assert np.array_equal(result.flight.position, expected.flight.position)
    assert np.array_equal(result.flight.command, expected.flight.command)
    assert np.array_equal(result.run.outputs['fault'], expected.run.outputs['fault'])
    assert result.score == expected.score and result.warnings == expected.warnings
    # Another actuator's id: none of its joints is it, every sample is dropped, and said so.
    assert np.array_equal(read_flight(bag).position, expected.flight.position)
    with pytest.raises(BagError, match=r"600 /actuator/position messages without one position per"
                       r" joint name and exactly one joint 'left_aileron' \(the first: names"
                       r" \['elevator', 'actuator', 'rudder'\], 3 positions\); that is every one"):
        read_flight(bag, joint='left_aileron')
    record = read_flight(bag, joint='rudder')
    assert not np.array_equal(record.position, expected.flight.position)
    # The command line's joint.
    assert main(['evaluate', str(bag), '--actuator-id', 'rudder']) == 0
    assert main(['evaluate', str(bag), '--actuator-id', 'left_aileron']) == 2


def test_other_joints_and_a_bad_fault_model_do_not_refuse_a_bag(tmp_path: Path) -> None:
    """Messages of other joints are not 'no reading'; the optional x_M topic refuses nothing."""
    bag = tmp_path / 'mixed'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos, cmd, model = (writer.add_connection(f'/{topic}', JOINT_STATE, typestore=TYPESTORE)
                           for topic in ('actuator/position', 'actuator/command',
                                         'fault_model/position'))
        for k in range(100):
            stamp = 10**18 + k * 10**7
            if k < 60:                        # another driver's joints, then a NaN, then ours
                msg = TYPESTORE.types[JOINT_STATE](
                    header=TYPESTORE.types['std_msgs/msg/Header'](
                        stamp=TYPESTORE.types['builtin_interfaces/msg/Time'](
                            *divmod(stamp, 10**9)), frame_id=''),
                    name=['elevator', 'rudder'], position=np.zeros(2), velocity=np.empty(0),
                    effort=np.empty(0))
                writer.write(pos, stamp, bytes(TYPESTORE.serialize_cdr(msg, JOINT_STATE)))
            else:
                writer.write(pos, stamp, joint_state(stamp, 'a', np.nan if k == 60 else 0.0))
            writer.write(cmd, stamp, joint_state(stamp, 'a', 0.0))
            writer.write(model, stamp, joint_state(10**18, 'a', 0.0))        # stamps unset
    record = read_flight(bag)
    assert len(record.t) == 39
    assert any("60 /actuator/position messages without one position per joint name" in w
               for w in record.warnings), record.warnings
    assert any('1 of the 40 /actuator/position samples have a position that is not a reading'
               in w for w in record.warnings), record.warnings
    assert np.isnan(record.fault_model_position).all()


@pytest.mark.parametrize('names, positions', [
    (['actuator'], [0.1]), ([], [0.1]), (['elevator', 'actuator', 'rudder'], [0.5, 0.2, -0.5]),
    (['actuator', 'other'], [0.1]), (['elevator', 'rudder'], [0.1, 0.2]),
    (['actuator', 'actuator'], [0.1, 0.2]), (['a', 'actuator'], [0.1, 0.2, 0.3]),
    (['actuator'], [])])
def test_live_and_offline_take_the_same_joint(names: list[str], positions: list[float]) -> None:
    """The nodes' joint_value and the offline decoding take, or refuse, the same position."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from hydrofdi_ros.nodes.common import joint_value

    msg = JointState(name=names, position=positions)
    try:
        live = joint_value(msg, 'actuator', named=False)
    except ValueError:
        live = None
    # As rclpy serialises it, as rosbags does, and big-endian (rosbags' path of the decoder).
    same = TYPESTORE.types[JOINT_STATE](
        header=TYPESTORE.types['std_msgs/msg/Header'](
            stamp=TYPESTORE.types['builtin_interfaces/msg/Time'](0, 0), frame_id=''),
        name=names, position=np.array(positions, float), velocity=np.empty(0),
        effort=np.empty(0))
    raws = [bytes(serialize_message(msg))] + [
        bytes(TYPESTORE.serialize_cdr(same, JOINT_STATE, little_endian=endian))
        for endian in (True, False)]
    _, offline, unnamed = decode_joint_states(raws, 'actuator')
    if live is None:
        assert np.isnan(offline).all() and unnamed.all()
    else:
        assert offline.tolist() == [live] * 3 and not unnamed.any()


def test_metadata_qos_other_than_the_files_is_read_linearly(tmp_path: Path) -> None:
    """
    A channel whose QoS differs from metadata.yaml's is read linearly, to the same samples.

    The rosbags reader yields nothing for it (bags of writers other than rosbag2).
    """
    bag = Path(shutil.copytree(Path(__file__).parents[1] / 'bags' / 'nominal_roll',
                               tmp_path / 'qos'))
    expected = read_flight(bag)
    metadata = bag / 'metadata.yaml'
    text = metadata.read_text()
    assert text.index('reliability: reliable') > text.index('name: /actuator/position')
    metadata.write_text(text.replace('reliability: reliable', 'reliability: best_effort', 1))
    record = read_flight(bag)
    assert any('/actuator/position: 0 of the 600 messages metadata.yaml lists' in w
               and 'read linearly' in w for w in record.warnings), record.warnings
    assert np.array_equal(record.t, expected.t)
    assert np.array_equal(record.position, expected.position)
    assert np.array_equal(record.command, expected.command)


def test_air_data_pairs_as_the_detector_node_does(tmp_path: Path) -> None:
    """
    Each sample gets the latest valid air data stamped at or before it, in arrival order.

    A bad pressure and a stamp no later than one before it are left out; with
    ``air_data`` the samples before the first and after the last are dropped (the node
    never feeds them). The air data may sit at the root, one source for the aircraft.
    """
    ts, start = 10**7, 10**18
    stamps = start + ts * np.arange(12)
    # (stamp index, pressure) in arrival order.
    arrivals = [(2, 5e3), (5, -1.0), (5, 5.1e3), (5, 9e3), (4, 8e3), (8, 5.2e3), (9, 5.3e3)]
    bag = tmp_path / 'air'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pos, cmd = (writer.add_connection(f'/left_aileron/actuator/{t}', JOINT_STATE,
                                          typestore=TYPESTORE) for t in ('position', 'command'))
        air = writer.add_connection('/air_data/dynamic_pressure', FLUID_PRESSURE,
                                    typestore=TYPESTORE)
        for k, stamp in enumerate(stamps.tolist()):
            writer.write(cmd, stamp, joint_state(stamp, 'a', 1e-3 * k))
            writer.write(pos, stamp, joint_state(stamp, 'a', 1e-3 * k))
        for n, (at, q) in enumerate(arrivals):        # log times in arrival order
            latest = max(a for a, _ in arrivals[:n + 1])
            writer.write(air, int(stamps[latest]) + n, fluid_pressure(int(stamps[at]), q))
    record = read_flight(bag)
    assert record.namespace == '/left_aileron' and record.dynamic_pressure is None
    flight = read_flight(bag, air_data=True)
    np.testing.assert_array_equal(flight.t, (stamps[2:10] - stamps[2]) / 1e9)  # from the first fed
    np.testing.assert_array_equal(flight.dynamic_pressure,
                                  [5e3, 5e3, 5e3, 5.1e3, 5.1e3, 5.1e3, 5.2e3, 5.3e3])
    text = ' '.join(flight.warnings)
    assert '1 /air_data/dynamic_pressure messages without a finite, non-negative' in text
    assert '2 /air_data/dynamic_pressure messages stamped no later than one before' in text
    assert ('2 for want of valid /air_data/dynamic_pressure data (none stamped at or before'
            ' them, or the pairing queue full') in text
    assert "2 waiting at the bag's end for one stamped at or after them" in text
    # The second library reads the topic with its type.
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    air_channel = next(c for c in summary.channels.values()
                       if c.topic == '/air_data/dynamic_pressure')
    assert summary.schemas[air_channel.schema_id].name == FLUID_PRESSURE
    plain = write_synthetic_flight(tmp_path / 'plain', SyntheticFlight(duration=0.3))
    with pytest.raises(BagError, match=r'plain: the bag has no topic /air_data/dynamic_pressure'
                                       r' \(use_dynamic_pressure is set\)$'):
        read_flight(plain, air_data=True)
    inside = write_synthetic_flight(tmp_path / 'inside', SyntheticFlight(duration=0.3),
                                    namespaces=('/left_aileron',))
    with pytest.raises(BagError, match=r'no topic /left_aileron/air_data/dynamic_pressure nor'
                                       r' /air_data/dynamic_pressure \('):
        read_flight(inside, air_data=True)


def test_online_decisions_preferred_to_the_latched_state(tmp_path: Path) -> None:
    flight = SyntheticFlight(duration=2.0)
    stamps = flight.stamps_ns()
    u, x = flight.signals()
    decisions = np.arange(len(stamps)) >= 120
    state = decisions.copy()
    state[50] = True                    # not what detector/decisions says
    older = write_bag(tmp_path / 'older', BagSignals(stamps, u, x, online_fault=state))
    record = read_flight(older)
    assert record.online_topic == 'detector/fault'
    assert record.online_fault.tolist() == state.tolist()
    both = write_bag(tmp_path / 'both', BagSignals(stamps, u, x, online_fault=state,
                                                   decisions=decisions),
                     namespaces=('/left_aileron',))
    record = read_flight(both)
    assert record.online_topic == 'detector/decisions'
    assert record.online_fault.tolist() == decisions.tolist()
    assert np.array_equal(record.online_fault_t, record.t)   # logged at their stamps
    assert_decoding_matches_rosbags(both)


def test_decisions_have_the_signal_qos() -> None:
    from rclpy.qos import DurabilityPolicy

    from hydrofdi_ros.nodes.bag_topics import topic_profile
    from hydrofdi_ros.nodes.common import SIGNAL_QOS

    assert topic_profile('detector/decisions') == SIGNAL_QOS       # keep-all, volatile
    assert topic_profile('detector/fault').durability == DurabilityPolicy.TRANSIENT_LOCAL


@pytest.fixture
def listener():
    """Make an rclpy node in this process collecting (stamp ns, position) per topic."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from hydrofdi_ros.nodes.common import SIGNAL_QOS, stamp_to_ns

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received: dict[str, list[tuple[int, float]]] = {}

    def subscribe(topic: str) -> None:
        received[topic] = []
        node.create_subscription(JointState, topic, lambda m: received[topic].append(
            (stamp_to_ns(m.header.stamp), m.position[0])), SIGNAL_QOS)

    clocks: list[int] = []
    node.create_subscription(Clock, '/clock', lambda m: clocks.append(stamp_to_ns(m.clock)),
                             SIGNAL_QOS)

    def spin_while(process: subprocess.Popen, timeout: float = 60.0) -> int:
        deadline = time.monotonic() + timeout
        while process.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):
            executor.spin_once(timeout_sec=0.05)
        return process.wait(timeout=5)

    yield subscribe, received, clocks, spin_while
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.mark.parametrize('rate, namespace, clock', [(0.0, 'replay', False),
                                                    (2.0, '', True)])
def test_player_delivers_every_message_in_order(tmp_path: Path, listener, rate: float,
                                                namespace: str, clock: bool) -> None:
    subscribe, received, clocks, spin_while = listener
    flight = SyntheticFlight(duration=3.0 if rate else 20.0, ground_truth_time=1.5)
    bag = write_synthetic_flight(tmp_path / 'played', flight, namespaces=('/left_aileron',))
    out = f'/{namespace}' if namespace else '/left_aileron'
    for topic in ('actuator/position', 'actuator/command', 'fault_model/position'):
        subscribe(f'{out}/{topic}')
    player = subprocess.Popen(
        [PYTHON, '-m', 'hydrofdi_ros.nodes.bag_player', '--ros-args', '-p', f'bag:={bag}',
         '-p', f'rate:={rate}', '-p', f'publish_clock:={str(clock).lower()}',
         '-p', 'wait_timeout:=3.0', *(['-p', f'namespace:={namespace}'] if namespace else [])],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    started = time.monotonic()
    assert spin_while(player) == 0, player.stdout.read()
    u, x = flight.signals()
    stamps = flight.stamps_ns().tolist()
    assert received[f'{out}/actuator/position'] == list(zip(stamps, x.tolist()))
    assert received[f'{out}/actuator/command'] == list(zip(stamps, u.tolist()))
    assert len(received[f'{out}/fault_model/position']) == len(stamps)
    if rate:
        assert time.monotonic() - started > flight.duration / rate
    if clock:
        assert clocks == sorted(clocks) and clocks[0] == stamps[0] and clocks[-1] == stamps[-1]


def test_player_plays_a_killed_bag(tmp_path: Path, listener) -> None:
    subscribe, received, _, spin_while = listener
    bag = tmp_path / 'killed'
    cut_bag(bag)
    (bag / 'metadata.yaml').unlink()
    with open_bag(bag) as raw:
        recovered = decode_joint_states(raw.messages(['/actuator/position'])[
            '/actuator/position'].data)[:2]
    subscribe('/actuator/position')
    player = subprocess.Popen(
        [PYTHON, '-m', 'hydrofdi_ros.nodes.bag_player', '--ros-args', '-p', f'bag:={bag}',
         '-p', 'rate:=0.0'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert spin_while(player) == 0
    assert 'no metadata.yaml' in player.stdout.read()
    assert received['/actuator/position'] == list(zip(*(a.tolist() for a in recovered)))
    assert 300 < len(recovered[0]) < 700


def test_clocks_hold_through_a_stray_equal_log_times_and_a_steady_offset() -> None:
    """The clock rule on (stamp, log time) arrays alone (bag_reader._clocks)."""
    class Bag:
        path = Path('bag')
    stamps = np.arange(600, dtype=np.int64) * 10**8
    epoch = 1_734_000_000 * 10**9
    rng = np.random.default_rng(0)
    cases = {
        # One sample logged 1.5 s late on a second clock: it took the bag for one clock.
        'stray': epoch + stamps + 2_000_000 + np.where(np.arange(600) == 300, 15 * 10**8, 0),
        # Every log time the same (a writer without a clock): it divided by zero.
        'equal': np.full(600, epoch),
        # A steady 0.15 s offset with 0.08 s of jitter: a second clock, moved by its median.
        'steady': stamps + 150_000_000 + rng.integers(-80_000_000, 80_000_000, 600),
    }
    shifts = {}
    for case, log in cases.items():
        warnings: list[str] = []
        clocks = bag_reader._clocks(Bag, 'x', stamps, log, warnings)
        shifts[case] = (clocks.shift, clocks.rate)
        assert any('two clocks' in w for w in warnings), (case, warnings)
    assert shifts['stray'] == (epoch + 2_000_000, 1.0)
    assert shifts['equal'][1] == 1.0
    assert abs(shifts['steady'][0] - 150_000_000) < 20_000_000 and shifts['steady'][1] == 1.0
