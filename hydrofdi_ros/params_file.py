"""
ROS 2 parameter files for the offline tools: read them as a node would, and write them.

A parameter file maps node names to ``ros__parameters`` (``detector:``,
``/left_aileron/detector:``, the ``/**`` wildcard, or nested namespace keys
``left_aileron: detector: ros__parameters:``). The offline tools monitor one
actuator and have no node name, so every ``ros__parameters`` block of the file
applies, in file order (a later value wins). Nested mappings inside a block are
parameter namespaces and flatten to dotted names, as ROS does.

Of the flat parameters only the INTERFACE.md actuator parameters
(:data:`ACTUATOR_PARAMETER_SPECS`), the detector parameters
(:data:`DETECTOR_PARAMETER_SPECS`), ``preset``, ``actuator_id`` (the joint
in messages of several joints) and ``pairing_queue`` (the detector node's, for
pairing the bag's samples as it does) are used; any other key is
ignored, as a node ignores parameters it does not declare, but one that is
not a plant simulator's parameter and is spelt nearly as one the tools use
(``treshold``) is warned about (:attr:`ToolParameters.warnings`). A bad value
raises :class:`ParameterError` naming the file and the key.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import yaml

from .detector import (DETECTOR_BOOLEANS, DETECTOR_PARAMETER_SPECS, PRESETS, DetectorConfig,
                       StreamingDetector)
from .detector import make_detector
from .measurement import DEFAULT_ACTUATOR_ID
from .pairing import PAIRING_QUEUE, PAIRING_QUEUE_SPEC
from .parameters import (ACTUATOR_PARAMETER_SPECS, ActuatorParameters, ParameterError,
                         check_range)
from .plant import PER_FLIGHT_PARAMETER_SPECS, PLANT_PARAMETER_SPECS
from .scenario import SCENARIO_PARAMETER_SPECS

ROS_PARAMETERS = 'ros__parameters'
WILDCARD = '/**'

#: The parameters the offline tools use, of all a parameter file may hold.
TOOL_PARAMETERS = (*ACTUATOR_PARAMETER_SPECS, *DETECTOR_PARAMETER_SPECS, 'preset',
                   'actuator_id', 'pairing_queue')
#: Parameters of the plant simulator the tools ignore without a word, though spelt nearly as
#: theirs (``dynamic_pressure``, ``use_dynamic_pressure``).
SIMULATOR_PARAMETERS = frozenset({*SCENARIO_PARAMETER_SPECS, *PLANT_PARAMETER_SPECS,
                                  *PER_FLIGHT_PARAMETER_SPECS})
#: How alike (difflib's ratio) an ignored key and a used one must be to warn of a misspelling:
#: no other parameter a node of this package declares comes within it of one the tools use
#: but the plant simulator's (a test).
MISSPELLING_RATIO = 0.8


@dataclass(frozen=True)
class ToolParameters:
    """What an offline tool takes from a parameter file: actuator, preset, detector settings."""

    actuator: ActuatorParameters = field(default_factory=ActuatorParameters)
    preset: str = 'tuned'
    detector: dict[str, Any] = field(default_factory=dict)
    """The detector parameters the file sets (DETECTOR_PARAMETER_SPECS names), checked."""
    actuator_id: str = DEFAULT_ACTUATOR_ID
    """The actuator's joint name, as the nodes' ``actuator_id`` (see ``read_flight``)."""
    pairing_queue: int = PAIRING_QUEUE
    """Samples waiting for their partners, at most, as the detector node's (``read_flight``)."""
    warnings: tuple[str, ...] = field(default=(), compare=False)
    """What the file's reading warns of: keys ignored that look misspelt (:func:`misspelt`)."""

    def make_detector(self, sample_period: float | None = None) -> StreamingDetector:
        """
        Build the streaming detector these parameters describe (as the detector node builds it).

        ``sample_period``, when given, overrides the file's.
        """
        given = {} if sample_period is None else {'sample_period': sample_period}
        return make_detector(self.actuator, self.preset, **{**self.detector, **given})

    @property
    def air_data(self) -> bool:
        """Whether the detector takes the dynamic pressure (``use_dynamic_pressure``)."""
        return bool(self.detector.get('use_dynamic_pressure', False))

    def with_preset(self, preset: str | None) -> 'ToolParameters':
        """Return the same parameters with another preset (None: unchanged)."""
        if preset is None:
            return self
        return ToolParameters.from_flat({**self.to_flat(), 'preset': preset})

    def to_flat(self) -> dict[str, Any]:
        """Flat ``{name: value}`` of everything set (actuator parameters in full)."""
        return {**self.actuator.to_mapping(), 'preset': self.preset, **self.detector,
                'actuator_id': self.actuator_id, 'pairing_queue': self.pairing_queue}

    @classmethod
    def from_flat(cls, values: Mapping[str, Any], source: str = 'parameters') -> 'ToolParameters':
        """Check and split flat parameters; ``source`` prefixes error messages."""
        try:
            for name in (*ACTUATOR_PARAMETER_SPECS, *DETECTOR_PARAMETER_SPECS):
                if isinstance(values.get(name), bool) and name not in DETECTOR_BOOLEANS:
                    raise ParameterError(f'{name} must be a number, got {values[name]!r}')
            preset = values.get('preset', 'tuned')
            if preset not in PRESETS:
                raise ParameterError(f'preset = {preset!r} is not one of {", ".join(PRESETS)}')
            actuator_id = values.get('actuator_id', DEFAULT_ACTUATOR_ID)
            if not isinstance(actuator_id, str) or not actuator_id:
                raise ParameterError(f'actuator_id must be a joint name, got {actuator_id!r}')
            queue = values.get('pairing_queue', PAIRING_QUEUE)
            if isinstance(queue, bool) or not isinstance(queue, int):
                raise ParameterError(f'pairing_queue must be an integer, got {queue!r}')
            check_range('pairing_queue', queue, PAIRING_QUEUE_SPEC)
            detector = {k: v for k, v in values.items() if k in DETECTOR_PARAMETER_SPECS}
            checked = DetectorConfig.from_mapping({**detector, 'preset': preset}).to_mapping()
            return cls(actuator=ActuatorParameters.from_mapping(values), preset=preset,
                       detector={k: checked[k] for k in detector}, actuator_id=actuator_id,
                       pairing_queue=queue)
        except ParameterError as error:
            raise ParameterError(f'{source}: {error}') from None


def _blocks(tree: Any, where: str) -> Iterator[tuple[str, Mapping[str, Any]]]:
    """Every ``ros__parameters`` mapping below ``tree`` with its node path, in file order."""
    if not isinstance(tree, Mapping):
        return
    for key, value in tree.items():
        path = f'{where}/{key}'.replace('//', '/')
        if key == ROS_PARAMETERS:
            if not isinstance(value, Mapping):
                raise ParameterError(f'{where}: {ROS_PARAMETERS} must be a mapping')
            yield where, value
        else:
            yield from _blocks(value, path)


def _flatten(block: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameter namespaces to dotted names."""
    flat: dict[str, Any] = {}
    for key, value in block.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def node_entries(path: Path | str) -> list[tuple[str, dict[str, Any]]]:
    """
    Read the node entries of the file at ``path``: ``(node path, flat parameters)`` in file order.

    The node path joins the entry's keys (``/left_aileron/detector``, ``/**``).
    """
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except OSError as error:
        raise ParameterError(f'{path}: cannot read ({error.strerror})') from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark else ''
        raise ParameterError(f'{path}: not valid YAML{where}') from None
    entries = [(where, _flatten(block)) for where, block in _blocks(tree, '')]
    if not entries:
        raise ParameterError(f'{path}: no "<node name>: {ROS_PARAMETERS}:" entry'
                             ' (not a ROS 2 parameter file)')
    return entries


def read_parameters(path: Path | str) -> dict[str, Any]:
    """
    Read the flat parameters of every node entry of the file at ``path``.

    The entries are merged in file order.
    """
    flat: dict[str, Any] = {}
    for _, parameters in node_entries(path):
        flat.update(parameters)
    return flat


def misspelt(names: Iterable[str], used: Iterable[str] = TOOL_PARAMETERS,
             known: Iterable[str] = SIMULATOR_PARAMETERS) -> dict[str, str]:
    """
    Find the ``names`` not ``used`` that look like a misspelling of one that is.

    Return ``{name: the used name it is nearest}``. A ``known`` name (by default a plant
    simulator's parameter; the tools use the others') is not misspelt, nor, by
    :data:`MISSPELLING_RATIO`, any other node's parameter beside the tools' own.
    """
    used, known = list(used), {*used, *known}
    found: dict[str, str] = {}
    for name in names:
        if name in known:
            continue
        near = difflib.get_close_matches(name, used, n=1, cutoff=MISSPELLING_RATIO)
        if near:
            found[name] = near[0]
    return found


def load_tool_parameters(path: Path | str | None) -> ToolParameters:
    """
    :class:`ToolParameters` of the file at ``path`` (defaults when None).

    Its ``warnings`` name the keys ignored that look misspelt (:func:`misspelt`).
    """
    if path is None:
        return ToolParameters()
    flat = read_parameters(path)
    warnings = tuple(f'{path}: {name} is not a parameter the tools take, ignored'
                     f' (did you mean {near}?)' for name, near in misspelt(flat).items())
    return replace(ToolParameters.from_flat(flat, source=str(path)), warnings=warnings)


def write_parameters(path: Path | str, values: Mapping[str, Any], comment: str = '') -> Path:
    """Write ``values`` as a parameter file for any node (``/**: ros__parameters:``)."""
    path = Path(path)
    header = ''.join(f'# {line}\n' for line in comment.splitlines())
    body = yaml.safe_dump({WILDCARD: {ROS_PARAMETERS: dict(values)}}, sort_keys=False,
                          default_flow_style=False)
    path.write_text(header + body)
    return path
