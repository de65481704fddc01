"""
False alarms of nominal flights when samples are lost on the way to the monitor.

The plant got every command; the monitor loses positions and commands together
(the Fault Model holds the last command it had, as the node's does). Each
flight of a random set's nominal twins runs alone, as the detector node and the
offline tools run it (a batch settles as one, on its largest element: not the
node's figure). Patterns: ``every2`` (every second sample lost), ``every3``
(every third), ``randP`` (P % at random).

    python scripts/losses.py --seed 7 every2 every3 rand30 rand10
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from hydrofdi_ros.detector import make_detector, run_detector
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.flight_conditions import random_scenarios
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.scenario import simulate_batch

#: Samples always kept at the start: the detector's warm-up takes its period from them.
WARM_UP = 12


def kept(pattern: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """Return which of ``n`` samples reach the monitor under ``pattern``."""
    k = np.arange(n)
    if pattern.startswith('every'):
        keep = k % int(pattern[5:]) != int(pattern[5:]) - 1
    elif pattern.startswith('rand'):
        keep = rng.random(n) >= int(pattern[4:]) / 100
    else:
        raise SystemExit(f'losses: unknown pattern {pattern!r} (everyN or randP)')
    keep[:WARM_UP] = True
    return keep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('patterns', nargs='+')
    parser.add_argument('--seed', type=int, default=7, help='of the random set')
    args = parser.parse_args()
    actuator = ActuatorParameters()
    nominal = [s.with_fault(-1.0) for s in random_scenarios(300, seed=args.seed)]
    for period in (0.1, 0.01):
        batch = [s for s in nominal if s.sample_period == period]
        flights = simulate_batch(batch, actuator)
        for pattern in args.patterns:
            start = time.time()
            keep = kept(pattern, flights.t.shape[-1], np.random.default_rng(2))
            t, u, x = flights.t[keep], flights.command[:, keep], flights.position[:, keep]
            x_m = simulate_fault_model(actuator, u, t)
            alarms = [nominal.index(s) for j, s in enumerate(batch) if run_detector(
                make_detector(actuator, 'tuned', sample_period=period), t, x[j], u[j],
                x_m[j])['fault'].any()]
            print(f'{period:g} s, {pattern} ({1 - keep.mean():.0%} lost): {len(alarms)} false'
                  f' alarms of {len(batch)} nominal flights {alarms}'
                  f' ({time.time() - start:.0f} s)', flush=True)


if __name__ == '__main__':
    main()
