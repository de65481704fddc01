"""
False alarms of nominal flights when samples are lost or mis-stamped on the way to the monitor.

The plant got every command; the monitor loses positions and commands together
(the Fault Model holds the last command it had, as the node's does), or gets
them all with stamps off the regular sampling instants (the Fault Model takes
the stamps for them, as the node's does). Each flight of a random set's nominal
twins runs alone, as the detector node and the offline tools run it (a batch
settles as one, on its largest element: not the node's figure), its sample
period from the stamps. Patterns: ``every2`` (every second sample lost),
``every3`` (every third), ``randP`` (P % at random), ``jitterP`` (each stamp off
by a normal error of P % of the period rms, kept increasing), ``slowN`` and
``fastN`` (the sample period changes at half the flight: every N-th sample
only from then on, or only until then; the Fault Model gets the commands
delivered, as with lost samples). ``--draws`` gives the random draws of the
losses or jitter, a line each. Each line ends with how often the detector
took a new sample period (the same for every flight: they share the stamps).

    python scripts/losses.py --seed 7 every2 every3 rand30 rand10
    python scripts/losses.py jitter10 jitter15 jitter20 --draws 2-7
    python scripts/losses.py slow10 fast10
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


def delivered(pattern: str, t: np.ndarray, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray]:
    """Return which samples of stamps ``t`` reach the monitor under ``pattern``, and stamps."""
    n = len(t)
    k = np.arange(n)
    stamps = t
    if pattern.startswith('every'):
        keep = k % int(pattern[5:]) != int(pattern[5:]) - 1
    elif pattern.startswith('rand'):
        keep = rng.random(n) >= int(pattern[4:]) / 100
    elif pattern.startswith('jitter'):
        keep = np.ones(n, bool)
        stamps = t + rng.normal(0.0, int(pattern[6:]) / 100 * (t[1] - t[0]), n)
        stamps = np.maximum.accumulate(stamps - k * 1e-6) + k * 1e-6    # 1 µs apart at least
    elif pattern.startswith(('slow', 'fast')):
        later = k >= n // 2
        keep = (k % int(pattern[4:]) == 0) | (later if pattern.startswith('fast') else ~later)
    else:
        raise SystemExit(f'losses: unknown pattern {pattern!r} (everyN, randP, jitterP, slowN'
                         ' or fastN)')
    keep[:WARM_UP] = True
    return keep, stamps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('patterns', nargs='+')
    parser.add_argument('--seed', type=int, default=7, help='of the random set')
    parser.add_argument('--draws', default='2', help='rng seeds of the losses or jitter,'
                        ' one line each (2,3,4 or 2-7)')
    args = parser.parse_args()
    first, _, last = args.draws.partition('-')
    draws = (range(int(first), int(last) + 1) if last
             else [int(d) for d in args.draws.split(',')])
    actuator = ActuatorParameters()
    nominal = [s.with_fault(-1.0) for s in random_scenarios(300, seed=args.seed)]
    for period in (0.1, 0.01):
        batch = [s for s in nominal if s.sample_period == period]
        flights = simulate_batch(batch, actuator)
        for pattern, draw in ((p, d) for p in args.patterns for d in draws):
            start = time.time()
            keep, stamps = delivered(pattern, flights.t, np.random.default_rng(draw))
            t, u, x = stamps[keep], flights.command[:, keep], flights.position[:, keep]
            x_m = simulate_fault_model(actuator, u, t)
            alarms, changes = [], set()
            for j, s in enumerate(batch):
                detector = make_detector(actuator, 'tuned')
                if run_detector(detector, t, x[j], u[j], x_m[j])['fault'].any():
                    alarms.append(nominal.index(s))
                changes.add(detector.period_changes)
            print(f'{period:g} s, {pattern} draw {draw} ({1 - keep.mean():.0%} lost):'
                  f' {len(alarms)} false'
                  f' alarms of {len(batch)} nominal flights {alarms}; changes of period'
                  f' {sorted(changes)} ({time.time() - start:.0f} s)', flush=True)


if __name__ == '__main__':
    main()
