"""Replay timing and delivery of ``snake-head replay`` (not a test).

Usage::

    python bench/replay.py [--messages 2000] [--hz 500] [--repeat 3] [--slow-ms 3] [--json]

Timing: writes a bag of ``--messages`` numbered joint states at ``--hz`` (irregular: each gap
one or two half periods), replays it with ``snake-head replay`` as a process at rate 1 and at
rate 2, and takes each message's arrival time from the middleware's receive stamp in this
script's subscriber (so this script's own executor delays do not count). Prints, per run:
messages received, p50 / p95 / max of |actual offset − recorded offset| at rate 1 (offsets from
the first message, so the first message's own latency shifts every other one; the p95 about the
median latency is printed too), and the rate-2 duration over the rate-1 duration. The best of
``--repeat`` runs is reported beside all of them: the machine is shared.

Delivery (``--slow-ms``, once; ``--repeat 0`` skips the timing runs): ``--slow-messages`` joint
states recorded 0.5-1 ms apart, replayed at ``--slow-rate`` to a reliable keep-all subscriber
that takes ``--slow-ms`` over each message; prints how many arrived, whether in order, and
replay's exit status and last line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from mcap_ros2._dynamic import serialize_dynamic  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ros_env import ClientNode, isolated_domain, spin_until  # noqa: E402
from snake_head_msgs_py import qos, topics  # noqa: E402
from snake_head_sim.bag import msgdefs  # noqa: E402
from snake_head_sim.bag.writer import BagWriter  # noqa: E402

SNAKE_HEAD = str(Path(sys.executable).parent / "snake-head")
T0 = 1_700_000_000_000_000_000  # ns
STREAM = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}


def write_bag(path: Path, n: int, hz: float) -> np.ndarray:
    """The bag and its recorded offsets (s)."""
    name = "sensor_msgs/msg/JointState"
    encode = serialize_dynamic(name, msgdefs.message_definition(name))[name]
    half = round(0.5e9 / hz)
    offsets = np.cumsum(np.random.default_rng(1).integers(1, 3, size=n)) * half
    with BagWriter(path) as writer:
        topic = writer.add_topic(topics.JOINT_STATES, name, [STREAM])
        for k, off in enumerate(offsets):
            writer.write(topic, encode({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                                        "name": [f"joint_{i + 1}" for i in range(16)],
                                        "position": [float(k)] + [0.0] * 15, "velocity": [0.0] * 16,
                                        "effort": [0.0] * 16}), T0 + int(off))
    return (offsets - offsets[0]) * 1e-9


def replay_once(bag: Path, rate: float, n: int, tmp: Path) -> tuple[list[int], np.ndarray]:
    """(numbers received, arrival offsets in s) of one replay."""
    with isolated_domain(tmp / "ros_log") as (domain, env):
        client = ClientNode(domain, "replay_bench")
        node, executor = client.node, client.executor
        got: list[tuple[int, int]] = []
        node.create_subscription(JointState, topics.JOINT_STATES,
                                 lambda m, info: got.append((int(m.position[0]), info["received_timestamp"])),
                                 qos.reliable_qos(10_000))
        proc = subprocess.Popen([SNAKE_HEAD, "replay", str(bag), "--rate", str(rate)],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        spin_until(executor, lambda: proc.poll() is not None and len(got) >= n, 120.0)
        spin_until(executor, lambda: len(got) >= n, 5.0)
        proc.communicate(timeout=30)
        client.close()
    stamps = np.array([t for _, t in got], dtype=np.int64)
    return [k for k, _ in got], (stamps - stamps[0]) * 1e-9


def deliver_once(bag: Path, rate: float, n: int, slow_s: float, tmp: Path) -> dict:
    """Replay ``bag`` at ``rate`` to a keep-all subscriber taking ``slow_s`` a message."""
    with isolated_domain(tmp / "ros_log") as (domain, env):
        client = ClientNode(domain, "replay_bench_slow")
        node, executor = client.node, client.executor
        got: list[int] = []

        def take(msg: JointState) -> None:
            got.append(int(msg.position[0]))
            time.sleep(slow_s)

        node.create_subscription(JointState, topics.JOINT_STATES, take,
                                 QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                                            reliability=ReliabilityPolicy.RELIABLE))
        start = time.monotonic()
        proc = subprocess.Popen([SNAKE_HEAD, "replay", str(bag), "--rate", str(rate)],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        spin_until(executor, lambda: proc.poll() is not None, 900.0)
        replay_s = time.monotonic() - start
        last = [len(got), time.monotonic()]

        def quiet() -> bool:  # the subscription's queue is drained
            if len(got) != last[0]:
                last[:] = [len(got), time.monotonic()]
            return time.monotonic() - last[1] >= 2.0

        spin_until(executor, quiet, 900.0)
        _, err = proc.communicate(timeout=30)
        client.close()
    return {"messages": n, "received": len(got), "in_order": got == list(range(len(got))),
            "replay_exit": proc.returncode, "replay_s": replay_s,
            "replay_last_line": (err.strip().splitlines() or [""])[-1]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=2000)
    parser.add_argument("--hz", type=float, default=500.0, help="mean recorded rate is 2/3 of this")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--slow-ms", type=float, default=None, help="also replay to a subscriber taking this a message")
    parser.add_argument("--slow-messages", type=int, default=6000)
    parser.add_argument("--slow-rate", type=float, default=100.0, help="replay rate of the delivery run")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        recorded = write_bag(tmp / "bag", args.messages, args.hz)
        for r in range(args.repeat):
            numbers, actual = replay_once(tmp / "bag", 1.0, args.messages, tmp)
            in_order = numbers == list(range(args.messages))
            delay = actual - recorded[np.array(numbers)] if numbers else np.array([np.inf])
            err = np.abs(delay)  # offsets from the first message, whose own latency shifts them all
            jitter = np.abs(delay - np.median(delay))  # the same with the common latency taken out
            numbers2, actual2 = replay_once(tmp / "bag", 2.0, args.messages, tmp)
            ratio = actual2[-1] / actual[-1] if len(actual2) and len(actual) else float("nan")
            runs.append({"received": len(numbers), "in_order": in_order, "p50_ms": float(np.median(err) * 1e3),
                         "p95_ms": float(np.percentile(err, 95) * 1e3), "max_ms": float(err.max() * 1e3),
                         "p95_jitter_ms": float(np.percentile(jitter, 95) * 1e3),
                         "rate2_duration_ratio": float(ratio), "rate2_received": len(numbers2)})
            print(f"run {r + 1}: {runs[-1]}", file=sys.stderr, flush=True)
        delivery = None
        if args.slow_ms is not None:
            write_bag(tmp / "slow_bag", args.slow_messages, 1000.0)
            delivery = deliver_once(tmp / "slow_bag", args.slow_rate, args.slow_messages, args.slow_ms / 1e3, tmp)
    out = {"messages": args.messages, "bag_seconds": float(recorded[-1]), "runs": runs, "delivery": delivery}
    if runs:
        out["best"] = best = min(runs, key=lambda x: x["p95_ms"])
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    if runs:
        print(f"{args.messages} messages over {recorded[-1]:.2f} s of bag; best of {len(runs)}: "
              f"p50 {best['p50_ms']:.2f} ms, p95 {best['p95_ms']:.2f} ms, max {best['max_ms']:.1f} ms "
              f"(target p95 <= 5 ms; p95 {best['p95_jitter_ms']:.2f} ms about the median latency); --rate 2 duration x{best['rate2_duration_ratio']:.4f} (target 0.5 +- 2 %)")
        for r in runs:
            print(f"  {r}")
    if delivery:
        d = delivery
        print(f"delivery: {d['received']} of {d['messages']} at --rate {args.slow_rate:g} to a subscriber taking "
              f"{args.slow_ms:g} ms a message, in order: {d['in_order']}; replay exit {d['replay_exit']} after "
              f"{d['replay_s']:.1f} s: {d['replay_last_line']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
