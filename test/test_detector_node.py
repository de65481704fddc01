"""The detector node alone, fed by this test over DDS."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosbags.rosbag2 import StoragePlugin, Writer
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Bool, Float64

from hydrofdi_ros import synthetic_bag
from hydrofdi_ros.bag_reader import read_flight
from hydrofdi_ros.cdr import JOINT_STATE, TYPESTORE
from hydrofdi_ros.detector import make_detector, run_detector
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.nodes.common import (LATCHED_QOS, SIGNAL_QOS, joint_state, ns_to_stamp,
                                       sec_to_ns)
from hydrofdi_ros.offline import run_flight
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.params_file import ToolParameters
from hydrofdi_ros.sample_period import PERIOD_SPACINGS, derived_period
from hydrofdi_ros.scenario import Scenario, simulate

from conftest import spin_until

INPUTS = ('actuator/position', 'actuator/command', 'fault_model/position')
ACTUATOR_ID = 'actuator'


def make_flight(fault_time: float) -> dict[str, np.ndarray]:
    """Return a short flight, its stamps and its Fault Model output."""
    actuator = ActuatorParameters()
    sampled = simulate(Scenario(duration=30.0, fault_time=fault_time, seed=5), actuator)
    stamps = np.array([sec_to_ns(t) for t in sampled.t])
    return {'stamp': stamps, 't': stamps / 1e9, 'x': sampled.position, 'u': sampled.command,
            'x_m': simulate_fault_model(actuator, sampled.command, stamps / 1e9)}


@pytest.fixture(scope='module')
def flight() -> dict[str, np.ndarray]:
    """Return a flight with a disconnection at 15 s."""
    return make_flight(15.0)


@pytest.fixture(scope='module')
def nominal_flight() -> dict[str, np.ndarray]:
    """Return a flight without disconnection."""
    return make_flight(-1.0)


class Feeder:
    """Publishes the three inputs and records the detector's outputs."""

    def __init__(self, probe) -> None:
        self.probe = probe
        self.pubs = [probe.create_publisher(JointState, topic, SIGNAL_QOS) for topic in INPUTS]
        self.energy: list[float] = []
        self.residual: list[float] = []
        self.statistic: list[float] = []
        self.fault: list[bool] = []
        self.decisions: list[bool] = []
        self.status: list[DiagnosticStatus] = []
        outputs = [
            probe.create_subscription(Float64, 'detector/energy_difference',
                                      lambda m: self.energy.append(m.data), SIGNAL_QOS),
            probe.create_subscription(Float64, 'detector/residual',
                                      lambda m: self.residual.append(m.data), SIGNAL_QOS),
            probe.create_subscription(Float64, 'detector/statistic',
                                      lambda m: self.statistic.append(m.data), SIGNAL_QOS),
            probe.create_subscription(Bool, 'detector/fault',
                                      lambda m: self.fault.append(m.data), SIGNAL_QOS),
            probe.create_subscription(Bool, 'detector/decisions',
                                      lambda m: self.decisions.append(m.data), SIGNAL_QOS)]
        probe.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: self.status.extend(m.status), 100)
        # Every link matched (volatile outputs lose what is sent before), with time for the
        # other side of each to match too.
        assert spin_until(probe, lambda: all(p.get_subscription_count() for p in self.pubs)
                          and all(s.get_publisher_count() for s in outputs), 20)
        spin_until(probe, lambda: False, 0.5)

    def send(self, index: int, msg: JointState) -> None:
        self.pubs[index].publish(msg)

    def send_samples(self, flight: dict, samples: range, named: bool = True,
                     broadcast: bool = False) -> None:
        """
        Publish samples of ``flight`` (all three inputs) and wait for their outputs.

        Waits for one ``detector/decisions`` per sample, not ``detector/fault``: the
        latched depth-1 state may replace a decision by the next before it is taken.
        Without ``named``, the command and x_M come without a joint name (INTERFACE.md
        names the joint on the position only). With ``broadcast``, every input carries
        other joints too (:func:`among_other_joints`).
        """
        expected = len(self.energy) + len(samples)
        for k in samples:
            for index, key in enumerate(('x', 'u', 'x_m')):
                msg = joint_state(flight['stamp'][k], ACTUATOR_ID, flight[key][k])
                if index and not named:
                    msg.name = []
                self.send(index, among_other_joints(msg) if broadcast else msg)
            if k % 20 == 0:
                rclpy.spin_once(self.probe, timeout_sec=0.0)
        assert spin_until(self.probe, lambda: min(len(self.energy), len(self.residual),
                                                  len(self.statistic),
                                                  len(self.decisions)) >= expected, 20), (
            len(self.energy), expected)

    def latest_status(self) -> DiagnosticStatus:
        return self.status[-1]


def among_other_joints(msg: JointState) -> JointState:
    """Put the actuator's joint between two others, as a joint state broadcaster does."""
    msg.name = ['elevator', *msg.name, 'rudder']
    msg.position = [0.5, *msg.position, -0.5]
    return msg


def counters(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_outputs_equal_run_detector_sample_for_sample(start_node, probe, flight):
    """Every output, fed the actuator's joint among others (a joint state broadcaster's)."""
    detector = start_node('detector')
    feeder = Feeder(probe)
    n = len(flight['t'])
    feeder.send_samples(flight, range(n), broadcast=True)
    expected = run_detector(make_detector(ActuatorParameters(), preset='tuned'),
                            flight['t'], flight['x'], flight['u'], flight['x_m'])
    np.testing.assert_array_equal(feeder.energy, expected['energy_difference'])
    np.testing.assert_array_equal(feeder.residual, expected['energy_variance'])
    np.testing.assert_array_equal(feeder.statistic, expected['residual'])
    # Every decision, one message per fed sample, in order.
    np.testing.assert_array_equal(feeder.decisions, expected['fault'])
    # The latched state ends on the last decision (it may skip some on the way).
    last = bool(expected['fault'][-1])
    assert spin_until(probe, lambda: feeder.fault and feeder.fault[-1] == last, 10)
    assert len(feeder.fault) <= n

    # A late subscriber to detector/fault gets the current state at once.
    late: list[bool] = []
    probe.create_subscription(Bool, 'detector/fault', lambda m: late.append(m.data),
                              LATCHED_QOS)
    assert spin_until(probe, lambda: late, 10)
    assert late == [bool(expected['fault'][-1])]
    assert detector.stop() == 0


def test_a_lost_position_settles_nothing_and_a_lost_command_does(start_node, probe, flight):
    """
    A position lost with its x_M come: the Fault Model took the command, nothing settles.

    A sample lost with its command and x_M: the detector cannot know x_M exact, and the
    samples after it settle. Both in motion; the outputs are run_detector's told the same.
    """
    detector = start_node('detector')
    feeder = Feeder(probe)
    n = len(flight['t'])
    steps = np.abs(np.diff(flight['u'], prepend=flight['u'][0]))
    lost_position, lost_command = 60 + int(np.argmax(steps[60:100])), 101
    lost_command += int(np.argmax(steps[lost_command:140]))
    for k in range(n):
        for index, key in enumerate(('x', 'u', 'x_m')):
            if (k, index) != (lost_position, 0) and not (k == lost_command and index > 0):
                feeder.send(index, joint_state(flight['stamp'][k], ACTUATOR_ID, flight[key][k]))
        if k % 20 == 0:
            rclpy.spin_once(probe, timeout_sec=0.0)
    assert spin_until(probe, lambda: min(len(feeder.statistic), len(feeder.decisions)) >= n - 2,
                      30), (len(feeder.statistic), len(feeder.decisions))
    keep = np.ones(n, bool)
    keep[[lost_position, lost_command]] = False
    taken = np.zeros(n, int)
    taken[lost_position + 1] = 1
    expected = {}
    for told in ('taken', 'not told'):
        det = make_detector(ActuatorParameters(), preset='tuned')
        expected[told] = run_detector(det, flight['t'][keep], flight['x'][keep],
                                      flight['u'][keep], flight['x_m'][keep],
                                      commands_in_gap=taken[keep] if told == 'taken' else None)
        expected[told]['settling'] = det.settling_samples
    np.testing.assert_array_equal(feeder.residual, expected['taken']['energy_variance'])
    np.testing.assert_array_equal(feeder.statistic, expected['taken']['residual'])
    np.testing.assert_array_equal(feeder.decisions, expected['taken']['fault'])
    # Only the lost command settled: not told, the lost position settles too.
    settled = expected['taken']['settling']
    assert 0 < settled < expected['not told']['settling']
    status = wait_status(probe, feeder, lambda s: counters(s)['samples'] == str(n - 2))
    assert counters(status)['samples settling after gaps'] == str(settled)
    assert counters(status)['unpaired samples dropped'] == '2', counters(status)
    assert detector.stop() == 0


def test_a_rig_out_of_order_gets_the_same_decisions_offline(start_node, probe, flight,
                                                            tmp_path: Path):
    """
    Messages swapped, repeated, lost and late, to the node and into a bag in that order.

    The bag, read and run offline, gives the node's outputs sample for sample: the
    reader pairs as the node does (its StampPairing, fed the bag's x, u and x_M in
    arrival order). The node takes each odd group in the order sent: the test waits for
    it before and between.
    """
    x_, u_, xm_ = range(3)
    n = len(flight['t'])
    sent = np.ones(n, bool)
    sent[160] = False                              # a command lost: the x_M that follow
    x_m = np.full(n, np.nan)                        # are the Fault Model's without it
    x_m[sent] = simulate_fault_model(ActuatorParameters(), flight['u'][sent],
                                     flight['t'][sent])
    values = (flight['x'], flight['u'], x_m)

    def sample(k: int) -> list[tuple[int, int]]:
        return [(x_, k), (u_, k), (xm_, k)]

    odd = {40: [(u_, 40), (xm_, 40), (x_, 41), (x_, 40), (u_, 41), (xm_, 41)],
           80: [*sample(80), (x_, 80)],                  # a position twice
           120: [(u_, 120), (xm_, 120)],                 # a position lost
           160: [(x_, 160)],                              # its command lost
           200: [*sample(200), (x_, 190)],               # a position from before
           240: [(x_, 240), (x_, 241), (u_, 240), (xm_, 240), (u_, 241), (xm_, 241)],
           # x_M late, behind positions out of order: the samples wait for it, none lost
           260: [(u_, 260), (x_, 260), (u_, 261), (u_, 262), (x_, 262), (x_, 261),
                 (xm_, 260), (xm_, 261), (xm_, 262)]}
    groups, k = [], 0
    while k < n:
        if k in odd:
            groups.append((True, odd[k]))
            k += 1 + max(j for _, j in odd[k]) - k
        else:
            end = min([j for j in odd if j > k] + [n])
            groups.append((False, [m for j in range(k, end) for m in sample(j)]))
            k = end
    detector = start_node('detector')
    feeder = Feeder(probe)

    def settle() -> None:               # until no decision came for 0.3 s
        while True:
            count = len(feeder.decisions)
            spin_until(probe, lambda: False, 0.3)
            if len(feeder.decisions) == count:
                return

    bag = tmp_path / 'rig'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        topics = [writer.add_connection('/' + t, JOINT_STATE, typestore=TYPESTORE)
                  for t in INPUTS]
        latest = count = 0
        for slow, messages in groups:
            if slow:
                settle()
            for index, j in messages:
                stamp = int(flight['stamp'][j])
                feeder.send(index, joint_state(stamp, ACTUATOR_ID, values[index][j]))
                latest, count = max(latest, stamp), count + 1
                # Logged as sent: the bag's arrival order is the node's.
                writer.write(topics[index], latest + count - 1,
                             synthetic_bag.joint_state(stamp, ACTUATOR_ID, values[index][j]))
                if slow:
                    spin_until(probe, lambda: False, 0.05)
                elif count % 60 == 0:
                    rclpy.spin_once(probe, timeout_sec=0.0)
    settle()
    record = read_flight(bag)
    run = run_flight(record, ToolParameters())
    assert len(record.t) == n - 3 == len(feeder.decisions)      # 40, 120 and 160 dropped
    np.testing.assert_array_equal(feeder.decisions, run.outputs['fault'])
    np.testing.assert_array_equal(feeder.energy, run.outputs['energy_difference'])
    np.testing.assert_array_equal(feeder.residual, run.outputs['energy_variance'])
    np.testing.assert_array_equal(feeder.statistic, run.outputs['residual'])
    assert run.outputs['fault'].any()
    status = wait_status(probe, feeder, lambda s: counters(s)['samples'] == str(n - 3))
    assert counters(status)['duplicate stamps'] == '1'
    assert counters(status)['unpaired samples dropped'] == '3'
    text = ' '.join(record.warnings)
    assert '1 /actuator/position samples repeat the stamp' in text
    assert '1 /actuator/position samples stamped before one fed before them' in text
    assert record.unpaired == {'actuator/position': 2, 'actuator/command': 2,
                               'fault_model/position': 2}, record.unpaired
    assert detector.stop() == 0


def test_a_period_without_a_built_in_threshold_is_reported(start_node, probe):
    """Samples 0.02 s apart: the node says the 0.01 s level is used, on /diagnostics."""
    detector = start_node('detector')
    feeder = Feeder(probe)
    stamps = 1_000_000_000 + 20_000_000 * np.arange(20)
    for stamp in stamps.tolist():
        for index in range(len(INPUTS)):
            feeder.send(index, joint_state(stamp, ACTUATOR_ID, 0.0))
    status = wait_status(probe, feeder, lambda s: 'no built-in' in counters(s)['last problem'])
    for key in ('last problem', 'untabulated sample period'):
        assert ('no built-in tuned threshold for a sample period of 0.02 s: that of 0.01 s'
                in counters(status)[key])
    assert detector.stop() == 0


def test_jittery_stamps_and_a_new_period_are_reported(start_node, probe):
    """A 0.01 s clock stamped with 1 ms of jitter: the period is 0.01 s, the jitter said."""
    detector = start_node('detector')
    feeder = Feeder(probe)
    jitter = np.random.default_rng(6).normal(0, 1_000_000, 400).astype(np.int64)
    stamps = np.maximum.accumulate(1_000_000_000 + 10_000_000 * np.arange(400) + jitter)
    for stamp in np.unique(stamps).tolist():
        for index in range(len(INPUTS)):
            feeder.send(index, joint_state(stamp, ACTUATOR_ID, 0.0))
    status = wait_status(probe, feeder, lambda s: 'jitter' in counters(s)['last problem'])
    values = counters(status)
    assert values['last problem'].startswith('the stamps jitter by '), values
    assert 0.8 <= float(values['stamp jitter'].split(' ms')[0]) <= 1.2, values
    assert values['untabulated sample period'] == 'no'
    # Then the period doubles: said, the detector warming up again on the new one.
    later = stamps[-1] + 20_000_000 * np.arange(1, 101)
    for stamp in later.tolist():
        for index in range(len(INPUTS)):
            feeder.send(index, joint_state(stamp, ACTUATOR_ID, 0.0))
    status = wait_status(probe, feeder, lambda s: 'changes' in counters(s)['last problem'])
    problem = counters(status)['last problem']
    assert problem.startswith(
        'the detector ran at a sample period of 0.01 s (taken from the first stamps), but the'
        ' stamps are 0.02 s apart from about'), problem
    # Told in seconds after the first sample, as offline; and at the stamp (epoch seconds):
    # their difference is the first sample's stamp (to the rounding; within the first
    # second fed, should DDS have lost the very first).
    after = (later[0] - stamps[0]) / 1e9
    told = re.search(r'about (\S+) s after the first sample \(stamp (\S+) s\)', problem)
    assert told and after - 1.1 <= float(told[1]) <= after + 1.0, problem
    first = float(told[2]) - float(told[1])
    assert stamps[0] / 1e9 - 0.1 < first < stamps[0] / 1e9 + 1.0, problem
    assert detector.stop() == 0


def test_a_jittered_clock_gives_the_period_a_replay_of_its_bag_does(start_node, probe):
    """
    A 12.4 ms clock jittered by 0.5 ms, stamped in epoch ns: the node's period is a replay's.

    Its warm-up spacings in epoch seconds round to other µs than in seconds into a bag:
    fed epoch seconds, the node took 0.012371 s where a replay takes 0.012372 s (whether
    or not DDS lost the first sample); it feeds seconds since its first sample.
    """
    detector = start_node('detector')
    feeder = Feeder(probe)
    rng = np.random.default_rng(365)
    since = np.maximum.accumulate(12_400_000 * np.arange(40)
                                  + rng.normal(0, 500_000, 40).astype(np.int64))
    for stamp in (1_712_345_678_900_000_000 + since).tolist():
        for index in range(len(INPUTS)):
            feeder.send(index, joint_state(stamp, ACTUATOR_ID, 0.0))
    status = wait_status(probe, feeder, lambda s: counters(s)['untabulated sample period'] != 'no')
    told = counters(status)['untabulated sample period']
    replay = derived_period(np.diff(since[:PERIOD_SPACINGS + 1] / 1e9))
    assert told.startswith(f'no built-in tuned threshold for a sample period of {replay:g} s'), (
        told, replay)
    assert detector.stop() == 0


def test_stamps_that_give_no_sample_period_are_bad_input(start_node, probe, nominal_flight):
    """Epoch stamps 1 ns apart (one float second): counted bad; later samples are fed."""
    detector = start_node('detector')
    feeder = Feeder(probe)
    close = 1_700_000_000_000_000_000 + np.arange(PERIOD_SPACINGS + 1)
    for stamp in close.tolist():
        for index in range(len(INPUTS)):
            feeder.send(index, joint_state(stamp, ACTUATOR_ID, 0.0))
    status = wait_status(probe, feeder, lambda s: counters(s)['bad messages'] == '1')
    assert 'derive the sample period' in counters(status)['last problem']
    flight = {**nominal_flight, 'stamp': nominal_flight['stamp'] + close[-1] + 10 ** 9}
    feeder.send_samples(flight, range(0, 40))
    assert detector.proc.poll() is None
    assert detector.stop() == 0
    assert 'Traceback' not in detector.output()


def bad_messages(stamp: int) -> list[JointState]:
    """Position messages that break the contract, one of each kind."""
    nan, inf = joint_state(stamp, ACTUATOR_ID, 0.0), joint_state(stamp, ACTUATOR_ID, 0.0)
    nan.position, inf.position = [float('nan')], [float('inf')]
    absurd = joint_state(stamp, ACTUATOR_ID, 1e300)         # finite, but no reading
    empty = JointState()
    empty.header.stamp = joint_state(stamp, ACTUATOR_ID, 0.0).header.stamp
    mismatched = joint_state(stamp, ACTUATOR_ID, 0.0)
    mismatched.name = [ACTUATOR_ID, 'other']
    other = joint_state(stamp, 'right_aileron', 0.0)
    elsewhere = joint_state(stamp, 'elevator', 0.0)          # several joints, none the actuator
    elsewhere.name, elsewhere.position = ['elevator', 'rudder'], [0.0, 0.0]
    return [nan, inf, absurd, empty, mismatched, other, elsewhere]


def wait_status(probe, feeder: Feeder, predicate, timeout: float = 10.0) -> DiagnosticStatus:
    start = len(feeder.status)
    assert spin_until(probe, lambda: any(predicate(s) for s in feeder.status[start:]), timeout), (
        [(s.level, s.message, counters(s)) for s in feeder.status[-3:]])
    return next(s for s in reversed(feeder.status) if predicate(s))


def test_bad_input_is_counted_reported_and_harmless(start_node, probe, nominal_flight):
    flight = nominal_flight
    detector = start_node('detector', '-p', 'staleness_timeout:=1.0')
    feeder = Feeder(probe)
    feeder.send_samples(flight, range(0, 40))

    # Contract violations on the position input, with new stamps.
    for msg in bad_messages(flight['stamp'][40]):
        feeder.send(0, msg)
    status = wait_status(probe, feeder, lambda s: counters(s)['bad messages'] == '7')
    assert status.level == DiagnosticStatus.WARN
    assert status.name == f'hydrofdi_ros: {ACTUATOR_ID}' and status.hardware_id == ACTUATOR_ID
    # Its inputs' links, as the plant simulator's wait_for_pipeline reads them.
    assert counters(status)['node'] == '/detector'
    assert all(counters(status)[f'publishers matched: /{topic}'] == '1' for topic in INPUTS)
    assert 'publishers matched: /air_data/dynamic_pressure' in counters(status)
    assert counters(status)['subscribers matched: /detector/decisions'] == '1'

    # A duplicate and an out-of-order stamp.
    feeder.send(0, joint_state(flight['stamp'][39], ACTUATOR_ID, flight['x'][39]))
    feeder.send(0, joint_state(flight['stamp'][30], ACTUATOR_ID, flight['x'][30]))
    wait_status(probe, feeder, lambda s: counters(s)['duplicate stamps'] == '1'
                and counters(s)['out-of-order stamps'] == '1')

    # A burst of 10 000 bad messages.
    burst = bad_messages(flight['stamp'][41])[0]
    for _ in range(10_000):
        feeder.send(0, burst)
    wait_status(probe, feeder, lambda s: counters(s)['bad messages'] == '10007', 60)
    assert detector.proc.poll() is None

    # Good samples afterwards are processed normally, with or without joint names on the
    # command and x_M.
    feeder.send_samples(flight, range(42, 50))
    feeder.send_samples(flight, range(50, 60), named=False)

    # A position, a command and an x_M each from long before (a stamp left at 0, old
    # messages again): out of order, no restart; the samples go on.
    for index, k in enumerate((0, 5, 8)):
        feeder.send(index, joint_state(flight['stamp'][k], ACTUATOR_ID, 0.0))
    feeder.send_samples(flight, range(60, 62))
    # (A status may come between the stamps told out of order and the last samples paired.)
    status = wait_status(probe, feeder, lambda s: counters(s)['out-of-order stamps'] == '4'
                         and counters(s)['samples'] == '60')
    assert counters(status)['restarts'] == '0'

    # The clock jumps back (a bag restarted): the detector restarts.
    feeder.send_samples(flight, range(0, 30))
    status = wait_status(probe, feeder, lambda s: counters(s)['restarts'] == '1')
    assert 'reset' in counters(status)['last problem']

    # The command goes silent: WARN, then STALE when every input is silent.
    for k in range(30, 45):
        feeder.send(0, joint_state(flight['stamp'][k], ACTUATOR_ID, flight['x'][k]))
        feeder.send(2, joint_state(flight['stamp'][k], ACTUATOR_ID, flight['x_m'][k]))
        spin_until(probe, lambda: False, 0.1)
    status = wait_status(probe, feeder, lambda s: 'actuator/command' in s.message)
    assert status.level == DiagnosticStatus.WARN
    wait_status(probe, feeder, lambda s: s.level == DiagnosticStatus.STALE)

    assert not any(feeder.fault) and not any(feeder.decisions), 'no fault flag from bad input'
    assert detector.proc.poll() is None
    assert detector.stop() == 0
    assert 'Traceback' not in detector.output()


def test_positions_in_millimetres_are_warned_about(start_node, probe):
    """Readings beyond any actuator's stroke (a unit error): fed, but WARN once, saying why."""
    detector = start_node('detector')
    feeder = Feeder(probe)
    n = 20
    held = np.full(n, 0.3)                       # a 0.3 mm trim, sent in millimetres
    feeder.send_samples({'stamp': 10**9 + 10**7 * np.arange(n), 'x': held, 'u': held,
                         'x_m': held}, range(n))
    status = wait_status(probe, feeder, lambda s: 'millimetres?' in counters(s)['last problem'])
    assert counters(status)['last problem'] == (
        "actuator/position reaches 0.3 m, beyond a control-surface actuator's stroke:"
        ' INTERFACE.md gives positions in metres (millimetres?)')
    assert status.level == DiagnosticStatus.WARN and counters(status)['bad messages'] == '0'
    assert detector.output().count('millimetres?') == 1
    assert detector.stop() == 0


def air_data(stamp: int, q: float) -> FluidPressure:
    msg = FluidPressure(fluid_pressure=q)
    msg.header.stamp = ns_to_stamp(stamp)
    return msg


def test_air_data_goes_with_each_sample(start_node, probe, flight):
    """
    With use_dynamic_pressure: each sample gets the latest q stamped at or before it.

    Air data comes at a fifth of the rate and falls; the samples before its first
    message are dropped as unpaired, and bad ones (not finite, a stamp again) are counted
    and left out. Silent air data is a stale input.
    """
    detector = start_node('detector', '-p', 'use_dynamic_pressure:=true',
                          '-p', 'staleness_timeout:=1.0')
    feeder = Feeder(probe)
    air = probe.create_publisher(FluidPressure, 'air_data/dynamic_pressure', SIGNAL_QOS)
    assert spin_until(probe, lambda: air.get_subscription_count(), 20)
    n = len(flight['t'])
    given = np.full(n, np.nan)
    given[3::5] = 9e3 - 10.0 * np.arange(len(given[3::5]))
    given[-1] = 5e3
    for k in range(n):
        if k == 100:
            for bad in (float('nan'), float('inf')):
                air.publish(air_data(flight['stamp'][k], bad))
        if not np.isnan(given[k]):
            air.publish(air_data(flight['stamp'][k], given[k]))
        if k == 103:                                           # the same stamp again
            air.publish(air_data(flight['stamp'][k], 1.0))
        for index, key in enumerate(('x', 'u', 'x_m')):
            feeder.send(index, joint_state(flight['stamp'][k], ACTUATOR_ID, flight[key][k]))
        if k % 20 == 0:
            rclpy.spin_once(probe, timeout_sec=0.0)
    assert spin_until(probe, lambda: min(len(feeder.statistic), len(feeder.decisions)) >= n - 3,
                      30), (len(feeder.statistic), len(feeder.decisions))
    held = np.maximum.accumulate(np.where(np.isnan(given), -1, np.arange(n)))
    q = given[held[3:]]
    expected = run_detector(make_detector(ActuatorParameters(), use_dynamic_pressure=True),
                            flight['t'][3:], flight['x'][3:], flight['u'][3:],
                            flight['x_m'][3:], q)
    np.testing.assert_array_equal(feeder.residual, expected['energy_variance'])
    np.testing.assert_array_equal(feeder.statistic, expected['residual'])
    np.testing.assert_array_equal(feeder.decisions, expected['fault'])
    assert expected['fault'].any()
    status = wait_status(probe, feeder, lambda s: counters(s)['bad messages'] == '2'
                         and counters(s)['out-of-order stamps'] == '1'
                         and counters(s)['unpaired samples dropped'] == '3')
    assert counters(status)['samples'] == str(n - 3)
    assert counters(status)['dynamic pressure'] == '5000 Pa'

    # The flight again (the detector restarts, its flag down) without air data: the
    # samples wait, and the silent air data is a stale input.
    for k in range(15):
        for index, key in enumerate(('x', 'u', 'x_m')):
            feeder.send(index, joint_state(flight['stamp'][k], ACTUATOR_ID, flight[key][k]))
        spin_until(probe, lambda: False, 0.1)
    status = wait_status(probe, feeder, lambda s: 'air_data/dynamic_pressure' in s.message)
    assert status.level == DiagnosticStatus.WARN and 'stale input' in status.message
    assert counters(status)['restarts'] == '1' and len(feeder.decisions) == n - 3
    assert detector.stop() == 0
