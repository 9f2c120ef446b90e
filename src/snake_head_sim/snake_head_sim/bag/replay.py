"""Replaying a bag: recorded bytes republished with each topic's recorded QoS at the recorded
timing (``snake-head replay``, like ``ros2 bag play``).

:func:`play` is the timing loop and knows nothing of ROS: message *k* is handed to ``publish``
at wall time ``t0 + (log_time_k − origin) / rate`` (monotonic clock; it sleeps in between, in
slices of at most :data:`_SLICE_S` so that ``/clock`` keeps its rate), and ``clock(bag_time)``
is called every ``clock_period_s`` with the bag time of that instant. :func:`replay_qos`
turns a recorded QoS mapping back into a profile.
"""

from __future__ import annotations

import itertools
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .reader import RecordedMessage

PREFETCH_DEPTH = 10_000  # messages read ahead of the one due
_SLICE_S = 0.05  # s, longest single sleep (keeps /clock on time and progress lines coming)
PROGRESS_PERIOD_S = 5.0  # s between progress lines on stderr
VOLATILE_MIN_DEPTH = 1000  # messages a volatile topic's replay publisher keeps at least
DEFAULT_CLOCK_HZ = 40.0  # rosbag2 play --clock's default rate


def replay_qos(offered: list[Mapping]) -> QoSProfile:
    """The profile to publish a topic with: its first recorded offer's reliability, durability
    and history (reliable, volatile, keep last 10 when nothing was recorded). A volatile topic's
    writer keeps at least :data:`VOLATILE_MIN_DEPTH` messages: for matched readers that is only
    buffering (the graph reports offers with depth 0, and a burst replayed through a depth of 10
    loses messages before a reader has acknowledged them); a latched topic keeps its depth,
    which decides what late subscribers get."""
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


def play(messages: Iterable[RecordedMessage], publish: Callable[[RecordedMessage], None], origin_ns: int,
         rate: float = 1.0, clock: Callable[[int], None] | None = None, clock_period_s: float = 1 / DEFAULT_CLOCK_HZ,
         total: int | None = None) -> int:
    """Hand every message to ``publish`` at its recorded offset from ``origin_ns`` divided by
    ``rate``; the number published. Ctrl-C (KeyboardInterrupt) propagates at once."""
    if not rate > 0.0:
        raise ValueError(f"rate must be > 0, got {rate}")
    messages = prefetch(messages)
    first = next(messages, None)
    if first is None:
        return 0
    # the schedule starts once the first message is in hand (opening the bag is not bag time)
    t0 = time.monotonic()
    next_clock, next_progress, count = t0, t0 + PROGRESS_PERIOD_S, 0
    for msg in itertools.chain([first], messages):
        target = t0 + (msg.log_time_ns - origin_ns) / 1e9 / rate
        while True:
            now = time.monotonic()
            if clock is not None and now >= next_clock:
                clock(origin_ns + round((now - t0) * rate * 1e9))
                # a late tick is not repeated to catch up: /clock readers keep the newest only
                next_clock = next_clock + clock_period_s if next_clock + clock_period_s > now else now + clock_period_s
            if now >= next_progress:
                of = f"/{total}" if total is not None else ""
                print(f"replay: {count}{of} messages, bag time {(msg.log_time_ns - origin_ns) / 1e9:.1f} s",
                      file=sys.stderr, flush=True)
                next_progress += PROGRESS_PERIOD_S
            if now >= target:
                break
            wake = min(target, next_clock) if clock is not None else target
            time.sleep(min(max(wake - now, 0.0), _SLICE_S))
        publish(msg)
        count += 1
    return count
