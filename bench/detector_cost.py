"""Per-sample cost of the streaming detector: tuned vs paper vs residual, scalar vs \
batch of 324."""
#     .venv/bin/python bench/detector_cost.py [--samples 600] [--repeats 5] [--batch 324]
#
# * scalar: the node's use, one actuator, ``StreamingDetector.update`` with
#   Python floats, one call per sample;
# * batch: one call per sample on arrays of ``--batch`` actuators (the campaign's use);
#   reported per call and per actuator;
# * ``tuned, air data``: the tuned preset with ``use_dynamic_pressure`` (10 kPa each sample).
#
# Inputs: a mixed manoeuvre (0.1 s), the Fault Model from the command, the
# 'measurement' x = x_M + a small load-like offset + 50 µm noise. Each figure is
# the median over ``--repeats`` fresh detectors of (wall time / samples).
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from hydrofdi_ros.detector import PRESETS, make_detector
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.manoeuvres import command_profile
from hydrofdi_ros.parameters import ActuatorParameters


def _inputs(n: int, batch: int, ts: float, actuator: ActuatorParameters):
    t = np.arange(n) * ts
    rng = np.random.default_rng(0)
    u = np.stack([command_profile('mixed', t, 4e-3, 0.0, np.random.default_rng(i))
                  for i in range(batch)])
    xm = simulate_fault_model(actuator, u, t)
    x = xm + 5e-6 * np.tanh((u - xm) / 1e-3) + 50e-6 * rng.standard_normal(u.shape)
    return t, x, u, xm


#: The dynamic pressure given with every sample to ``tuned, air data``, Pa.
AIR_DATA = 1e4
#: What is timed: label -> (preset, use_dynamic_pressure).
METHODS = {**{p: (p, False) for p in PRESETS}, 'tuned, air data': ('tuned', True)}


def _scalar(actuator, method, ts, t, x, u, xm) -> float:
    preset, air = METHODS[method]
    det = make_detector(actuator, preset, sample_period=ts, use_dynamic_pressure=air)
    tl, xl, ul, ml = t.tolist(), x.tolist(), u.tolist(), xm.tolist()
    q = AIR_DATA if air else None
    t0 = time.perf_counter()
    for k in range(len(tl)):
        det.update(tl[k], xl[k], ul[k], ml[k], q)
    return (time.perf_counter() - t0) / len(tl)


def _batch(actuator, method, ts, t, x, u, xm) -> float:
    preset, air = METHODS[method]
    det = make_detector(actuator, preset, sample_period=ts, use_dynamic_pressure=air)
    q = np.full(x.shape[0], AIR_DATA) if air else None
    cols = [(float(t[k]), x[:, k].copy(), u[:, k].copy(), xm[:, k].copy(), q)
            for k in range(t.size)]
    t0 = time.perf_counter()
    for c in cols:
        det.update(*c)
    return (time.perf_counter() - t0) / t.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--samples', type=int, default=600)
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--batch', type=int, default=324)
    parser.add_argument('--sample-period', type=float, default=0.1)
    args = parser.parse_args()
    for name in ('samples', 'repeats', 'batch'):
        if getattr(args, name) < 1:
            parser.error(f'--{name} must be at least 1')
    if not args.sample_period > 0.0:
        parser.error('--sample-period must be positive')
    a, ts = ActuatorParameters(), args.sample_period
    t, x, u, xm = _inputs(args.samples, args.batch, ts, a)
    rows = {}
    for method in METHODS:
        sc = statistics.median(_scalar(a, method, ts, t, x[0], u[0], xm[0])
                               for _ in range(args.repeats))
        bt = statistics.median(_batch(a, method, ts, t, x, u, xm) for _ in range(args.repeats))
        rows[method] = (sc, bt)
    print(f'streaming detector cost, {args.samples} samples at {ts:g} s, median of {args.repeats}'
          f' repeats (µs per sample)\n')
    print(f'| method | scalar (1 actuator) | batch of {args.batch}, per call |'
          f' batch, per actuator | batch call / scalar | scalar / batch per actuator |')
    print('|---|---|---|---|---|---|')
    for preset, (sc, bt) in rows.items():
        print(f'| {preset} | {1e6 * sc:.1f} | {1e6 * bt:.1f} | {1e6 * bt / args.batch:.2f} |'
              f' {bt / sc:.1f}x | {sc / (bt / args.batch):.0f}x |')
    base_s, base_b = rows['residual']
    print('\nrelative to residual (scalar / batch): ' + ', '.join(
        f'{p} {sc / base_s:.1f}x / {bt / base_b:.1f}x' for p, (sc, bt) in rows.items()))
    budget = ts * 1e6
    print(f'scalar tuned uses {100 * rows["tuned"][0] * 1e6 / budget:.2f} % of the {budget:.0f} µs'
          f' sample period; at 0.01 s: {100 * rows["tuned"][0] * 1e6 / 1e4:.1f} %')


if __name__ == '__main__':
    main()
