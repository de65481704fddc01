"""The ``hydrofdi`` command: campaigns, plots, calibration and bag evaluation."""
#     hydrofdi campaign [--preset paper|tuned] [--grid paper|random --n N --seed S] [--json FILE]
#                       [--png FILE] [--plant NAME=VALUE ...] [--bound] [--air-data]
#     hydrofdi evaluate BAG [BAG ...] [--params FILE] [--json FILE] [--namespace NS] [--preset P]
#                       [--actuator-id JOINT]      (calibrate and plot take these bag options too)
#     hydrofdi calibrate NOMINAL_BAG [...] [--params FILE] [--namespace NS] --out FILE
#     hydrofdi calibrate --simulate [--plant NAME=VALUE ...] [--sample-period T] --out FILE
#     hydrofdi plot (BAG | --scenario [--seed S --fault-time T ...]) [--params FILE] [--preset P]
#                   --out FILE.png
#
# Errors in the input (a bag, a parameter) are one line ``hydrofdi: <message>``
# on stderr and exit code 2; ``evaluate`` over several bags reports a bad one,
# evaluates the others and exits with 1. See docs/offline.md.
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import fields, replace
from pathlib import Path
from typing import Any, Callable, Sequence

from .bag_reader import BagError
from .calibration import built_in_level_warning
from .campaign import run_campaign, with_twins
from .detector import PRESETS
from .evaluation import markdown_table
from .flight_conditions import paper_grid, random_scenarios
from .measurement import DEFAULT_ACTUATOR_ID
from .offline import (BagEvaluation, calibrate_bags, calibrate_plant, evaluate_bag, find_bags,
                      summary)
from .params_file import ToolParameters, load_tool_parameters, write_parameters
from .parameters import ActuatorParameters, ParameterError
from .plant import PER_FLIGHT_PARAMETER_SPECS, PlantParameters
from .plots import detectability_map, plot_bag, plot_scenario
from .scenario import Scenario

#: What a campaign preset means: the flights it runs (the detectors always run side by side).
GRIDS = ('paper', 'random')
#: The seed of the project's random set (the one docs/results.md reports).
RANDOM_SET_SEED = 7


class Progress:
    """A one-line progress bar on stderr, drawn again in place (a carriage return) each step."""

    #: A bar is unfinished on stderr's last line: a message must start a line of its own.
    unfinished = False

    def __init__(self, label: str, unit: str = 'runs') -> None:
        self.label, self.unit, self.start = label, unit, time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        width = 30
        filled = int(width * done / max(total, 1))
        elapsed = time.monotonic() - self.start
        eta = elapsed / done * (total - done) if done else 0.0
        sys.stderr.write(f'\r{self.label} [{"#" * filled}{"." * (width - filled)}] '
                         f'{done}/{total} {self.unit}, {elapsed:.0f} s elapsed,'
                         f' ~{eta:.0f} s left ')
        if done >= total:
            sys.stderr.write('\n')
        Progress.unfinished = done < total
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


def plant_overrides(assignments: list[str]) -> dict[str, float]:
    """
    Parse ``NAME=VALUE`` plant parameters (a bad one raises ParameterError).

    Only the parsing is here: :class:`PlantParameters` checks the values.
    """
    # The flight's own spread (flow gain, damping, frictions) comes from each scenario.
    names = {f.name for f in fields(PlantParameters)} - set(PER_FLIGHT_PARAMETER_SPECS)
    values = {}
    for item in assignments:
        name, _, text = item.partition('=')
        if name not in names:
            raise ParameterError(f'--plant {item}: no plant parameter {name!r}'
                                 f' (one of {", ".join(sorted(names))})')
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f'--plant {item}: {text!r} is not a number') from None
        try:
            PlantParameters(**{name: value})
        except ParameterError as exc:
            raise ParameterError(f'--plant {item}: {exc}') from None
        values[name] = value
    return values


def _campaign(args: argparse.Namespace) -> int:
    # Each preset's own flights: the paper's grid at 0.1 s, or the project's
    # random set over the whole class (0.1 s and 0.01 s).
    args.grid = args.grid or ('paper' if args.preset == 'paper' else 'random')
    if args.seed is None:
        args.seed = 0 if args.grid == 'paper' else RANDOM_SET_SEED
    if args.grid == 'paper':
        conditions = paper_grid(sample_period=args.sample_period or 0.1, seed=args.seed)
    elif args.sample_period is not None:
        raise ParameterError('--sample-period is for the paper grid: the random set flies'
                             ' 0.1 s and 0.01 s')
    else:
        conditions = random_scenarios(args.n, seed=args.seed)
    scenarios = with_twins(conditions)
    presets = (('paper', 'residual', 'tuned') if args.preset == 'paper'
               else ('tuned', 'paper', 'residual'))
    plant = plant_overrides(args.plant)
    result = run_campaign(scenarios, ActuatorParameters(), presets=presets,
                          progress=Progress(f'campaign {args.grid}'), bound=args.bound,
                          plant=replace(PlantParameters(), **plant),
                          detector_params={'tuned': {'use_dynamic_pressure': args.air_data}})
    presets = tuple(result.scores)
    summary = result.summary()
    on = ', '.join(f'{k} = {v:g}' for k, v in plant.items())
    print(f'# Campaign: {args.grid} grid, {len(conditions)} conditions, {len(scenarios)} runs'
          + (f', plant with {on}' if on else '')
          + (', tuned with air data' if args.air_data else '') + '\n')
    print(markdown_table((p, summary[p]) for p in presets))
    for p in presets:
        print(f'\n## Detectability map: {p}\n')
        print(markdown_table((f"SNR {b['snr_bin']}", b) for b in summary[p]['snr_bins']))
    if args.json:
        Path(args.json).write_text(json.dumps(json_safe(
            {'grid': args.grid, 'preset': args.preset, 'plant': plant, 'air_data': args.air_data,
             'methods': summary, **summary,
             'runs': result.runs()}), indent=1))
        print(f'\nwrote {args.json}')
    if args.png:
        detectability_map(args.png, {p: summary[p] for p in presets},
                          f'Detectability map: {args.grid} grid, {len(scenarios)} runs')
        print(f'wrote {args.png}')
    return 0


#: A bag this long (paired samples) shows its own progress bar.
LARGE_BAG = 100_000


def _large_bag_progress(label: str) -> Callable[[int, int], None]:
    """Return a progress callback that draws only for a large bag."""
    bar = Progress(label, unit='samples')

    def report(done: int, total: int) -> None:
        if total >= LARGE_BAG:
            bar(done, total)
    return report


def _outcome(record: dict[str, Any]) -> str:
    flagged = record['first_alarm_time'] is not None
    if not record['decided']:
        return 'no decision'
    if record['faulty'] is None:
        return 'flagged' if flagged else 'not flagged'
    if record['false_alarm']:
        return 'FALSE ALARM'
    if record['faulty']:
        return 'detected' if record['detected'] else 'MISSED'
    return 'no alarm'


def _fmt(value: float | None, digits: int = 2) -> str:
    return '-' if value is None else f'{value:.{digits}f}'


def bag_table(records: Sequence[dict[str, Any]]) -> str:
    """Markdown table of per-bag evaluation records."""
    lines = ['| bag | samples | Ts (s) | fault (truth, s) | first flag (s) | outcome | t_d (s) |'
             ' online agreement |', '|---|---|---|---|---|---|---|---|']
    for r in records:
        truth = ('no truth' if r['faulty'] is None else _fmt(r['fault_time']) if r['faulty']
                 else 'nominal')
        online = r['online_agreement']
        agree = '-' if online is None else (
            f"{100 * online['fraction']:.2f} % of {online['compared']} ({online['topic']})"
            + (f" (first differs at {online['first_disagreement_time']:.2f} s)"
               if online['first_disagreement_time'] is not None else ''))
        period = '-' if r['sample_period'] is None else f"{r['sample_period']:g}"
        lines.append(f"| {r['bag']} | {r['samples']} | {period} | {truth} |"
                     f" {_fmt(r['first_alarm_time'])} | {_outcome(r)} |"
                     f" {_fmt(r['detection_time'])} | {agree} |")
    return '\n'.join(lines)


def _error(message: object) -> None:
    if Progress.unfinished:      # not on the bar's line (it is drawn again below)
        sys.stderr.write('\n')
        Progress.unfinished = False
    print(f'hydrofdi: {message}', file=sys.stderr)


def _evaluate(args: argparse.Namespace) -> int:
    params = _tool_parameters(args)
    bags = find_bags(args.bags)
    overall = Progress('evaluate', unit='bags') if len(bags) > 1 else None
    done: list[BagEvaluation] = []
    failed: list[dict[str, str]] = []
    for i, bag in enumerate(bags):
        try:
            done.append(evaluate_bag(bag, params, args.namespace, _large_bag_progress(bag.name)))
        except (BagError, ParameterError) as exc:
            _error(exc)
            failed.append({'bag': bag.name, 'path': str(bag), 'error': str(exc)})
        if overall:
            overall(i + 1, len(bags))
    records = [e.to_dict() for e in done]
    total = summary(done, failed=len(failed))
    if records:
        print(f'# Offline evaluation: {len(records)} bag(s), preset {params.preset}\n')
        print(bag_table(records))
    if len(records) > 1:
        print('\n## Over the bags with ground truth\n')
        print(markdown_table([(f"{total['scored_bags']} bags", total)]))
    for record in records:
        for warning in record['warnings']:
            _error(f'warning: {warning}')
    if args.json:
        Path(args.json).write_text(json.dumps(json_safe(
            {'preset': params.preset, 'parameters': params.to_flat(), 'bags': records,
             'failed': failed, 'summary': total}), indent=1))
        print(f'\nwrote {args.json}')
    if not records:
        return 2
    return 1 if failed else 0


def _calibrate(args: argparse.Namespace) -> int:
    params = _tool_parameters(args)
    if bool(args.bags) == args.simulate:
        raise ParameterError('calibrate takes NOMINAL_BAG(s) or --simulate (one of them)')
    if args.simulate:
        if args.n < 1 or not args.sample_period > 0.0:
            raise ParameterError(f'--n {args.n} and --sample-period {args.sample_period:g}:'
                                 ' at least one flight and a positive period')
        plant = plant_overrides(args.plant)
        print(f'hydrofdi calibrate: {args.n} simulated nominal flights at {args.sample_period:g} s'
              + (', plant with ' + ', '.join(f'{k} = {v:g}' for k, v in plant.items())
                 if plant else ''), flush=True)
        values = calibrate_plant(params, args.sample_period, replace(PlantParameters(), **plant),
                                 args.n, args.seed)
        source = (f'{args.n} simulated nominal flights (seed {args.seed})'
                  + ''.join(f'\n  --plant {k}={v:g}' for k, v in plant.items()))
    else:
        if args.plant:
            raise ParameterError('--plant goes with --simulate (bags bring their own plant)')
        bags = find_bags(args.bags)
        values = calibrate_bags(bags, params, args.namespace,
                                Progress('calibrate', unit='bags') if len(bags) > 1 else None)
        source = f'{len(bags)} nominal bag(s):\n' + '\n'.join(f'  {b}' for b in bags)
    if params.actuator_id != DEFAULT_ACTUATOR_ID:      # the joint the bags were read by
        values = {**values, 'actuator_id': params.actuator_id}
    write_parameters(args.out, values, comment=f'hydrofdi calibrate: thresholds from {source}')
    thresholds = ', '.join(f'{k} = {v:.6g}' for k, v in values.items() if k.endswith('threshold'))
    print(f"sample_period = {values['sample_period']:g} s: {thresholds}")
    warning = built_in_level_warning(values['tuned_threshold'], values['sample_period'])
    if warning:
        print(warning)
    print(f'wrote {args.out}')
    return 0


#: Scenario fields settable on the command line of ``plot --scenario``.
SCENARIO_FIELDS = {f.name: f for f in fields(Scenario)}


def _plot(args: argparse.Namespace) -> int:
    params = _tool_parameters(args)
    if args.scenario == (args.bag is not None):
        raise ParameterError('plot takes a BAG or --scenario (one of them)')
    if args.scenario:
        scenario = Scenario.from_mapping({name: getattr(args, name) for name in SCENARIO_FIELDS
                                          if getattr(args, name) is not None})
        plot_scenario(args.out, scenario, params)
    else:
        (bag,) = find_bags([args.bag])
        evaluation = evaluate_bag(bag, params, args.namespace, _large_bag_progress(bag.name))
        plot_bag(args.out, evaluation)
    print(f'wrote {args.out}')
    return 0


def _tool_parameters(args: argparse.Namespace) -> ToolParameters:
    """Return the parameter file's parameters, with the command line's preset and actuator_id."""
    loaded = load_tool_parameters(args.params)
    for warning in loaded.warnings:
        _error(f'warning: {warning}')
    flat = loaded.to_flat()
    given = {'preset': getattr(args, 'preset', None), 'actuator_id': args.actuator_id}
    return ToolParameters.from_flat({**flat, **{k: v for k, v in given.items() if v is not None}},
                                    source='the command line')


def _add_bag_options(parser: argparse.ArgumentParser, preset: bool = True) -> None:
    parser.add_argument('--params', help='ROS 2 parameter file (actuator and detector parameters)')
    parser.add_argument('--namespace', help='the actuator namespace, in a bag that holds several')
    parser.add_argument('--actuator-id', metavar='JOINT',
                        help='the actuator\'s joint, in JointState messages of several joints'
                        ' (default: the file\'s actuator_id, else actuator)')
    if preset:
        parser.add_argument('--preset', choices=PRESETS,
                            help='detector preset (default: the file\'s, else tuned)')


def _output(text: str) -> str:
    """Check an output file's path: its folder must exist and be writable (before the work)."""
    folder = Path(text).expanduser().resolve().parent
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f'cannot write {text}: no folder {folder}')
    if not os.access(folder, os.W_OK):
        raise argparse.ArgumentTypeError(f'cannot write {text}: {folder} is not writable')
    return text


def _count(text: str) -> int:
    """Read a number of flights: at least 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be at least 1, got {value}')
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='hydrofdi', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    camp = sub.add_parser('campaign', help='simulate flights, run the detectors, print the table')
    camp.add_argument('--preset', choices=('paper', 'tuned'), default='tuned',
                      help='the detector reported first (all run side by side); paper: 0.1 s grid')
    camp.add_argument('--grid', choices=GRIDS, default=None,
                      help='the flights (default: paper for --preset paper, random for tuned)')
    camp.add_argument('--n', type=_count, default=300, help='conditions of a random set')
    camp.add_argument('--seed', type=int, default=None,
                      help=f'of the flights (default: 0 for the grid, {RANDOM_SET_SEED} random)')
    camp.add_argument('--sample-period', type=float, default=None,
                      help='of the paper grid, s (default 0.1; the random set flies both'
                      ' 0.1 and 0.01 s)')
    camp.add_argument('--json', type=_output, help='write the results here')
    camp.add_argument('--png', type=_output, help='write the detectability map (PNG) here')
    camp.add_argument('--plant', action='append', default=[], metavar='NAME=VALUE',
                      help='a parameter of the full plant model (PlantParameters, SI units), to'
                      ' test on a plant the detector was not tuned to; repeatable')
    camp.add_argument('--bound', action='store_true',
                      help='also report the known-signature bound (an oracle test at the tuned'
                      ' threshold; doubles the simulation time)')
    camp.add_argument('--air-data', action='store_true',
                      help='give the tuned detector each flight\'s dynamic pressure'
                      ' (use_dynamic_pressure; with --plant load_rate=R it changes)')
    camp.set_defaults(func=_campaign)

    ev = sub.add_parser('evaluate', help='run the detector over recorded bags and score it')
    ev.add_argument('bags', nargs='+', metavar='BAG',
                    help='a bag (directory or .mcap file) or a folder of bags')
    _add_bag_options(ev)
    ev.add_argument('--json', type=_output, help='write the results here')
    ev.set_defaults(func=_evaluate)

    cal = sub.add_parser('calibrate', help='thresholds from nominal bags (or simulated nominal'
                         ' flights on a plant model), as a parameter file')
    cal.add_argument('bags', nargs='*', metavar='NOMINAL_BAG',
                     help='a nominal bag (directory or .mcap file) or a folder of them')
    _add_bag_options(cal, preset=False)
    sim = cal.add_argument_group('simulated, instead of bags: the built-in calibration on a plant')
    sim.add_argument('--simulate', action='store_true',
                     help='calibrate on simulated nominal flights instead of bags')
    sim.add_argument('--plant', action='append', default=[], metavar='NAME=VALUE',
                     help='a parameter of the full plant model (PlantParameters, SI units);'
                     ' repeatable')
    sim.add_argument('--sample-period', type=float, default=0.1, help='s (default 0.1)')
    sim.add_argument('--n', type=_count, default=60, help='nominal flights (default 60)')
    sim.add_argument('--seed', type=int, default=9001, help='seed of the flights (default 9001,'
                     ' which the campaigns do not use)')
    cal.add_argument('--out', type=_output, required=True, help='the parameter file to write')
    cal.set_defaults(func=_calibrate)

    plot = sub.add_parser('plot', help="the paper's Fig. 2 and Fig. 3 of a bag or a simulation")
    plot.add_argument('bag', nargs='?', metavar='BAG', help='a bag (directory or .mcap file)')
    plot.add_argument('--scenario', action='store_true',
                      help='simulate a flight (and its nominal twin) instead')
    _add_bag_options(plot)
    plot.add_argument('--out', type=_output, required=True, help='the PNG to write')
    scen = plot.add_argument_group('scenario (with --scenario; defaults of scenario.py)')
    for name, f in SCENARIO_FIELDS.items():
        scen.add_argument('--' + name.replace('_', '-'), type=type(f.default), dest=name)
    plot.set_defaults(func=_plot)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, BagError) as exc:
        _error(exc)
        return 2
    except OSError as exc:          # an output that could not be written after all
        _error(f'{exc.strerror}: {exc.filename}' if exc.filename else exc)
        return 1


if __name__ == '__main__':
    sys.exit(main())
