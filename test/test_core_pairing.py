"""The pairing of x, u and x_M by stamp: streaming against the batch definition."""
from __future__ import annotations

import numpy as np
import pytest

from hydrofdi_ros.detector import make_detector
from hydrofdi_ros.fault_model import simulate_fault_model
from hydrofdi_ros.measurement import RESTART_JUMP_NS
from hydrofdi_ros.pairing import COMMAND, PairedSample, StampPairing
from hydrofdi_ros.parameters import ActuatorParameters
from hydrofdi_ros.scenario import Scenario, simulate

NAMES = ('actuator/position', 'actuator/command', 'fault_model/position')
AIR = 'air_data/dynamic_pressure'
PERIOD_NS = 10_000_000
START_NS = 1_000_000_000


def pairing(queue_limit: int = 1000, air_data: bool = False) -> StampPairing:
    return StampPairing(NAMES, AIR, queue_limit, air_data)


def stamps(n: int) -> np.ndarray:
    return START_NS + PERIOD_NS * np.arange(n)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_interleaved_lossy_streams_pair_as_the_stamps_intersect(seed):
    """
    Each input in stamp order, delayed at random, 10 % of each lost.

    Fed: the stamps all three have, ascending, with their values; each dropped once;
    each fed sample tells how many x_M came since the one before (the Fault Model took
    their commands).
    """
    rng = np.random.default_rng(seed)
    n = 3000
    stamp = stamps(n)
    values = rng.standard_normal((3, n))
    has = rng.random((3, n)) > 0.1
    has[:, -1] = True
    arrivals = []
    for index in range(3):
        # Per-input delays of up to 20 samples, the order of each input kept.
        at = np.maximum.accumulate(stamp + rng.integers(0, 20 * PERIOD_NS, n))
        arrivals += [(at[k], index, k) for k in np.flatnonzero(has[index])]
    pair = pairing(queue_limit=100)
    fed: list[PairedSample] = []
    for _, index, k in sorted(arrivals):
        step = pair.add(index, int(stamp[k]), float(values[index, k]))
        assert step.restart is None
        fed += step.samples

    every = np.flatnonzero(has.all(axis=0))
    assert [s.stamp for s in fed] == stamp[every].tolist()
    np.testing.assert_array_equal([[s.x, s.u, s.x_m] for s in fed], values[:, every].T)
    models = np.cumsum(has[2])
    expected = np.diff(models[every], prepend=0) - 1
    assert [s.commands_in_gap for s in fed] == expected.tolist()
    assert pair.counts.unpaired == int(has.any(axis=0).sum()) - len(every)
    assert pair.counts.duplicates == pair.counts.out_of_order == 0
    assert all(s.q is None for s in fed)


def test_a_late_partner_of_a_dropped_sample_is_taken_not_counted_again():
    """
    x(k + 1) before x_M(k), x(k) lost: sample k drops when x(k + 1) comes.

    Its x_M, coming after, is neither a second unpaired sample nor lost: the Fault
    Model took u(k), and the detector does not settle. A repeat of it is a duplicate.
    """
    actuator = ActuatorParameters()
    flight = simulate(Scenario(duration=30.0, fault_time=15.0, seed=5), actuator)
    stamp = np.round(flight.t * 1e9).astype(int) + START_NS
    x_m = simulate_fault_model(actuator, flight.command, flight.t)
    inputs = (flight.position, flight.command, x_m)
    steps = np.abs(np.diff(flight.command, prepend=flight.command[0]))
    lost = 60 + int(np.argmax(steps[60:100]))            # in a stroke
    order = []
    for k in range(len(stamp)):
        if k == lost:
            order += [(1, k)]
        elif k == lost + 1:
            order += [(0, k), (2, k - 1), (2, k - 1), (1, k), (2, k)]
        else:
            order += [(0, k), (1, k), (2, k)]
    pair = pairing()
    detector = make_detector(actuator)
    fed = 0
    for index, k in order:
        for s in pair.add(index, int(stamp[k]), float(inputs[index][k])).samples:
            detector.update(s.stamp / 1e9, s.x, s.u, s.x_m, s.q, s.commands_in_gap)
            fed += 1
    assert pair.counts.unpaired == 1 and pair.counts.duplicates == 1, pair.counts
    assert fed == len(stamp) - 1
    assert detector.settling_samples == 0


@pytest.mark.parametrize('silent', [1, 2])
def test_a_silent_input_holds_no_more_than_the_queue(silent):
    """
    Without u (or x_M), samples drop one after the other: a queue's worth is remembered.

    When the input comes again, the next sample tells how many commands the Fault Model
    took meanwhile: the x_M of the dropped samples, those remembered and those forgotten.
    """
    pair = pairing(queue_limit=10)
    for stamp in stamps(300).tolist():
        for index in {0, 1, 2} - {silent}:
            assert not pair.add(index, stamp, 0.0).samples
        assert pair.held <= 20
    assert pair.counts.unpaired == 300 - 10
    stamp = START_NS + PERIOD_NS * 300
    for index in range(3):
        step = pair.add(index, stamp, 0.0)
    assert pair.counts.unpaired == 300
    assert [s.commands_in_gap for s in step.samples] == [300 if silent == 1 else 0]


def test_repeats_and_stamps_out_of_order_are_counted_not_fed():
    pair = pairing()
    t = stamps(4).tolist()
    for index in range(3):
        pair.add(index, t[1], 0.0)
    step = pair.add(0, t[1], 0.0)                   # a repeat of a fed sample
    assert step.problems == ['actuator/position: stamp 1.010000000 s already passed']
    assert pair.add(0, t[0], 0.0).problems[0].endswith('already passed')
    pair.add(0, t[3], 0.0)
    assert pair.add(0, t[2], 0.0).problems[0].endswith('out of order')
    pair.add(1, t[3], 0.0)
    assert pair.add(1, t[3], 0.0).problems[0].endswith('twice')
    assert vars(pair.counts) == {'duplicates': 2, 'out_of_order': 2, 'unpaired': 0,
                                 'no_air_data': 0, 'restarts': 0}
    assert [s.stamp for s in pair.add(2, t[3], 0.0).samples] == [t[3]]


def test_stamps_jumping_back_over_a_second_start_a_new_stream():
    pair = pairing()
    t = stamps(300).tolist()
    for stamp in t:
        for index in range(3):
            pair.add(index, stamp, 0.0)
    back = t[-1] - RESTART_JUMP_NS - 2 * PERIOD_NS
    pair.add(0, t[0], 9.0)          # a stray held too, far from the new stream: not taken
    # Held until a sample of the new stream is complete, then a restart with it.
    step = pair.add(0, back, 1.0)
    assert step.restart is None and not step.samples
    assert step.problems == ['actuator/position: stamp 2.970000000 s is 1.020 s before the'
                             ' last fed sample: held (a new stream if a sample completes there)']
    assert pair.add(1, back, 2.0).restart is None
    pair.add(0, back + PERIOD_NS, 4.0)
    step = pair.add(2, back, 3.0)
    assert step.restart == 'stamps jumped back from 3.990 s to 2.970 s: detector reset'
    assert step.samples == [PairedSample(back, 1.0, 2.0, 3.0, None, 0)]
    assert not step.problems
    pair.add(1, back + PERIOD_NS, 5.0)
    assert pair.add(2, back + PERIOD_NS, 6.0).samples == [
        PairedSample(back + PERIOD_NS, 4.0, 5.0, 6.0, None, 0)]
    assert vars(pair.counts) == {'duplicates': 0, 'out_of_order': 1, 'unpaired': 0,
                                 'no_air_data': 0, 'restarts': 1}
    assert pair.held == 0


def test_one_stray_stamp_from_long_before_is_out_of_order_not_a_restart():
    """A stamp left at 0, or an old message again, on each input: the stream goes on."""
    pair = pairing()
    t = stamps(300).tolist()
    # A stamp left unset, old messages again: none completes a sample.
    strays = {0: [0, t[10]], 1: [t[20], t[30]], 2: [t[40], t[50]]}
    fed = []
    for k, stamp in enumerate(t):
        for index in range(3):
            for stray in strays[index] if k == 200 else []:
                step = pair.add(index, stray, 9.0)
                assert step.restart is None and not step.samples
            fed += pair.add(index, stamp, float(k)).samples
    assert [s.stamp for s in fed] == t and all(s.x == k for k, s in enumerate(fed))
    assert vars(pair.counts) == {'duplicates': 0, 'out_of_order': 6, 'unpaired': 0,
                                 'no_air_data': 0, 'restarts': 0}
    assert pair.held == 0


def test_with_air_data_a_sample_waits_for_it_and_takes_the_latest_before():
    pair = pairing(air_data=True)
    t = stamps(10).tolist()
    for index in range(3):
        assert not pair.add(index, t[1], 0.0).samples
    assert not pair.add_air(t[0], 5000.0).samples          # stamped before: still waiting
    for index in range(3):
        pair.add(index, t[2], 0.0)
    step = pair.add_air(t[2], 6000.0)
    assert [(s.stamp, s.q) for s in step.samples] == [(t[1], 5000.0), (t[2], 6000.0)]
    assert pair.latest_air == 6000.0
    assert pair.add_air(t[2], 7000.0).problems == [f'{AIR}: stamp 1.020000000 s already passed']
    pair.air_data = False                                   # switching forgets the air data
    assert pair.latest_air is None
    pair.air_data = True
    pair.add_air(t[5], 8000.0)
    for index in range(3):
        step = pair.add(index, t[4], 0.0)
    assert step.problems == [f'sample 1.040000000 s dropped: no {AIR} stamped at or before it']
    assert pair.counts.unpaired == 1
    assert pair.counts.no_air_data == 1
    # At the streams' end a sample waiting for air data stamped at or after it, and one
    # waiting for its position, are dropped; nothing is fed.
    for index in range(3):
        pair.add(index, t[6], 0.0)
    pair.add(COMMAND, t[7], 0.0)
    step = pair.finish()
    assert not step.samples and not pair.finish().problems
    assert step.problems == [f'sample 1.060000000 s dropped: no {AIR} stamped at or after it'
                             ' (the streams ended)',
                             'sample 1.070000000 s dropped: no actuator/position,'
                             ' fault_model/position']
    assert pair.counts.unpaired == 3 and pair.counts.no_air_data == 2


def test_stray_air_data_from_long_before_is_held_apart_and_a_restart_takes_it_up():
    """A stray keeps the latest q; a replay's air data, which comes first, is its new q."""
    pair = pairing(air_data=True)
    t = stamps(300).tolist()
    fed = []
    for k, stamp in enumerate(t):
        if k % 10 == 0:                             # air data at a tenth of the rate
            fed += pair.add_air(stamp, 1000.0 + k).samples
        if k == 205:                                # a stamp left at 0, an old message
            for stray in (0, t[20]):
                step = pair.add_air(stray, 9.0)
                assert not step.samples and step.problems[0].endswith(
                    'before the latest: held (a new stream\'s if the samples restart)')
        for index in range(3):
            fed += pair.add(index, stamp, 0.0).samples
    # Each sample takes the latest q stamped at or before it, the strays' never.
    assert [s.stamp for s in fed] == t[:-9]
    assert [s.q for s in fed] == [1000.0 + k // 10 * 10 for k in range(291)]
    assert pair.counts.out_of_order == 2
    # Replayed: its air data first, then its samples; the restart takes up its air data.
    pair.add_air(t[0], 7000.0)
    for index in range(3):
        step = pair.add(index, t[0], 0.0)
    assert step.restart is not None
    assert [(s.stamp, s.q) for s in step.samples] == [(t[0], 7000.0)]
    assert vars(pair.counts) == {'duplicates': 0, 'out_of_order': 2, 'unpaired': 0,
                                 'no_air_data': 0, 'restarts': 1}
