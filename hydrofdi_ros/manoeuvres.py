"""
Commanded rod-position profiles u(t): rate-limited steps, ramps, rolls, calm flight.

Every profile is seeded, sampled at the flight control computer's sample
instants t_k, bounded by its amplitude around a trim position, and rate
limited (aileron rate limits of about 40-60 °/s give 35-55 mm/s at the rod
for a 0.0525 m lever).
"""
from __future__ import annotations

import numpy as np

#: Commanded rod rate limit, m/s.
RATE_LIMIT = 0.04
#: Flight manoeuvres; ``resolution`` is the calibration manoeuvre of Remark 2.
FLIGHT_MANOEUVRES = ('steps', 'ramps', 'roll', 'calm', 'mixed')
MANOEUVRES = FLIGHT_MANOEUVRES + ('resolution',)


def rate_limit(target: np.ndarray, dt: float, rate: float = RATE_LIMIT) -> np.ndarray:
    """Follow ``target`` with increments of at most ``rate``·dt per sample."""
    out = np.empty_like(target)
    out[0] = target[0]
    step = rate * dt
    for k in range(1, target.size):
        out[k] = out[k - 1] + np.clip(target[k] - out[k - 1], -step, step)
    return out


def _holds(t: np.ndarray, rng: np.random.Generator, low: float, high: float,
           hold: tuple[float, float]) -> np.ndarray:
    """Piecewise-constant levels drawn in [low, high], each held 2-6 s (or ``hold``)."""
    levels = np.empty_like(t)
    k = 0
    while k < t.size:
        n = max(1, int(rng.uniform(*hold) / max(t[1] - t[0], 1e-9)))
        levels[k:k + n] = rng.uniform(low, high)
        k += n
    return levels


def _steps(t, amp, rng):
    return _holds(t, rng, -amp, amp, (2.0, 6.0))


def _ramps(t, amp, rng):
    # Slow trapezoids: the rate limit is a fifth of the nominal one.
    return rate_limit(_holds(t, rng, -amp, amp, (3.0, 8.0)), t[1] - t[0], RATE_LIMIT / 5.0) \
        if t.size > 1 else np.zeros_like(t)


def _roll(t, amp, rng):
    f = rng.uniform(0.15, 0.5)
    env = _holds(t, rng, 0.4, 1.0, (4.0, 10.0))
    return amp * env * np.sin(2.0 * np.pi * f * t + rng.uniform(0, 2 * np.pi))


def _calm(t, amp, rng):
    # Low-pass filtered noise (turbulence corrections), about a tenth of the amplitude.
    w = rng.standard_normal(t.size)
    a = np.exp(-(t[1] - t[0]) / 1.5) if t.size > 1 else 0.0
    y = np.empty_like(w)
    acc = 0.0
    for k in range(t.size):
        acc = a * acc + np.sqrt(1.0 - a * a) * w[k]
        y[k] = acc
    return 0.1 * amp * y


def _mixed(t, amp, rng):
    parts = [_steps, _roll, _ramps]
    seg = _holds(t, rng, 0.0, 4.0, (6.0, 12.0)).astype(int)
    out = _calm(t, amp, rng)
    for i, fn in enumerate(parts):
        out = np.where(seg == i + 1, fn(t, amp, rng), out)
    return out


def _resolution(t, amp, rng):
    # Remark 2: the smallest prescribed position change, back and forth every 4 s.
    return np.where((t // 4.0) % 2 == 1, 0.5 * amp, -0.5 * amp)


_PROFILES = {'steps': _steps, 'ramps': _ramps, 'roll': _roll, 'calm': _calm, 'mixed': _mixed,
             'resolution': _resolution}


def command_profile(kind: str, t: np.ndarray, amplitude: float, trim: float,
                    rng: np.random.Generator) -> np.ndarray:
    """Commanded rod position u(t_k) (m) of manoeuvre ``kind`` around ``trim``."""
    if kind not in _PROFILES:
        raise ValueError(f'manoeuvre {kind!r} is not one of {", ".join(MANOEUVRES)}')
    u = trim + _PROFILES[kind](t, amplitude, rng)
    return rate_limit(u, t[1] - t[0]) if t.size > 1 else u
