"""Accuracy of the full plant's ROS2 integration against step halving and a fine-step reference."""
#     .venv/bin/python bench/plant_accuracy.py [--duration 8] [--fine 1.25e-4]
#
# Prints, for unloaded slow manoeuvres at 0.1 s sampling:
#
# * the eigenvalues of the linearised plant at rest (no friction, and with
#   100 N Coulomb friction): without friction the hydraulic mode grows;
# * max |x(2 ms) - x(1 ms)| (what a halving test sees) and max |x(2 ms) - x(fine)|
#   (the actual discretisation error), and max |x - x_M| at each step.
from __future__ import annotations

import argparse
import time

import numpy as np

from hydrofdi_ros.aero_load import AeroLoad
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.manoeuvres import command_profile
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.plant import PlantParameters, _Plant, simulate_plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=8.0)
    parser.add_argument('--fine', type=float, default=1.25e-4)
    args = parser.parse_args()
    a, ts = ActuatorParameters(), 0.1
    t = np.arange(int(round(args.duration / ts))) * ts
    kinds = ('ramps', 'calm', 'roll')
    u = np.stack([command_profile(k, t, 4e-3, 1e-3, np.random.default_rng(3)) for k in kinds])
    n = len(kinds)
    load = AeroLoad(np.zeros(n), np.zeros(n), np.ones(n), np.zeros(n, bool))
    xm = simulate_fault_model(a, u, t)
    for label, fc in (('no friction (Scenario default)', 0.0), ('Coulomb friction 100 N', 100.0)):
        plant = PlantParameters(coulomb_friction=np.full(n, fc))
        one = AeroLoad(np.zeros(1), np.zeros(1), np.ones(1), np.zeros(1, bool))
        sys = _Plant(a, PlantParameters(coulomb_friction=fc), one, 1)
        z = sys.initial_state(np.zeros(1))
        eig = np.linalg.eigvals(sys.jacobian_matrix(z, np.zeros(1))[0])
        print(f'{label}: eigenvalues at rest {np.round(eig, 2)}')
        runs = {}
        for h in (2e-3, 1e-3, args.fine):
            t0 = time.perf_counter()
            runs[h] = simulate_plant(a, plant, load, u, ts, max_step=h).position
            fm = np.max(np.abs(runs[h] - xm), axis=1)
            per_kind = ', '.join(f'{k} {1e6 * d:.1f}' for k, d in zip(kinds, fm))
            print(f'  max_step {h * 1e3:g} ms ({time.perf_counter() - t0:.1f} s):'
                  f' max |x - x_M| {per_kind} µm')
        halving = np.max(np.abs(runs[2e-3] - runs[1e-3]), axis=1)
        true_err = np.max(np.abs(runs[2e-3] - runs[args.fine]), axis=1)
        h_txt = ', '.join(f'{1e6 * d:.2f}' for d in halving)
        e_txt = ', '.join(f'{1e6 * d:.2f}' for d in true_err)
        print(f'  2 ms vs 1 ms: {h_txt} µm; 2 ms vs {args.fine * 1e3:g} ms: {e_txt} µm')


if __name__ == '__main__':
    main()
