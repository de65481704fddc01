"""
Run rows of the false-alarm battery (docs/results.md) with the tuned preset.

A row is a random set (``random:SEED``) or the paper grid (``grid:PERIOD``),
on our plant or on one of the named other plants (``random:97:P12``), with
plant parameters after them (``random:7:load_rate=-0.01``; a bare number is a
sensor bias, ``random:7:+3e-5``), each
condition flown faulty and as its nominal twin, like ``hydrofdi campaign``
but with the tuned detector alone. ``--plant NAME=VALUE`` adds plant
parameters (a sensor bias, a load rate), ``--air-data`` gives the detector
the dynamic pressure, ``--bound`` scores the known-signature bound too. One
JSON line per row goes to ``--out``: the table's columns and every run's
first alarm, so that two detectors can be compared run by run.

The SNR of a run is its signature before the fault; what a detection can
use is the signature after it. Each faulty run also gets its evidence: the
root sum of squares, in noise standard deviations, of what the fault changes
on the rod over the EVIDENCE_WINDOW after it (the noise-free faulty flight
against its nominal twin, which has the same commands); the column
``by_evidence`` counts the runs within 10 s by that evidence.

    python scripts/battery.py random:7 grid:0.01:P1 --out rows.jsonl
    python scripts/battery.py --all --lane 0 --lanes 2 --out lane0.jsonl
    python scripts/battery.py --falls --air-data --out falls.jsonl

``--markdown FILE...`` runs nothing: it prints the rows of the files (a later
line of a row replaces an earlier one) as the tables of docs/results.md, in
the order of ``--all``, ``--falls`` or the specs (before ``--markdown``) when
given; with ``--compare OLD...``, each row's columns before and after instead; with
``--targets``, per target of the issue, the rows that meet it and those that do not.

    python scripts/battery.py --markdown lane0.jsonl lane1.jsonl --all
    python scripts/battery.py --markdown new.jsonl --compare old.jsonl
    python scripts/battery.py --markdown lane0.jsonl lane1.jsonl --all --targets
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hydrofdi_ros.campaign import run_campaign, with_twins
from hydrofdi_ros.cli import plant_overrides
from hydrofdi_ros.evaluation import REQUIREMENT, RunScore, summarise
from hydrofdi_ros.flight_conditions import paper_grid, random_scenarios
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.plant import PlantParameters

#: The other plants of the battery (PlantParameters fields, SI units).
PLANTS = {
    'P1': dict(bulk_modulus=0.6e9, seal_friction=300.0),
    'P2': dict(leakage=1e-13),
    'P3': dict(servo_time_constant=8e-3, surface_mass=2500.0),
    'P4': dict(chamber_volume=1.4e-4, seal_friction=150.0),
    'P5': dict(servo_time_constant=5e-3, leakage=5e-14, seal_friction=200.0, rod_mass=20.0),
    'P6': dict(servo_time_constant=3e-3, bulk_modulus=0.9e9, leakage=3e-14,
               seal_friction=100.0, surface_mass=1500.0),
    'P7': dict(servo_time_constant=1e-3, bulk_modulus=1.5e9, chamber_volume=5e-5,
               leakage=2e-14, seal_friction=400.0, surface_mass=600.0, rod_mass=15.0),
    'P8': dict(servo_time_constant=4e-3, bulk_modulus=0.8e9, chamber_volume=9e-5,
               leakage=4e-14, seal_friction=250.0, surface_mass=1200.0, rod_mass=12.0),
    'P9': dict(servo_time_constant=6e-3, bulk_modulus=1.0e9, chamber_volume=1.1e-4,
               leakage=6e-14, seal_friction=350.0, surface_mass=2000.0, rod_mass=18.0),
    'P10': dict(servo_time_constant=2.5e-3, bulk_modulus=0.7e9, chamber_volume=8e-5,
                leakage=8e-14, seal_friction=450.0, surface_mass=1000.0, rod_mass=25.0),
    'P11': dict(servo_time_constant=7e-3, chamber_volume=6e-5, leakage=1.5e-13,
                seal_friction=120.0, surface_mass=1800.0),
    'P12': dict(servo_time_constant=1.5e-3, bulk_modulus=0.5e9, chamber_volume=1.2e-4,
                seal_friction=500.0, rod_mass=30.0),
    'P13': dict(servo_time_constant=3.5e-3, bulk_modulus=0.75e9, chamber_volume=8.5e-5,
                leakage=2.5e-14, seal_friction=200.0, surface_mass=1400.0, rod_mass=14.0),
    'P14': dict(servo_time_constant=4.5e-3, bulk_modulus=0.85e9, chamber_volume=7.5e-5,
                leakage=7e-14, seal_friction=300.0, surface_mass=1600.0, rod_mass=16.0),
    'P15': dict(servo_time_constant=5.5e-3, bulk_modulus=0.95e9, chamber_volume=9.5e-5,
                leakage=4.5e-14, seal_friction=220.0, surface_mass=1700.0, rod_mass=22.0),
    'P16': dict(servo_time_constant=3e-3, bulk_modulus=1.4e9, chamber_volume=6e-5,
                leakage=3e-14, seal_friction=150.0, surface_mass=1100.0, rod_mass=15.0),
}

#: The battery's rows, in the order of docs/results.md (sensor-bias rows: ``+bias``).
ALL_ROWS = (
    'random:7 random:11 random:13 random:17 random:23 random:7:P1 random:7:P2 random:7:P3 '
    'random:17:P4 random:23:P5 grid:0.1 grid:0.1:P1 grid:0.1:P2 grid:0.1:P3 grid:0.1:P4 '
    'grid:0.1:P5 grid:0.01 grid:0.01:P1 grid:0.01:P2 grid:0.01:P3 grid:0.01:P4 grid:0.01:P5 '
    'random:31 random:31:P7 random:29 random:29:P6 random:7:+3e-5 random:7:-3e-5 '
    'grid:0.1:P7 grid:0.01:P7 grid:0.1:P6 grid:0.01:P6 random:37 random:37:P8 grid:0.1:P8 '
    'grid:0.01:P8 random:41 random:43:P9 grid:0.1:P9 grid:0.01:P9 random:47 random:53 '
    'random:59 random:61:P10 grid:0.1:P10 grid:0.01:P10 random:67 random:71 random:73:P10 '
    'random:79:P9 random:83 random:89:P11 random:97:P12 random:7:P12 grid:0.1:P12 '
    'grid:0.01:P12 random:101:P13 grid:0.01:P13 random:107 random:103 random:109 random:113 '
    'random:127 random:131:P5 random:137 random:139 random:149:P14 grid:0.01:P14 random:151 '
    'random:157 random:167 random:173 random:179:P15 grid:0.01:P15 random:191 random:193 '
    'random:197:P16 grid:0.01:P16 random:199 random:211 random:223 random:227 random:199:P5 '
    'random:211:P9 random:223:P14 random:227:P3 random:229 random:233 random:239:P7 '
    'random:241:P11 random:251 random:257 random:263:P13 random:269:P15 random:271 '
    'random:277 random:281:P12 random:283:P11 random:289 random:293 random:307 random:311 '
    'random:313 random:317 random:331 random:337 random:347:P12 random:349:P13 random:353 '
    'random:359 random:367:P14 random:373 random:379:P12 random:383:P10 random:389 random:397 '
    'random:401 random:409 random:419 random:421 random:431 random:433:P12 random:439:P13 '
    'random:443:P16 random:449 random:457 random:461 random:463 random:467:P11 random:479:P14 '
    'random:487 random:491 random:499 random:503 random:509 random:521 random:523 random:541 '
    'random:547:P1 random:557:P4 random:563:P8 random:569:P15 random:571 random:577 random:587 '
    'random:593 random:599 random:601 random:607 random:613 random:617:P3 random:619:P6 '
    'random:631:P13 random:641:P16 random:739 random:743 random:751 random:757 random:761 '
    'random:769 random:773:P2 random:787:P5 random:797:P7 random:809:P9 random:811:P10 '
    'random:821:P14'
    ).split()

#: The rows of loads that change during a flight (docs/results.md), run with the learnt
#: load rate and with ``--air-data``.
FALLS = (
    'random:7:load_rate=-0.01 random:7:load_rate=0.01 random:7:load_rate=-0.005 '
    'random:11:load_rate=-0.005 grid:0.01:load_rate=-0.005 grid:0.01:load_rate=-0.01 '
    'random:11:load_rate=-0.01 random:7:load_rate=-0.015 random:163:load_rate=-0.01 '
    'random:181:load_rate=-0.015 random:181:load_rate=-0.02 grid:0.01:load_rate=-0.015 '
    'random:7:P1:load_rate=-0.01 random:653:load_rate=-0.01 random:659:load_rate=-0.01 '
    'random:661:load_rate=-0.01 random:673:load_rate=-0.01 random:709:load_rate=-0.01 '
    'random:719:load_rate=-0.01 random:727:load_rate=-0.01 random:733:load_rate=-0.01 '
    'random:677:load_rate=-0.005 random:683:load_rate=-0.005 random:691:load_rate=-0.005 '
    'random:701:load_rate=-0.005').split()


#: The window after a fault over which a run's evidence is summed (s), and the bands of
#: evidence the column ``by_evidence`` counts (noise standard deviations).
EVIDENCE_WINDOW = REQUIREMENT
EVIDENCE_BANDS = ((0.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, math.inf))
#: The SNR bins the evidence is counted in, and their names in the markdown tables.
EVIDENCE_SNR_BINS = {(5.0, 10.0): '5 ≤ SNR < 10', (10.0, math.inf): 'SNR ≥ 10'}

#: How the markdown tables name each plant parameter (SI value), in the docs' order.
PLANT_LABELS = {
    'servo_time_constant': lambda v: f'servo lag {v * 1e3:g} ms',
    'bulk_modulus': lambda v: f'bulk modulus {round(v / 1e9, 3)} GPa',
    'chamber_volume': lambda v: f'chamber {scientific(v)} m³',
    'leakage': lambda v: f'leakage {v / PlantParameters().leakage:g}x',
    'seal_friction': lambda v: f'seal friction {v:g} N',
    'surface_mass': lambda v: f'surface {v:g} kg',
    'rod_mass': lambda v: f'rod {v:g} kg',
    'sensor_bias': lambda v: f'sensor bias {v * 1e6:+g} µm',
    'sensor_scale': lambda v: f'sensor scale {v * 100:+g} %',
    'load_rate': lambda v: (f"load {'falling' if v < 0 else 'rising'} {abs(v) * 100:g} %/s "
                            f'(`load_rate={v:g}`)'),
}
#: The issue's targets over SNR >= 10 (mean and max detection time, s) and 5 <= SNR < 10 (share
#: within 10 s).
TARGET_MEAN = 3.9
TARGET_MAX = 8.7
TARGET_SHARE = 0.95
#: The columns of the battery's table.
BATTERY_COLUMNS = ('set', 'plant', 'false alarms', 'SNR ≥ 10 within 10 s',
                   'mean / max t_d, SNR ≥ 10', '5 ≤ SNR < 10 within 10 s',
                   'peak S/level before any fault, longest above')


def parse_row(spec: str, n: int = 300) -> tuple[list, dict[str, float]]:
    """Return the conditions (``n`` of a random set) and the plant overrides of a row spec."""
    kind, value, *rest = spec.split(':')
    conditions = (random_scenarios(n, seed=int(value)) if kind == 'random'
                  else paper_grid(sample_period=float(value)))
    plant: dict[str, float] = {}
    for part in rest:
        if part in PLANTS:
            plant.update(PLANTS[part])
        elif '=' in part:
            plant.update(plant_overrides([part]))
        else:
            plant['sensor_bias'] = float(part)
    return conditions, plant


def above_longest(t: np.ndarray, above: np.ndarray) -> float:
    """Longest time of consecutive samples with ``above`` true (s)."""
    best = run = 0
    for flag in above:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best * float(t[1] - t[0])


def run_row(spec: str, extra: dict[str, float], air_data: bool, n: int = 300,
            bound: bool = False) -> dict:
    """Run one row (``n`` conditions of a random set): its columns and each run's outcome."""
    conditions, plant = parse_row(spec, n)
    plant = {**plant, **extra}
    scenarios = with_twins(conditions)
    peaks: dict[int, tuple[float, float]] = {}
    # Each condition's noise-free flights over the window after its fault: faulty, nominal.
    after: dict[int, dict[bool, np.ndarray]] = {}

    def observe(idx, batch, flights, x_m, outputs) -> None:
        # The highest S / level before any fault, and the longest time above the level.
        out = outputs['tuned']
        for j, (i, s) in enumerate(zip(idx, batch)):
            before = flights.t < s.fault_time if s.faulty else np.ones(flights.t.size, bool)
            ratio = np.nan_to_num(out['residual'][j] / out['level'][j])[before]
            peaks[i] = (float(ratio.max(initial=0.0)), above_longest(flights.t, ratio > 1.0))
            fault = scenarios[i - i % 2]    # the condition's faulty flight (see with_twins)
            if fault.faulty:
                window = ((flights.t >= fault.fault_time)
                          & (flights.t < fault.fault_time + EVIDENCE_WINDOW))
                after.setdefault(i // 2, {})[s.faulty] = flights.true_position[j][window]

    result = run_campaign(scenarios, ActuatorParameters(), presets=('tuned',),
                          detector_params={'tuned': {'use_dynamic_pressure': air_data}},
                          plant=replace(PlantParameters(), **plant), observe=observe,
                          bound=bound)
    runs = []
    for i, (s, sc) in enumerate(zip(scenarios, result.scores['tuned'])):
        flights = after.get(i // 2) if s.faulty else None
        runs.append(dict(
            index=i, condition=i // 2, faulty=sc.faulty, fault_time=sc.fault_time,
            alarm=sc.first_alarm_time, snr=sc.snr, peak=peaks[i][0], above=peaks[i][1],
            evidence=(float(np.sqrt(np.sum((flights[True] - flights[False]) ** 2))
                            / s.noise_std) if flights else None),
            **({'bound': result.scores['bound'][i].first_alarm_time} if bound else {})))
    return summarise_row(spec, plant, air_data, runs)


def within_requirement(runs: list[dict], alarm: str = 'alarm') -> int:
    """Return how many of the faulty ``runs`` are detected within 10 s (first alarm ``alarm``)."""
    table = summarise([RunScore(r['faulty'], r['fault_time'], r[alarm], r['snr'])
                       for r in runs if r['faulty']])
    return round((table['within_requirement_rate'] or 0.0) * table['faulty_runs'])


def evidence_cells(runs: list[dict]) -> dict[tuple[tuple, tuple], list[dict]]:
    """Return the faulty ``runs`` by SNR bin (SNR >= 5) and band of evidence, empty cells too."""
    return {((lo, hi), (e_lo, e_hi)): [r for r in runs if r['faulty'] and lo <= r['snr'] < hi
                                       and e_lo <= r['evidence'] < e_hi]
            for lo, hi in EVIDENCE_SNR_BINS for e_lo, e_hi in EVIDENCE_BANDS}


def by_evidence(runs: list[dict]) -> dict[str, str]:
    """
    Count the faulty runs with SNR >= 5 within 10 s, by SNR bin and band of evidence.

    ``{'5-10, 10-20': '4/7'}``; with the bound, when scored, ``'4/7, bound 6'``.
    """
    table = {}
    for ((lo, hi), (e_lo, e_hi)), cell in evidence_cells(runs).items():
        if cell:
            text = f'{within_requirement(cell)}/{len(cell)}'
            if 'bound' in cell[0]:
                text += f", bound {within_requirement(cell, 'bound')}"
            table[f'{lo:g}-{hi:g}, {e_lo:g}-{e_hi:g}'] = text
    return table


def summarise_row(spec: str, plant: dict, air_data: bool, runs: list[dict]) -> dict:
    """Return the battery's columns over ``runs``, scored as the campaign scores them."""
    scores = [RunScore(r['faulty'], r['fault_time'], r['alarm'], r['snr']) for r in runs]

    def within(lo: float, hi: float) -> str:
        cell = [r for r in runs if r['faulty'] and lo <= r['snr'] < hi]
        return f'{within_requirement(cell)}/{len(cell)}'

    high = summarise([sc for sc in scores if sc.faulty and sc.snr >= 10.0])
    peak = max(runs, key=lambda r: r['peak'])
    longest = max(runs, key=lambda r: r['above'])
    return dict(spec=spec, plant=plant, air_data=air_data,
                false_alarms=f"{summarise(scores)['false_alarms']} / {len(runs)}",
                snr10=within(10.0, math.inf),
                mean_max=(f"{high['mean_detection_time']:.2f} / {high['max_detection_time']:.2f} s"
                          if high['mean_detection_time'] is not None else '-'),
                snr5=within(5.0, 10.0),
                peak=f"{peak['peak']:.2f}" + (
                    f" (condition {peak['condition']}), {longest['above']:.2f} s "
                    f"(condition {longest['condition']})" if peak['peak'] > 1.0 else ''),
                by_evidence=by_evidence(runs), runs=runs)


def scientific(value: float) -> str:
    """Write ``value`` as the docs do: ``1.4e-4``."""
    exponent = math.floor(math.log10(value))
    return f'{value / 10 ** exponent:g}e{exponent}'


def row_key(row: dict) -> tuple[str, str, bool]:
    """Return what makes a row the same row in another file: its spec, plant and air data."""
    return row['spec'], json.dumps(row['plant'], sort_keys=True), row['air_data']


def read_rows(paths: list[Path]) -> list[dict]:
    """Read the rows of JSON lines files, a later line of a row replacing an earlier one."""
    rows: dict[tuple[str, str, bool], dict] = {}
    for path in paths:
        for line in path.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                rows[row_key(row)] = row    # keeps the place of the row's first line
    return list(rows.values())


def set_label(spec: str) -> str:
    """Name a row's set as the docs do: ``random seed 7``, ``paper grid 0.01 s``."""
    kind, value, *_ = spec.split(':')
    return f'random seed {value}' if kind == 'random' else f'paper grid {value} s'


def plant_parts(row: dict) -> tuple[str | None, list[str], list[str]]:
    """Return a row's plant name, its parameters' labels, and those of the parameters added."""
    name = next((part for part in row['spec'].split(':')[2:] if part in PLANTS), None)
    named = PLANTS.get(name, {})
    extra = {k: v for k, v in row['plant'].items() if named.get(k) != v}

    def labels(values: dict[str, float]) -> list[str]:
        return [PLANT_LABELS[k](values[k]) for k in PLANT_LABELS if k in values]

    return name, labels(named), labels(extra)


def plant_label(row: dict) -> str:
    """Name a row's plant as the docs do: ``ours``, ``P1: bulk modulus 0.6 GPa, ...``."""
    name, named, extra = plant_parts(row)
    text = f"{name}: {', '.join(named)}" if name else 'ours'
    if extra:
        text += ('; ' if name else ', ') + ', '.join(extra)
    return text + (', air data' if row['air_data'] else '')


def counts(cell: str) -> tuple[int, int]:
    """Read a column's ``'18/19'`` or ``'0 / 600'``."""
    hits, total = cell.split('/')
    return int(hits), int(total)


def summed(rows: list[dict], column: str) -> tuple[int, int]:
    """Sum a column's counts over ``rows``."""
    pairs = [counts(row[column]) for row in rows]
    return sum(p[0] for p in pairs), sum(p[1] for p in pairs)


def share(rows: list[dict], column: str) -> str:
    """Return a column's counts summed over ``rows``, with their share: ``'18/19 (94.7 %)'``."""
    hits, total = summed(rows, column)
    return f'{hits}/{total}' + (f' ({100 * hits / total:.1f} %)' if total else '')


def plural(n: int, word: str) -> str:
    """Return ``'1 row'``, ``'2 rows'``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def thousands(n: int) -> str:
    """Write ``n`` as the docs do: ``75 744``."""
    return f'{n:,}'.replace(',', ' ')


def table(header: tuple[str, ...] | list[str], lines: list[list[str]]) -> str:
    """Return a markdown table."""
    return '\n'.join(f"| {' | '.join(cells)} |"
                     for cells in [list(header), ['---'] * len(header), *lines])


def battery_table(rows: list[dict]) -> str:
    """Return the battery's table of ``rows``, false alarms in bold where there are any."""
    return table(BATTERY_COLUMNS, [
        [set_label(row['spec']), plant_label(row),
         row['false_alarms'] if counts(row['false_alarms'])[0] == 0
         else f"**{row['false_alarms']}**",
         row['snr10'], row['mean_max'], row['snr5'], row['peak']] for row in rows])


def totals(rows: list[dict]) -> str:
    """Return the false alarms and the runs within 10 s summed over ``rows``."""
    alarms, runs = summed(rows, 'false_alarms')
    hit_rows = sum(counts(row['false_alarms'])[0] > 0 for row in rows)
    return (f"{plural(alarms, 'false alarm')} in {thousands(runs)} runs, on {hit_rows} "
            f"of {plural(len(rows), 'row')}; SNR ≥ 10 within 10 s {share(rows, 'snr10')}, "
            f"5 ≤ SNR < 10 within 10 s {share(rows, 'snr5')}")


def evidence_tables(rows: list[dict]) -> str:
    """Return the runs within 10 s by evidence, tuned / bound, summed over ``rows`` and per row."""
    def cell(runs: list[dict], sep: str) -> str:
        return (f"{within_requirement(runs)}{sep}{within_requirement(runs, 'bound')} "
                f'of {len(runs)}' if runs else '-')

    def band(lo: float, hi: float) -> str:
        return f'< {hi:g}' if lo == 0.0 else f'≥ {lo:g}' if hi == math.inf else f'{lo:g}-{hi:g}'

    cells = evidence_cells([r for row in rows for r in row['runs']])
    summed_lines = [[f'{name} ({sum(len(cells[snr, b]) for b in EVIDENCE_BANDS)} runs)',
                     *(cell(cells[snr, b], ' / ') for b in EVIDENCE_BANDS)]
                    for snr, name in EVIDENCE_SNR_BINS.items()]
    per_row = []
    for row in rows:
        label, row_cells = plant_label(row), evidence_cells(row['runs'])
        per_row.append([set_label(row['spec']) + ('' if label == 'ours' else f', {label}'),
                        *(', '.join(cell(row_cells[snr, b], '/') for b in EVIDENCE_BANDS)
                          for snr in EVIDENCE_SNR_BINS)])
    bands = [band(*b) for b in EVIDENCE_BANDS]
    return (f'Runs within 10 s, tuned / bound, by evidence over {len(rows)} rows:\n\n'
            + table(['SNR', f'evidence {bands[0]}', *bands[1:]], summed_lines)
            + '\n\nPer row (same bands):\n\n'
            + table(['row', *EVIDENCE_SNR_BINS.values()], per_row))


def short_label(row: dict) -> str:
    """Name a row in a list: ``seed 7``, ``grid 0.01 s P12``, ``seed 7 (sensor bias +30 µm)``."""
    kind, value, *_ = row['spec'].split(':')
    name, _, extra = plant_parts(row)
    extra += ['air data'] if row['air_data'] else []
    return (f'seed {value}' if kind == 'random' else f'grid {value} s') + (
        f' {name}' if name else '') + (f" ({', '.join(extra)})" if extra else '')


def mean_max(row: dict) -> tuple[float, float] | None:
    """Read a row's SNR >= 10 mean and max detection time (s), None without a detection."""
    return None if row['mean_max'] == '-' else tuple(
        float(v) for v in row['mean_max'].removesuffix(' s').split(' / '))


def targets(rows: list[dict]) -> str:
    """Return, per target of the issue, the rows that meet it and those that do not."""
    def listed(chosen: list[dict], cell) -> str:
        return ', '.join(f'{short_label(row)} {cell(row)}' for row in chosen) or 'none'

    def column_target(column: str, met, name: str) -> str:
        good = [row for row in rows if met(*counts(row[column]))]
        bad = [row for row in rows if not met(*counts(row[column]))]
        ours = [row for row in rows if not row['plant']]
        return (f"- **{name}**: met on {len(good)} of {plural(len(rows), 'row')} "
                f"({listed(good, lambda row: row[column])}); over all rows {share(rows, column)}"
                + (f', on our plant {share(ours, column)}' if ours else '')
                + f'. Not met: {listed(bad, lambda row: row[column])}.')

    alarms = [row for row in rows if counts(row['false_alarms'])[0] > 0]
    hits, runs = summed(rows, 'false_alarms')
    lines = [f"- **0 false alarms**: met on {len(rows) - len(alarms)} of "
             f"{plural(len(rows), 'row')} ({plural(hits, 'false alarm')} in "
             f'{thousands(runs)} runs). Not met: '
             f"{listed(alarms, lambda row: row['false_alarms'])}.",
             column_target('snr10', lambda hits, total: hits == total,
                           '100 % of SNR ≥ 10 within 10 s'),
             column_target('snr5', lambda hits, total: hits >= TARGET_SHARE * total,
                           f'≥ {100 * TARGET_SHARE:g} % of 5 ≤ SNR < 10 within 10 s')]
    timed = [row for row in rows if mean_max(row)]
    for i, limit, name in ((0, TARGET_MEAN, 'mean'), (1, TARGET_MAX, 'max')):
        ranked = sorted(timed, key=lambda row: mean_max(row)[i])
        good = [row for row in ranked if mean_max(row)[i] <= limit]
        bad = [row for row in ranked if mean_max(row)[i] > limit]
        cell = (lambda row, i=i: f'{mean_max(row)[i]:.2f} s')
        lines.append(f"- **{name} ≤ {limit:g} s over SNR ≥ 10**: met on {len(good)} of "
                     f"{plural(len(rows), 'row')} ({listed(good, cell)}). Not met: "
                     f'{listed(bad, cell)}'
                     + (f"; no detection on {plural(len(rows) - len(timed), 'row')}"
                        if len(timed) < len(rows) else '') + '.')
    return '\n'.join(lines)


def comparison(rows: list[dict], old_rows: list[dict]) -> str:
    """Return each of ``rows`` before (``old_rows``) and after, and the sums over them."""
    old = {row_key(row): row for row in old_rows}
    pairs = [(old[row_key(row)], row) for row in rows if row_key(row) in old]
    lines, shorter, longer = [], 0, 0
    for before, after in pairs:
        means = [row['mean_max'].split(' / ')[0] for row in (before, after)]
        if '-' not in means:
            shorter += float(means[1]) < float(means[0])
            longer += float(means[1]) > float(means[0])
        lines.append([set_label(after['spec']), plant_label(after),
                      *(f'{before[c]} → {after[c]}' for c in ('false_alarms', 'snr10')),
                      ' → '.join(means) + ' s', f"{before['snr5']} → {after['snr5']}"])
    sums = [' → '.join('{}/{}'.format(*summed(side, c)) for side in zip(*pairs)) if pairs else '-'
            for c in ('false_alarms', 'snr10', 'snr5')]
    return (table(['set', 'plant', 'false alarms', 'SNR ≥ 10 within 10 s', 'mean t_d, SNR ≥ 10',
                   '5 ≤ SNR < 10 within 10 s'], lines)
            + f"\n\n{plural(len(pairs), 'row')}: false alarms {sums[0]}, SNR ≥ 10 within 10 s "
            f"{sums[1]}, 5 ≤ SNR < 10 within 10 s {sums[2]}; the SNR ≥ 10 mean shorter on "
            f"{plural(shorter, 'row')}, longer on {longer}"
            + (f"; {plural(len(rows) - len(pairs), 'row')} not in the old files"
               if len(pairs) < len(rows) else ''))


def markdown(rows: list[dict], old_rows: list[dict] | None = None,
             by_target: bool = False) -> str:
    """
    Return the tables of ``rows`` (docs/results.md).

    Or their comparison with ``old_rows``, or (``by_target``) their standing against each
    target of the issue.
    """
    if old_rows is not None:
        return comparison(rows, old_rows)
    if by_target:
        return targets(rows)
    ours = [row for row in rows if not row['plant']]
    text = (battery_table(rows) + f'\n\nTotal: {totals(rows)}.'
            + (f' On our plant: {totals(ours)}.' if ours else ''))
    scored = [row for row in rows if row['runs'] and 'bound' in row['runs'][0]]
    return text + (f'\n\n{evidence_tables(scored)}' if scored else '')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('rows', nargs='*', help='row specs (module docstring)')
    parser.add_argument('--all', action='store_true', help="the battery's rows")
    parser.add_argument('--falls', action='store_true', help='the rows of loads that change')
    parser.add_argument('--lane', type=int, default=0, help='run every LANES-th row from this')
    parser.add_argument('--lanes', type=int, default=1)
    parser.add_argument('--plant', action='append', default=[], metavar='NAME=VALUE')
    parser.add_argument('--air-data', action='store_true')
    parser.add_argument('--bound', action='store_true', help='score the known-signature bound')
    parser.add_argument('--out', type=Path, help='JSON lines, appended (required to run rows)')
    parser.add_argument('--markdown', type=Path, nargs='+', metavar='FILE',
                        help="print these JSON lines' rows as markdown tables, run nothing")
    parser.add_argument('--compare', type=Path, nargs='+', metavar='OLD',
                        help='with --markdown: each row before (these files) and after')
    parser.add_argument('--targets', action='store_true',
                        help="with --markdown: the rows that meet each of the issue's targets")
    args = parser.parse_args(argv)
    rows = (list(ALL_ROWS) if args.all else []) + (list(FALLS) if args.falls else []) + args.rows
    for option in ('compare', 'targets'):
        if getattr(args, option) and not args.markdown:
            parser.error(f'--{option} needs --markdown')
    if args.markdown:
        read = read_rows(args.markdown)
        have = {row['spec'] for row in read}
        missing = [spec for spec in rows if spec not in have]
        if missing:
            parser.error(f"rows not in {' '.join(map(str, args.markdown))}: {' '.join(missing)}")
        chosen = [row for spec in dict.fromkeys(rows) for row in read if row['spec'] == spec]
        print(markdown(chosen if rows else read,
                       read_rows(args.compare) if args.compare else None, args.targets))
        return 0
    if args.out is None:
        parser.error('the following arguments are required: --out (or --markdown)')
    if not rows:
        parser.error('no rows: give row specs, --all or --falls')
    extra = plant_overrides(args.plant)
    for n, spec in enumerate(rows[args.lane::args.lanes]):
        start = time.monotonic()
        row = run_row(spec, extra, args.air_data, bound=args.bound)
        with args.out.open('a') as f:
            f.write(json.dumps(row) + '\n')
        print(f"[{n + 1}/{len(rows[args.lane::args.lanes])}] {spec}: FA {row['false_alarms']}, "
              f"SNR>=10 {row['snr10']} ({row['mean_max']}), 5-10 {row['snr5']}, "
              f"peak {row['peak']} ({time.monotonic() - start:.0f} s)", flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
