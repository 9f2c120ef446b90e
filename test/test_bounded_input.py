"""Bad input costs the robot nothing: caps read from the serialized message before any decoding
(snake_head_msgs_py.raw), one throttle for refusals by (stream, reason code)
(snake_head_planner.node.throttle), and, over DDS, the sim and planner as processes under each flood:
the one line expected, the node still up and the sim still stepping on time.

Before these, a 100,000-point trajectory stalled the sim 23.8 s (5.6 GB), 100,000 far spheres
13 s, and 1,000 NaN joint states with a rotating bad index gave 1,000 ERROR lines and statuses.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from snake_head_msgs_py import joint_trajectory_to_msg, qos, topics
from snake_head_msgs_py.execution_event import execution_event_from_msg, is_execution_event
from snake_head_msgs_py.obstacles import Sphere, spheres_to_marker_array
from snake_head_msgs_py.raw import marker_array_fault, marker_count, trajectory_fault, trajectory_size
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.node.throttle import RefusalThrottle, suppressed_note

NAMES = [f"joint_{i}" for i in range(1, 17)]


def _trajectory_bytes(n: int, joints: int = 16, stamp_ns: int = 0) -> bytes:
    t = 0.05 * np.arange(1, n + 1)
    q = np.zeros((n, joints))
    names = NAMES[:joints] if joints <= 16 else [f"j{i}" for i in range(joints)]
    return serialize_message(joint_trajectory_to_msg(names, t, q, q, q, stamp_ns, "world"))


def _spheres(n: int, far: float = 30.0) -> MarkerArray:
    rng = np.random.default_rng(0)
    centres = rng.uniform(-far, far, (n, 3))
    centres[:, 2] = np.abs(centres[:, 2]) + far  # above and around, out of the robot's reach
    return spheres_to_marker_array([Sphere(i, c, 0.05) for i, c in enumerate(centres)], replace_all=True)


# ---- caps on the serialized message ----------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 7, 12_000])
def test_trajectory_counts_are_read_from_the_bytes(n):
    size = trajectory_size(_trajectory_bytes(n, stamp_ns=1_234_567_891), 16)
    assert (size.joints, size.points, size.stamp_ns) == (16, n, 1_234_567_891)
    assert trajectory_fault(_trajectory_bytes(n), 12_000, 16) == ""


def test_trajectories_over_the_caps_are_refused_before_decoding():
    over = _trajectory_bytes(12_001)
    assert "12001 points, more than max_trajectory_points = 12000" in trajectory_fault(over, 12_000, 16)
    assert "names 17 joints, the robot has 16" in trajectory_fault(_trajectory_bytes(2, joints=17), 12_000, 16)
    assert "not a CDR message" in trajectory_fault(b"\x07\x07", 12_000, 16)
    assert "truncated" in trajectory_fault(over[:30], 12_000, 16) or "past the end" in trajectory_fault(
        over[:30], 12_000, 16)
    # within the counts, but each point carrying far more values than 16 joints have
    fat = serialize_message(joint_trajectory_to_msg(NAMES, [1.0], np.zeros((1, 16))))
    assert trajectory_fault(fat, 1, 16) == ""
    big = joint_trajectory_to_msg(NAMES, [1.0], np.zeros((1, 16)))
    big.points[0].effort = [0.0] * 200_000
    assert "bytes exceeds" in trajectory_fault(serialize_message(big), 1, 16)


def test_marker_arrays_over_the_cap_are_refused_before_decoding():
    assert marker_count(serialize_message(_spheres(300))) == 301
    assert marker_array_fault(serialize_message(_spheres(256)), 256) == ""
    assert "1001 obstacle markers exceed the 513" in marker_array_fault(serialize_message(_spheres(1000)), 256)


def test_checking_100000_points_costs_no_decoding():
    data = _trajectory_bytes(100_000)
    start = time.perf_counter()
    fault = trajectory_fault(data, 12_000, 16)
    assert "100000 points" in fault
    assert time.perf_counter() - start < 0.05  # a few integer reads (decoding them took 2.2 s)


# ---- one throttle by stream and reason ------------------------------------------------------------
def test_a_flood_with_changing_text_is_throttled_by_stream_and_code():
    """1,000 refusals in 2 s: 3 reported (t = 0, 1, 2 s), every other one counted in the next."""
    throttle = RefusalThrottle(1.0)
    reported = [(i, n) for i in range(1000) if (n := throttle.offer("joint states", ReasonCode.BAD_INPUT,
                                                                   i * 0.002)) is not None]
    reported += [(1000, throttle.offer("joint states", ReasonCode.BAD_INPUT, 2.0))]
    assert [i for i, _ in reported] == [0, 500, 1000]
    assert sum(n for _, n in reported) + len(reported) == 1001
    assert throttle.offer("base pose", ReasonCode.BAD_INPUT, 2.0) == 0  # another stream: its own key
    assert throttle.offer("joint states", ReasonCode.TIMING, 2.0) == 0  # another reason: its own key
    assert suppressed_note(12) == " (12 more like this suppressed)" and suppressed_note(0) == ""


# ---- over DDS: the nodes under each flood ---------------------------------------------------------
@pytest.fixture(scope="module")
def running(tmp_path_factory):
    from ros_env import isolated_domain
    from ros_system import Graph, System

    tmp = tmp_path_factory.mktemp("bounded")
    with isolated_domain(tmp / "ros_log") as (domain, env):
        graph = Graph(domain)
        system = System(env, tmp, graph)
        graph.sim_events = []
        graph.node.create_subscription(DiagnosticStatus, topics.SIM_STATUS, lambda m: graph.sim_events.append(
            execution_event_from_msg(m)) if is_execution_event(m) else None, qos.SIM_STATUS_QOS)
        try:
            system.start_sim()
            system.start_planner()
            yield system
        finally:
            system.close()
            graph.close()


GAP_S = 2.0  # s, largest wall gap between joint states allowed during a flood (a busy 2-core VM;
# the floods stalled the sim 13-24 s)


@pytest.mark.ros
def test_a_100000_point_trajectory_is_refused_unread_and_the_sim_steps_on(running):
    from ros_system import rss_mb

    g = running.graph
    msg = joint_trajectory_to_msg(NAMES, 0.05 * np.arange(1, 100_001), np.zeros((100_000, 16)), stamp_ns=77_000_000)
    rss0, lines0, start = rss_mb(running.sim.pid), len(running.sim_log().splitlines()), time.time_ns()
    n0 = len(g.sim_events)
    g.trajectory_pub.publish(msg)
    assert g.spin_until(lambda: any(e.trajectory_stamp_ns == 77_000_000 for e in g.sim_events[n0:]), 60.0)
    g.spin_for(2.0)
    event = next(e for e in g.sim_events[n0:] if e.trajectory_stamp_ns == 77_000_000)
    assert event.event == "refused" and "max_trajectory_points = 12000" in event.message
    assert g.largest_gap(start) < GAP_S
    assert rss_mb(running.sim.pid) - rss0 < 300.0  # the serialized 40 MB pass through; 5.6 GB before
    new = running.sim_log().splitlines()[lines0:]
    assert len([line for line in new if "max_trajectory_points" in line]) == 1
    assert not [line for line in new if "Traceback" in line]
    assert running.sim.poll() is None


@pytest.mark.ros
def test_100000_far_spheres_are_refused_unread_by_the_sim_and_the_planner(running):
    g = running.graph
    pub = g.node.create_publisher(MarkerArray, topics.OBSTACLES, qos.OBSTACLES_QOS)
    assert g.spin_until(lambda: pub.get_subscription_count() >= 2, 30.0)
    lines0, statuses0, start = len(running.sim_log().splitlines()), len(g.statuses), time.time_ns()
    pub.publish(_spheres(100_000))
    assert g.spin_until(lambda: any("obstacle markers exceed" in s.message for s in g.statuses[statuses0:]), 60.0)
    g.spin_for(2.0)
    assert g.largest_gap(start) < GAP_S
    sim_lines = [line for line in running.sim_log().splitlines()[lines0:] if "obstacle markers exceed" in line]
    assert len(sim_lines) == 1 and "ignored obstacle markers" in sim_lines[0]
    refused = [s for s in g.statuses[statuses0:] if "obstacle markers exceed" in s.message]
    assert len(refused) == 1 and refused[0].values["reason_code"] == "bad_input"
    assert running.sim.poll() is None and running.planner.poll() is None
    g.node.destroy_publisher(pub)


@pytest.mark.ros
def test_1000_nan_joint_states_give_a_few_lines_counting_the_rest(running):
    """A rotating bad index changes the text of every refusal; the throttle is by (stream, code)."""
    from ros_system import FLOOD_FRAME

    g = running.graph
    pub = g.node.create_publisher(JointState, topics.JOINT_STATES, qos.JOINT_STATES_QOS)
    assert g.spin_until(lambda: pub.get_subscription_count() >= 2, 30.0)
    statuses0, log0 = len(g.statuses), len(running.planner_log().splitlines())
    start = time.monotonic()
    for i in range(1000):
        q = [0.0] * 16
        q[i % 16] = float("nan")
        pub.publish(JointState(header=Header(frame_id=FLOOD_FRAME), name=NAMES, position=q))
        g.executor.spin_once(timeout_sec=0)
    g.spin_for(3.0)
    elapsed = time.monotonic() - start
    refusals = [s for s in g.statuses[statuses0:] if s.message.startswith("joint states refused")]
    lines = [line for line in running.planner_log().splitlines()[log0:] if "joint states refused" in line]
    assert 1 <= len(refusals) <= elapsed + 2 and len(lines) == len(refusals)
    # the ones left out are counted in the next line: none vanish (the last second's may still wait)
    counted = len(refusals) + sum(int(float(s.values.get("suppressed", 0))) for s in refusals)
    assert counted <= 1000 and (len(refusals) == 1 or "more like this suppressed" in refusals[-1].message)
    assert running.planner.poll() is None and running.sim.poll() is None
    g.node.destroy_publisher(pub)


def test_due_says_whether_the_next_refusal_would_be_reported():
    throttle = RefusalThrottle(1.0)
    assert throttle.due("obstacle set", ReasonCode.OK, 0.0)
    throttle.offer("obstacle set", ReasonCode.OK, 0.0)
    assert not throttle.due("obstacle set", ReasonCode.OK, 0.5) and throttle.due("obstacle set", ReasonCode.OK, 1.0)
    assert throttle.offer("obstacle set", ReasonCode.OK, 0.5) is None  # counted, not reported
    assert throttle.suppressed("obstacle set", ReasonCode.OK) == 1 and throttle.offer("obstacle set", "", 1.2) == 1
