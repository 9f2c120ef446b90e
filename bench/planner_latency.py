"""Planner latency: goal published -> JointTrajectory received, over many goals.

Starts ``python -m snake_head_planner.node.planner_node`` on its own ROS domain, feeds it joint states
at 50 Hz as a robot would (a raised start, then each trajectory it sends, executed perfectly:
sampled as a joint trajectory controller does, ``snake_head_planner.motion.reference.TrajectoryReference``;
the node plans only from a fresh state), then publishes goals one after another, each as soon as the previous one was
answered, so that most start while the previous trajectory still runs (planned from the
spliced state). Prints p50/p95 of the latency (wall clock, goal published to trajectory
received, including DDS delivery both ways), of the node's own planning time and of the
trajectory durations. Target: p50 <= 200 ms without obstacles.

Each goal is sent ``--spacing`` s (default 0.6) after the previous trajectory arrived: the node
lets a motion run ``min_goal_hold`` (config/planner.yaml, 0.5 s) before a newer goal replaces
it, so a goal sent sooner waits for the hold, and that wait (~0.5 s) is not planning latency.
``--spacing 0`` measures it with the wait.

    python bench/planner_latency.py [--goals 50] [--seed 0] [--spacing 0.6] [-p NAME:=VALUE ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from snake_head_msgs_py import qos, topics
from snake_head_msgs_py.goal import goal_to_msg
from snake_head_msgs_py.joint_state import joint_state_to_msg
from snake_head_msgs_py.joint_trajectory import joint_trajectory_from_msg
from snake_head_msgs_py.plan_status import plan_status_from_msg
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.plan import plan_head_pose
from snake_head_planner.motion.reference import JointReference, TrajectoryReference

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
import ros_env  # noqa: E402  (the tests' child-node helpers)
from ros_env import stop_process  # noqa: E402

START_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])  # a raised, valid start configuration
GOALS = [  # valid head goals above the base (world frame, m; tangents unnormalised)
    ([-0.35, 0.15, 0.55], [0.0, 1.0, 1.0]),
    ([-0.05, 0.1, 0.25], [1.0, 1.0, 0.0]),
    ([-0.1, -0.1, 0.55], [0.0, 0.0, 1.0]),
    ([-0.15, 0.2, 0.25], [0.0, 1.0, 0.0]),
    ([-0.3, 0.2, 0.55], [0.0, 1.0, 1.0]),
    ([-0.1, 0.15, 0.45], [0.5, 0.5, 0.3]),
    ([0.0, 0.2, 0.25], [1.0, 1.0, 0.0]),
    ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0]),
]
JITTER = 0.01  # m, uniform noise on the goal points so that no two goals are the same
TIMEOUT = 20.0  # s, per goal and for discovery


def _percentiles(values) -> dict:
    arr = np.asarray(values, dtype=float)
    if arr.size == 0:
        return {"n": 0}
    return {"n": int(arr.size), "p50": float(np.percentile(arr, 50)), "p95": float(np.percentile(arr, 95)),
            "min": float(arr.min()), "max": float(arr.max())}


def run(n_goals: int, seed: int, node_params: list[str], spacing: float = 0.6) -> dict:
    robot = load_robot()
    start = plan_head_pose(robot, *START_GOAL)
    domain = 200 + os.getpid() % 30
    log_dir = tempfile.mkdtemp(prefix="planner_latency_")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=log_dir, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ["ROS_LOG_DIR"] = log_dir
    ros_args = ["--ros-args", *(arg for p in node_params for arg in ("-p", p))] if node_params else []
    child = subprocess.Popen([sys.executable, "-m", "snake_head_planner.node.planner_node", *ros_args], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain)
    node = rclpy.create_node("planner_latency", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received: list[tuple[float, JointTrajectory]] = []
    statuses: dict[str, object] = {}
    goal_pub = node.create_publisher(PoseStamped, topics.GOAL, qos.GOAL_QOS)
    joint_pub = node.create_publisher(JointState, topics.JOINT_STATES, qos.JOINT_STATES_QOS)
    zero = np.zeros(robot.n_joints)
    robot_state = {"hold": JointReference(start.q.copy(), zero, zero), "follow": None}

    def now() -> float:
        return time.time_ns() * 1e-9

    def on_trajectory(msg: JointTrajectory) -> None:
        received.append((time.perf_counter(), msg))
        decoded = joint_trajectory_from_msg(msg, robot.joint_names)
        origin = decoded.stamp_ns * 1e-9 if decoded.stamp_ns else now()
        current = robot_state["follow"].sample(now()) if robot_state["follow"] else robot_state["hold"]
        robot_state["follow"] = TrajectoryReference(now(), origin, current, list(range(robot.n_joints)),
                                                    decoded.times_s, decoded.positions, decoded.velocities,
                                                    decoded.accelerations)

    def publish_state() -> None:  # the robot: holds, or executes the last trajectory perfectly
        ref = robot_state["follow"].sample(now()) if robot_state["follow"] else robot_state["hold"]
        joint_pub.publish(joint_state_to_msg(robot.joint_names, ref.positions, ref.velocities, None, time.time_ns()))

    traj_sub = node.create_subscription(JointTrajectory, topics.JOINT_TRAJECTORY, on_trajectory,
                                        qos.JOINT_TRAJECTORY_QOS)
    node.create_timer(0.02, publish_state)
    node.create_subscription(DiagnosticStatus, topics.PLAN_STATUS,
                             lambda m: statuses.setdefault(m.hardware_id, plan_status_from_msg(m)), qos.PLAN_STATUS_QOS)

    def spin_until(done, timeout=TIMEOUT) -> bool:
        return ros_env.spin_until(executor, done, timeout, step=0.005)

    rng = np.random.default_rng(seed)
    rows = []
    try:
        if not spin_until(lambda: goal_pub.get_subscription_count() and joint_pub.get_subscription_count()
                          and traj_sub.get_publisher_count()):
            raise RuntimeError("the planner node did not show up")
        spin_until(lambda: False, 0.5)  # the node has fresh joint states before the first goal
        stamp = time.time_ns()
        for i in range(n_goals):
            position, tangent = GOALS[i % len(GOALS)]
            position = np.asarray(position) + rng.uniform(-JITTER, JITTER, 3)
            stamp += 1_000_000
            goal_id, count = str(stamp), len(received)
            sent = time.perf_counter()
            goal_pub.publish(goal_to_msg(position, tangent, stamp))
            if not spin_until(lambda: goal_id in statuses):
                raise RuntimeError(f"no status for goal {i}")
            status = statuses[goal_id]
            planned = status.values.get("outcome") == "planned"
            if planned and not spin_until(lambda: len(received) > count):
                raise RuntimeError(f"goal {i} planned but no trajectory arrived")
            row = {"goal": i, "outcome": status.values.get("outcome"), "reason": status.message,
                   "planning_ms": status.values.get("planning_ms")}
            if planned:
                arrived, msg = received[-1]
                row["latency_ms"] = (arrived - sent) * 1e3
                row["duration_s"] = float(joint_trajectory_from_msg(msg).times_s[-1])
            rows.append(row)
            if planned:
                spin_until(lambda: time.perf_counter() - received[-1][0] >= spacing, spacing + 1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop_process(child)
    ok = [r for r in rows if "latency_ms" in r]
    return {
        "goals": n_goals,
        "planned": len(ok),
        "refused": [r["reason"] for r in rows if "latency_ms" not in r],
        "latency_ms": _percentiles([r["latency_ms"] for r in ok]),
        "planning_ms": _percentiles([r["planning_ms"] for r in ok]),
        "duration_s": _percentiles([r["duration_s"] for r in ok]),
        "node_params": node_params,
        "spacing_s": spacing,
        "target_p50_ms": 200.0,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--spacing", type=float, default=0.6,
                        help="s between a trajectory's arrival and the next goal (default %(default)s)")
    parser.add_argument("-p", dest="params", action="append", default=[], metavar="NAME:=VALUE",
                        help="planner node parameter, e.g. -p method:=curvature_torsion (repeatable)")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    args = parser.parse_args()
    summary = run(args.goals, args.seed, args.params, args.spacing)
    if args.json:
        print(json.dumps(summary))
    else:
        lat, plan, dur = summary["latency_ms"], summary["planning_ms"], summary["duration_s"]
        print(f"goals planned: {summary['planned']} / {summary['goals']}")
        for reason in summary["refused"]:
            print(f"  refused: {reason}")
        if lat["n"]:
            print(f"latency goal -> trajectory: p50 {lat['p50']:.1f} ms  p95 {lat['p95']:.1f} ms  "
                  f"(max {lat['max']:.1f} ms; target p50 <= {summary['target_p50_ms']:.0f} ms)")
            print(f"planning time in the node:  p50 {plan['p50']:.1f} ms  p95 {plan['p95']:.1f} ms")
            print(f"trajectory duration:        p50 {dur['p50']:.2f} s  p95 {dur['p95']:.2f} s  "
                  f"(min {dur['min']:.2f} s, max {dur['max']:.2f} s)")
    return 0 if summary["planned"] and summary["latency_ms"]["p50"] <= summary["target_p50_ms"] else 1


if __name__ == "__main__":
    sys.exit(main())
