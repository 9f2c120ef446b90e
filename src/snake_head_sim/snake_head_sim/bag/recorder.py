"""The recorder as a ROS node: raw subscriptions whose bytes go into a :class:`~.writer.BagWriter`.

Topics are found in the ROS graph (every ``discovery_period_s``): with ``all_topics`` every
topic that appears, otherwise the listed ones as soon as a publisher offers them. Each is
subscribed with ``raw=True`` — the serialized bytes are written as received, never
deserialized — with the reliability and durability all its publishers offer (as rosbag2 adapts
its requests) and a deep keep-last queue, so that a burst waits in the queue rather than being
dropped (the queue is as deep as asked only where the middleware lets readers hold that many
samples: :func:`~.commands.record_until_stopped` sees to it for Fast DDS, whose default is 5,000).
A callback takes up to :data:`DRAIN_BATCH` messages already queued on its subscription, not just
one, so the executor's per-callback cost does not cap the rate, and other topics, timers and a
stop request still get their turn while a fast topic keeps its queue full. ``log_time`` is the
middleware's receive time — or, when the node runs on ``use_sim_time``, the node clock's time at
reception (the sim's ``/clock``; 0 before the first), as ``ros2 bag record --use-sim-time`` does,
so that a bag of a sim running faster or slower than real time spans its sim seconds —
``publish_time`` the middleware's source time stamp.

Stopping (:meth:`Recorder.finish`): every subscription's queue is drained into the bag before
the writer closes, so a SIGINT or SIGTERM loses nothing that the recorder's reader received.
A write error (a full disk) stops the recording: :attr:`Recorder.error` holds the writer's
:class:`~.writer.BagWriteError` (how many messages the bag keeps) and nothing more is written.
"""

from __future__ import annotations

import importlib
import re
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import msgdefs
from .metadata import qos_to_dict
from .writer import BagWriteError, BagWriter

DEFAULT_QUEUE_DEPTH = 10_000  # messages queued per topic before the oldest is dropped
DISCOVERY_PERIOD_S = 0.1  # s between looks at the graph for new topics
POLL_PERIOD_S = 0.1  # s between checks for a chunk that waited long enough (BagWriter.poll)
# messages one callback takes: a drain without bound took 38,551 messages in one 4.1 s callback
# from a 15,000 msg/s topic (nothing else ran meanwhile; it would never end if the topic outran it)
DRAIN_BATCH = 1000


# a ROS 2 message type as the graph and rosbag2 name it: a package name (lower case, digits and
# underscores, a letter first) and a CamelCase type name; nothing else reaches importlib
_STRICT_TYPE = re.compile(r"[a-z][a-z0-9_]{0,99}/msg/[A-Z][A-Za-z0-9]{0,99}")


def message_class(type_name: str) -> type:
    """The Python message class of ``pkg/msg/Name``; ValueError when it is not installed.

    The name comes from the graph or from a bag's metadata (outside input), so it is checked
    before anything is imported: the strict ``pkg/msg/Name`` pattern, and an interface package
    that installs ``share/<pkg>/msg/<Name>.msg`` under ``AMENT_PREFIX_PATH`` (a bag naming
    ``this/msg/UInt64`` must not import the module ``this``)."""
    if not isinstance(type_name, str) or not _STRICT_TYPE.fullmatch(type_name):
        raise ValueError(f"not a message type name (pkg/msg/Name): {type_name!r:.120}")
    package, name = type_name.split("/msg/")
    try:
        msgdefs.message_definition(type_name)
    except (ValueError, OSError):
        raise ValueError(f"unknown message type {type_name} (no installed interface package {package} "
                         f"with msg/{name}.msg)") from None
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"unknown message type {type_name} (no Python package {package})") from None


def subscription_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """What to ask for so that every publisher matches and nothing it keeps is missed: reliable
    and transient local only when all offers are."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class Recorder:
    """Records topics of ``node``'s graph into ``writer`` (see the module docstring).

    Args:
        node: the node that subscribes (its executor runs the callbacks).
        writer: an open bag writer; closed by :meth:`finish`.
        topics: topic names to record, resolved as the node resolves names (relative ones in its
            namespace, with its remaps); ignored when ``all_topics``. The bag holds the resolved names.
        all_topics: record every topic that appears, /rosout and /parameter_events too (as
            ``ros2 bag record -a``).
        queue_depth: keep-last depth of every subscription.
    """

    def __init__(self, node: Node, writer: BagWriter, topics: list[str] | None = None, all_topics: bool = False,
                 queue_depth: int = DEFAULT_QUEUE_DEPTH) -> None:
        if not all_topics and not topics:
            raise ValueError("give topics to record, or all topics")
        self.node, self.writer = node, writer
        self._wanted = None if all_topics else {node.resolve_topic_name(t) for t in topics or []}
        self._depth = queue_depth
        self._subs: dict[str, tuple[object, int]] = {}  # topic -> (subscription, writer topic index)
        self._refused: set[str] = set()
        self._clock = node.get_clock()  # ROS time on use_sim_time (ros_time_is_active), else unused
        self.received = 0
        self.error: BagWriteError | None = None  # the bag could not be written: the recording is over
        self._discover()
        # steady clock: on use_sim_time the node clock stands still until the first /clock, and a
        # recorder started before the sim would never look for its topics
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timers = [node.create_timer(DISCOVERY_PERIOD_S, self._discover, clock=steady),
                        node.create_timer(POLL_PERIOD_S, self._poll, clock=steady)]

    def _poll(self) -> None:
        if self.error is None:
            try:
                self.writer.poll()
            except BagWriteError as exc:
                self.error = exc

    def _discover(self) -> None:
        for name, types in self.node.get_topic_names_and_types() if self.error is None else ():
            if name in self._subs or name in self._refused:
                continue
            if self._wanted is not None and name not in self._wanted:
                continue
            infos = [i for i in self.node.get_publishers_info_by_topic(name) if i.node_name != self.node.get_name()]
            if not infos:
                continue
            self._subscribe(name, types[0], [i.qos_profile for i in infos])

    def _subscribe(self, name: str, type_name: str, offered: list[QoSProfile]) -> None:
        try:
            cls = message_class(type_name)
            index = self.writer.add_topic(name, type_name, [qos_to_dict(p) for p in offered])
        except ValueError as exc:
            self._refused.add(name)
            self.node.get_logger().warning(f"not recording {name}: {exc}")
            return
        except BagWriteError as exc:
            self.error = exc
            return
        holder: list = []

        def on_message(data: bytes, info: dict) -> None:
            self._write(index, data, info)
            self._drain(holder[0], index, DRAIN_BATCH - 1)

        sub = self.node.create_subscription(cls, name, on_message, subscription_qos(offered, self._depth), raw=True)
        holder.append(sub)
        self._subs[name] = (sub, index)
        self.node.get_logger().info(f"recording {name} ({type_name})")

    def _write(self, index: int, data: bytes, info: dict) -> None:
        if self.error is not None:
            return
        if self._clock.ros_time_is_active:
            received = self._clock.now().nanoseconds
        else:
            received = int(info.get("received_timestamp") or 0) or time.time_ns()
        try:
            self.writer.write(index, data, received, int(info.get("source_timestamp") or 0))
        except BagWriteError as exc:
            self.error = exc
            return
        self.received += 1

    def _drain(self, sub, index: int, limit: int) -> int:
        """Write the messages queued on ``sub``, at most ``limit``; how many."""
        n = 0
        with sub.handle:
            while n < limit and self.error is None:
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                self._write(index, taken[0], taken[1])
                n += 1
        return n

    @property
    def topics(self) -> list[str]:
        return sorted(self._subs)

    def finish(self) -> None:
        """Drain every queue into the bag, then close the bag (summary, metadata.yaml). A queue
        holds at most its depth: what comes after that arrived after the stop, and a publisher
        that outran the recorder would otherwise keep it from ever closing the bag."""
        for sub, index in self._subs.values():
            try:
                self._drain(sub, index, self._depth)
            except Exception as exc:  # noqa: BLE001 - a dead handle must not cost the other topics' data
                self.node.get_logger().warning(f"could not drain {sub.topic_name}: {exc}")
        try:
            self.writer.close()
        except BagWriteError as exc:  # the summary did not fit: the bag is left as after a failed write
            self.error = exc
