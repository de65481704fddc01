"""
A live run recorded by the recorder, then evaluated offline: the same decisions.

The detector takes the air data (``use_dynamic_pressure``), so the run also checks its
whole path: the plant publishes it, the detector pairs it, the recorder records it, and
the offline tools read it back and give it to the same detector.

The recorded decisions are those of ``detector/decisions`` (keep-all): every decision
the detector made, one per fed sample. The latched depth-1 ``detector/fault`` is
recorded too, but a recorder lagging under load may have some of its decisions
replaced by the next. The detector's exit counters tell a decision missing from the
bag apart from a sample the detector never had (its inputs matched the plant late).
"""
from __future__ import annotations

import re

from hydrofdi_ros.offline import evaluate_bag
from hydrofdi_ros.params_file import ToolParameters

from conftest import spin_until

FAULT_TIME = 15.0
DURATION = 30.0
LOAD_RATE = -0.005


def test_recorded_live_run_evaluates_to_the_live_decisions(start_node, probe, tmp_path):
    bag = tmp_path / 'live'
    sim = ('-p', 'use_sim_time:=true')
    recorder = start_node('recorder', *sim, '-p', f'output:={bag}', params_files=())
    detector = start_node('detector', *sim, '-p', 'use_dynamic_pressure:=true')
    fault_model = start_node('fault_model', *sim)
    assert spin_until(probe, lambda: probe.count_subscribers('detector/fault') >= 1
                      and probe.count_subscribers('detector/decisions') >= 1
                      and probe.count_publishers('detector/decisions') >= 1
                      and probe.count_subscribers('actuator/position') >= 2
                      and probe.count_subscribers('actuator/command') >= 3, 30)
    plant = start_node('plant_simulator', *sim, '-p', 'time_scale:=20.0',
                       '-p', 'publish_clock:=true', '-p', 'wait_for_pipeline:=true',
                       '-p', f'duration:={DURATION}', '-p', f'fault_time:={FAULT_TIME}',
                       '-p', f'load_rate:={LOAD_RATE}')
    assert plant.wait(120) == 0, plant.output()
    spin_until(probe, lambda: False, 1.0)  # the last outputs in flight
    assert detector.stop() == 0
    assert fault_model.stop() == 0
    assert recorder.stop() == 0, recorder.output()

    result = evaluate_bag(bag, ToolParameters.from_flat({'use_dynamic_pressure': True}))
    air = result.flight.dynamic_pressure
    assert air is not None and air[-1] < air[0]
    n = int(round(DURATION / 0.1))
    assert len(result.flight.t) == n
    assert result.online is not None and result.online.topic == 'detector/decisions'
    # Every decision the detector made is in the bag ...
    counters = re.search(r'samples (\d+); .*unpaired (\d+)', detector.output())
    assert counters, detector.output()
    fed, unpaired = map(int, counters.groups())
    assert result.online.messages == fed, (result.online, counters[0])
    # ... and it made one per sample: it had every input sample (a start-up race in which
    # its inputs matched the plant late shows here as unpaired samples).
    dropped = [line for line in detector.output().splitlines() if 'dropped' in line]
    assert fed == n and unpaired == 0, (counters[0], dropped)
    assert result.online.compared == n, result.online
    assert result.online.fraction == 1.0, result.online
    assert result.score.detected, result.score
    assert 0.0 < result.score.detection_time <= 10.0
    # Times count from the first sample, as the plant's do; the ground truth has no stamp:
    # its log time must land on the fault's sample.
    assert result.flight.t[0] == 0.0
    assert abs(result.flight.ground_truth_time - FAULT_TIME) < 0.5
