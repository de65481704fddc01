"""
The tuned energy-balance statistic: a CUSUM test against a learnt load signature.

Observation: the per-sample energy difference (the integrand of eq. 26),
normalised by the Fault Model's power scale,

    z_k = ΔP_k / (K_IN K_p K(e_M)),   ΔP_k = P(u - x) - P(u - x_M),   e_M = u - x_M.

With x = x_M + δ + n (δ the load's signature on the rod, n the sensor noise)
z_k ≈ -2 e_M (δ + n) + (δ + n)²: its noise part has mean σ² and variance
4 e_M² σ² + 2σ⁴, both known once σ is (σ is estimated online from second
differences of the fit residual of x - x_M, robustly, once per 1 s block).

Signature model: linearising eq. (17) in the load (and keeping the cross terms of its
square with F_0, SECOND_ORDER), a force F adds
-|v| F / (2 S ΔP_ext) to the rod speed, and the actuator loop filters the
speed error with its gain K: dδ/dt = -K δ + g. Load regressors (what a
disconnection removes) are the loop-filtered responses s_j to g_j for
F = F_0 (|v|), the hinge stiffness (x|v|) and the eq. (6) form (|x| v), their
second-order cross terms with F_0 (x v and |x||v|, SECOND_ORDER), and a
constant (a sensor or valve null bias, or the leakage droop under F_0): over a
flight without rest it is one with F_0's one-signed signature, so it goes with
the load, whose prediction a disconnection takes away; as a nuisance, the split
mispredicted the slow motion after large manoeuvres (docs/detector.md).
Nuisance regressors (present whether connected or not) cover what the Fault
Model gets wrong: flow gain and Coulomb friction (v), viscous friction (v|v|),
servo-valve lag and compressibility (dv/dt), and at 0.01 s the oil column's
compression under eq. (6)'s load (d(|x| sgn v)/dt, see COMPLIANCE_SPEED).
In the energy domain each becomes ψ_j = -2 e_M s_j.

Reference: weighted least squares over the data older than
``reference_delay`` (blocks of 1 s, exponential memory ``reference_memory``)
gives the load parameters θ̂ and the nuisance η̂. The load changes with the
dynamic pressure, so it is modelled as θ e^{ρt}, with a falling rate ρ chosen
on a grid (RATE_GRID) and t counted from the block being tested: the fit then
predicts the load now, not its mean over the memory (a load falling 1 %/s
otherwise looked, 40 s on, like a disconnection). The load reference is used
only when it is significant, χ² = θ̂ᵀ Cov(θ̂)⁻¹ θ̂ > ``load_significance``
(a flight without load or bias never drifts towards an alarm; a bias alone makes
it significant, but it stays after a disconnection), and made of at least
``reference_min`` seconds of data (a fit of one or two manoeuvres can be
significant yet extrapolate wrongly to the next), made of motion both ways
(see MAX_OFFSET_FLOW_CORRELATION), and is shrunk by (1 - 4/χ²). A moving
sample is tested only where the reference has seen the rod move the same way
(:mod:`.seen_region`), and a little beyond the positions seen, against the
load's position-independent part alone (POSITION_LOAD_ERROR). While S is
above a quarter of the level, the blocks recorded in motion since S last left
zero are held back from the reference (at most 10 s), so that a disconnection
being detected is not learnt as a load gone.

Test: with m_k = ψ_L,kᵀ θ̂ the predicted load energy signature and
ε_k = z_k - (nuisance prediction), the log-likelihood ratio of
"disconnected" (θ = 0) against "connected as in the reference" is
l_k = w_k m_k (m_k / 2 - ε_k), w_k = 1/(4 e_M² σ² + 2σ⁴), and the CUSUM
S_k = max(0, S_{k-1} + l_k) raises the raw alarm above the threshold h.
The prediction's uncertainty (in w_k) is the reference's Cov(θ̂) and, where
the load forces' parts cancel, a fraction of the part they cancel (model
error biases their ratio; CANCELLATION_ERROR); m_k is shrunk towards 0 by
half the reference's misfit (MISFIT_SIGMAS).
A raw alarm that has held for the confirmation time raises the flag only
with S at least ``confirmation_margin`` times the level (1.25 at 0.01 s),
and a sample the test leaves out counts towards that time only with S there.
Its drift is -w m²/2 while connected and +w m²/2 once disconnected, so the
detection time is about 2h / (signature energy per second) and shrinks with
faster sampling (more independent samples per second).
"""
from __future__ import annotations

import numpy as np

from .energy import power_difference
from .fault_model import loop_gain
from .parameters import ActuatorParameters
from .reduced_model import control_input, rod_velocity
from .seen_region import EMPTY, SeenRegion, block_range, merge_ranges
from .statistic import StatisticOutput
from .window import SlidingSum

#: Regressors: the constant, three load forces and their two second-order terms (columns
#: 0-5), then the nuisance terms: the oil column's compression (column 6, at sample periods
#: below COMPLIANCE_MAX_PERIOD only), the flow gain, viscous friction and lag; all but the
#: constant are loop-filtered (see _regressors). N_REG counts them without the compression.
N_LOAD = 6
N_REG = 9
F0 = 1
#: The oil column's compression under eq. (6)'s velocity-sign load, K|x|^α sgn(v): it swings
#: by 2K|x|^α at each reversal, the column (stiffness 2βS²/V) gives way by that over its
#: stiffness, and the loop takes it back: forcing -d(|x| sgn v)/dt, sgn v smoothed over
#: COMPLIANCE_SPEED, coefficient K/k_oil (prior COMPLIANCE_PRIOR; 0.011 on our plant at
#: 15 kPa, 0.047 on a column 4 times softer). The first-order signature model lacks it; on
#: the soft plant P12 it was most of the misfit that false-alarmed at 0.01 s. It disappears
#: with the load, but as a load term its misfit moves the connected prediction alone, and
#: false-alarmed (P12's 0.01 s grid, condition 51); as a nuisance term it is kept in the
#: disconnected prediction, where it costs evidence but cannot raise an alarm. At 0.1 s a
#: reversal is one or two samples, and the term false-alarmed (P2's 0.1 s grid, condition
#: 246) and lost runs: it is used below COMPLIANCE_MAX_PERIOD only (docs/detector.md).
COMPLIANCE_SPEED = 1e-3
COMPLIANCE_PRIOR = 0.05
COMPLIANCE_MAX_PERIOD = 0.05
#: Second order in the load (columns 4 and 5, from SECOND_ORDER): eq. (17) gives the loaded speed
#: v·sqrt(1 - sgn(v) F/(SΔP)) = v·(1 - sgn(v) F/(2SΔP) - F²/(8S²ΔP²) - ...), and the first-order
#: regressors keep the first term. Loads of the envelope reach F/(SΔP) = 0.7 (13 kN of F_0
#: and 20 kN of hinge moment at 10 mm against 47 kN of stall force), where the square is no
#: longer small. Its cross term with F_0, 2F_0·(load at x), forces -x v F_0 k/(4S²ΔP²) with
#: the hinge moment k x and -|x||v| F_0 K/(4S²ΔP²) with eq. (6)'s K|x| sgn v: regressors of
#: x v and |x||v|, coefficients F_0·(load at 10 mm)/(2SΔP), a disconnection removes them.
#: F_0² goes into the flow gain's v, k² x² into x² v (measured: little). On a noise-free
#: nominal flight, the whole flight fitted: random seed 7, condition 224 (8.9 mm hinge `steps`,
#: F_0 -12.9 kN, 12.4 kPa) 35.0 -> 14.5 µm RMS left of its 213 µm signature; condition 180 (an
#: 8.2 mm hinge roll at 0.1 s) 14.0 -> 3.7 µm; condition 274 (a 6.6 mm eq. (6) roll) 3.5 ->
#: 2.1 µm. The prior is the envelope's coefficient, 13 kN × 20 kN/(2SΔP) = 2.8 kN: at 10 kN
#: the 0.01 s grid's condition 250 was flagged 5.9 -> 10.7 s after its fault; at 1 kN the
#: grid's condition 222 (SNR 61) 0.98 -> 7.92 s, while seed 23's condition 26 (8.5 mm hinge
#: `ramps`), flagged 3.6 -> 18.5 s at 3 and 10 kN, kept its 3.6 s. They are left out of the
#: forces whose cancellation is an error (CANCELLATION_ERROR): counted in, the 0.01 s grid's
#: condition 223 was flagged 12.6 -> 29.3 s after its fault, and seed 11's 230 11.6 -> 24.1 s.
#: A product of two loads goes with q², but the terms are scaled as the first-order ones (by q
#: with air data, by e^{ρt} with the load rate, their prior likewise): exact at a constant
#: dynamic pressure, the battery's; under the falls (docs/results.md) no false alarm more, with
#: air data none. The significance gate (``load_significance``, 15) now sums six terms.
SECOND_ORDER = 4
SECOND_ORDER_PRIOR = 3e3
#: Regressor scales: forces in N, stiffness terms at 10 mm, viscous term at 50 mm/s.
POSITION_REF = 0.01
VELOCITY_REF = 0.05
LAG_REF = 1e-3
BLOCK = 1.0
#: Prior standard deviations of the regression coefficients: a bias of 100 µm, loads of the
#: envelope (F_0 20 kN, stiffness terms 40 kN at 10 mm) and the actuator's tolerances
#: (flow gain 5 %, viscous friction 1 kN at 50 mm/s, lag 5 ms), and SECOND_ORDER_PRIOR. They
#: keep a reference made of few manoeuvres from extrapolating to implausible loads, and
#: separate load from model error.
PRIOR_STD = np.array([1e-4, 2e4, 4e4, 4e4, SECOND_ORDER_PRIOR, SECOND_ORDER_PRIOR, 0.05, 1e3,
                      5.0])
#: Largest per-sample separation of the hypotheses, in noise standard deviations,
#: and the Huber bound of the innovation beyond it: one sample moves the CUSUM
#: by at most A_MAX·(A_MAX/2 + HUBER) (10.5). It was 2: at 0.1 s the loop (15 1/s)
#: answers a step within one or two samples, whose separation of 3-10 σ was cut to 2
#: (paper grid at 0.1 s: SNR >= 10 within 10 s 28 -> 30 of 34, mean 4.94 -> 3.75 s).
A_MAX = 3.0
HUBER = 2.0
#: The load prediction is used only beyond this many of its own standard deviations (Cov(θ̂)
#: and the cancelled forces' error, which stay in the test's variance) ... 0 since 2026-12-23:
#: beside the misfit margin, 0.1 only cost evidence (on the whole battery, 130 rows: no false
#: alarm more, 5 <= SNR < 10 within 10 s 1 738 -> 1 818 of 4 519, SNR >= 10 4 124 -> 4 144 of
#: 5 035, the highest S before a fault up by at most 0.17 of the level; docs/detector.md). It
#: stays a constant: the statistic before 2026-12-22's terms (0.5) is rebuilt from it in a test.
PREDICTION_SIGMAS = 0.0
#: ... and beyond this many times the reference's misfit: the RMS of what its fit left
#: beyond the sensor noise, sqrt(σ_eff² - (1 + MISFIT_TOLERANCE)·σ²) (σ from second
#: differences; the tolerance absorbs that estimator's few per cent). A fit that misses the
#: flight by m RMS (the plant's lags at a reversal, which the regressors lack) cannot
#: predict a signature finer than m. The margin alone (0.5 before) had to cover it: on P12's
#: 0.01 s grid, condition 318 (misfit 16 µm, σ 20 µm) false-alarmed at 0.25 or 0.1, and P2's
#: 0.1 s grid at 0.1. With 0.1 and 0.5 here, on the 27 rows of the near misses
#: (docs/detector.md): no false alarm more, SNR >= 10 within 10 s 1 428 -> 1 428,
#: 5 <= SNR < 10 385 -> 421, the 0.01 s grids' peaks 0.74-1.58 -> 0.63-1.18 of the level.
MISFIT_SIGMAS = 0.5
#: The share of σ² beyond which σ_eff² counts as misfit: on a typical flight of our plant
#: σ_eff² is about 1.03 σ² (the second-difference estimator's spread), so m = 0 there.
MISFIT_TOLERANCE = 0.1
#: Relative error of the load forces where they cancel. The predicted signature is a sum of
#: the load terms' parts c_j = φ_j θ̂_j. Where the three forces' parts (F_0, hinge, eq. (6))
#: share a sign, the fit has seen their sum; where forces of opposite signs cancel (the
#: offset F_0 against the hinge moment at some deflection), the sum rests on the ratio of
#: their coefficients, which the model errors the signature model lacks (the exponent α,
#: friction) bias beyond Cov(θ̂). So the part they cancel, Σ_j |c_j| - |Σ_j c_j| over the
#: forces, times CANCELLATION_ERROR is a standard deviation of the prediction, in the test's
#: variance (and in its shrink, PREDICTION_SIGMAS, while that was 0.1). Random seed 277,
#: condition 286 (a 9.3 mm hinge `steps` flight, 0.01 s): in a 5.8 mm step F_0's -167 µm, the
#: hinge's +82 and eq. (6)'s -22 predicted -109 µm where the flight had -15 at most, and S
#: went to 1.39 times the level before a rest, which then confirmed it (a false alarm); with
#: 0.15, 0.2 and 0.3, at most 0.83, 0.63 and 0.37 times it (fitted to first order; with the
#: SECOND_ORDER terms 0.14 with or without the error). The constant (a sensor bias, the droop
#: under F_0) is not a force whose ratio model error biases: counted in, a -30 µm sensor
#: bias cost random seed 7 half its SNR >= 10 runs within 10 s (docs/detector.md).
CANCELLATION_ERROR = 0.2
#: Largest correlation of the load offset's regressor (F_0: |v|) with the flow gain's (v) in
#: a usable reference. Moving one way only they coincide, and a fit of one big step splits
#: its model error between F_0 and the flow gain, mispredicting the first big step back
#: (paper grid at 0.01 s, 8 mm steps at 15 kPa: 130 µm, a false alarm on all four plants
#: tried). That flight's reference had small steps back: correlation 0.89; at 0.8, the
#: direction seen least holds at least about a tenth of the motion energy.
MAX_OFFSET_FLOW_CORRELATION = 0.8
#: Beyond the seen positions (but within OFFSET_MARGIN of them, :mod:`.seen_region`) a
#: moving sample is tested against the load's position-independent part only, the constant
#: and F_0, and only where that part has the sign of the whole prediction (the smaller of
#: the two, in size); the position-dependent parts (hinge stiffness, eq. (6), their second-order
#: terms), which the fit
#: extrapolates there, count as a standard deviation of the prediction, POSITION_LOAD_ERROR
#: times their sum. F_0's signature depends on the speed alone, and the seen speeds bound it.
#: On the whole battery (130 rows, against leaving those samples out): no false alarm more,
#: SNR >= 10 within 10 s 4 144 -> 4 176 of 5 035, 5 <= SNR < 10 1 818 -> 1 845 of 4 519, no new
#: crossing of the level, the highest S before a fault up by at most 0.33 of it (random seed
#: 193, condition 137: 36-52 µm predicted beyond, about 15 µm flown). At 1, with OFFSET_MARGIN
#: 1: P10's seed 61, condition 104 (nominal) 0.54 -> 1.20 times the level for 2.5 s.
POSITION_LOAD_ERROR = 2.0
#: Evidence floor of the threshold: the raw alarm needs S above EVIDENCE_TIME seconds of
#: the drift the reference predicts once disconnected (a²/2 per sample with a at most
#: FLOOR_SEPARATION, an exponential mean over EVIDENCE_MEMORY seconds of the samples the
#: test uses). Where that drift is large (a high-load, high-SNR flight), a burst of model
#: error the size of h would otherwise alarm; there detection takes about a second of
#: evidence. Counted over the samples the test uses (not over rest), the floor holds
#: through a slow phase after large manoeuvres. FLOOR_SEPARATION is the separation cap the
#: floor was set with (A_MAX was 2): with the floor's drift at A_MAX = 3 the high-load
#: flights of random seed 7 waited for more evidence (SNR >= 10 within 10 s 19 -> 18 of 19).
EVIDENCE_TIME = 1.0
EVIDENCE_MEMORY = 10.0
FLOOR_SEPARATION = 2.0
#: The seen region (:mod:`.seen_region`) forgets with the reference: a block counts for
#: SEEN_MEMORIES reference memories (its weight in the fit is then below e^-3, 5 %), so that
#: hours of flight do not make the whole stroke "seen" for a reference of the last minutes.
SEEN_MEMORIES = 3.0
#: Hold-back of the reference: while S is above HOLD_FRACTION of the level, the blocks due to
#: join the reference that were recorded in motion since S last left zero wait (for at most
#: HOLD_TIME seconds), and join with the next block that does not wait. A disconnection
#: being detected then does not teach the reference that the load has gone (which shrinks
#: θ̂ and slows the test). Blocks from before the excursion join as ever: holding those too
#: held back the last connected manoeuvres and cost as much as it gained. A block at rest
#: joins (and with it the held ones): at rest a leaky plant's droop under load drifts, the
#: reference must follow it, and holding it raised a nominal S above the level for 0.2 s
#: (leaky plant P2, paper grid at 0.1 s, condition 246, against 0.95 of it without a hold).
HOLD_FRACTION = 0.25
HOLD_TIME = 10.0
#: Slow strokes: a sample near rest (|e_M| below ``tracking_threshold``) is tested when the
#: command moves (|du/dt| above STILL_COMMAND, 0.2 mm/s as ``motion_threshold``) in a slow
#: stroke, with |e_M| below SLOW_FACTOR times the threshold over the last SLOW_MEMORY seconds
#: (a peak hold that decays with that time). At rest the rod sits in its seals' friction and the
#: valve's null region, which the signature model lacks, and so it does at the reversal of a
#: fast stroke, where the plant's lags add to it. A slow stroke keeps |e_M| small too (the Fault
#: Model moves at K e_M: 0.05 mm at 15 1/s is 0.75 mm/s), but the rod moves and F_0's signature
#: is there: the 0.01 s grid's 0.5 mm eq. (6) rolls under 13 kN, conditions 144, 252 and 9 (SNR
#: 10-12), were flagged 15.3 -> 3.7 s, 18.0 -> 3.3 s and 13.3 -> 4.5 s after their faults.
#: Tested wherever the command moves, the reversals of the grid's 8 mm roll at 15 kPa
#: (condition 312) raised its highest S 0.68 -> 0.99 of the level on plant P1 and 0.60 -> 0.88
#: on P4; in slow strokes only, not at all (docs/detector.md).
STILL_COMMAND = 2e-4
SLOW_FACTOR = 4.0
SLOW_MEMORY = 1.0
#: Load rate: the load of a flight changes with its dynamic pressure, so the reference models it as
#: θ e^{ρ t} (every load term, the constant too, scaled alike), t measured from the middle of the
#: block being tested. The cost of a rate of RATE_GRID (1/s) is prequential: each block recorded
#: after RATE_MIN_DATA seconds of flight is, before it joins, predicted by each rate's last fit
#: (3 s ahead, as the test predicts), and its residual over the samples away from rest, in units of
#: the residual variance at ρ = 0, is summed with the reference's forgetting; plus
#: (ρ / RATE_PRIOR_STD)². The rate of least cost replaces the rate chosen (ρ = 0 at first) when it
#: saves more than RATE_EVIDENCE over it without the block it saved most on. One block's misfit is
#: not a trend (random seed 151, condition 132, a 9.6 mm `ramps` flight: one block recorded 12 s
#: before its fault saved 28 at -2 %/s, and that rate, in use from 0.8 s after the fault, took the
#: detection 2.3 -> 13.4 s; P2's and P3's condition 0 of seed 7, 1.0 -> 10.4 s, and seed 83's
#: condition 204, 4.1 -> 12.6 s, the same way), and evidence that fades does not end one (random
#: seed 163, condition 121, under a fall of 1 %/s: a rate chosen on two blocks went back to 0 as
#: their saving aged while the load went on falling, and S stayed above the level for 6.8 s).
#: Measured and not kept: ranked by the fit's own residual, the soft plant P1's model error was
#: fitted as a fall of 2 %/s before the fault (its paper grid at 0.01 s lost a run within 10 s, 95
#: -> 94 of 108); prequential from the first usable fit, one block that a young fit mispredicted
#: chose a fall of 2 %/s (P4, paper grid at 0.1 s, a run 9.8 -> 19.7 s; one run fewer within 10 s
#: on seven plants' 0.1 s grids). A block that no rate predicts to within RATE_OUTLIER residual
#: variances per sample is left out: a disconnection that joins the reference undetected is one
#: (random seed 17, condition 255, a 7 mm `mixed` flight: one block 2.6 s after its fault chose a
#: fall of 2 %/s, and its late detection went 16.5 -> 29.7 s).
#: Only falls: a load that rises is predicted too small at ρ = 0, which delays a detection but
#: never raises a false alarm, while a rise fitted to model error could. The rate in use is the
#: one chosen RATE_DELAY seconds before, and none is learnt while S is above HOLD_FRACTION of
#: the level: a change of dynamic pressure is smooth and lasts, and a disconnection that joins
#: the reference before it is flagged (a fall to zero, which the steepest rate fits best) must
#: not be learnt as a fall. Measured: a load falling 1 %/s, random seed 7, 2 false alarms of
#: 600 at ρ = 0, none now (paper grid at 0.01 s: 5 of 648, none now).
#: With air data (:meth:`TunedStatistic.dynamic_pressure`) the load's change is measured, not
#: learnt: the load terms are scaled by q / DYNAMIC_PRESSURE_REF sample by sample (the aerodynamic
#: load is proportional to the dynamic pressure q), the rate stays 0, and their prior, on the load
#: at the latest q, is scaled alike (at least MIN_LOAD_SCALE of it), so that a constant q gives
#: the fit without air data (to rounding). Measured: a load falling 1.5 %/s, random seed 7, 6
#: false alarms of 600 with the learnt rate, none with air data (docs/results.md).
DYNAMIC_PRESSURE_REF = 1e4
MIN_LOAD_SCALE = 0.01
RATE_GRID = np.linspace(-0.02, 0.0, 5)
RATE_PRIOR_STD = 0.01
RATE_DELAY = 5.0
RATE_EVIDENCE = 10.0
RATE_MIN_DATA = 20.0
RATE_OUTLIER = 3.0
ZERO_RATE = len(RATE_GRID) - 1
#: Robust noise estimate: mean |second difference| of x - x_M, each clipped at CLIP times it.
CLIP = 5.0
#: Floor of the test's noise variance, m² (1 nm).
MIN_VARIANCE = 1e-18
#: sqrt(6)·sqrt(2/π): mean |Δ²n| / σ for white Gaussian n.
MEAN_ABS_D2 = np.sqrt(6.0) * np.sqrt(2.0 / np.pi)


def _residual_sum_of_squares(beta: np.ndarray, a: np.ndarray, b: np.ndarray,
                             yy: np.ndarray) -> np.ndarray:
    """Return Σ (y - φᵀβ)² from the moments A = Σ φφᵀ, b = Σ φ y, yy = Σ y² (at least 0)."""
    return np.maximum(yy - 2.0 * np.einsum('...i,...i->...', beta, b)
                      + np.einsum('...i,...ij,...j->...', beta, a, beta), 0.0)


def _block_moments(rows: np.ndarray, weight: np.ndarray | None = None) -> tuple:
    """
    Return Σ w φφᵀ, Σ w φ y and Σ w y² over a block's rows [φ, y] (samples on the first axis).

    ``rows`` is (samples, batch..., rates, n + 1) for n regressors, ``weight`` (samples,
    batch...), w = 1 without it. The three are parts of one Gram matrix per batch element and
    rate, a matrix product: on a batch, faster than einsum's loops (bench/detector_cost.py).
    """
    n = rows.shape[-1] - 1
    p = np.moveaxis(rows, 0, -2)                    # batch..., rates, samples, n + 1
    pt = np.swapaxes(p, -1, -2)
    if weight is not None:
        pt = pt * np.moveaxis(weight, 0, -1)[..., None, None, :]
    g = pt @ p
    return g[..., :n, :n], g[..., :n, n], g[..., 0, n, n]


def _pick(a: np.ndarray, index: np.ndarray, batch: int) -> np.ndarray:
    """Take, per batch element, the rate grid point ``index`` from the axis after the batch's."""
    index = np.reshape(index, np.shape(index) + (1,) * (np.ndim(a) - batch))
    return np.take_along_axis(a, index, axis=batch).squeeze(axis=batch)


def _expand(a: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Give ``a`` (batch shape) trailing axes to broadcast against ``like`` (batch + more)."""
    return np.reshape(a, np.shape(a) + (1,) * (np.ndim(like) - np.ndim(a)))


class TunedStatistic:
    """
    CUSUM of the energy-difference log-likelihood ratio (see module doc).

    One implementation for a single actuator and for a batch: per-element
    state is a numpy scalar for one actuator (so that the per-sample
    arithmetic runs on scalars) and an array for a batch. The per-sample path
    computes the regressors, the energy difference and the test; the
    regression statistics and the noise estimate are computed once per 1 s
    block from the block's buffered samples.
    """

    def __init__(self, actuator: ActuatorParameters, config, sample_period: float) -> None:
        a = actuator
        self.a, self.ts = a, sample_period
        self.threshold = config.threshold
        self.significance = config.load_significance
        self.reference_min = config.reference_min
        self.tracking_threshold = config.tracking_threshold
        self.slow_bound = SLOW_FACTOR * config.tracking_threshold     # see STILL_COMMAND
        self.confirmation_margin = config.confirmation_margin
        self.fixed_sigma = config.noise_std
        #: The stamps' jitter σ_t (s), as the detector measures it (see take_stamp_jitter).
        self.stamp_jitter = 0.0
        # 2 / (1 + ρ) of σ_J² (see _jitter_weight).
        self._jitter_gain = 2.0 / (1.0 + float(np.exp(-loop_gain(a, 0.0) * sample_period)))
        self.noise_alpha = min(1.0, sample_period / config.noise_memory)
        self.noise_warm_up = 1 + int(1.0 / self.noise_alpha)
        self.drift_alpha = min(1.0, sample_period / EVIDENCE_MEMORY)
        self.slow_decay = np.exp(-sample_period / SLOW_MEMORY)
        self.block_len = max(1, int(round(BLOCK / sample_period)))
        self.delay_blocks = int(np.ceil(config.reference_delay / BLOCK))
        self.forget = np.exp(-BLOCK / config.reference_memory)
        self.seen_blocks = int(np.ceil(SEEN_MEMORIES * config.reference_memory / BLOCK))
        self.hold_blocks = int(round(HOLD_TIME / BLOCK))
        self.rate_delay_blocks = int(round(RATE_DELAY / BLOCK))
        # The regressors: the compression term (column N_LOAD) at short sample periods only.
        self.compliance = sample_period < COMPLIANCE_MAX_PERIOD
        self.n_reg = N_REG + self.compliance
        self.flow = N_LOAD + self.compliance
        self.load_columns = np.arange(self.n_reg) < N_LOAD
        self.prior_std = (np.insert(PRIOR_STD, N_LOAD, COMPLIANCE_PRIOR) if self.compliance
                          else PRIOR_STD)
        # The load rates fitted: with air data only ρ = 0 (the load's change is measured).
        self.rate_grid = RATE_GRID[ZERO_RATE:] if config.use_dynamic_pressure else RATE_GRID
        self.zero_rate = len(self.rate_grid) - 1
        # Load scaling e^{ρ t} per rate and regressor: over a block's samples (t from the middle
        # of the block tested when it joins), and the ageing of the reference by one block.
        age = self.block_len * sample_period
        t = (np.arange(1 - self.block_len, 1) - (self.delay_blocks + 0.5) * self.block_len
             ) * sample_period
        load = np.append(self.load_columns, False)   # the regressors, then x - x_M
        self._block_scale = np.where(
            load, np.exp(np.multiply.outer(t, self.rate_grid))[..., None], 1.0)
        d = np.where(self.load_columns, np.exp(-self.rate_grid * age)[:, None], 1.0)
        self._age_scale = (d[:, :, None] * d[:, None, :], d, 1.0, 1.0) * 2   # per moment
        scale = 1.0 / (2.0 * a.piston_area * a.supply_pressure)
        #: Forcing of the filtered regressors per feature [|v|, x|v|, |x|v, x v, |x||v|, v,
        #: |v|v, Δv], with Δ(|x| sgn v) after |x||v| where the compression term is used.
        self.forcing_scale = np.array([-scale, -scale / POSITION_REF, -scale / POSITION_REF,
                                       -scale / POSITION_REF, -scale / POSITION_REF, 1.0,
                                       -scale / VELOCITY_REF, LAG_REF / sample_period])
        if self.compliance:
            self.forcing_scale = np.insert(self.forcing_scale, N_LOAD - 1, -1.0 / sample_period)
        self._energy = SlidingSum(max(1, int(round(config.window / sample_period))))
        self._shape: tuple[int, ...] | None = None
        self._load_scale: np.ndarray | None = None

    def _init_state(self, shape: tuple[int, ...]) -> None:
        self._shape = shape
        zero = np.zeros(shape)[()]
        self._prev: tuple | None = None
        n = self.n_reg
        self._phi = np.zeros(shape + (n,))
        self._phi[..., 0] = 1.0
        self._features = np.zeros(shape + (n - 1,))
        self._v_prev = zero
        self._c_prev = zero
        self._u_prev = None
        self._after_gap = False
        self._settling = False
        # Per sample: regressors, x - x_M, away from rest (see STILL_COMMAND: the
        # samples the σ_eff floor is taken over), position and speed of x_M.
        self._buf = np.zeros((self.block_len,) + shape + (n + 4,))
        self._blk_n = 0
        self._ring: list[tuple[np.ndarray, ...]] = []
        # Regression moments (A, b, yy, n) over all samples, then over the samples the test uses;
        # A and b per load rate (the axis after the batch's).
        rates = (len(self.rate_grid),)
        self._ref = tuple(np.zeros(shape + s)
                          for s in (rates + (n, n), rates + (n,), (), ()) * 2)
        self._seen = SeenRegion(shape, self.seen_blocks)
        # Blocks held back (see HOLD_FRACTION): their moments with the reference's forgetting,
        # the forgetting the reference owes them, their seen ranges, and how many; blocks
        # pushed so far, and the block in which S was last zero.
        self._held = tuple(np.zeros_like(r) for r in self._ref)
        self._held_decay = np.ones(shape)
        self._held_ranges = tuple(np.zeros(shape) + e for e in EMPTY)
        self._held_n = np.zeros(shape)
        self._pushed = 0
        self._zero_block = np.zeros(shape)[()]
        self._residual_tail = np.zeros((2,) + shape)
        self._n_residuals = 0
        self._abs_d2 = zero
        self._sigma2 = zero
        self._beta = np.zeros(shape + (n,))
        self._beta_nuisance = self._beta[..., N_LOAD:]
        self._theta = np.zeros(shape + (N_LOAD,))
        self._cov = np.zeros(shape + (n, n))
        self._cov_load = self._cov[..., :N_LOAD, :N_LOAD]
        self._var_terms = (np.ones(shape)[()], np.ones(shape)[()])
        self._misfit = zero
        self._usable = np.zeros(shape, dtype=bool)[()]
        self._rate = zero
        self._rate_choices: list[np.ndarray] = []
        self._betas = np.zeros(shape + rates + (n,))
        self._var_zero = np.full(shape, np.inf)[()]
        self._pred_loss = np.zeros(shape + rates)
        self._pred_best = np.zeros(shape + rates * 2)
        self._chosen = np.full(shape, self.zero_rate)[()]
        self._cusum = zero
        self._drift = zero
        self._peak_em = zero

    def _regressors(self, u: np.ndarray, x_m: np.ndarray) -> np.ndarray:
        """Signature regressors at this sample (position domain): filtered s_j, the constant."""
        if self._prev is not None:
            u0, xm0 = self._prev
            ts = self.ts
            v = (x_m - xm0) / ts
            xbar = 0.5 * (x_m + xm0)
            err = u0 - xbar
            k = loop_gain(self.a, err) * (abs(err) < self.a.saturation_error)
            decay = np.exp(-k * ts)
            # (1 - e^{-k ts}) / k, and ts where the valve saturates (k = 0).
            rest = k == 0.0
            gain = (1.0 - decay) / (k + rest) + ts * rest
            av = abs(v)
            f = self._features
            f[..., 0] = av
            f[..., 1] = xbar * av
            f[..., 2] = abs(xbar) * v
            f[..., 3] = xbar * v
            f[..., 4] = abs(xbar) * av
            j = N_LOAD - 1 + self.compliance        # the nuisance features' first
            if self.compliance:
                c = abs(xbar) * np.tanh(v / COMPLIANCE_SPEED)
                f[..., N_LOAD - 1] = c - self._c_prev
                self._c_prev = c
            f[..., j] = v
            f[..., j + 1] = av * v
            f[..., j + 2] = v - self._v_prev
            if self._after_gap:
                f[..., j + 2] = 0.0
                if self.compliance:
                    f[..., N_LOAD - 1] = 0.0
                self._after_gap = False
            self._v_prev = v
            self._motion = (xbar, v)
            self._command_speed = (u - u0) / ts
            s = self._phi[..., 1:]
            s *= decay[..., None]
            s += gain[..., None] * self.forcing_scale * f
        else:
            self._motion = (x_m, 0.0 * x_m)
            self._command_speed = 0.0 * x_m
        self._prev = (u, x_m)
        return self._phi

    def dynamic_pressure(self, q: np.ndarray) -> None:
        """
        Take the dynamic pressure q (Pa, air data) of the next sample.

        From then on the load terms are scaled by q / DYNAMIC_PRESSURE_REF
        and no load rate is learnt (see DYNAMIC_PRESSURE_REF).
        """
        self._load_scale = np.asarray(q / DYNAMIC_PRESSURE_REF, dtype=float)[()]

    def gap(self) -> None:
        """
        Take note that the previous sample is missing.

        The regressors are not differentiated across the gap: the filter
        state holds over the first sample after it, and the speed change
        (the lag regressor's forcing) restarts from zero.
        """
        self._prev = None
        self._after_gap = True

    def settle(self) -> None:
        """
        Take note that the next sample settles after a gap (see detector.SETTLED_ERROR).

        Its regressors are computed, so that their filters are current when
        the samples count again; it adds no evidence, and it joins neither the
        reference nor the noise estimate.
        """
        self._settling = True

    def take_stamp_jitter(self, jitter: float) -> None:
        """Take the stamps' jitter σ_t (s) as measured so far (see _jitter_weight)."""
        self.stamp_jitter = jitter

    def _jitter_weight(self, held_error: np.ndarray) -> np.ndarray:
        """
        Weight √(σ² / (σ² + σ_J²)) of a sample in the reference, 1 while σ² is not known (0).

        Stamps off the sampling instants by σ_t make the Fault Model integrate over
        spacings off by their difference, which puts x_M off by the speed it ended its
        step at, v(``held_error``) (the error to the command held over the step), times
        it: σ_J² = 2 v² σ_t² / (1 + ρ), an AR(1) of the model's decay ρ = exp(-K T) a
        sample. An error of the regressors' own, which the least squares would take for
        a load where the rod moves fast (a step at 0.1 s: random seed 7's nominal
        condition 207 learnt a load 6 times the real one, and false-alarmed in 13 of
        36 draws of 5-40 % jitter): weighted out, the reference learns the load from
        the slower samples. Exact stamps weigh every sample 1 (σ_t = 0). The test
        itself is left alone: counting σ_J² in its variance cost the detections
        under jitter (docs/results.md).
        """
        speed = rod_velocity(self.a, control_input(self.a, held_error))
        jitter_var = self._jitter_gain * (speed * self.stamp_jitter) ** 2
        known = self._sigma2 > 0.0
        sigma2 = np.where(known, self._sigma2, 1.0)
        return np.sqrt(sigma2 / (sigma2 + known * jitter_var))

    def _update_noise(self, residual: np.ndarray) -> None:
        """
        Update the sensor σ from the block's fit residuals.

        Robust and online: the mean |second difference| of the residual
        (over all of them during the first ``noise_memory``, then an
        exponential mean with memory ``noise_memory``, each value clipped at
        CLIP times the estimate).
        """
        series = np.concatenate([self._residual_tail, residual])
        self._residual_tail = series[-2:]
        d2 = np.abs(series[2:] - 2.0 * series[1:-1] + series[:-2])[max(0, 2 - self._n_residuals):]
        seen = max(0, self._n_residuals - 2)
        self._n_residuals += len(residual)
        if not len(d2):
            return
        if seen < self.noise_warm_up:
            self._abs_d2 = ((self._abs_d2 * seen + d2.sum(axis=0)) / (seen + len(d2)))[()]
        else:
            alpha = self.noise_alpha
            weights = alpha * (1.0 - alpha) ** np.arange(len(d2) - 1, -1, -1.0)
            # No clip while the estimate is 0 (a quantised sensor at rest), or it would stay 0.
            clipped = np.minimum(d2, np.where(self._abs_d2 > 0.0, CLIP * self._abs_d2, np.inf))
            self._abs_d2 = ((1.0 - alpha) ** len(d2) * self._abs_d2
                            + np.tensordot(weights, clipped, axes=1))[()]
        sigma = self.fixed_sigma if self.fixed_sigma > 0.0 else self._abs_d2 / MEAN_ABS_D2
        self._sigma2 = (np.zeros(self._shape) + sigma * sigma)[()]

    def _push_block(self) -> None:
        """Close a 1 s block; the block older than the delay joins the reference (or waits)."""
        n = self.n_reg
        phi, delta_y = self._buf[..., :n], self._buf[..., n]
        used, xbar, v = (self._buf[..., n + j] for j in (1, 2, 3))
        self._update_noise(delta_y - np.vecdot(phi, self._beta))
        scale = np.reshape(self._block_scale, (self.block_len,) + (1,) * len(self._shape)
                           + self._block_scale.shape[1:])
        rows = self._buf[..., None, :n + 1] * scale     # [φ, x - x_M] per load rate
        self._ring.append((*_block_moments(rows), np.full(self._shape, float(self.block_len)),
                           *_block_moments(rows, used), used.sum(axis=0),
                           block_range(used > 0, xbar, v)))
        self._blk_n = 0
        self._pushed += 1
        if len(self._ring) <= self.delay_blocks:
            return
        detecting = self._detecting()
        self._join(*self._ring.pop(0), index=self._pushed - 1 - self.delay_blocks,
                   detecting=detecting)
        self._fit(detecting)

    def _detecting(self) -> np.ndarray:
        """Whether a detection may be in progress: S above HOLD_FRACTION of the level."""
        level = np.maximum(self.threshold, EVIDENCE_TIME * self._drift)   # as at the last sample
        return (self._cusum > HOLD_FRACTION * level) & self._usable

    def _aged(self, moments: tuple) -> tuple:
        """Moments one block older: their load terms scaled by e^{-ρ·block} (see RATE_GRID)."""
        return tuple(m * s for m, s in zip(moments, self._age_scale))

    def _score_rates(self, moments: list, index: int) -> None:
        """Add block ``index``'s prequential loss per load rate (see RATE_GRID)."""
        if index * BLOCK < RATE_MIN_DATA:       # the scores stay 0 until then
            return
        # Each rate's last fit, its origin moved on by a block (load terms times e^{ρ·block}),
        # predicts the block's samples away from rest.
        beta = self._betas / self._age_scale[1]
        a_blk, b_blk, yy_blk = moments[4], moments[5], moments[6]
        loss = _residual_sum_of_squares(beta, a_blk, b_blk, yy_blk[..., None])
        ok = np.isfinite(self._var_zero) & self._usable
        loss = loss / np.where(ok, self._var_zero, 1.0)[..., None]
        ok = ok & (np.min(loss, axis=-1) <= RATE_OUTLIER * np.maximum(moments[7], 1.0))
        loss = loss * ok[..., None]
        self._pred_loss = self.forget * self._pred_loss + loss
        # The largest one-block saving of each rate (row) over each other (column), with the
        # same forgetting.
        saving = loss[..., None, :] - loss[..., :, None]
        self._pred_best = np.maximum(self.forget * self._pred_best, saving)

    def _join(self, *block: np.ndarray, index: int, detecting: np.ndarray) -> None:
        """
        Add block ``index`` (moments, then seen ranges) to the reference, or hold it back.

        ``detecting``: whether a detection may be in progress (see HOLD_FRACTION).
        """
        *moments, ranges = block
        self._ref = self._aged(self._ref)
        if len(self.rate_grid) > 1:
            self._score_rates(moments, index)
        moving = (ranges[2] > 0.0) | (ranges[5] > 0.0)      # its fastest up or down
        hold = (detecting & moving
                & (index >= self._zero_block) & (self._held_n < self.hold_blocks))
        if not (hold.any() or self._held_n.any()):      # the common case: nothing waits
            self._ref = tuple(self.forget * r + m for r, m in zip(self._ref, moments))
            self._seen.add(ranges)
            return
        join = ~hold
        held = tuple(self.forget * h + m for h, m in zip(self._aged(self._held), moments))
        decay = self._held_decay * self.forget
        ranges = merge_ranges(self._held_ranges, ranges)
        self._ref = tuple(np.where(_expand(join, r), _expand(decay, r) * r + h, r)
                          for r, h in zip(self._ref, held))
        self._seen.add(tuple(np.where(join, r, e) for r, e in zip(ranges, EMPTY)))
        self._held = tuple(np.where(_expand(join, h), 0.0, h) for h in held)
        self._held_decay = np.where(join, 1.0, decay)
        self._held_ranges = tuple(np.where(join, e, r) for r, e in zip(ranges, EMPTY))
        self._held_n = np.where(join, 0.0, self._held_n + 1.0)

    def _fit(self, detecting: np.ndarray) -> None:
        """Refit the reference from its moments: ρ̂, β̂, its covariance, σ_eff², usability."""
        ref_a, ref_b, ref_yy, ref_n, used_a, used_b, used_yy, used_n = self._ref
        batch = len(self._shape)
        # Posterior mean under the prior, noise variance at the sensor's σ; per load rate.
        noise_var = np.maximum(self._abs_d2 / MEAN_ABS_D2, 1e-9) ** 2
        prior = np.asarray(noise_var)[..., None, None] / self.prior_std ** 2
        if self._load_scale is not None:
            # The prior is on the load at the latest q (see DYNAMIC_PRESSURE_REF).
            scale = np.maximum(self._load_scale, MIN_LOAD_SCALE)[..., None, None]
            prior = prior * np.where(self.load_columns, scale * scale, 1.0)
        cov = np.linalg.inv(ref_a + np.eye(self.n_reg) * prior[..., None, :])
        beta = np.einsum('...ij,...j->...i', cov, ref_b)
        # Residual variance: sensor noise plus what the signature model misses.
        rss = _residual_sum_of_squares(beta, ref_a, ref_b, ref_yy[..., None])
        dof = (ref_n - self.n_reg)[..., None]
        # σ_eff², at least (1 nm)²: an exact fit of a rest period gives rss = 0, then 0/0.
        var_eff = np.where(dof > 0, np.maximum(rss / np.maximum(dof, 1.0), MIN_VARIANCE),
                           np.inf)
        # ... and at least the residual variance over the samples the test uses: at 0.01 s
        # the samples near rest, fitted by the constant alone, would dilute the model error.
        rss_used = _residual_sum_of_squares(beta, used_a, used_b, used_yy[..., None])
        used_dof = (used_n - self.n_reg)[..., None]
        var_eff = np.maximum(var_eff, np.where(used_dof > 0,
                                               rss_used / np.maximum(used_dof, 1.0), 0.0))
        # The load rate of least cost (see RATE_GRID); ρ = 0 until there is a fit.
        self._betas = beta
        self._var_zero = var_eff[..., self.zero_rate]
        cost = self._pred_loss + (self.rate_grid / RATE_PRIOR_STD) ** 2
        best = np.argmin(cost, axis=-1)
        # A switch from the rate chosen needs its gain without its best block over that rate: one
        # block's saving does not make a trend, nor does evidence that fades make one end. While
        # a detection may be in progress (as for the hold-back), no new rate is learnt.
        chosen = self._chosen
        gain = (_pick(cost, chosen, batch) - np.min(cost, axis=-1)
                - _pick(_pick(self._pred_best, best, batch), chosen, batch))
        switch = np.isfinite(self._var_zero) & (gain > RATE_EVIDENCE) & ~detecting
        self._chosen = np.where(switch, best, chosen)[()]
        self._rate_choices.append(self._chosen)
        index = (self._rate_choices.pop(0) if len(self._rate_choices) > self.rate_delay_blocks
                 else np.full(self._shape, self.zero_rate))
        self._rate = self.rate_grid[index][()]
        cov, beta, var_eff, ref_a = (_pick(a, index, batch) for a in (cov, beta, var_eff, ref_a))
        s2 = np.where(np.isfinite(var_eff), var_eff, 1.0)
        self._var_terms = ((4.0 * s2)[()], (2.0 * s2 * s2)[()])
        self._misfit = np.sqrt(np.maximum(s2 - (1.0 + MISFIT_TOLERANCE) * noise_var, 0.0))[()]
        theta = beta[..., :N_LOAD]
        info = np.linalg.inv(cov[..., :N_LOAD, :N_LOAD])
        chi2 = np.einsum('...i,...ij,...j->...', theta, info, theta) / var_eff
        # Used once significant, made of at least ``reference_min`` seconds of data, and of
        # motion both ways (F_0's regressor |v| and the flow gain's v coincide one way).
        flow = self.flow
        offset_flow = ref_a[..., F0, flow] ** 2 / np.maximum(
            ref_a[..., F0, F0] * ref_a[..., flow, flow], 1e-300)
        self._usable = ((chi2 > self.significance) & (dof[..., 0] > 0)
                        & (ref_n * self.ts >= self.reference_min)
                        & (offset_flow < MAX_OFFSET_FLOW_CORRELATION ** 2))[()]
        # James-Stein, over the first-order load terms (the constant and three forces, the
        # columns before SECOND_ORDER), as before the second-order terms came.
        shrink = np.clip(1.0 - SECOND_ORDER / np.maximum(chi2, 1e-30), 0.0, 1.0)
        self._theta = theta * shrink[..., None]
        # No fit yet (infinite variance): no covariance either; the reference is not usable.
        self._cov = cov * np.where(np.isfinite(var_eff), var_eff, 0.0)[..., None, None]
        self._cov_load = self._cov[..., :N_LOAD, :N_LOAD]
        self._beta = beta
        self._beta_nuisance = beta[..., N_LOAD:]

    def update(self, x: np.ndarray, u: np.ndarray, x_m: np.ndarray,
               restart: np.ndarray) -> StatisticOutput:
        # x, u, x_m come as numpy scalars or arrays from StreamingDetector (its _floats).
        if self._shape is None:
            self._init_state(np.shape(x))
        phi = self._regressors(u, x_m)
        if self._load_scale is not None:
            phi = phi.copy()
            phi[..., :N_LOAD] *= self._load_scale[..., None]
        e_m = u - x_m
        # Near rest (|e_M| below ``tracking_threshold``) a sample adds no evidence, but in a
        # slow stroke (see STILL_COMMAND).
        abs_e_m = abs(e_m)
        self._peak_em = np.maximum(abs_e_m, self._peak_em * self.slow_decay)
        tracking = ((abs_e_m > self.tracking_threshold)
                    | ((abs(self._command_speed) > STILL_COMMAND)
                       & (self._peak_em < self.slow_bound)))
        # ... nor where the reference has not seen the motion (see .seen_region; beyond its
        # positions, see POSITION_LOAD_ERROR), nor while the samples settle after a gap (see
        # settle()), which the reference does not take either.
        if self._settling:
            self._settling = False
            tracking = tracking & False     # none, in the batch's shape
            beyond = tracking
        else:
            row = self._buf[self._blk_n]
            n = self.n_reg
            row[..., :n] = phi
            row[..., n] = x - x_m
            if self.stamp_jitter > 0.0 and self._u_prev is not None:
                row[..., :n + 1] *= self._jitter_weight(self._u_prev - x_m)[..., None]
            row[..., n + 1] = tracking
            row[..., n + 2], row[..., n + 3] = self._motion
            seen = self._seen.contains(*self._motion)
            beyond = tracking & ~seen
            if beyond.any():            # rare: the wider region is checked only then
                beyond = beyond & self._seen.contains(*self._motion, offset=True)
            tracking = tracking & (seen | beyond)
            self._blk_n += 1
            if self._blk_n == self.block_len:
                self._push_block()
        self._u_prev = u
        # The energy test: z against its expectation connected (μ0) and disconnected (μ1).
        e_m2 = e_m * e_m
        power, scale = power_difference(self.a, u - x, e_m)
        de, _ = self._energy.update(power * self.ts)
        phi_load = phi[..., :N_LOAD]
        contribution = phi_load * self._theta
        load = contribution.sum(axis=-1)
        # The part of the forces' prediction that they cancel, as a standard deviation (see
        # CANCELLATION_ERROR), in the prediction's and in the test's variance; first order only
        # (see SECOND_ORDER).
        forces = contribution[..., 1:SECOND_ORDER]
        cancelled = CANCELLATION_ERROR * (abs(forces).sum(axis=-1) - abs(forces.sum(axis=-1)))
        cancelled_var = cancelled * cancelled
        if beyond.any():
            # Beyond the seen positions: the position-independent part where it agrees with
            # the whole, the smaller of the two; the position-dependent parts are unknown, a
            # standard deviation in the same variance (see POSITION_LOAD_ERROR).
            offset = contribution[..., :F0 + 1].sum(axis=-1)
            agree = load * offset > 0.0
            load = load + beyond * (np.sign(load) * np.minimum(abs(load), abs(offset)) * agree
                                    - load)
            unknown = beyond * POSITION_LOAD_ERROR * contribution[..., F0 + 1:].sum(axis=-1)
            cancelled_var = cancelled_var + unknown * unknown
        margin = MISFIT_SIGMAS * self._misfit
        if PREDICTION_SIGMAS:       # 0 built in: then the prediction's own sd is not needed here
            margin = margin + PREDICTION_SIGMAS * np.sqrt(np.maximum(
                np.vecdot(phi_load, np.matvec(self._cov_load, phi_load)), 0.0) + cancelled_var)
        load = np.sign(load) * np.maximum(abs(load) - margin, 0.0)
        nuisance = np.vecdot(phi[..., N_LOAD:], self._beta_nuisance)
        # With c = e_M - nuisance (eq. 26's error corrected for the model errors):
        # μ1 = c² - e_M² + σ², μ0 = (c - load)² - e_M² + σ² (from z ≈ e_y² - e_M²).
        c = e_m - nuisance
        separation = load * (2.0 * c - load)
        centred = power / scale + e_m2 - self._sigma2 - c * c + 0.5 * separation
        # The test's variance: noise and what the model misses (σ_eff), plus the reference's
        # own prediction variance φᵀ Cov(β̂) φ, large where it extrapolates to new motions.
        c4s2, c2s4 = self._var_terms
        prediction_var = np.vecdot(phi, np.matvec(self._cov, phi)) + cancelled_var
        sd = np.sqrt(e_m2 * (c4s2 + 4.0 * prediction_var) + c2s4)
        # Gaussian LLR a·ν of θ = 0 against θ = θ̂, bounded (see A_MAX, HUBER).
        sep = separation / sd
        a = np.minimum(abs(sep), A_MAX)
        bound = 0.5 * a + HUBER
        nu = np.minimum(np.maximum(np.sign(sep) * centred / sd, -bound), bound)
        llr = a * nu * tracking
        self._cusum = np.maximum(0.0, self._cusum + llr) * self._usable
        # Multiplying by booleans: exact, and cheap on numpy scalars (np.where is not).
        positive = self._cusum > 0.0
        self._zero_block = self._zero_block * positive + self._pushed * np.logical_not(positive)
        # The drift a disconnection would give (a²/2 a sample, a capped at FLOOR_SEPARATION),
        # per second of the samples the test uses, for the floor.
        used = tracking & self._usable
        a_floor = np.minimum(a, FLOOR_SEPARATION)
        self._drift = self._drift + (self.drift_alpha * used) * (0.5 * a_floor * a_floor / self.ts
                                                                 - self._drift)
        threshold = np.maximum(self.threshold, EVIDENCE_TIME * self._drift)
        confirms = self._cusum >= self.confirmation_margin * threshold
        return StatisticOutput(de, self._cusum, self._cusum > threshold,
                               np.bool_(self._n_residuals > 0), threshold, confirms,
                               used | confirms)
