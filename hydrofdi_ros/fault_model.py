"""
The Fault Model (eq. 18): the actuator with the load neglected.

    dx_M/dt = K(u, x_M) (u - x_M),
    K(u, x_M) = K_ci K_p sqrt(ΔP_ext / (ΔP_ref + K_d K_ci² K_p² (u - x_M)² / S)),

with the control input i = K_p (u - x_M) saturated at ``control_input_limit``
as in the actuator's own loop (eq. 15). The velocity is a function of the
error e = u - x_M alone, v(e) = K_ci i sqrt(ΔP_ext / (ΔP_ref + K_d K_ci² i² / S)).

Discretisation: the command is held over a sample (zero-order hold). At 0.1 s
and K = 15 1/s, K·Δt = 1.5 and explicit Euler is wrong, so each step is exact
for the locally frozen gain: a saturated stretch is a constant-speed segment
(exact), and the rest is the exponential decay e(t+h) = e(t)·exp(-K h) with K
taken at the predicted mid-step error (second order in the small variation of
K, which stays within a few per cent over the whole stroke).
"""
from __future__ import annotations

import numpy as np

from .parameters import ActuatorParameters


def loop_gain(actuator: ActuatorParameters, error: np.ndarray | float) -> np.ndarray | float:
    """K(u, x_M) of eq. (18), without saturation (floats or arrays)."""
    a = actuator
    gain = a.flow_gain * a.position_gain
    speed = gain * error  # undamped K_ci K_p e; squared as speed * speed, exact on floats too
    return gain * np.sqrt(a.supply_pressure / (
        a.reference_pressure + a.damping_coefficient * (speed * speed) / a.piston_area))


def step_error(actuator: ActuatorParameters, error: np.ndarray | float,
               dt: np.ndarray | float) -> np.ndarray | float:
    """
    Advance the tracking error e = u - x_M over ``dt`` with u held (de/dt = -v(e)).

    Floats (the streaming model) and arrays (the batch one) take the same
    operations: the two cases are selected by multiplying with booleans, which
    is exact (one term is 0 for finite values) and on floats much cheaper than ``np.where``.
    """
    e_sat, v_sat = actuator.saturation_error, actuator.saturation_speed
    mag = abs(error)
    # Constant-speed stretch while the valve is saturated: t_sat = max(0, time to leave it).
    t_sat = (mag - e_sat) / v_sat
    t_sat = t_sat * (t_sat > 0.0)
    in_sat, leaves_sat = t_sat >= dt, t_sat < dt
    mag_after_sat = in_sat * (mag - v_sat * dt) + leaves_sat * np.minimum(mag, e_sat)
    rest = leaves_sat * (dt - t_sat)
    # Exponential decay with the gain frozen at the predicted mid-step error.
    k0 = loop_gain(actuator, mag_after_sat)
    k_mid = loop_gain(actuator, mag_after_sat * np.exp(-0.5 * k0 * rest))
    return np.sign(error) * (mag_after_sat * np.exp(-k_mid * rest))


class FaultModel:
    """
    Streaming Fault Model: one state x_M, advanced sample by sample.

    ``update(u, t)`` takes the command sample of stamp ``t`` and returns x_M(t),
    the model position at that stamp, driven by the commands before it (each
    held until the next stamp). The first call initialises x_M = u (at rest).
    """

    def __init__(self, actuator: ActuatorParameters,
                 initial_position: float | None = None) -> None:
        self.actuator = actuator
        self._initial = initial_position
        self.reset()

    def reset(self) -> None:
        """Forget the state; the next command restarts the model."""
        self._x: float | None = self._initial
        self._last: tuple[float, float] | None = None

    @property
    def position(self) -> float | None:
        """x_M at the last stamp, or None before the first command."""
        return self._x

    def update(self, u: float, t: float) -> float:
        """Take the command u of stamp t (s) and return x_M(t)."""
        if self._x is None:
            self._x = float(u)
        elif self._last is not None:
            u_prev, t_prev = self._last
            dt = t - t_prev
            if dt > 0.0:
                self._x = float(u_prev - step_error(self.actuator, u_prev - self._x, dt))
        self._last = (float(u), float(t))
        return self._x


def simulate_fault_model(actuator: ActuatorParameters, u: np.ndarray, t: np.ndarray,
                         initial_position: np.ndarray | float | None = None) -> np.ndarray:
    """
    Batch Fault Model: x_M at each stamp, for commands ``u`` of shape (..., n).

    Identical, sample for sample, to :class:`FaultModel` on the same inputs.
    """
    u = np.asarray(u, dtype=float)
    t = np.asarray(t, dtype=float)
    x = np.empty_like(u)
    x[..., 0] = u[..., 0] if initial_position is None else initial_position
    dts = np.diff(t, axis=-1)
    for k in range(1, u.shape[-1]):
        dt = dts[..., k - 1]
        stepped = u[..., k - 1] - step_error(actuator, u[..., k - 1] - x[..., k - 1], dt)
        x[..., k] = np.where(dt > 0.0, stepped, x[..., k - 1])
    return x
