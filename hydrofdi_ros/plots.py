"""
Figures of the paper for one flight, and the detectability map of a campaign (PNG, no display).

:func:`flight_figure` draws, on a shared time axis, the paper's Fig. 2 (the
prescribed position u, the measured noisy x, the true x when known and the
Fault Model's x_M; then x - x_M against the noise) and Fig. 3 (ΔE_S of eq. 26,
r of eq. 27 with the threshold line and, for the tuned preset, the level in
effect, and the confirmed flag d), with the ground truth shaded from the
disconnection on. Several :class:`Trace` s (the
faulty flight and its nominal twin) are overlaid in the Fig. 3 panels, as in
the paper. :func:`detectability_map` draws detection rate and detection time
per SNR bin and method from :meth:`CampaignResult.summary`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .evaluation import REQUIREMENT, first_alarm  # noqa: E402
from .detector import run_detector  # noqa: E402
from .fault_model import simulate_fault_model  # noqa: E402
from .offline import BagEvaluation  # noqa: E402
from .params_file import ToolParameters  # noqa: E402
from .scenario import Scenario, simulate_batch  # noqa: E402

MM, UM = 1e3, 1e6
TRUTH_COLOUR = '#f4c7c3'
#: Vertical spacing of the flags of several traces in the flag panel.
FLAG_STEP = 2.0
#: Span of the running mean that shows the signature x - x_M under the noise, s.
MEAN_SPAN = 1.0


def running_mean(t: np.ndarray, values: np.ndarray, span: float = MEAN_SPAN) -> np.ndarray:
    """Centred moving average of ``values`` over about ``span`` seconds."""
    n = max(1, int(round(span / float(np.median(np.diff(t)))))) if len(t) > 1 else 1
    kernel = np.ones(n) / n
    return np.convolve(values, kernel, mode='same') / np.convolve(np.ones(len(values)), kernel,
                                                                  mode='same')


@dataclass(frozen=True)
class Signals:
    """The sampled signals of Fig. 2 (m, s); ``true_position`` when simulated."""

    t: np.ndarray
    command: np.ndarray
    position: np.ndarray
    fault_model: np.ndarray
    true_position: np.ndarray | None = None


@dataclass(frozen=True)
class Trace:
    """One detector run of Fig. 3: its outputs, ground-truth fault time and style."""

    label: str
    t: np.ndarray
    outputs: Mapping[str, np.ndarray]
    fault_time: float | None
    colour: str = 'tab:red'
    style: str = '-'

    @property
    def first_alarm(self) -> float | None:
        return first_alarm(self.t, self.outputs['fault'])


def _shade_truth(axes: Sequence[plt.Axes], fault_time: float | None, t_end: float) -> None:
    if fault_time is None:
        return
    for i, ax in enumerate(axes):
        ax.axvspan(fault_time, t_end, color=TRUTH_COLOUR, alpha=0.5, lw=0,
                   label='disconnected (ground truth of the faulty flight)' if i == 0 else None)


def _fig2(ax_pos: plt.Axes, ax_err: plt.Axes, s: Signals) -> None:
    ax_pos.plot(s.t, s.position * MM, color='0.6', lw=0.6, label='x measured (noisy)')
    if s.true_position is not None:
        ax_pos.plot(s.t, s.true_position * MM, color='black', lw=1.2, label='x (true)')
    ax_pos.plot(s.t, s.command * MM, color='tab:blue', lw=1.2, ls='--', label='u (prescribed)')
    ax_pos.plot(s.t, s.fault_model * MM, color='tab:green', lw=1.0, label='$x_M$ (Fault Model)')
    ax_pos.set_ylabel('rod position (mm)')
    ax_pos.set_title('Fig. 2: the trajectory of the actuator', loc='left', fontsize=11)
    measured = s.position - s.fault_model
    ax_err.plot(s.t, measured * UM, color='0.6', lw=0.6, label='x measured - $x_M$')
    ax_err.plot(s.t, running_mean(s.t, measured) * UM, color='tab:orange', lw=1.2,
                label=f'x measured - $x_M$, {MEAN_SPAN:g} s mean')
    if s.true_position is not None:
        ax_err.plot(s.t, (s.true_position - s.fault_model) * UM, color='black', lw=1.0,
                    label='x true - $x_M$ (signature)')
    ax_err.set_ylabel('x - $x_M$ (µm)')


def _fig3(axes: Sequence[plt.Axes], traces: Sequence[Trace], threshold: float | None,
          preset: str) -> None:
    ax_e, ax_r, ax_d = axes
    ax_e.set_title('Fig. 3: energy and residual signals', loc='left', fontsize=11)
    for k, tr in enumerate(traces):
        ax_e.plot(tr.t, tr.outputs['energy_difference'], tr.style, color=tr.colour, lw=1.0,
                  label=tr.label)
        ax_r.plot(tr.t, tr.outputs['residual'], tr.style, color=tr.colour, lw=1.0, label=tr.label)
        if preset == 'tuned':
            # The level in effect: h, raised by the evidence floor on high-load flights.
            ax_r.plot(tr.t, tr.outputs['level'], '-.', color=tr.colour, lw=0.8,
                      label=f'{tr.label}: level in effect')
        ax_d.step(tr.t, FLAG_STEP * k + tr.outputs['fault'].astype(float), tr.style, where='post',
                  color=tr.colour, lw=1.5, label=tr.label)
        alarm = tr.first_alarm
        if alarm is not None:
            for ax in axes:
                ax.axvline(alarm, color=tr.colour, ls=':', lw=1.0)
            text = f'first flag {alarm:.2f} s'
            if tr.fault_time is not None and alarm >= tr.fault_time:
                text += f' (t_d = {alarm - tr.fault_time:.2f} s)'
            ax_d.annotate(text, (alarm, FLAG_STEP * k + 1.0), xytext=(4, -12),
                          textcoords='offset points', color=tr.colour, fontsize=9)
    ax_e.set_ylabel('$\\Delta E_S$ (J)')
    ax_r.set_ylabel('S, the CUSUM (tuned)' if preset == 'tuned' else f'r ({preset})')
    if threshold is not None:
        ax_r.axhline(threshold, color='black', ls='--', lw=1.0, label=f'threshold {threshold:.3g}')
    if preset != 'tuned':
        ax_r.set_yscale('log', nonpositive='mask')
    ax_d.set_yticks([FLAG_STEP * k + v for k in range(len(traces)) for v in (0, 1)],
                    [f'{tr.label}: {v}' for tr in traces for v in (0, 1)], fontsize=8)
    ax_d.set_ylim(-0.3, FLAG_STEP * (len(traces) - 1) + 1.3)
    ax_d.set_ylabel('flag d')
    ax_d.set_xlabel('time (s)')


def flight_figure(path: Path | str, signals: Signals, traces: Sequence[Trace],
                  threshold: float | None, preset: str, title: str) -> Path:
    """Write the Fig. 2 + Fig. 3 PNG of one flight (and its twins) to ``path``."""
    fig, axes = plt.subplots(5, 1, figsize=(13, 13), sharex=True,
                             gridspec_kw={'height_ratios': [3, 2, 2, 2, 1.3]})
    t_end = float(signals.t[-1])
    _shade_truth(axes, next((tr.fault_time for tr in traces if tr.fault_time is not None), None),
                 t_end)
    _fig2(axes[0], axes[1], signals)
    _fig3(axes[2:], traces, threshold, preset)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc='upper left', bbox_to_anchor=(1.005, 1.0), fontsize=8)
    axes[-1].set_xlim(float(signals.t[0]), t_end)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_bag(path: Path | str, evaluation: BagEvaluation) -> Path:
    """Fig. 2 + Fig. 3 of an evaluated bag."""
    f, run = evaluation.flight, evaluation.run
    trace = Trace(evaluation.path.name, f.t, run.outputs, f.ground_truth_time)
    truth = ('no ground truth' if not f.has_ground_truth else 'nominal (ground truth)'
             if f.ground_truth_time is None else f'disconnected at {f.ground_truth_time:.2f} s')
    return flight_figure(path, Signals(f.t, f.command, f.position, run.x_m), [trace],
                         run.threshold, evaluation.preset,
                         f'{evaluation.path.name} ({f.namespace or "/"}): {truth},'
                         f' preset {evaluation.preset}')


def plot_scenario(path: Path | str, scenario: Scenario, params: ToolParameters) -> Path:
    """Fig. 2 + Fig. 3 of a simulated flight, its nominal twin overlaid in Fig. 3."""
    runs = [scenario] + ([scenario.with_fault(-1.0)] if scenario.faulty else [])
    flights = simulate_batch(runs, params.actuator)
    x_m = simulate_fault_model(params.actuator, flights.command, flights.t)
    detector = params.make_detector(scenario.sample_period)
    out = run_detector(detector, flights.t, flights.position, flights.command, x_m)
    traces = [Trace('faulty' if s.faulty else 'nominal', flights.t,
                    {k: v[i] for k, v in out.items()}, s.fault_time if s.faulty else None,
                    colour='tab:red' if s.faulty else 'tab:blue', style='-' if s.faulty else '--')
              for i, s in enumerate(runs)]
    first = flights[0]
    fault = f't_f = {scenario.fault_time:g} s' if scenario.faulty else 'nominal'
    return flight_figure(path, Signals(first.t, first.command, first.position, x_m[0],
                                       first.true_position), traces, detector.threshold,
                         params.preset,
                         f'simulated {scenario.manoeuvre} flight, seed {scenario.seed},'
                         f' Ts {scenario.sample_period:g} s, {fault}, preset {params.preset}')


def detectability_map(path: Path | str, summary: Mapping[str, Mapping[str, Any]],
                      title: str = 'Detectability map') -> Path:
    """Write detection rate, false alarm rate and detection times per SNR bin and method."""
    methods = list(summary)
    first = summary[methods[0]]['snr_bins']
    x = np.arange(len(first))
    width = 0.8 / len(methods)
    colours = dict(zip(methods, plt.rcParams['axes.prop_cycle'].by_key()['color']))
    fig, (ax_det, ax_fa, ax_time) = plt.subplots(3, 1, figsize=(11, 10), sharex=True)

    def column(rows: Sequence[Mapping[str, Any]], key: str, scale: float = 1.0) -> list[float]:
        return [np.nan if b[key] is None else scale * b[key] for b in rows]

    for i, m in enumerate(methods):
        rows, offset = summary[m]['snr_bins'], x - 0.4 + width * (i + 0.5)
        ax_det.bar(offset, column(rows, 'detection_rate', 100), width, color=colours[m], label=m)
        ax_fa.bar(offset, column(rows, 'false_alarm_rate', 100), width, color=colours[m], label=m)
        ax_time.plot(offset, column(rows, 'mean_detection_time'), 'o', color=colours[m],
                     label=f'{m}: mean')
        ax_time.plot(offset, column(rows, 'max_detection_time'), 'v', color=colours[m],
                     mfc='none', label=f'{m}: max')
    ax_det.set_ylabel('detection rate (%)')
    ax_det.set_title('faulty runs detected after the disconnection, without a flag before',
                     loc='left', fontsize=10)
    ax_fa.set_ylabel('false alarm rate (%)')
    ax_fa.set_title('runs with a flag before the disconnection or in a nominal flight',
                    loc='left', fontsize=10)
    for ax in (ax_det, ax_fa):
        ax.set_ylim(0, 105)
    ax_time.axhline(REQUIREMENT, color='tab:red', ls='--', lw=1.0,
                    label=f'requirement {REQUIREMENT:g} s')
    ax_time.set_ylim(bottom=0)
    ax_time.set_ylabel('detection time (s)')
    ax_time.set_title('detection time after the disconnection (detected runs)', loc='left',
                      fontsize=10)
    ax_time.set_xticks(x, [f"SNR {b['snr_bin']}\n{b['faulty_runs']} faulty / {b['runs']} runs"
                           for b in first])
    ax_time.set_xlabel('signature-to-noise ratio over 5 s')
    for ax in (ax_det, ax_fa, ax_time):
        ax.grid(alpha=0.3, axis='y')
        ax.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.005, 1.0))
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
