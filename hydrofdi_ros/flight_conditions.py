"""
Sets of flight scenarios: the paper-like 324-condition grid and seeded random sets.

Both span the class of flights the detector must hold up on: sample periods
0.1 s and 0.01 s; sensor noise σ 20-200 µm with 5 µm quantisation; ±5 %
spread of the actual flow gain and damping against the nominal parameters;
Coulomb and viscous friction the Fault Model does not contain; dynamic
pressure 3-15 kPa; F_0 up to ±13 kN; manoeuvre amplitudes 0.3-10 mm from
calm stretches to roll manoeuvres; faults at 15-40 s (22 s on the grid, as
in the paper).
"""
from __future__ import annotations

import itertools

import numpy as np

from .manoeuvres import FLIGHT_MANOEUVRES
from .scenario import LOAD_FORMS, Scenario

GRID_DYNAMIC_PRESSURES = (3e3, 7e3, 11e3, 15e3)
GRID_LOAD_OFFSETS = (-13e3, 0.0, 13e3)
GRID_MANOEUVRES = ('steps', 'roll', 'mixed')
GRID_AMPLITUDES = (0.5e-3, 2.5e-3, 8e-3)
GRID_NOISE = (20e-6, 60e-6, 200e-6)
QUANTISATION = 5e-6


def _actuator_spread(rng: np.random.Generator) -> dict[str, float | str]:
    """Draw what differs between one actuator (and its flight) and the nominal model."""
    return dict(
        flow_gain_factor=rng.uniform(0.95, 1.05),
        damping_factor=rng.uniform(0.95, 1.05),
        coulomb_friction=rng.uniform(0.0, 500.0),
        viscous_friction=rng.uniform(0.0, 5e3),
        load_exponent=rng.uniform(0.8, 1.2),
        load_form=LOAD_FORMS[int(rng.integers(len(LOAD_FORMS)))],
        trim=rng.uniform(-2e-3, 2e-3),
    )


def paper_grid(sample_period: float = 0.1, fault_time: float = 22.0, duration: float = 60.0,
               seed: int = 0) -> list[Scenario]:
    """
    Return the 324 conditions of the paper-like grid.

    4 dynamic pressures × 3 F_0 × 3 manoeuvres × 3 amplitudes × 3 noise levels.
    """
    rng = np.random.default_rng(seed)
    out = []
    for i, (q, f0, man, amp, sigma) in enumerate(itertools.product(
            GRID_DYNAMIC_PRESSURES, GRID_LOAD_OFFSETS, GRID_MANOEUVRES, GRID_AMPLITUDES,
            GRID_NOISE)):
        out.append(Scenario(manoeuvre=man, amplitude=amp, dynamic_pressure=q, load_offset=f0,
                            noise_std=sigma, quantisation=QUANTISATION,
                            sample_period=sample_period, fault_time=fault_time,
                            duration=duration, seed=(seed * 100003 + i) % 2 ** 31,
                            **_actuator_spread(rng)))
    return out


def random_scenarios(n: int, seed: int = 1, sample_periods: tuple[float, ...] = (0.1, 0.01),
                     duration: float = 60.0, fault_window: tuple[float, float] = (15.0, 40.0)
                     ) -> list[Scenario]:
    """``n`` seeded random flights over the whole class (log-uniform amplitude and noise)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        out.append(Scenario(
            manoeuvre=FLIGHT_MANOEUVRES[int(rng.integers(len(FLIGHT_MANOEUVRES)))],
            amplitude=float(np.exp(rng.uniform(np.log(0.3e-3), np.log(10e-3)))),
            dynamic_pressure=rng.uniform(3e3, 15e3),
            load_offset=rng.uniform(-13e3, 13e3),
            noise_std=float(np.exp(rng.uniform(np.log(20e-6), np.log(200e-6)))),
            quantisation=QUANTISATION,
            sample_period=sample_periods[int(rng.integers(len(sample_periods)))],
            fault_time=rng.uniform(*fault_window),
            duration=duration,
            seed=(seed * 1000003 + i) % 2 ** 31,
            **_actuator_spread(rng)))
    return out
