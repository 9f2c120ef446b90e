"""``snake-head goal``: publish one head goal to a running planner and print its plan status.

Exit status 0 when the planner planned the goal and published its trajectory, 1 otherwise
(refused, superseded, or no answer within ``--timeout``), with a one-line reason on stderr.
The goal's id is its header stamp (wall-clock ns), which the planner echoes in the status.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from .cli import CommandError

_DEFAULT_TIMEOUT = 30.0  # s: discovery, planning and the status together


def add_goal_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("goal", help="publish a goal to a running planner and wait for its plan status",
                       description="Publish one head goal (world frame) to a running planner node and print "
                                   "the plan status it answers with.")
    p.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="head tip goal, m")
    p.add_argument("--tangent", nargs=3, type=float, required=True, metavar=("TX", "TY", "TZ"),
                   help="desired end tangent r_a (any non-zero length)")
    p.add_argument("--timeout", type=float, default=_DEFAULT_TIMEOUT,
                   help=f"seconds to wait for the planner and its status (default {_DEFAULT_TIMEOUT:g})")
    p.add_argument("--goal-topic", default=None, help="goal topic (default /snake_head/goal)")
    p.add_argument("--status-topic", default=None, help="plan status topic (default /snake_head/plan_status)")
    p.set_defaults(func=run_goal)


def run_goal(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.timeout) and args.timeout > 0.0):
        raise CommandError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    # ROS imports are lazy: the other snake-head commands must start without them.
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from snake_head_msgs_py import qos, topics
    from snake_head_msgs_py.goal import goal_id_from_msg, goal_to_msg
    from snake_head_msgs_py.plan_status import ERROR, plan_status_from_msg

    try:
        msg = goal_to_msg(args.position, args.tangent, time.time_ns())
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    goal_id = goal_id_from_msg(msg)
    goal_topic = args.goal_topic or topics.GOAL
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("snake_head_goal", context=context)
    try:
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        publisher = node.create_publisher(PoseStamped, goal_topic, qos.GOAL_QOS)
        statuses: list = []
        subscription = node.create_subscription(DiagnosticStatus, args.status_topic or topics.PLAN_STATUS,
                                                statuses.append, qos.PLAN_STATUS_QOS)
        deadline = time.monotonic() + args.timeout

        def spin_until(done) -> bool:
            while not done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            return done()

        if not spin_until(lambda: publisher.get_subscription_count() > 0 and subscription.get_publisher_count() > 0):
            raise CommandError(f"no planner listening on {goal_topic} after {args.timeout:g} s")
        publisher.publish(msg)
        if not spin_until(lambda: any(s.hardware_id == goal_id for s in statuses)):
            raise CommandError(f"no plan status for goal {goal_id} within {args.timeout:g} s")
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    status = plan_status_from_msg(next(s for s in statuses if s.hardware_id == goal_id))
    print(f"{status.level}: {status.message}  (goal {goal_id})")
    for key, value in status.values.items():
        print(f"  {key}: {value:.6g}" if isinstance(value, float) else f"  {key}: {value}")
    if status.level == ERROR or status.values.get("outcome") != "planned":
        print(f"snake-head goal: {status.message}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``goal`` on its own (``python -m snake_head_planner.goal_command ...``)."""
    parser = argparse.ArgumentParser(prog="snake-head")
    add_goal_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["goal", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except CommandError as exc:
        print(f"snake-head goal: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
