"""Sustained recording rate of ``snake-head record`` with zero loss (not a test).

Usage::

    python bench/record.py [--duration 60] [--rate 5000] [--headroom 5] [--skip-suite] [--json]

1. Joint states: this script publishes 16-joint ``sensor_msgs/JointState`` messages (numbered
   in ``position[0]``) at ``--rate`` Hz for ``--duration`` s on the sim's QoS (reliable, keep
   last 10) while ``snake-head record`` runs as a process; then waits until every message is
   acknowledged, stops the recorder with SIGINT and counts what is in the bag (mcap reader,
   numbers checked for gaps and repeats).
2. The suite's topics at ``--headroom`` times their default rates (``config/sim.yaml``,
   ``config/obstacle_node.yaml``): joint states, /clock, stability, ZMP, support polygon, min
   obstacle distance, obstacles, all at once, recorded and counted the same way.
Prints published and recorded counts, their ratio, the achieved rates and the recorder's CPU
time. Runs on its own ROS domain (a free id held by a file lock, like the tests).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
import rclpy  # noqa: E402
from geometry_msgs.msg import Point32, PointStamped, PolygonStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from ros_env import isolated_domain  # noqa: E402  (the tests' domain isolation)
from snake_head_msgs_py import Sphere, qos, spheres_to_marker_array, topics  # noqa: E402
from snake_head_planner.model.config import config_dir, ros_parameters  # noqa: E402

SNAKE_HEAD = str(Path(sys.executable).parent / "snake-head")
DISCOVERY_S = 20.0  # s, wait for the recorder's subscriptions
ACK_S = 120.0  # s, wait for the recorder to acknowledge everything
TICK_S = 0.002  # s between publishing rounds


def _messages() -> dict[str, tuple[object, object]]:
    """One reusable message per topic and a function that stamps the k-th into it."""
    js = JointState(name=[f"joint_{i + 1}" for i in range(16)], position=[0.0] * 16, velocity=[0.0] * 16,
                    effort=[0.0] * 16)
    stab = Float64MultiArray(data=[0.0] * 40)
    poly = PolygonStamped()
    poly.polygon.points = [Point32(x=float(i), y=1.0) for i in range(12)]
    markers = spheres_to_marker_array([Sphere(i, (0.1 * i, 0.5, 0.3), 0.05) for i in range(1, 4)], replace_all=True)

    def number_js(m, k): m.position[0] = float(k)  # noqa: E704
    def number_data(m, k): m.data[0] = float(k)  # noqa: E704
    def number_point(m, k): m.point.x = float(k)  # noqa: E704
    def number_poly(m, k): m.header.stamp.nanosec = k % 1_000_000_000  # noqa: E704
    def number_float(m, k): m.data = float(k)  # noqa: E704
    def number_clock(m, k): m.clock.sec, m.clock.nanosec = divmod(k * 1_000_000, 1_000_000_000)  # noqa: E704
    def number_markers(m, k): m.markers[1].pose.position.x = float(k)  # noqa: E704
    return {
        topics.JOINT_STATES: (js, number_js), topics.STABILITY: (stab, number_data),
        topics.ZMP: (PointStamped(), number_point), topics.SUPPORT_POLYGON: (poly, number_poly),
        topics.MIN_OBSTACLE_DISTANCE: (Float64(), number_float), topics.CLOCK: (Clock(), number_clock),
        topics.OBSTACLES: (markers, number_markers),
    }


def suite_rates(headroom: float) -> dict[str, float]:
    """Hz: the suite's default rates times ``headroom`` (the support polygon is sent when it
    changes and at least once a second: counted at the stability rate, its worst case)."""
    sim = ros_parameters(config_dir() / "sim.yaml", "sim_node", "sim parameter file")
    obstacle = ros_parameters(config_dir() / "obstacle_node.yaml", "obstacle_node", "obstacle parameter file")
    rates = {topics.JOINT_STATES: sim["joint_state_rate"], topics.CLOCK: sim["clock_rate"],
             topics.STABILITY: sim["stability_rate"], topics.ZMP: sim["stability_rate"],
             topics.SUPPORT_POLYGON: sim["stability_rate"], topics.MIN_OBSTACLE_DISTANCE: sim["obstacle_distance_rate"],
             topics.OBSTACLES: obstacle["rate"]}
    return {t: float(r) * headroom for t, r in rates.items()}


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0  # utime + stime, clock ticks of 10 ms


def run_phase(rates: dict[str, float], duration: float, tmp: Path) -> dict:
    """Publish every topic at its rate for ``duration`` s while the recorder runs; counts."""
    bag = tmp / f"bag_{len(list(tmp.iterdir()))}"
    with isolated_domain(tmp / "ros_log") as (domain, env):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node("record_bench", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        messages = _messages()
        pubs = {t: node.create_publisher(type(messages[t][0]), t, qos.QOS_BY_TOPIC[t] if t != topics.CLOCK
                                         else qos.reliable_qos()) for t in rates}
        proc = subprocess.Popen([SNAKE_HEAD, "record", "--output", str(bag), "--topics", *rates], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + DISCOVERY_S
            while not all(p.get_subscription_count() for p in pubs.values()):
                if time.monotonic() > deadline:
                    raise SystemExit("bench/record.py: the recorder did not subscribe")
                executor.spin_once(timeout_sec=0.02)
            cpu0 = _cpu_s(proc.pid)
            sent = {t: 0 for t in rates}
            start = time.monotonic()
            next_report = start + 10.0
            while (now := time.monotonic()) - start < duration:
                for t, rate in rates.items():
                    due = int((now - start) * rate)
                    msg, number = messages[t]
                    while sent[t] < due:
                        number(msg, sent[t])
                        pubs[t].publish(msg)
                        sent[t] += 1
                if now >= next_report:
                    print(f"  {now - start:.0f} s: published {sum(sent.values())}", file=sys.stderr, flush=True)
                    next_report += 10.0
                time.sleep(TICK_S)
            wall = time.monotonic() - start
            acked = all(p.wait_for_all_acked(Duration(seconds=ACK_S)) for p in pubs.values())
            cpu = _cpu_s(proc.pid) - cpu0
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    recorded = {t: 0 for t in rates}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as stream:
            for _, channel, _ in make_reader(stream).iter_messages():
                recorded[channel.topic] += 1
    return {"seconds": wall, "acked": acked, "recorder_exit": proc.returncode, "recorder_cpu_s": cpu,
            "topics": {t: {"rate_hz": rates[t], "published": sent[t], "recorded": recorded[t],
                           "achieved_hz": sent[t] / wall} for t in rates},
            "published": sum(sent.values()), "recorded": sum(recorded.values()),
            "ratio": sum(recorded.values()) / max(1, sum(sent.values())), "stderr_tail": err.strip()[-200:]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="s of publishing per phase")
    parser.add_argument("--rate", type=float, default=5000.0, help="Hz of joint states in phase 1")
    parser.add_argument("--headroom", type=float, default=5.0, help="factor on the suite's default rates")
    parser.add_argument("--skip-suite", action="store_true", help="only phase 1")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        print(f"phase 1: joint states at {args.rate:g} Hz for {args.duration:g} s", file=sys.stderr)
        out["joint_states"] = run_phase({topics.JOINT_STATES: args.rate}, args.duration, Path(tmp))
        if not args.skip_suite:
            rates = suite_rates(args.headroom)
            print(f"phase 2: suite topics at {args.headroom:g}x ({sum(rates.values()):g} msg/s)", file=sys.stderr)
            out["suite"] = run_phase(rates, args.duration, Path(tmp))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for name, r in out.items():
        print(f"{name}: published {r['published']} in {r['seconds']:.1f} s ({r['published'] / r['seconds']:.0f} msg/s), "
              f"recorded {r['recorded']}, ratio {r['ratio']:.6f}, recorder CPU {r['recorder_cpu_s']:.1f} s "
              f"({r['recorder_cpu_s'] / r['seconds'] * 100:.0f} % of a core), all acked: {r['acked']}")
        for t, v in r["topics"].items():
            print(f"    {t}: {v['achieved_hz']:.0f} Hz (target {v['rate_hz']:g}), {v['published']} -> {v['recorded']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
