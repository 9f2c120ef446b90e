"""Replaying a bag: recorded bytes republished with each topic's recorded QoS at the recorded
timing (``snake-head replay``, like ``ros2 bag play``), delivered to every matched reliable reader.

:func:`play` is the timing loop and knows nothing of ROS: message *k* is handed to ``publish``
at wall time ``t0 + (log_time_k − origin) / rate`` (monotonic clock; it sleeps in between, in
slices of at most :data:`_SLICE_S` so that ``/clock`` keeps its rate), and ``clock(bag_time)``
is called every ``clock_period_s`` with the bag time of that instant. :func:`replay_qos`
turns a recorded QoS mapping back into a profile.

Delivery (:class:`Acknowledgements`): a reliable DDS writer that keeps the last ``depth``
samples overwrites the oldest one even when a reader has not acknowledged it yet, and rclpy's
publish never blocks, so a reader that falls ``depth`` messages behind silently loses messages.
Replay therefore counts, per topic, the messages published since its readers last acknowledged
everything, asks the middleware (``wait_for_all_acked``) now and then just before a message goes
out, and holds a message back when publishing it could overwrite one not yet acknowledged. A
fast reader is never waited for; a slow one sets the pace. Readers acknowledge when the writer
sends a heartbeat, so replay's writers heartbeat every :data:`HEARTBEAT_PERIOD_S` (:mod:`.fastdds`).
"""

from __future__ import annotations

import itertools
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .fastdds import DEFAULT_MAX_SAMPLES
from .reader import RecordedMessage

PREFETCH_DEPTH = 10_000  # messages read ahead of the one due
_SLICE_S = 0.05  # s, longest single sleep or acknowledgement wait (keeps /clock on time, Ctrl-C prompt)
# s between looks at acknowledgements (Acknowledgements.poll): each look delays the message about
# to go out (2-5 us on an idle machine, 0.3 ms on average and up to 6 ms on a loaded one), and
# ten a second were answered yes often enough (a fifth of them at 670 msg/s)
POLL_PERIOD_S = 0.1
PROGRESS_PERIOD_S = 5.0  # s between progress lines on stderr
# messages a volatile topic's replay publisher keeps at least: how far its readers may lag before
# a message is held back; at 1,000 a 1,330 msg/s replay was held back once a run (25 ms)
VOLATILE_MIN_DEPTH = 5000
# A Fast DDS writer holds at most 5,000 samples (fastdds.DEFAULT_MAX_SAMPLES) and, holding that
# many unacknowledged, blocks 100 ms and fails the write; after one failed write here the reader
# never got the last 744 of 12,000 messages. Keep-all topics are held back long before that.
KEEP_ALL_WINDOW = 1000  # messages
MAX_PENDING_BYTES = 64 * 1024 * 1024  # bytes a topic may have unacknowledged (large messages)
DEFAULT_CLOCK_HZ = 40.0  # rosbag2 play --clock's default rate
# s between a writer's heartbeats, which its readers answer with acknowledgements (Fast DDS's
# default of 3 s left the last messages of a replay unacknowledged for up to 3 s: see .fastdds)
HEARTBEAT_PERIOD_S = 0.05


def replay_qos(offered: list[Mapping]) -> QoSProfile:
    """The profile to publish a topic with: its first recorded offer's reliability, durability
    and history (reliable, volatile, keep last 10 when nothing was recorded). A volatile topic's
    writer keeps at least :data:`VOLATILE_MIN_DEPTH` messages: for matched readers that is only
    buffering (the graph reports offers with depth 0), and the depth is how far readers may fall
    behind before replay holds a message back (:func:`ack_window`); a latched topic keeps its
    depth, which decides what late subscribers get."""
    p = offered[0] if offered else {}
    history = HistoryPolicy.KEEP_ALL if p.get("history") == "keep_all" else HistoryPolicy.KEEP_LAST
    latched = p.get("durability") == "transient_local"
    depth = max(1, int(p.get("depth", 10) or 10))
    return QoSProfile(
        history=history, depth=depth if latched else max(depth, VOLATILE_MIN_DEPTH),
        reliability=ReliabilityPolicy.BEST_EFFORT if p.get("reliability") == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if p.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE,
    )


def ack_window(profile: QoSProfile) -> int | None:
    """Messages of a topic published with ``profile`` that may wait for acknowledgement before
    the next publish must be held back: its depth (the next one would overwrite the oldest), at
    most the samples a Fast DDS writer holds, :data:`KEEP_ALL_WINDOW` for keep all; None for
    best effort (nothing is acknowledged)."""
    if profile.reliability == ReliabilityPolicy.BEST_EFFORT:
        return None
    if profile.history == HistoryPolicy.KEEP_ALL:
        return KEEP_ALL_WINDOW
    return max(1, min(int(profile.depth), DEFAULT_MAX_SAMPLES))


def subscribers_ready(matched: Mapping[str, int], listed: Mapping[str, int], elapsed_s: float,
                      discovery_s: float) -> bool:
    """Whether replay may start: every topic's subscriptions that the graph lists (``listed``,
    compatible ones) are matched to its publisher (``matched``), and every topic has a matched
    one, except that once ``discovery_s`` have passed a topic nobody subscribes to is not waited
    for (it has no one to deliver to)."""
    for topic, n in matched.items():
        if n < listed.get(topic, 0) or (n == 0 and elapsed_s < discovery_s):
            return False
    return True


@dataclass
class _Pending:
    """One reliable topic's account: ``acked(timeout_s)`` answers whether every matched reader has
    acknowledged everything published so far, waiting up to ``timeout_s``."""

    window: int
    acked: Callable[[float], bool]
    count: int = 0  # messages published since the readers last acknowledged everything
    size: int = 0  # their bytes
    given_up: int = 0  # messages counted unacknowledged after a hold that timed out
    held_since: float | None = None  # monotonic s at which the current hold began

    def clear(self) -> None:
        self.count = self.size = 0


class Acknowledgements:
    """Holds replay back where a publish could overwrite a message not yet acknowledged, and
    counts what was not acknowledged (module docstring).

    Args:
        topics: per reliable topic, ``(window, acked)``: the messages that may be unacknowledged
            before a publish must wait (:func:`ack_window`), and the writer's "everything
            acknowledged?" with a timeout in s (rclpy ``Publisher.wait_for_all_acked``).
        timeout_s: longest hold before a topic's unacknowledged messages are given up (counted,
            and the replay goes on), and longest wait in :meth:`finish`.

    The middleware answers only "everything acknowledged" or not, so the messages published
    since the last yes are all counted as unacknowledged: an upper bound, tight when the readers
    keep up (the checks of :meth:`poll` then answer yes a few times a second).
    """

    def __init__(self, topics: Mapping[str, tuple[int, Callable[[float], bool]]], timeout_s: float,
                 max_pending_bytes: int = MAX_PENDING_BYTES) -> None:
        if not timeout_s >= 0.0:
            raise ValueError(f"acknowledgement timeout must be >= 0 s, got {timeout_s}")
        self._topics = {name: _Pending(max(1, int(window)), acked) for name, (window, acked) in topics.items()}
        self.timeout_s = timeout_s
        self._max_bytes = max_pending_bytes
        self.held_s = 0.0  # s spent holding messages back
        self._next_poll = 0.0  # monotonic s

    def published(self, topic: str, size: int) -> None:
        """Count one message of ``size`` bytes handed to ``topic``'s publisher."""
        t = self._topics.get(topic)
        if t is not None:
            t.count += 1
            t.size += size

    def ready(self, topic: str, wait_s: float = 0.0) -> bool:
        """May the next message of ``topic`` be published? At once when it cannot overwrite an
        unacknowledged one; otherwise after waiting (at most ``wait_s``) for the acknowledgement,
        or when the hold has lasted ``timeout_s`` (its messages are then given up)."""
        t = self._topics.get(topic)
        if t is None or (t.count < t.window and t.size < self._max_bytes):
            return True
        now = time.monotonic()
        if t.held_since is None:
            t.held_since = now
        left = t.held_since + self.timeout_s - now
        if t.acked(max(0.0, min(wait_s, left))):
            t.clear()
        elif time.monotonic() >= t.held_since + self.timeout_s:
            t.given_up += t.count  # the next publishes may overwrite them
            t.clear()
        else:
            return False
        self.held_s += time.monotonic() - t.held_since
        t.held_since = None
        return True

    def poll(self) -> None:
        """Ask (without waiting) whether each topic's readers have acknowledged everything, at most
        every :data:`POLL_PERIOD_S`: called just before a message goes out (the longest after the
        previous one, when a yes is likeliest), so that holds are rare and the count is tight."""
        now = time.monotonic()
        waiting = [t for t in self._topics.values() if t.count] if now >= self._next_poll else []
        if waiting:
            self._next_poll = now + POLL_PERIOD_S
        for t in waiting:
            if t.acked(0.0):
                t.clear()

    def finish(self) -> dict[str, int]:
        """Wait (at most ``timeout_s`` in all) for the last messages to be acknowledged; the
        messages not acknowledged per topic (topics with none left out)."""
        deadline = time.monotonic() + self.timeout_s
        for t in self._topics.values():
            while t.count:
                if t.acked(max(0.0, min(_SLICE_S, deadline - time.monotonic()))):
                    t.clear()
                elif time.monotonic() >= deadline:
                    break
        return {name: t.given_up + t.count for name, t in self._topics.items() if t.given_up + t.count}


def prefetch(items: Iterable[RecordedMessage], depth: int = PREFETCH_DEPTH) -> Iterator[RecordedMessage]:
    """``items`` read ahead on a thread, so that reading and decompressing the next chunk does not
    delay the message that is due (zstd and lz4 release the GIL)."""
    buffer: queue.Queue = queue.Queue(maxsize=depth)
    done = object()
    stop = threading.Event()

    def fill() -> None:
        try:
            for item in items:
                while not stop.is_set():
                    try:
                        buffer.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
        except Exception as exc:  # noqa: BLE001 - handed to the reader below
            buffer.put(exc)
        buffer.put(done)

    threading.Thread(target=fill, name="replay-prefetch", daemon=True).start()
    try:
        while (item := buffer.get()) is not done:
            if isinstance(item, Exception):
                raise item
            yield item
    finally:
        stop.set()


class _Ticker:
    """``/clock`` ticks and progress lines, due whatever the loop is waiting for."""

    def __init__(self, t0: float, origin_ns: int, rate: float, clock: Callable[[int], None] | None,
                 clock_period_s: float, total: int | None) -> None:
        self.t0, self.origin_ns, self.rate, self.total = t0, origin_ns, rate, total
        self.clock, self.period = clock, clock_period_s
        self.next_clock, self.next_progress = t0, t0 + PROGRESS_PERIOD_S

    def tick(self, now: float, msg: RecordedMessage, count: int, waiting: bool = False) -> None:
        if self.clock is not None and now >= self.next_clock:
            self.clock(self.origin_ns + round((now - self.t0) * self.rate * 1e9))
            # a late tick is not repeated to catch up: /clock readers keep the newest only
            step = self.next_clock + self.period
            self.next_clock = step if step > now else now + self.period
        if now >= self.next_progress:
            of = f"/{self.total}" if self.total is not None else ""
            held = f", waiting for {msg.topic} to be acknowledged" if waiting else ""
            print(f"replay: {count}{of} messages, bag time {(msg.log_time_ns - self.origin_ns) / 1e9:.1f} s{held}",
                  file=sys.stderr, flush=True)
            self.next_progress += PROGRESS_PERIOD_S

    def until_clock(self, now: float) -> float:
        """s until the next /clock tick (infinite without --clock)."""
        return self.next_clock - now if self.clock is not None else float("inf")


def play(messages: Iterable[RecordedMessage], publish: Callable[[RecordedMessage], None], origin_ns: int,
         rate: float = 1.0, clock: Callable[[int], None] | None = None, clock_period_s: float = 1 / DEFAULT_CLOCK_HZ,
         total: int | None = None, acks: Acknowledgements | None = None) -> int:
    """Hand every message to ``publish`` at its recorded offset from ``origin_ns`` divided by
    ``rate``; the number published. With ``acks``, a message that could overwrite one not yet
    acknowledged waits (``/clock`` and progress go on); a late message is published as soon as
    it may (the schedule does not shift). Ctrl-C (KeyboardInterrupt) propagates at once."""
    if not rate > 0.0:
        raise ValueError(f"rate must be > 0, got {rate}")
    messages = prefetch(messages)
    first = next(messages, None)
    if first is None:
        return 0
    # the schedule starts once the first message is in hand (opening the bag is not bag time)
    t0 = time.monotonic()
    ticker = _Ticker(t0, origin_ns, rate, clock, clock_period_s, total)
    count = 0
    for msg in itertools.chain([first], messages):
        target = t0 + (msg.log_time_ns - origin_ns) / 1e9 / rate
        while True:
            now = time.monotonic()
            ticker.tick(now, msg, count)
            if now >= target:
                break
            spare = min(target - now, ticker.until_clock(now))
            time.sleep(min(max(spare, 0.0), _SLICE_S))
        if acks is not None:
            acks.poll()
            while not acks.ready(msg.topic, max(0.0, min(_SLICE_S, ticker.until_clock(time.monotonic())))):
                ticker.tick(time.monotonic(), msg, count, waiting=True)
        publish(msg)
        if acks is not None:
            acks.published(msg.topic, len(msg.data))
        count += 1
    return count
