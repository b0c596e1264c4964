"""The node's decisions on incoming data, without ROS (core.fleet_view)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lttconvoy_ros.core.fleet_view import (
    FleetView,
    NeighbourSet,
    RefusalKind,
    ViewLimits,
    cooperating_centroid,
    neighbour_kinds,
)
from lttconvoy_ros.core.full_rate import RELEASE_HYSTERESIS_M, FullRateRange
from lttconvoy_ros.core.params import PAPER_2D
from lttconvoy_ros.core.qp.steering import car_like_pair_kinds
from lttconvoy_ros.core.vocabulary import NeighbourKind
from lttconvoy_ros.core.watchdogs import FrozenOdometryDetector, PublishSchedule, StepSchedule

S = 1_000_000_000  # ns per second


def view(**limits: float) -> FleetView:
    return FleetView('a', ['a', 'b', 'c'], ViewLimits(**limits))


def test_first_plausible_odometry_is_kept():
    fleet = view()
    assert fleet.accept_odometry('b', 10 * S, np.array([1.0, 2.0, 0.0]), 0.5, now_s=3.0, clock_ns=10 * S) is None
    track = fleet.tracks['b']
    assert track.stamp_ns == 10 * S and track.yaw == 0.5 and track.received_s == 3.0
    assert fleet.dropped == 0


@pytest.mark.parametrize('position,yaw,stamp_s,needle', [
    ([math.nan, 0.0, 0.0], 0.0, 11.0, 'NaN/inf'),
    ([math.inf, 0.0, 0.0], 0.0, 11.0, 'NaN/inf'),
    ([1.0, 2.0, 0.0], math.nan, 11.0, 'NaN/inf'),
    ([1.0, 2.0, 0.0], 0.0, 10.0, 'duplicate or out of order'),
    ([1.0, 2.0, 0.0], 0.0, 9.0, 'duplicate or out of order'),
    ([1.0, 2.0, 0.0], 0.0, 11.0 + 0.6, 'in the future'),
    ([7.0, 2.0, 0.0], 0.0, 11.0, 'jumped 6.00 m'),
])
def test_implausible_odometry_is_dropped_with_its_reason(position, yaw, stamp_s, needle):
    fleet = view()
    fleet.accept_odometry('b', 10 * S, np.array([1.0, 2.0, 0.0]), 0.0, now_s=0.0, clock_ns=10 * S)
    problem = fleet.accept_odometry('b', int(stamp_s * S), np.array(position), yaw, now_s=1.0, clock_ns=11 * S)
    assert problem is not None and needle in problem.reason
    assert fleet.dropped == 1 and fleet.tracks['b'].stamp_ns == 10 * S  # the last good one stays


def test_jump_gate_allows_speed_times_time_plus_the_allowance():
    fleet = view(max_plausible_speed=2.0)
    fleet.accept_odometry('b', 10 * S, np.zeros(3), 0.0, now_s=0.0, clock_ns=10 * S)
    # 1 s later: 2 m/s x 1 s + 0.05 m allowed.
    assert fleet.accept_odometry('b', 11 * S, np.array([2.04, 0.0, 0.0]), 0.0, 1.0, 11 * S) is None
    assert fleet.accept_odometry('b', 12 * S, np.array([4.2, 0.0, 0.0]), 0.0, 2.0, 12 * S) is not None


def test_staleness_of_own_odometry_target_and_neighbours():
    fleet = view(odom_timeout_s=0.5, target_timeout_s=0.5, neighbour_timeout_s=1.0)
    assert fleet.stale_input(0.0) == 'own odometry' and math.isinf(fleet.own_age_s(0.0))
    fleet.accept_odometry('a', 1 * S, np.zeros(3), 0.0, now_s=10.0, clock_ns=1 * S)
    assert fleet.stale_input(10.1) == 'target pose'
    fleet.target_received_s = 10.0
    assert fleet.stale_input(10.4) is None and fleet.stale_input(10.6) == 'own odometry'
    fleet.accept_odometry('b', 1 * S, np.ones(3), 0.0, now_s=10.0, clock_ns=1 * S)
    assert fleet.known_neighbours() == ['b']  # c never heard
    assert fleet.stale_neighbours(10.9) == [] and fleet.stale_neighbours(11.1) == ['b']


def test_silent_robots_stand_only_in_the_standoff_formulation():
    silent = np.array([False, True, False])
    standoff = neighbour_kinds(PAPER_2D.replace(formulation='standoff'), silent)
    faithful = neighbour_kinds(PAPER_2D, silent)
    assert standoff.tolist() == [NeighbourKind.MOVING, NeighbourKind.STANDING, NeighbourKind.MOVING]
    assert faithful.tolist() == [NeighbourKind.MOVING] * 3


def test_cooperating_centroid_leaves_out_the_others_and_batches():
    points = np.array([[0.0, 0.0], [2.0, 0.0], [100.0, 100.0]])
    assert np.allclose(cooperating_centroid(points, np.array([True, True, False])), [1.0, 0.0])
    batch = np.stack([points, points + 1.0])
    mask = np.array([[True, True, False], [True, False, False]])
    assert np.allclose(cooperating_centroid(batch, mask), [[1.0, 0.0], [1.0, 1.0]])


def test_a_nodes_centroid_is_the_simulators_bit_for_bit():
    """The node sums its few points in Python floats: the same sums, in the same order, as the batched centroid."""
    rng = np.random.default_rng(4)
    for count in [0, 1, 2, 5, 9] * 40:
        own, cooperating = rng.uniform(-50, 50, 3), rng.uniform(-50, 50, (count, 3))
        seen = NeighbourSet(cooperating, np.zeros((0, 3)), np.zeros(count), np.zeros((0, 3)), [], [])
        points = np.vstack([own, cooperating])
        assert np.array_equal(seen.centroid(own), cooperating_centroid(points, np.ones(count + 1, dtype=bool)))


def test_schedule_steps_once_per_period_whatever_the_odometry_rate():
    schedule = StepSchedule(period_s=0.05)
    steps = [k for k in range(100) if schedule.due_on_odometry(k * 10_000_000)]  # 100 Hz odometry
    assert len(steps) == 20 and steps[:3] == [0, 5, 10]


def test_schedule_restarts_after_a_gap_and_the_timer_steps_when_odometry_is_late():
    schedule = StepSchedule(period_s=0.05)
    assert schedule.due_on_odometry(0)
    assert schedule.due_on_odometry(2 * S)                      # far behind: restart from here
    assert not schedule.due_on_odometry(2 * S + 20_000_000)
    assert schedule.due_on_odometry(2 * S + 46_000_000)         # 8 % early still counts
    schedule.last_step_s = 5.0
    assert not schedule.due_on_timer(5.07) and schedule.due_on_timer(5.08)


def test_a_lower_rate_from_the_tick_keeps_its_period_through_jitter():
    schedule = PublishSchedule(period_s=0.1, early_s=0.025)
    rng = np.random.default_rng(1)
    ticks = np.arange(0.0, 10.0, 0.05) + rng.uniform(-0.01, 0.01, 200)  # 20 Hz, +-10 ms
    sent = [t for t in ticks if schedule.due(t)]
    assert len(sent) == 100 and min(np.diff(sent)) >= 0.075
    every = PublishSchedule(period_s=0.0, early_s=0.025)
    assert all(every.due(t) for t in ticks)


def _two_neighbours(now_s: float, stamp_b_s: float, stamp_c_s: float, **limits: float) -> FleetView:
    fleet = view(**limits)
    for name, stamp_s, x in (('b', stamp_b_s, 2.0), ('c', stamp_c_s, -2.0)):
        assert fleet.accept_odometry(name, int(stamp_s * S), np.array([x, 0.0, 0.0]), 0.0, now_s=now_s,
                                     clock_ns=int(now_s * S)) is None
    return fleet


def test_a_neighbour_pose_counts_from_where_it_may_be_by_now():
    params = PAPER_2D
    fleet = _two_neighbours(10.0, 9.9, 10.0)
    points = {'b': np.array([2.0, 0.0]), 'c': np.array([-2.0, 0.0])}
    fleet.heard_controller('b', np.zeros(2), 10.0, points['b'])  # b cooperates, c does not
    seen = fleet.neighbours(params, 10.0, points, {'b': 0.1, 'c': 0.1})
    bound = params.input_limit * math.sqrt(2)
    assert seen.offsets.tolist() == pytest.approx([0.1 + bound * 0.1, 0.1])  # b 0.1 s old, c fresh
    # Never more than the neighbour timeout's worth, and a stamp ahead is not negative.
    old = _two_neighbours(10.0, 9.5, 10.2, neighbour_timeout_s=0.3, future_tolerance_s=0.5)
    old.heard_controller('b', np.zeros(2), 10.0, points['b'])
    seen = old.neighbours(params, 10.0, points, {'b': 0.1, 'c': 0.1})
    assert seen.offsets.tolist() == pytest.approx([0.1 + bound * 0.3, 0.1])


def test_a_neighbour_heard_at_its_fleet_state_rate_stays_cooperating():
    points = {'b': np.array([2.0, 0.0]), 'c': np.array([-2.0, 0.0])}
    for heartbeat_s, alive in ((0.0, False), (0.5, True)):
        fleet = _two_neighbours(10.0, 10.0, 10.0, heartbeat_period_s=heartbeat_s)
        fleet.heard_controller('b', np.zeros(2), 9.6, points['b'])  # 0.4 s ago: 8 control periods at 20 Hz
        assert fleet.cooperating('b', 10.0, 0.05) is alive


def test_a_robot_heard_only_in_its_summary_has_that_periods_windows():
    points = {'b': np.array([2.0, 0.0]), 'c': np.array([-2.0, 0.0])}
    fleet = _two_neighbours(10.0, 8.6, 8.6, heartbeat_period_s=0.1)  # both last heard 1.4 s ago
    for name in ('b', 'c'):
        fleet.tracks[name].received_s = 8.6
        fleet.heard_controller(name, np.zeros(2), 8.6, points[name])
    fleet.summary_heard['c'] = 0.5  # c: in its 2 Hz summary only
    assert fleet.fresh_window_s('b') == 1.0 and fleet.fresh_window_s('c') == 2.0
    assert fleet.stale_neighbours(10.0) == ['b']
    assert not fleet.cooperating('b', 10.0, 0.05) and fleet.cooperating('c', 10.0, 0.05)
    assert fleet.stale_neighbours(10.7) == ['b', 'c']
    # Its pose's age counts for up to its window: 1.4 s of travel, b's only its neighbour timeout's 1 s.
    seen = fleet.neighbours(PAPER_2D, 10.0, points, {'b': 0.1, 'c': 0.1})  # the paper's: both move
    bound = PAPER_2D.input_limit * math.sqrt(2)
    assert seen.offsets.tolist() == pytest.approx([0.1 + bound * 1.0, 0.1 + bound * 1.4])
    del fleet.summary_heard['c']  # heard at the full rate again: the node's own windows
    assert fleet.stale_neighbours(10.0) == ['b', 'c']


def test_a_silent_neighbour_stands_where_it_was_last_heard_not_moving_on_at_its_last_velocity():
    """Its pose no longer moves: with its last velocity in its row, the
    others would close in on it for as long as it stays silent."""
    params = PAPER_2D.replace(formulation='standoff')
    fleet = view()
    for k in range(3):  # b drives at 0.3 m/s along x, then goes silent at 10.2 s
        t = 10.0 + 0.1 * k
        assert fleet.accept_odometry('b', int(t * S), np.array([2.0 + 0.03 * k, 0.0, 0.0]), 0.0, now_s=t,
                                     clock_ns=int(t * S)) is None
    points = {'b': np.array([2.06, 0.0])}
    seen = fleet.neighbours(params, 10.3, points, {'b': 0.1})
    assert seen.stale == [] and seen.static_velocities.tolist() == [pytest.approx([0.3, 0.0])]
    seen = fleet.neighbours(params, 13.0, points, {'b': 0.1})  # 2.8 s later: stale
    assert seen.stale == ['b'] and seen.static_velocities.tolist() == [[0.0, 0.0]]
    assert seen.offsets.tolist() == pytest.approx([0.1 + 0.3 * 1.0])  # it may have gone on for a timeout


def test_robots_are_heard_at_the_full_rate_when_near_and_let_go_only_well_beyond():
    reach = FullRateRange.for_fleet(4.4, 1.0, 0.2)
    assert reach.reach_m == pytest.approx(5.8) and reach.release_m == pytest.approx(5.8 + RELEASE_HYSTERESIS_M)
    own = np.array([1.0, 1.0, 0.0])
    at = {name: own + np.array([d, 0.0, 0.0]) for name, d in
          (('near', 5.7), ('edge', 5.9), ('between', 6.0), ('far', 6.4), ('lost', math.nan))}
    start, stop = reach.changes(own, at, heard=set())
    assert start == ['near']                 # only within the reach...
    start, stop = reach.changes(own, at, heard={'near', 'edge', 'between', 'far', 'lost'})
    assert start == [] and stop == ['far', 'lost']  # ...and let go beyond the release (or when unknown)


def test_frozen_odometry_is_detected_after_the_timeout_and_clears_when_it_moves():
    detector = FrozenOdometryDetector(timeout_s=1.0, input_limit=0.2)
    point, push = np.zeros(2), np.array([0.2, 0.0])
    assert not any(detector.update(t, point, push) for t in np.arange(0.0, 1.0, 0.1))
    assert detector.update(1.05, point, push)
    assert detector.update(1.5, point, np.zeros(2))            # stays frozen until it moves
    assert not detector.update(1.6, point + 0.5, push) and detector.resumed


def test_creeping_commands_and_ordered_stops_are_not_frozen_odometry():
    detector = FrozenOdometryDetector(timeout_s=1.0, input_limit=0.2)
    point = np.zeros(2)
    assert not any(detector.update(t, point, np.array([0.04, 0.0])) for t in np.arange(0.0, 3.0, 0.1))
    for t in np.arange(0.0, 3.0, 0.1):
        detector.update(t, point, np.array([0.2, 0.0]))
        detector.commanded_stop()
    assert detector.frozen_at is None
    assert not FrozenOdometryDetector(0.0, 0.2).update(10.0, point, np.array([0.2, 0.0]))


def test_absurd_magnitudes_never_reach_a_track():
    fleet = view()
    problem = fleet.accept_odometry('b', S, np.array([1e308, 0.0, 0.0]), 0.0, now_s=0.0, clock_ns=S)
    assert problem is not None and problem.kind is RefusalKind.IMPLAUSIBLE_POSITION and 'b' not in fleet.tracks


def test_a_stamp_ahead_of_the_clock_cannot_hold_back_the_genuine_stream():
    fleet = view(max_plausible_speed=1.0)
    fleet.accept_odometry('b', 10 * S, np.zeros(3), 0.0, now_s=0.0, clock_ns=10 * S)
    # One message stamped 0.45 s ahead (inside the tolerance) is accepted...
    assert fleet.accept_odometry('b', 10 * S + 500_000_000, np.array([0.05, 0.0, 0.0]), 0.0,
                                 now_s=0.05, clock_ns=10 * S + 50_000_000) is None
    # ...and the genuine message that follows it one period later still is.
    assert fleet.accept_odometry('b', 10 * S + 100_000_000, np.array([0.06, 0.0, 0.0]), 0.0,
                                 now_s=0.1, clock_ns=10 * S + 100_000_000) is None


def test_a_bad_first_message_cannot_lock_the_genuine_stream_out():
    fleet = view(max_plausible_speed=1.0)
    fleet.accept_odometry('b', S, np.array([40.0, 0.0, 0.0]), 0.0, now_s=0.0, clock_ns=S)  # bogus, first
    results = [fleet.accept_odometry('b', S + k * 50_000_000, np.array([0.01 * k, 0.0, 0.0]), 0.0,
                                     now_s=0.05 * k, clock_ns=S + k * 50_000_000) for k in range(1, 8)]
    assert results[4].kind is RefusalKind.REANCHORED and results[5] is None and results[6] is None
    assert fleet.tracks['b'].position[0] == pytest.approx(0.07)


def test_two_sources_on_one_topic_are_a_conflict_but_duplicates_are_not():
    fleet = view(max_plausible_speed=1.0)
    for k in range(10):  # a genuine 20 Hz stream, each message also delivered twice
        t = S + k * 50_000_000
        fleet.accept_odometry('b', t, np.array([0.01 * k, 0.0, 0.0]), 0.0, now_s=0.05 * k, clock_ns=t)
        fleet.accept_odometry('b', t, np.array([0.01 * k, 0.0, 0.0]), 0.0, now_s=0.05 * k, clock_ns=t)
    assert fleet.conflicts(0.5) == []
    for k in range(10, 14):  # a second source 2.2 m off
        t = S + k * 50_000_000
        fleet.accept_odometry('b', t, np.array([0.01 * k, 0.0, 0.0]), 0.0, now_s=0.05 * k, clock_ns=t)
        fleet.accept_odometry('b', t + 1_000_000, np.array([2.2, 0.0, 0.0]), 0.0, now_s=0.05 * k, clock_ns=t)
    assert fleet.conflicts(0.7) == ['b']
    assert fleet.conflicts(2.0) == []  # clears once the second source is gone


def test_a_freeze_is_retried_so_that_it_is_never_a_halt_for_good():
    detector = FrozenOdometryDetector(timeout_s=1.0, input_limit=0.2)
    point, push = np.zeros(2), np.array([0.2, 0.0])
    frozen = [detector.update(t, point, push) for t in np.arange(0.0, 6.5, 0.1)]
    assert frozen[11] and frozen[50]          # frozen from about 1 s on
    assert not frozen[62]                     # 5 timeouts later: motion is commanded again
    assert not detector.update(6.6, point + 0.5, push) and detector.frozen_at is None  # and it moves


def test_a_late_or_reordered_message_near_the_track_is_not_a_conflict():
    """What a lossy, reordering WiFi link delivers: dropped, not a second source."""
    fleet = view(max_plausible_speed=1.0)
    for k in range(20):
        t = S + k * 50_000_000
        fleet.accept_odometry('b', t, np.array([0.01 * k, 0.0, 0.0]), 0.0, now_s=0.05 * k, clock_ns=t)
        if k >= 2:  # the message of two periods ago arrives again, late
            old = t - 100_000_000
            fleet.accept_odometry('b', old, np.array([0.01 * (k - 2), 0.0, 0.0]), 0.0, now_s=0.05 * k, clock_ns=t)
    assert fleet.conflicts(1.0) == [] and fleet.dropped == 18


def test_pairs_with_a_car_are_kept_in_full_by_both_robots():
    moving, standing, steered = NeighbourKind.MOVING, NeighbourKind.STANDING, NeighbourKind.STEERED
    kinds = np.array([moving, moving, standing], dtype=np.int8)
    observed_car = np.array([True, False, True])
    # A unicycle: keeps the car's pair in full; a standing car stays standing.
    assert car_like_pair_kinds(kinds, False, observed_car).tolist() == [steered, moving, standing]
    # A car: keeps every pair of a cooperating neighbour in full, car or not.
    assert car_like_pair_kinds(kinds, True, observed_car).tolist() == [steered, steered, standing]
    # No neighbour heard yet (a node's first steps): nothing to mark, no error.
    assert car_like_pair_kinds(np.zeros(0, dtype=np.int8), True, np.array([])).shape == (0,)


def test_the_start_up_wait_holds_until_every_robot_is_heard_or_the_wait_runs_out():
    from lttconvoy_ros.core.watchdogs import StartupWait
    wait = StartupWait(2.0)
    assert not wait.holding([], 100.0)                    # everyone heard: no wait at all
    assert wait.holding(['c'], 100.5)                     # the wait starts at the first tick with someone missing
    assert wait.holding(['c'], 102.4)
    assert not wait.holding(['c'], 102.5)                 # 2 s later: convoy without c
    assert not wait.holding([], 102.6)
