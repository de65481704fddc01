"""Topic types and QoS shared by the recorder and the bag player."""
from __future__ import annotations

import importlib
from typing import Any

from rclpy.qos import DurabilityPolicy, QoSProfile

from .common import LATCHED_QOS, SIGNAL_QOS

GLOBAL_TOPICS = {'/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
                 '/clock': 'rosgraph_msgs/msg/Clock'}
"""The contract's topics outside the actuator namespace."""
LATCHED = {'detector/fault', 'plant/disconnected'}
"""Relative names published transient local (LATCHED_QOS). Not ``detector/decisions``:
it is keep-all and volatile (SIGNAL_QOS), so that every decision is recorded and played."""


def message_class(msgtype: str) -> Any:
    """Return the rclpy message class of ``pkg/msg/Type`` (ImportError if unknown)."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def topic_profile(relative: str | None) -> QoSProfile:
    """Reliable and keep-all; transient local for the latched Bool topics."""
    if relative in LATCHED:
        return QoSProfile(history=SIGNAL_QOS.history, depth=SIGNAL_QOS.depth,
                          reliability=LATCHED_QOS.reliability,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return SIGNAL_QOS
