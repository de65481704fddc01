"""
The first-order actuator model of eqs. (15)-(17).

    i = sat(K_p (u - x)),                                               (15)
    dx/dt = K_ci i sqrt((ΔP_ext - sgn(i) F_aero / S)
                        / (ΔP_ref + K_d K_ci² i² / S)).                (17)

The paper writes eq. (17) for a valve opened one way (i > 0); with the
symmetric valve of the full plant the chambers swap roles when i < 0, so the
load enters as sgn(i)·F_aero. With F_aero = 0 this is the Fault Model's
velocity (eq. 18).
"""
from __future__ import annotations

import numpy as np

from .parameters import ActuatorParameters


def control_input(actuator: ActuatorParameters, error: np.ndarray) -> np.ndarray:
    """Saturated control input i = sat(K_p (u - x)) of eq. (15)."""
    return np.clip(actuator.position_gain * np.asarray(error, dtype=float),
                   -actuator.control_input_limit, actuator.control_input_limit)


def rod_velocity(actuator: ActuatorParameters, i: np.ndarray,
                 load_force: np.ndarray | float = 0.0) -> np.ndarray:
    """Quasi-steady rod speed of eq. (17) for control input ``i`` and load ``load_force`` (N)."""
    a = actuator
    i = np.asarray(i, dtype=float)
    drive = np.maximum(a.supply_pressure - np.sign(i) * load_force / a.piston_area, 0.0)
    return a.flow_gain * i * np.sqrt(drive / (
        a.reference_pressure + a.damping_coefficient * (a.flow_gain * i) ** 2 / a.piston_area))
