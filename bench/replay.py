"""Replay timing of ``snake-head replay`` (issue 12; not a test).

Usage::

    python bench/replay.py [--messages 2000] [--hz 500] [--repeat 3] [--json]

Writes a bag of ``--messages`` numbered joint states at ``--hz`` (irregular: each gap one or
two half periods), replays it with ``snake-head replay`` as a process at rate 1 and at rate 2,
and takes each message's arrival time from the middleware's receive stamp in this script's
subscriber (so this script's own executor delays do not count). Prints, per run: messages
received, p50 / p95 / max of |actual offset − recorded offset| at rate 1 (offsets from the first
message, so the first message's own latency shifts every other one; the p95 about the median
latency is printed too), and the rate-2 duration over the rate-1 duration. The best of ``--repeat`` runs is
reported beside all of them: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from ros_env import isolated_domain, spin_until  # noqa: E402

import rclpy  # noqa: E402
from mcap_ros2._dynamic import serialize_dynamic  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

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
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node("replay_bench", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        got: list[tuple[int, int]] = []
        node.create_subscription(JointState, topics.JOINT_STATES,
                                 lambda m, info: got.append((int(m.position[0]), info["received_timestamp"])),
                                 qos.reliable_qos(10_000))
        proc = subprocess.Popen([SNAKE_HEAD, "replay", str(bag), "--rate", str(rate), "--wait-for-subscribers"],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        spin_until(executor, lambda: proc.poll() is not None and len(got) >= n, 120.0)
        spin_until(executor, lambda: len(got) >= n, 5.0)
        proc.communicate(timeout=30)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    stamps = np.array([t for _, t in got], dtype=np.int64)
    return [k for k, _ in got], (stamps - stamps[0]) * 1e-9


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=2000)
    parser.add_argument("--hz", type=float, default=500.0, help="mean recorded rate is 2/3 of this")
    parser.add_argument("--repeat", type=int, default=3)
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
    best = min(runs, key=lambda x: x["p95_ms"])
    out = {"messages": args.messages, "bag_seconds": float(recorded[-1]), "runs": runs, "best": best}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{args.messages} messages over {recorded[-1]:.2f} s of bag; best of {len(runs)}: "
              f"p50 {best['p50_ms']:.2f} ms, p95 {best['p95_ms']:.2f} ms, max {best['max_ms']:.1f} ms "
              f"(target p95 <= 5 ms; p95 {best['p95_jitter_ms']:.2f} ms about the median latency); --rate 2 duration x{best['rate2_duration_ratio']:.4f} (target 0.5 +- 2 %)")
        for r in runs:
            print(f"  {r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
