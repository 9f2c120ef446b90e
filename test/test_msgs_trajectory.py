"""Joint trajectory and joint state codecs."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from snake_head_msgs_py import (
    JointTrajectoryData,
    joint_state_from_msg,
    joint_state_to_msg,
    joint_trajectory_from_cdr,
    joint_trajectory_from_msg,
    joint_trajectory_to_msg,
    raw,
)
from snake_head_msgs_py.stamps import MAX_STAMP_NS

# the two decoders of a trajectory: of a message, and of its bytes (a raw subscription's)
DECODERS = {
    "msg": joint_trajectory_from_msg,
    "cdr": lambda msg, expected_names=None: joint_trajectory_from_cdr(serialize_message(msg), expected_names),
}

NAMES = [f"joint_{i}" for i in range(1, 17)]
angle = st.floats(-2.0, 2.0, allow_nan=False)


@st.composite
def trajectories(draw):
    n = draw(st.integers(1, 12))
    j = draw(st.integers(1, 16))
    steps = draw(st.lists(st.integers(1, 10**9), min_size=n, max_size=n))
    times_ns = np.cumsum(steps) - steps[0] + draw(st.integers(0, 10**9))
    mat = hnp.arrays(np.float64, (n, j), elements=angle)
    return dict(
        joint_names=NAMES[:j],
        times_s=times_ns / 1e9,
        times_ns=times_ns,
        positions=draw(mat),
        velocities=draw(st.none() | mat),
        accelerations=draw(st.none() | mat),
        stamp_ns=draw(st.integers(0, MAX_STAMP_NS)),
    )


def _traj(**overrides):
    fields = dict(
        joint_names=["a", "b"],
        times_s=[0.0, 0.5, 1.25],
        positions=[[0.0, 0.1], [0.2, 0.3], [0.4, 0.5]],
        velocities=[[0.0, 0.0], [0.4, 0.4], [0.0, 0.0]],
        accelerations=None,
    )
    fields.update(overrides)
    return joint_trajectory_to_msg(**fields)


def test_to_msg_builds_the_expected_message():
    msg = joint_trajectory_to_msg(
        ["a", "b"], [0.0, 1.5], [[0.0, 0.1], [0.2, 0.3]], [[0.0, 0.0], [1.0, -1.0]], None, stamp_ns=2_000_000_007
    )
    assert msg == JointTrajectory(
        header=Header(stamp=Time(sec=2, nanosec=7), frame_id="world"),
        joint_names=["a", "b"],
        points=[
            JointTrajectoryPoint(positions=[0.0, 0.1], velocities=[0.0, 0.0],
                                 time_from_start=Duration(sec=0, nanosec=0)),
            JointTrajectoryPoint(
                positions=[0.2, 0.3], velocities=[1.0, -1.0], time_from_start=Duration(sec=1, nanosec=500_000_000)
            ),
        ],
    )


@given(trajectories())
def test_round_trip(t):
    msg = joint_trajectory_to_msg(
        t["joint_names"], t["times_s"], t["positions"], t["velocities"], t["accelerations"], t["stamp_ns"]
    )
    data = joint_trajectory_from_msg(msg)
    assert data == JointTrajectoryData(
        joint_names=tuple(t["joint_names"]),
        times_ns=np.asarray(t["times_ns"], dtype=np.int64),
        positions=t["positions"],
        velocities=t["velocities"],
        accelerations=t["accelerations"],
        stamp_ns=t["stamp_ns"],
        frame_id="world",
    )
    np.testing.assert_array_equal(data.times_s, t["times_s"])
    again = joint_trajectory_to_msg(
        data.joint_names, data.times_s, data.positions, data.velocities, data.accelerations, data.stamp_ns
    )
    assert again == msg
    assert deserialize_message(serialize_message(msg), JointTrajectory) == msg


def test_times_are_integer_nanoseconds():
    msg = _traj(times_s=[0.1, 0.3, 1e-9 * 1_234_567_891])
    assert [p.time_from_start for p in msg.points] == [
        Duration(sec=0, nanosec=100_000_000),
        Duration(sec=0, nanosec=300_000_000),
        Duration(sec=1, nanosec=234_567_891),
    ]


def test_reorder_to_expected_names():
    data = joint_trajectory_from_msg(_traj(), expected_names=["b", "a"])
    assert data.joint_names == ("b", "a")
    np.testing.assert_array_equal(data.positions, [[0.1, 0.0], [0.3, 0.2], [0.5, 0.4]])
    assert data.accelerations is None


def test_decoded_arrays_are_read_only():
    data = joint_trajectory_from_msg(_traj())
    for arr in (data.times_ns, data.positions, data.velocities):
        with pytest.raises(ValueError):
            arr[0] = 1


@pytest.mark.parametrize(
    "overrides, pattern",
    [
        (dict(times_s=[]), r"at least one point, got 0 times"),
        (dict(times_s=[0.0, 0.5, 0.5]), r"must increase strictly, got 500000000 ns then 500000000 ns at point 2"),
        (dict(times_s=[0.0, 0.6, 0.5]), r"must increase strictly, got 600000000 ns then 500000000 ns at point 2"),
        (dict(times_s=[0.0, 0.5, 0.5 + 1e-10]), r"must increase strictly"),
        (dict(times_s=[-0.1, 0.5, 1.0]), r"times_s must be in \[0, .*\] s, got \[-0\.1"),
        (dict(times_s=[0.0, 0.5, math.nan]), r"trajectory times_s must be finite, got nan at index \(2,\)"),
        (dict(times_s=[0.0, 0.5]), r"trajectory positions must have shape \(2, 2\), got shape \(3, 2\)"),
        (dict(positions=[[0.0, 0.1], [0.2, math.inf], [0.4, 0.5]]),
         r"positions must be finite, got inf at index \(1, 1\)"),
        (dict(velocities=[[0.0, 0.0], [math.nan, 0.4], [0.0, 0.0]]),
         r"velocities must be finite, got nan at index \(1, 0\)"),
        (dict(accelerations=[[0.0], [0.0], [0.0]]), r"accelerations must have shape \(3, 2\), got shape \(3, 1\)"),
        (dict(joint_names=["a", "a"]), r"joint names must be unique, got duplicate\(s\) \['a'\]"),
        (dict(joint_names=[]), r"must name at least one joint"),
        (dict(joint_names="ab"), r"must be a sequence of strings, not the string 'ab'"),
        (dict(joint_names=["a", ""]), r"must hold non-empty strings, got ''"),
    ],
)
def test_bad_trajectory_input_rejected(overrides, pattern):
    with pytest.raises(ValueError, match=pattern):
        _traj(**overrides)


def _mutated(mutate):
    msg = _traj()
    mutate(msg)
    return msg


def _set_time(i, sec, nanosec):
    def mutate(m):
        m.points[i].time_from_start = Duration(sec=sec, nanosec=nanosec)

    return mutate


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda m: setattr(m, "points", []), r"at least one point, got 0"),
        (lambda m: setattr(m.points[1], "positions", [0.2]), r"point 1 has 1 positions for 2 joints"),
        (lambda m: setattr(m.points[1], "velocities", []),
         r"velocities must be empty in every point or hold 2 .* \[0, 2\]"),
        (lambda m: setattr(m.points[2], "accelerations", [0.0, 0.0]), r"accelerations must be empty in every point"),
        (lambda m: setattr(m.points[0], "positions", [math.nan, 0.0]),
         r"positions must be finite, got nan at index \(0, 0\)"),
        (lambda m: setattr(m.points[2], "velocities", [0.0, -math.inf]), r"velocities must be finite, got -inf"),
        (_set_time(1, 0, 1_000_000_000), r"duration must have 0 <= nanosec < 1e9, got sec=0 nanosec=1000000000"),
        (lambda m: setattr(m, "joint_names", ["a", "a"]), r"unique, got duplicate\(s\) \['a'\]"),
    ],
)
@pytest.mark.parametrize("decode", DECODERS.values(), ids=DECODERS.keys())
def test_malformed_trajectory_rejected(mutate, pattern, decode):
    with pytest.raises(ValueError, match=pattern):
        decode(_mutated(mutate))


@pytest.mark.parametrize("mutate", [_set_time(2, 0, 500_000_000), _set_time(0, -1, 0)])
@pytest.mark.parametrize("decode", DECODERS.values(), ids=DECODERS.keys())
def test_decoder_only_decodes_times(mutate, decode):
    """Times out of order are the receiver's gate's business (snake_head_planner.motion.reference): the
    codec hands them over exactly as sent."""
    msg = _mutated(mutate)
    data = decode(msg)
    assert data.times_ns.tolist() == [p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec
                                      for p in msg.points]


@pytest.mark.parametrize("decode", DECODERS.values(), ids=DECODERS.keys())
def test_expected_names_mismatch_rejected(decode):
    with pytest.raises(ValueError, match=r"trajectory joint names do not match: unknown \['b'\], missing \['c'\]"):
        decode(_traj(), expected_names=["a", "c"])


def _outcome(decode):
    try:
        d = decode()
    except ValueError as exc:
        return "refused", str(exc)
    arrays = [None if a is None else a.tolist() for a in (d.positions, d.velocities, d.accelerations)]
    return d.joint_names, d.times_ns.tolist(), arrays, d.stamp_ns, d.frame_id


def test_the_bytes_decode_as_the_message_does():
    """2,000 seeded messages, alike points (a sender's trajectory) and points of random counts,
    names and frame ids of every length mod 8 (every CDR alignment), a few NaN: the decoder of the
    bytes gives rclpy's deserialization + joint_trajectory_from_msg's arrays or its refusal."""
    rng = np.random.default_rng(7)
    kinds = set()
    for _ in range(2000):
        j, n, alike = int(rng.integers(0, 5)), int(rng.integers(0, 7)), bool(rng.random() < 0.7)
        msg = JointTrajectory(joint_names=["j" * int(rng.integers(1, 9)) + str(i) for i in range(j)])
        msg.header = Header(frame_id="w" * int(rng.integers(0, 9)),
                            stamp=Time(sec=int(rng.integers(0, 5)), nanosec=int(rng.integers(0, 10**9))))
        fields = [j, *(int(rng.integers(0, 2)) * j for _ in range(3))]
        for _ in range(n):
            counts = fields if alike else [int(rng.integers(0, j + 2)) for _ in range(4)]
            pos, vel, acc, eff = (rng.normal(size=c).tolist() for c in counts)
            if rng.random() < 0.02:
                pos = [math.nan] * len(pos)
            msg.points.append(JointTrajectoryPoint(
                positions=pos, velocities=vel, accelerations=acc, effort=eff,
                time_from_start=Duration(sec=int(rng.integers(-2, 5)), nanosec=int(rng.integers(0, 10**9)))))
        data = serialize_message(msg)
        got = _outcome(lambda: joint_trajectory_from_cdr(data))
        assert got == _outcome(lambda: joint_trajectory_from_msg(deserialize_message(data, JointTrajectory)))
        kinds.add((got[0] == "refused", alike))
    assert kinds == {(True, True), (True, False), (False, True), (False, False)}


@pytest.mark.parametrize("effort", [False, True])
def test_a_senders_points_are_read_at_once_whatever_the_first_points_padding(effort):
    """A sender's trajectory (every point with the same fields; an empty effort leaves the first
    point padded unlike the rest) is read as (N, J) arrays, not point by point, for frame ids of
    every length mod 8 — and equal to rclpy's deserialization."""
    rng = np.random.default_rng(11)
    for frame in range(9):
        n, j = 501, 16
        q = rng.normal(size=(3, n, j))
        msg = joint_trajectory_to_msg([f"joint_{i + 1}" for i in range(j)], 0.05 * np.arange(1, n + 1), *q,
                                      stamp_ns=7, frame_id="w" * frame)
        if effort:
            for p in msg.points:
                p.effort = [0.5] * j
        data = serialize_message(msg)
        arrays = raw.trajectory_arrays(data)
        assert all(isinstance(a, np.ndarray) and a.shape == (n, j)
                   for a in (arrays.positions, arrays.velocities, arrays.accelerations)), frame
        assert _outcome(lambda: joint_trajectory_from_cdr(data)) == _outcome(
            lambda: joint_trajectory_from_msg(deserialize_message(data, JointTrajectory)))


def test_bytes_that_are_not_a_trajectory_are_refused_in_one_sentence():
    """Truncated and overwritten bytes of a trajectory: a ValueError or a trajectory, never
    another exception (an index past the end, a count larger than the message)."""
    data = serialize_message(_traj())
    rng = np.random.default_rng(3)
    outcomes = set()
    for _ in range(5000):
        bad = bytearray(data[: int(rng.integers(0, len(data) + 1))] if rng.random() < 0.5 else data)
        for _ in range(int(rng.integers(1, 4))):
            if bad:
                bad[int(rng.integers(0, len(bad)))] = int(rng.integers(0, 256))
        outcomes.add(_outcome(lambda: joint_trajectory_from_cdr(bytes(bad)))[0] == "refused")
    assert outcomes == {True, False}
    with pytest.raises(ValueError, match="not a CDR message"):
        joint_trajectory_from_cdr(b"\x07")


# ---- joint state ------------------------------------------------------------------------


def test_joint_state_to_msg_builds_the_expected_message():
    msg = joint_state_to_msg(["a", "b"], [0.1, 0.2], [0.0, 1.0], stamp_ns=5)
    assert msg == JointState(
        header=Header(stamp=Time(sec=0, nanosec=5), frame_id=""),
        name=["a", "b"],
        position=[0.1, 0.2],
        velocity=[0.0, 1.0],
        effort=[],
    )


@given(st.permutations(NAMES), hnp.arrays(np.float64, 16, elements=angle),
       st.none() | hnp.arrays(np.float64, 16, elements=angle))
def test_joint_state_any_order(order, positions, velocities):
    """Positions keyed by name come back in the expected order whatever the message order."""
    by_name = dict(zip(NAMES, positions))
    vel_by_name = None if velocities is None else dict(zip(NAMES, velocities))
    msg = joint_state_to_msg(
        order,
        [by_name[n] for n in order],
        None if vel_by_name is None else [vel_by_name[n] for n in order],
    )
    pos, vel = joint_state_from_msg(msg, expected_names=NAMES)
    np.testing.assert_array_equal(pos, positions)
    if velocities is None:
        assert vel is None
    else:
        np.testing.assert_array_equal(vel, velocities)
    assert deserialize_message(serialize_message(msg), JointState) == msg


def test_joint_state_without_expected_names_keeps_message_order():
    pos, vel = joint_state_from_msg(joint_state_to_msg(["b", "a"], [2.0, 1.0]))
    np.testing.assert_array_equal(pos, [2.0, 1.0])
    assert vel is None


def test_joint_state_efforts_only_length_checked():
    msg = joint_state_to_msg(["a", "b"], [0.0, 0.0], efforts=[1.0, 2.0])
    assert list(msg.effort) == [1.0, 2.0]
    joint_state_from_msg(msg)


@pytest.mark.parametrize(
    "msg, expected, pattern",
    [
        (JointState(name=["a", "x"], position=[0.0, 0.0]), ["a", "b"], r"unknown \['x'\], missing \['b'\]"),
        (JointState(name=["a"], position=[0.0]), ["a", "b"], r"unknown \[\], missing \['b'\]"),
        (JointState(name=["a", "b", "c"], position=[0.0] * 3), ["a", "b"], r"unknown \['c'\], missing \[\]"),
        (JointState(name=["a", "a"], position=[0.0, 0.0]), None, r"unique, got duplicate\(s\) \['a'\]"),
        (JointState(name=["a", "b"], position=[0.0]), ["a", "b"], r"has 2 names but 1 position values"),
        (JointState(name=["a", "b"], position=[]), ["a", "b"], r"has 2 names but 0 position values"),
        (JointState(name=["a", "b"], position=[0.0, 0.0], velocity=[0.0]), None, r"2 names but 1 velocity values"),
        (JointState(name=["a", "b"], position=[0.0, 0.0], effort=[0.0] * 3), None, r"2 names but 3 effort values"),
        (JointState(name=["a", "b"], position=[0.0, math.nan]), None,
         r"positions must be finite, got nan at index \(1,\)"),
        (JointState(name=["a", "b"], position=[0.0, 0.0], velocity=[math.inf, 0.0]), None,
         r"velocities must be finite, got inf"),
        (JointState(name=[], position=[]), None, r"must name at least one joint"),
    ],
)
def test_bad_joint_state_rejected(msg, expected, pattern):
    with pytest.raises(ValueError, match=pattern):
        joint_state_from_msg(msg, expected_names=expected)


@pytest.mark.parametrize(
    "args, pattern",
    [
        ((["a", "b"], [0.0]), r"joint state positions must have shape \(2,\), got shape \(1,\)"),
        ((["a", "b"], [0.0, math.nan]), r"joint state positions must be finite, got nan"),
        ((["a", "b"], [0.0, 0.0], [0.0]), r"joint state velocities must have shape \(2,\)"),
        ((["a", "a"], [0.0, 0.0]), r"unique, got duplicate\(s\) \['a'\]"),
    ],
)
def test_bad_joint_state_input_rejected(args, pattern):
    with pytest.raises(ValueError, match=pattern):
        joint_state_to_msg(*args)
