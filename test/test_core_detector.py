"""
The streaming detector: batch = scalar, gate, confirmation, the three presets, calibration.

One batch of simulated flights (0.1 s, 30 s, full plant) serves every test here.
"""
from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import pytest

from hydrofdi_ros.calibration import (REMARK2_MARGIN, TUNED_MARGIN, arl_floor,
                                      built_in_level_warning, calibrate_threshold)
from hydrofdi_ros.detector import (FAULT, IDLE, MAX_SETTLING, MONITORING, PRESETS,
                                   SETTLED_ERROR, STATISTICS, WARMING_UP,
                                   DetectorConfig, default_threshold, make_detector,
                                   period_change_warning, run_detector, stamp_jitter_warning,
                                   untabulated_period_warning)
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.flight_conditions import paper_grid, random_scenarios
from hydrofdi_ros.manoeuvres import command_profile
from hydrofdi_ros.paper_statistic import PaperStatistic
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.plant import PlantParameters
from hydrofdi_ros.sample_period import JITTER_SPACINGS, PERIOD_SPACINGS, PeriodWatch
from hydrofdi_ros.scenario import Scenario, simulate_batch
from hydrofdi_ros.seen_region import OFFSET_MARGIN, SEEN_MARGIN, SeenRegion, block_range
from hydrofdi_ros import seen_region, tuned_statistic
from hydrofdi_ros.tuned_statistic import N_LOAD, N_REG, RATE_GRID, TunedStatistic

from battery_script import battery

A = ActuatorParameters()
TS, DUR, T_F = 0.1, 30.0, 15.0

HIGH_SNR = [Scenario(manoeuvre='roll', amplitude=8e-3, dynamic_pressure=12e3, load_offset=13e3,
                     noise_std=20e-6, fault_time=T_F, duration=DUR, sample_period=TS, seed=s)
            for s in (1, 2)]
#: Small steps, light load: the signature x - x_M stays far inside the noise band.
SMALL = Scenario(manoeuvre='steps', amplitude=0.5e-3, dynamic_pressure=7e3, load_offset=3e3,
                 noise_std=60e-6, fault_time=T_F, duration=DUR, sample_period=TS, seed=3)
RESOLUTION = [Scenario(manoeuvre='resolution', amplitude=0.3e-3, dynamic_pressure=9e3,
                       load_offset=0.0, noise_std=60e-6, fault_time=-1.0, duration=DUR,
                       sample_period=TS, seed=100 + i) for i in range(2)]
RANDOM_NOMINAL = [replace(s, fault_time=-1.0) for s in
                  random_scenarios(4, seed=77, sample_periods=(TS,), duration=DUR)]
SCENARIOS = ([s2 for s in HIGH_SNR + [SMALL] for s2 in (s, s.with_fault(-1.0))]
             + RESOLUTION + RANDOM_NOMINAL)
I_HIGH = [0, 2]          # faulty high-SNR runs; +1 their nominal twins
I_SMALL = 4              # faulty small-signature run; 5 its twin
I_RES = slice(6, 8)
I_RANDOM = slice(8, 12)


@pytest.fixture(scope='module')
def flights():
    f = simulate_batch(SCENARIOS, A)
    return f, simulate_fault_model(A, f.command, f.t)


def _first_flag(t, flag):
    idx = np.flatnonzero(flag)
    return float(t[idx[0]]) if idx.size else None


@pytest.mark.parametrize('preset', PRESETS)
def test_batch_equals_per_flight_scalar_streaming(flights, preset):
    """run_detector over the batch == StreamingDetector.update per flight with Python floats."""
    f, xm = flights
    det = make_detector(A, preset, sample_period=TS)
    batch = run_detector(det, f.t, f.position, f.command, xm)
    flagged = 0
    for j in range(len(SCENARIOS)):
        det = make_detector(A, preset, sample_period=TS)
        outs = [det.update(float(f.t[k]), float(f.position[j, k]), float(f.command[j, k]),
                           float(xm[j, k])) for k in range(f.t.size)]
        fault = np.array([bool(o.fault) for o in outs])
        residual = np.array([float(o.residual) for o in outs])
        state = np.array([int(o.state) for o in outs])
        np.testing.assert_array_equal(fault, batch['fault'][j])
        np.testing.assert_array_equal(state, batch['state'][j])
        np.testing.assert_allclose(residual, batch['residual'][j], rtol=1e-9, atol=1e-300)
        flagged += fault.any()
    # Not a vacuous comparison: the statistic moves and (for tuned and residual) some flags rise.
    assert np.ptp(batch['residual']) > 0.0
    if preset != 'paper':
        assert flagged >= 2, flagged


def test_sample_period_from_the_stamps_gives_the_same_outputs(flights):
    f, xm = flights
    a = run_detector(make_detector(A, 'tuned', sample_period=TS), f.t, f.position[:2],
                     f.command[:2], xm[:2])
    b = run_detector(make_detector(A, 'tuned'), f.t, f.position[:2], f.command[:2], xm[:2])
    np.testing.assert_array_equal(a['fault'], b['fault'])
    # The period comes from the first PERIOD_SPACINGS spacings: those samples warm up.
    held = PERIOD_SPACINGS
    assert np.all(b['state'][:, :held] == WARMING_UP) and not b['residual'][:, :held].any()
    np.testing.assert_allclose(a['residual'][:, held:], b['residual'][:, held:], rtol=1e-12)


def test_one_early_stamp_does_not_skew_the_sample_period():
    det = make_detector(A, 'tuned')
    stamps = np.arange(30) * TS
    stamps[1] -= 0.04
    for k, t in enumerate(stamps):
        det.update(float(t), 0.0, 0.0, 0.0)
    assert det.sample_period == pytest.approx(TS, abs=1e-9)


def test_stamps_jittered_around_a_tabulated_period_give_that_period():
    """
    A 0.01 s clock stamped with 1 ms of jitter: the period is 0.01 s, untabulated never.

    The spacings' median alone was over 1 % off in three quarters of the starts (and
    taken for 0.01 s, as the jitter explains it, in 88 %). A 0.1 s clock jittered by
    20 %: 0.1 s in 59 % of starts with the median alone, 85 % with lost samples counted
    wherever they fit the stamps better (LOSSY_FIT 1). A period the jitter cannot
    explain (0.0105 s with 0.05 ms), or stamps without jitter, keep theirs.
    """
    rng = np.random.default_rng(3)
    n = PERIOD_SPACINGS + 1
    for period, jitter, share in ((0.01, 1e-3, 0.98), (0.1, 0.02, 0.93)):
        periods, medians = [], []
        for _ in range(200):
            det = make_detector(A, 'tuned')
            stamps = np.sort(5.0 + period * np.arange(n) + rng.normal(0, jitter, n))
            run_detector(det, stamps, *np.zeros((3, n)))
            periods.append(det.sample_period)
            medians.append(np.median(np.diff(stamps)))
        assert np.mean(np.abs(np.array(medians) / period - 1) > 0.01) > 0.6
        assert np.mean(np.array(periods) == period) >= share, (period, jitter)
    for period, jitter in ((0.0105, 5e-5), (0.0105, 0.0), (0.02, 0.0)):
        det = make_detector(A, 'tuned')
        stamps = 5.0 + period * np.arange(30) + rng.normal(0, jitter, 30)
        run_detector(det, stamps, *np.zeros((3, 30)))
        assert det.sample_period == pytest.approx(period, rel=0.01)
        assert untabulated_period_warning(det.config, det.sample_period)


def test_the_stamps_jitter_is_estimated_before_it_is_measured():
    """The window's estimate (of 15 ms here) until the jitter is measured; 0 before 10 spacings."""
    rng = np.random.default_rng(5)
    watch = PeriodWatch(0.1)
    estimates = []
    for spacing in 0.1 + np.diff(rng.normal(0.0, 0.015, 400)):
        watch.take(0.0, spacing)
        estimates.append((watch.jitter, watch.jitter_estimate))
    assert estimates[8] == (None, 0.0)
    early = [e for j, e in estimates[9:] if j is None]
    assert len(early) > JITTER_SPACINGS and all(0.009 < e < 0.021 for e in early)   # σ 15 ms
    assert all(e == j for j, e in estimates if j is not None)


def _jittered(t: np.ndarray, share: float, seed: int) -> np.ndarray:
    """Stamps of samples taken at ``t``, each off by a normal error of ``share`` of the period."""
    rng = np.random.default_rng(seed)
    k = np.arange(t.size)
    stamps = t + rng.normal(0.0, share * (t[1] - t[0]), t.size)
    return np.maximum.accumulate(stamps - k * 1e-6) + k * 1e-6   # increasing, 1 µs apart


def test_stamps_off_the_sampling_instants_weigh_fast_samples_out_of_the_reference(monkeypatch):
    """
    Samples taken regularly, stamped 10-20 % of the period off: no false alarm, a fault seen.

    The Fault Model takes the stamps for the sampling instants, which puts x_M off by
    the speed times their error. A reference that took the fast samples at full weight
    learnt a load six times the real one (random seed 7's nominal condition 207, a
    step), and false-alarmed; the high-SNR disconnection was flagged 2.8-7.3 s after
    the fault, against 1.0 s with exact stamps (1.4-2.8 s now).
    """
    nominal = random_scenarios(300, seed=7)[207].with_fault(-1.0)
    faulty = replace(HIGH_SNR[0], duration=nominal.duration)
    f = simulate_batch([nominal, faulty], A)

    def run(share: float) -> tuple[dict, dict]:
        stamps = _jittered(f.t, share, seed=6)
        x_m = simulate_fault_model(A, f.command, stamps)
        return tuple(run_detector(make_detector(A), stamps, f.position[j], f.command[j],
                                  x_m[j]) for j in (0, 1))

    for share in (0.1, 0.2):
        clean, fault = run(share)
        assert not clean['fault'].any()
        assert np.nanmax(clean['residual'] / clean['level']) < 0.5
        assert 0.0 < f.t[np.argmax(fault['fault'])] - faulty.fault_time <= 4.0, share
    monkeypatch.setattr(TunedStatistic, 'take_stamp_jitter', lambda self, jitter: None)
    clean, _ = run(0.1)
    assert clean['fault'].any()       # the reference blind to the stamps' jitter


def test_the_stamps_jitter_is_measured_and_a_large_one_warned_about():
    """0.8 ms rms at 0.01 s is measured as such and warned of; 0.2 ms and lost samples not."""
    rng = np.random.default_rng(4)
    n = 3000
    regular = 5.0 + 0.01 * np.arange(n)
    kept = np.sort(rng.choice(n, int(0.9 * n), replace=False))
    measured = []
    for stamps in (regular + rng.normal(0, 8e-4, n), regular + rng.normal(0, 2e-4, n),
                   regular[kept]):
        det = make_detector(A, 'tuned', sample_period=0.01)
        run_detector(det, stamps, *np.zeros((3, len(stamps))))
        measured.append((det.stamp_jitter, stamp_jitter_warning(det)))
    (large, warning), (small, quiet), (lossy, none) = measured
    assert large == pytest.approx(8e-4, rel=0.1) and small == pytest.approx(2e-4, rel=0.1)
    assert warning.startswith(f'the stamps jitter by {large * 1e3:.3g} ms rms, 8% of the 0.01 s')
    assert quiet is None and none is None and lossy < 1e-9


def decimated_after(flight, t_change: float, every: int = 10, lost: float = 0.0,
                    jitter: float = 0.0):
    """
    Keep every ``every``-th sample from ``t_change`` on (the rig's rate cut); x_M anew.

    Of those, a share ``lost`` is lost at random, and the stamps jitter by ``jitter``
    (a share of the new period, rms; the samples taken at the regular instants).
    """
    rng = np.random.default_rng(11)
    k = np.arange(len(flight.t))
    later = flight.t >= t_change
    keep = ~later | ((k % every == 0) & (rng.random(k.size) >= lost))
    t, x, u = flight.t[keep], flight.position[keep], flight.command[keep]
    x_m = simulate_fault_model(A, u, t)
    period = every * (flight.t[1] - flight.t[0])
    stamps = t + later[keep] * rng.normal(0.0, jitter * period, t.size)
    return np.maximum.accumulate(stamps), x, u, x_m


def changed_at(det, t, x, u, x_m) -> float:
    """Feed the samples one by one; return the stamp at which the period first changed."""
    for k in range(len(t)):
        det.update(t[k], x[k], u[k], x_m[k])
        if det.period_changes:
            return t[k]
    return math.inf


@pytest.mark.parametrize('sample_period', [0.0, 0.01])
def test_a_sample_period_that_changes_starts_the_detector_again(sample_period):
    """
    0.01 s, then 0.1 s from 60 s: the detector takes the new period, with no false flag.

    Kept on 0.01 s, this nominal random flight false-alarmed at 76.9 s (and 12 more of
    40 like it); a period set is left for the stamps' once they contradict it.
    """
    nominal = replace(random_scenarios(33, seed=5, sample_periods=(0.01,), duration=120.0,
                                       fault_window=(70.0, 90.0))[32], fault_time=-1.0)
    t, x, u, x_m = decimated_after(simulate_batch([nominal], A)[0], 60.0)
    det = make_detector(A, 'tuned', sample_period=sample_period)
    out = run_detector(det, t, x, u, x_m)
    assert not out['fault'].any()
    assert det.sample_period == 0.1 and det.period_changes == 1
    start, before, after, number = det.period_change
    assert (before, after, number) == (0.01, 0.1, 1) and 59.9 < start < 60.1
    assert det.first_period_change == det.period_change
    # Told once 26-35 of the 50 latest spacings are 0.1 s; started again at once.
    told = changed_at(make_detector(A, 'tuned', sample_period=sample_period), t, x, u, x_m)
    assert 62.5 < told < 63.6
    # Its statistic (not ready across the gaps the new spacings are at 0.01 s) warms up again
    # from the change on, not 10 samples later.
    warming = t[(out['state'] == WARMING_UP) & (t > 1.0)]
    assert 60.0 < warming[0] < told < warming[-1] < told + 3.0
    assert np.any(out['state'][t > warming[-1]] == MONITORING)
    assert period_change_warning(det) == (
        'the detector ran at a sample period of 0.01 s ('
        + ('set' if sample_period else 'taken from the first stamps') + '), but the stamps'
        f' are 0.1 s apart from about {start - t[0]:.1f} s after the first sample (stamp'
        f' {start:.1f} s): the sample period changes, and the'
        ' detector starts again at 0.1 s (change 1): split the bag, or check the rig\'s'
        ' sample rate')


@pytest.mark.parametrize('lost, jitter', [(0.3, 0.0), (0.0, 0.15), (0.0, 0.2)])
def test_a_new_period_is_told_through_lost_samples_and_jitter(lost, jitter):
    """
    30 % of the new rate's samples lost, or its stamps jittered by 15-20 %: 0.1 s, told once.

    The new period comes from the window that told it (a median of 10 more spacings, 30 %
    of them lost, took 0.15 or 0.2 s in 24 of 200 runs): 0.1 s (the median of the 41
    spacings jittered by 20 % was 0.094 s, beyond PERIOD_SNAP_LIMIT; their slope is not);
    the stamps' jitter at the old period is kept apart from the new spacings, which never
    count towards it.
    """
    nominal = replace(random_scenarios(33, seed=5, sample_periods=(0.01,), duration=120.0,
                                       fault_window=(70.0, 90.0))[32], fault_time=-1.0)
    t, x, u, x_m = decimated_after(simulate_batch([nominal], A)[0], 60.0, lost=lost,
                                   jitter=jitter)
    det = make_detector(A, 'tuned')
    out = run_detector(det, t, x, u, x_m)
    assert det.period_changes == 1
    assert det.sample_period == 0.1
    assert not out['fault'].any()
    assert list(det.earlier_periods) == [0.01] and det.earlier_periods[0.01] < 1e-9


@pytest.mark.parametrize('lost, jitter', [(0.0, 0.3), (0.65, 0.0), (0.4, 0.2)])
def test_jittered_stamps_and_lost_samples_are_no_new_period(lost, jitter):
    """
    Stamps jittered by 30 % of the period, or 65 % of the samples lost: no new period.

    Jittered, the medians of 50 spacings stray more than 10 % off, but within the
    standard errors the jitter gives them (without that test, 51 changes in 100 000
    spacings); lost at random, a median between two multiples of the period has no
    spacings near it (without PERIOD_NEAR, 65 % lost was told 22 times an hour).
    """
    rng = np.random.default_rng(1)
    n = 50_000
    keep = rng.random(n) >= lost
    keep[:PERIOD_SPACINGS + 1] = True
    t = np.maximum.accumulate((TS * np.arange(n) + rng.normal(0.0, jitter * TS, n))[keep])
    det = make_detector(A, 'tuned', sample_period=TS)
    zero = np.zeros(t.size)
    run_detector(det, t, zero, zero, zero)
    assert det.period_changes == 0 and det.sample_period == TS


def _lossy_then_every_second_lost() -> tuple[np.ndarray, float]:
    """40 % of 0.01 s samples lost at random, then every second one: one change."""
    rng = np.random.default_rng(2)
    n = 30_000
    keep = (rng.random(n) >= 0.4) | (np.arange(n) < PERIOD_SPACINGS + 1)
    keep[n // 2:] &= np.arange(n - n // 2) % 2 == 0
    return 0.01 * np.arange(n)[keep], 0.02


def _a_tenth_faster() -> tuple[np.ndarray, float]:
    """0.01 s, then exactly 0.009 s: a median exactly PERIOD_CHANGE off, the tie."""
    return np.concatenate([0.01 * np.arange(2000), 20.0 + 0.009 * np.arange(1, 2001)]), 0.009


@pytest.mark.parametrize('stamps', [_lossy_then_every_second_lost, _a_tenth_faster])
def test_epoch_stamps_tell_the_same_changes_as_a_bags(stamps):
    """
    The node's stamps (epoch seconds) and a bag's (from its start) tell the same changes.

    Spacings are rounded to 1 µs before they are judged: unrounded, a period
    changed by exactly PERIOD_CHANGE was a change from a bag's stamps and none
    from epoch stamps (their spacings off by up to 2.4e-7 s, a double's step
    at 1.7e9 s).
    """
    t, after = stamps()
    told = []
    for origin in (0.0, 1_700_000_000.0):
        det = make_detector(A, 'residual')
        zero = np.zeros(t.size)
        out = run_detector(det, origin + t, zero, zero, zero)
        told.append((det.period_changes, det.period_change[1:], out['state'].tolist()))
    assert told[0] == told[1] and told[0][0] == 1 and told[0][1] == (0.01, after, 1)


def test_the_flag_stays_up_when_the_detector_starts_again_at_a_new_period():
    """A disconnection flagged before the period changes stays flagged, sample for sample."""
    faulty = Scenario(sample_period=0.01, fault_time=22.0, duration=60.0, seed=4)
    t, x, u, x_m = decimated_after(simulate_batch([faulty], A)[0], 40.0)
    det = make_detector(A, 'tuned')
    out = run_detector(det, t, x, u, x_m)
    flagged = np.flatnonzero(out['fault'])
    assert 22.0 < t[flagged[0]] < 30.0 and np.all(out['fault'][flagged[0]:])
    assert det.period_changes == 1 and np.all(out['state'][flagged[0]:] == FAULT)


@pytest.mark.parametrize('ts', [0.1, 0.01])
@pytest.mark.parametrize('preset', PRESETS)
def test_motion_gate_never_decides_at_rest(preset, ts):
    """Constant command (Remark 1): no preset ever monitors or flags, whatever its raw alarm."""
    n = int(round(60.0 / ts))
    t = np.arange(n) * ts
    rng = np.random.default_rng(5)
    u = np.full(n, 2e-3)
    xm = simulate_fault_model(A, u, t)
    assert np.all(xm == u)
    x = u + 50e-6 * rng.standard_normal(n)
    # The residual preset with a wide threshold: its raw alarm (r < th) is on at every sample.
    extra = {'threshold': 1e-3} if preset == 'residual' else {}
    det = make_detector(A, preset, sample_period=ts, **extra)
    out = run_detector(det, t, x, u, xm)
    assert not out['fault'].any()
    assert set(np.unique(out['state'])) <= {WARMING_UP, IDLE}, np.unique(out['state'])
    assert out['state'][-1] == IDLE
    if preset == 'residual':
        # Only the gate keeps the flag down.
        assert np.all(out['residual'] < det.threshold)


def test_confirmation_single_sample_alarm_cannot_raise_the_flag():
    """Residual preset without prefilter: r = |x - x_M|, raw alarm exactly where x = x_M."""
    ts, n = 0.1, 200
    t = np.arange(n) * ts
    u = 2e-3 * np.sin(2 * np.pi * 0.2 * t)           # always in motion
    xm = simulate_fault_model(A, u, t)
    th, conf = 1e-4, 0.3
    n_conf = int(round(conf / ts))                   # 3 samples
    params = dict(sample_period=ts, threshold=th, prefilter_order=0, confirmation_time=conf)

    def run(alarm_at):
        x = xm + 1e-3                                # r = 1 mm >> th: no raw alarm
        x[list(alarm_at)] = xm[list(alarm_at)]       # r = 0 < th: raw alarm
        return run_detector(make_detector(A, 'residual', **params), t, x, u, xm)

    out = run([100])
    assert out['state'][100] == MONITORING and out['residual'][100] < th
    assert not out['fault'].any()
    # n_conf - 1 consecutive samples, repeated: still nothing (the count restarts).
    out = run([60, 61, 80, 81, 120, 121])
    assert not out['fault'].any()
    # n_conf consecutive samples: the flag rises on the last of them and latches.
    out = run(range(100, 100 + n_conf))
    assert _first_flag(t, out['fault']) == pytest.approx(t[100 + n_conf - 1])
    assert out['fault'][100 + n_conf - 1:].all()
    assert (out['state'][100 + n_conf - 1:] == FAULT).all()


def test_classical_residual_fails_when_the_signature_is_inside_the_noise(flights):
    """
    eq. (19) with its Remark 2 threshold on a flight where RMS(x - x_M) < σ.

    Measured: RMS of the noise-free signature ~1 µm against σ = 60 µm; the
    residual baseline flags the nominal flight (false alarm, ~9 s) and the faulty
    one before its fault.
    """
    f, xm = flights
    res = f.t, f.position[I_RES], f.command[I_RES], xm[I_RES]
    th = calibrate_threshold([res], A, 'residual', {'sample_period': TS})
    faulty, nominal = I_SMALL, I_SMALL + 1
    before = f.t < T_F
    rms = {j: float(np.sqrt(np.mean((f.true_position[j] - xm[j])[before] ** 2)))
           for j in (faulty, nominal)}
    assert max(rms.values()) < SMALL.noise_std, rms
    out = run_detector(make_detector(A, 'residual', sample_period=TS, threshold=th),
                       f.t, f.position[[faulty, nominal]], f.command[[faulty, nominal]],
                       xm[[faulty, nominal]])
    t_faulty, t_nominal = (_first_flag(f.t, out['fault'][k]) for k in range(2))
    false_alarm = t_nominal is not None or (t_faulty is not None and t_faulty < T_F)
    missed = t_faulty is None or t_faulty < T_F
    msg = (f'threshold {th * 1e6:.2f} µm, signature RMS {rms[faulty] * 1e6:.2f}/'
           f'{rms[nominal] * 1e6:.2f} µm vs σ {SMALL.noise_std * 1e6:.0f} µm;'
           f' first flag faulty run {t_faulty} s (t_f {T_F} s), nominal run {t_nominal} s')
    print(msg)
    assert false_alarm or missed, 'the classical residual unexpectedly worked: ' + msg


def test_tuned_detects_a_high_snr_disconnection_within_5s(flights):
    """
    Roll 8 mm, q = 12 kPa, F_0 = 13 kN, σ = 20 µm: flag within 5 s of t_f, none without fault.

    Measured: 0.5-1.4 s after t_f.
    """
    f, xm = flights
    rows = I_HIGH + [j + 1 for j in I_HIGH]
    out = run_detector(make_detector(A, 'tuned', sample_period=TS), f.t, f.position[rows],
                       f.command[rows], xm[rows])
    times = [_first_flag(f.t, out['fault'][k]) for k in range(len(rows))]
    print('tuned first flags (faulty..., nominal...):', times)
    for tk in times[:len(I_HIGH)]:
        assert tk is not None and T_F <= tk <= T_F + 5.0, times
    assert all(tk is None for tk in times[len(I_HIGH):]), times


def test_tuned_level_is_h_or_the_evidence_floor_and_the_flag_follows_it(flights):
    """
    The level in effect is at least h, and the flag rises after r has stayed above it.

    An 8 mm roll at 15 kPa, F_0 13 kN, sampled at 0.01 s: there the evidence floor
    (1 s of the drift a disconnection would give) raises the level above h.
    """
    fast = Scenario(manoeuvre='roll', amplitude=8e-3, dynamic_pressure=15e3, load_offset=13e3,
                    noise_std=20e-6, fault_time=T_F, duration=DUR, sample_period=0.01, seed=3)
    f = simulate_batch([fast], A)
    xm = simulate_fault_model(A, f.command, f.t)
    det = make_detector(A, 'tuned', sample_period=0.01)
    out = {k: v[0] for k, v in run_detector(det, f.t, f.position, f.command, xm).items()}
    level, h = out['level'], det.threshold
    known = ~np.isnan(level)                              # NaN before the period is known
    assert known[out['state'] != WARMING_UP].all() and np.all(level[known] >= h)
    assert level[known].max() > 2.0 * h                   # the floor raised it
    k = int(np.flatnonzero(out['fault'])[0])
    window = slice(k - int(round(det.confirmation_time / 0.01)) + 1, k + 1)   # 0.5 s
    assert f.t[k] > T_F and np.all(out['residual'][window] > level[window])
    f, xm = flights
    det = make_detector(A, 'paper', sample_period=TS)
    paper = run_detector(det, f.t, f.position, f.command, xm)
    paper_known = ~np.isnan(paper['level'])
    np.testing.assert_array_equal(paper['level'][paper_known], det.threshold)


def test_paper_preset_runs_with_finite_outputs(flights):
    f, xm = flights
    out = run_detector(make_detector(A, 'paper', sample_period=TS), f.t, f.position, f.command, xm)
    assert out['residual'].shape == f.position.shape
    for name in ('energy_difference', 'residual'):
        assert np.all(np.isfinite(out[name])), name
    assert np.all(out['residual'] >= 0.0)          # a variance (eq. 27)
    monitored = out['state'] == MONITORING
    assert monitored.mean() > 0.3
    assert np.ptp(out['energy_difference'][monitored]) > 0.0


def test_calibrate_tuned_threshold_above_nominal_maximum(flights):
    f, xm = flights
    rows = [j + 1 for j in I_HIGH] + list(range(12))[I_RANDOM]
    cal = f.t, f.position[rows], f.command[rows], xm[rows]
    th = calibrate_threshold([cal], A, 'tuned', {'sample_period': TS})
    peak = float(np.max(run_detector(make_detector(A, 'tuned', sample_period=TS, threshold=1e12),
                                     *cal)['residual']))
    assert th >= arl_floor(TS)
    assert th > peak
    assert th == pytest.approx(max(TUNED_MARGIN * peak, arl_floor(TS)))
    print(f'tuned calibration: nominal peak {peak:.3g}, threshold {th:.3g}')


def test_built_in_level_warning_when_a_plant_needs_more():
    built_in = default_threshold('tuned', 0.01)
    # At or below the built-in level (the Wald floor included), or a rounding above it
    # (22.004 against 22.0, which said the built-in level was not safe): nothing to say.
    for threshold in (arl_floor(0.01), built_in, arl_floor(0.01) + 1e-3, 1.009 * built_in):
        assert built_in_level_warning(threshold, 0.01) is None
    # A peak between half the level and the level: less margin than the built-in keeps.
    text = built_in_level_warning(1.5 * built_in, 0.01)
    assert '0.75 times the built-in level 22' in text and 'margin of 2' in text
    # A peak above the level: the statistic would cross it.
    assert 'crosses it' in built_in_level_warning(5.2 * built_in, 0.01)


@pytest.mark.parametrize('preset', ['paper', 'residual'])
def test_remark2_threshold_between_zero_and_r_delta(flights, preset):
    f, xm = flights
    cal = f.t, f.position[I_RES], f.command[I_RES], xm[I_RES]
    th = calibrate_threshold([cal], A, preset, {'sample_period': TS})
    # r_δ over every monitored sample: a threshold that never alarms (a latched flag, with
    # the built-in one, would leave the samples after it out).
    out = run_detector(make_detector(A, preset, sample_period=TS, threshold=sys.float_info.min),
                       *cal)
    r_delta = float(np.median(out['residual'][out['state'] == MONITORING]))
    assert 0.0 < th < r_delta, (th, r_delta)
    assert th == pytest.approx(REMARK2_MARGIN * r_delta)


def test_remark2_calibration_refuses_flights_without_motion():
    t = np.arange(300) * TS
    u = np.full(300, 1e-3)
    x = u + 30e-6 * np.random.default_rng(0).standard_normal(300)
    with pytest.raises(ValueError, match='motion'):
        calibrate_threshold([(t, x, u, u.copy())], A, 'paper', {'sample_period': TS})


def test_manoeuvre_commands_respect_the_rate_limit():
    from hydrofdi_ros.manoeuvres import FLIGHT_MANOEUVRES, RATE_LIMIT
    for ts in (0.1, 0.01):
        t = np.arange(int(60 / ts)) * ts
        for m in FLIGHT_MANOEUVRES:
            u = command_profile(m, t, 8e-3, 1e-3, np.random.default_rng(0))
            assert np.max(np.abs(np.diff(u))) <= RATE_LIMIT * ts * (1 + 1e-9), m
            assert np.max(np.abs(u - 1e-3)) <= 8e-3 * (1 + 1e-9), m


def test_missing_samples_change_nothing_but_themselves(flights):
    """
    Dropped samples during motion (x_M from every command): no alarm, detection within 0.5 s.

    Told that the Fault Model took the lost samples' commands, nothing settles. Not told
    (they could have been commands), it is late by at most the settling and 0.5 s.
    """
    f, xm = flights
    keep = np.ones(f.t.size, bool)
    keep[[40, 41, 97, 150, 151, 152, 200, 233]] = False
    kept = np.flatnonzero(keep)
    taken = np.diff(kept, prepend=-1) - 1
    for i in (I_HIGH[0], I_HIGH[0] + 1):
        full = _first_flag(f.t, run_detector(make_detector(A, 'tuned'), f.t, f.position[i],
                                             f.command[i], xm[i])['fault'])
        for told in (taken, None):
            det = make_detector(A, 'tuned')
            holes = _first_flag(f.t[keep], run_detector(
                det, f.t[keep], f.position[i][keep], f.command[i][keep], xm[i][keep],
                commands_in_gap=told)['fault'])
            settled = TS * det.settling_samples
            assert (settled == 0) == (told is not None)
            if i == I_HIGH[0]:
                # The three lost at the fault (15.0-15.2 s) are in a fast roll.
                assert holes is not None and abs(holes - full) <= settled + 0.5
            else:
                assert full is None and holes is None


@pytest.mark.parametrize('lost_at', [21.5, 5.0])
def test_a_lost_command_raises_no_flag_and_costs_no_detection(lost_at):
    """
    The example roll at 0.1 s with one command lost: no flag before the fault, no later one.

    The Fault Model holds the command before over the gap, off by up to 0.6 mm, and
    the samples settle meanwhile. Before they did, the loss at 21.5 s raised the flag
    at 21.9 s, before the fault, and the loss at 5 s delayed the detection by 3.3 s (now
    the reference without that sample flags it at 1.0 s instead of 1.9 s).
    """
    s = Scenario()                   # the plant simulator's flight: a roll, fault at 22 s
    fl = simulate_batch([s], A)[0]
    keep = fl.t != fl.t[int(round(lost_at / TS))]
    t, x, u = fl.t[keep], fl.position[keep], fl.command[keep]
    x_m = simulate_fault_model(A, u, t)
    off = np.abs(x_m - simulate_fault_model(A, fl.command, fl.t)[keep])
    assert off.max() > 4e-4          # the Fault Model misses the command by over 0.4 mm
    det = make_detector(A, 'tuned', sample_period=TS)
    outs = [det.update(float(tk), xk, uk, mk) for tk, xk, uk, mk in zip(t, x, u, x_m)]
    settling = np.array([o.state == WARMING_UP for o in outs]) & (t > lost_at)
    # Every sample the Fault Model is off by more than SETTLED_ERROR settles: no decision there.
    assert np.all(settling[(off > SETTLED_ERROR) & (t > lost_at)])
    assert settling.sum() == det.settling_samples <= np.ceil(MAX_SETTLING / TS)
    flags = np.array([bool(o.fault) for o in outs])
    intact = run_detector(make_detector(A, 'tuned', sample_period=TS), fl.t, fl.position,
                          fl.command, simulate_fault_model(A, fl.command, fl.t))
    assert s.fault_time <= _first_flag(t, flags) <= _first_flag(fl.t, intact['fault'])


def test_a_lossy_link_does_not_keep_the_detector_settling():
    """Every third sample lost at 0.01 s: gaps beyond a share of the time do not settle."""
    s = Scenario(sample_period=0.01)
    fl = simulate_batch([s], A)[0]
    keep = np.arange(fl.t.size) % 3 != 2
    t, x, u = fl.t[keep], fl.position[keep], fl.command[keep]
    det = make_detector(A, 'tuned', sample_period=0.01)
    out = run_detector(det, t, x, u, simulate_fault_model(A, u, t))
    flag = _first_flag(t, out['fault'])
    assert flag is not None and s.fault_time <= flag <= s.fault_time + 10.0
    assert det.unsettled_gaps > 0 and det.period_changes == 0    # lost samples, no new period
    assert np.mean(out['state'][t > 5.0] == WARMING_UP) < 0.25


def test_settling_is_bounded_for_any_actuator():
    """An actuator whose valve saturates only far out still settles within MAX_SETTLING."""
    wide = replace(A, control_input_limit=100.0)
    det = make_detector(wide, 'tuned', sample_period=TS)
    t = np.arange(60) * TS
    u = np.where(t < 2.0, 0.0, 8e-3)
    x_m = simulate_fault_model(wide, u, t)
    keep = t != 2.0                        # the step's command lost
    states = run_detector(det, t[keep], x_m[keep], u[keep],
                          simulate_fault_model(wide, u[keep], t[keep]))['state']
    assert 0 < det.settling_samples <= np.ceil(MAX_SETTLING / TS)
    assert np.sum(states[t[keep] > 2.0] == WARMING_UP) == det.settling_samples


def test_only_a_built_in_threshold_of_another_period_is_warned_about():
    assert untabulated_period_warning(DetectorConfig(), 0.1) is None
    assert untabulated_period_warning(DetectorConfig(), 0.01 * 1.005) is None
    warning = untabulated_period_warning(DetectorConfig(), 0.005)
    assert 'sample period of 0.005 s: that of 0.01 s is used' in warning
    assert 'hydrofdi calibrate' in warning
    assert untabulated_period_warning(DetectorConfig(tuned_threshold=30.0), 0.005) is None
    assert untabulated_period_warning(DetectorConfig(threshold=30.0), 0.2) is None
    assert 'paper threshold' in untabulated_period_warning(
        DetectorConfig(preset='paper', tuned_threshold=30.0), 0.2)


def _lost_command_roll(amplitude: float = 6e-3, lost_at: float = 5.0):
    """Return t, x, u, x_M of the example roll at 0.1 s with the command at ``lost_at`` lost."""
    fl = simulate_batch([Scenario(amplitude=amplitude)], A)[0]
    keep = fl.t != fl.t[int(round(lost_at / TS))]
    t, x, u = fl.t[keep], fl.position[keep], fl.command[keep]
    return t, x, u, simulate_fault_model(A, u, t)


def test_a_gap_settles_unless_every_lost_sample_s_command_was_taken():
    """Two samples lost in a stroke: told one command taken, the samples still settle."""
    fl = simulate_batch([Scenario()], A)[0]
    keep = ~np.isin(fl.t, fl.t[[50, 51]])
    x_m = simulate_fault_model(A, fl.command, fl.t)[keep]
    settled = {}
    for told in (0, 1, 2):
        taken = np.zeros(keep.sum(), int)
        taken[50] = told                                 # the sample after the gap
        det = make_detector(A, 'tuned', sample_period=TS)
        run_detector(det, fl.t[keep], fl.position[keep], fl.command[keep], x_m,
                     commands_in_gap=taken)
        settled[told] = det.settling_samples
    assert settled[0] == settled[1] > 0 and settled[2] == 0


class CountingStatistic:
    """The paper's statistic with a ``gap()`` and no ``settle()``: counts what it is given."""

    def __init__(self, *args) -> None:
        self.inner, self.samples, self.gaps = PaperStatistic(*args), 0, 0
        COUNTED.append(self)

    def update(self, *args):
        self.samples += 1
        return self.inner.update(*args)

    def gap(self) -> None:
        self.gaps += 1


COUNTED: list[CountingStatistic] = []


@pytest.mark.parametrize('preset', ['paper', 'residual', 'counting'])
def test_a_statistic_that_cannot_settle_is_not_fed_while_settling(preset, monkeypatch):
    """
    The paper and residual statistics (no ``settle()``) skip the settling samples.

    Their outputs hold meanwhile, and a statistic with ``gap()`` is told of the gap
    once, when the samples count again.
    """
    if preset == 'counting':                    # a plug-in statistic, as the paper's
        monkeypatch.setitem(STATISTICS, 'paper', CountingStatistic)
    t, x, u, x_m = _lost_command_roll()
    det = make_detector(A, 'paper' if preset == 'counting' else preset, sample_period=TS)
    out = run_detector(det, t, x, u, x_m)
    settling = (out['state'] == WARMING_UP) & (t > 5.0)
    assert settling.sum() == det.settling_samples > 0
    first = np.argmax(settling)
    for name in ('energy_difference', 'residual'):
        np.testing.assert_array_equal(out[name][settling], out[name][first - 1])
    assert not np.any(out['fault'][settling] & ~out['fault'][first - 1])
    if preset == 'counting':
        stat = COUNTED.pop()
        assert stat.samples == t.size - det.settling_samples and stat.gaps == 1


def test_a_batch_settles_as_one_on_its_largest_bound():
    """Two flights in one batch lose the same command: both settle as the farther-off one."""
    runs = [_lost_command_roll(amplitude) for amplitude in (2e-3, 8e-3)]
    t = runs[0][0]
    alone = []
    for run in runs:
        det = make_detector(A, 'tuned', sample_period=TS)
        alone.append((run_detector(det, *run), det.settling_samples))
    det = make_detector(A, 'tuned', sample_period=TS)
    batch = run_detector(det, t, *(np.stack([run[k] for run in runs]) for k in (1, 2, 3)))
    settled = [n for _, n in alone]
    assert settled[0] < settled[1] == det.settling_samples
    # The farther-off flight decides as alone (S to rounding: batched sums), the other
    # settles longer than alone.
    np.testing.assert_allclose(batch['residual'][1], alone[1][0]['residual'], rtol=1e-9)
    for name in ('fault', 'state'):
        np.testing.assert_array_equal(batch[name][1], alone[1][0][name])
    assert np.sum(batch['state'][0] == WARMING_UP) > np.sum(alone[0][0]['state'] == WARMING_UP)


@pytest.mark.parametrize('ts', [0.1, 0.01])
def test_the_tuned_regressors_do_not_differentiate_across_a_gap(ts):
    """After a missing sample the lag and compression regressors restart, else they would spike."""
    t = np.arange(int(round(6.0 / ts))) * ts
    u = command_profile('roll', t, 4e-3, 0.0, np.random.default_rng(0))[None]
    xm = simulate_fault_model(A, u, t)[0]
    hole = int(round(3.0 / ts))
    keep = np.ones(t.size, bool)
    keep[hole] = False
    det = make_detector(A, 'tuned', sample_period=ts)
    for k in np.flatnonzero(keep)[:hole + 2]:       # up to the second sample after the hole
        det.update(float(t[k]), float(xm[k]), float(u[0, k]), float(xm[k]))
    # The filter held over the first sample after the hole; at the second, the speed change
    # (lag regressor) and the compression's change (at 0.01 s) restart from 0 instead of
    # jumping across the hole.
    stat = det._stat
    assert stat.compliance == (ts < 0.05)
    assert stat._features[-1] == 0.0
    assert stat._features[N_LOAD - 1] == 0.0 or not stat.compliance
    assert abs(stat._features[stat.flow - 1]) > 1e-4    # in motion: the speed itself is there


def test_a_rest_period_does_not_blind_the_tuned_detector():
    """30 s holding still with a constant reading, then the faulty roll: still detected."""
    rest = 300
    s = Scenario(fault_time=22.0, duration=45.0, seed=1, manoeuvre='roll', amplitude=8e-3,
                 dynamic_pressure=12e3, load_offset=13e3, noise_std=20e-6)
    fl = simulate_batch([s], A)[0]
    xm = simulate_fault_model(A, fl.command, fl.t)
    t = np.arange(rest + fl.t.size) * TS
    x = np.concatenate([np.full(rest, fl.position[0]), fl.position])
    u = np.concatenate([np.full(rest, fl.command[0]), fl.command])
    m = np.concatenate([np.full(rest, xm[0]), xm])
    out = run_detector(make_detector(A, 'tuned', sample_period=TS), t, x, u, m)
    assert np.all(np.isfinite(out['residual']))
    flag = _first_flag(t, out['fault'])
    assert flag is not None and rest * TS + s.fault_time <= flag <= rest * TS + s.fault_time + 10


#: P12 of the battery (docs/results.md): an oil column 4 times softer than ours.
P12 = battery.PLANTS['P12']


def _regressor_fit_rms(scenario, plant, columns):
    """
    Return the RMS misfit of a least-squares fit on the tuned statistic's regressors.

    Of the noise-free x - x_M of ``scenario``'s nominal flight, from 3 s on, on ``columns``
    of the regressors (or all).
    """
    s = replace(scenario.with_fault(-1.0), noise_std=0.0, quantisation=0.0)
    fl = simulate_batch([s], A, PlantParameters(**plant))[0]
    xm = simulate_fault_model(A, fl.command, fl.t)
    det = make_detector(A, 'tuned', sample_period=s.sample_period)
    rows = []
    for tk, x, u, m in zip(fl.t, fl.true_position, fl.command, xm):
        det.update(float(tk), x, u, m)
        rows.append(det._stat._phi.copy())
    phi, y = np.array(rows), fl.true_position - xm
    keep = fl.t >= 3.0
    phi = phi[keep][:, columns] if columns is not None else phi[keep]
    beta, *_ = np.linalg.lstsq(phi, y[keep], rcond=None)
    return float(np.sqrt(np.mean((y[keep] - phi @ beta) ** 2)))


@pytest.mark.parametrize('condition, plant, gain', [
    (318, {}, 0.5),             # our plant, a 2.5 mm `mixed` eq. (6) flight: 3.5 -> 1.6 µm
    (177, P12, 0.8),            # an oil column 4 times softer, an 8 mm `roll`: 36.8 -> 28.0 µm
])
def test_the_compression_regressor_fits_the_full_plant_under_the_velocity_sign_load(
        condition, plant, gain):
    """
    The reduced signature model against the full plant (eqs. 1-6), noise-free, at 0.01 s.

    The eq. (6) load swings by 2K|x|^α at each reversal and the oil column gives way by that
    over its stiffness; the compression regressor takes most of the misfit it leaves.
    """
    s = paper_grid(sample_period=0.01)[condition]
    assert s.load_form == 'eq6'
    without = [j for j in range(N_REG + 1) if j != N_LOAD]
    assert _regressor_fit_rms(s, plant, None) < gain * _regressor_fit_rms(s, plant, without)


def _tuned_on_nominal_twin(scenario, plant=None):
    """Return a function that runs a new tuned detector on ``scenario``'s nominal flight."""
    s = scenario.with_fault(-1.0)
    fl = simulate_batch([s], A, plant)[0]
    xm = simulate_fault_model(A, fl.command, fl.t)

    def run():
        det = make_detector(A, 'tuned', sample_period=s.sample_period)
        return run_detector(det, fl.t, fl.position, fl.command, xm)
    return run


def _tuned_detection_delay(scenario):
    """Return a function that runs a new tuned detector on ``scenario`` (faulty): flag - t_f."""
    fl = simulate_batch([scenario], A)[0]
    xm = simulate_fault_model(A, fl.command, fl.t)

    def delay():
        det = make_detector(A, 'tuned', sample_period=scenario.sample_period)
        flag = _first_flag(fl.t, run_detector(det, fl.t, fl.position, fl.command, xm)['fault'])
        return flag - scenario.fault_time
    return delay


def _first_order_prior():
    """Return the coefficients' prior with the second-order load terms pinned to zero."""
    prior = tuned_statistic.PRIOR_STD.copy()
    prior[tuned_statistic.SECOND_ORDER:N_LOAD] = 1e-3
    return prior


def test_forces_that_cancel_are_predicted_with_the_error_of_their_ratio(monkeypatch):
    """
    Random seed 277, condition 286 (nominal, 0.01 s, a 9.3 mm `steps` hinge flight, F_0 8 kN).

    Fitted to first order in the load, in a 5.8 mm step at 35.6 s F_0's and the hinge moment's
    parts of the predicted signature cancelled to -109 µm where the flight had -15 µm at most;
    S reached 1.39 times the level and the rest after the step confirmed a false alarm. With
    the part they cancel as a prediction error, S stays below the level; without it, S crosses
    the level (unconfirmed: the misfit margin holds it), and without the misfit margin too the
    false alarm is back (0.83 and 1.29 times the level, the second-order terms pinned to zero by
    their prior). Those terms fit what biased the forces' ratio: with them S stays at 0.14
    times the level, with or without the cancellation error.
    """
    run = _tuned_on_nominal_twin(random_scenarios(300, seed=277)[286])

    def peak(out):
        return np.nanmax(out['residual'] / out['level'])
    out = run()
    assert not out['fault'].any()
    assert peak(out) < 0.5
    monkeypatch.setattr(tuned_statistic, 'CANCELLATION_ERROR', 0.0)
    assert peak(run()) < 0.5
    first_order = _first_order_prior()
    monkeypatch.setattr(tuned_statistic, 'PRIOR_STD', first_order)
    assert peak(run()) > 1.0
    monkeypatch.setattr(tuned_statistic, 'MISFIT_SIGMAS', 0.0)
    assert run()['fault'].any()
    monkeypatch.undo()
    monkeypatch.setattr(tuned_statistic, 'PRIOR_STD', first_order)
    assert peak(run()) < 1.0


def test_steps_beyond_the_seen_positions_are_tested_against_the_offset(monkeypatch):
    """
    Paper grid at 0.01 s, condition 3 (faulty, SNR 13.8; 2.5 mm `steps`, F_0 -13 kN, 3 kPa).

    After the fault the steps go 1.6 mm beyond the positions the reference had seen moving
    that way. Tested there against the load's position-independent part (F_0 and the
    constant) the flight is flagged 4.6 s after the fault; left out, 12.7 s after it.
    """
    delay = _tuned_detection_delay(paper_grid(sample_period=0.01)[3])
    assert 0.0 < delay() < 10.0
    monkeypatch.setattr(seen_region, 'OFFSET_MARGIN', SEEN_MARGIN)
    assert delay() > 10.0


def test_the_load_signature_to_second_order_fits_a_high_load_flight(monkeypatch):
    """
    Random seed 7, condition 224 (faulty, SNR 68; 8.9 mm hinge `steps` at 0.01 s, F_0 -12.9 kN).

    At this load the square of eq. (17)'s load term is not small: fitted to first order the
    reference misses the flight by 16-50 µm, and the misfit margin and σ_eff take most of the
    evidence. With the second-order cross terms the flight is flagged 5.1 s after its fault;
    with them pinned to zero by their prior, 11.0 s after it.
    """
    delay = _tuned_detection_delay(random_scenarios(300, seed=7)[224])
    assert 0.0 < delay() < 7.0
    monkeypatch.setattr(tuned_statistic, 'PRIOR_STD', _first_order_prior())
    assert delay() > 10.0


def test_a_slow_stroke_near_rest_is_tested(monkeypatch):
    """
    The 0.01 s paper grid's condition 144 (faulty, SNR 10; a 0.5 mm eq. (6) roll, F_0 13 kN).

    The roll's tracking error stays within the 0.05 mm near-rest band most of the time, yet
    the rod moves and F_0's signature is there: with the near-rest samples of a slow stroke
    tested the flight is flagged 3.7 s after its fault; left out by |e_M| alone, as before,
    15.3 s after it.
    """
    delay = _tuned_detection_delay(paper_grid(sample_period=0.01)[144])
    assert 0.0 < delay() < 5.0
    monkeypatch.setattr(tuned_statistic, 'STILL_COMMAND', np.inf)
    assert delay() > 10.0


def test_a_reference_that_misses_the_flight_predicts_no_finer_signature(monkeypatch):
    """
    P12's 0.01 s paper grid, condition 318 (nominal; a 2.5 mm `mixed` eq. (6) flight at 15 kPa).

    The reference's fit leaves about 16 µm RMS beyond the 20 µm noise (the plant's lags at
    a reversal, which the regressors lack); as a stroke slows before a reversal the flight's
    signature moves faster than the reference predicts. With the prediction shrunk by half
    that misfit S stays below the level; with the prediction margin alone (0.1 of its own
    standard deviation), the false alarm is back.
    """
    run = _tuned_on_nominal_twin(paper_grid(sample_period=0.01)[318], PlantParameters(**P12))
    out = run()
    assert not out['fault'].any()
    assert np.nanmax(out['residual'] / out['level']) < 1.0
    monkeypatch.setattr(tuned_statistic, 'MISFIT_SIGMAS', 0.0)
    assert run()['fault'].any()


#: Two nominal 0.01 s flights whose S stayed just above its level for longer than the
#: confirmation: a step's settling, then rest freezing S (random seed 41, condition 67, our
#: plant), and a misfit holding it there in motion (random seed 61, condition 247, on P10).
LONG_CROSSINGS = [
    (41, 67, {}),
    (61, 247, dict(servo_time_constant=2.5e-3, bulk_modulus=0.7e9, chamber_volume=8e-5,
                   leakage=8e-14, seal_friction=450.0, surface_mass=1000.0, rod_mass=25.0)),
]


def _confirmation_case(seed, condition, plant, monkeypatch):
    """
    Return a nominal flight's detector, outputs and longest crossing, before four terms.

    With every guard the flight stays below the level. The outputs are the statistic's as it
    was before the compression regressor, the cancelled forces' error and the misfit margin
    (all of 2026-12-22), and before the second-order load terms (pinned to zero by their
    prior), with which the flights of the confirmation's rules crossed the level.
    """
    s = random_scenarios(300, seed=seed)[condition].with_fault(-1.0)
    fl = simulate_batch([s], A, PlantParameters(**plant))[0]
    xm = simulate_fault_model(A, fl.command, fl.t)
    det = make_detector(A, 'tuned', sample_period=s.sample_period)
    out = run_detector(det, fl.t, fl.position, fl.command, xm)
    assert np.nanmax(out['residual'] / out['level']) < 1.0
    monkeypatch.setattr(tuned_statistic, 'COMPLIANCE_MAX_PERIOD', 0.0)
    monkeypatch.setattr(tuned_statistic, 'CANCELLATION_ERROR', 0.0)
    monkeypatch.setattr(tuned_statistic, 'MISFIT_SIGMAS', 0.0)
    monkeypatch.setattr(tuned_statistic, 'PREDICTION_SIGMAS', 0.5)
    monkeypatch.setattr(tuned_statistic, 'PRIOR_STD', _first_order_prior())
    det = make_detector(A, 'tuned', sample_period=s.sample_period)
    out = run_detector(det, fl.t, fl.position, fl.command, xm)
    above = (out['residual'] > out['level']) & (out['state'] != IDLE)
    runs = np.diff(np.concatenate([[0], above.astype(int), [0]]))
    starts, ends = np.flatnonzero(runs > 0), np.flatnonzero(runs < 0)
    k = np.argmax(ends - starts)
    assert (ends[k] - starts[k]) * s.sample_period > det.confirmation_time   # time alone
    return det, out, slice(starts[k], ends[k])


@pytest.mark.parametrize('seed, condition, plant', LONG_CROSSINGS)
def test_time_above_the_level_alone_does_not_confirm(seed, condition, plant, monkeypatch):
    """Both false-alarmed without the margin; S never reached 1.25 times the level."""
    det, out, crossing = _confirmation_case(seed, condition, plant, monkeypatch)
    assert det._stat.confirmation_margin == 1.25
    above = (out['residual'] > out['level']) & (out['state'] != IDLE)
    assert np.all(out['residual'][above] < 1.25 * out['level'][above])
    assert not out['fault'].any()


def test_rest_below_the_margin_does_not_count_towards_the_confirmation(monkeypatch):
    """
    Random seed 137, condition 260 (nominal, 0.01 s): S held above the level through a rest.

    The held time and then three samples at the margin confirmed it (a false alarm) while
    rest counted towards the confirmation; a sample the test leaves out counts only with S
    at the margin.
    """
    det, out, crossing = _confirmation_case(137, 260, {}, monkeypatch)
    margin = det._stat.confirmation_margin
    assert np.any(out['residual'][crossing] >= margin * out['level'][crossing])  # the margin
    assert not out['fault'].any()


def test_a_disconnection_being_detected_is_held_out_of_the_reference():
    """
    Paper grid at 0.1 s, condition 156 (SNR 6.2): held back, detected within 10 s (5.7 s).

    While the reference absorbed the disconnected flight it took 29.7 s. Blocks recorded
    before the fault join it until 3 s after (the reference delay); none recorded after it
    joins before the flag.
    """
    s = paper_grid(sample_period=TS)[156]
    fl = simulate_batch([s], A)[0]
    xm = simulate_fault_model(A, fl.command, fl.t)
    det = make_detector(A, 'tuned', sample_period=TS)
    data = []                                    # the reference's weighted sample count
    for tk, x, u, m in zip(fl.t, fl.position, fl.command, xm):
        out = det.update(float(tk), x, u, m)
        data.append(float(det._stat._ref[3]))
        if out.fault:
            break
    assert s.fault_time < tk <= s.fault_time + 10.0
    # Nothing recorded after the fault joined the reference before the flag.
    joined = np.asarray(data)[fl.t[:len(data)] >= s.fault_time + 3.5]
    assert joined.size > 10 and np.all(joined == joined[0])


def test_a_falling_load_is_followed_and_a_constant_one_is_not():
    """
    Random seed 7, condition 224 (nominal, 0.01 s, F_0 = -12.9 kN), the load falling 1 %/s.

    At ρ = 0 the reference predicted the load of the flight's first half and false-alarmed
    at 40.0 s; it now learns a fall near the true one (d ln F / dt = -1.5 %/s at 35 s). The
    same flight at a constant load learns at most the grid's smallest fall (model error).
    """
    s = random_scenarios(300, seed=7)[224].with_fault(-1.0)
    for load_rate in (-0.01, 0.0):
        fl = simulate_batch([s], A, PlantParameters(load_rate=load_rate))[0]
        xm = simulate_fault_model(A, fl.command, fl.t)
        det = make_detector(A, 'tuned', sample_period=s.sample_period)
        rates = []
        for tk, x, u, m in zip(fl.t, fl.position, fl.command, xm):
            assert not det.update(float(tk), x, u, m).fault
            rates.append(float(det._stat._rate))
        rates = np.asarray(rates)
        if load_rate:
            assert -0.02 <= rates[fl.t >= 40.0][0] <= -0.01
        else:
            assert rates[fl.t >= 40.0][0] == 0.0 and np.all(rates >= RATE_GRID[-2])


def test_one_block_does_not_make_a_load_trend():
    """
    Random seed 151, condition 132 (a 9.6 mm `ramps` flight at 0.01 s, SNR 21), a constant load.

    One block recorded 12 s before the fault saved 28 at a fall of 2 %/s. Chosen on that
    block alone, the rate came into use 0.8 s after the fault and took the detection from
    2.3 s to 13.4 s; without its best block the saving is below the gate, and no rate is learnt.
    """
    s = random_scenarios(300, seed=151)[132]
    fl = simulate_batch([s], A)[0]
    xm = simulate_fault_model(A, fl.command, fl.t)
    det = make_detector(A, 'tuned', sample_period=s.sample_period)
    for tk, x, u, m in zip(fl.t, fl.position, fl.command, xm):
        out = det.update(float(tk), x, u, m)
        assert det._stat._rate == 0.0
        if out.fault:
            break
    assert s.fault_time < tk <= s.fault_time + 10.0


def test_a_learnt_fall_stays_while_the_load_goes_on_falling():
    """
    Random seed 163, condition 121 (nominal, 0.01 s), the load falling 1 %/s.

    A fall learnt on two blocks must not give way to ρ = 0 as their saving ages: counted
    from ρ = 0, it did, and S stayed above the level for 6.8 s (1.40 times it at most).
    """
    s = random_scenarios(300, seed=163)[121].with_fault(-1.0)
    fl = simulate_batch([s], A, PlantParameters(load_rate=-0.01))[0]
    xm = simulate_fault_model(A, fl.command, fl.t)
    det = make_detector(A, 'tuned', sample_period=s.sample_period)
    rates, ratio = [], []
    for tk, x, u, m in zip(fl.t, fl.position, fl.command, xm):
        out = det.update(float(tk), x, u, m)
        rates.append(float(det._stat._rate))
        ratio.append(out.residual / out.level)
    rates = np.asarray(rates)
    learnt = np.flatnonzero(rates < 0.0)
    assert learnt.size and np.all(rates[learnt[0]:] < 0.0)
    assert np.nanmax(ratio) < 1.0


def test_seen_region_is_per_direction_widened_and_ignores_slow_samples():
    """Positions seen moving up do not count for moving down; the margins; slow: always in."""
    region = SeenRegion((), blocks=2)
    xbar = np.array([1e-3, 2e-3, 3e-3, 2e-3])
    v = np.array([5e-3, 5e-3, 5e-3, 1e-4])                 # up, up, up, slow
    region.add(block_range(np.ones(4, dtype=bool), xbar, v))
    edge = 3e-3 + SEEN_MARGIN * 2e-3                        # the range's length is 2 mm
    assert region.contains(edge - 1e-4, 5e-3) and not region.contains(edge + 1e-4, 5e-3)
    wide = 3e-3 + OFFSET_MARGIN * 2e-3                      # tested against the offset alone
    assert region.contains(wide - 1e-4, 5e-3, offset=True)
    assert not region.contains(wide + 1e-4, 5e-3, offset=True)
    assert not region.contains(2e-3, -5e-3)                # never seen moving down
    assert not region.contains(2e-3, -5e-3, offset=True)
    assert region.contains(9e-3, 1e-4) and region.contains(9e-3, -1e-4)   # slow
    region.add(block_range(np.ones(1, dtype=bool), np.array([-1e-3]), np.array([-5e-3])))
    assert region.contains(-1e-3, -5e-3) and region.contains(2e-3, 5e-3)
    region.add(block_range(np.zeros(1, dtype=bool), np.zeros(1), np.zeros(1)))
    assert not region.contains(2e-3, 5e-3)                 # the up block has dropped out


def test_seen_region_bounds_the_speed_each_way():
    """Up to the fastest speed seen that way, widened by the speed interval's length."""
    region = SeenRegion((), blocks=2)
    region.add(block_range(np.ones(2, dtype=bool), np.array([1e-3, 3e-3]),
                           np.array([5e-3, -2e-3])))
    assert region.contains(1e-3, 8.9e-3) and not region.contains(1e-3, 9.1e-3)   # 2·5 - 1
    assert region.contains(3e-3, -2.9e-3) and not region.contains(3e-3, -3.1e-3)  # 2·2 - 1


def test_the_seen_region_forgets_with_the_reference():
    """
    An 8 mm roll, then 2 mm rolls: the seen region shrinks once the big one is forgotten.

    With a 10 s reference memory a block counts for 30 s (3 memories) after it
    has joined the reference (4 s delay): 60 s after the big roll ended, the
    positions seen moving up are those of the small rolls, widened by 10 %.
    """
    t = np.arange(0.0, 120.0, TS)
    u = np.where(t < 20.0, 8e-3, 2e-3) * np.sin(2 * np.pi * 0.3 * t)
    xm = simulate_fault_model(A, u, t)
    det = make_detector(A, 'tuned', sample_period=TS, reference_memory=10.0)
    bounds = []
    for k in range(t.size):
        det.update(float(t[k]), float(xm[k]), float(u[k]), float(xm[k]))
        if k in (int(30.0 / TS), t.size - 1):
            bounds.append(det._stat._seen.bounds[:2])       # moving up: (lo, hi)
    (lo_big, hi_big), (lo_small, hi_small) = bounds
    assert hi_big > 7e-3 and lo_big < -7e-3
    assert 1.5e-3 < hi_small < 2.5e-3 and -2.5e-3 < lo_small < -1.5e-3


@pytest.mark.parametrize('ts', [0.5, 1.0])
def test_slow_sampling_gives_finite_statistics(ts):
    """Blocks of one or two samples: the noise estimate and the CUSUM stay finite."""
    n = int(round(240.0 / ts))
    t = np.arange(n) * ts
    u = 3e-3 * np.sin(2 * np.pi * t / 20.0)
    xm = simulate_fault_model(A, u, t)
    x = xm + 30e-6 * np.random.default_rng(2).standard_normal(n)
    out = run_detector(make_detector(A, 'tuned', sample_period=ts), t, x, u, xm)
    assert np.all(np.isfinite(out['residual'])) and not out['fault'].any()


def test_run_detector_refuses_inputs_of_different_lengths(flights):
    f, xm = flights
    with pytest.raises(ValueError):
        run_detector(make_detector(A, 'tuned'), f.t, f.position[0][:-1], f.command[0], xm[0])


@pytest.mark.parametrize('ts, built_in', [(0.1, 0.0), (0.01, 5e-5), (0.02, 5e-5)])
def test_tracking_threshold_built_in_per_sample_period(ts, built_in):
    for given, expected in ((-1.0, built_in), (3e-4, 3e-4), (0.0, 0.0)):
        det = make_detector(A, 'tuned', sample_period=ts, tracking_threshold=given)
        det.update(0.0, 0.0, 0.0, 0.0)
        assert det._stat.tracking_threshold == expected


@pytest.mark.parametrize('preset, ts, built_in', [
    ('tuned', 0.1, 0.3), ('tuned', 0.01, 0.5), ('tuned', 0.02, 0.5),
    ('paper', 0.01, 0.3), ('residual', 0.01, 0.3)])
def test_confirmation_time_built_in_per_preset_and_sample_period(preset, ts, built_in):
    for given, expected in ((-1.0, built_in), (0.2, 0.2), (0.0, 0.0)):
        det = make_detector(A, preset, sample_period=ts, confirmation_time=given)
        det.update(0.0, 0.0, 0.0, 0.0)
        assert det.confirmation_time == expected
        assert det._n_confirm == max(1, round(expected / ts))


@pytest.mark.parametrize('ts, built_in', [(0.1, 1.0), (0.01, 1.25), (0.02, 1.25)])
def test_confirmation_margin_built_in_per_sample_period(ts, built_in):
    for given, expected in ((-1.0, built_in), (2.0, 2.0), (0.0, 0.0)):
        det = make_detector(A, 'tuned', sample_period=ts, confirmation_margin=given)
        det.update(0.0, 0.0, 0.0, 0.0)
        assert det._stat.confirmation_margin == expected


def test_air_data_at_a_constant_dynamic_pressure_changes_no_decision(flights):
    """With q constant, the load scaled by q gives the fit without air data (to rounding)."""
    f, xm = flights
    rows = [0, 1, 2, 3, 4]
    plain = run_detector(make_detector(A, 'tuned', sample_period=TS), f.t, f.position[rows],
                         f.command[rows], xm[rows])
    air = run_detector(make_detector(A, 'tuned', sample_period=TS, use_dynamic_pressure=True),
                       f.t, f.position[rows], f.command[rows], xm[rows],
                       f.dynamic_pressure[rows])
    np.testing.assert_array_equal(air['fault'], plain['fault'])
    assert plain['fault'][0].any()
    np.testing.assert_allclose(air['residual'], plain['residual'], rtol=1e-6, atol=1e-6)


def test_air_data_is_needed_with_use_dynamic_pressure_and_checked():
    det = make_detector(A, 'tuned', sample_period=TS, use_dynamic_pressure=True)
    with pytest.raises(ValueError, match='dynamic pressure'):
        det.update(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='at least 0 Pa'):
        det.update(0.0, 0.0, 0.0, 0.0, -1.0)
    for bad in (float('nan'), float('inf')):
        with pytest.raises(ValueError, match='finite and at least 0 Pa'):
            det.update(0.0, 0.0, 0.0, 0.0, bad)
    # Without the switch the air data is ignored, even a bad one; the other presets take none.
    t = np.arange(50) * TS
    u = 1e-3 * np.sin(t)
    x = u + 1e-5 * np.cos(3.0 * t)
    for preset, switch, q in (('tuned', False, -1.0), ('paper', True, 1e4)):
        given = run_detector(make_detector(A, preset, sample_period=TS,
                                           use_dynamic_pressure=switch), t, x, u, u,
                             np.full(50, q))
        plain = run_detector(make_detector(A, preset, sample_period=TS), t, x, u, u)
        for name in ('residual', 'fault', 'state'):
            np.testing.assert_array_equal(given[name], plain[name])


def test_air_data_removes_the_false_alarm_of_a_falling_load():
    """
    Random seed 7, condition 99, the load falling 1.5 %/s (to 10 % of it at 60 s).

    With the load's rate learnt from the rod, a false alarm at 38.3 s (docs/results.md);
    with the dynamic pressure measured, none.
    """
    s = random_scenarios(300, seed=7)[99]
    batch = [s, s.with_fault(-1.0)]
    fl = simulate_batch(batch, A, PlantParameters(load_rate=-0.015))
    xm = simulate_fault_model(A, fl.command, fl.t)
    assert fl.dynamic_pressure[0, -1] < 0.15 * fl.dynamic_pressure[0, 0]
    ends = np.array([sc.fault_time if sc.faulty else np.inf for sc in batch])
    before = fl.t[None, :] < ends[:, None]
    learnt = run_detector(make_detector(A, 'tuned', sample_period=s.sample_period), fl.t,
                          fl.position, fl.command, xm)
    air = run_detector(make_detector(A, 'tuned', sample_period=s.sample_period,
                                     use_dynamic_pressure=True),
                       fl.t, fl.position, fl.command, xm, fl.dynamic_pressure)
    assert (learnt['fault'] & before).any()
    assert not (air['fault'] & before).any()
    assert air['fault'][0].any()                            # the faulty flight is flagged
