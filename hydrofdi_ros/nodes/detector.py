"""
Detector node: pairs x, u and x_M by stamp and runs the energy-balance detector.

Inputs (stamped JointState): ``actuator/position`` (x), ``actuator/command``
(u), ``fault_model/position`` (x_M). Samples are paired by exact stamp
(:class:`hydrofdi_ros.pairing.StampPairing`) and fed to
:class:`hydrofdi_ros.detector.StreamingDetector` in stamp order; each fed
sample gives ``detector/energy_difference`` (ΔE_S, eq. 26),
``detector/residual`` (r = Var(|ΔE_S|), eq. 27, whatever the preset),
``detector/statistic`` (the preset's decision statistic, which the level is
compared with: the tuned CUSUM S; an extension of INTERFACE.md v1),
``detector/fault`` and ``detector/decisions``. ``/diagnostics`` carries one
status for this actuator at about 1 Hz and whenever its level or message
changes, with the counters below and the inputs' matched publishers
(:mod:`.status`).

The decision d goes out twice. ``detector/fault`` (INTERFACE.md) is the
latched state (transient local, depth 1): a late subscriber gets the current
decision, but a subscriber that lags may see a decision replaced by the next
one before it takes it. ``detector/decisions`` (an extension of INTERFACE.md
v1) is keep-all and volatile like the sampled signals: every decision reaches
every matched subscriber (a slow one holds the detector back), for recorders
and offline comparison; a late subscriber gets only the decisions after it.

With ``use_dynamic_pressure`` the node also takes the air data
``air_data/dynamic_pressure`` (FluidPressure, Pa; an extension of INTERFACE.md
v1): each sample waits until air data stamped at or after it has come, and is
fed with the latest stamped at or before it; a sample with none before it is
dropped and counted as unpaired.

Bad input never reaches the detector: malformed samples, values that are no
reading (not finite, or beyond ±1 m), another actuator's joint, duplicate or
out-of-order stamps, and stamps that give no sample period while warming up
are counted and reported. A
sample whose partners cannot come any more (a later stamp of the missing topic
arrived, or the pairing queue is full) is dropped and counted once (its
partners arriving later are not counted again; a repeat of one is a
duplicate); when its x_M came, the Fault Model took its command, and the
detector is told so (``commands_in_gap``: it need not settle after the gap).
Stamps that jump back by more than a second (a bag restarted) reset the
detector once a sample of them is complete; one stray message does not. A
sample period without a built-in threshold (neither 0.1 nor 0.01 s) and none
set is logged once per period taken, reported as the last problem and kept on /diagnostics
(:func:`~hydrofdi_ros.detector.untabulated_period_warning`); stamps that
jitter by more than 5 % of the period, likewise, with the jitter under
``stamp jitter`` (:func:`~hydrofdi_ros.detector.stamp_jitter_warning`), and
a sample period that changes, at each change (the detector starts again on
the new period: :func:`~hydrofdi_ros.detector.period_change_warning`).
The detector is fed seconds since the first sample's stamp, as a replay of the
bag is fed them (:func:`~hydrofdi_ros.bag_reader.read_flight`), so that both
take the same times, and round the stamps' spacings alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Bool, Float64

from ..bag_reader import AIR_DATA, DECISIONS, STATISTIC
from ..detector import (DETECTOR_PARAMETER_SPECS, PRESETS, STATE_NAMES, DetectorOutput,
                        PeriodError, detector_defaults, make_detector, period_change_warning,
                        stamp_jitter_warning, untabulated_period_warning)
from ..measurement import DEFAULT_ACTUATOR_ID, PLAUSIBLE_STROKE
from ..pairing import PAIRING_QUEUE, PAIRING_QUEUE_SPEC, PairedSample, StampPairing, Step
from ..parameters import (ACTUATOR_PARAMETER_SPECS, ActuatorParameters, ParameterError,
                          ParameterSpec)
from .common import (ACTUATOR_ID_SPEC, LATCHED_QOS, NS_PER_S, SIGNAL_QOS, ChoiceSpec,
                     declare_parameters, joint_value, log_at_exit, run_node, stamp_to_ns)
from .status import Level, StatusReporter

#: The three inputs, in the order of a paired sample (x, u, x_M).
INPUTS = ('actuator/position', 'actuator/command', 'fault_model/position')
NODE_PARAMETER_SPECS = {
    'preset': ChoiceSpec(0, 0, 'detector preset: defaults of the detector parameters', PRESETS),
    'actuator_id': ACTUATOR_ID_SPEC,
    'staleness_timeout': ParameterSpec(0.01, 3600.0, 'an input silent this long (s, wall'
                                       ' clock) is stale'),
    'pairing_queue': PAIRING_QUEUE_SPEC,
}
NODE_DEFAULTS = {'preset': 'tuned', 'actuator_id': DEFAULT_ACTUATOR_ID,
                 'staleness_timeout': 2.0, 'pairing_queue': PAIRING_QUEUE}


def _no_air_data(preset: str) -> str:
    """Why ``use_dynamic_pressure`` is refused with ``preset``: samples would wait for nothing."""
    return f'use_dynamic_pressure needs the tuned preset (the {preset} preset takes no air data)'


@dataclass
class Counters:
    """What the node did with its input, reported on /diagnostics."""

    samples: int = 0
    bad: int = 0


class DetectorNode(Node):
    """Energy-balance disconnection detector for one actuator."""

    node_name = 'detector'

    def __init__(self) -> None:
        super().__init__(self.node_name)
        options = declare_parameters(self, NODE_PARAMETER_SPECS, NODE_DEFAULTS)
        self._actuator_id: str = options['actuator_id']
        self._timeout_ns = int(options['staleness_timeout'] * NS_PER_S)
        self._actuator = declare_parameters(self, ACTUATOR_PARAMETER_SPECS,
                                            ActuatorParameters().to_mapping(), self._on_actuator)
        self._preset: str = options['preset']
        self._params = declare_parameters(self, DETECTOR_PARAMETER_SPECS,
                                          detector_defaults(self._preset), self._on_detector)
        if self._params['use_dynamic_pressure'] and self._preset != 'tuned':
            raise ParameterError(_no_air_data(self._preset))
        self._build()
        self.add_on_set_parameters_callback(self._check_air_data)

        self._counters = Counters()
        self._pairing = StampPairing(INPUTS, AIR_DATA, options['pairing_queue'],
                                     self._params['use_dynamic_pressure'])
        self._output: DetectorOutput | None = None
        self._problem = ''
        self._problem_ns = 0
        self._beyond_stroke = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        start = self._steady.now().nanoseconds
        self._heard_ns = [start] * len(INPUTS)
        self._air_heard_ns = start

        self._energy_pub = self.create_publisher(Float64, 'detector/energy_difference',
                                                 SIGNAL_QOS)
        self._residual_pub = self.create_publisher(Float64, 'detector/residual', SIGNAL_QOS)
        self._statistic_pub = self.create_publisher(Float64, STATISTIC, SIGNAL_QOS)
        self._fault_pub = self.create_publisher(Bool, 'detector/fault', LATCHED_QOS)
        namespace = self.get_namespace().strip('/')
        self._status = StatusReporter(self, f'hydrofdi_ros: {namespace or self._actuator_id}',
                                      self._actuator_id, self._level, self._status_values,
                                      lambda: self._links)
        self._decisions_pub = self.create_publisher(Bool, DECISIONS, SIGNAL_QOS,
                                                    **self._status.publisher_events())
        inputs = [self.create_subscription(JointState, topic,
                                           lambda msg, i=index: self._on_input(i, msg),
                                           SIGNAL_QOS, **self._status.subscription_events())
                  for index, topic in enumerate(INPUTS)]
        # The air data and the decisions are reported too: the plant waits for their links
        # (whether or not this detector takes the air data now; a recorder keeps every
        # decision).
        air = self.create_subscription(FluidPressure, AIR_DATA, self._on_air, SIGNAL_QOS,
                                       **self._status.subscription_events())
        self._links = [*inputs, air, self._decisions_pub]

    # Parameters --------------------------------------------------------------

    def _build(self) -> None:
        self._detector = make_detector(ActuatorParameters.from_mapping(self._actuator),
                                       preset=self._preset, **self._params)
        self._forget_timing()

    def _forget_timing(self) -> None:
        """Forget what was said of the period and the jitter (a new detector, or stream)."""
        # The period changes when the period was last checked (each new one is), and the
        # timing warnings said (each once per period: per change).
        self._period_checked: int | None = None
        self._untabulated: str | None = None
        self._said: set[tuple[str, int]] = set()
        # The detector takes seconds since the first sample's stamp (ns), as a replay of the
        # bag takes them: epoch seconds would round its spacings to other µs.
        self._origin: int | None = None

    def _on_actuator(self, values: dict) -> None:
        self._actuator = values
        self._build()

    def _check_air_data(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse air data at run time for a preset that takes none (as at start-up)."""
        if self._preset != 'tuned' and any(p.name == 'use_dynamic_pressure' and p.value is True
                                           for p in parameters):
            return SetParametersResult(successful=False, reason=_no_air_data(self._preset))
        return SetParametersResult(successful=True)

    def _on_detector(self, values: dict) -> None:
        self._pairing.air_data = values['use_dynamic_pressure']
        self._params = values
        self._build()

    # Input -------------------------------------------------------------------

    def _on_input(self, index: int, msg: JointState) -> None:
        now = self._steady.now().nanoseconds
        self._heard_ns[index] = now
        stamp = stamp_to_ns(msg.header.stamp)
        try:
            value = joint_value(msg, self._actuator_id, named=index == 0)
        except ValueError as error:
            self._reject('bad', f'{INPUTS[index]}: {error}', now)
            return
        if abs(value) > PLAUSIBLE_STROKE and not self._beyond_stroke:
            self._beyond_stroke = True          # said once: a unit error stays
            self._say(f'{INPUTS[index]} reaches {value:g} m, beyond a control-surface'
                      ' actuator\'s stroke: INTERFACE.md gives positions in metres'
                      ' (millimetres?)', now)
        self._apply(self._pairing.add(index, stamp, value), now)

    def _on_air(self, msg: FluidPressure) -> None:
        """Keep the air data (with ``use_dynamic_pressure``) for the samples it stamps."""
        if not self._params['use_dynamic_pressure']:
            return
        now = self._air_heard_ns = self._steady.now().nanoseconds
        stamp, q = stamp_to_ns(msg.header.stamp), float(msg.fluid_pressure)
        if not (math.isfinite(q) and q >= 0.0):
            self._reject('bad', f'{AIR_DATA}: pressure is {q}', now)
            return
        self._apply(self._pairing.add_air(stamp, q), now)

    def _reject(self, counter: str, why: str, now: int) -> None:
        setattr(self._counters, counter, getattr(self._counters, counter) + 1)
        self._warn(why, now)
        self._status.changed()

    def _warn(self, why: str, now: int) -> None:
        """Make ``why`` the last problem and log it (at most once a second)."""
        self._problem, self._problem_ns = why, now
        self.get_logger().warn(why, throttle_duration_sec=1.0)

    def _say(self, problem: str, now: int) -> None:
        """Log a problem that is said once, and make it the last problem."""
        self._problem, self._problem_ns = problem, now
        self.get_logger().warn(problem)
        self._status.changed()

    def _apply(self, step: Step, now: int) -> None:
        """Act on what the pairing made of an input: restart, report, feed."""
        if step.restart:
            self._say(step.restart, now)
            self._detector.reset()
            self._forget_timing()
            self._output = None
        for why in step.problems:       # counted by the pairing
            self._warn(why, now)
        if step.problems:
            # Once for them all: an input may drop hundreds (a silent one come back).
            self._status.changed()
        for sample in step.samples:
            self._feed(sample)

    def _feed(self, sample: PairedSample) -> None:
        was_fault = self._output is not None and self._output.fault
        stamp = sample.stamp
        if self._origin is None:
            self._origin = stamp
        try:
            self._output = out = self._detector.update((stamp - self._origin) / NS_PER_S,
                                                       sample.x, sample.u, sample.x_m,
                                                       sample.q, sample.commands_in_gap)
        except PeriodError as error:    # warming up on stamps that give no sample period
            self._reject('bad', f'sample {stamp / NS_PER_S:.9f} s: {error}',
                         self._steady.now().nanoseconds)
            return
        if bool(out.fault) != was_fault:
            self.get_logger().info(f'fault flag {"up" if out.fault else "down"}'
                                   f' at {stamp / NS_PER_S:.3f} s')
        self._counters.samples += 1
        self._check_timing()
        # The decision first: it is what a monitor waits for; the state, then its record.
        decision = Bool(data=bool(out.fault))
        self._fault_pub.publish(decision)
        self._decisions_pub.publish(decision)
        self._energy_pub.publish(Float64(data=float(out.energy_difference)))
        self._residual_pub.publish(Float64(data=float(out.energy_variance)))
        self._statistic_pub.publish(Float64(data=float(out.residual)))
        self._status.changed()

    def _check_timing(self) -> None:
        """Say that a (new) period has no built-in threshold, that stamps jitter, or change."""
        detector = self._detector
        changes = detector.period_changes
        if self._period_checked != changes and detector.sample_period is not None:
            self._period_checked = changes
            self._untabulated = untabulated_period_warning(detector.config,
                                                           detector.sample_period)
            if self._untabulated:
                self._say(self._untabulated, self._steady.now().nanoseconds)
        origin = self._origin / NS_PER_S
        for kind, warning in (('jitter', stamp_jitter_warning),
                              ('change', lambda d: period_change_warning(d, origin=origin))):
            if (kind, changes) not in self._said and (text := warning(detector)):
                self._said.add((kind, changes))
                self._say(text, self._steady.now().nanoseconds)

    def destroy_node(self) -> None:
        """Log what was done with the input, then destroy the node."""
        counts = vars(self._counters) | vars(self._pairing.counts)
        log_at_exit(self, '; '.join(f'{k.replace("_", " ")} {v}' for k, v in counts.items()))
        super().destroy_node()

    # Diagnostics -------------------------------------------------------------

    def _level(self) -> Level:
        """Level and message of the status now."""
        now = self._steady.now().nanoseconds
        stale = [topic for topic, heard in zip(INPUTS, self._heard_ns)
                 if now - heard > self._timeout_ns]
        if self._output is not None and self._output.fault:
            return DiagnosticStatus.ERROR, 'control surface disconnection detected'
        if len(stale) == len(INPUTS):
            return DiagnosticStatus.STALE, 'no input for %.1f s' % ((now - max(self._heard_ns))
                                                                    / NS_PER_S)
        if self._params['use_dynamic_pressure'] and now - self._air_heard_ns > self._timeout_ns:
            stale.append(AIR_DATA)
        if stale:
            return DiagnosticStatus.WARN, 'stale input: ' + ', '.join(stale)
        if self._problem and now - self._problem_ns <= self._timeout_ns:
            return DiagnosticStatus.WARN, self._problem
        return DiagnosticStatus.OK, 'monitoring'

    def _status_values(self) -> dict[str, str]:
        out, c, p = self._output, self._counters, self._pairing.counts
        return {
            'ΔE_S': f'{out.energy_difference:.6g}' if out else 'n/a',
            'r': f'{out.energy_variance:.6g}' if out else 'n/a',
            'statistic': f'{out.residual:.6g}' if out else 'n/a',
            'level': f'{out.level:.6g}' if out else 'n/a',
            'd': str(bool(out.fault)).lower() if out else 'n/a',
            'detector state': STATE_NAMES[int(out.state)] if out else 'waiting for input',
            'samples': str(c.samples),
            'bad messages': str(c.bad),
            'duplicate stamps': str(p.duplicates),
            'out-of-order stamps': str(p.out_of_order),
            'unpaired samples dropped': str(p.unpaired),
            # After a gap (docs/detector.md, settling after a gap).
            'samples settling after gaps': str(self._detector.settling_samples),
            'gaps not settled (lossy input)': str(self._detector.unsettled_gaps),
            'restarts': str(p.restarts),
            'untabulated sample period': self._untabulated or 'no',
            'stamp jitter': ('n/a' if self._detector.stamp_jitter is None
                             else f'{self._detector.stamp_jitter * 1e3:.3g} ms rms'),
            'dynamic pressure': ('none yet' if self._pairing.latest_air is None
                                 else f'{self._pairing.latest_air:.6g} Pa')
            if self._params['use_dynamic_pressure'] else 'not used',
            'last problem': self._problem or 'none',
        }


def main(args: list[str] | None = None) -> int:
    """Run the detector node."""
    return run_node(DetectorNode, args)
