"""The three nodes as processes over DDS, on simulated time, as fast as possible."""
from __future__ import annotations

import re
import signal
import subprocess
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hydrofdi_ros.nodes.common import SIGNAL_QOS
from hydrofdi_ros.nodes.plant_simulator import pipeline_present
from hydrofdi_ros.nodes.status import matched_counts, topic_ends, unmatched_links

from conftest import spin_until
from test_detector_node import counters

PIPELINE = Path(__file__).resolve().parents[1] / 'scripts' / 'pipeline.sh'
DURATION = 35.0
SAMPLE_PERIOD = 0.1
N_SAMPLES = int(round(DURATION / SAMPLE_PERIOD))


def run_pipeline(start_node, probe, fault_time: float, seed: int = 3) -> tuple[str, list[float]]:
    """Run one flight; return the detector's log and the ΔE_S it published."""
    energy: list[float] = []
    probe.create_subscription(Float64, 'detector/energy_difference',
                              lambda m: energy.append(m.data), SIGNAL_QOS)
    sim = ('-p', 'use_sim_time:=true')
    detector = start_node('detector', *sim)
    assert spin_until(probe, lambda: probe.count_publishers('detector/energy_difference') >= 1, 30)
    fault_model = start_node('fault_model', *sim)
    plant = start_node('plant_simulator', *sim, '-p', 'time_scale:=0.0',
                       '-p', 'publish_clock:=true', '-p', 'wait_for_pipeline:=true',
                       '-p', f'duration:={DURATION}', '-p', f'fault_time:={fault_time}',
                       '-p', f'seed:={seed}')
    assert plant.wait(120) == 0, plant.output()
    assert spin_until(probe, lambda: len(energy) >= N_SAMPLES, 30), detector.output()
    assert fault_model.stop() == 0
    assert detector.stop() == 0
    return detector.output(), energy


def flag_changes(log: str) -> list[tuple[str, float]]:
    """Return the detector's 'fault flag up/down at T s' lines."""
    return [(m[1], float(m[2])) for m in re.finditer(r'fault flag (up|down) at ([\d.]+) s', log)]


def test_disconnection_is_detected_within_10_s_and_latched(start_node, probe):
    fault_time = 15.0
    log, energy = run_pipeline(start_node, probe, fault_time)
    assert len(energy) == N_SAMPLES, 'every sample was processed once'
    assert 'unpaired 0' in log and 'bad 0' in log, log
    changes = flag_changes(log)
    assert changes and changes[0][0] == 'up', log
    assert fault_time <= changes[0][1] <= fault_time + 10.0, changes
    assert len(changes) == 1, f'the flag stays up: {changes}'


def test_plant_waits_for_the_pipeline_and_says_for_what(start_node, probe):
    positions: list[JointState] = []
    statuses: list[DiagnosticStatus] = []
    probe.create_subscription(JointState, 'actuator/position', positions.append, SIGNAL_QOS)
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: statuses.extend(m.status), 100)
    plant = start_node('plant_simulator', '-p', 'time_scale:=0.0', '-p', 'duration:=5.0',
                       '-p', 'wait_for_pipeline:=true')
    spin_until(probe, lambda: False, 4.0)
    assert not positions, 'no sample before a fault model and a detector are up'
    start_node('fault_model')
    # With the air data: the plant waits for that link too (CI once lost its first 19
    # messages in a recorder, and so the flight's first 1.9 s offline).
    detector = start_node('detector', '-p', 'use_dynamic_pressure:=true')
    assert plant.wait(60) == 0, plant.output()
    log = plant.output()
    waiting = next(line for line in log.splitlines() if 'waiting for the pipeline:' in line)
    assert 'a fault model and a detector' in waiting, log
    assert 'pipeline matched: the flight starts' in log, log
    # This probe does not report its matching: it had the grace, and every sample.
    assert spin_until(probe, lambda: len(positions) == 50, 10), len(positions)
    # The detector takes the burst from its queue in its own time: stopped before it has
    # taken all 50, it reported 0 samples on a loaded machine. Its own count says when, not
    # this probe's copy of its outputs: the plant waits for the pipeline's links, not for the
    # probe's, and CI once lost the first outputs sent before that link had matched.
    assert spin_until(probe, lambda: any(
        matched_counts(s)[0] == '/detector' and counters(s).get('samples') == '50'
        for s in statuses), 30), [counters(s) for s in statuses[-2:]]
    # The detector reported the links the plant waited for: air data and decisions too.
    keys = {kv.key for s in statuses if matched_counts(s)[0] == '/detector' for kv in s.values}
    assert {'publishers matched: /air_data/dynamic_pressure',
            'subscribers matched: /detector/decisions'} <= keys, keys
    assert detector.stop() == 0
    assert 'samples 50; bad 0' in detector.output(), detector.output()


def test_a_link_the_graph_does_not_show_yet_is_waited_for():
    # The plant has discovered the detector (on other topics) and the recorder's x_M
    # subscription, but not yet the detector's: the fault model has matched one
    # subscriber, the one the graph shows. The detector's report names the link.
    xm, me = '/fault_model/position', '/plant_simulator'
    reports = {'/detector': {('publishers', xm): 1}, '/fault_model': {('subscribers', xm): 1}}
    ends = {xm: topic_ends(xm, ['/fault_model'], ['/recorder'], reports)}
    assert ends[xm] == (['/fault_model'], ['/recorder', '/detector'])
    assert unmatched_links(me, ends, reports, {}, settled={'/recorder'}) == [
        f'/fault_model (subscribers of {xm})']
    # A node that does not report waits for its grace.
    reports['/fault_model'][('subscribers', xm)] = 2
    assert unmatched_links(me, ends, reports, {}, settled=()) == [
        f'/recorder (publishers of {xm})']
    assert unmatched_links(me, ends, reports, {}, settled={'/recorder'}) == []
    # The plant's own publishers: asked directly, against every end known.
    command = '/actuator/command'
    reports = {'/detector': {('publishers', command): 1}}
    ends = {command: topic_ends(command, [me], ['/fault_model'], reports)}
    assert unmatched_links(me, ends, reports, {command: 1}, settled={'/fault_model'}) == [
        f'{me} (subscribers of {command})']
    # The decisions: the detector has not matched the recorder yet, which has matched it.
    # A detector whose report lacks the link (another project's) has the grace.
    decisions = '/detector/decisions'
    reports = {'/detector': {('subscribers', decisions): 0},
               '/recorder': {('publishers', decisions): 1}}
    ends = {decisions: topic_ends(decisions, ['/detector'], ['/recorder'], reports)}
    assert unmatched_links(me, ends, reports, {}, settled={'/detector', '/recorder'}) == [
        f'/detector (subscribers of {decisions})']
    reports['/detector'] = {}
    assert unmatched_links(me, ends, reports, {}, settled=()) == [
        f'/detector (subscribers of {decisions})']
    assert unmatched_links(me, ends, reports, {}, settled={'/detector'}) == []


def test_a_recorder_does_not_stand_in_for_the_detector():
    plant, model, recorder, detector = '/plant_simulator', '/fault_model', '/recorder', '/detector'
    ends = {'actuator/position': ([plant], [recorder]),
            'actuator/command': ([plant], [model, recorder]),
            'fault_model/position': ([model], [recorder])}
    assert not pipeline_present(ends, detectors=[])
    assert not pipeline_present(ends, detectors=[detector])   # its inputs not discovered yet
    for _, subscribers in ends.values():
        subscribers.append(detector)
    assert pipeline_present(ends, detectors=[detector])
    ends['actuator/command'][1].remove(model)                  # x_M from no command
    assert not pipeline_present(ends, detectors=[detector])


def test_the_pipeline_script_says_which_node_failed_and_stops():
    """A node that stops at start-up (a bad preset): the script says so, with its error."""
    run = subprocess.run(['bash', str(PIPELINE), '--preset', 'bogus', '--no-record'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1, run
    assert 'pipeline: detector stopped (exit code 2) before the flight was over' in run.stderr
    assert "invalid parameter: preset = 'bogus'" in run.stderr


def test_sigterm_to_the_pipeline_script_stops_every_node(probe):
    """The plant simulator too (it ran in the foreground, and outlived a SIGTERM)."""
    script = subprocess.Popen(['bash', str(PIPELINE), '--no-record', '--time-scale', '1'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    nodes = {'plant_simulator', 'fault_model', 'detector'}
    try:
        assert spin_until(probe, lambda: nodes <= set(probe.get_node_names()), 60)
        script.send_signal(signal.SIGTERM)
        assert script.wait(60) == 143
    finally:
        script.kill()
    assert spin_until(probe, lambda: not nodes & set(probe.get_node_names()), 30), (
        probe.get_node_names())
