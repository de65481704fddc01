"""
The tuned energy-balance statistic: a CUSUM test against a learnt load signature.

Observation: the per-sample energy difference (the integrand of eq. 26),
normalised by the Fault Model's power scale,

    z_k = ΔP_k / (K_IN K_p K(e_M)),   ΔP_k = P(u - x) - P(u - x_M),   e_M = u - x_M.

With x = x_M + δ + n (δ the load's signature on the rod, n the sensor noise)
z_k ≈ -2 e_M (δ + n) + (δ + n)²: its noise part has mean σ² and variance
4 e_M² σ² + 2σ⁴, both known once σ is (σ is estimated online from second
differences of x - x_M, robustly).

Signature model: linearising eq. (17) in the load, a force F adds
-|v| F / (2 S ΔP_ext) to the rod speed, and the actuator loop filters the
speed error with its gain K: dδ/dt = -K δ + g. Load regressors (what a
disconnection removes) are the loop-filtered responses s_j to g_j for
F = F_0 (|v|), the hinge stiffness (x|v|) and the eq. (6) form (|x| v);
nuisance regressors (present whether connected or not) cover what the Fault
Model gets wrong: flow gain and Coulomb friction (v), viscous friction (v|v|),
servo-valve lag and compressibility (dv/dt), and the noise mean (a constant).
In the energy domain each becomes ψ_j = -2 e_M s_j.

Reference: weighted least squares over the data older than
``reference_delay`` (blocks of 1 s, exponential memory ``reference_memory``)
gives the load parameters θ̂ and the nuisance η̂. The load reference is used
only when it is significant, χ² = θ̂ᵀ Cov(θ̂)⁻¹ θ̂ > ``load_significance``
(a flight without load never drifts towards an alarm), and is shrunk by
(1 - 3/χ²).

Test: with m_k = ψ_L,kᵀ θ̂ the predicted load energy signature and
ε_k = z_k - (nuisance prediction), the log-likelihood ratio of
"disconnected" (θ = 0) against "connected as in the reference" is
l_k = w_k m_k (m_k / 2 - ε_k), w_k = 1/(4 e_M² σ² + 2σ⁴), and the CUSUM
S_k = max(0, S_{k-1} + l_k) raises the raw alarm above the threshold h.
Its drift is -w m²/2 while connected and +w m²/2 once disconnected, so the
detection time is about 2h / (signature energy per second) and shrinks with
faster sampling (more independent samples per second).
"""
from __future__ import annotations

import numpy as np

from .energy import force_gain, input_power
from .fault_model import loop_gain
from .parameters import ActuatorParameters
from .statistic import StatisticOutput
from .window import SlidingSum

N_LOAD = 3
#: Regressors: three load terms, three nuisance terms and a constant offset.
N_REG = 7
#: Regressor scales: forces in N, stiffness terms at 10 mm, viscous term at 50 mm/s.
POSITION_REF = 0.01
VELOCITY_REF = 0.05
LAG_REF = 1e-3
BLOCK = 1.0
#: Prior standard deviations of the regression coefficients: loads of the
#: envelope (F_0 20 kN, stiffness terms 40 kN at 10 mm) and the actuator's
#: tolerances (flow gain 5 %, viscous friction 1 kN at 50 mm/s, lag 5 ms,
#: offset 100 µm). They keep a reference made of few manoeuvres from
#: extrapolating to implausible loads, and separate load from model error.
PRIOR_STD = np.array([2e4, 4e4, 4e4, 0.05, 1e3, 5.0, 1e-4])
#: Largest per-sample separation of the hypotheses, in noise standard deviations,
#: and the Huber bound of the innovation beyond it: one sample moves the CUSUM
#: by at most A_MAX·(A_MAX/2 + HUBER).
A_MAX = 2.0
HUBER = 2.0
#: The load prediction is used only beyond this many of its own standard
#: deviations, so a reference never extrapolates to motions it has not seen.
PREDICTION_SIGMAS = 1.0
#: Robust noise estimate: mean |second difference| of x - x_M, each clipped at CLIP times it.
CLIP = 5.0
#: sqrt(6)·sqrt(2/π): mean |Δ²n| / σ for white Gaussian n.
MEAN_ABS_D2 = np.sqrt(6.0) * np.sqrt(2.0 / np.pi)


class TunedStatistic:
    """CUSUM of the energy-difference log-likelihood ratio (see module doc)."""

    def __init__(self, actuator: ActuatorParameters, config, sample_period: float) -> None:
        a = actuator
        self.a, self.ts = a, sample_period
        self.threshold = config.threshold
        self.significance = config.load_significance
        self.fixed_sigma = config.noise_std
        self.noise_alpha = min(1.0, sample_period / config.noise_memory)
        self.block_len = max(1, int(round(BLOCK / sample_period)))
        self.delay_blocks = int(np.ceil(config.reference_delay / BLOCK))
        self.forget = np.exp(-BLOCK / config.reference_memory)
        self.scale = 1.0 / (2.0 * a.piston_area * a.supply_pressure)
        self.power_scale = force_gain(a) * a.position_gain
        self.e_sat = a.control_input_limit / a.position_gain
        self._energy = SlidingSum(max(1, int(round(config.window / sample_period))))
        self._shape: tuple[int, ...] | None = None

    def _init_state(self, shape: tuple[int, ...]) -> None:
        self._shape = shape
        zeros = np.zeros(shape)
        self._prev: tuple | None = None
        self._s = np.zeros(shape + (N_REG - 1,))
        self._one = np.ones(shape + (1,))
        self._v_prev = zeros
        self._d = [zeros, zeros]
        self._n_d2 = np.zeros(shape, dtype=int)
        self._abs_d2 = zeros
        self._block = self._empty_stats()
        self._blk_n = 0
        self._ring: list[tuple[np.ndarray, ...]] = []
        self._ref = self._empty_stats()
        self._beta = np.zeros(shape + (N_REG,))
        self._theta = np.zeros(shape + (N_LOAD,))
        self._cov_load = np.zeros(shape + (N_LOAD, N_LOAD))
        self._sigma_eff = np.full(shape, np.inf)
        self._s2_eff = np.ones(shape)
        self._usable = np.zeros(shape, dtype=bool)
        self._cusum = zeros

    def _empty_stats(self) -> tuple[np.ndarray, ...]:
        """(Σ φφᵀ, Σ φ δ, Σ δ², count) of the position-domain regression."""
        shape = self._shape
        return (np.zeros(shape + (N_REG, N_REG)), np.zeros(shape + (N_REG,)),
                np.zeros(shape), np.zeros(shape))

    def _regressors(self, u: np.ndarray, x_m: np.ndarray) -> np.ndarray:
        """Loop-filtered signature regressors [s_j, 1] at this sample (position domain)."""
        if self._prev is not None:
            u0, xm0 = self._prev
            v = (x_m - xm0) / self.ts
            xbar = 0.5 * (x_m + xm0)
            err = u0 - xbar
            k = np.where(np.abs(err) < self.e_sat, loop_gain(self.a, err), 0.0)
            decay = np.exp(-k * self.ts)
            gain = np.where(k > 0.0, (1.0 - decay) / np.where(k > 0.0, k, 1.0), self.ts)
            av = np.abs(v)
            forcing = np.stack([
                -self.scale * av,
                -self.scale * xbar * av / POSITION_REF,
                -self.scale * np.abs(xbar) * v / POSITION_REF,
                v,
                -self.scale * av * v / VELOCITY_REF,
                (v - self._v_prev) / self.ts * LAG_REF,
            ], axis=-1)
            self._v_prev = v
            self._s = decay[..., None] * self._s + gain[..., None] * forcing
        self._prev = (u, x_m)
        return np.concatenate([self._s, self._one], axis=-1)

    def _noise(self, residual: np.ndarray) -> np.ndarray:
        """Sensor σ from the mean |second difference| of the fit residual (robust, online)."""
        d2 = np.abs(residual - 2.0 * self._d[1] + self._d[0])
        self._d = [self._d[1], residual]
        self._n_d2 = self._n_d2 + 1
        valid = self._n_d2 >= 3
        warm = self._n_d2 < 3 + int(1.0 / self.noise_alpha)
        alpha = np.where(warm, 1.0 / np.maximum(self._n_d2 - 2, 1), self.noise_alpha)
        clipped = np.where(warm, d2, np.minimum(d2, CLIP * self._abs_d2))
        self._abs_d2 = np.where(valid, self._abs_d2 + alpha * (clipped - self._abs_d2), 0.0)
        if self.fixed_sigma > 0.0:
            return np.full(self._shape, self.fixed_sigma)
        return self._abs_d2 / MEAN_ABS_D2

    def _push_block(self) -> None:
        """Close a 1 s block; the block older than the delay joins the reference fit."""
        self._ring.append(self._block)
        self._block = self._empty_stats()
        self._blk_n = 0
        if len(self._ring) <= self.delay_blocks:
            return
        old = self._ring.pop(0)
        self._ref = tuple(self.forget * r + o for r, o in zip(self._ref, old))
        ref_a, ref_b, ref_yy, ref_n = self._ref
        # Posterior mean under the prior, noise variance at the sensor's σ.
        noise_var = np.maximum(self._abs_d2 / MEAN_ABS_D2, 1e-9) ** 2
        prior = noise_var[..., None] / PRIOR_STD ** 2
        cov = np.linalg.inv(ref_a + np.eye(N_REG) * prior[..., None, :])
        beta = np.einsum('...ij,...j->...i', cov, ref_b)
        # Residual variance: sensor noise plus what the signature model misses.
        rss = np.maximum(ref_yy - 2.0 * np.einsum('...i,...i->...', beta, ref_b)
                         + np.einsum('...i,...ij,...j->...', beta, ref_a, beta), 0.0)
        dof = ref_n - N_REG
        self._sigma_eff = np.where(dof > 0, np.sqrt(rss / np.maximum(dof, 1.0)), np.inf)
        self._s2_eff = np.where(np.isfinite(self._sigma_eff), self._sigma_eff, 1.0) ** 2
        theta = beta[..., :N_LOAD]
        info = np.linalg.inv(cov[..., :N_LOAD, :N_LOAD])
        chi2 = np.einsum('...i,...ij,...j->...', theta, info, theta) / self._sigma_eff ** 2
        self._usable = (chi2 > self.significance) & (dof > 0)
        shrink = np.clip(1.0 - N_LOAD / np.maximum(chi2, 1e-30), 0.0, 1.0)
        self._theta = theta * shrink[..., None]
        self._cov_load = np.nan_to_num(
            cov[..., :N_LOAD, :N_LOAD] * (self._sigma_eff ** 2)[..., None, None])
        self._beta = beta

    def update(self, x: np.ndarray, u: np.ndarray, x_m: np.ndarray,
               restart: np.ndarray) -> StatisticOutput:
        if self._shape is None:
            self._init_state(np.shape(x))
        phi = self._regressors(u, x_m)
        delta_y = x - x_m
        fitted = np.einsum('...i,...i->...', phi, self._beta)
        sigma = self._noise(delta_y - fitted)
        stats = (phi[..., :, None] * phi[..., None, :], phi * delta_y[..., None],
                 delta_y * delta_y, self._one[..., 0])
        self._block = tuple(acc + new for acc, new in zip(self._block, stats))
        self._blk_n += 1
        if self._blk_n == self.block_len:
            self._push_block()
        # The energy test: z against its expectation connected (μ0) and disconnected (μ1).
        e_m = u - x_m
        power = input_power(self.a, u - x) - input_power(self.a, e_m)
        de, _ = self._energy.update(power * self.ts)
        z = power / (self.power_scale * loop_gain(self.a, e_m))
        phi_load = phi[..., :N_LOAD]
        load = np.einsum('...i,...i->...', phi_load, self._theta)
        load_sd = np.sqrt(np.maximum(np.einsum(
            '...i,...ij,...j->...', phi_load, self._cov_load, phi_load), 0.0))
        load = np.sign(load) * np.maximum(np.abs(load) - PREDICTION_SIGMAS * load_sd, 0.0)
        nuisance = fitted - np.einsum('...i,...i->...', phi_load, self._beta[..., :N_LOAD])
        mu0 = expected_energy(e_m, nuisance + load, sigma)
        mu1 = expected_energy(e_m, nuisance, sigma)
        s2 = self._s2_eff
        sd = np.sqrt(4.0 * e_m ** 2 * s2 + 2.0 * s2 ** 2)
        # Gaussian LLR a·ν of θ = 0 against θ = θ̂, bounded (see A_MAX, HUBER).
        sep = (mu1 - mu0) / sd
        a = np.minimum(np.abs(sep), A_MAX)
        nu = np.clip(np.sign(sep) * (z - 0.5 * (mu0 + mu1)) / sd, -(0.5 * a + HUBER),
                     0.5 * a + HUBER)
        llr = a * nu
        self._cusum = np.where(self._usable, np.maximum(0.0, self._cusum + llr), 0.0)
        ready = self._n_d2 >= 3
        return StatisticOutput(de, self._cusum, self._cusum > self.threshold, ready)


def expected_energy(e_m: np.ndarray, delta: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """E[z] for a signature δ and sensor σ: (e_M - δ)² - e_M² + σ² (from z ≈ e_y² - e_M²)."""
    return -2.0 * e_m * delta + delta * delta + sigma * sigma
