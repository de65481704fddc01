"""
A recorded flight replayed by bag_player into the live Fault Model and detector.

The live decisions are taken from ``detector/decisions`` (every one, keep-all); the
recorded ones from the bag's ``detector/decisions`` (the example bags in bags/ have
it), or its ``detector/fault`` in a bag recorded before that topic.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from std_msgs.msg import Bool

from hydrofdi_ros.bag_reader import read_flight
from hydrofdi_ros.nodes.common import SIGNAL_QOS

from conftest import spin_until

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'faulty_roll'


def test_replayed_bag_gives_the_recorded_decisions(start_node, probe):
    recorded = read_flight(BAG)
    assert recorded.online_fault is not None and recorded.online_fault.any()
    flags: list[bool] = []
    probe.create_subscription(Bool, '/replay/detector/decisions',
                              lambda m: flags.append(m.data), SIGNAL_QOS)
    ns = ('-r', '__ns:=/replay', '-p', 'use_sim_time:=true')
    detector = start_node('detector', *ns)
    fault_model = start_node('fault_model', *ns)
    # The whole chain must be matched first: the Fault Model's output too.
    assert spin_until(probe, lambda: probe.count_publishers('/replay/detector/decisions') >= 1
                      and probe.count_subscribers('/replay/actuator/command') >= 2
                      and probe.count_publishers('/replay/fault_model/position') >= 1
                      and probe.count_subscribers('/replay/fault_model/position') >= 1, 30)
    spin_until(probe, lambda: False, 1.0)
    player = start_node('bag_player', '-p', f'bag:={BAG}', '-p', 'namespace:=/replay',
                        '-p', 'topics:=[actuator/position,actuator/command]',
                        '-p', 'publish_clock:=true', '-p', 'rate:=10.0',
                        '-p', 'wait_timeout:=20.0', '-p', 'start_delay:=3.0', params_files=())
    assert player.wait(120) == 0, player.output()
    assert spin_until(probe, lambda: len(flags) >= len(recorded.online_fault), 30), \
        f'{len(flags)} of {len(recorded.online_fault)} decisions; {detector.output()}'
    assert fault_model.stop() == 0
    assert detector.stop() == 0
    replayed = np.array(flags[:len(recorded.online_fault)])
    assert np.array_equal(replayed, recorded.online_fault), (
        f'first difference at sample {np.argmax(replayed != recorded.online_fault)}')


def test_playing_a_topic_a_live_node_publishes_is_warned_about(start_node, probe):
    """The whole bag into a live Fault Model: its x_M and the recorded one both go out."""
    ns = ('-r', '__ns:=/twice')
    fault_model = start_node('fault_model', *ns)
    assert spin_until(probe, lambda: probe.count_publishers('/twice/fault_model/position') >= 1,
                      30)
    player = start_node('bag_player', '-p', f'bag:={BAG}', '-p', 'namespace:=/twice',
                        '-p', 'topics:=[fault_model/position]', '-p', 'rate:=0.0',
                        '-p', 'wait_timeout:=3.0', '-p', 'start_delay:=3.0', params_files=())
    assert player.wait(120) == 0, player.output()
    assert fault_model.stop() == 0
    assert 'other publishers on: /twice/fault_model/position' in player.output()
