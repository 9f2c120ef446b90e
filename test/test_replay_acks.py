"""Replay's delivery bookkeeping without ROS: holding a message back where a keep-last writer would
overwrite one a slow reader has not acknowledged, counting what was not acknowledged, the
writers' windows and the start-up wait for subscribers."""

from __future__ import annotations

from collections import deque

import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from snake_head_sim.bag.fastdds import DEFAULT_MAX_SAMPLES
from snake_head_sim.bag.reader import RecordedMessage
from snake_head_sim.bag.replay import KEEP_ALL_WINDOW, Acknowledgements, ack_window, play, replay_qos, subscribers_ready

TOPIC = "/joint_states"
T0 = 1_700_000_000_000_000_000  # ns


class SlowReader:
    """A reliable writer that keeps the last ``depth`` samples (overwriting the oldest, acknowledged
    or not, as DDS does) and one reader that takes ``per_ask`` samples each time the writer is asked
    whether everything is acknowledged."""

    def __init__(self, depth: int, per_ask: int) -> None:
        self.depth, self.per_ask = depth, per_ask
        self.unacknowledged: deque[int] = deque()
        self.received: list[int] = []
        self.overwritten: list[int] = []

    def publish(self, msg: RecordedMessage) -> None:
        if len(self.unacknowledged) == self.depth:
            self.overwritten.append(self.unacknowledged.popleft())
        self.unacknowledged.append(int(msg.data))

    def acked(self, timeout_s: float) -> bool:
        for _ in range(min(self.per_ask, len(self.unacknowledged))):
            self.received.append(self.unacknowledged.popleft())
        return not self.unacknowledged


def burst(n: int) -> list[RecordedMessage]:
    """``n`` numbered messages recorded 1 us apart (replayed as fast as they can go)."""
    return [RecordedMessage(TOPIC, "sensor_msgs/msg/JointState", str(k).encode(), T0 + 1000 * k, T0 + 1000 * k)
            for k in range(n)]


def test_a_slow_reader_gets_every_message_in_order():
    reader = SlowReader(depth=50, per_ask=3)
    acks = Acknowledgements({TOPIC: (50, reader.acked)}, timeout_s=60.0)
    assert play(burst(2000), reader.publish, T0, acks=acks) == 2000
    assert acks.finish() == {}
    assert reader.overwritten == []
    assert reader.received == list(range(2000))


def test_without_holding_back_the_writer_overwrites():
    reader = SlowReader(depth=50, per_ask=3)
    play(burst(2000), reader.publish, T0)
    reader.acked(0.0)
    assert len(reader.overwritten) > 1000  # the loss a replay without acknowledgement checks has


def test_a_reader_that_never_acknowledges_is_given_up_and_counted():
    never = lambda timeout_s: False  # noqa: E731
    acks = Acknowledgements({TOPIC: (10, never)}, timeout_s=0.0)
    for k in range(25):
        assert acks.ready(TOPIC)  # a hold of 0 s gives up at once: the replay goes on
        acks.published(TOPIC, 100)
    assert acks.finish() == {TOPIC: 25}  # 20 given up at two holds, 5 left at the end


def test_acknowledged_messages_are_not_counted_and_other_topics_never_wait():
    answers = deque([False, True])
    acks = Acknowledgements({TOPIC: (2, lambda timeout_s: answers.popleft())}, timeout_s=60.0)
    acks.published(TOPIC, 10)
    assert acks.ready(TOPIC)  # one unacknowledged of a window of two: nothing asked
    acks.published(TOPIC, 10)
    assert not acks.ready(TOPIC)  # the next one could overwrite: held (the writer says no)
    assert acks.ready(TOPIC)  # ... until everything is acknowledged
    assert acks.ready("/best_effort_topic")
    assert acks.finish() == {}


def test_large_messages_are_held_back_by_bytes():
    calls = []
    acks = Acknowledgements({TOPIC: (1000, lambda timeout_s: calls.append(timeout_s) or True)}, timeout_s=1.0,
                            max_pending_bytes=1000)
    acks.published(TOPIC, 999)
    assert acks.ready(TOPIC) and not calls
    acks.published(TOPIC, 1)
    assert acks.ready(TOPIC) and len(calls) == 1


def test_poll_asks_at_most_every_period():
    calls = []
    acks = Acknowledgements({TOPIC: (1000, lambda timeout_s: calls.append(timeout_s) or False)}, timeout_s=1.0)
    acks.poll()  # nothing published: nothing to ask
    acks.published(TOPIC, 10)
    for _ in range(100):
        acks.poll()
    assert calls == [0.0]


def test_negative_timeout_is_refused():
    with pytest.raises(ValueError, match="-1"):
        Acknowledgements({}, timeout_s=-1.0)


def test_subscribers_ready():
    assert subscribers_ready({"/a": 1, "/b": 2}, {"/a": 1, "/b": 2}, 0.1, 3.0)
    assert not subscribers_ready({"/a": 1}, {"/a": 2}, 9.0, 3.0)  # the graph lists one not matched yet
    assert not subscribers_ready({"/a": 1, "/b": 0}, {"/a": 1}, 1.0, 3.0)  # /b's may not be discovered yet
    assert subscribers_ready({"/a": 1, "/b": 0}, {"/a": 1}, 3.0, 3.0)  # nobody subscribes to /b
    assert subscribers_ready({}, {}, 0.0, 3.0)


def test_ack_windows():
    stream = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}
    latched = dict(stream, depth=1, durability="transient_local")
    assert ack_window(replay_qos([latched])) == 1  # the next message would overwrite the last
    assert ack_window(replay_qos([stream])) == DEFAULT_MAX_SAMPLES  # as far as the writer can hold
    assert ack_window(replay_qos([dict(stream, reliability="best_effort")])) is None
    assert ack_window(QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                                 reliability=ReliabilityPolicy.RELIABLE)) == KEEP_ALL_WINDOW
    assert ack_window(QoSProfile(depth=100_000, reliability=ReliabilityPolicy.RELIABLE)) == DEFAULT_MAX_SAMPLES
