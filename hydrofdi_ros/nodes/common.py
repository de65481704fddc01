"""Pieces shared by the hydrofdi_ros nodes: parameters, QoS, time stamps, main."""
from __future__ import annotations

import math
import re
import signal
import sys
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState

from ..measurement import MAX_READING, NS_PER_S, is_reading, joint_index
from ..parameters import ParameterError, ParameterSpec, check_range

#: Sampled signals (JointState): reliable and keep-all, so that nothing is lost
#: when a publisher outruns a subscriber (the simulator running as fast as
#: possible, a bag played fast): the subscriber's queue holds the backlog and,
#: when it is full, DDS holds the publisher back instead of dropping samples.
SIGNAL_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

#: Decisions and ground truth (Bool): a late subscriber gets the current state.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class ChoiceSpec(ParameterSpec):
    """Spec of a string parameter; ``choices``, when given, are its allowed values."""

    choices: tuple[str, ...] = ()
    #: An empty string is refused.
    required: bool = False


#: ``actuator_id``: the joint name in the JointState messages, shared by the nodes (default
#: ``measurement.DEFAULT_ACTUATOR_ID``).
ACTUATOR_ID_SPEC = ChoiceSpec(0, 0, 'joint name of the monitored actuator in JointState.name',
                              required=True)

#: Exit code of a node whose parameters are invalid at start-up.
EXIT_BAD_PARAMETER = 2


def stamp_to_ns(stamp: Time) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def ns_to_stamp(ns: int) -> Time:
    """Return integer nanoseconds as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def sec_to_ns(seconds: float) -> int:
    """Return float seconds as integer nanoseconds (rounded to the nearest)."""
    return round(seconds * NS_PER_S)


def joint_state(stamp_ns: int, actuator_id: str, value: float) -> JointState:
    """Return a contract JointState: ``name=[actuator_id]``, ``position=[value]``."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = [actuator_id]
    msg.position = [float(value)]
    return msg


def joint_value(msg: JointState, actuator_id: str, named: bool = True) -> float:
    """
    Return the actuator's position in a JointState, or raise ValueError saying why.

    INTERFACE.md names the joint on ``actuator/position`` (``named``); on
    ``actuator/command`` and ``fault_model/position`` a name is optional, but
    one that is there must be the actuator's. A message of several joints (a
    ``ros2_control`` joint state broadcaster's, this project's extension) gives
    the position of the one named ``actuator_id``. The position must be a
    reading (:func:`~hydrofdi_ros.measurement.is_reading`).
    """
    names, positions = list(msg.name), len(msg.position)
    index = joint_index(names, positions, actuator_id)
    if index is None or (positions == 1 and named and len(names) != 1):
        raise ValueError(f'names {names} and {positions} positions (expected one position'
                         f' and {"one name" if named else "at most one name"}, or one position'
                         f' per name and exactly one {actuator_id!r})')
    if positions == 1 and names and names[0] != actuator_id:
        raise ValueError(f'joint {names[0]!r} is not {actuator_id!r}')
    value = float(msg.position[index])
    if not is_reading(value):
        raise ValueError(f'position is {value} m (a reading is finite, within'
                         f' ±{MAX_READING:g} m)')
    return value


def _range_text(spec: ParameterSpec, integer: bool = False) -> str:
    if integer:
        return f'[{int(spec.minimum)}, {int(spec.maximum)}]'
    return f'[{spec.minimum:g}, {spec.maximum:g}]'


def _descriptor(name: str, spec: ParameterSpec, default: Any) -> ParameterDescriptor:
    """Descriptor with the spec's description and, for numbers, its range."""
    descriptor = ParameterDescriptor(
        name=name, description=spec.description,
        type=Parameter.Type.from_parameter_value(default).value)
    if isinstance(default, bool) or isinstance(default, str):
        return descriptor
    if isinstance(default, int):
        if math.isfinite(spec.minimum) and math.isfinite(spec.maximum):
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    else:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    return descriptor


def check_value(name: str, value: Any, spec: ParameterSpec, default: Any) -> Any:
    """
    Return ``value`` checked against ``spec`` and the default's type.

    Raises :class:`ParameterError` naming the parameter and its allowed range
    or choices.
    """
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'{name} must be true or false, got {value!r}')
        return value
    if isinstance(default, str):
        choices = getattr(spec, 'choices', ())
        if not isinstance(value, str) or (choices and value not in choices):
            allowed = f' (one of {", ".join(choices)})' if choices else ''
            raise ParameterError(f'{name} = {value!r} is not allowed{allowed}: {spec.description}')
        if getattr(spec, 'required', False) and not value:
            raise ParameterError(f'{name} must not be empty: {spec.description}')
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(
                f'{name} must be an integer in {_range_text(spec, True)}, got {value!r}')
        check_range(name, value, spec)
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} must be a number in {_range_text(spec)}, got {value!r}')
    return check_range(name, value, spec)


#: How rcl reads a ``-p name:=value`` (rcl_yaml_param_parser): booleans, then integers
#: (strtoll, base 0), then doubles (strtod), else a string; quoted, always a string.
_TRUE = {'y', 'Y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'n', 'N', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_OCTAL = re.compile(r'[+-]?0[0-7]+')
_INTEGER = re.compile(r'[+-]?(0[xX][0-9a-fA-F]+|0|[1-9][0-9]*)')


def command_line_value(text: str) -> Any:
    """Return the value rcl makes of ``text`` in ``-p name:=text`` (not a list)."""
    text = text.strip()
    if len(text) > 1 and text[0] == text[-1] and text[0] in '\'"':
        return text[1:-1]
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    if _OCTAL.fullmatch(text):
        return int(text, 8)
    if _INTEGER.fullmatch(text):
        return int(text, 0)
    try:
        return text if '_' in text else float(text)
    except ValueError:
        return text


def ros_argument_values(flags: tuple[str, ...], argv: Sequence[str] | None = None) -> list[str]:
    """Return the values of ``flags`` (``-p``, ``--params-file``) in the ros args of ``argv``."""
    argv = sys.argv if argv is None else argv
    values: list[str] = []
    in_ros_args = False
    tokens = iter(argv)
    for token in tokens:
        if token == '--ros-args':
            in_ros_args = True
        elif token == '--':
            in_ros_args = False
        elif in_ros_args and token in flags:
            values.append(next(tokens, ''))
    return values


def command_line_parameters(node: Node, argv: Sequence[str] | None = None) -> dict[str, str]:
    """
    Return the ``-p name:=value`` texts of the command line (``sys.argv``) for ``node``.

    rcl drops a ``-p`` whose type ranks below that of the same parameter in a
    ``--params-file`` given with it (bool, integer, double, string: ``-p
    sample_period:=abc`` over a file's 0.1 leaves 0.1, silently), so the nodes read
    them again here. Node-specific ones (``-p node:name:=value``) count for this node only.
    """
    # rcl matches the fully qualified name (the bare one at the root namespace).
    full = node.get_fully_qualified_name()
    names = {full, full.lstrip('/')} | ({node.get_name()} if node.get_namespace() == '/'
                                        else set())
    found: dict[str, str] = {}
    for rule in ros_argument_values(('-p', '--param'), argv):
        name, separator, value = rule.partition(':=')
        owner, _, name = name.rpartition(':')
        if separator and (not owner or owner in names):
            found[name] = value
    return found


def declare_topics(node: Node, default: list[str], description: str,
                   every: bool = False) -> list[str]:
    """
    Declare the read-only parameter ``topics`` and return its checked value.

    It must be a non-empty list of names that resolve in the node's namespace
    (with ``every``, '' too, which stands for every topic); anything else raises
    :class:`ParameterError` naming it.
    """
    value = node.declare_parameter('topics', default,
                                   ParameterDescriptor(dynamic_typing=True)).value
    if not (isinstance(value, list) and value and all(isinstance(t, str) for t in value)):
        raise ParameterError(f'topics must be a list of topic names, got {value!r}')
    for topic in value:
        if every and not topic:
            continue
        try:
            node.resolve_topic_name(topic)
        except Exception:  # noqa: BLE001  (rclpy raises its RCLError, which it does not export)
            raise ParameterError(f'topics: {topic!r} is not a valid topic name') from None
    node.undeclare_parameter('topics')
    node.declare_parameter('topics', value, ParameterDescriptor(
        description=description, read_only=True), ignore_override=True)
    return value


def declare_parameters(node: Node, specs: Mapping[str, ParameterSpec],
                       defaults: Mapping[str, Any],
                       on_change: Callable[[dict[str, Any]], None] | None = None
                       ) -> dict[str, Any]:
    """
    Declare one ROS parameter per spec and return the checked values.

    The type of each parameter is that of its default (bool, int, float or
    str). An invalid value at start-up raises :class:`ParameterError` naming
    the parameter and its allowed range. At run time, a set that is invalid is
    rejected with the same reason; a valid one is passed to ``on_change`` with
    all the values of ``specs`` (without ``on_change`` the parameters are
    read-only: they are read at start-up only).
    """
    values: dict[str, Any] = {}
    given = command_line_parameters(node)
    for name, spec in specs.items():
        default = defaults[name]
        # Read the override with any type (so that 15 may stand for 15.0), check
        # it, then declare the parameter for good with its type and range. A -p on the
        # command line wins, as rcl means it to: taken here where rcl dropped it (its
        # type ranked below the file's, so rcl's value has another type).
        value = node.declare_parameter(
            name, default, ParameterDescriptor(dynamic_typing=True)).value
        if name in given and not given[name].lstrip().startswith('['):
            text = command_line_value(given[name])
            if type(text) is not type(value):
                value = text
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[name] = check_value(name, value, spec, default)
        node.undeclare_parameter(name)
        descriptor = _descriptor(name, spec, default)
        descriptor.read_only = on_change is None
        node.declare_parameter(name, values[name], descriptor, ignore_override=True)

    def validate(parameters: list[Parameter]) -> SetParametersResult:
        try:
            for parameter in parameters:
                if parameter.name in specs:
                    check_value(parameter.name, parameter.value, specs[parameter.name],
                                defaults[parameter.name])
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def apply(parameters: list[Parameter]) -> None:
        changed = {p.name: p.value for p in parameters if p.name in specs}
        if changed:
            values.update(changed)
            on_change(dict(values))

    node.add_on_set_parameters_callback(validate)
    if on_change is not None:
        node.add_post_set_parameters_callback(apply)
    return values


class FinishingNode(Node):
    """A node that may end by itself: it completes ``self.done`` with an exit code."""

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.done = Future()

    def finish(self, exit_code: int = 0) -> None:
        """Make :func:`run_node` return ``exit_code``."""
        if not self.done.done():
            self.done.set_result(exit_code)


def log_at_exit(node: Node, message: str) -> None:
    """Log ``message`` once the context may be shut down (no rosout publisher involved)."""
    rclpy.logging.get_logger(f'{node.get_name()}.exit').info(message)


def run_node(node_class: Callable[[], Node], args: list[str] | None = None) -> int:
    """
    Run a node until it finishes or is interrupted; return the exit code.

    SIGINT and SIGTERM (both handled by rclpy) stop the node with code 0. A
    :class:`ParameterError` at start-up is logged on one line and gives
    :data:`EXIT_BAD_PARAMETER`. A :class:`FinishingNode` that completes its
    ``done`` future makes this return that code. Overrides the node was given but does not
    declare, spelt nearly as one it does, are warned of (:mod:`.parameter_overrides`).
    """
    # rclpy's handlers (installed by init, which chain to these) shut the context down and
    # wake spin. Python's own SIGINT handler would also raise KeyboardInterrupt at whatever
    # bytecode runs, inside rclpy's conversion of a message being taken too, which pybind11
    # then reports as a RuntimeError ("Unable to convert call argument '0'"): exit code 1,
    # seen on a loaded machine (a CI run of 2026-12-18; also ros/joint_state_publisher#117).
    # These only note the signal.
    signalled: list[int] = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda signum, _frame: signalled.append(signum))
    rclpy.init(args=args)
    # Build the executor spin uses before the node: a signal while the node is being made
    # (it is visible, and can be signalled, from its first line) must not catch the
    # executor half-built, whose destructor then prints a traceback.
    rclpy.get_global_executor()
    node = None
    code = 0
    try:
        node = node_class()
        # Imported here: it reads every node module's parameters, and they import this one.
        from .parameter_overrides import warn_misspelt_overrides
        warn_misspelt_overrides(node, args)
        done = getattr(node, 'done', None)
        if done is None:
            rclpy.spin(node)
        else:
            rclpy.spin_until_future_complete(node, done)
            code = done.result() if done.done() else 0
    except ParameterError as error:
        name = getattr(node_class, 'node_name', getattr(node_class, '__name__', 'node'))
        rclpy.logging.get_logger(name).error(f'invalid parameter: {error}')
        code = EXIT_BAD_PARAMETER
    except ExternalShutdownException:
        pass
    except Exception:
        if rclpy.ok() and not signalled:
            raise
        # Stopped by a signal (while the node was being made, or while a message was
        # being taken): a normal stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
