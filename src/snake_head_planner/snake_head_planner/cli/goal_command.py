"""``snake-head goal``: publish one head goal to a running planner and print its plan statuses.

A planned goal's later statuses say what the robot did with the motion (accepted, executed,
aborted, refused by the robot and replanned). ``--wait`` names the answer to wait for:
``planned`` (the planner published a trajectory), ``accepted`` (the default: the robot took it)
or ``executed`` (the robot reached its end). Exit status 0 when that answer came, 1 otherwise
(refused by the planner or the robot, superseded, aborted, or nothing within ``--timeout``),
with a one-line reason on stderr. The goal's id is its header stamp (wall-clock ns), which the
planner echoes in the status.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from snake_head_planner.cli.plan_command import CommandError

_DEFAULT_TIMEOUT = 30.0  # s: discovery, planning and the status together
_WAITS = ("planned", "accepted", "executed")
# outcomes that end the wait: the goal will not get further (a refused_by_robot is replanned)
_FINAL = ("refused", "superseded", "stopped", "aborted")


def add_goal_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("goal", help="publish a goal to a running planner and wait for its plan status",
                       description="Publish one head goal (world frame) to a running planner node and print "
                                   "the plan status it answers with.")
    p.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="head tip goal, m")
    p.add_argument("--tangent", nargs=3, type=float, required=True, metavar=("TX", "TY", "TZ"),
                   help="desired end tangent r_a (any non-zero length)")
    p.add_argument("--timeout", type=float, default=_DEFAULT_TIMEOUT,
                   help=f"seconds to wait for the planner and the answer (default {_DEFAULT_TIMEOUT:g})")
    p.add_argument("--wait", choices=_WAITS, default="accepted",
                   help="the answer to wait for: planned, accepted by the robot (default) or executed")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="the planner's namespace, e.g. /robot1 (default /); relative topic names resolve in it")
    p.add_argument("--goal-topic", default=None, help="goal topic (default snake_head/goal)")
    p.add_argument("--status-topic", default=None, help="plan status topic (default snake_head/plan_status)")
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
        namespace = topics.namespace(args.namespace)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    goal_id = goal_id_from_msg(msg)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("snake_head_goal", namespace=namespace, context=context)
    try:
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        publisher = node.create_publisher(PoseStamped, args.goal_topic or topics.relative(topics.GOAL), qos.GOAL_QOS)
        goal_topic = publisher.topic_name  # resolved: /robot1/snake_head/goal
        statuses: list = []
        status_topic = args.status_topic or topics.relative(topics.PLAN_STATUS)
        subscription = node.create_subscription(DiagnosticStatus, status_topic, statuses.append, qos.PLAN_STATUS_QOS)
        deadline = time.monotonic() + args.timeout

        def spin_until(done) -> bool:
            while not done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            return done()

        if not spin_until(lambda: publisher.get_subscription_count() > 0 and subscription.get_publisher_count() > 0):
            raise CommandError(f"no planner listening on {goal_topic} after {args.timeout:g} s")
        publisher.publish(msg)
        mine = lambda: [plan_status_from_msg(s) for s in statuses if s.hardware_id == goal_id]  # noqa: E731
        wanted = _WAITS[_WAITS.index(args.wait):]
        done = lambda: any(s.values.get("outcome") in wanted + _FINAL for s in mine())  # noqa: E731
        if args.wait == "planned":
            done = lambda: bool(mine())  # noqa: E731
        arrived = spin_until(done)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    answers = mine()
    if not answers:
        raise CommandError(f"no plan status for goal {goal_id} within {args.timeout:g} s")
    first = answers[0]
    print(f"{first.level}: {first.message}  (goal {goal_id})")
    for key, value in first.values.items():
        print(f"  {key}: {value:.6g}" if isinstance(value, float) else f"  {key}: {value}")
    for later in answers[1:]:
        print(f"{later.level}: {later.message}")
    last = answers[-1]
    outcome = last.values.get("outcome")
    if first.level == ERROR or first.values.get("outcome") != "planned":
        print(f"snake-head goal: {first.message}", file=sys.stderr)
        return 1
    if outcome in _FINAL:
        print(f"snake-head goal: {last.message}", file=sys.stderr)
        return 1
    if not arrived:
        print(f"snake-head goal: planned, but the robot said nothing more than {outcome!r} within "
              f"{args.timeout:g} s (waiting for {args.wait!r})", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``goal`` on its own (``python -m snake_head_planner.cli.goal_command ...``)."""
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
