"""Throughput of ``hydrofdi evaluate`` on a 1-hour, 100 Hz flight, against a bare mcap read."""
#     .venv/bin/python bench/evaluate_throughput.py [--duration S] [--runs N] [--keep DIR]
#                                                   [--preset P]
#
# Writes a synthetic bag (position and command JointState, logged at sample
# time; bench/bag_read.py's flight) and reports messages per second, median of
# N runs, for:
#
# * ``evaluate_bag`` (what ``hydrofdi evaluate`` runs per bag: read_flight, the
#   streaming Fault Model and the streaming detector, scoring), and
# * the baseline: ``mcap.reader.make_reader(...).iter_messages()`` with each
#   message deserialised by rosbags' ``deserialize_cdr``;
#
# then, from one more run, the share of each stage of the evaluation.
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bag_read import baseline, bench_bag, median_rate

from hydrofdi_ros.bag_reader import read_flight
from hydrofdi_ros.detector import PRESETS, run_detector
from hydrofdi_ros.offline import evaluate_bag, fault_model_positions
from hydrofdi_ros.params_file import ToolParameters


def stages(bag: Path, params: ToolParameters) -> dict[str, float]:
    """Seconds spent reading, in the Fault Model and in the detector loop."""
    clock = time.perf_counter
    start = clock()
    flight = read_flight(bag)
    read = clock()
    x_m = fault_model_positions(flight, params)
    model = clock()
    run_detector(params.make_detector(), flight.t, flight.position, flight.command, x_m)
    return {'read_flight': read - start, 'Fault Model loop': model - read,
            'detector loop': clock() - model}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=3600.0, help='flight length, s')
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--keep', type=Path, help='write the bag here and keep it')
    parser.add_argument('--preset', choices=PRESETS, default='tuned')
    args = parser.parse_args()
    params = ToolParameters().with_preset(args.preset)
    with tempfile.TemporaryDirectory() as tmp:
        bag = args.keep or Path(tmp) / 'bench_flight'
        flight, messages = bench_bag(bag, args.duration)
        ours = median_rate(lambda b: evaluate_bag(b, params), bag, messages, args.runs)
        base = median_rate(baseline, bag, messages, args.runs)
        split = stages(bag, params)
    print(f'{messages} messages ({args.duration:g} s at {flight.rate:g} Hz, 2 topics),'
          f' preset {args.preset}, median of {args.runs}')
    print(f'hydrofdi evaluate (evaluate_bag): {ours:12,.0f} messages/s  ({messages / ours:.2f} s)')
    print(f'mcap iter_messages + rosbags:     {base:12,.0f} messages/s  ({messages / base:.2f} s)')
    print(f'ratio: evaluate takes {base / ours:.1f}x the bare read (aim: <= 2x)')
    total = sum(split.values())
    print('stages of one evaluation: ' + ', '.join(
        f'{name} {seconds:.2f} s ({100 * seconds / total:.0f} %)'
        for name, seconds in split.items()))


if __name__ == '__main__':
    main()
