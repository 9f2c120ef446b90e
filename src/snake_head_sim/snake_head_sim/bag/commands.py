"""``snake-head record / replay / bag-info`` and the ``recorder_node`` executable.

``record`` and ``recorder_node`` share :func:`record_until_stopped`: rclpy is started without
its own signal handlers and SIGINT / SIGTERM only set a flag, so the loop ends between two
callbacks and :meth:`~.recorder.Recorder.finish` drains every queue and closes the bag while
the context is still valid. The output directory is checked (empty, writable) before anything
subscribes.

``replay`` waits for the replayed topics' subscribers to match, plays the bag through
:func:`~.replay.play` with :class:`~.replay.Acknowledgements` holding back what could overwrite an
unacknowledged message, waits for the last acknowledgements, and exits 1 with one line when
some did not come (a matched reliable subscriber missed messages: a script should know).
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import signal
import sys
import threading
import time

from snake_head_msgs_py import qos as _qos, topics as _topics
from snake_head_planner.cli.plan_command import CommandError
from snake_head_planner.model.param_spec import ParamSpec, cli_help, params_yaml
from snake_head_planner.model.reasons import in_words

from .fastdds import profile_in_environment
from .reader import READ_ERRORS, format_info, open_bag
from .writer import COMPRESSIONS, BagWriter

NODE_NAME = "recorder_node"
PROGRESS_PERIOD_S = 10.0  # s between "recorded N messages" lines
# messages a subscription may queue: the recorder's readers may hold this many samples, so that
# queue_depth, not Fast DDS's 5,000-sample default limit, decides (the profile is read before the
# parameters are, and a limit costs nothing until the samples are there); 100,000 is 1,000 s of
# the 100 Hz joint states, ~40 MB of them held for one slow disk
MAX_QUEUE_DEPTH = 100_000
FILE_NAME = "recorder.yaml"
_HEADER = """\
Parameters of the recorder node (ros2 run snake_head_sim recorder_node --ros-args --params-file
config/recorder.yaml -p output:=DIR): the same settings as `snake-head record`.
Generated from snake_head_sim/bag/commands.py: ./dev run snake-head parameters recorder_node
"""
# relative: a recorder started in /robot1 records /robot1/joint_states, ... (and /clock)
_SUITE_TOPICS = tuple(_topics.relative(t) for t in (
    _topics.GOAL, _topics.JOINT_TRAJECTORY, _topics.PLAN_STATUS, _topics.BACKBONE, _topics.PLAN_MARKERS,
    _topics.JOINT_STATES, _topics.STABILITY, _topics.ZMP, _topics.SUPPORT_POLYGON, _topics.MIN_OBSTACLE_DISTANCE,
    _topics.OBSTACLES, _topics.CLOCK, _topics.ROBOT_MARKERS))
PARAMETERS = (
    ParamSpec("output", "", 'bag directory (created; must be empty); "" = rosbag2_YYYY_MM_DD-HH_MM_SS'),
    ParamSpec("topics", _SUITE_TOPICS, "topics to record; relative names resolve in the node's namespace, the bag "
              "holds the resolved ones"),
    ParamSpec("all", False, "record every topic that appears instead of `topics`"),
    ParamSpec("compression", "zstd", "MCAP chunk compression: zstd, lz4 or none"),
    ParamSpec("max_bag_duration", 0.0, "span of the messages of one .mcap file; 0 = no split", "s", 0.0, 1e9),
    ParamSpec("max_bag_size", 0, "size of one .mcap file; 0 = no split", "bytes", 0, 2**62),
    ParamSpec("queue_depth", 10000, "queued per topic before the oldest is dropped", "messages", 1, MAX_QUEUE_DEPTH),
)
_SPEC = {s.name: s for s in PARAMETERS}


def parameter_file() -> str:
    """The text of ``config/recorder.yaml``."""
    return params_yaml(NODE_NAME, PARAMETERS, _HEADER)


def default_output() -> str:
    return f"rosbag2_{dt.datetime.now():%Y_%m_%d-%H_%M_%S}"


def open_writer(output: str, compression: str, max_bag_duration: float, max_bag_size: int) -> BagWriter:
    if not (math.isfinite(max_bag_duration) and max_bag_duration >= 0.0) or max_bag_size < 0:
        raise ValueError("--max-bag-duration and --max-bag-size must be >= 0")
    return BagWriter(output or default_output(), compression=compression, max_bag_size=int(max_bag_size),
                     max_bag_duration_ns=round(max_bag_duration * 1e9))


def record_until_stopped(make_node, ros_args: list[str] | None = None, progress: bool = True) -> int:
    """Init rclpy (no signal handlers; readers that may hold :data:`MAX_QUEUE_DEPTH` samples),
    build ``(node, recorder) = make_node()``, spin until SIGINT or SIGTERM, then finish the bag;
    0. A write error (a full disk) ends the recording at once with one ERROR line saying how many
    messages the bag keeps, and 1. ValueError from ``make_node`` propagates (nothing recorded)."""
    with profile_in_environment(reader_max_samples=MAX_QUEUE_DEPTH):
        return _record_until_stopped(make_node, ros_args, progress)


def _record_until_stopped(make_node, ros_args: list[str] | None, progress: bool) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    rclpy.init(args=ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = recorder = None
    try:
        node, recorder = make_node(context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        next_progress = time.monotonic() + PROGRESS_PERIOD_S
        while not stop.is_set() and recorder.error is None:
            executor.spin_once(timeout_sec=0.05)
            if progress and time.monotonic() >= next_progress:
                node.get_logger().info(f"recorded {recorder.writer.message_count} messages on "
                                       f"{len(recorder.topics)} topics")
                next_progress += PROGRESS_PERIOD_S
    finally:
        if recorder is not None:
            recorder.finish()
            if recorder.error is not None:
                node.get_logger().error(f"recording stopped: {recorder.error}")
            else:
                node.get_logger().info(f"bag {recorder.writer.directory}: {recorder.writer.message_count} messages "
                                       f"on {len(recorder.topics)} topics")
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 1 if recorder is not None and recorder.error is not None else 0


# ---- snake-head record ------------------------------------------------------------------------
def add_record_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record topics to a rosbag2 MCAP bag (like ros2 bag record)",
                       description="Record topics into a rosbag2 bag (metadata.yaml + MCAP) until Ctrl-C or SIGTERM.")
    p.add_argument("--topics", nargs="+", default=None, metavar="T",
                   help="topics to record (relative names resolve in --namespace; the bag holds the resolved ones)")
    p.add_argument("--all", action="store_true", help="record every topic, including those that appear later")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="namespace of the recording node, e.g. /robot1: --topics joint_states records "
                        "/robot1/joint_states (default /)")
    p.add_argument("--output", "-o", required=True, metavar="DIR", help="bag directory (created; must be empty)")
    for name, kind, metavar in (("max_bag_duration", float, "S"), ("max_bag_size", int, "B")):
        p.add_argument(f"--{name.replace('_', '-')}", type=kind, default=_SPEC[name].default, metavar=metavar,
                       help=cli_help(_SPEC[name]))
    p.add_argument("--compression", choices=sorted(COMPRESSIONS), default=_SPEC["compression"].default,
                   help=cli_help(_SPEC["compression"]))
    p.add_argument("--use-sim-time", action="store_true",
                   help="log time from /clock (as ros2 bag record --use-sim-time), not the receive time")
    p.set_defaults(func=run_record)


def run_record(args: argparse.Namespace) -> int:
    if not args.all and not args.topics:
        raise CommandError("give --topics T ... or --all")
    try:
        namespace = _topics.namespace(args.namespace)
        writer = open_writer(args.output, args.compression, args.max_bag_duration, args.max_bag_size)
    except ValueError as exc:
        raise CommandError(str(exc)) from None

    def make(context):
        import rclpy
        from rclpy.parameter import Parameter

        from .recorder import Recorder

        node = rclpy.create_node("snake_head_record", namespace=namespace, context=context,
                                 parameter_overrides=[Parameter("use_sim_time", value=args.use_sim_time)])
        return node, Recorder(node, writer, args.topics, args.all)

    return record_until_stopped(make)


# ---- recorder_node --------------------------------------------------------------------------
def _recorder_node(context):
    from rclpy.node import Node

    from snake_head_msgs_py.parameters import declare_parameters

    from .recorder import Recorder

    node = Node(NODE_NAME, context=context)
    values = declare_parameters(node, PARAMETERS)
    try:
        if values["compression"] not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {values['compression']!r}")
        writer = open_writer(values["output"], values["compression"], float(values["max_bag_duration"]),
                             int(values["max_bag_size"]))
        return node, Recorder(node, writer, values["topics"], bool(values["all"]), int(values["queue_depth"]))
    except ValueError:
        node.destroy_node()
        raise


def recorder_main(args: list[str] | None = None) -> None:
    """``ros2 run snake_head_sim recorder_node``: one FATAL line and exit 1 when it cannot start."""
    from rclpy.exceptions import ParameterException

    from snake_head_planner.node.node_main import check_params_files_or_exit

    check_params_files_or_exit(NODE_NAME, PARAMETERS, args)
    try:
        code = record_until_stopped(_recorder_node, args if args is not None else sys.argv)
    except (ValueError, ParameterException) as exc:
        import rclpy.logging

        rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {exc}")
        raise SystemExit(1) from None
    if code:
        raise SystemExit(code)


# ---- snake-head bag-info ------------------------------------------------------------------------
def add_bag_info_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bag-info", help="describe a bag (like ros2 bag info)",
                       description="Print a bag's files, size, duration, start and end, compression and topics.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.set_defaults(func=run_bag_info)


def run_bag_info(args: argparse.Namespace) -> int:
    try:
        print(format_info(open_bag(args.bag)))
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    return 0


# ---- snake-head reindex ------------------------------------------------------------------------
def add_reindex_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reindex", help="rewrite a bag whose recorder was killed (like ros2 bag reindex)",
                       description="Rewrite a bag's MCAP files with their summaries and indexes and its "
                                   "metadata.yaml, from every message that can still be read: afterwards "
                                   "rosbags, the mcap library and Foxglove open it. The files as they were "
                                   "are kept beside it, in BAG.unindexed.")
    p.add_argument("bag", help="bag directory")
    p.set_defaults(func=run_reindex)


def run_reindex(args: argparse.Namespace) -> int:
    import os
    import shutil
    from pathlib import Path

    from .reader import iter_messages

    bag_dir = Path(args.bag)
    if not bag_dir.is_dir():
        raise CommandError(f"{bag_dir} is not a bag directory")
    kept, work = bag_dir.with_name(bag_dir.name + ".unindexed"), bag_dir.with_name(bag_dir.name + ".reindexing")
    if kept.exists():
        raise CommandError(f"{kept} exists: move it away first (a bag is reindexed once)")
    try:
        info = open_bag(bag_dir)
        compression = next((c for f in info.files for c in sorted(f.compression)), "zstd") or "zstd"
        shutil.rmtree(work, ignore_errors=True)
        n = 0
        with BagWriter(work, compression=compression if compression in COMPRESSIONS else "zstd") as writer:
            index = {t.name: writer.add_topic(t.name, t.type, t.offered_qos_profiles) for t in info.metadata.topics}
            for msg in iter_messages(info):
                writer.write(index[msg.topic], msg.data, msg.log_time_ns, msg.publish_time_ns)
                n += 1
    except (ValueError, OSError, *READ_ERRORS) as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise CommandError(f"cannot reindex {bag_dir}: {exc}") from None
    os.replace(bag_dir, kept)
    os.replace(work, bag_dir)
    for note in info.notes:
        print(f"reindex: {note}", file=sys.stderr)
    print(f"reindex: {n} messages on {len(index)} topics rewritten into {bag_dir} (the files as they were: {kept})",
          file=sys.stderr)
    return 0


# ---- snake-head replay ------------------------------------------------------------------------
_WAIT_S = 10.0  # s, default longest wait for the replayed topics' subscribers to match
_DISCOVERY_S = _qos.DISCOVERY_S  # s a topic without subscribers is waited for
_SETTLE_S = 0.5  # s, after the match: the subscribers' side of discovery (seen lagging under load)
_ACK_S = 60.0  # s, default longest wait for subscribers to acknowledge (a hold, or the last messages)


def add_replay_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="replay a bag (like ros2 bag play)",
                       description="Republish a bag's recorded bytes with each topic's recorded QoS at the "
                                   "recorded timing, and deliver every message to every matched reliable "
                                   "subscriber: a message that could overwrite one not yet acknowledged waits. "
                                   "Exit 1 with one line if messages were not acknowledged. Ctrl-C stops at once.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument("--topics", nargs="+", default=None, metavar="T", help="replay only these topics (bag names)")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="replay the bag's topics under NS, as nodes started there would publish them: "
                        "/joint_states on /robot1/joint_states; /clock, /tf, /tf_static, /diagnostics, /rosout and "
                        "/parameter_events stay (default /: the names as recorded)")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="s into the bag to start at")
    p.add_argument("--clock", type=float, nargs="?", const=40.0, default=None, metavar="HZ",
                   help="publish /clock from bag time (best effort, default 40 Hz)")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="s to wait before playing (like ros2 bag play)")
    p.add_argument("--wait-for-subscribers", action=argparse.BooleanOptionalAction, default=True,
                   help=f"before playing, wait (the default; up to --wait-timeout) until the replayed topics' "
                        f"subscribers have matched: every one the graph lists, and one per topic (a topic nobody "
                        f"subscribes to is waited for {_DISCOVERY_S:g} s), then {_SETTLE_S:g} s for their side of "
                        "discovery. --no-wait-for-subscribers starts at once: a subscriber that matches later "
                        "misses what came before")
    p.add_argument("--wait-timeout", type=float, default=_WAIT_S, metavar="S",
                   help=f"longest wait for subscribers before playing (default {_WAIT_S:g})")
    p.add_argument("--ack-timeout", type=float, default=_ACK_S, metavar="S",
                   help=f"longest wait for reliable subscribers to acknowledge, for a held-back message and for "
                        f"the last messages at the end (default {_ACK_S:g}; 0: no waiting)")
    p.set_defaults(func=run_replay)


def _check_replay_args(args: argparse.Namespace) -> None:
    for name in ("rate", "start_offset", "delay", "wait_timeout", "ack_timeout"):
        value = getattr(args, name)
        if not math.isfinite(value) or value < 0.0 or (name == "rate" and value == 0.0):
            raise CommandError(f"--{name.replace('_', '-')} must be {'> 0' if name == 'rate' else '>= 0'}, got {value}")
    if args.clock is not None and not (math.isfinite(args.clock) and args.clock > 0.0):
        raise CommandError(f"--clock must be a positive rate in Hz, got {args.clock}")


def run_replay(args: argparse.Namespace) -> int:
    _check_replay_args(args)
    try:
        args.namespace = _topics.namespace(args.namespace)
    except ValueError as exc:
        raise CommandError(f"--namespace: {exc}") from None
    try:
        bag = open_bag(args.bag)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    topics = [t for t in bag.metadata.topics if not args.topics or t.name in args.topics]
    unknown = sorted(set(args.topics or []) - {t.name for t in bag.metadata.topics})
    if unknown:
        raise CommandError(f"topic(s) not in the bag: {', '.join(unknown)}")
    from .recorder import message_class

    try:
        classes = {t.name: message_class(t.type) for t in topics}
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    for note in bag.notes:
        print(f"snake-head replay: {note}", file=sys.stderr)
    from .replay import HEARTBEAT_PERIOD_S

    with profile_in_environment(heartbeat_period_s=HEARTBEAT_PERIOD_S):
        return _replay(args, bag, topics, classes)


def _wait_for_subscribers(node, pubs: dict, timeout_s: float) -> None:
    """Wait (at most ``timeout_s``) until :func:`~.replay.subscribers_ready`, then the settle time."""
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    from .replay import subscribers_ready

    def listed(pub) -> int:
        return sum(qos_check_compatible(pub.qos_profile, info.qos_profile)[0] != QoSCompatibility.ERROR
                   for info in node.get_subscriptions_info_by_topic(pub.topic_name))

    start = time.monotonic()
    while True:
        elapsed = time.monotonic() - start
        matched = {name: pub.get_subscription_count() for name, pub in pubs.items()}
        if elapsed >= timeout_s or subscribers_ready(matched, {n: listed(p) for n, p in pubs.items()}, elapsed,
                                                     _DISCOVERY_S):
            break
        time.sleep(0.02)
    if any(matched.values()):
        # a volatile reader drops what arrives before its own side has matched this writer
        time.sleep(_SETTLE_S)


def _replay(args: argparse.Namespace, bag, topics, classes) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from snake_head_msgs_py import clock_msg, qos

    from .reader import iter_messages
    from .replay import Acknowledgements, ack_window, play, replay_qos

    if args.clock and any(t.name == "/clock" for t in topics):  # one clock: the generated one
        topics = [t for t in topics if t.name != "/clock"]
        print("replay: the bag's own /clock is not replayed; --clock publishes it from bag time", file=sys.stderr)
    # Ctrl-C is a KeyboardInterrupt, also when started with SIGINT ignored (a shell's background
    # job, a test runner's worker): Python installs its handler only where SIGINT was not ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("snake_head_replay", context=context)
    published = [0]  # messages handed to the middleware so far (for the last line)

    def publish(msg) -> None:
        pubs[msg.topic].publish(msg.data)
        published[0] += 1

    def acked(pub):
        return lambda timeout_s: pub.wait_for_all_acked(Duration(nanoseconds=round(timeout_s * 1e9)))

    try:
        pubs = {t.name: node.create_publisher(classes[t.name], _topics.in_namespace(t.name, args.namespace),
                                              replay_qos(t.offered_qos_profiles)) for t in topics}
        acks = Acknowledgements({name: (window, acked(pub)) for name, pub in pubs.items()
                                 if (window := ack_window(pub.qos_profile)) is not None}, args.ack_timeout)
        clock_pub = node.create_publisher(Clock, "/clock", qos.CLOCK_QOS) if args.clock else None
        if args.wait_for_subscribers:
            _wait_for_subscribers(node, pubs, args.wait_timeout)
        time.sleep(args.delay)
        origin = bag.metadata.start_ns + round(args.start_offset * 1e9)
        total = sum(t.message_count for t in topics)
        clock = None if clock_pub is None else (lambda ns: clock_pub.publish(clock_msg(ns)))
        while True:
            n = play(iter_messages(bag, [t.name for t in topics], origin), publish, origin, args.rate, clock,
                     1.0 / (args.clock or 40.0), total, acks)
            if not args.loop or n == 0:  # an empty selection would loop without end
                break
        unacknowledged = acks.finish()
        held = f", held back {acks.held_s:.1f} s for acknowledgements" if acks.held_s >= 0.05 else ""
        if unacknowledged:
            each = ", ".join(f"{name} {n}" for name, n in sorted(unacknowledged.items()))
            raise CommandError(f"{published[0]} messages published{held}; up to {sum(unacknowledged.values())} "
                               f"not acknowledged by every matched subscriber within {args.ack_timeout:g} s ({each})")
        lost = sum(f.bad_messages for f in bag.files)
        skipped = f"; {lost} messages of unreadable chunks skipped" if lost else ""
        print(f"snake-head replay: {published[0]} messages published{held}{skipped}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"snake-head replay: stopped after {published[0]} messages", file=sys.stderr)
    except READ_ERRORS as exc:  # a chunk that passed the first look but cannot be read
        raise CommandError(f"{bag.path}: unreadable data after {published[0]} messages "
                           f"({in_words(exc)})") from None
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0
