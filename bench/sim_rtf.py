"""Real-time factor of the sim: sim_node with all topics vs bare stepping, and drift at rtf = 1.

Usage::

    python bench/sim_rtf.py [--sim-seconds 10] [--repeat 3] [--duration 60] [--skip-drift]
                            [--node-param NAME:=VALUE ...] [--baseline-src DIR] [--bare-sphere] [--json]

1. Bare: :class:`snake_head_sim.core.simulation.Simulation` (same URDF, same controller, no ROS, no
   stability or contact work) tracks a head raise A -> B -> A for ``--sim-seconds`` of sim time;
   RTF = sim time / wall time. No obstacle by default; ``--bare-sphere`` puts the node run's
   sphere into its physics too (pybullet's own cost of that body on both sides of the ratio).
2. Node: ``sim_node`` as a process with ``real_time_factor`` 0, every output published to this
   script's subscribers (joint states, stability, ZMP, support polygon, min obstacle distance
   with one sphere, /clock; raw subscriptions, so this process spends no CPU decoding them),
   tracking the same head raise; RTF from /clock stamps against the wall clock.
   Bare and node runs alternate ``--repeat`` times and the best of each is compared, so a
   change in the machine's load hits both; the CPU-time ratio (sim s per CPU s of the node
   process, all threads, vs the bare loop) is printed beside the wall-clock ratio, and so is
   the median of the ratios of each bare/node pair (runs next to each other in time).
   The bare run also times pybullet's own stepping inside it (``SnakeWorld.step``:
   setJointMotorControlArray + stepSimulation): the share of the bare loop that no Python work
   around it can take back.
4. ``--baseline-src DIR`` (optional): a second sim_node from another checkout's ``src/`` (e.g.
   ``git worktree add`` or ``git archive`` of main), its three packages put ahead of the
   installed ones on PYTHONPATH, in the same alternation: before/after in one run.
3. Drift: ``sim_node`` with ``real_time_factor`` 1.0 for ``--duration`` wall seconds;
   drift = (sim elapsed - wall elapsed) / wall elapsed, from /clock.

Runs on its own ROS domain (a free id in 1..101 held by a file lock).
"""

from __future__ import annotations

import argparse
import dataclasses
import fcntl
import json
import os
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from ros_env import spin_until, stop_process  # noqa: E402  (the tests' child-node helpers)

POSE_A = [0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, -0.2212,
          1.3421, 0.0893, 0.4615, 0.6459, 0.6898, 0.5178, 0.2455, 0.1431]
POSE_B = [0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, 0.1299,
          1.5647, 0.0939, 0.1883, 0.3155, 0.2582, 0.7118, 0.3068, 0.4375]
NS = 1_000_000_000
DISCOVERY_S = 10.0  # s, wait for the node's endpoints to match
SPHERE_ID, SPHERE_CENTRE, SPHERE_RADIUS = 1, (-0.2, 0.3, 0.3), 0.05  # the node run's one obstacle, m


def _raise_points(sim_seconds: float):
    """Minimum-jerk head raise A -> B -> A over ``sim_seconds`` (times, positions, velocities)."""
    a, b = np.array(POSE_A), np.array(POSE_B)
    half = 0.5 * sim_seconds
    t = np.linspace(0.0, half, 11)[1:]
    s = t / half
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / half
    up, down = a + np.outer(shape, b - a), b + np.outer(shape, a - b)
    return (np.concatenate((t, half + t)), np.vstack((up, down)),
            np.vstack((np.outer(rate, b - a), np.outer(rate, a - b))))


def bare_rtf(sim_seconds: float, sphere: bool = False) -> dict:
    """Step the Simulation without ROS and without stability work; RTF by wall and CPU time.
    ``sphere``: with the node run's sphere in the physics (no distance worked out: pybullet's
    broadphase and contact pass over one more body, as in the node run)."""
    from snake_head_planner.model.robot import load_robot
    from snake_head_sim.core.simulation import Simulation
    from snake_head_sim.node.sim_params import load_defaults, node_config

    robot = load_robot()
    params = dataclasses.replace(node_config(load_defaults()).sim, stability_period=0)  # physics + controller
    with Simulation(robot, params, q0=np.array(POSE_A)) as sim:
        times, pos, vel = _raise_points(sim_seconds)
        sim.accept_trajectory(robot.joint_names, times, pos, vel)
        if sphere:
            sim.set_obstacles({SPHERE_ID: (SPHERE_CENTRE, SPHERE_RADIUS)})
        steps = int(round(sim_seconds / params.world.time_step))
        world_step, in_pybullet = sim.world.step, [0]

        def timed_step(torques):
            t0 = time.thread_time_ns()
            world_step(torques)
            in_pybullet[0] += time.thread_time_ns() - t0

        sim.world.step = timed_step
        start, cpu = time.perf_counter(), time.process_time()
        sim.step(steps)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        err = np.degrees(np.abs(sim.joint_states().positions - np.array(POSE_A))).max()
    pybullet_s = in_pybullet[0] * 1e-9
    return {"sim_s": sim_seconds, "wall_s": wall, "cpu_s": cpu, "rtf": sim_seconds / wall,
            "sim_per_cpu_s": sim_seconds / cpu, "final_error_deg": float(err),
            "pybullet_step_cpu_s": pybullet_s, "pybullet_share": pybullet_s / cpu,
            "us_per_step_cpu": 1e6 * cpu / steps, "pybullet_us_per_step_cpu": 1e6 * pybullet_s / steps}


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` (all its threads), s, from /proc."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _domain_lock():
    start = os.getpid() % 101
    for k in range(101):
        domain = 1 + (start + k) % 101
        handle = open(f"/tmp/snake_head_ros_domain_{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError("no free ROS domain id in 1..101")


class _Graph:
    """This script's node: subscribes to every sim output, publishes trajectory and obstacle."""

    def __init__(self, domain: int, pid: int) -> None:
        import rclpy
        from geometry_msgs.msg import PointStamped, PolygonStamped
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory
        from visualization_msgs.msg import MarkerArray

        from snake_head_msgs_py import qos, topics

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("sim_rtf_bench", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.pid = pid
        self.clock: list[tuple[float, int, float]] = []  # (wall s, sim ns, node CPU s)
        self.counts = {name: 0 for name in ("joint_states", "stability", "zmp", "support_polygon", "distance")}

        def counter(key):
            def cb(_raw):
                self.counts[key] += 1
            return cb

        # Raw (serialized) subscriptions: the node really publishes to a remote reader, but this
        # process does not spend the shared CPUs decoding thousands of messages a second.
        n = self.node
        n.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.CLOCK_QOS, raw=True)
        n.create_subscription(JointState, topics.JOINT_STATES, counter("joint_states"), qos.JOINT_STATES_QOS, raw=True)
        n.create_subscription(Float64MultiArray, topics.STABILITY, counter("stability"), qos.STABILITY_QOS, raw=True)
        n.create_subscription(PointStamped, topics.ZMP, counter("zmp"), qos.ZMP_QOS, raw=True)
        n.create_subscription(
            PolygonStamped, topics.SUPPORT_POLYGON, counter("support_polygon"), qos.SUPPORT_POLYGON_QOS, raw=True
        )
        n.create_subscription(
            Float64, topics.MIN_OBSTACLE_DISTANCE, counter("distance"), qos.MIN_OBSTACLE_DISTANCE_QOS, raw=True
        )
        self.trajectory = n.create_publisher(JointTrajectory, topics.JOINT_TRAJECTORY, qos.JOINT_TRAJECTORY_QOS)
        self.obstacles = n.create_publisher(MarkerArray, topics.OBSTACLES, qos.OBSTACLES_QOS)

    def _on_clock(self, raw: bytes) -> None:
        # CDR: 4-byte encapsulation header, then builtin_interfaces/Time {int32 sec, uint32 nanosec}.
        sec, nanosec = struct.unpack_from("<iI" if raw[1] == 1 else ">iI", raw, 4)
        self.clock.append((time.monotonic(), sec * NS + nanosec, _cpu_seconds(self.pid)))

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def _run_node(
    domain: int, rtf: float, log_dir: str, seconds: float, sim_span: float | None, extra: list[str],
    src: str | None = None,
) -> dict:
    """Start sim_node (from the checkout ``src`` when given), feed it the head raise and a
    sphere, and time its clock."""
    from snake_head_msgs_py import Sphere, joint_trajectory_to_msg, spheres_to_marker_array

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=log_dir)
    if src is not None:
        packages = [str(Path(src) / name) for name in ("snake_head_msgs_py", "snake_head_planner", "snake_head_sim")]
        env["PYTHONPATH"] = os.pathsep.join(packages + [p for p in [env.get("PYTHONPATH")] if p])
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    q0 = "[" + ",".join(repr(v) for v in POSE_A) + "]"
    log = open(os.path.join(log_dir, f"sim_node_rtf{rtf:g}.log"), "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "snake_head_sim.node.sim_node", "--ros-args",
         "-p", f"real_time_factor:={rtf}", "-p", f"initial_joint_positions:={q0}",
         *[arg for p in extra for arg in ("-p", p)]],
        env=env, stdout=log, stderr=subprocess.STDOUT,
    )
    graph = None
    try:
        graph = _Graph(domain, proc.pid)
        if not graph.spin_until(lambda: graph.clock and graph.trajectory.get_subscription_count() > 0, DISCOVERY_S * 2):
            raise RuntimeError("sim_node did not come up (see its log)")
        sphere = Sphere(id=SPHERE_ID, centre=SPHERE_CENTRE, radius=SPHERE_RADIUS)  # beside the raised head, never touched
        graph.obstacles.publish(spheres_to_marker_array([sphere], replace_all=True))
        span = sim_span if sim_span is not None else seconds
        times, pos, vel = _raise_points(span)
        graph.trajectory.publish(joint_trajectory_to_msg([f"joint_{i}" for i in range(1, 17)], times, pos, vel))
        graph.clock.clear()
        graph.spin_until(lambda: len(graph.clock) > 0, 5.0)
        if sim_span is not None:
            first = graph.clock[0][1]
            graph.spin_until(lambda: graph.clock[-1][1] - first >= sim_span * NS, 10.0 * sim_span + 30.0)
        else:
            start = time.monotonic()
            graph.spin_until(lambda: time.monotonic() - start >= seconds, seconds + 10.0)
        (w0, s0, c0), (w1, s1, c1) = graph.clock[0], graph.clock[-1]
        wall, sim, cpu = w1 - w0, (s1 - s0) / NS, c1 - c0
        return {"real_time_factor": rtf, "sim_s": sim, "wall_s": wall, "cpu_s": cpu, "rtf": sim / wall,
                "sim_per_cpu_s": sim / cpu, "drift": (sim - wall) / wall, "messages": dict(graph.counts)}
    finally:
        if graph is not None:
            graph.close()
        stop_process(proc)
        log.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=10.0, help="sim time of the RTF runs, s")
    parser.add_argument("--duration", type=float, default=60.0, help="wall time of the drift run at rtf 1, s")
    parser.add_argument("--repeat", type=int, default=3, help="alternating bare/node runs (best of each)")
    parser.add_argument("--skip-drift", action="store_true", help="only measure the RTF ratio")
    parser.add_argument("--node-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="extra sim_node parameter (repeatable), e.g. clock_rate:=1000.0")
    parser.add_argument("--baseline-src", metavar="DIR",
                        help="also run the sim_node of another checkout's src/ directory, alternated with the others")
    parser.add_argument("--bare-sphere", action="store_true",
                        help="the bare loop carries the node run's sphere in its physics too (like with like)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    domain, lock = _domain_lock()
    result: dict = {"ros_domain_id": domain, "bare_sphere": args.bare_sphere}
    with tempfile.TemporaryDirectory(prefix="sim_rtf_") as log_dir:
        try:
            # Alternate bare and node runs so that a change in the machine's load hits both.
            bare, node, baseline = [], [], []
            for _ in range(args.repeat):
                bare.append(bare_rtf(args.sim_seconds, args.bare_sphere))
                node.append(_run_node(domain, 0.0, log_dir, 0.0, args.sim_seconds, args.node_param))
                if args.baseline_src:
                    baseline.append(_run_node(domain, 0.0, log_dir, 0.0, args.sim_seconds, args.node_param,
                                              args.baseline_src))
            result["bare_runs"], result["node_runs"] = bare, node
            result["bare"] = max(bare, key=lambda r: r["rtf"])
            variants = {"node": node, "baseline": baseline} if baseline else {"node": node}
            for key, runs in variants.items():
                if key == "baseline":
                    result["baseline_runs"] = runs
                result[key] = max(runs, key=lambda r: r["rtf"])
                prefix = "" if key == "node" else "baseline_"
                result[prefix + "ratio"] = result[key]["rtf"] / result["bare"]["rtf"]
                result[prefix + "cpu_ratio"] = (
                    max(r["sim_per_cpu_s"] for r in runs) / max(r["sim_per_cpu_s"] for r in bare)
                )
                result[prefix + "pair_ratio_median"] = float(np.median([n["rtf"] / b["rtf"] for n, b in zip(runs, bare)]))
                result[prefix + "pair_cpu_ratio_median"] = float(
                    np.median([n["sim_per_cpu_s"] / b["sim_per_cpu_s"] for n, b in zip(runs, bare)]))
            if not args.skip_drift:
                result["drift_rtf1"] = _run_node(domain, 1.0, log_dir, args.duration, None, args.node_param)
        finally:
            lock.close()
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        bare, node = result["bare"], result["node"]
        share = np.median([r["pybullet_share"] for r in result["bare_runs"]])
        per_step = np.median([r["us_per_step_cpu"] for r in result["bare_runs"]])
        in_pybullet = np.median([r["pybullet_us_per_step_cpu"] for r in result["bare_runs"]])
        print(f"bare stepping{' (+ sphere)' if args.bare_sphere else ''} : RTF {bare['rtf']:.2f} (best of {args.repeat}), {bare['sim_per_cpu_s']:.2f} sim s per CPU s;"
              f" {per_step:.0f} us CPU a step, {in_pybullet:.0f} us of it in pybullet's step ({100 * share:.1f} %)")
        for key, label in (("node", "sim_node"), ("baseline", "baseline")):
            if key not in result:
                continue
            n, prefix = result[key], "" if key == "node" else "baseline_"
            print(f"{label} rtf=0: RTF {n['rtf']:.2f} (best of {args.repeat}), {n['sim_per_cpu_s']:.2f} sim s per CPU s,"
                  f" all topics, messages {n['messages']}")
            print(f"ratio {label}/bare: wall {result[prefix + 'ratio']:.3f}, CPU {result[prefix + 'cpu_ratio']:.3f}"
                  f" (best of each); median of pairs: wall {result[prefix + 'pair_ratio_median']:.3f},"
                  f" CPU {result[prefix + 'pair_cpu_ratio_median']:.3f} (target >= 0.85)")
        if "drift_rtf1" in result:
            d = result["drift_rtf1"]
            print(f"sim_node rtf=1: {d['sim_s']:.3f} s sim in {d['wall_s']:.3f} s wall, drift {100 * d['drift']:+.3f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
