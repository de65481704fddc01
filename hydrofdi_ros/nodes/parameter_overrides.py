"""
Parameter overrides a node is given but does not declare: one that looks misspelt is warned of.

rcl hands a node every override meant for it (``-p name:=value``, and the entries of each
``--params-file`` whose node name matches it), and the node ignores, without a word, those
it does not declare: ``-p treshold:=30`` runs on the preset's level. Each node of this
package reads the same overrides from its command line at start-up and warns of one it
does not declare that is spelt nearly as one it does
(:func:`~hydrofdi_ros.params_file.misspelt`), unless another node of the package declares
it: a ``/**`` entry read by the detector may hold the plant simulator's
``dynamic_pressure``, near the detector's ``use_dynamic_pressure``.
"""
from __future__ import annotations

import re
from typing import Sequence

from rclpy.node import Node

from ..detector import DETECTOR_PARAMETER_SPECS
from ..parameters import ACTUATOR_PARAMETER_SPECS, ParameterError
from ..params_file import misspelt, node_entries
from . import bag_player, detector, plant_simulator, recorder
from .common import command_line_parameters, ros_argument_values

#: Every parameter a node of this package declares (beside rclpy's own, as use_sim_time).
PACKAGE_PARAMETERS = frozenset({
    *ACTUATOR_PARAMETER_SPECS, *DETECTOR_PARAMETER_SPECS, 'topics', *bag_player.SPECS,
    *recorder.SPECS, *detector.NODE_PARAMETER_SPECS, *plant_simulator.SCENARIO_SPECS,
    *plant_simulator.NODE_PARAMETER_SPECS})


def entry_matches(entry: str, fully_qualified_name: str) -> bool:
    """
    Whether a parameter file's node entry (``/left_aileron/detector``) is for that node.

    As rclpy matches them: ``/*`` stands for one name, ``/**`` for any number of them.
    """
    pattern = entry if entry.startswith('/') else '/' + entry
    try:
        return re.fullmatch(pattern.replace('/*', r'(/\w+)'), fully_qualified_name) is not None
    except re.error:
        return False


def given_parameters(node: Node, argv: Sequence[str] | None = None) -> set[str]:
    """Names of the overrides for ``node`` on the command line (``sys.argv``) and its files."""
    given = set(command_line_parameters(node, argv))
    full = node.get_fully_qualified_name()
    for path in ros_argument_values(('--params-file',), argv):
        try:
            entries = node_entries(path)
        except ParameterError:
            continue  # rcl has read the file already, or refused it before the node was made
        given.update(name for where, parameters in entries if entry_matches(where, full)
                     for name in parameters)
    return given


def misspelt_overrides(node: Node, argv: Sequence[str] | None = None) -> dict[str, str]:
    """``{override: the declared parameter it is nearest}`` of the overrides that look misspelt."""
    declared = node.list_parameters([], 0).names
    return misspelt(given_parameters(node, argv), used=declared, known=PACKAGE_PARAMETERS)


def warn_misspelt_overrides(node: Node, argv: Sequence[str] | None = None) -> None:
    """Log a warning for each override of ``node`` that looks misspelt."""
    for name, near in misspelt_overrides(node, argv).items():
        node.get_logger().warn(f'{name} is not a parameter of this node, ignored'
                               f' (did you mean {near}?)')
