"""
The known-signature bound: how fast an ideal energy-balance test could detect.

On a simulated flight the load's true signature on the rod is known: with the
same command and noise, δ = x_c - x_d, where x_c is the flight never
disconnected and x_d the flight disconnected from the start; and so is the
model error the Fault Model makes without any load, x_d - x_M. An oracle that
knows both, and the sensor's σ, tests each sample of the energy difference z
(the integrand of eq. 26, normalised as in :mod:`.tuned_statistic`) with the
exact Gaussian log-likelihood ratio of "disconnected" against "connected":

    l_k = (μ1 - μ0) (z_k - (μ0 + μ1)/2) / s_k²,
    μ0 = E[z | δ], μ1 = E[z | 0],  s_k² = 4 e_M² σ² + 2σ⁴,

accumulated by a CUSUM from the fault on (S = 0 at the known fault time, no
confirmation) and compared with the tuned detector's threshold h (its
built-in one unless a calibrated one is given).
It is a reference, not a detector (its false-alarm rate is not measured): a
detector that must learn the signature from the data at the same level
cannot be expected to be faster on average, so the bound separates what the
signature against the noise allows at this level from what the detector
loses.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .detector import default_threshold
from .energy import power_difference
from .parameters import ActuatorParameters
from .plant import PlantParameters
from .scenario import Scenario, SampledFlight, simulate_batch


def expected_energy(e_m: np.ndarray, delta: np.ndarray, sigma2: np.ndarray) -> np.ndarray:
    """Return E[z] for a signature δ and noise variance σ²: (e_M - δ)² - e_M² + σ²."""
    return -2.0 * e_m * delta + delta * delta + sigma2


def bound_alarm_times(scenarios: Sequence[Scenario], flights: SampledFlight, x_m: np.ndarray,
                      actuator: ActuatorParameters, plant: PlantParameters | None = None,
                      threshold: float | None = None) -> list[float | None]:
    """
    Return the first time (s) the oracle CUSUM exceeds h, per run (None: never).

    ``flights`` and ``x_m`` are the batch the campaign ran (one sample period);
    nominal runs have no fault to detect (None), nor has a run whose connected and
    disconnected flights coincide (l_k = 0); ``plant`` is the plant they were
    simulated with. ``threshold``: the level h, e.g. the tuned detector's
    calibrated ``tuned_threshold``; None: the tuned preset's built-in threshold
    for the sample period.
    """
    a = actuator
    ts = scenarios[0].sample_period
    h = default_threshold('tuned', ts) if threshold is None else threshold
    # What the sensor would read without noise (its bias and scale error, if any).
    sensor = plant or PlantParameters()
    connected = sensor.monitored(simulate_batch([s.with_fault(-1.0) for s in scenarios], a,
                                                plant).true_position)
    disconnected = sensor.monitored(simulate_batch([s.with_fault(0.0) for s in scenarios], a,
                                                   plant).true_position)
    delta, nuisance = connected - disconnected, disconnected - x_m
    e_m = flights.command - x_m
    power, scale = power_difference(a, flights.command - flights.position, e_m)
    z = power / scale
    sigma2 = np.array([s.noise_std ** 2 + s.quantisation ** 2 / 12.0 for s in scenarios])[:, None]
    mu0 = expected_energy(e_m, nuisance + delta, sigma2)
    mu1 = expected_energy(e_m, nuisance, sigma2)
    llr = (mu1 - mu0) * (z - 0.5 * (mu0 + mu1)) / (4.0 * e_m ** 2 * sigma2 + 2.0 * sigma2 ** 2)
    out: list[float | None] = []
    for j, s in enumerate(scenarios):
        if not s.faulty:
            out.append(None)
            continue
        start = int(np.searchsorted(flights.t, s.fault_time))
        # CUSUM from the fault on: S_k = C_k - min(0, min_{i<=k} C_i), C the running sum.
        total = np.cumsum(llr[j, start:])
        cusum = total - np.minimum.accumulate(np.minimum(total, 0.0))
        above = np.flatnonzero(cusum > h)
        out.append(float(flights.t[start + above[0]]) if above.size else None)
    return out
