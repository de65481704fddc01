"""
Input power of the actuator, the integrand of eqs. (22) and (26).

The force input is F_IN = K_IN i = K_IN K_p (u - x) (Sec. 3), and with the
Fault Model's velocity K(u, x)(u - x) in place of the unmeasurable ẋ the
supplied power is

    P(u - x) = K(u, x) K_IN K_p (u - x)².

K_IN is the force per unit control input; it depends on ΔP_ext, and is taken
here as the stall force per unit input, S ΔP_ext / i_max, so that P is in
watts and the energies in joules.

The energy tests (:mod:`.tuned_statistic`, :mod:`.signature_bound`) work on
the per-sample difference ΔP = P(u - x) - P(u - x_M) normalised by the Fault
Model's power scale, z = ΔP / (K_IN K_p K(e_M)) ≈ (u - x)² - (u - x_M)²:
:func:`power_difference` gives both.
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


def power_difference(actuator: ActuatorParameters, error: np.ndarray,
                     model_error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return ΔP = P(u - x) - P(u - x_M) (W, eq. 26's integrand) and the scale K_IN K_p K(e_M).

    ``error`` is u - x, ``model_error`` e_M = u - x_M (m); z = ΔP / scale is
    the normalised energy difference the energy tests use.
    """
    scale = force_gain(actuator) * actuator.position_gain * loop_gain(actuator, model_error)
    return input_power(actuator, error) - scale * (model_error * model_error), scale
