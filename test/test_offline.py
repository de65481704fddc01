"""
Offline tools on real bags: evaluate, calibrate, plot.

The bags hold simulated flights, bagged with rosbags.
"""
from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from hydrofdi_ros.campaign import run_campaign
from hydrofdi_ros.cli import main, plant_overrides
from hydrofdi_ros.detector import (PRESETS, WARMING_UP, default_threshold, make_detector,
                                   run_detector)
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.flight_conditions import random_scenarios
from hydrofdi_ros.bag_reader import BagError, read_flight
from hydrofdi_ros.offline import (calibrate_bags, evaluate_bag,
                                  fault_model_positions, run_flight, sample_period_of)
from hydrofdi_ros.parameters import ActuatorParameters, ParameterError
from hydrofdi_ros.sample_period import PERIOD_SPACINGS
from hydrofdi_ros.params_file import ToolParameters, load_tool_parameters, misspelt
from hydrofdi_ros.plant import PlantParameters
from hydrofdi_ros.plots import detectability_map
from hydrofdi_ros.scenario import Scenario, simulate
from hydrofdi_ros.synthetic_bag import JOINT_STATE, TYPESTORE, BagSignals, joint_state, write_bag

from battery_script import battery

ACTUATOR = ActuatorParameters()
START_NS = 1_700_000_000_000_000_000
#: A flight the default detector flags a few seconds after t_f, and its nominal twin.
FAULTY = Scenario(sample_period=0.01, seed=1, fault_time=22.0, duration=60.0)
NOMINAL = FAULTY.with_fault(-1.0)
BAG_KEYS = {'bag', 'faulty', 'fault_time', 'detected', 'detection_time', 'false_alarm',
            'first_alarm_time', 'online_agreement', 'warnings', 'sample_period', 'samples'}
SUMMARY_KEYS = {'detection_rate', 'missed_detection_rate', 'false_alarm_rate',
                'mean_detection_time', 'max_detection_time', 'bags'}


def offline_reference(scenario: Scenario) -> tuple[np.ndarray, dict[str, np.ndarray], object]:
    """x_M and the detector outputs of the simulated arrays (what the node would publish)."""
    f = simulate(scenario, ACTUATOR)
    x_m = simulate_fault_model(ACTUATOR, f.command, f.t)
    return x_m, run_detector(make_detector(ACTUATOR), f.t, f.position, f.command, x_m), f


def write_scenario_bag(path: Path, scenario: Scenario, truth: bool = True,
                       online: bool = False, flip_online_at: int | None = None,
                       decisions: bool = False, air: np.ndarray | None = None) -> Path:
    """
    Bag a simulated flight; ``online`` adds x_M and the online flags as the nodes publish.

    The flags go on ``detector/fault`` (``flip_online_at`` flips one there), as
    INTERFACE.md v1 has them; ``decisions`` adds them, unflipped, on
    ``detector/decisions`` too; ``air`` (per sample, NaN: none) adds the air data.
    """
    x_m, out, f = offline_reference(scenario)
    stamps = START_NS + np.round(f.t * 1e9).astype(np.int64)
    flags = out['fault'].copy()
    if flip_online_at is not None:
        flags[flip_online_at] = ~flags[flip_online_at]
    return write_bag(path, BagSignals(stamps, f.command, f.position,
                                      fault_model=x_m if online else None,
                                      disconnected=f.disconnected if truth else None,
                                      online_fault=flags if online else None,
                                      decisions=out['fault'] if decisions else None,
                                      dynamic_pressure=air))


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Write a folder with the faulty flight (with online outputs) and its nominal twin."""
    folder = tmp_path_factory.mktemp('bags')
    write_scenario_bag(folder / 'faulty', FAULTY, online=True)
    write_scenario_bag(folder / 'nominal', NOMINAL)
    return folder


#: P12 of docs/results.md: 1.5 ms servo lag, 0.5 GPa, 1.2e-4 m³ chambers, 500 N seals, 30 kg rod.
SOFT_PLANT = tuple(f'{name}={value}' for name, value in battery.PLANTS['P12'].items())


def run_cli(*args: str) -> int:
    return main([str(a) for a in args])


def test_evaluate_faulty_and_nominal(bags: Path, tmp_path: Path) -> None:
    out = tmp_path / 'eval.json'
    assert run_cli('evaluate', bags / 'faulty', bags / 'nominal', '--json', out) == 0
    result = json.loads(out.read_text())
    faulty, nominal = result['bags']
    assert BAG_KEYS <= set(faulty) and SUMMARY_KEYS <= set(result['summary'])
    assert faulty['bag'] == 'faulty' and faulty['faulty'] is True
    assert faulty['fault_time'] == pytest.approx(22.0)
    assert faulty['detected'] and not faulty['false_alarm']
    assert faulty['detection_time'] == pytest.approx(
        faulty['first_alarm_time'] - faulty['fault_time'])
    assert 0.0 < faulty['detection_time'] < 10.0
    assert faulty['sample_period'] == pytest.approx(0.01) and faulty['samples'] == 6000
    assert nominal['faulty'] is False and not nominal['detected'] and not nominal['false_alarm']
    assert nominal['first_alarm_time'] is None
    summary = result['summary']
    assert summary['bags'] == 2 and summary['detection_rate'] == 1.0
    assert summary['missed_detection_rate'] == 0.0 and summary['false_alarm_rate'] == 0.0
    assert summary['mean_detection_time'] == pytest.approx(faulty['detection_time'])


def test_folder_of_bags_gives_the_summary(bags: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'eval.json'
    assert run_cli('evaluate', bags, '--json', out) == 0
    result = json.loads(out.read_text())
    assert [b['bag'] for b in result['bags']] == ['faulty', 'nominal']
    assert result['summary']['bags'] == 2 and result['summary']['false_alarm_rate'] == 0.0
    printed = capsys.readouterr().out
    assert '| faulty |' in printed and 'detection' in printed and '100.0 %' in printed


def test_offline_decisions_equal_run_detector(bags: Path) -> None:
    x_m, reference, _ = offline_reference(FAULTY)
    evaluation = evaluate_bag(bags / 'faulty', ToolParameters())
    np.testing.assert_allclose(evaluation.run.x_m, x_m, rtol=0, atol=1e-12)
    for name in ('fault', 'state'):
        np.testing.assert_array_equal(evaluation.run.outputs[name], reference[name])
    np.testing.assert_allclose(evaluation.run.outputs['residual'], reference['residual'],
                               rtol=1e-9, atol=1e-12)


def test_offline_air_data_decisions_equal_run_detector(tmp_path: Path) -> None:
    """
    With ``use_dynamic_pressure`` the bag's air data goes to the detector, held per sample.

    It comes every fourth sample from the second one (and at the last): the first sample
    has none and is dropped, the others get the latest stamped at or before them.
    """
    f = simulate(FAULTY, ACTUATOR)
    n = len(f.t)
    air = np.full(n, np.nan)
    air[1::4] = 9e3 - 0.5 * np.arange(len(air[1::4]))
    air[-1] = 8e3
    bag = write_scenario_bag(tmp_path / 'air', FAULTY, air=air)
    params = ToolParameters.from_flat({'use_dynamic_pressure': True})
    assert params.air_data
    evaluation = evaluate_bag(bag, params)
    held = air[np.maximum.accumulate(np.where(np.isnan(air), 0, np.arange(n)))][1:]
    x_m = simulate_fault_model(ACTUATOR, f.command, f.t)
    reference = run_detector(make_detector(ACTUATOR, use_dynamic_pressure=True), f.t[1:],
                             f.position[1:], f.command[1:], x_m[1:], held)
    assert len(evaluation.flight.t) == n - 1
    for name in ('fault', 'state'):
        np.testing.assert_array_equal(evaluation.run.outputs[name], reference[name])
    assert evaluation.score.detected
    with pytest.raises(BagError, match='use_dynamic_pressure is set'):
        evaluate_bag(write_scenario_bag(tmp_path / 'plain', FAULTY), params)


def test_calibrate_with_air_data(tmp_path: Path) -> None:
    """A parameter file with use_dynamic_pressure calibrates on the bag's air data and keeps it."""
    f = simulate(NOMINAL, ACTUATOR)
    bag = write_scenario_bag(tmp_path / 'nominal_air', NOMINAL, air=f.dynamic_pressure)
    params = tmp_path / 'air.yaml'
    params.write_text('/**:\n  ros__parameters:\n    use_dynamic_pressure: true\n')
    cal = tmp_path / 'calibrated.yaml'
    assert run_cli('calibrate', bag, '--params', params, '--out', cal) == 0
    calibrated = load_tool_parameters(cal)
    assert calibrated.air_data
    assert calibrated.detector['tuned_threshold'] >= default_threshold('tuned', 0.01)
    assert run_cli('calibrate', write_scenario_bag(tmp_path / 'plain', NOMINAL),
                   '--params', params, '--out', tmp_path / 'no.yaml') == 2


def test_online_agreement(bags: Path, tmp_path: Path) -> None:
    agree = evaluate_bag(bags / 'faulty', ToolParameters()).online
    assert agree.topic == 'detector/fault'      # a v1 bag: no detector/decisions
    assert agree.fraction == 1.0 and agree.compared == 6000
    assert agree.first_disagreement_time is None
    flipped = write_scenario_bag(tmp_path / 'flipped', FAULTY, online=True, flip_online_at=1234)
    agree = evaluate_bag(flipped, ToolParameters()).online
    assert agree.compared == 6000 and agree.fraction == pytest.approx(1 - 1 / 6000)
    assert agree.first_disagreement_time == pytest.approx(12.34)


def test_online_agreement_prefers_the_decisions_topic(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    bag = write_scenario_bag(tmp_path / 'both', FAULTY, online=True, flip_online_at=1234,
                             decisions=True)
    out = tmp_path / 'eval.json'
    assert run_cli('evaluate', bag, '--json', out) == 0
    agree = json.loads(out.read_text())['bags'][0]['online_agreement']
    assert agree == {'compared': 6000, 'fraction': 1.0, 'first_disagreement_time': None,
                     'messages': 6000, 'fed_samples': 6000, 'topic': 'detector/decisions'}
    assert '100.00 % of 6000 (detector/decisions)' in capsys.readouterr().out


def test_decisions_of_a_late_recorder_are_matched_to_the_last_samples(tmp_path: Path) -> None:
    """A recorder that subscribed late to detector/decisions lost its first ones only."""
    x_m, out, f = offline_reference(FAULTY)
    stamps = START_NS + np.round(f.t * 1e9).astype(np.int64)
    bag = write_bag(tmp_path / 'late', BagSignals(stamps, f.command, f.position, fault_model=x_m,
                                                  disconnected=f.disconnected,
                                                  decisions=out['fault'][500:]))
    agree = evaluate_bag(bag, ToolParameters()).online
    assert agree.topic == 'detector/decisions'
    assert (agree.compared, agree.messages, agree.fed_samples) == (5500, 5500, 6000)
    assert agree.fraction == 1.0 and agree.first_disagreement_time is None


def test_decisions_of_a_bag_cut_short_are_matched_to_their_samples(tmp_path: Path) -> None:
    """
    A recording cut short (a killed recorder) keeps samples whose decisions came after it.

    The run of decisions starts at the sample fed by the first one's log time: matched to
    the last samples (as after a late subscription), they were as many samples off as
    decisions were lost (98.96 % of 288 where every decision agrees, on the example bag
    as recorded before detector/statistic).
    """
    source = Path(__file__).parents[1] / 'bags' / 'faulty_roll' / 'faulty_roll_0.mcap'
    size = source.stat().st_size
    cut_short = 0
    for k, share in enumerate(np.linspace(0.2, 0.9, 29)):
        (tmp_path / f'cut{k}').mkdir()
        cut = Path(shutil.copy(source, tmp_path / f'cut{k}' / 'flight.mcap'))
        with open(cut, 'r+b') as file:
            file.truncate(int(share * size))
        agree = evaluate_bag(cut, ToolParameters()).online
        assert agree.topic == 'detector/decisions'
        assert agree.fraction == 1.0 and agree.first_disagreement_time is None
        cut_short += agree.compared < agree.fed_samples
    assert cut_short      # some cuts keep samples without their decisions


def test_position_and_command_only_at_0_1_s(tmp_path: Path) -> None:
    bag = write_scenario_bag(tmp_path / 'bare', Scenario(sample_period=0.1, duration=30.0),
                             truth=False)
    record = evaluate_bag(bag, ToolParameters()).to_dict()
    assert record['sample_period'] == pytest.approx(0.1) and record['samples'] == 300
    assert record['faulty'] is None and record['false_alarm'] is None
    assert record['detection_time'] is None and record['online_agreement'] is None


def test_a_period_without_a_built_in_threshold_is_warned_about(tmp_path: Path) -> None:
    """At 0.02 s the tuned level of 0.01 s is used: evaluate says so; a given one is not."""
    bag = write_scenario_bag(tmp_path / 'fifty_hz', Scenario(sample_period=0.02, duration=10.0))
    warned = evaluate_bag(bag, ToolParameters()).warnings
    assert any('no built-in tuned threshold for a sample period of 0.02 s: that of 0.01 s'
               in w for w in warned), warned
    given = evaluate_bag(bag, ToolParameters(detector={'tuned_threshold': 30.0})).warnings
    assert not any('built-in' in w for w in given), given


def test_jittery_stamps_are_warned_about(tmp_path: Path) -> None:
    """Samples of a 0.01 s flight stamped with 1 ms of jitter: evaluate says so, once."""
    flight = simulate(Scenario(sample_period=0.01, duration=10.0), ACTUATOR)
    jitter = np.random.default_rng(5).normal(0, 1e-3, len(flight.t))
    stamps = START_NS + np.round((flight.t + jitter) * 1e9).astype(np.int64)
    warned = {}
    for name, stamped in (('regular', START_NS + np.round(flight.t * 1e9).astype(np.int64)),
                          ('jittery', np.maximum.accumulate(stamps))):
        bag = write_bag(tmp_path / name, BagSignals(stamped, flight.command, flight.position))
        warned[name] = [w for w in evaluate_bag(bag, ToolParameters()).warnings
                        if 'jitter' in w]
        # Calibration takes the detector's period: bags jittered alike agree on it.
        assert sample_period_of(read_flight(bag)) == 0.01
    assert not warned['regular']
    assert len(warned['jittery']) == 1, warned
    measured = float(warned['jittery'][0].split('the stamps jitter by ')[1].split(' ms')[0])
    assert 0.9 <= measured <= 1.1, measured


def test_positions_that_are_not_readings_are_dropped_as_the_node_rejects_them(
        tmp_path: Path) -> None:
    """An inf, NaN or absurd position is dropped with a warning; the rest decides as without it."""
    scenario = Scenario(sample_period=0.1, duration=40.0, fault_time=20.0)
    x_m, out, f = offline_reference(scenario)
    stamps = START_NS + np.round(f.t * 1e9).astype(np.int64)
    bad = f.position.copy()
    bad[[50, 51, 120, 121]] = [np.inf, -np.inf, np.nan, 1e300]
    clean = evaluate_bag(write_bag(tmp_path / 'clean', BagSignals(
        stamps, f.command, f.position, disconnected=f.disconnected)), ToolParameters())
    dirty = evaluate_bag(write_bag(tmp_path / 'dirty', BagSignals(
        stamps, f.command, bad, disconnected=f.disconnected)), ToolParameters())
    assert any(f'4 of the {len(bad)} /actuator/position samples have a position that is not a'
               ' reading' in w
               for w in dirty.warnings), dirty.warnings
    assert dirty.to_dict()['samples'] == clean.to_dict()['samples'] - 4
    assert clean.to_dict()['detected'] and dirty.to_dict()['detected']
    assert dirty.to_dict()['detection_time'] == pytest.approx(
        clean.to_dict()['detection_time'], abs=0.5)
    # Their commands drove the Fault Model: x_M is exact across the gaps, nothing settles
    # (the detector not told of them would settle after 5.0-5.1 s and 12.0 s, in motion).
    flight = read_flight(tmp_path / 'dirty')
    taken = flight.commands_in_gap
    assert taken.sum() == 4 and taken.max() == 2
    states = run_flight(flight, ToolParameters()).outputs['state'][PERIOD_SPACINGS + 1:]
    assert not np.any(states == WARMING_UP)
    untold = run_detector(make_detector(ACTUATOR), flight.t, flight.position, flight.command,
                          fault_model_positions(flight, ToolParameters()))
    assert np.any(untold['state'][PERIOD_SPACINGS + 1:] == WARMING_UP)


def test_a_sample_period_that_changes_in_the_bag_is_warned_about(tmp_path: Path) -> None:
    """0.1 s, then 0.05 s: the warning says where, and what the period came from."""
    t = np.concatenate([np.arange(100) * 0.1, 10.0 + np.arange(1, 201) * 0.05])
    u = 1e-3 * np.sin(t)
    bag = write_bag(tmp_path / 'changes', BagSignals(START_NS + np.round(t * 1e9).astype(
        np.int64), u, u))
    found = evaluate_bag(bag, ToolParameters()).warnings
    assert any('ran at a sample period of 0.1 s (taken from the first stamps), but the stamps'
               ' are 0.05 s apart from about 9.9 s after the first sample (stamp 9.9 s): the'
               ' sample period changes' in w for w in found), found
    # Jitter (0.3 ms at 0.1 s) and lost samples (3 %) are no change of period.
    rng = np.random.default_rng(3)
    stamps = np.round(10**8 * np.arange(300) + 3e5 * rng.standard_normal(300)).astype(np.int64)
    lossy = np.sort(rng.permutation(np.arange(12, 300))[:280])
    steady = write_bag(tmp_path / 'steady', BagSignals(START_NS + np.concatenate(
        [stamps[:12], stamps[lossy]]), u[:292], u[:292]))
    assert not any('sample period' in w for w in evaluate_bag(steady, ToolParameters()).warnings)
    assert not any('stop for' in w for w in found)
    given = evaluate_bag(bag, ToolParameters(detector={'sample_period': 0.1})).warnings
    assert any('the parameter file sets sample_period = 0.1 s but the stamps are 0.05 s apart'
               in w for w in given), given
    # Two recordings an hour apart in one bag: said, with where.
    later = np.concatenate([t[:100], 3600.0 + t[:100]])
    two = write_bag(tmp_path / 'two', BagSignals(START_NS + np.round(later * 1e9).astype(
        np.int64), u[:200], u[:200]))
    assert any('the paired samples stop for 3590.1 s after 9.9 s (1 stop over 5 s)' in w
               for w in evaluate_bag(two, ToolParameters()).warnings)
    from_stamps = evaluate_bag(bag, ToolParameters(detector={'sample_period': 0.0})).warnings
    assert any('sample period changes' in w for w in from_stamps), from_stamps
    # A period set right, and the bag changes it: the detector says so too.
    first = evaluate_bag(bag, ToolParameters(detector={'sample_period': 0.05})).warnings
    assert any('ran at a sample period of 0.05 s (set), but the stamps are 0.1 s apart from'
               ' about 0.0 s after' in w for w in first), first
    # ... and back to 0.05 s at 10 s: the latest change is said as well.
    assert any('ran at a sample period of 0.1 s (taken from the stamps), but the stamps are'
               ' 0.05 s apart from about 9.9 s after' in w and '(change 2)' in w
               for w in first), first
    # Calibrating on it would give one threshold for two periods: refused, the bag named.
    with pytest.raises(BagError, match=r'changes.*: .*calibrate per sample period'):
        calibrate_bags([bag], ToolParameters())
    # 0.012 s with stamps jittered by 10 %, then 0.1 s: the first period's warnings stay.
    rng = np.random.default_rng(4)
    early = np.maximum.accumulate(0.012 * np.arange(300) + rng.normal(0.0, 1.2e-3, 300))
    mixed = np.concatenate([early, 3.6 + 0.1 * np.arange(1, 101)])
    both = write_bag(tmp_path / 'both', BagSignals(START_NS + np.round(mixed * 1e9).astype(
        np.int64), 1e-3 * np.sin(mixed), 1e-3 * np.sin(mixed)))
    said = evaluate_bag(both, ToolParameters()).warnings
    assert any('no built-in tuned threshold for a sample period of 0.012' in w for w in said)
    assert any('of the 0.012' in w and 'the stamps jitter by 1.' in w for w in said), said
    assert not any('of the 0.1 s' in w for w in said), said


def test_commands_that_are_not_readings_are_dropped_and_stamps_without_a_period_refused(
        tmp_path: Path) -> None:
    """A command beyond ±1 m is dropped with a warning; stamps 100 ns apart are a BagError."""
    n = 40
    u = 1e-3 * np.sin(np.arange(n) * 0.1)
    bad = u.copy()
    bad[20] = 5.0                                   # metres: no reading
    bag = write_bag(tmp_path / 'metres', BagSignals(START_NS + 10**7 * np.arange(n), bad, u))
    flight = read_flight(bag)
    assert any('1 of the 40 /actuator/command samples have a position that is not a reading' in w
               for w in flight.warnings), flight.warnings
    assert np.all(np.abs(flight.command) <= 1.0) and len(flight.t) == n - 1
    # A flight in millimetres: refused when most values are beyond ±1 m, warned about when
    # it stays within a metre but beyond any actuator's stroke; header stamps left unset.
    with pytest.raises(BagError, match='not a reading .* metres: millimetres'):
        read_flight(write_bag(tmp_path / 'mm', BagSignals(START_NS + 10**7 * np.arange(n),
                                                          5e3 * u, u)))
    small = read_flight(write_bag(tmp_path / 'small_mm', BagSignals(
        START_NS + 10**7 * np.arange(n), 3e2 * u, 3e2 * u)))
    assert any('reaches 0.29' in w and 'millimetres?' in w for w in small.warnings)
    with pytest.raises(BagError, match='1 distinct header.stamp values in 40 samples'):
        read_flight(write_bag(tmp_path / 'unset', BagSignals(np.full(n, START_NS), u, u)))
    close = write_bag(tmp_path / 'close', BagSignals(START_NS + 100 * np.arange(n), u, u))
    with pytest.raises(BagError, match='derive the sample period'):
        evaluate_bag(close, ToolParameters())


def test_a_flight_the_detector_takes_no_decision_on_is_not_scored(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Too short for a sample period, or without motion: 'no decision', out of the rates."""
    n = PERIOD_SPACINGS
    short = write_bag(tmp_path / 'short', BagSignals(
        START_NS + 10**7 * np.arange(n), np.zeros(n), np.zeros(n), disconnected=np.ones(n, bool)))
    still = write_scenario_bag(tmp_path / 'still', dataclasses.replace(FAULTY, amplitude=0.0))
    for bag, why in ((short, f'{n} paired samples, too few for the detector to take its sample'
                      f' period from their stamps ({PERIOD_SPACINGS + 1} needed)'),
                     (still, 'the Fault Model never moved faster than motion_threshold')):
        for preset in PRESETS:
            result = evaluate_bag(bag, ToolParameters(preset=preset))
            assert not result.decided and result.score.faulty
            assert any(f'the detector could take no decision: {why}' in w and 'not scored' in w
                       for w in result.warnings), result.warnings
    # A moving flight that ends before the paper's prefilter is full is decided: a miss.
    brief = write_scenario_bag(tmp_path / 'brief', dataclasses.replace(
        FAULTY, sample_period=0.1, duration=4.0, fault_time=1.0))
    assert evaluate_bag(brief, ToolParameters(preset='paper')).decided
    assert run_cli('evaluate', short, still, '--json', tmp_path / 'out.json') == 0
    out = json.loads((tmp_path / 'out.json').read_text())
    assert [b['decided'] for b in out['bags']] == [False, False]
    assert out['summary']['bags'] == 2 and out['summary']['scored_bags'] == 0
    assert out['summary']['undecided_bags'] == 2
    assert capsys.readouterr().out.count('| no decision |') == 2


def test_commands_stamped_a_sample_late_are_warned_about(tmp_path: Path) -> None:
    """Each command stamped with the next sample's time: x runs ahead of x_M, said so."""
    scenario = dataclasses.replace(FAULTY, sample_period=0.1, amplitude=0.005)
    flight = simulate(scenario, ACTUATOR)
    stamps = START_NS + np.round(flight.t * 1e9).astype(np.int64)
    late = np.r_[flight.command[0], flight.command[:-1]]
    warned = []
    for name, command in (('aligned', flight.command), ('late', late)):
        bag = write_bag(tmp_path / name, BagSignals(stamps, command, flight.position,
                                                    disconnected=flight.disconnected))
        result = evaluate_bag(bag, ToolParameters())
        warned.append([w for w in result.warnings if 'commands stamped apart' in w])
    assert not warned[0], warned[0]
    assert len(warned[1]) == 1 and 'ms ahead of x_M' in warned[1][0], warned[1]
    tau = float(warned[1][0].split('the positions run ')[1].split(' ms')[0])
    assert 80 <= tau <= 120, tau


def position_only_bag(path: Path) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/actuator/position', JOINT_STATE, typestore=TYPESTORE)
        for k in range(10):
            stamp = START_NS + k * 10_000_000
            writer.write(conn, stamp, joint_state(stamp, 'a', 0.0))
    return path


def test_missing_command_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bag = position_only_bag(tmp_path / 'no_command')
    assert run_cli('evaluate', bag) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('hydrofdi: ') and 'actuator/command' in err[0]


@pytest.mark.parametrize('args, said', [
    (('evaluate', 'BAG', '--json', 'NOWHERE/x.json'), 'argument --json: cannot write'),
    (('plot', 'BAG', '--out', 'NOWHERE/x.png'), 'argument --out: cannot write'),
    (('calibrate', 'BAG', '--out', 'NOWHERE/c.yaml'), 'argument --out: cannot write'),
    (('campaign', '--n', '0'), 'argument --n: must be at least 1, got 0'),
], ids=['evaluate', 'plot', 'calibrate', 'no flights'])
def test_an_output_that_cannot_be_written_is_refused_before_the_work(
        bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture, args, said) -> None:
    """An output in a folder that does not exist: refused up front, not a traceback after."""
    nowhere = tmp_path / 'absent'
    args = [str(bags / 'nominal') if a == 'BAG' else a.replace('NOWHERE', str(nowhere))
            for a in args]
    with pytest.raises(SystemExit) as stop:
        run_cli(*args)
    assert stop.value.code == 2 and said in capsys.readouterr().err


def test_the_sample_period_of_a_random_set_is_refused(capsys: pytest.CaptureFixture) -> None:
    """--sample-period is the paper grid's: with the random set it was silently ignored."""
    assert run_cli('campaign', '--grid', 'random', '--n', '1', '--sample-period', '0.01') == 2
    assert '--sample-period is for the paper grid' in capsys.readouterr().err


def test_a_bad_bag_among_several_is_said_on_a_line_of_its_own(
        bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Not after the progress bar's unfinished line, where it was written before."""
    bad = position_only_bag(tmp_path / 'zz_no_command')      # after the bar's first step
    assert run_cli('evaluate', bags / 'nominal', bad) == 1
    err = capsys.readouterr().err
    said = [line for line in err.split('\n') if 'hydrofdi: ' in line]
    assert said and all(line.startswith('hydrofdi: ') for line in said), err


def test_a_bad_bag_among_several(bags: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture) -> None:
    bad = position_only_bag(tmp_path / 'no_command')
    out = tmp_path / 'eval.json'
    assert run_cli('evaluate', bags / 'nominal', bad, '--json', out) == 1
    result = json.loads(out.read_text())
    assert [b['bag'] for b in result['bags']] == ['nominal']
    assert result['failed'][0]['bag'] == 'no_command'
    assert 'Traceback' not in capsys.readouterr().err


PARAMS = """\
/left_aileron:
  detector:
    ros__parameters:
      piston_area: 0.003
      staleness_timeout: 5.0   # a node option, not used offline
      nested:
        window: 9.0            # nested.window: not the detector's window
/**:
  ros__parameters:
    preset: paper
    flow_gain: 0.1
    paper_threshold: 1.0e-5
    prefilter_order: 20
plant_simulator:
  ros__parameters:
    seed: 3
"""


def test_params_file(tmp_path: Path) -> None:
    path = tmp_path / 'params.yaml'
    path.write_text(PARAMS)
    params = load_tool_parameters(path)
    assert params.actuator.piston_area == 0.003 and params.actuator.flow_gain == 0.1
    assert params.actuator.supply_pressure == ActuatorParameters().supply_pressure
    assert params.preset == 'paper'
    assert params.detector == {'paper_threshold': 1e-5, 'prefilter_order': 20}
    detector = params.make_detector(sample_period=0.1)
    assert detector.config.window == 2.0 and detector.config.prefilter_order == 20


@pytest.mark.parametrize('text, named', [
    ('/**:\n  ros__parameters:\n    piston_area: -1.0\n', 'piston_area'),
    ('/**:\n  ros__parameters:\n    window: fast\n', 'window'),
    ('/**:\n  ros__parameters:\n    motion_hold: true\n', 'motion_hold'),
    ('/**:\n  ros__parameters:\n    preset: best\n', 'preset'),
    ('/**:\n  ros__parameters:\n    use_dynamic_pressure: 1\n', 'use_dynamic_pressure'),
    ('/**:\n  ros__parameters:\n    pairing_queue: 0\n', 'pairing_queue'),
    ('/**:\n  ros__parameters:\n    pairing_queue: 2.5\n', 'pairing_queue'),
    ('piston_area: 0.003\n', 'ros__parameters'),
])
def test_params_file_bad_value_named(tmp_path: Path, text: str, named: str) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError, match=named) as error:
        load_tool_parameters(path)
    assert str(path) in str(error.value)


def test_a_misspelt_key_is_warned_about_and_other_nodes_keys_are_not(
        bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # Every parameter a node of this package declares, beside the tools' own.
    from hydrofdi_ros.nodes.parameter_overrides import PACKAGE_PARAMETERS
    assert 'dynamic_pressure' in PACKAGE_PARAMETERS and 'staleness_timeout' in PACKAGE_PARAMETERS
    assert misspelt(PACKAGE_PARAMETERS) == {}
    path = tmp_path / 'typo.yaml'
    path.write_text('/**:\n  ros__parameters:\n    treshold: 30.0\n    confirmation_tim: 1.0\n'
                    '    dynamic_pressure: 9000.0\n    staleness_timeout: 1.0\n'
                    '    threshold: 25.0\n')
    params = load_tool_parameters(path)
    assert params.detector == {'threshold': 25.0}
    assert [w.split(': ', 1)[1] for w in params.warnings] == [
        'treshold is not a parameter the tools take, ignored (did you mean threshold?)',
        'confirmation_tim is not a parameter the tools take, ignored'
        ' (did you mean confirmation_time?)']
    assert run_cli('evaluate', bags / 'faulty', '--params', path) == 0
    err = capsys.readouterr().err
    assert f'hydrofdi: warning: {path}: treshold is not' in err and 'dynamic_pressure' not in err


def test_calibrate_then_evaluate(bags: Path, tmp_path: Path) -> None:
    cal = tmp_path / 'calibrated.yaml'
    assert run_cli('calibrate', bags / 'nominal', '--out', cal) == 0
    assert cal.read_text().lstrip('# \n').find('/**:') >= 0
    params = load_tool_parameters(cal)
    assert params.actuator == ActuatorParameters()
    # The joint the bags were read by goes into the file when it is not the default.
    assert 'actuator_id' not in cal.read_text()
    rig = tmp_path / 'rig.yaml'
    assert run_cli('calibrate', bags / 'nominal', '--actuator-id', 'left_aileron',
                   '--out', rig) == 0
    assert load_tool_parameters(rig).actuator_id == 'left_aileron'
    assert load_tool_parameters(rig).detector == params.detector
    assert params.detector['sample_period'] == pytest.approx(0.01)
    for preset in ('tuned', 'paper', 'residual'):
        out = tmp_path / f'{preset}.json'
        assert run_cli('evaluate', bags / 'faulty', '--params', cal, '--preset', preset,
                       '--json', out) == 0
        record = json.loads(out.read_text())['bags'][0]
        assert record['threshold'] == pytest.approx(params.detector[f'{preset}_threshold'])
        assert record['confirmation_time'] == (0.5 if preset == 'tuned' else 0.3)


def test_calibrate_keeps_the_settings_it_ran_with(bags: Path) -> None:
    """The motion and tracking thresholds are settings, not calibrated thresholds: kept."""
    settings = {'motion_threshold': 5e-4, 'tracking_threshold': 1e-4, 'noise_std': 3e-5}
    given = ToolParameters(detector={**settings, 'tuned_threshold': 99.0, 'threshold': 7.0})
    out = calibrate_bags([bags / 'nominal'], given)
    assert {k: out[k] for k in settings} == settings
    assert 'threshold' not in out and out['tuned_threshold'] != 99.0
    assert {f'{preset}_threshold' for preset in PRESETS} <= set(out)


def test_calibrate_refuses_a_faulty_bag(bags: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture) -> None:
    assert run_cli('calibrate', bags, '--out', tmp_path / 'cal.yaml') == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'faulty' in err[0] and 'nominal flights' in err[0]
    assert not (tmp_path / 'cal.yaml').exists()


def test_calibrate_simulated_is_the_built_in_calibration_on_a_plant(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # Our plant at 0.1 s: the built-in thresholds (DEFAULT_THRESHOLDS), every preset.
    ours = tmp_path / 'ours.yaml'
    assert run_cli('calibrate', '--simulate', '--sample-period', '0.1', '--out', ours) == 0
    ours_out = capsys.readouterr().out
    params = load_tool_parameters(ours)
    for preset in PRESETS:
        assert params.detector[f'{preset}_threshold'] == pytest.approx(
            default_threshold(preset, 0.1), rel=0.01), preset
    # A plant with an oil column 4x softer (P12 of docs/results.md) at 0.01 s: more model error,
    # a CUSUM peak of 1.6 times the built-in level over its nominal flights (2.6 before the
    # compression regressor): its level is more than twice the built-in one.
    soft = tmp_path / 'soft.yaml'
    assert run_cli('calibrate', '--simulate', '--sample-period', '0.01', '--out', soft,
                   *(f'--plant={kv}' for kv in SOFT_PLANT)) == 0
    threshold = load_tool_parameters(soft).detector['tuned_threshold']
    assert threshold > 2 * default_threshold('tuned', 0.01)
    out = capsys.readouterr().out
    assert f'tuned_threshold = {threshold:.6g}' in out
    # ... and says that the built-in level is not safe there; on our plant it says nothing.
    assert (f'reaches {threshold / 2:.3g} on these nominal flights, '
            f"{threshold / 2 / default_threshold('tuned', 0.01):.2f} times the built-in level"
            in out and 'crosses it' in out)
    assert 'warning' not in ours_out
    # The limit it answers (docs/results.md): a nominal flight of that plant (random seed
    # 97, condition 11) false-alarms at the built-in level, and not at the plant's own.
    nominal = random_scenarios(300, seed=97)[11].with_fault(-1.0)
    plant = PlantParameters(**plant_overrides(list(SOFT_PLANT)))
    flight = simulate(nominal, ACTUATOR, plant)
    x_m = simulate_fault_model(ACTUATOR, flight.command, flight.t)
    for level, alarms in ((0.0, True), (threshold, False)):
        out = run_detector(make_detector(ACTUATOR, 'tuned', sample_period=0.01, threshold=level),
                           flight.t, flight.position, flight.command, x_m)
        assert bool(out['fault'].any()) == alarms, (level, 'update docs/results.md if the'
                                                    ' built-in level now holds on P12')
    # Bags or --simulate, one of them; --plant only with --simulate.
    assert run_cli('calibrate', '--out', tmp_path / 'none.yaml') == 2
    with pytest.raises(SystemExit) as stop:
        run_cli('calibrate', '--simulate', '--n', '0', '--out', tmp_path / 'none.yaml')
    assert stop.value.code == 2
    assert not (tmp_path / 'none.yaml').exists()


def is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_plots(bags: Path, tmp_path: Path) -> None:
    assert run_cli('plot', bags / 'faulty', '--out', tmp_path / 'bag.png') == 0
    assert run_cli('plot', '--scenario', '--duration', '30', '--fault-time', '12',
                   '--preset', 'paper', '--out', tmp_path / 'scenario.png') == 0
    scenarios = [Scenario(duration=30.0, fault_time=12.0), Scenario(duration=30.0, fault_time=-1)]
    summary = run_campaign(scenarios, ACTUATOR).summary()
    detectability_map(tmp_path / 'map.png', summary)
    for name in ('bag.png', 'scenario.png', 'map.png'):
        assert is_png(tmp_path / name)
