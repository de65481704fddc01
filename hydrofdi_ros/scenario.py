"""
A flight scenario: flight condition, manoeuvre, sensor, fault, and its simulation.

One :class:`Scenario` is what the plant simulator node runs and what a
campaign row is; :func:`simulate_batch` runs many of them as one numpy
computation (one batch per sample period and duration).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Mapping, Sequence

import numpy as np

from .aero_load import STIFFNESS_PER_DYNAMIC_PRESSURE, AeroLoad
from .manoeuvres import MANOEUVRES, command_profile
from .measurement import measure
from .parameters import (ActuatorParameters, ParameterError, ParameterSpec, check_choice,
                         validate_fields)
from .plant import PER_FLIGHT_PARAMETER_SPECS, PlantParameters, load_scale, simulate_plant

LOAD_FORMS = ('hinge', 'eq6')

SCENARIO_PARAMETER_SPECS: dict[str, ParameterSpec] = {
    'amplitude': ParameterSpec(0.0, 0.02, 'manoeuvre amplitude of the rod command, m'),
    'trim': ParameterSpec(-0.01, 0.01, 'trim rod position, m'),
    'dynamic_pressure': ParameterSpec(0.0, 3e4, 'dynamic pressure, Pa'),
    'load_offset': ParameterSpec(-3e4, 3e4, 'aerodynamic load at zero deflection F_0, N'),
    'load_exponent': ParameterSpec(0.5, 2.0, 'exponent alpha of eq. (6)'),
    'noise_std': ParameterSpec(0.0, 1e-3, 'position sensor noise std, m'),
    'quantisation': ParameterSpec(0.0, 1e-3, 'position sensor quantisation step, m (0: none)'),
    'sample_period': ParameterSpec(1e-3, 1.0, 'sample period, s'),
    'fault_time': ParameterSpec(-1.0, 1e5, 'disconnection time, s (negative: no fault)'),
    'duration': ParameterSpec(1.0, 1e5, 'flight duration, s'),
    **PER_FLIGHT_PARAMETER_SPECS,
    'seed': ParameterSpec(0, 2 ** 31 - 1, 'random seed of the manoeuvre and the noise'),
}


@dataclass(frozen=True)
class Scenario:
    """
    One simulated flight (SI units). ``fault_time`` < 0 means a nominal flight.

    The defaults are a roll manoeuvre in cruise (12 kPa) with a detectable
    load signature (SNR over 5 s about 10 at 0.1 s, 35 at 0.01 s).
    """

    manoeuvre: str = 'roll'
    load_form: str = 'hinge'
    amplitude: float = 0.006
    trim: float = 0.0
    dynamic_pressure: float = 12e3
    load_offset: float = 8e3
    load_exponent: float = 1.0
    noise_std: float = 20e-6
    quantisation: float = 5e-6
    sample_period: float = 0.1
    fault_time: float = 22.0
    duration: float = 60.0
    flow_gain_factor: float = 1.0
    damping_factor: float = 1.0
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_choice('manoeuvre', self.manoeuvre, MANOEUVRES)
        check_choice('load_form', self.load_form, LOAD_FORMS)
        validate_fields(self, SCENARIO_PARAMETER_SPECS, integers=('seed',))
        if self.n_samples < 2:
            raise ParameterError(f'duration ({self.duration:g} s) must hold at least two'
                                 f' samples (sample_period {self.sample_period:g} s)')

    @property
    def faulty(self) -> bool:
        """Return True when the surface disconnects during the flight."""
        return 0.0 <= self.fault_time < self.duration

    @property
    def n_samples(self) -> int:
        return int(round(self.duration / self.sample_period))

    def with_fault(self, fault_time: float) -> 'Scenario':
        """Return the same flight with another fault time (negative: nominal)."""
        return replace(self, fault_time=fault_time)

    def to_mapping(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'Scenario':
        """Build from a mapping; unknown keys are ignored."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


@dataclass(frozen=True)
class SampledFlight:
    """The sampled signals of one or many flights (leading batch axis when many)."""

    t: np.ndarray              #: sample stamps, s
    position: np.ndarray       #: measured (noisy, quantised) rod position, m
    command: np.ndarray        #: commanded rod position u, m
    true_position: np.ndarray  #: noise-free rod position, m
    disconnected: np.ndarray   #: ground truth per sample
    fault_time: np.ndarray     #: s, NaN where nominal
    #: air data: the flight's dynamic pressure, Pa (the load scales with it)
    dynamic_pressure: np.ndarray | None = None

    def __getitem__(self, i: int) -> 'SampledFlight':
        """Return the i-th flight of a batch."""
        q = None if self.dynamic_pressure is None else self.dynamic_pressure[i]
        return SampledFlight(self.t, self.position[i], self.command[i], self.true_position[i],
                             self.disconnected[i], self.fault_time[i], q)


def simulate_batch(scenarios: Sequence[Scenario], actuator: ActuatorParameters,
                   plant: PlantParameters | None = None, max_step: float = 2e-3) -> SampledFlight:
    """Simulate flights that share sample period and duration, as one batch."""
    periods = {s.sample_period for s in scenarios}
    lengths = {s.n_samples for s in scenarios}
    if len(periods) != 1 or len(lengths) != 1:
        raise ValueError('a batch needs one sample period and one duration')
    ts, n = periods.pop(), lengths.pop()
    t = np.arange(n) * ts
    col = {f: np.array([getattr(s, f) for s in scenarios]) for f in
           ('amplitude', 'dynamic_pressure', 'load_offset', 'load_exponent', 'noise_std',
            'quantisation', 'fault_time', 'flow_gain_factor', 'damping_factor',
            'viscous_friction', 'coulomb_friction')}
    load = AeroLoad(stiffness=col['dynamic_pressure'] * STIFFNESS_PER_DYNAMIC_PRESSURE,
                    offset=col['load_offset'], exponent=col['load_exponent'],
                    velocity_sign=np.array([s.load_form == 'eq6' for s in scenarios]))
    reach = np.array([abs(s.trim) + s.amplitude for s in scenarios])
    for s, f in zip(scenarios, load.max_force(reach)):
        actuator.check_load(f, name=f'scenario seed={s.seed} (dynamic_pressure, load_offset)')
    rngs = [np.random.default_rng(s.seed) for s in scenarios]
    u = np.stack([command_profile(s.manoeuvre, t, s.amplitude, s.trim, r)
                  for s, r in zip(scenarios, rngs)])
    plant = replace(plant or PlantParameters(), flow_gain_factor=col['flow_gain_factor'],
                    damping_factor=col['damping_factor'],
                    viscous_friction=col['viscous_friction'],
                    coulomb_friction=col['coulomb_friction'])
    fault = np.where(col['fault_time'] >= 0.0, col['fault_time'], np.inf)
    run = simulate_plant(actuator, plant, load, u, ts, fault_time=fault, max_step=max_step)
    y = np.stack([measure(plant.monitored(run.position[i]), s.noise_std, s.quantisation, r)
                  for i, (s, r) in enumerate(zip(scenarios, rngs))])
    return SampledFlight(t=t, position=y, command=u, true_position=run.position,
                         disconnected=run.disconnected,
                         fault_time=np.where(np.isfinite(fault) & (fault < t[-1] + ts), fault,
                                             np.nan),
                         dynamic_pressure=np.outer(col['dynamic_pressure'],
                                                   load_scale(plant, t)))


def simulate(scenario: Scenario, actuator: ActuatorParameters,
             plant: PlantParameters | None = None) -> SampledFlight:
    """Simulate one flight."""
    return simulate_batch([scenario], actuator, plant)[0]
