"""
Campaigns: simulate many flights, run every detector, score them.

Flights are simulated in batches (one numpy computation per sample period),
then the Fault Model and each detector preset run over the whole batch with
the same streaming objects the nodes use.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .detector import DetectorConfig, make_detector, resolve_threshold, run_detector
from .evaluation import RunScore, first_alarm, snr_bins, summarise
from .fault_model import simulate_fault_model
from .parameters import ActuatorParameters
from .plant import PlantParameters
from .scenario import Scenario, SampledFlight, simulate_batch
from .signature_bound import bound_alarm_times

SNR_WINDOW = 5.0


def with_twins(scenarios: Sequence[Scenario]) -> list[Scenario]:
    """Each condition twice: with its fault and without (nominal)."""
    return [s2 for s in scenarios for s2 in (s, s.with_fault(-1.0))]


def signature_to_noise(flight: SampledFlight, x_m: np.ndarray, scenario: Scenario) -> float:
    """SNR over 5 s: RMS(x - x_M) of the noise-free flight before the fault, × sqrt(5 s/Ts) / σ."""
    before = flight.t < scenario.fault_time if scenario.faulty else np.ones(flight.t.size, bool)
    delta = np.sqrt(np.mean((flight.true_position - x_m)[before] ** 2))
    if scenario.noise_std == 0.0:
        return math.inf
    return float(delta * math.sqrt(SNR_WINDOW / scenario.sample_period) / scenario.noise_std)


@dataclass
class CampaignResult:
    """Per-run scores of each detector preset, and the scenarios behind them."""

    scenarios: list[Scenario]
    scores: dict[str, list[RunScore]] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Per preset: the paper's table, per sample period and overall, and the SNR bins."""
        out = {}
        periods = sorted({s.sample_period for s in self.scenarios})
        for preset, scores in self.scores.items():
            by_period = {f'{p:g}': summarise([sc for sc, s in zip(scores, self.scenarios)
                                              if s.sample_period == p]) for p in periods}
            out[preset] = {**summarise(scores), 'snr_bins': snr_bins(scores),
                           'by_sample_period': by_period}
        return out

    def runs(self) -> list[dict[str, Any]]:
        """One record per run: the scenario and each preset's outcome."""
        return [{**s.to_mapping(), 'snr': self.scores[next(iter(self.scores))][i].snr,
                 **{p: sc[i].to_dict() for p, sc in self.scores.items()}}
                for i, s in enumerate(self.scenarios)]


def _score(scores: list, idx: Sequence[int], batch: Sequence[Scenario],
           alarms: Sequence[float | None], snr: Sequence[float]) -> None:
    """Store each run's RunScore (first alarm ``alarms[j]``) at ``scores[idx[j]]``."""
    for i, s, alarm, ratio in zip(idx, batch, alarms, snr):
        scores[i] = RunScore(faulty=s.faulty, fault_time=s.fault_time if s.faulty else None,
                             first_alarm_time=alarm, snr=ratio)


def run_campaign(scenarios: Sequence[Scenario], actuator: ActuatorParameters,
                 presets: Sequence[str] = ('paper', 'tuned', 'residual'),
                 detector_params: Mapping[str, Mapping[str, Any]] | None = None,
                 batch_size: int = 324, progress: Callable[[int, int], None] | None = None,
                 bound: bool = False, plant: PlantParameters | None = None,
                 observe: Callable[..., None] | None = None) -> CampaignResult:
    """
    Simulate ``scenarios`` and score each detector preset on every run.

    ``detector_params``: per preset, detector parameters overriding the
    preset's defaults (e.g. calibrated thresholds). ``bound``: also score the
    known-signature bound (:mod:`.signature_bound`) as method ``bound``, at the
    threshold the tuned preset uses (``detector_params['tuned']``'s
    ``threshold`` or ``tuned_threshold`` when set, else the built-in one).
    ``plant``: the full model's parameters beyond the reduced model's (default
    :class:`PlantParameters`), to test on plants the detector was not tuned to.
    ``observe(idx, batch, flights, x_m, outputs)``, when given, sees each batch:
    the scenarios' indices, the scenarios, their flights, x_M and each preset's
    detector outputs (for statistics beyond the first alarm).
    """
    detector_params = detector_params or {}
    # The tuned preset's parameters, for the bound's threshold (0: built-in, as in the detector).
    tuned = DetectorConfig.from_mapping({**detector_params.get('tuned', {}), 'preset': 'tuned'})
    methods = tuple(presets) + (('bound',) if bound else ())
    result = CampaignResult(list(scenarios), {p: [None] * len(scenarios) for p in methods})
    groups: dict[tuple[float, int], list[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault((s.sample_period, s.n_samples), []).append(i)
    batches = [idx[k:k + batch_size] for idx in groups.values()
               for k in range(0, len(idx), batch_size)]
    done = 0
    for idx in batches:
        batch = [scenarios[i] for i in idx]
        flights = simulate_batch(batch, actuator, plant)
        x_m = simulate_fault_model(actuator, flights.command, flights.t)
        snr = [signature_to_noise(flights[j], x_m[j], s) for j, s in enumerate(batch)]
        ts = batch[0].sample_period
        outputs = {}
        for preset in presets:
            det = make_detector(actuator, preset, sample_period=ts,
                                **detector_params.get(preset, {}))
            out = run_detector(det, flights.t, flights.position, flights.command, x_m,
                               flights.dynamic_pressure)
            if observe:     # kept only for an observer: a batch's outputs are large
                outputs[preset] = out
            alarms = [first_alarm(flights.t, out['fault'][j]) for j in range(len(batch))]
            _score(result.scores[preset], idx, batch, alarms, snr)
        if observe:
            observe(idx, batch, flights, x_m, outputs)
        if bound:
            alarms = bound_alarm_times(batch, flights, x_m, actuator, plant,
                                       threshold=resolve_threshold(tuned, ts))
            _score(result.scores['bound'], idx, batch, alarms, snr)
        done += len(idx)
        if progress:
            progress(done, len(scenarios))
    return result
