"""The building blocks of the statistics against direct formulas (eqs. 18, 26, 27, Sec. 4)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hydrofdi_ros.energy import force_gain, input_power, power_difference
from hydrofdi_ros.fault_model import loop_gain
from hydrofdi_ros.paper_statistic import PaperStatistic
from hydrofdi_ros.parameters import ActuatorParameters, ParameterError
from hydrofdi_ros.prefilter import MovingAverage
from hydrofdi_ros.scenario import Scenario
from hydrofdi_ros.window import SlidingSum

A = ActuatorParameters()


def test_sliding_sum_matches_numpy_with_partial_resets():
    rng = np.random.default_rng(0)
    n, length, batch = 500, 7, 3
    v = rng.standard_normal((n, batch))
    resets = {40: np.array([True, False, False]), 41: np.array([False, True, True]),
              300: np.array([True, True, False])}
    w = SlidingSum(length)
    start = np.zeros(batch, dtype=int)
    for k in range(n):
        if k in resets:
            w.reset(resets[k])
            start = np.where(resets[k], k, start)
        total, count = w.update(v[k])
        count = np.broadcast_to(count, (batch,))
        for b in range(batch):
            lo = max(start[b], k - length + 1)
            assert total[b] == pytest.approx(v[lo:k + 1, b].sum(), abs=1e-12)
            assert count[b] == k + 1 - lo
        assert np.array_equal(np.broadcast_to(w.full, (batch,)), count == length)
    with pytest.raises(ValueError):
        SlidingSum(0)


def test_sliding_sum_does_not_drift_over_many_samples():
    """Large and small values mixed over 10^6 samples: the exact recomputation at each wrap."""
    rng = np.random.default_rng(1)
    w = SlidingSum(20)
    vals = rng.standard_normal(1_000_000) * 1e-6
    vals[::1000] = 1e6  # huge values that leave the window again
    out = None
    for x in vals:
        out, _ = w.update(x)
    assert out == pytest.approx(vals[-20:].sum(), abs=1e-12)


def test_moving_average_is_the_papers_equal_tap_fir_of_order_50():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(400)
    f = MovingAverage(50)
    y = np.array([f.update(v) for v in x])
    full = np.convolve(x, np.full(51, 1.0 / 51), mode='full')[:400]
    np.testing.assert_allclose(y[50:], full[50:], rtol=0, atol=1e-12)
    # Before 51 samples: the mean of those seen so far.
    np.testing.assert_allclose(y[:50], np.cumsum(x[:50]) / np.arange(1, 51), atol=1e-12)


def test_input_power_is_eq26_integrand():
    """P(e) = K(e)·K_IN·K_p·e² with K of eq. (18) and K_IN = S·ΔP_ext / i_max."""
    e = np.linspace(-8e-3, 8e-3, 33)
    k = A.flow_gain * A.position_gain * np.sqrt(A.supply_pressure / (
        A.reference_pressure
        + A.damping_coefficient * (A.flow_gain * A.position_gain * e) ** 2 / A.piston_area))
    np.testing.assert_allclose(loop_gain(A, e), k, rtol=1e-12)
    assert force_gain(A) == pytest.approx(A.piston_area * A.supply_pressure)
    np.testing.assert_allclose(input_power(A, e), k * force_gain(A) * A.position_gain * e ** 2,
                               rtol=1e-12)
    assert loop_gain(A, 0.0) == pytest.approx(A.loop_gain)
    assert np.all(input_power(A, e) >= 0.0)


def test_power_difference_is_eq26_integrand_and_its_normalisation():
    """ΔP = P(u - x) - P(u - x_M), scale = K_IN K_p K(e_M): z = ΔP/scale ≈ e² - e_M² near 0."""
    rng = np.random.default_rng(3)
    e, e_m = rng.uniform(-8e-3, 8e-3, (2, 50))
    power, scale = power_difference(A, e, e_m)
    np.testing.assert_allclose(power, input_power(A, e) - input_power(A, e_m), rtol=1e-9,
                               atol=1e-9 * np.max(input_power(A, e)))
    np.testing.assert_allclose(scale * e_m ** 2, input_power(A, e_m), rtol=1e-12)
    # Small errors: K(e) = K(e_M) to first order, so z is the difference of squares.
    small, small_m = 1e-5 * e, 1e-5 * e_m
    z = np.divide(*power_difference(A, small, small_m))
    np.testing.assert_allclose(z, small ** 2 - small_m ** 2, rtol=1e-6, atol=1e-20)


def test_paper_statistic_is_eqs_26_27_on_filtered_signals():
    """Direct numpy eqs. (26)-(27) over the last T after the order-50 FIR vs the streaming one."""
    ts, n = 0.1, 400
    t = np.arange(n) * ts
    rng = np.random.default_rng(3)
    u = 3e-3 * np.sin(2 * np.pi * 0.25 * t)
    xm = u - 1e-3 * np.cos(2 * np.pi * 0.25 * t)
    x = xm + 20e-6 * np.sin(2 * np.pi * 0.7 * t) + 50e-6 * rng.standard_normal(n)
    cfg = SimpleNamespace(threshold=1e-3, window=2.0, prefilter_order=50)
    stat = PaperStatistic(A, cfg, ts)
    outs = [stat.update(x[k], u[k], xm[k], np.array(False)) for k in range(n)]
    de = np.array([float(o.energy_difference) for o in outs])
    r = np.array([float(o.residual) for o in outs])
    ready = np.array([bool(o.ready) for o in outs])

    def fir(s):
        c = np.cumsum(s)
        out = c / np.arange(1, n + 1)
        out[51:] = (c[51:] - c[:-51]) / 51
        return out

    xf, uf, xmf = fir(x), fir(u), fir(xm)
    power = input_power(A, uf - xf) - input_power(A, uf - xmf)
    m = int(round(cfg.window / ts))                 # 20 samples
    de_ref = np.array([power[max(0, k - m + 1):k + 1].sum() * ts for k in range(n)])
    a = np.abs(de_ref)
    r_ref = np.array([np.var(a[max(0, k - m + 1):k + 1]) for k in range(n)])
    np.testing.assert_allclose(de, de_ref, rtol=1e-9, atol=1e-12 * np.abs(de_ref).max())
    np.testing.assert_allclose(r, r_ref, rtol=1e-6, atol=1e-9 * r_ref.max())
    assert not ready[:50].any() and ready[60:].all()
    # eq. (28): raw alarm where r < th.
    np.testing.assert_array_equal(np.array([bool(o.alarm) for o in outs]), r < cfg.threshold)


@pytest.mark.parametrize('field, value', [('amplitude', 0.05), ('noise_std', -1e-6),
                                          ('sample_period', 0.0), ('duration', math.nan),
                                          ('flow_gain_factor', 2.0)])
def test_scenario_validation_names_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        Scenario(**{field: value})
    with pytest.raises(ParameterError, match='manoeuvre'):
        Scenario(manoeuvre='loop')
    with pytest.raises(ParameterError, match='load_form'):
        Scenario(load_form='linear')
