"""Actuator and plant parameters, the aerodynamic load model (eq. 6) and the position sensor."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hydrofdi_ros.aero_load import STIFFNESS_PER_DYNAMIC_PRESSURE, AeroLoad
from hydrofdi_ros.measurement import measure
from hydrofdi_ros.parameters import ActuatorParameters, ParameterError
from hydrofdi_ros.plant import PER_FLIGHT_PARAMETER_SPECS, PlantParameters
from hydrofdi_ros.reduced_model import control_input, rod_velocity
from hydrofdi_ros.scenario import SCENARIO_PARAMETER_SPECS


# --- ActuatorParameters -------------------------------------------------------------------

def test_defaults_are_the_documented_a320_class_figures():
    a = ActuatorParameters()
    # Stall force S·ΔP_ext: 47 kN at 3000 psi.
    assert abs(a.stall_force - 47e3) <= 1e3, a.stall_force
    # Loop gain K = K_ci·K_p·sqrt(ΔP_ext/ΔP_ref) = 15 1/s.
    assert a.loop_gain == pytest.approx(15.0, rel=1e-9)
    # No-load speed at full valve opening, from eq. (17) with F_aero = 0: ~0.09 m/s
    # (K_ci = 0.09; the 5 % quadratic damping takes it down to ~0.088 m/s).
    v_max = float(rod_velocity(a, a.control_input_limit))
    assert 0.085 <= v_max <= 0.09, v_max
    # The valve saturates at a position error of 1/K_p = 6 mm.
    assert a.control_input_limit / a.position_gain == pytest.approx(6e-3, rel=1e-9)
    # The damping takes 5 % of the stall force at the no-load speed K_ci.
    assert a.damping_coefficient * a.flow_gain ** 2 == pytest.approx(0.05 * a.stall_force,
                                                                     rel=1e-9)


@pytest.mark.parametrize('name, value', [
    ('piston_area', 0.0), ('piston_area', -1e-3),
    ('supply_pressure', 0.0), ('supply_pressure', -20.7e6),
    ('reference_pressure', 0.0),
    ('flow_gain', math.nan), ('position_gain', math.inf), ('supply_pressure', -math.inf),
    ('damping_coefficient', math.nan), ('control_input_limit', 'abc'),
])
def test_invalid_parameter_is_named_in_the_error(name, value):
    with pytest.raises(ParameterError) as info:
        ActuatorParameters(**{name: value})
    assert name in str(info.value)
    # No other field is blamed.
    others = [n for n in ActuatorParameters.__dataclass_fields__ if n != name]
    assert not any(f'{n} ' in str(info.value).split('(')[0] for n in others), str(info.value)


def test_from_mapping_ignores_foreign_keys_and_validates():
    a = ActuatorParameters.from_mapping({'piston_area': 3e-3, 'use_sim_time': True})
    assert a.piston_area == 3e-3
    with pytest.raises(ParameterError, match='flow_gain'):
        ActuatorParameters.from_mapping({'flow_gain': -1.0})


def test_check_load_refuses_loads_beyond_the_stall_force():
    a = ActuatorParameters()
    a.check_load(0.99 * a.stall_force)
    a.check_load(-0.99 * a.stall_force)
    for f in (a.stall_force, 1.01 * a.stall_force, -1.2 * a.stall_force):
        with pytest.raises(ParameterError, match='my_load'):
            a.check_load(f, name='my_load')


# --- PlantParameters -----------------------------------------------------------------------

@pytest.mark.parametrize('name, value', [
    ('servo_time_constant', 0.0), ('servo_time_constant', math.nan),
    ('bulk_modulus', 0.0), ('bulk_modulus', -1.2e9), ('bulk_modulus', math.inf),
    ('chamber_volume', 0.0), ('rod_mass', 0.0), ('rod_mass', -10.0),
    ('surface_mass', 0.0), ('surface_mass', math.nan),
    ('leakage', -1e-14), ('leakage', math.inf), ('seal_friction', -1.0), ('seal_friction', 'x'),
    ('flow_gain_factor', 0.0), ('damping_factor', math.nan), ('viscous_friction', -1.0),
    ('coulomb_friction', np.array([0.0, 100.0, math.inf])),
    ('flow_gain_factor', np.array([1.0, 3.0])), ('damping_factor', ['a', 'b']),
])
def test_invalid_plant_parameter_is_named_in_the_error(name, value):
    with pytest.raises(ParameterError) as info:
        PlantParameters(**{name: value})
    assert str(info.value).startswith(name), str(info.value)


def test_plant_parameters_accept_the_limits_and_arrays_over_the_batch():
    """Zero leakage and seal friction are allowed; per-flight fields take arrays, as floats."""
    p = PlantParameters(leakage=0.0, seal_friction=0, rod_mass=1, coulomb_friction=[0, 500],
                        flow_gain_factor=np.array([0.95, 1.05]))
    assert p.leakage == 0.0 and p.seal_friction == 0.0
    assert isinstance(p.rod_mass, float) and isinstance(p.seal_friction, float)
    assert p.coulomb_friction.dtype == float and p.coulomb_friction.tolist() == [0.0, 500.0]
    assert p.flow_gain_factor.tolist() == [0.95, 1.05]
    with pytest.raises(ParameterError, match=r'^flow_gain_factor\[1\] = 1\.6 '):
        PlantParameters(flow_gain_factor=np.array([1.0, 1.6]))
    # A scenario checks its per-flight fields against the same ranges.
    assert set(PER_FLIGHT_PARAMETER_SPECS) == {
        'flow_gain_factor', 'damping_factor', 'viscous_friction', 'coulomb_friction'}
    for name, spec in PER_FLIGHT_PARAMETER_SPECS.items():
        assert SCENARIO_PARAMETER_SPECS[name] is spec, name


# --- Aerodynamic load (eq. 6) ---------------------------------------------------------------

def _loads(velocity_sign: bool) -> AeroLoad:
    n = 4
    return AeroLoad(stiffness=np.array([1e5, 8e5, 2e6, 2e6]),
                    offset=np.array([0.0, 6e3, -13e3, 13e3]),
                    exponent=np.array([1.0, 0.8, 1.2, 2.0]),
                    velocity_sign=np.full(n, velocity_sign))


def test_eq6_velocity_sign_part_dissipates_energy():
    """(F - F_0)·v >= 0 for all x, v: the eq. (6) form never feeds energy into the rod."""
    load = _loads(True)
    x = np.linspace(-0.02, 0.02, 401)[:, None, None]
    speeds = np.logspace(-7, -0.5, 60)
    v = np.concatenate([-speeds, [0.0], speeds])[None, :, None]
    f = load.force(x, v)
    power = (f - load.offset) * v
    assert power.min() >= 0.0, power.min()
    # It is not trivially zero: at 10 mm and fast motion it is K_aero·|x|^α = stiffness·10 mm.
    f_ref = load.force(np.full(4, 0.01), np.full(4, 0.05)) - load.offset
    assert f_ref == pytest.approx(load.stiffness * 0.01, rel=1e-6)
    # And it equals printed eq. (6) K|x|^α sgn(x) sgn(v) for x > 0 (fast motion).
    f_neg_v = load.force(np.full(4, 0.005), np.full(4, -0.05)) - load.offset
    assert np.all(f_neg_v < 0.0)


def test_hinge_form_is_restoring_and_conservative():
    load = _loads(False)
    x = np.linspace(-0.02, 0.02, 401)[:, None]
    for v in (-0.05, 0.0, 0.05):
        f = load.force(x, np.full_like(x, v)) - load.offset
        assert np.all((f * x) >= 0.0), 'the hinge force must push back towards zero'
        assert np.all(load.force(x, np.full_like(x, v)) == load.force(x, np.zeros_like(x)))
    # Conservative: the work around a closed deflection cycle is zero.
    s = np.linspace(0.0, 2 * np.pi, 20001)[:, None]
    xc, vc = 0.008 * np.sin(s), 0.008 * np.cos(s)
    work = np.trapezoid(load.force(xc, vc) * vc, s, axis=0)
    assert np.all(np.abs(work) < 1e-6 * load.stiffness * 0.008 ** 2), work
    # The eq. (6) form dissipates about 4·K|x|^α·amplitude per cycle (Coulomb-like).
    work6 = np.trapezoid(_loads(True).force(xc, vc) * vc, s, axis=0)
    assert np.all(work6 > 0.1 * load.stiffness * 0.008 ** 2), work6


@pytest.mark.parametrize('velocity_sign', [False, True])
def test_load_slopes_match_finite_differences(velocity_sign):
    """The implicit integrator's Jacobian entries are the load's derivatives."""
    load = _loads(velocity_sign)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.uniform(-0.015, 0.015, 4)
        v = rng.uniform(-3e-4, 3e-4, 4)
        dfx, dfv = load.slopes(x, v)
        hx, hv = 1e-8, 1e-9
        num_x = (load.force(x + hx, v) - load.force(x - hx, v)) / (2 * hx)
        num_v = (load.force(x, v + hv) - load.force(x, v - hv)) / (2 * hv)
        tol_x = 1e-4 * np.abs(num_x) + 1e-3 * load.stiffness
        assert np.all(np.abs(dfx - num_x) <= tol_x), (dfx, num_x)
        assert np.all(np.abs(dfv - num_v) <= 1e-4 * np.abs(num_v) + 1.0), (dfv, num_v)


def test_stiffness_scale_is_2e6_per_15_kpa():
    assert STIFFNESS_PER_DYNAMIC_PRESSURE * 15e3 == pytest.approx(2e6)


# --- Reduced model helpers --------------------------------------------------------------------

def test_control_input_saturates_and_velocity_is_odd_without_load():
    a = ActuatorParameters()
    e = np.array([-1.0, -6e-3, -1e-3, 0.0, 1e-3, 6e-3, 1.0])
    i = control_input(a, e)
    assert i.tolist() == pytest.approx([-1.0, -1.0, -a.position_gain * 1e-3, 0.0,
                                        a.position_gain * 1e-3, 1.0, 1.0])
    v = rod_velocity(a, i)
    np.testing.assert_allclose(v, -v[::-1], rtol=0, atol=1e-15)
    # A load opposing positive motion slows positive motion and speeds up negative motion.
    assert rod_velocity(a, 0.5, 10e3) < rod_velocity(a, 0.5, 0.0)
    assert abs(rod_velocity(a, -0.5, 10e3)) > abs(rod_velocity(a, -0.5, 0.0))


# --- Measurement --------------------------------------------------------------------------------

def test_measurement_noise_std_as_configured():
    rng = np.random.default_rng(1)
    n = 200_000
    sigma = np.array([20e-6, 60e-6, 200e-6])
    y = measure(np.full((3, n), 3e-3), sigma, 0.0, rng)
    std = y.std(axis=1)
    # Standard error of a std estimate: σ/sqrt(2n) = 0.16 %; 1 % is > 6 standard errors.
    np.testing.assert_allclose(std, sigma, rtol=0.01)
    assert np.all(np.abs(y.mean(axis=1) - 3e-3) < 5 * sigma / math.sqrt(n))


def test_measurement_quantisation_steps_as_configured():
    rng = np.random.default_rng(2)
    q = np.array([5e-6, 1e-4, 0.0])
    x = np.tile(np.linspace(-0.01, 0.01, 50_001), (3, 1))
    y = measure(x, 0.0, q, rng)
    for k in range(2):
        steps = y[k] / q[k]
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
        assert np.max(np.abs(y[k] - x[k])) <= 0.5 * q[k] * (1 + 1e-9)
        levels = np.unique(np.round(np.diff(np.unique(np.round(steps)))))
        assert levels.tolist() == [1.0], 'consecutive levels are one step apart'
    np.testing.assert_array_equal(y[2], x[2])  # q = 0: no quantisation
    # Noise and quantisation together: still on the grid, std still about σ.
    y2 = measure(np.zeros(100_000), 50e-6, 5e-6, rng)
    np.testing.assert_allclose(y2 / 5e-6, np.round(y2 / 5e-6), atol=1e-6)
    assert y2.std() == pytest.approx(math.sqrt(50e-6 ** 2 + 5e-6 ** 2 / 12), rel=0.02)
