"""
Actuator parameters of the reduced model, with the INTERFACE.md names.

The reduced model (eqs. 14-18) needs seven numbers; they keep these names in
the plant simulator, the Fault Model, the detector, the parameter files and
the offline tools. SI units throughout.

Default preset: an A320-class aileron servo-control, from public figures.

* ``supply_pressure`` 20.7 MPa: the 3000 psi hydraulic system.
* ``piston_area`` 2.27e-3 m²: a stall force of 47 kN at 3000 psi
  (47e3 N / 20.7e6 Pa).
* ``flow_gain`` 0.09 m/s per unit input: the no-load rod speed of about
  0.09 m/s at full valve opening (i = ``control_input_limit`` = 1).
* ``position_gain`` 166.7 1/m: the loop gain K = K_ci·K_p = 15 1/s (values of
  10-40 1/s are seen for such actuators); the valve saturates for a position
  error of 1/K_p = 6 mm.
* ``reference_pressure`` 20.7 MPa: not public; chosen equal to the supply
  pressure, so that K_ci is the no-load, undamped rod speed of eq. (14).
* ``damping_coefficient`` 2.9e5 N·s²/m²: not public; chosen so that the
  quadratic damping of eq. (5) takes 5 % of the stall force at the no-load
  speed (0.05 · 47 kN / 0.09² m²/s²).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property
from typing import Any, Mapping

import numpy as np


class ParameterError(ValueError):
    """A parameter value is out of its allowed range; the message names it."""


@dataclass(frozen=True)
class ParameterSpec:
    """Allowed range and meaning of one parameter (used by nodes and files)."""

    minimum: float
    maximum: float
    description: str


ACTUATOR_PARAMETER_SPECS: dict[str, ParameterSpec] = {
    'piston_area': ParameterSpec(1e-6, 1.0, 'piston surface area S, m^2'),
    'supply_pressure': ParameterSpec(1e5, 1e8, 'supply pressure dP_ext, Pa'),
    'reference_pressure': ParameterSpec(1e5, 1e8, 'normalising pressure dP_ref, Pa'),
    'flow_gain': ParameterSpec(1e-6, 10.0, 'flow gain K_ci of eq. (14), m/s per unit input'),
    'position_gain': ParameterSpec(1e-3, 1e6, 'proportional gain K_p of eq. (15), 1/m'),
    'damping_coefficient': ParameterSpec(0.0, 1e9, 'quadratic damping K_d of eq. (5), N s^2/m^2'),
    'control_input_limit': ParameterSpec(1e-6, 1e6, 'saturation of the control input i'),
}


def check_range(name: str, value: float, spec: ParameterSpec) -> float:
    """Return ``value`` as float, or raise :class:`ParameterError` naming ``name``."""
    given = value
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(value) or not spec.minimum <= value <= spec.maximum:
        # An integer (a seed, a count) is said as one, its range too.
        integer = isinstance(given, int) and not isinstance(given, bool)
        low, high = ((f'{int(spec.minimum)}', f'{int(spec.maximum)}') if integer
                     else (f'{spec.minimum:g}', f'{spec.maximum:g}'))
        raise ParameterError(f'{name} = {given if integer else value!r} is out of range'
                             f' [{low}, {high}] ({spec.description})')
    return value


def check_array_range(name: str, value: Any, spec: ParameterSpec) -> float | np.ndarray:
    """
    Check a number, or every element of an array, against ``spec``.

    Return a float for a scalar and a float array otherwise; raise
    :class:`ParameterError` naming ``name`` (and the index of the first bad element).
    """
    if np.ndim(value) == 0:
        return check_range(name, value, spec)
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f'{name} must be numbers, got {value!r}') from None
    bad = ~(np.isfinite(array) & (array >= spec.minimum) & (array <= spec.maximum))
    if bad.any():
        index = np.unravel_index(np.flatnonzero(bad)[0], array.shape)
        check_range(f'{name}[{", ".join(map(str, index))}]', array[index], spec)
    return array


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise :class:`ParameterError` naming ``name`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ParameterError(f'{name} = {value!r} is not one of {", ".join(choices)}')


def validate_fields(obj: Any, specs: Mapping[str, ParameterSpec],
                    integers: tuple[str, ...] = (), booleans: tuple[str, ...] = ()) -> None:
    """Check the fields of a frozen dataclass against ``specs``, storing them as numbers."""
    for name in booleans:
        if not isinstance(getattr(obj, name), (bool, np.bool_)):
            raise ParameterError(f'{name} must be true or false, got {getattr(obj, name)!r}')
        object.__setattr__(obj, name, bool(getattr(obj, name)))
    for name, spec in specs.items():
        if name in booleans:
            continue
        value = check_range(name, getattr(obj, name), spec)
        object.__setattr__(obj, name, int(value) if name in integers else value)


@dataclass(frozen=True)
class ActuatorParameters:
    """Nominal parameters of the reduced actuator model (eqs. 14-18)."""

    piston_area: float = 2.27e-3
    supply_pressure: float = 20.7e6
    reference_pressure: float = 20.7e6
    flow_gain: float = 0.09
    position_gain: float = 15.0 / 0.09
    damping_coefficient: float = 0.05 * 20.7e6 * 2.27e-3 / 0.09 ** 2
    control_input_limit: float = 1.0

    def __post_init__(self) -> None:
        validate_fields(self, ACTUATOR_PARAMETER_SPECS)

    @property
    def stall_force(self) -> float:
        """Largest force the piston can hold, S·ΔP_ext (N)."""
        return self.piston_area * self.supply_pressure

    @property
    def loop_gain(self) -> float:
        """Small-error loop gain K = K_ci·K_p·sqrt(ΔP_ext/ΔP_ref) of eq. (18), 1/s."""
        return (self.flow_gain * self.position_gain
                * math.sqrt(self.supply_pressure / self.reference_pressure))

    @cached_property
    def saturation_error(self) -> float:
        """Position error at which the control input saturates, i_max / K_p (m); cached."""
        return self.control_input_limit / self.position_gain

    @cached_property
    def saturation_speed(self) -> float:
        """No-load rod speed at the saturation error, eq. (17) (m/s); cached."""
        from .reduced_model import control_input, rod_velocity
        return float(rod_velocity(self, control_input(self, self.saturation_error)))

    def check_load(self, max_force: float, name: str = 'load') -> None:
        """Raise if a load of ``max_force`` newtons would stall the piston."""
        if abs(max_force) >= self.stall_force:
            raise ParameterError(
                f'{name}: a load of {abs(max_force):.0f} N needs more than the supply gives'
                f' (supply_pressure * piston_area = {self.stall_force:.0f} N)')

    def to_mapping(self) -> dict[str, float]:
        """Return the parameters as a plain ``{name: value}`` dict."""
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'ActuatorParameters':
        """Build from a mapping; keys that are not actuator parameters are ignored."""
        return cls(**{k: v for k, v in values.items() if k in ACTUATOR_PARAMETER_SPECS})
