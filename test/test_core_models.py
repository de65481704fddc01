"""
The models against each other and against the physics.

* eq. (17) against the full plant (eqs. 1-6) in a constant-rate ramp under a load;
* the Fault Model (eq. 18) against the unloaded full plant, and its exact step
  against a fine RK4 reference where K·Δt = 1.5;
* the streaming Fault Model against the batch one;
* the full plant's step-size convergence and its disconnection;
* the monitored sensor's calibration errors.

Full-plant runs are batched (one simulation serves several tests) since the
cost is per sub-step, nearly independent of the batch size.
"""
from __future__ import annotations

from dataclasses import astuple

import numpy as np
import pytest

from hydrofdi_ros.aero_load import STIFFNESS_PER_DYNAMIC_PRESSURE as K_PER_Q
from hydrofdi_ros.aero_load import AeroLoad
from hydrofdi_ros.command_stamps import (CONFIRM, HOLD, RESTART, RESUME, SKIP, TAKE,
                                         CommandStamps, Verdict)
from hydrofdi_ros.fault_model import FaultModel, simulate_fault_model, step_error
from hydrofdi_ros.manoeuvres import command_profile
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.plant import PlantParameters, _Plant, simulate_plant
from hydrofdi_ros.reduced_model import control_input, rod_velocity
from hydrofdi_ros.scenario import Scenario, simulate

A = ActuatorParameters()
#: The smallest sensor noise of the flight-condition grid, m.
SMALLEST_NOISE = 20e-6


def _load(rows):
    """Build an AeroLoad from rows (dynamic pressure Pa, F_0 N, eq6 form?)."""
    return AeroLoad(stiffness=np.array([q * K_PER_Q for q, _, _ in rows]),
                    offset=np.array([f0 for _, f0, _ in rows], dtype=float),
                    exponent=np.ones(len(rows)),
                    velocity_sign=np.array([eq6 for _, _, eq6 in rows]))


# --- eq. (17) against the full plant ---------------------------------------------------------

def test_eq17_matches_full_plant_quasi_steady_ramp_velocity():
    """
    In a constant-rate ramp the plant's speed equals eq. (17) at the plant's own input i.

    The command is held over each sample (zero-order hold), so the input the
    rod sees over [t_k, t_k+1) is K_p (u_k - x(t)), on average K_p (u_k - (x_k + x_k+1)/2).
    Measured: eq. (17) within 0.5 % of the plant's speed (the rest is the
    servo-valve lag on the staircase input); the load-free formula would be
    off by 12-18 % with |F_0| = 13 kN, so the 2 % tolerance separates them.
    """
    ts, n, rate = 0.01, 120, 0.02
    t = np.arange(n) * ts
    cases = [(s, f0) for s in (1.0, -1.0) for f0 in (0.0, 13e3, -13e3)]
    u = np.stack([s * np.clip(rate * (t - 0.1), 0.0, None) for s, _ in cases])
    load = _load([(0.0, f0, False) for _, f0 in cases])
    x = simulate_plant(A, PlantParameters(), load, u, ts, max_step=5e-4).position
    k = slice(80, 110)  # 0.7 s after the start of the ramp: transients (1/K = 67 ms) gone
    v_plant = np.mean((x[:, 81:111] - x[:, k]) / ts, axis=1)
    e = np.mean(u[:, k] - 0.5 * (x[:, k] + x[:, 81:111]), axis=1)
    for j, (s, f0) in enumerate(cases):
        assert v_plant[j] == pytest.approx(s * rate, rel=0.005)
        v17 = float(rod_velocity(A, control_input(A, e[j]), f0))
        assert v17 == pytest.approx(v_plant[j], rel=0.02), (s, f0, v17, v_plant[j])
        if f0 != 0.0:
            v_no_load = float(rod_velocity(A, control_input(A, e[j]), 0.0))
            assert abs(v_no_load / v_plant[j] - 1.0) > 0.1, 'the load must matter here'
    # Symmetry of the symmetric valve: (+motion, +F_0) mirrors (-motion, -F_0).
    assert e[1] == pytest.approx(-e[5], rel=1e-6)
    assert e[2] == pytest.approx(-e[4], rel=1e-6)


# --- One batched full-plant run at 0.1 s, two step sizes -------------------------------------

T_F = 8.0
#: (manoeuvre, amplitude, (q, F_0, eq6), fault time)
ROWS = [
    ('ramps', 4e-3, (0.0, 0.0, False), np.inf),    # 0 slow, unloaded
    ('calm', 4e-3, (0.0, 0.0, False), np.inf),     # 1 slow, unloaded
    ('roll', 6e-3, (12e3, 13e3, False), T_F),      # 2 hinge load, disconnection at T_F
    ('roll', 6e-3, (0.0, 0.0, False), 0.0),        # 3 twin of 2: disconnected from the start
    ('steps', 6e-3, (15e3, -13e3, False), T_F),    # 4 hinge load, disconnection at T_F
    ('steps', 6e-3, (0.0, 0.0, False), 0.0),       # 5 twin of 4
    ('roll', 6e-3, (12e3, 13e3, True), T_F),       # 6 eq. (6) load, disconnection
    ('steps', 6e-3, (15e3, -13e3, True), T_F),     # 7 eq. (6) load, disconnection
]


@pytest.fixture(scope='module')
def plant_runs():
    ts, dur = 0.1, 16.0
    t = np.arange(int(round(dur / ts))) * ts
    u = np.stack([command_profile(m, t, amp, 1e-3, np.random.default_rng(7))
                  for m, amp, _, _ in ROWS])
    load = _load([r[2] for r in ROWS])
    fault = np.array([r[3] for r in ROWS])
    runs = {h: simulate_plant(A, PlantParameters(), load, u, ts, fault_time=fault, max_step=h)
            for h in (2e-3, 1e-3)}
    return t, u, runs


def test_fault_model_tracks_unloaded_plant_at_0p1s(plant_runs):
    """
    x_M follows the unloaded plant within 10 µm in slow manoeuvres (0.1 s sampling).

    Measured 5.8-6.5 µm max (ramps, 8 mm/s) and 1.4-2.6 µm (calm), RMS <= 1.1 µm.
    What the Fault Model omits is the servo-valve lag (T_S = 2 ms) and the oil
    compliance with the 810 kg moving mass: after each change of commanded
    speed Δv the plant lags by about Δv·T_S (8 mm/s · 2 ms = 16 µm at most).
    10 µm is half the smallest sensor noise. This is at the campaign step (2 ms)
    and 1 ms; with 100 N Coulomb friction a 0.125 ms plant is still within 8.2 µm
    of x_M, but the frictionless default plant is not (45 µm, its unstable
    hydraulic mode: test_plant_hydraulic_mode_is_stable_at_rest).
    """
    t, u, runs = plant_runs
    xm = simulate_fault_model(A, u[:2], t)
    for h, run in runs.items():
        d = run.position[:2] - xm
        assert np.max(np.abs(d)) < 10e-6, (h, np.max(np.abs(d), axis=1))
        rms = np.sqrt(np.mean(d ** 2, axis=1))
        assert np.max(rms) < 2e-6, (h, rms)
    # The slow manoeuvres do move the rod: millimetres, i.e. >100x the tolerance.
    assert np.ptp(u[:2], axis=1).min() > 1e-3


def test_fault_model_tracks_unloaded_plant_at_0p01s():
    """Same at 0.01 s: measured 5.5 µm (ramps) and 4.7 µm (calm) max; tolerance 10 µm."""
    ts, dur = 0.01, 8.0
    t = np.arange(int(round(dur / ts))) * ts
    u = np.stack([command_profile(m, t, 4e-3, 1e-3, np.random.default_rng(3))
                  for m in ('ramps', 'calm')])
    load = _load([(0.0, 0.0, False)] * 2)
    x = simulate_plant(A, PlantParameters(), load, u, ts, max_step=2e-3).position
    d = x - simulate_fault_model(A, u, t)
    assert np.max(np.abs(d)) < 10e-6, np.max(np.abs(d), axis=1)
    assert np.max(np.sqrt(np.mean(d ** 2, axis=1))) < 2e-6


def test_disconnection_removes_the_load(plant_runs):
    """After t_f a loaded run converges to the run disconnected from the start (same command)."""
    t, _, runs = plant_runs
    run = runs[2e-3]
    for faulty, twin in ((2, 3), (4, 5)):
        d = np.abs(run.position[faulty] - run.position[twin])
        assert d[t < T_F].max() > 50e-6, 'the load must move the rod before t_f'
        # Measured: 5e-12 m 1 s after t_f, below 1e-17 m after 2 s (the loop contracts at K).
        assert d[t >= T_F + 1.0].max() < 1e-9, d[t >= T_F + 1.0].max()
        assert not run.disconnected[faulty][t < T_F].any()
        assert run.disconnected[faulty][t >= T_F].all()
    assert run.disconnected[3].all() and not run.disconnected[0].any()


def test_a_load_rate_scales_the_load_over_the_flight():
    """With load_rate = -1/20 s the load is gone at 20 s: the rod then moves as if unloaded."""
    ts, n = 0.01, 3000
    t = np.arange(n) * ts
    u = command_profile('roll', t, 6e-3, 0.0, np.random.default_rng(4))[None].repeat(2, 0)
    load = _load([(12e3, 8e3, False), (0.0, 0.0, False)])
    steady = simulate_plant(A, PlantParameters(), load, u, ts)
    fading = simulate_plant(A, PlantParameters(load_rate=-1.0 / 20.0), load, u, ts)
    unloaded = steady.position[1]
    # The same rod at the start, the load's signature at full size; none left after 20 s
    # (the loop contracts the difference at K within a second).
    assert np.abs(fading.position[0] - steady.position[0])[t < 0.5].max() < 2e-6
    assert np.abs(steady.position[0] - unloaded)[t > 21.0].max() > 50e-6
    assert np.abs(fading.position[0] - unloaded)[t > 21.0].max() < 1e-9


def test_plant_step_halving_converges_with_hinge_load_and_disconnection(plant_runs):
    """
    Halving max_step (2 ms -> 1 ms) moves the samples by < 2 µm, a tenth of the smallest noise.

    Measured: 0.17-0.35 µm unloaded, 0.57 µm (roll, hinge, fault inside the run),
    1.5 µm (steps, hinge, fault inside the run).

    Caveat (bench/plant_accuracy.py): halving from 2 ms is not in the asymptotic
    regime (servo 1/T_S = 500 1/s and the 463 rad/s hydraulic mode are not
    resolved, h·λ ~ 1), so it understates the discretisation error: against a
    0.125 ms run the plant is 4-9 µm away.
    """
    _, _, runs = plant_runs
    d = np.max(np.abs(runs[2e-3].position[:6] - runs[1e-3].position[:6]), axis=1)
    assert np.all(d < SMALLEST_NOISE / 10), d


def test_plant_step_halving_converges_with_eq6_load(plant_runs):
    """
    The same with the eq. (6) load: < 2.5 µm (an eighth of the smallest noise).

    Measured 0.57 µm (roll) and 2.3 µm (steps, 15 kPa, F_0 = -13 kN, load
    reversing with the velocity over ±2 mm/s). A sharper velocity sign
    (0.1 mm/s) acted as a 20 kN Coulomb friction and moved the samples by
    7.6-29 µm.
    """
    _, _, runs = plant_runs
    d = np.max(np.abs(runs[2e-3].position[6:] - runs[1e-3].position[6:]), axis=1)
    assert np.all(d < SMALLEST_NOISE / 8), d


def test_plant_hydraulic_mode_is_stable_at_rest():
    """
    The linearisation of the unloaded plant at rest has no growing mode.

    Without any friction the hydraulic mode in the position loop grows
    (+3.96 ± 463j 1/s, found by this test); the rod seals' Coulomb friction
    (PlantParameters.seal_friction) damps it.
    """
    load = _load([(0.0, 0.0, False)])
    sys = _Plant(A, PlantParameters(), load, 1)
    z = sys.initial_state(np.array([0.0]))
    eig = np.linalg.eigvals(sys.jacobian_matrix(z, np.array([0.0]))[0])
    assert np.all(eig.real < 0.0), eig


# --- Fault Model: exact step, streaming == batch ---------------------------------------------

def _v(e):
    return rod_velocity(A, control_input(A, e))


def _rk4_reference(u: np.ndarray, t: np.ndarray, n_sub: int) -> np.ndarray:
    """eq. (18) with the command held over each sample, by fine-step RK4 (batch rows)."""
    x = np.empty_like(u)
    x[:, 0] = u[:, 0]
    for k in range(1, t.size):
        h = (t[k] - t[k - 1]) / n_sub
        xx, uk = x[:, k - 1].copy(), u[:, k - 1]
        for _ in range(n_sub):
            k1 = _v(uk - xx)
            k2 = _v(uk - xx - 0.5 * h * k1)
            k3 = _v(uk - xx - 0.5 * h * k2)
            k4 = _v(uk - xx - h * k3)
            xx = xx + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[:, k] = xx
    return x


def test_exact_step_is_accurate_where_k_dt_is_1p5():
    """
    At 0.1 s (K·Δt = 1.5) the exact step matches RK4 at 0.5 ms; explicit Euler does not.

    Measured: single steps within 7e-4 of the step size (4 µm on 5.9 mm, just
    below saturation, where K varies most); trajectories within 2.7 µm over
    steps/roll/mixed of 8 mm; Euler's error is 0.6-2.8 mm (it overshoots: 1 - 1.5 = -0.5).
    """
    assert A.loop_gain * 0.1 == pytest.approx(1.5)
    # Single steps from rest at x = 0 towards a command e0 (the error decays from e0).
    e0 = np.array([1e-3, 3e-3, 5.9e-3, 1e-2, -2e-2, -4e-3])
    exact = e0 - step_error(A, e0, 0.1)
    xr, h = np.zeros_like(e0), 0.1 / 2000
    for _ in range(2000):
        k1 = _v(e0 - xr)
        k2 = _v(e0 - xr - 0.5 * h * k1)
        k3 = _v(e0 - xr - 0.5 * h * k2)
        k4 = _v(e0 - xr - h * k3)
        xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.all(np.abs(exact - xr) <= 1e-3 * np.abs(e0)), (exact - xr) / e0
    # Whole trajectories, command changing every sample.
    t = np.arange(100) * 0.1
    u = np.stack([command_profile(m, t, 8e-3, 0.0, np.random.default_rng(1))
                  for m in ('steps', 'roll', 'mixed')])
    ref = _rk4_reference(u, t, n_sub=200)
    xm = simulate_fault_model(A, u, t)
    euler = np.empty_like(u)
    euler[:, 0] = u[:, 0]
    for k in range(1, t.size):
        euler[:, k] = euler[:, k - 1] + 0.1 * _v(u[:, k - 1] - euler[:, k - 1])
    err = np.max(np.abs(xm - ref), axis=1)
    err_euler = np.max(np.abs(euler - ref), axis=1)
    assert np.all(err < 5e-6), err
    assert np.all(err_euler > 0.5e-3) and np.all(err_euler > 100 * err), (err, err_euler)


def test_a_stray_command_stamp_is_held_and_two_in_a_row_restart_the_model():
    """The Fault Model's stamp rule: skip, hold a jump back, restart on a second, undo."""
    rule = CommandStamps()
    second = 1_000_000_000
    kept = iter(range(100))             # what the caller keeps at each restart, in turn

    def take(stamp, payload=None):
        return rule.take(stamp, stamp if payload is None else payload, lambda: next(kept))

    verdicts = [astuple(take(stamp))[:2] for stamp in (
        0, 10 * second, 10 * second, 19 * second // 2,  # on, a repeat, back within 1 s
        0,                                           # a stray from long before: held
        11 * second,                                 # the stream goes on: the stray forgotten
        5 * second, 5 * second,                      # held, the same stamp again: held again
        6 * second, 7 * second)]                     # follows it: a new stream, maybe
    assert verdicts == [(TAKE, [0]), (TAKE, [10 * second]), (SKIP, []), (SKIP, []),
                        (HOLD, []), (TAKE, [11 * second]), (HOLD, []), (HOLD, []),
                        (RESTART, [5 * second, 6 * second]), (TAKE, [7 * second])]
    assert rule.depth == 1 and rule.oldest_kept == 0
    # The old stream goes on (old messages sent again, twice): the restart is undone, and
    # what was kept at it comes back.
    assert take(12 * second, 'a') == Verdict(RESUME, ['a'], 0) and rule.oldest_kept is None
    # A bag replayed again: restarted, confirmed once it passes the old stream's end.
    assert [take(k * second).kind for k in range(13)] == [HOLD, RESTART, *[TAKE] * 11]
    assert rule.depth == 1 and rule.oldest_kept == 1
    assert take(12 * second + 1, 'b') == Verdict(CONFIRM, ['b'], 1) and rule.depth == 0
    assert rule.last == 12 * second + 1
    # Restarts within a restart stack up; a command resumes the latest stream it follows:
    # the replay, after two old commands within it (depth 1) ...
    rule, kept = CommandStamps(), iter(range(100))
    for stamp in (100, 110, 50, 51, 52, 53):            # a stream, then a replay from 50 s
        take(stamp * second)
    assert rule.depth == 1
    assert [take(stamp * second).kind for stamp in (45, 46)] == [HOLD, RESTART]
    assert rule.depth == 2
    assert take(54 * second) == Verdict(RESUME, [54 * second], 1) and rule.depth == 1
    # ... or the first stream, after two pairs of old commands (depth 0).
    assert [take(stamp * second).kind for stamp in (40, 41)] == [HOLD, RESTART]
    assert take(111 * second) == Verdict(RESUME, [111 * second], 0) and rule.depth == 0
    # A burst of old commands ending within a second of the old stream's end, then the old
    # stream: a jump of more than two of its spacings past the burst, so resumed.
    rule, ms = CommandStamps(), 10_000_000
    for k in range(1001):
        take(k * ms)
    assert [take(k * ms).kind for k in (899, 900, 901)] == [HOLD, RESTART, TAKE]
    assert take(1001 * ms).kind == RESUME


def test_streaming_fault_model_equals_batch_sample_for_sample():
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.005, 0.15, 400))
    t[57] = t[56]  # a repeated stamp: the model holds
    u = np.stack([command_profile(m, np.arange(400) * 0.05, 6e-3, 1e-3, rng)
                  for m in ('steps', 'mixed', 'roll')])
    batch = simulate_fault_model(A, u, t)
    for j in range(u.shape[0]):
        fm = FaultModel(A)
        assert fm.position is None
        stream = np.array([fm.update(float(u[j, k]), float(t[k])) for k in range(t.size)])
        np.testing.assert_allclose(stream, batch[j], rtol=0, atol=1e-15)
        assert stream[0] == u[j, 0] and stream[57] == stream[56]
        # Reset restarts at the next command.
        fm.reset()
        assert fm.update(0.003, 100.0) == 0.003
    # Initial position given.
    xb = simulate_fault_model(A, u[:1], t, initial_position=-2e-3)
    fm = FaultModel(A, initial_position=-2e-3)
    stream = np.array([fm.update(float(u[0, k]), float(t[k])) for k in range(t.size)])
    np.testing.assert_allclose(stream, xb[0], rtol=0, atol=1e-15)
    assert stream[0] == -2e-3


def test_the_monitored_sensor_reads_its_scale_and_bias():
    """The sensor reads (1 + sensor_scale)·x + sensor_bias plus its noise; the loop does not."""
    scenario = Scenario(manoeuvre='mixed', amplitude=8e-3, sample_period=0.01, duration=30.0)
    exact = simulate(scenario, A)
    off = simulate(scenario, A, PlantParameters(sensor_scale=0.02, sensor_bias=1e-4))
    np.testing.assert_array_equal(off.true_position, exact.true_position)
    slope, offset = np.polyfit(off.true_position, off.position - off.true_position, 1)
    assert slope == pytest.approx(0.02, abs=1e-3)
    assert offset == pytest.approx(1e-4, abs=2e-6)
