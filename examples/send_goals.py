#!/usr/bin/env python3
"""Drive a running snake_head suite from Python: send head goals one after the other.

Copy this file and edit GOALS. For each goal it publishes a ``geometry_msgs/PoseStamped`` built
with ``snake_head_msgs_py.goal_to_msg`` (head tip position in metres, end tangent, frame
``world``) and follows the planner's statuses for that goal (``hardware_id`` = the goal's stamp):
the first says planned or refused; for a planned goal the later ones say what the robot did
(accepted, executed, or refused by the robot and replanned). It waits, in sim time, until
``/joint_states`` pass the end of the trajectory the robot accepted, and prints one line per goal.
A slow sim just takes longer: ``--timeout`` only caps a wait whose sim clock has stopped.
Exit status 0 when every goal was planned, accepted and tracked.

    python examples/send_goals.py            # with sim_node and planner_node running
    python examples/send_goals.py --goal -0.1 0.1 0.45 0 1 1 --goal -0.15 0.1 0.42 0 1 1
    python examples/send_goals.py --namespace /robot1   # the suite started with -r __ns:=/robot1
"""

import argparse
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from snake_head_msgs_py import (
    goal_id_from_msg,
    goal_to_msg,
    joint_trajectory_from_msg,
    ns_from_time,
    plan_status_from_msg,
    qos,
    topics,
)

# (position x, y, z in m; end tangent) in the world frame. From the rest pose the first goal must
# bring the head over the base (README).
SETTLE_NS = 500_000_000  # sim ns after a trajectory's end: the joints settle before the next goal

GOALS = [
    ((-0.1, 0.1, 0.45), (0.0, 1.0, 1.0)),
    ((-0.15, 0.1, 0.42), (0.0, 1.0, 1.0)),
]


NO_STATE_RETRIES = 10  # goals re-sent 0.5 s apart while the planner has no joint state yet


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timeout", type=float, default=90.0,
                        help="wall seconds a wait may see no progress: no status, or a stopped sim clock "
                             "(default %(default)s)")
    parser.add_argument("--goal", type=float, nargs=6, action="append", metavar=("X", "Y", "Z", "TX", "TY", "TZ"),
                        help="a goal instead of GOALS (repeat for several)")
    parser.add_argument("--namespace", default="/", help="the suite's namespace, e.g. /robot1 (default /)")
    args = parser.parse_args()
    goals = [(tuple(g[:3]), tuple(g[3:])) for g in args.goal] if args.goal else GOALS
    try:
        namespace = topics.namespace(args.namespace)
    except ValueError as exc:
        parser.error(str(exc))
    rclpy.init()
    # the names below are relative: they resolve in this node's namespace, as the suite's do
    node = rclpy.create_node("send_goals", namespace=namespace)
    statuses, trajectories, clock = {}, [], {"ns": -1, "q": None, "wall": time.monotonic()}

    def on_status(msg):
        status = plan_status_from_msg(msg)
        statuses.setdefault(status.goal_id, []).append(status)

    def on_joints(msg):
        clock["ns"], clock["q"] = ns_from_time(msg.header.stamp), np.array(msg.position)
        clock["wall"] = time.monotonic()

    name = topics.relative
    node.create_subscription(DiagnosticStatus, name(topics.PLAN_STATUS), on_status, qos.PLAN_STATUS_QOS)
    node.create_subscription(JointTrajectory, name(topics.JOINT_TRAJECTORY),
                             lambda m: trajectories.append(joint_trajectory_from_msg(m)), qos.JOINT_TRAJECTORY_QOS)
    node.create_subscription(JointState, name(topics.JOINT_STATES), on_joints, qos.JOINT_STATES_QOS)
    publisher = node.create_publisher(PoseStamped, name(topics.GOAL), qos.GOAL_QOS)

    def spin_until(done, timeout):
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        return done()

    def outcome_of(goal_id, outcomes):
        """The goal's first status whose outcome is one of ``outcomes``, waited for."""
        find = lambda: next((s for s in statuses.get(goal_id, []) if s.values.get("outcome") in outcomes), None)  # noqa: E731
        spin_until(lambda: find() is not None, args.timeout)
        return find()

    def track(end_ns):
        """Wait until the sim's joint states pass ``end_ns`` (sim time): "" or why not."""
        t0, sim0 = time.monotonic(), clock["ns"]
        while clock["ns"] < end_ns:
            if time.monotonic() - clock["wall"] > args.timeout:
                rtf = (clock["ns"] - sim0) * 1e-9 / max(time.monotonic() - t0, 1e-9)
                return f"the sim clock stopped at {clock['ns'] * 1e-9:.2f} s (it ran at real-time factor {rtf:.2f})"
            rclpy.spin_once(node, timeout_sec=0.05)
        return ""

    failures = 0
    try:
        if not spin_until(lambda: publisher.get_subscription_count() > 0 and clock["ns"] >= 0, args.timeout):
            print("no planner listening on the goal topic, or no joint states", file=sys.stderr)
            return 1
        for position, tangent in goals:
            for _attempt in range(NO_STATE_RETRIES):
                msg = goal_to_msg(position, tangent, time.time_ns())
                goal_id = goal_id_from_msg(msg)
                publisher.publish(msg)
                if not spin_until(lambda: goal_id in statuses, args.timeout):
                    print(f"goal {position}: no plan status", file=sys.stderr)
                    return 1
                status = statuses[goal_id][0]
                # right after start-up the planner may not have the robot's joint state yet
                if status.values.get("reason_code") != "no_state":
                    break
                spin_until(lambda: False, 0.5)
            line = f"goal {position} tangent {tangent}: {status.level} {status.message}"
            answer = outcome_of(goal_id, ("accepted", "refused")) if status.values.get("outcome") == "planned" else None
            if answer is not None and answer.values.get("outcome") == "accepted":
                stamp_ns = round(answer.values["trajectory_stamp_s"] * 1e9)
                sent = lambda: next((t for t in trajectories if abs(t.stamp_ns - stamp_ns) < 1000), None)  # noqa: E731
                spin_until(lambda: sent() is not None, args.timeout)
                trajectory = sent()
                if trajectory is None:
                    print(f"{line}; the accepted trajectory never arrived here", flush=True)
                    failures += 1
                    continue
                why = track(trajectory.stamp_ns + int(trajectory.times_ns[-1]) + SETTLE_NS)
                error = np.degrees(np.abs(clock["q"] - trajectory.positions[-1]).max())
                line += f"; {'NOT tracked: ' + why if why else 'tracked'} in {trajectory.times_s[-1]:.2f} s, " \
                        f"largest joint error {error:.2f} deg"
                failures += bool(why)
            else:
                if answer is not None:
                    line += f"; {answer.message}"
                failures += 1
            print(line, flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
