"""Joint trajectory sampling like ros2_controllers' joint_trajectory_controller, and its validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from snake_head_planner.motion.reference import JointReference, TrajectoryReference, validate_points

NAMES = tuple(f"joint_{i}" for i in range(1, 17))
EPS = 1e-6  # s, a step away from a knot for one-sided finite differences
FD = 1e-6  # s, finite-difference step

finite = st.floats(-2.0, 2.0, allow_nan=False)


def _state(q=None, qd=None, qdd=None, n=16):
    zero = np.zeros(n)
    return JointReference(
        zero.copy() if q is None else np.asarray(q, float),
        zero.copy() if qd is None else np.asarray(qd, float),
        zero.copy() if qdd is None else np.asarray(qdd, float),
    )


@settings(max_examples=60, deadline=None)
@given(p0=finite, v0=finite, a0=finite, p1=finite, v1=finite, a1=finite, duration=st.floats(0.05, 5.0))
def test_quintic_meets_both_states(p0, v0, a0, p1, v1, a1, duration):
    start = _state([p0], [v0], [a0], n=1)
    ref = TrajectoryReference(1.0, 1.0, start, [0], [duration], [[p1]], [[v1]], [[a1]])
    assert ref.degree == 5
    # 1e-12 s inside the segment: p, v, a move by at most jerk x 1e-12 s ~ 2e-6 (hence atol 1e-5)
    begin = ref.sample(1.0 + 1e-12)
    end = ref.sample(1.0 + duration - 1e-12)
    np.testing.assert_allclose([begin.positions[0], begin.velocities[0], begin.accelerations[0]],
                               [p0, v0, a0], atol=1e-5)
    np.testing.assert_allclose([end.positions[0], end.velocities[0], end.accelerations[0]], [p1, v1, a1], atol=1e-5)


@settings(max_examples=60, deadline=None)
@given(p0=finite, v0=finite, p1=finite, v1=finite, duration=st.floats(0.05, 5.0))
def test_cubic_meets_positions_and_velocities(p0, v0, p1, v1, duration):
    ref = TrajectoryReference(0.0, 0.0, _state([p0], [v0], n=1), [0], [duration], [[p1]], [[v1]])
    assert ref.degree == 3
    begin, end = ref.sample(1e-12), ref.sample(duration - 1e-12)
    np.testing.assert_allclose([begin.positions[0], begin.velocities[0]], [p0, v0], atol=1e-6)
    np.testing.assert_allclose([end.positions[0], end.velocities[0]], [p1, v1], atol=1e-6)


def test_velocity_and_acceleration_are_derivatives():
    times = np.array([0.5, 1.0, 2.0])
    pos = np.array([[0.2, -0.1], [0.5, 0.3], [0.1, 0.0]])
    vel = np.array([[0.3, 0.1], [0.0, -0.2], [0.0, 0.0]])
    acc = np.array([[0.0, 0.5], [-0.4, 0.0], [0.0, 0.0]])
    ref = TrajectoryReference(0.0, 0.0, _state(n=2), [0, 1], times, pos, vel, acc)
    for t in (0.2, 0.7, 1.5):
        here, ahead, behind = ref.sample(t), ref.sample(t + FD), ref.sample(t - FD)
        np.testing.assert_allclose((ahead.positions - behind.positions) / (2 * FD), here.velocities, atol=1e-5)
        np.testing.assert_allclose((ahead.velocities - behind.velocities) / (2 * FD), here.accelerations, atol=1e-4)


def test_linear_with_positions_only_and_hold_after_the_end():
    ref = TrajectoryReference(0.0, 0.0, _state([0.0], n=1), [0], [1.0, 3.0], [[1.0], [0.0]])
    assert ref.degree == 1
    assert ref.sample(0.5).positions[0] == pytest.approx(0.5)
    assert ref.sample(0.5).velocities[0] == pytest.approx(1.0)
    assert ref.sample(2.0).positions[0] == pytest.approx(0.5)
    assert ref.sample(2.0).velocities[0] == pytest.approx(-0.5)
    after = ref.sample(10.0)
    assert after.positions[0] == 0.0 and after.velocities[0] == 0.0 and after.accelerations[0] == 0.0
    assert ref.end_time == 3.0


def test_starts_from_the_current_state_and_counts_from_the_stamp():
    start = _state(np.full(16, 0.2))
    # Accepted at t = 5 s, stamped 6 s: the first point (0.5 s from the stamp) is due at 6.5 s.
    ref = TrajectoryReference(5.0, 6.0, start, range(16), [0.5], np.full((1, 16), 0.7))
    np.testing.assert_allclose(ref.sample(5.0).positions, 0.2)
    np.testing.assert_allclose(ref.sample(5.75).positions, 0.45)
    np.testing.assert_allclose(ref.sample(6.5).positions, 0.7)
    assert ref.start_time == 5.0 and ref.end_time == 6.5


def test_a_late_trajectory_starts_now_on_its_own_curve():
    """Stamped 2 s in the past (points due at 9 s and 11 s, accepted at 10 s): like the JTC it
    starts now where its own interpolation is (3.0 at 10 s), the current state joined to it over
    the join time; the past point is dropped."""
    ref = TrajectoryReference(10.0, 8.0, _state([0.0], n=1), [0], [1.0, 3.0], [[5.0], [1.0]], join_time=0.5)
    assert ref.join == (0.5, 3.0)
    np.testing.assert_allclose(ref.sample(10.0).positions, 0.0)  # continuous with the current state
    np.testing.assert_allclose(ref.sample(10.5).positions, 2.0)  # on the line from (9 s, 5) to (11 s, 1)
    np.testing.assert_allclose(ref.sample(11.0).positions, 1.0)


QUINTIC_TIMES = np.linspace(0.0, 2.0, 41)  # s, points 50 ms apart like the planner's output_dt


def _quintic_points(t):
    """(N, 16) positions, velocities, accelerations of q(t) = 0.3 t + 0.25 t^2 on every joint: a
    splice that speeds up at 0.5 rad/s^2 from the old motion's 0.3 rad/s."""
    ones = np.ones(16)
    return np.outer(0.3 * t + 0.25 * t**2, ones), np.outer(0.3 + 0.5 * t, ones), np.outer(np.full_like(t, 0.5), ones)


@pytest.mark.parametrize("late", [0.2, 0.53, 0.91])
def test_a_late_splice_is_joined_within_the_rate_limits_and_then_followed(late):
    """A splice onto a motion at 0.3 rad/s that arrives ``late`` s after its start: the old gate
    joined the current reference to the first point still ahead (20-50 ms away) and refused it
    (31 rad/s^2; 7-11 rad/s); now the join takes the shortest time within the limits, the reference is
    continuous where it joins, and after the join it is the trajectory's own curve (the same
    trajectory sampled on time, an independent reference)."""
    origin = 5.0
    q, qd, qdd = _quintic_points(QUINTIC_TIMES)
    now = origin + late
    current = _state(np.full(16, 0.3 * late), np.full(16, 0.3), np.zeros(16))  # the old motion, now
    limits = (3.0, 30.0)
    join = validate_points(NAMES, NAMES, QUINTIC_TIMES, q, qd, qdd, origin=origin, now=now, rate_limits=limits,
                           start_state=current)
    assert join > 0.0
    ref = TrajectoryReference(now, origin, current, range(16), QUINTIC_TIMES, q, qd, qdd, join_time=join)
    start = ref.sample(now)
    np.testing.assert_allclose(start.positions, current.positions, atol=1e-12)
    np.testing.assert_allclose(start.velocities, current.velocities, atol=1e-9)
    t = np.linspace(now, now + join, 200)
    _, v, a = ref.sample_many(t)
    assert np.abs(v).max() <= limits[0] * 1.001 and np.abs(a).max() <= limits[1] * 1.001
    on_time = TrajectoryReference(origin, origin, _state(q[0], qd[0], qdd[0]), range(16), QUINTIC_TIMES, q, qd, qdd)
    assert on_time.join is None
    after = np.linspace(now + join, origin + QUINTIC_TIMES[-1], 50)
    np.testing.assert_allclose(ref.sample_many(after)[0], on_time.sample_many(after)[0], atol=1e-12)


def test_a_late_trajectory_too_far_from_the_reference_to_join_is_refused():
    """10 rad away, 0.3 s before its end: no join within the rate limits exists."""
    q, qd, qdd = _quintic_points(QUINTIC_TIMES)
    with pytest.raises(ValueError, match="cannot be joined"):
        validate_points(NAMES, NAMES, QUINTIC_TIMES, q + 10.0, qd, qdd, origin=5.0, now=6.7, rate_limits=(3.0, 30.0),
                        start_state=_state(np.zeros(16)))


def test_a_trajectory_ending_in_the_past_is_refused():
    """The gate refuses it (origin 5 s + last point 1 s < now 10 s); one ending now passes."""
    with pytest.raises(ValueError, match="ends in the past"):
        validate_points(NAMES, ("joint_1",), np.array([1.0]), np.ones((1, 1)), None, None, origin=5.0, now=10.0)
    validate_points(NAMES, ("joint_1",), np.array([1.0]), np.ones((1, 1)), None, None, origin=5.0, now=6.0)


def test_joints_not_named_hold_their_reference():
    start = _state(np.linspace(-0.5, 0.5, 16))
    ref = TrajectoryReference(0.0, 0.0, start, [3, 8], [1.0], [[1.0, -1.0]])
    mid = ref.sample(0.5).positions
    expected = start.positions.copy()
    expected[3] = 0.5 * (expected[3] + 1.0)
    expected[8] = 0.5 * (expected[8] - 1.0)
    np.testing.assert_allclose(mid, expected)


@pytest.mark.parametrize(
    ("names", "times", "positions", "velocities", "match"),
    [
        ((), [1.0], np.zeros((1, 0)), None, "no joints"),
        (("joint_1", "joint_99"), [1.0], np.zeros((1, 2)), None, "unknown joints"),
        (("joint_1", "joint_1"), [1.0], np.zeros((1, 2)), None, "twice"),
        (("joint_1",), [], np.zeros((0, 1)), None, "no points"),
        (("joint_1",), [1.0, 1.0], np.zeros((2, 1)), None, "increase strictly"),
        (("joint_1",), [2.0, 1.0], np.zeros((2, 1)), None, "increase strictly"),
        (("joint_1",), [-1.0], np.zeros((1, 1)), None, ">= 0"),
        (("joint_1",), [math.nan], np.zeros((1, 1)), None, "finite"),
        (("joint_1",), [1.0], np.array([[math.nan]]), None, "positions not finite"),
        (("joint_1",), [1.0], np.zeros((1, 1)), np.array([[math.inf]]), "velocities not finite"),
        (("joint_1",), [1.0], np.zeros((1, 2)), None, "shape"),
    ],
)
def test_bad_trajectories_are_rejected(names, times, positions, velocities, match):
    with pytest.raises(ValueError, match=match):
        validate_points(NAMES, names, np.asarray(times, float), positions, velocities, None)


def test_accelerations_need_velocities():
    with pytest.raises(ValueError, match="without velocities"):
        validate_points(NAMES, ("joint_1",), np.array([1.0]), np.zeros((1, 1)), None, np.zeros((1, 1)))


def test_positions_outside_the_joint_limits_are_rejected_not_clamped():
    lower, upper = np.full(len(NAMES), -1.7), np.full(len(NAMES), 1.7)
    ok = np.array([[1.7, -1.7]])
    validate_points(NAMES, ("joint_2", "joint_1"), np.array([1.0]), ok, None, None, limits=(lower, upper))
    with pytest.raises(ValueError, match=r"'joint_1' at point 1 is outside the joint limits"):
        validate_points(NAMES, ("joint_2", "joint_1"), np.array([1.0, 2.0]), np.array([[0.0, 0.0], [0.0, 1e10]]),
                        None, None, limits=(lower, upper))


def _long_trajectory(n: int, dt: float = 0.05):
    """(times, q, qd, qdd) of n points dt s apart: slow sines on every joint, within every limit."""
    t = dt * np.arange(1, n + 1)
    phase = np.linspace(0.0, 3.0, 16)
    arg = 0.2 * t[:, None] + phase
    return t, 0.5 * np.sin(arg), 0.1 * np.cos(arg), -0.02 * np.sin(arg)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 40), late=st.floats(-0.3, 1.5), scale=st.floats(0.1, 60.0), seed=st.integers(0, 1000))
@example(n=1, late=1.0, scale=1.0, seed=0)  # no whole segment in the window: the peak's time is a sample's
def test_peak_rates_are_the_peaks_of_every_dense_sample(n, late, scale, seed):
    """The gate's peaks (per-segment grids, kept peaks, a late join's window) are those of the
    reference sampled at every one of its dense times, in any window of them."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.3, n))
    q, qd, qdd = (rng.normal(0.0, s, (n, 16)) for s in (0.3 * scale / 60.0, scale / 20.0, scale))
    start = _state(rng.normal(0.0, 0.1, 16), rng.normal(0.0, 0.2, 16))
    now = 5.0 + late
    ref = TrajectoryReference(now, 5.0, start, range(16), t, q, qd, qdd, join_time=0.3).rejoined(0.2)
    dense = ref.dense_times(32)
    for until, since in ((None, None), (now + 0.2, None), (None, now + 0.2)):
        keep = np.ones(dense.size, bool) if until is None else dense <= until
        keep &= True if since is None else dense > since
        _, v, a = ref.sample_many(dense[keep])
        for (peak, value, at, joint), values in zip(ref.peak_rates(32, until, since), (v, a)):
            expected = np.abs(values).max() if values.size else 0.0
            assert peak == pytest.approx(expected, rel=1e-9, abs=1e-9)
            if values.size:
                assert abs(value) == pytest.approx(peak, rel=1e-12) and dense[keep].min() <= at <= dense[keep].max()


def test_a_trajectory_of_12000_points_is_judged_in_bounded_memory():
    """10 minutes at the planner's 20 Hz (the sim's max_trajectory_points): the rate check works
    on chunks of segments, not on (32 N, 16) arrays (those took the sim to 5.6 GB at 100,000 points)."""
    import tracemalloc

    t, q, qd, qdd = _long_trajectory(12_000)
    tracemalloc.start()
    try:
        assert validate_points(NAMES, NAMES, t, q, qd, qdd, origin=1.0, now=1.0, rate_limits=(3.0, 30.0),
                               start_state=_state(q[0], qd[0], qdd[0])) == 0.0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6, f"{peak / 1e6:.1f} MB"  # 767 MB when every sample had its own coefficients
