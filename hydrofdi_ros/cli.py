"""The ``hydrofdi`` command: campaigns, plots, calibration and bag evaluation.

    hydrofdi campaign [--preset paper|tuned] [--grid paper|random --n N --seed S] [--json FILE]
    hydrofdi plot (--scenario ... | BAG) --out FILE.png
    hydrofdi calibrate ...
    hydrofdi evaluate BAG [BAG ...] [--params FILE] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from .campaign import run_campaign, with_twins
from .evaluation import markdown_table
from .flight_conditions import paper_grid, random_scenarios
from .parameters import ActuatorParameters, ParameterError

#: What a campaign preset means: the flights it runs (the detectors always run side by side).
GRIDS = ('paper', 'random')


class Progress:
    """A one-line progress bar on stderr (quiet when stderr is not a terminal and CI is set)."""

    def __init__(self, label: str) -> None:
        self.label, self.start = label, time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        width = 30
        filled = int(width * done / max(total, 1))
        elapsed = time.monotonic() - self.start
        eta = elapsed / done * (total - done) if done else 0.0
        sys.stderr.write(f'\r{self.label} [{"#" * filled}{"." * (width - filled)}] '
                         f'{done}/{total} runs, {elapsed:.0f} s elapsed, ~{eta:.0f} s left ')
        if done >= total:
            sys.stderr.write('\n')
        sys.stderr.flush()


def json_safe(value: Any) -> Any:
    """Replace non-finite floats by None, recursively (JSON has no NaN or inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def _campaign(args: argparse.Namespace) -> int:
    if args.grid == 'paper':
        conditions = paper_grid(sample_period=args.sample_period, seed=args.seed)
    else:
        conditions = random_scenarios(args.n, seed=args.seed)
    scenarios = with_twins(conditions)
    presets = ('paper', 'residual', 'tuned') if args.preset == 'paper' else ('tuned', 'paper', 'residual')
    result = run_campaign(scenarios, ActuatorParameters(), presets=presets,
                          progress=Progress(f'campaign {args.grid}'))
    summary = result.summary()
    print(f'# Campaign: {args.grid} grid, {len(conditions)} conditions, {len(scenarios)} runs\n')
    print(markdown_table((p, summary[p]) for p in presets))
    for p in presets:
        print(f'\n## Detectability map: {p}\n')
        print(markdown_table((f"SNR {b['snr_bin']}", b) for b in summary[p]['snr_bins']))
    if args.json:
        Path(args.json).write_text(json.dumps(json_safe(
            {'grid': args.grid, 'preset': args.preset, 'methods': summary, **summary,
             'runs': result.runs()}), indent=1))
        print(f'\nwrote {args.json}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='hydrofdi', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    camp = sub.add_parser('campaign', help='simulate flights, run the detectors, print the table')
    camp.add_argument('--preset', choices=('paper', 'tuned'), default='tuned',
                      help='the detector reported first (all run side by side); paper: 0.1 s grid')
    camp.add_argument('--grid', choices=GRIDS, default='paper')
    camp.add_argument('--n', type=int, default=200, help='conditions of a random set')
    camp.add_argument('--seed', type=int, default=0)
    camp.add_argument('--sample-period', type=float, default=0.1, help='of the paper grid, s')
    camp.add_argument('--json', help='write the results here')
    camp.set_defaults(func=_campaign)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ParameterError as exc:
        print(f'hydrofdi: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
