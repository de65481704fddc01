"""
Threshold calibration from nominal flights, simulated or recorded.

* ``tuned``: the CUSUM level h is ``margin`` times the largest value the
  statistic reaches over nominal flights (connected surface), and at least
  the level a correctly specified CUSUM needs for one false alarm in
  :data:`ARL_SECONDS` of flight: a log-likelihood-ratio CUSUM crosses h at most
  once in about e^h samples under the no-fault hypothesis (Wald), so
  h >= ln(ARL_SECONDS / sample period). The margin covers model mismatch, the
  floor the tail no calibration set is long enough to show.
* ``paper`` and ``residual`` (Remark 2): th = ``margin`` · r_δ, where r_δ is
  the residual of the smallest prescribed position change, the median of r
  over the samples the detector monitors; 0 < th < r_δ. On simulated data the
  flight is the ``resolution`` manoeuvre (steps of the smallest change back and
  forth); on recorded data, the nominal flights given.

Thresholds depend on the sample period; calibrate per sample period.
"""
from __future__ import annotations

import math
import sys
from dataclasses import replace
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .detector import (MONITORING, default_threshold, make_detector, period_change_warning,
                       run_detector)
from .fault_model import simulate_fault_model
from .flight_conditions import random_scenarios
from .parameters import ActuatorParameters
from .plant import PlantParameters
from .scenario import Scenario, simulate_batch

#: Margins (stated): tuned h = 2 × the nominal maximum, and at least the
#: 10^4-flight-hour level; Remark 2 th = 0.5 × r_δ.
TUNED_MARGIN = 2.0
ARL_SECONDS = 1e4 * 3600.0
REMARK2_MARGIN = 0.5
#: The smallest prescribed position change of the simulated Remark 2 flight, m.
SMALLEST_CHANGE = 0.3e-3

#: t, x, u, x_M and, optionally, the dynamic pressure (the air data; None: none) and the
#: commands the Fault Model took before each sample since the one before it (None: none;
#: :func:`.detector.run_detector`).
Flight = tuple[np.ndarray | None, ...]


class PeriodChangeError(ValueError):
    """A nominal flight whose sample period changes: one threshold would serve two periods."""

    def __init__(self, flight: int, warning: str) -> None:
        super().__init__(f'{warning}; calibrate per sample period, on flights that keep it')
        self.flight = flight    # its index among the flights


def _residuals(flights: Iterable[Flight], actuator: ActuatorParameters, preset: str,
               params: Mapping[str, Any]) -> list[dict[str, np.ndarray]]:
    # A threshold that never raises the raw alarm: the statistic over the whole flight, as no
    # latched flag takes samples out of the monitored ones (0 would mean the built-in).
    never = 1e12 if preset == 'tuned' else sys.float_info.min
    outs = []
    for k, flight in enumerate(flights):
        det = make_detector(actuator, preset, **{**params, 'threshold': never})
        outs.append(run_detector(det, *flight))
        if det.period_changes:
            raise PeriodChangeError(k, period_change_warning(det, first=True))
    return outs


def arl_floor(sample_period: float) -> float:
    """ln(ARL_SECONDS / sample period): the CUSUM level of one false alarm per ARL_SECONDS."""
    return math.log(ARL_SECONDS / sample_period)


def calibrate_threshold(flights: Sequence[Flight], actuator: ActuatorParameters, preset: str,
                        params: Mapping[str, Any] | None = None) -> float:
    """
    Calibrate the threshold of ``preset`` from nominal ``flights``.

    The flights are arrays of shape (..., n).
    """
    params = dict(params or {})
    outs = _residuals(flights, actuator, preset, params)
    if preset == 'tuned':
        peak = max(float(np.max(o['residual'])) for o in outs)
        period = float(np.median(np.diff(flights[0][0])))
        return max(TUNED_MARGIN * peak, arl_floor(period))
    monitored = np.concatenate([o['residual'][o['state'] == MONITORING] for o in outs])
    if monitored.size == 0:
        raise ValueError('the nominal flights never put the actuator in motion: '
                         'no Remark 2 residual')
    return REMARK2_MARGIN * float(np.median(monitored))


#: Relative excess of a calibrated tuned level over the built-in one that is no warning.
BUILT_IN_SLACK = 0.01


def built_in_level_warning(threshold: float, sample_period: float) -> str | None:
    """
    Say when a calibrated tuned ``threshold`` shows the built-in level unsafe, else None.

    The built-in level is TUNED_MARGIN times the largest S of our plant's nominal
    flights. A calibration above the Wald floor saw a peak of threshold / TUNED_MARGIN;
    when that peak is above the built-in level / TUNED_MARGIN, the built-in level keeps
    less margin on these flights than the calibration promises (at or above the level
    itself, the raw alarm would rise on a connected surface).
    """
    built_in = default_threshold('tuned', sample_period)
    # Within BUILT_IN_SLACK of it: the built-in level is the calibration's, rounded (22.0 for
    # a calibration of 22.004 at 0.01 s, the Wald floor there).
    if threshold <= max(arl_floor(sample_period), built_in * (1.0 + BUILT_IN_SLACK)):
        return None
    peak = threshold / TUNED_MARGIN
    ratio = peak / built_in
    how = ('crosses it' if ratio >= 1.0 else
           f'less than the margin of {TUNED_MARGIN:g} it keeps on the simulated plant')
    return (f'warning: the tuned statistic reaches {peak:.3g} on these nominal flights,'
            f' {ratio:.2f} times the built-in level {built_in:.3g} at {sample_period:g} s'
            f' ({how}): the built-in level is not safe here; run the detector with this'
            ' file')


def simulated_flights(scenarios: Sequence[Scenario], actuator: ActuatorParameters,
                      plant: PlantParameters | None = None) -> Flight:
    """Simulate ``scenarios`` (one sample period; ``plant``: ours by default): a Flight."""
    f = simulate_batch(scenarios, actuator, plant)
    return (f.t, f.position, f.command, simulate_fault_model(actuator, f.command, f.t),
            f.dynamic_pressure)


def calibration_scenarios(preset: str, sample_period: float, n: int = 60, seed: int = 9001
                          ) -> list[Scenario]:
    """Nominal calibration flights, on seeds the campaigns do not use."""
    if preset == 'tuned':
        return [replace(s, fault_time=-1.0) for s in
                random_scenarios(n, seed=seed, sample_periods=(sample_period,))]
    base = Scenario(manoeuvre='resolution', amplitude=SMALLEST_CHANGE, dynamic_pressure=9e3,
                    load_offset=0.0, noise_std=60e-6, sample_period=sample_period, fault_time=-1.0,
                    duration=60.0)
    return [replace(base, seed=seed + i) for i in range(max(1, n // 10))]


def calibrate_simulated(actuator: ActuatorParameters,
                        presets: Sequence[str] = ('tuned', 'paper', 'residual'),
                        sample_periods: Sequence[float] = (0.1, 0.01), n: int = 60,
                        seed: int = 9001, plant: PlantParameters | None = None,
                        params: Mapping[str, Any] | None = None
                        ) -> dict[str, dict[float, float]]:
    """
    Thresholds per preset and sample period from simulated nominal flights.

    With the defaults this is the built-in calibration (``DEFAULT_THRESHOLDS``);
    ``plant`` calibrates for another plant, ``params`` with other detector parameters.
    """
    out: dict[str, dict[float, float]] = {}
    for preset in presets:
        for ts in sample_periods:
            flights = simulated_flights(calibration_scenarios(preset, ts, n, seed), actuator,
                                        plant)
            out.setdefault(preset, {})[ts] = calibrate_threshold(
                [flights], actuator, preset, {**(params or {}), 'sample_period': ts})
    return out
