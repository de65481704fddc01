"""Wall time of the 648-run paper campaign, against a per-run scipy solve_ivp loop."""
#     .venv/bin/python bench/campaign.py [--ivp-runs 4] [--method Radau] [--skip-campaign]
#
# 1. The paper campaign: the 324 conditions of ``paper_grid`` with and without
#    fault (648 runs, 60 s at 0.1 s), all three presets, via ``run_campaign``
#    (batched ROS2 plant, batched Fault Model and detectors). Target <= 30 s.
# 2. A per-run ``scipy.integrate.solve_ivp`` loop (Radau or LSODA, analytic
#    Jacobian) on the same right-hand side (``hydrofdi_ros.plant._Plant``) for a
#    few of the same runs (LSODA by default; Radau measured ~25x slower still),
#    the command held over each sample (one solve per
#    sample interval, the fault applied at its sample), extrapolated to 648 runs.
#    The plant only: the detectors would come on top.
#
# Prints the figures, the ratio, and how far the two plants' samples are apart.
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from hydrofdi_ros.aero_load import STIFFNESS_PER_DYNAMIC_PRESSURE, AeroLoad
from hydrofdi_ros.campaign import run_campaign, with_twins
from hydrofdi_ros.flight_conditions import paper_grid
from hydrofdi_ros.manoeuvres import command_profile
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.plant import PlantParameters, _Plant, simulate_plant


def _plant_of(s, actuator):
    """(_Plant, plant parameters, load, t, command) of a scenario, as simulate_batch does."""
    load = AeroLoad(stiffness=np.array([s.dynamic_pressure * STIFFNESS_PER_DYNAMIC_PRESSURE]),
                    offset=np.array([s.load_offset]), exponent=np.array([s.load_exponent]),
                    velocity_sign=np.array([s.load_form == 'eq6']))
    plant = PlantParameters(flow_gain_factor=np.array([s.flow_gain_factor]),
                            damping_factor=np.array([s.damping_factor]),
                            viscous_friction=np.array([s.viscous_friction]),
                            coulomb_friction=np.array([s.coulomb_friction]))
    t = np.arange(s.n_samples) * s.sample_period
    u = command_profile(s.manoeuvre, t, s.amplitude, s.trim, np.random.default_rng(s.seed))
    return _Plant(actuator, plant, load, 1), plant, load, t, u


def ivp_run(s, actuator, method):
    """One run by solve_ivp: positions at the sample stamps (before each u_k is applied)."""
    sys, _, _, t, u = _plant_of(s, actuator)
    fault = s.fault_time if s.faulty else np.inf
    z = np.array(sys.initial_state(u[:1]))[:, 0]
    x = np.empty(t.size)
    atol = np.array([1e-9, 10.0, 1e-8, 1e-9])   # x_s (-), ΔP (Pa), v (m/s), x (m)
    for k in range(t.size):
        x[k] = z[3]
        sys.connected = np.array([t[k] < fault])
        uk = u[k:k + 1]
        sol = solve_ivp(lambda _t, y: np.array(sys.rhs(tuple(y[:, None]), uk))[:, 0],
                        (t[k], t[k] + s.sample_period), z, method=method, rtol=1e-6, atol=atol,
                        jac=lambda _t, y: sys.jacobian_matrix(tuple(y[:, None]), uk)[0])
        z = sol.y[:, -1]
    return t, x, u


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--ivp-runs', type=int, default=4)
    parser.add_argument('--method', default='LSODA', choices=('Radau', 'LSODA', 'BDF'))
    parser.add_argument('--skip-campaign', action='store_true')
    args = parser.parse_args()
    actuator = ActuatorParameters()
    scenarios = with_twins(paper_grid())
    print(f'paper campaign: {len(scenarios)} runs, {scenarios[0].duration:g} s at'
          f' {scenarios[0].sample_period:g} s, presets paper, tuned, residual')
    t_campaign = None
    if not args.skip_campaign:
        t0 = time.perf_counter()
        result = run_campaign(scenarios, actuator)
        t_campaign = time.perf_counter() - t0
        summary = result.summary()
        print(f'  run_campaign wall time: {t_campaign:.1f} s (target <= 30 s)'
              f' = {1e3 * t_campaign / len(scenarios):.1f} ms per run')
        for p in ('tuned', 'paper', 'residual'):
            s = summary[p]
            print(f"  {p:8s} detection {s['detection_rate']:.3f}"
                  f"  false alarms {s['false_alarm_rate']:.3f}"
                  f"  mean t_d {s['mean_detection_time']}  max t_d {s['max_detection_time']}")
    # solve_ivp on a few runs spread over the grid, against the batched ROS2 plant.
    pick = np.linspace(0, len(scenarios) - 1, args.ivp_runs).round().astype(int)
    t_ivp, diffs = 0.0, []
    for i in pick:
        s = scenarios[i]
        t0 = time.perf_counter()
        _, x_ivp, u = ivp_run(s, actuator, args.method)
        t_run = time.perf_counter() - t0
        t_ivp += t_run
        sys, plant, load, _, _ = _plant_of(s, actuator)
        x_ros2 = simulate_plant(actuator, plant, load, u[None, :], s.sample_period,
                                fault_time=s.fault_time if s.faulty else np.inf,
                                max_step=2e-3).position[0]
        diffs.append(np.max(np.abs(x_ivp - x_ros2)))
        print(f'  solve_ivp {args.method} run {i} ({s.manoeuvre}, {s.load_form},'
              f' q={s.dynamic_pressure:g}, F0={s.load_offset:g}, faulty={s.faulty}):'
              f' {t_run:.1f} s,'
              f' max |x_ivp - x_ROS2(2 ms)| = {1e6 * diffs[-1]:.1f} µm')
    per_run = t_ivp / len(pick)
    extrapolated = per_run * len(scenarios)
    print(f'  solve_ivp ({args.method}, rtol 1e-6) per run: {per_run:.2f} s;'
          f' extrapolated to {len(scenarios)} runs: {extrapolated:.0f} s (plant only)')
    if t_campaign is not None:
        print(f'  ratio solve_ivp loop / run_campaign: {extrapolated / t_campaign:.1f}x')


if __name__ == '__main__':
    main()
