"""
Throughput of read_flight on a 1-hour, 100 Hz flight, against a bare mcap read.

    .venv/bin/python bench/bag_read.py [--duration S] [--runs N] [--keep DIR]

Writes a synthetic bag (position and command JointState, logged at sample
time) and reports messages per second, median of N runs, for:

* ``read_flight`` (bag_reader: rosbags, numpy CDR decoding, pairing), and
* the baseline: ``mcap.reader.make_reader(...).iter_messages()`` with each
  message deserialised by rosbags' ``deserialize_cdr``.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

from hydrofdi_ros.bag_reader import read_flight
from hydrofdi_ros.cdr import TYPESTORE
from hydrofdi_ros.synthetic_bag import SyntheticFlight, write_synthetic_flight


def baseline(bag: Path) -> int:
    """Read and deserialise every message with the mcap library and rosbags."""
    count = 0
    for file in sorted(bag.glob('*.mcap')):
        with file.open('rb') as stream:
            for schema, _, message in make_reader(stream).iter_messages():
                TYPESTORE.deserialize_cdr(message.data, schema.name)
                count += 1
    return count


def median_rate(function, bag: Path, messages: int, runs: int) -> float:
    """Median messages/s of ``function(bag)`` over ``runs`` runs."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        function(bag)
        times.append(time.perf_counter() - start)
    return messages / statistics.median(times)


def bench_bag(bag: Path, duration: float) -> tuple[SyntheticFlight, int]:
    """Write the benchmark flight to ``bag`` unless it exists; return it and its message count."""
    flight = SyntheticFlight(duration=duration, fault_model=False, ground_truth=False)
    if not bag.exists():
        start = time.perf_counter()
        write_synthetic_flight(bag, flight)
        print(f'wrote {bag} in {time.perf_counter() - start:.1f} s')
    return flight, 2 * len(flight.stamps_ns())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=3600.0, help='flight length, s')
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--keep', type=Path, help='write the bag here and keep it')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = args.keep or Path(tmp) / 'bench_flight'
        flight, messages = bench_bag(bag, args.duration)
        ours = median_rate(read_flight, bag, messages, args.runs)
        base = median_rate(baseline, bag, messages, args.runs)
    print(f'{messages} messages ({args.duration:g} s at {flight.rate:g} Hz, 2 topics)')
    print(f'read_flight:                    {ours:12,.0f} messages/s'
          f'  ({messages / ours:.2f} s)')
    print(f'mcap iter_messages + rosbags:   {base:12,.0f} messages/s'
          f'  ({messages / base:.2f} s)')
    print(f'ratio: {ours / base:.1f}x')


if __name__ == '__main__':
    main()
