"""
Input power of the actuator, the integrand of eqs. (22) and (26).

The force input is F_IN = K_IN i = K_IN K_p (u - x) (Sec. 3), and with the
Fault Model's velocity K(u, x)(u - x) in place of the unmeasurable ẋ the
supplied power is

    P(u - x) = K(u, x) K_IN K_p (u - x)².

K_IN is the force per unit control input; it depends on ΔP_ext, and is taken
here as the stall force per unit input, S ΔP_ext / i_max, so that P is in
watts and the energies in joules.
"""
from __future__ import annotations

import numpy as np

from .fault_model import loop_gain
from .parameters import ActuatorParameters


def force_gain(actuator: ActuatorParameters) -> float:
    """K_IN, newtons per unit control input."""
    return actuator.stall_force / actuator.control_input_limit


def input_power(actuator: ActuatorParameters, error: np.ndarray) -> np.ndarray:
    """P(e) = K(e) K_IN K_p e² (W) for the tracking error e = u - x (m)."""
    return loop_gain(actuator, error) * force_gain(actuator) * actuator.position_gain * error ** 2
