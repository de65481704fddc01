"""
Aerodynamic load on the rod (eq. 6), as replaceable pieces.

Two forms, chosen per flight condition in one :class:`AeroLoad` (vectorised
over a batch of flight conditions):

* the restoring hinge moment,
  F = K_aero |x|^α sgn(x) + F_0. It brakes the surface when it departs from
  zero and helps it back (the behaviour Sec. 2.1 describes); it is
  conservative, so it never feeds net energy into the rod.
* eq. (6) with a smooth velocity sign,
  F = K_aero |x|^α tanh(ẋ / v_ε) + F_0 (v_ε = 2 mm/s). Eq. (6) as printed multiplies by
  sgn(x)·sgn(ẋ), which for x < 0 pushes *with* the motion and feeds energy
  into the rod (high-load runs then oscillate and depend on the step size);
  here the velocity-sign part always opposes the motion, and equals eq. (6)
  for x > 0.

K_aero scales with dynamic pressure: the aerodynamic stiffness at the rod is
up to about 2e6 N/m at the highest dynamic pressure of the envelope
(:data:`STIFFNESS_PER_DYNAMIC_PRESSURE`, N/m per Pa, for 15 kPa).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Aerodynamic stiffness at the rod per unit dynamic pressure: 2e6 N/m at 15 kPa.
STIFFNESS_PER_DYNAMIC_PRESSURE = 2.0e6 / 15.0e3
#: Position scale (m) that regularises |x|^α near zero for α < 1.
POSITION_SCALE = 1e-4
#: Velocity scale (m/s) of the smooth sign of Coulomb friction, tanh(ẋ / v_ε).
VELOCITY_SCALE = 1e-3
#: Velocity scale (m/s) of eq. (6)'s smooth velocity sign: the load there is up
#: to tens of kN, so a sharper sign acts as a huge Coulomb friction (stick-slip
#: at each reversal, sampled trajectories that depend on the step size); over
#: ±2 mm/s it stays a few per cent of the manoeuvre speeds.
LOAD_VELOCITY_SCALE = 2e-3
#: Reference position (m) for K_aero: K_aero |x|^α equals stiffness·x at 10 mm.
REFERENCE_POSITION = 0.01


def _signed_power(x: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """x·(x² + x_ε²)^((α-1)/2): a smooth |x|^α sgn(x) normalised at REFERENCE_POSITION."""
    shape = (x * x + POSITION_SCALE ** 2) ** (0.5 * (alpha - 1.0))
    ref = (REFERENCE_POSITION ** 2 + POSITION_SCALE ** 2) ** (0.5 * (alpha - 1.0))
    return x * shape / ref


def _signed_power_slope(x: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """d/dx of :func:`_signed_power`."""
    r2 = x * x + POSITION_SCALE ** 2
    ref = (REFERENCE_POSITION ** 2 + POSITION_SCALE ** 2) ** (0.5 * (alpha - 1.0))
    return r2 ** (0.5 * (alpha - 1.0)) * (1.0 + (alpha - 1.0) * x * x / r2) / ref


@dataclass(frozen=True)
class AeroLoad:
    """
    Aerodynamic load on the rod, arrays over the batch of flight conditions.

    ``stiffness``: K_aero expressed as the stiffness at the rod (N/m) at the
    10 mm reference deflection; ``offset``: F_0 (N); ``exponent``: α;
    ``velocity_sign``: True for the eq. (6) form, False for the restoring
    hinge-moment form.
    """

    stiffness: np.ndarray
    offset: np.ndarray
    exponent: np.ndarray
    velocity_sign: np.ndarray

    def force(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Load force F_L (N); positive F_L opposes positive rod motion (eq. 4)."""
        power = self.stiffness * _signed_power(x, self.exponent)
        eq6 = np.abs(power) * np.tanh(v / LOAD_VELOCITY_SCALE)
        return np.where(self.velocity_sign, eq6, power) + self.offset

    def slopes(self, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dx, dF/dv), for the implicit integrator's Jacobian."""
        slope = self.stiffness * _signed_power_slope(x, self.exponent)
        th = np.tanh(v / LOAD_VELOCITY_SCALE)
        mag = self.stiffness * np.abs(_signed_power(x, self.exponent))
        dfx = np.where(self.velocity_sign, slope * np.sign(x) * th, slope)
        dfv = np.where(self.velocity_sign, mag * (1.0 - th * th) / LOAD_VELOCITY_SCALE, 0.0)
        return dfx, dfv

    def max_force(self, deflection: float | np.ndarray) -> np.ndarray:
        """Largest |F_L| over |x| <= ``deflection`` (m)."""
        return (np.abs(self.stiffness * _signed_power(np.asarray(deflection), self.exponent))
                + np.abs(self.offset))
