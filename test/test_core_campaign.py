"""Campaign: run_campaign, scoring arithmetic, SNR, and the ``hydrofdi campaign`` command."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hydrofdi_ros.campaign import run_campaign, signature_to_noise, with_twins
from hydrofdi_ros.cli import plant_overrides
from hydrofdi_ros.detector import default_threshold
from hydrofdi_ros.evaluation import (REQUIREMENT, SNR_BINS, RunScore, first_alarm, snr_bins,
                                     summarise)
from hydrofdi_ros.flight_conditions import paper_grid, random_scenarios
from hydrofdi_ros.parameters import ActuatorParameters, ParameterError
from hydrofdi_ros.plant import PlantParameters
from hydrofdi_ros.scenario import SampledFlight, Scenario, simulate_batch

from battery_script import battery

A = ActuatorParameters()
SUMMARY_KEYS = {'runs', 'faulty_runs', 'detection_rate', 'missed_detection_rate',
                'false_alarm_rate', 'false_alarms', 'within_requirement_rate',
                'mean_detection_time', 'max_detection_time'}


# --- Scoring arithmetic on hand-made runs ---------------------------------------------------

def test_run_score_outcomes():
    assert RunScore(True, 20.0, 25.0).detected
    assert RunScore(True, 20.0, 25.0).detection_time == pytest.approx(5.0)
    assert RunScore(True, 20.0, 20.0).detected            # at t_f counts as a detection
    early = RunScore(True, 20.0, 19.9)
    assert early.false_alarm and not early.detected and early.detection_time is None
    missed = RunScore(True, 20.0, None)
    assert not missed.detected and not missed.false_alarm
    assert RunScore(False, None, 3.0).false_alarm
    quiet = RunScore(False, None, None)
    assert not quiet.false_alarm and not quiet.detected
    d = early.to_dict()
    assert d['false_alarm'] is True and d['detection_time'] is None and d['fault_time'] == 20.0


def test_summarise_arithmetic():
    scores = [
        RunScore(True, 20.0, 24.0, snr=1.0),     # detected, 4 s
        RunScore(True, 20.0, 32.0, snr=3.0),     # detected, 12 s (beyond the requirement)
        RunScore(True, 20.0, 10.0, snr=30.0),    # false alarm before t_f
        RunScore(True, 20.0, None, snr=7.0),     # missed
        RunScore(False, None, None, snr=15.0),   # nominal, quiet
        RunScore(False, None, 5.0, snr=25.0),    # nominal, false alarm
    ]
    s = summarise(scores)
    assert set(s) == SUMMARY_KEYS
    assert s['runs'] == 6 and s['faulty_runs'] == 4
    assert s['detection_rate'] == pytest.approx(2 / 4)
    assert s['missed_detection_rate'] == pytest.approx(2 / 4)
    assert s['false_alarms'] == 2
    assert s['false_alarm_rate'] == pytest.approx(2 / 6)
    assert s['within_requirement_rate'] == pytest.approx(1 / 4)
    assert s['mean_detection_time'] == pytest.approx(8.0)
    assert s['max_detection_time'] == pytest.approx(12.0)
    empty = summarise([])
    assert empty['runs'] == 0 and empty['detection_rate'] is None
    assert empty['false_alarm_rate'] is None and empty['mean_detection_time'] is None
    only_nominal = summarise(scores[4:])
    assert only_nominal['detection_rate'] is None and only_nominal['false_alarm_rate'] == 0.5
    assert REQUIREMENT == 10.0

    bins = snr_bins(scores)
    assert [b['snr_bin'] for b in bins] == ['< 2', '2-5', '5-10', '10-20', '>= 20']
    assert [(b['snr_low'], b['snr_high']) for b in bins] == \
        [(lo, None if math.isinf(hi) else hi) for lo, hi in SNR_BINS]
    assert [b['runs'] for b in bins] == [1, 1, 1, 1, 2]
    assert sum(b['runs'] for b in bins) == len(scores)
    assert bins[0]['detection_rate'] == 1.0 and bins[0]['mean_detection_time'] == 4.0
    assert bins[1]['within_requirement_rate'] == 0.0
    assert bins[2]['missed_detection_rate'] == 1.0
    assert bins[3]['faulty_runs'] == 0 and bins[3]['false_alarm_rate'] == 0.0
    assert bins[4]['false_alarms'] == 2 and bins[4]['detection_rate'] == 0.0


def test_snr_bins_put_a_noise_free_run_in_the_top_bin():
    """signature_to_noise gives inf for σ = 0 (allowed by Scenario); such a run is 'SNR >= 20'."""
    scores = [RunScore(True, 10.0, 12.0, snr=math.inf), RunScore(True, 10.0, 11.0, snr=25.0),
              RunScore(True, 10.0, 13.0, snr=1.0)]
    bins = snr_bins(scores)
    assert [b['runs'] for b in bins] == [1, 0, 0, 0, 2]
    assert bins[-1]['mean_detection_time'] == pytest.approx(1.5)


def test_first_alarm():
    t = np.arange(5) * 0.1
    assert first_alarm(t, np.array([0, 0, 1, 0, 1], bool)) == pytest.approx(0.2)
    assert first_alarm(t, np.zeros(5, bool)) is None


def test_signature_to_noise_by_hand():
    t = np.arange(100) * 0.1
    x_m = np.zeros(100)
    true = np.where(t < 5.0, 10e-6, 500e-6)             # after the fault: ignored
    flight = SampledFlight(t, true, np.zeros(100), true, t >= 5.0, np.array(5.0))
    s = Scenario(noise_std=50e-6, fault_time=5.0, duration=10.0, sample_period=0.1)
    expected = 10e-6 * math.sqrt(5.0 / 0.1) / 50e-6
    assert signature_to_noise(flight, x_m, s) == pytest.approx(expected)
    nominal = s.with_fault(-1.0)                        # the whole flight counts
    rms = math.sqrt(np.mean(true ** 2))
    assert signature_to_noise(flight, x_m, nominal) == pytest.approx(rms * math.sqrt(50.0) / 50e-6)
    assert signature_to_noise(flight, x_m, replace(s, noise_std=0.0)) == math.inf


# --- Flight-condition sets ------------------------------------------------------------------

def test_paper_grid_and_twins():
    grid = paper_grid()
    assert len(grid) == 324
    assert all(s.faulty and s.fault_time == 22.0 and s.duration == 60.0 for s in grid)
    assert len({s.seed for s in grid}) == 324
    twins = with_twins(grid[:3])
    assert len(twins) == 6
    assert [s.faulty for s in twins] == [True, False] * 3
    assert twins[1] == replace(twins[0], fault_time=-1.0)
    r = random_scenarios(20, seed=3)
    assert r == random_scenarios(20, seed=3) and {s.sample_period for s in r} == {0.1, 0.01}
    assert all(15.0 <= s.fault_time <= 40.0 for s in r)


# --- run_campaign -----------------------------------------------------------------------------

def test_run_campaign_small_batch():
    base = [Scenario(manoeuvre='roll', amplitude=8e-3, dynamic_pressure=12e3, load_offset=13e3,
                     noise_std=20e-6, fault_time=10.0, duration=20.0, seed=1),
            Scenario(manoeuvre='steps', amplitude=2.5e-3, dynamic_pressure=7e3, load_offset=-6e3,
                     load_form='eq6', noise_std=60e-6, fault_time=12.0, duration=20.0, seed=2)]
    scenarios = with_twins(base)
    seen = []
    result = run_campaign(scenarios, A, progress=lambda done, total: seen.append((done, total)))
    assert set(result.scores) == {'paper', 'tuned', 'residual'}
    assert seen[-1] == (4, 4)
    for preset, scores in result.scores.items():
        assert len(scores) == 4
        for sc, s in zip(scores, scenarios):
            assert isinstance(sc, RunScore)
            assert sc.faulty == s.faulty
            assert sc.fault_time == (s.fault_time if s.faulty else None)
            assert sc.first_alarm_time is None or 0.0 <= sc.first_alarm_time < s.duration
            assert math.isfinite(sc.snr) and sc.snr > 0.0
    # Twins share the flight up to t_f: the same SNR basis, the same command.
    tuned = result.scores['tuned']
    assert tuned[0].detected, tuned[0]            # the high-SNR roll of test_core_detector
    summary = result.summary()
    for preset in result.scores:
        assert SUMMARY_KEYS <= set(summary[preset])
        assert len(summary[preset]['snr_bins']) == len(SNR_BINS)
        assert set(summary[preset]['by_sample_period']) == {'0.1'}
        assert summary[preset]['runs'] == 4 and summary[preset]['faulty_runs'] == 2
    runs = result.runs()
    assert len(runs) == 4 and {'paper', 'tuned', 'residual', 'snr', 'seed'} <= set(runs[0])


def test_signature_bound_is_never_slower_than_the_tuned_detector():
    """
    The known-signature bound detects what the tuned detector detects, no later.

    On these high-SNR runs it needs evidence from after the fault (strictly
    later than t_f, at 0.1 s and 0.01 s) but not much: within a second.
    """
    base = [Scenario(manoeuvre='roll', amplitude=8e-3, dynamic_pressure=12e3, load_offset=13e3,
                     noise_std=20e-6, fault_time=12.0, duration=24.0, seed=1),
            Scenario(load_offset=-8e3, sample_period=0.01, fault_time=14.0, duration=24.0,
                     seed=3)]
    result = run_campaign(with_twins(base), A, presets=('tuned',), bound=True)
    bound, tuned = result.scores['bound'], result.scores['tuned']
    assert [b.first_alarm_time for b in bound[1::2]] == [None, None]   # nominal twins
    for b, t, s in zip(bound[::2], tuned[::2], base):
        assert t.detected, t
        assert b.detected and b.detection_time <= t.detection_time, (b, t)
        assert s.fault_time < b.first_alarm_time <= s.fault_time + 1.0, b


def test_signature_bound_follows_the_calibrated_threshold_and_needs_a_signature():
    """
    A higher tuned_threshold makes the bound later; without a signature it never alarms.

    run_campaign hands detector_params['tuned']['tuned_threshold'] to the
    bound. With no load and a surface of negligible mass, the connected and
    disconnected flights coincide: nothing to detect, although the run is
    faulty and the plant still differs from the Fault Model.
    """
    plant = replace(PlantParameters(), surface_mass=1e-3)
    loaded = Scenario(manoeuvre='roll', amplitude=8e-3, dynamic_pressure=12e3, load_offset=13e3,
                      noise_std=20e-6, fault_time=4.0, duration=10.0, seed=1)
    runs = [loaded, replace(loaded, dynamic_pressure=0.0, load_offset=0.0)]
    h = default_threshold('tuned', loaded.sample_period)
    built_in, higher = (
        run_campaign(runs, A, presets=(), bound=True, plant=plant,
                     detector_params=params).scores['bound']
        for params in ({}, {'tuned': {'tuned_threshold': 8.0 * h}}))
    assert loaded.fault_time < built_in[0].first_alarm_time <= loaded.fault_time + 2.0
    assert built_in[0].first_alarm_time < higher[0].first_alarm_time < loaded.duration
    assert built_in[1].faulty and built_in[1].snr > 0.0
    assert built_in[1].first_alarm_time is None and higher[1].first_alarm_time is None


def test_cli_campaign_random_writes_json(tmp_path: Path):
    out = tmp_path / 'out.json'
    exe = Path(sys.executable).with_name('hydrofdi')
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', 'hydrofdi_ros.cli']
    proc = subprocess.run(cmd + ['campaign', '--grid', 'random', '--n', '4', '--json', str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert '| tuned |' in proc.stdout and 'Detectability map' in proc.stdout
    data = json.loads(out.read_text())
    assert data['grid'] == 'random'
    assert set(data['methods']) == {'tuned', 'paper', 'residual'}
    for method, s in data['methods'].items():
        for key in ('detection_rate', 'missed_detection_rate', 'false_alarm_rate',
                    'mean_detection_time', 'max_detection_time'):
            assert key in s, (method, key)
        assert s['runs'] == 8 and s['faulty_runs'] == 4
        assert s['false_alarm_rate'] is not None and 0.0 <= s['false_alarm_rate'] <= 1.0
        bins = s['snr_bins']
        assert [b['snr_bin'] for b in bins] == ['< 2', '2-5', '5-10', '10-20', '>= 20']
        assert sum(b['runs'] for b in bins) == 8
        for b in bins:
            assert {'detection_rate', 'false_alarm_rate', 'mean_detection_time'} <= set(b)
    assert len(data['runs']) == 8


def test_cli_campaign_on_another_plant(tmp_path: Path):
    """--plant NAME=VALUE runs on that plant; a bad name is a one-line error, exit 2."""
    exe = Path(sys.executable).with_name('hydrofdi')
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', 'hydrofdi_ros.cli']
    out = tmp_path / 'heavy.json'
    ok = subprocess.run(cmd + ['campaign', '--n', '2', '--plant', 'surface_mass=1500',
                               '--plant', 'servo_time_constant=0.004', '--json', str(out)],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    data = json.loads(out.read_text())
    assert data['methods']['tuned']['runs'] == 4
    assert data['plant'] == {'surface_mass': 1500.0, 'servo_time_constant': 0.004}
    assert 'plant with surface_mass = 1500' in ok.stdout
    bad = subprocess.run(cmd + ['campaign', '--n', '2', '--plant', 'flow_gain_factor=1.1'],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2
    assert bad.stderr.strip().count('\n') == 0 and "'flow_gain_factor'" in bad.stderr, bad.stderr


@pytest.mark.parametrize('item, reason', [
    ('rod_mass=-1', 'rod_mass = -1.0 is out of range'),
    ('surface_mass=0', 'surface_mass = 0.0 is out of range'),
    ('bulk_modulus=nan', 'bulk_modulus = nan is out of range'),
    ('seal_friction=-5', 'seal_friction = -5.0 is out of range'),
    ('leakage=much', "'much' is not a number"),
    ('coulomb_friction=10', "no plant parameter 'coulomb_friction'"),
    ('mass=10', "no plant parameter 'mass'"),
])
def test_plant_overrides_name_the_item_and_the_parameter(item, reason):
    """The values are checked by PlantParameters; the message starts with the --plant item."""
    with pytest.raises(ParameterError) as info:
        plant_overrides(['servo_time_constant=0.004', item])
    assert str(info.value).startswith(f'--plant {item}: {reason}'), str(info.value)
    good = plant_overrides(['leakage=0', 'surface_mass=1500'])
    assert good == {'leakage': 0.0, 'surface_mass': 1500.0}


def test_run_campaign_runs_on_the_given_plant():
    """A heavier, slower plant moves the rod differently: the SNR labels change."""
    base = with_twins([Scenario(duration=12.0, fault_time=8.0, seed=4)])
    nominal = run_campaign(base, A, presets=('residual',))
    heavy = run_campaign(base, A, presets=('residual',),
                         plant=replace(PlantParameters(), surface_mass=2500.0,
                                       servo_time_constant=8e-3))
    assert heavy.scores['residual'][0].snr != pytest.approx(nominal.scores['residual'][0].snr,
                                                            rel=1e-3)


def test_tuned_high_load_grid_flights_at_100_hz_stay_silent_and_still_detect():
    """
    Check three paper-grid conditions at 0.01 s that once false-alarmed: now silent, detected.

    Conditions 6 (8 mm steps into a region the reference had not seen, eq. 6
    load, F_0 -13 kN), 312 (8 mm roll whose eq. 6 load crosses zero where the
    linear signature model predicts 55 µm, q 15 kPa) and 304 (8 mm steps, a
    reference of one big step down mispredicting the first big step up):
    before the prediction variance, the evidence floor and the motion-both-ways
    rule the nominal runs alarmed at 25.6 s, 21.4 s and 23.5 s. The faulty
    twins (fault at 22 s) must still be detected: the first two within the 10 s
    requirement; 304 is detected 11.2 s after the fault, once a big step back
    has joined its reference (the price of the rule).
    """
    grid = paper_grid(sample_period=0.01)
    result = run_campaign(with_twins([grid[6], grid[312], grid[304]]), ActuatorParameters(),
                          presets=('tuned',))
    scores = result.scores['tuned']
    assert not any(s.false_alarm for s in scores)
    detected = [s.detection_time for s in scores if s.faulty]
    assert all(t is not None and t >= 0.0 for t in detected), detected
    assert all(t <= REQUIREMENT for t in detected[:2]), detected


def _tuned_grid_twins(sample_period: float, condition: int,
                      plant: PlantParameters | None = None) -> list[RunScore]:
    """Return the tuned preset's scores of one paper-grid condition: faulty, then nominal."""
    grid = paper_grid(sample_period=sample_period)
    return run_campaign(with_twins([grid[condition]]), ActuatorParameters(), presets=('tuned',),
                        plant=plant).scores['tuned']


@pytest.mark.parametrize('plant, condition', [
    ({'bulk_modulus': 0.6e9, 'seal_friction': 300.0}, 169),
    ({'leakage': 1e-13}, 267),
])
def test_tuned_first_step_beyond_the_seen_region_stays_silent(plant, condition):
    """
    Check two other-plant grid conditions at 0.01 s that once false-alarmed: silent, detected.

    Condition 169 on the soft plant (8 mm eq. 6 steps, F_0 -13 kN, q 11 kPa) and
    267 on the leaky plant (8 mm mixed manoeuvre, hinge load, F_0 -13 kN,
    q 15 kPa) make a first step 3 mm beyond the positions their references had
    seen moving that way; the signature model predicted it 3-4 times too large
    and the nominal runs alarmed at 33.8 s and 56.4 s. The seen-region guard
    leaves such samples out of the test; the faulty twins (fault at 22 s) are
    still detected, on a step inside the seen region (17.3 s and 4.2 s after the
    fault).
    """
    faulty, nominal = _tuned_grid_twins(0.01, condition, replace(PlantParameters(), **plant))
    assert not faulty.false_alarm and not nominal.false_alarm
    assert faulty.detection_time is not None and faulty.detection_time >= 0.0


def test_tuned_stroke_faster_than_the_reference_has_seen_stays_silent():
    """
    Check the fresh random seed 107's condition 216 on our plant: both flights silent.

    A 7 mm 0.01 s eq. 6 roll whose reference had seen at most 10 mm/s each way
    strokes at 26 mm/s at 17.1 s: the nuisance fit, extrapolated, predicted
    66-115 µm where the flight had 4-12 µm, and S went from 2 to 43 in three
    samples, a false alarm in both flights (before its fault at 23.3 s). The seen
    region now bounds the speed too (about twice the fastest seen that way).
    """
    twins = with_twins([random_scenarios(300, seed=107)[216]])
    faulty, nominal = run_campaign(twins, ActuatorParameters(), presets=('tuned',)).scores['tuned']
    assert not faulty.false_alarm and not nominal.false_alarm


@pytest.mark.parametrize('bias', [30e-6, -30e-6])
def test_tuned_sensor_bias_stays_silent(bias):
    """
    Check that a 30 µm bias of the monitored sensor raises no false alarm.

    Random set seed 7, conditions 6, 55 and 286 (mixed manoeuvres at 0.01 s, no
    rest): over motion the bias is one with F_0's signature. Without the constant
    regressor the three false-alarmed with either sign of the bias.
    """
    flights = random_scenarios(300, seed=7)
    nominal = [flights[i].with_fault(-1.0) for i in (6, 55, 286)]
    result = run_campaign(nominal, ActuatorParameters(), presets=('tuned',),
                          plant=replace(PlantParameters(), sensor_bias=bias))
    assert not any(s.false_alarm for s in result.scores['tuned'])


def test_tuned_constant_counts_as_load():
    """
    Check paper-grid condition 268 at 0.01 s: silent nominal, detected faulty twin.

    An 8 mm mixed eq. 6 flight without rest (F_0 -13 kN, q 15 kPa, σ 60 µm): its
    fit puts part of F_0's signature into the constant. As a nuisance term the
    constant then stayed through the slow phase after the large manoeuvres, where
    F_0's signature falls with the speed, and the nominal flight false-alarmed
    (at 0.05 mm near-rest exclusion); counted as load, it goes with F_0.
    """
    faulty, nominal = _tuned_grid_twins(0.01, 268)
    assert not nominal.false_alarm and not faulty.false_alarm
    assert faulty.detection_time is not None and 0.0 <= faulty.detection_time <= REQUIREMENT


@pytest.mark.parametrize('condition', [168, 303])
def test_tuned_steps_at_0p1s_keep_their_evidence(condition):
    """
    Check paper-grid conditions 168 and 303 at 0.1 s: detected within 2 s, silent twins.

    8 mm steps under F_0 = ∓13 kN (eq. 6 load at 11 kPa, hinge load at 15 kPa),
    σ 20 µm. At 0.1 s the loop answers each step within one or two samples,
    whose separation of the hypotheses is several noise standard deviations:
    capped at 2 (A_MAX before) they were detected 13.8 s and 12.1 s after the
    fault, with the cap of 3 after 1.0 s and 1.3 s (the known-signature bound:
    0.7 s and 1.0 s).
    """
    faulty, nominal = _tuned_grid_twins(0.1, condition)
    assert not nominal.false_alarm and not faulty.false_alarm
    assert faulty.detection_time is not None and 0.0 <= faulty.detection_time <= 2.0


def test_a_campaign_shows_each_batch_s_detector_outputs_to_its_observer():
    """``observe`` sees every run once, with the outputs its score was taken from."""
    scenarios = with_twins(random_scenarios(3, seed=7))
    seen = {}

    def observe(idx, batch, flights, x_m, outputs):
        for j, i in enumerate(idx):
            seen[i] = (batch[j], first_alarm(flights.t, outputs['tuned']['fault'][j]))

    scores = run_campaign(scenarios, A, presets=('tuned',), observe=observe).scores['tuned']
    assert sorted(seen) == list(range(len(scenarios)))
    assert [seen[i][0] for i in range(len(scenarios))] == scenarios
    assert [seen[i][1] for i in range(len(scenarios))] == [sc.first_alarm_time for sc in scores]


def _battery_run(i, faulty, alarm, snr, peak=0.5, above=0.0, evidence=None, bound=None):
    """Make a run of scripts/battery.py's rows by hand (fault at 20 s)."""
    return dict(index=i, condition=i // 2, faulty=faulty, fault_time=20.0 if faulty else None,
                alarm=alarm, snr=snr, peak=peak, above=above, evidence=evidence, bound=bound)


#: Hand-made runs of one row: 2 false alarms in 8 runs, SNR >= 10 within 10 s 1/2, 5-10 0/1.
BATTERY_RUNS = [_battery_run(0, True, 22.0, 12.0, evidence=25.0, bound=21.0),   # detected in 2 s
                _battery_run(1, False, None, 12.0),
                _battery_run(2, True, 35.0, 30.0, evidence=8.0, bound=27.0),    # 15 s
                _battery_run(3, False, 30.0, 30.0, 1.4, 0.6),                   # a false alarm
                _battery_run(4, True, 19.0, 7.0, 1.2, 0.5, evidence=12.0, bound=25.0),  # early
                _battery_run(5, False, None, 7.0),
                _battery_run(6, True, None, 3.0, evidence=1.0),
                _battery_run(7, False, None, 3.0)]


def test_the_battery_script_s_columns():
    """scripts/battery.py: false alarms, the SNR bins within 10 s, mean / max, the peak."""
    row = battery.summarise_row('random:7', {}, False, BATTERY_RUNS)
    assert row['false_alarms'] == '2 / 8'
    assert row['snr10'] == '1/2' and row['mean_max'] == '8.50 / 15.00 s'
    assert row['snr5'] == '0/1'
    assert row['peak'] == '1.40 (condition 1), 0.60 s (condition 1)'
    assert row['by_evidence'] == {'5-10, 10-20': '0/1, bound 1', '10-inf, 5-10': '0/1, bound 1',
                                  '10-inf, 20-inf': '1/1, bound 1'}


def _markdown_rows(tmp_path: Path) -> Path:
    """Write rows of random:7 (ours) and grid:0.01:P12 to JSON lines: an old P12 row, then new."""
    p12 = battery.PLANTS['P12']
    old_p12 = battery.summarise_row('grid:0.01:P12', p12, False, [
        _battery_run(0, True, 40.0, 12.0, evidence=15.0, bound=21.0),      # 20 s: late
        _battery_run(1, False, 5.0, 12.0),                                 # a false alarm
        _battery_run(2, True, None, 6.0, evidence=3.0), _battery_run(3, False, None, 6.0)])
    new_p12 = battery.summarise_row('grid:0.01:P12', p12, False, [
        _battery_run(0, True, 23.0, 12.0, evidence=15.0, bound=21.0),      # 3 s
        _battery_run(1, False, None, 12.0),
        _battery_run(2, True, None, 6.0, evidence=3.0), _battery_run(3, False, None, 6.0)])
    ours = battery.summarise_row('random:7', {}, False, BATTERY_RUNS)
    path = tmp_path / 'rows.jsonl'
    path.write_text(''.join(json.dumps(row) + '\n' for row in (old_p12, ours, new_p12)))
    return path


def test_the_battery_s_markdown_tables(tmp_path: Path, capsys):
    """--markdown: the battery's table, its totals and the evidence tables, from JSON lines."""
    path = _markdown_rows(tmp_path)
    assert battery.main(['--markdown', str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    p12 = ('P12: servo lag 1.5 ms, bulk modulus 0.5 GPa, chamber 1.2e-4 m³, seal friction 500 N, '
           'rod 30 kg')
    # The later P12 line replaces the earlier, in the earlier's place.
    assert lines[:4] == [
        '| set | plant | false alarms | SNR ≥ 10 within 10 s | mean / max t_d, SNR ≥ 10 '
        '| 5 ≤ SNR < 10 within 10 s | peak S/level before any fault, longest above |',
        '|' + ' --- |' * 7,
        f'| paper grid 0.01 s | {p12} | 0 / 4 | 1/1 | 3.00 / 3.00 s | 0/1 | 0.50 |',
        '| random seed 7 | ours | **2 / 8** | 1/2 | 8.50 / 15.00 s | 0/1 '
        '| 1.40 (condition 1), 0.60 s (condition 1) |']
    assert lines[5] == ('Total: 2 false alarms in 12 runs, on 1 of 2 rows; SNR ≥ 10 within 10 s '
                        '2/3 (66.7 %), 5 ≤ SNR < 10 within 10 s 0/2 (0.0 %). On our plant: '
                        '2 false alarms in 8 runs, on 1 of 1 row; SNR ≥ 10 within 10 s 1/2 '
                        '(50.0 %), 5 ≤ SNR < 10 within 10 s 0/1 (0.0 %).')
    # Within 10 s, tuned / bound of the runs, by evidence: < 5, 5-10, 10-20, >= 20.
    assert '| SNR | evidence < 5 | 5-10 | 10-20 | ≥ 20 |' in lines
    assert '| 5 ≤ SNR < 10 (2 runs) | 0 / 0 of 1 | - | 0 / 1 of 1 | - |' in lines
    assert '| SNR ≥ 10 (3 runs) | - | 0 / 1 of 1 | 1 / 1 of 1 | 1 / 1 of 1 |' in lines
    assert f'| paper grid 0.01 s, {p12} | 0/0 of 1, -, -, - | -, -, 1/1 of 1, - |' in lines
    assert '| random seed 7 | -, -, 0/1 of 1, - | -, 0/1 of 1, -, 1/1 of 1 |' in lines


def test_the_battery_s_plant_labels():
    """The plant column names a row's plant, its other parameters after it, and the air data."""
    def label(spec, plant, air_data=False):
        return battery.plant_label(dict(spec=spec, plant=plant, air_data=air_data))

    assert label('random:7:P2', battery.PLANTS['P2']) == 'P2: leakage 10x'
    assert label('random:7:+3e-5', {'sensor_bias': 3e-5}) == 'ours, sensor bias +30 µm'
    assert label('random:7:P1:load_rate=-0.01', {**battery.PLANTS['P1'], 'load_rate': -0.01},
                 air_data=True) == ('P1: bulk modulus 0.6 GPa, seal friction 300 N; load falling '
                                    '1 %/s (`load_rate=-0.01`), air data')


def test_the_battery_s_markdown_in_the_specs_order(tmp_path: Path, capsys):
    """--markdown: the specs' order, the specs missing named; --out required otherwise."""
    path = _markdown_rows(tmp_path)
    with pytest.raises(SystemExit):
        battery.main(['random:7', 'random:11', '--markdown', str(path)])
    assert capsys.readouterr().err.rstrip().endswith(f'rows not in {path}: random:11')
    battery.main(['random:7', 'grid:0.01:P12', '--markdown', str(path)])
    assert [line.split(' | ')[0] for line in capsys.readouterr().out.splitlines()[2:4]] == [
        '| random seed 7', '| paper grid 0.01 s']
    with pytest.raises(SystemExit):
        battery.main(['random:7'])
    assert '--out' in capsys.readouterr().err


def test_the_battery_s_markdown_compares_rows_before_and_after(tmp_path: Path, capsys):
    """--markdown NEW --compare OLD: each row in both, before -> after, and the sums."""
    path = _markdown_rows(tmp_path)
    old = tmp_path / 'old.jsonl'
    old.write_text(path.read_text().splitlines()[0] + '\n')      # the old P12 row alone
    battery.main(['--markdown', str(path), '--compare', str(old)])
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].startswith('| paper grid 0.01 s | P12: ')
    assert lines[2].endswith('| 1 / 4 → 0 / 4 | 0/1 → 1/1 | 20.00 → 3.00 s | 0/1 → 0/1 |')
    assert lines[3:] == ['', '1 row: false alarms 1/4 → 0/4, SNR ≥ 10 within 10 s 0/1 → 1/1, '
                         '5 ≤ SNR < 10 within 10 s 0/1 → 0/1; the SNR ≥ 10 mean shorter on 1 '
                         'row, longer on 0; 1 row not in the old files']
    with pytest.raises(SystemExit):
        battery.main(['--compare', str(old), '--out', str(tmp_path / 'rows.jsonl')])
    assert '--compare needs --markdown' in capsys.readouterr().err


def test_the_battery_s_markdown_by_target(tmp_path: Path, capsys):
    """--markdown --targets: per target of the issue, the rows that meet it and the others."""
    path = _markdown_rows(tmp_path)
    with pytest.raises(SystemExit):
        battery.main(['--targets', '--out', str(tmp_path / 'rows.jsonl')])
    assert '--targets needs --markdown' in capsys.readouterr().err
    assert battery.main(['--markdown', str(path), '--targets']) == 0
    assert capsys.readouterr().out.splitlines() == [
        '- **0 false alarms**: met on 1 of 2 rows (2 false alarms in 12 runs). '
        'Not met: seed 7 2 / 8.',
        '- **100 % of SNR ≥ 10 within 10 s**: met on 1 of 2 rows (grid 0.01 s P12 1/1); over all '
        'rows 2/3 (66.7 %), on our plant 1/2 (50.0 %). Not met: seed 7 1/2.',
        '- **≥ 95 % of 5 ≤ SNR < 10 within 10 s**: met on 0 of 2 rows (none); over all rows '
        '0/2 (0.0 %), on our plant 0/1 (0.0 %). Not met: grid 0.01 s P12 0/1, seed 7 0/1.',
        '- **mean ≤ 3.9 s over SNR ≥ 10**: met on 1 of 2 rows (grid 0.01 s P12 3.00 s). '
        'Not met: seed 7 8.50 s.',
        '- **max ≤ 8.7 s over SNR ≥ 10**: met on 1 of 2 rows (grid 0.01 s P12 3.00 s). '
        'Not met: seed 7 15.00 s.']
    row = dict(spec='random:7:P1:load_rate=-0.01', air_data=True,
               plant={**battery.PLANTS['P1'], 'load_rate': -0.01})
    assert battery.short_label(row) == ('seed 7 P1 (load falling 1 %/s (`load_rate=-0.01`), '
                                        'air data)')


def test_the_battery_s_evidence_is_what_the_fault_changes_after_it():
    """A faulty run's evidence: its flight against its nominal twin, over 10 s after the fault."""
    row = battery.run_row('random:1', {}, False, n=2)      # one flight at 0.01 s, one at 0.1 s
    conditions = random_scenarios(2, seed=1)
    assert [r['evidence'] is None for r in row['runs']] == [False, True] * 2
    for r, s in zip(row['runs'][::2], conditions):
        flights = simulate_batch([s, s.with_fault(-1.0)], A)
        faulty, nominal = flights[0], flights[1]
        window = (faulty.t >= s.fault_time) & (faulty.t < s.fault_time + 10.0)
        delta = (faulty.true_position - nominal.true_position)[window]
        assert r['evidence'] == pytest.approx(np.sqrt(np.sum(delta ** 2)) / s.noise_std,
                                              rel=1e-9)
        assert r['evidence'] > 0.0
