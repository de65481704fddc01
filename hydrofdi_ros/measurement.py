"""The rod position sensor: additive Gaussian noise and optional quantisation."""
from __future__ import annotations

import numpy as np


def measure(position: np.ndarray, noise_std: float | np.ndarray, quantisation: float | np.ndarray,
            rng: np.random.Generator) -> np.ndarray:
    """
    Noisy, quantised samples y = q·round((x + n)/q), n ~ N(0, σ²); q = 0 means none.

    ``noise_std`` and ``quantisation`` (m) broadcast against the leading axis of
    ``position`` (one value per flight condition).
    """
    x = np.asarray(position, dtype=float)
    shape = (-1,) + (1,) * (x.ndim - 1)
    sigma = (np.reshape(np.asarray(noise_std, dtype=float), shape) if np.ndim(noise_std)
             else noise_std)
    q = (np.reshape(np.asarray(quantisation, dtype=float), shape) if np.ndim(quantisation)
         else quantisation)
    y = x + sigma * rng.standard_normal(x.shape)
    q = np.broadcast_to(q, y.shape)
    return np.where(q > 0.0, np.round(y / np.where(q > 0.0, q, 1.0)) * q, y)
