"""
The tuned statistic over long flights: no false alarm, CUSUM far from the threshold.

No full-plant simulation: (a) the 'plant' is the Fault Model itself plus sensor
noise (no load at all), (b) the reduced model of eq. (17) with a hinge load,
integrated here by RK4 with small sub-steps (pure-Python scalar, so 1 h of
flight costs about a second).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from hydrofdi_ros.aero_load import STIFFNESS_PER_DYNAMIC_PRESSURE
from hydrofdi_ros.detector import make_detector, run_detector
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.manoeuvres import command_profile
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.reduced_model import control_input, rod_velocity

A = ActuatorParameters()


def _report(label, det, out):
    peak = float(np.max(out['residual']))
    print(f'{label}: threshold {det.threshold:.3g}, max CUSUM {peak:.3g}'
          f' ({peak / det.threshold:.3f} of it), flags {bool(out["fault"].any())},'
          f' monitoring {np.mean(out["state"] == 2):.0%} of the samples')
    return peak


@pytest.mark.parametrize('ts, duration', [(0.1, 7200.0), (0.01, 1200.0)])
def test_tuned_pure_noise_no_load_never_flags(ts, duration):
    """
    Check x = x_M + n over 2 h at 0.1 s and 20 min at 0.01 s: never a flag, CUSUM < 5 % of h.

    Measured: the CUSUM stays at 0 (without a load the reference is never
    significant, so the test is never armed); ~80 % of the samples are monitored.
    """
    t = np.arange(int(round(duration / ts))) * ts
    rng = np.random.default_rng(5)
    u = command_profile('mixed', t, 4e-3, 0.0, rng)
    xm = simulate_fault_model(A, u, t)
    x = xm + 20e-6 * rng.standard_normal(t.size)
    det = make_detector(A, 'tuned', sample_period=ts)
    out = run_detector(det, t, x, u, xm)
    peak = _report(f'pure noise {duration / 60:.0f} min at {ts} s', det, out)
    assert not out['fault'].any()
    assert peak < 0.05 * det.threshold
    assert np.mean(out['state'] == 2) > 0.5  # the detector was active, not gated off


_S, _P, _PR = A.piston_area, A.supply_pressure, A.reference_pressure
_KCI, _KP, _KD, _IM = A.flow_gain, A.position_gain, A.damping_coefficient, A.control_input_limit


def _velocity(e: float, force: float) -> float:
    """eq. (17) with the saturated input of eq. (15), scalar (as reduced_model.rod_velocity)."""
    i = max(-_IM, min(_IM, _KP * e))
    sign = (i > 0.0) - (i < 0.0)
    drive = max(_P - sign * force / _S, 0.0)
    return _KCI * i * math.sqrt(drive / (_PR + _KD * (_KCI * i) ** 2 / _S))


def reduced_plant(u: np.ndarray, ts: float, stiffness: float, offset: float,
                  n_sub: int = 5) -> np.ndarray:
    """Rod position of eq. (17) under the hinge load F = k x + F_0, command held per sample."""
    x = np.empty(u.size)
    xx, h = float(u[0]), ts / n_sub
    for j in range(u.size):
        x[j] = xx
        uj = float(u[j])
        for _ in range(n_sub):
            k1 = _velocity(uj - xx, stiffness * xx + offset)
            x2 = xx + 0.5 * h * k1
            k2 = _velocity(uj - x2, stiffness * x2 + offset)
            x3 = xx + 0.5 * h * k2
            k3 = _velocity(uj - x3, stiffness * x3 + offset)
            x4 = xx + h * k3
            k4 = _velocity(uj - x4, stiffness * x4 + offset)
            xx += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def test_reduced_plant_helper_is_eq17_and_unloaded_equals_the_fault_model():
    for e, f in ((1e-3, 5e3), (-2e-3, 5e3), (1e-2, -1e4), (0.0, 3e3)):
        assert _velocity(e, f) == pytest.approx(float(rod_velocity(A, control_input(A, e), f)),
                                                abs=1e-15)
    t = np.arange(600) * 0.1
    u = command_profile('mixed', t, 4e-3, 0.0, np.random.default_rng(2))
    x = reduced_plant(u, 0.1, 0.0, 0.0, n_sub=20)
    # Measured 0.35 µm: RK4 at 5 ms and the exact step of the Fault Model agree.
    assert np.max(np.abs(x - simulate_fault_model(A, u, t))) < 1e-6


def test_tuned_nominal_loaded_reduced_plant_one_hour_no_flag():
    """
    1 h at 0.1 s, eq. (17) with a hinge load (q = 12 kPa, F_0 = 6 kN), σ = 50 µm: no flag.

    Measured: signature RMS(x - x_M) ~11 µm; max CUSUM 4.3, against the default h of 10-20
    seen while DEFAULT_THRESHOLDS was being tuned (0.22-0.43 of h).
    """
    ts = 0.1
    t = np.arange(36000) * ts
    rng = np.random.default_rng(11)
    u = command_profile('mixed', t, 4e-3, 0.0, rng)
    x_true = reduced_plant(u, ts, 12e3 * STIFFNESS_PER_DYNAMIC_PRESSURE, 6e3)
    xm = simulate_fault_model(A, u, t)
    signature = float(np.sqrt(np.mean((x_true - xm) ** 2)))
    assert signature > 3e-6, 'the load must leave a signature'
    x = x_true + 50e-6 * rng.standard_normal(t.size)
    det = make_detector(A, 'tuned', sample_period=ts)
    out = run_detector(det, t, x, u, xm)
    peak = _report(f'loaded reduced plant 1 h (signature RMS {signature * 1e6:.1f} µm)', det, out)
    assert not out['fault'].any(), f'false alarm at {t[np.argmax(out["fault"])]:.1f} s'
    assert peak < det.threshold
