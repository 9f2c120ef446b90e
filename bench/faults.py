"""The fault table of doc/faults.md: restarts, goal streams, measured-state noise, many spheres.

Starts the sim and planner nodes (``use_sim_time``) on their own ROS domain and prints one table:

* sim restart (kill -9) x N: the next goal is planned from the new sim's state;
* planner kill -9 / restart x N: the sim holds meanwhile, the new planner plans from the
  measured state;
* 100 Hz goals for 10 s, three rounds: the robot reaches the last goal; log lines; planner RSS
  before and after each round;
* 20 goals executed in the sim core, each planned from the measured state: refusals for noise;
* 1,000 and 10,000 far spheres: sim stepping speed relative to none (sim core);
* bad input over DDS (``bounded``): a trajectory at the sim's max_trajectory_points (12,000 points, 10
  min), one above it, one of 100,000 points (and, its floors, the same published where no node
  listens and delivered to another process), 100,000 far spheres, 1,000 NaN joint states with a
  rotating bad index, a sphere creeping into the robot at 10 Hz: for each the largest wall gap
  between the sim's joint states while it is handled, the sim's RSS peak over its idle RSS, the
  nodes' new log lines and statuses, and what became of it;
* with ``--soak MINUTES`` (not in CI): goals every 2 s to random valid poses through the sim:
  node deaths, RSS of both nodes per minute, sim clock drift against the wall clock.

    python bench/faults.py [--rounds 5] [--only restart,planner,stream,sequence,spheres,bounded] [--soak 10] [--json]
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

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from ros_env import isolated_domain  # noqa: E402
from ros_system import FLOOD_FRAME, Graph, System, rss_mb  # noqa: E402
from snake_head_msgs_py import joint_trajectory_to_msg, ns_from_time, qos, topics  # noqa: E402
from snake_head_msgs_py.execution_event import execution_event_from_msg, is_execution_event  # noqa: E402
from snake_head_msgs_py.joint_trajectory import joint_trajectory_from_msg  # noqa: E402
from snake_head_msgs_py.obstacles import Sphere, marker_array_delete_all, spheres_to_marker_array  # noqa: E402
from snake_head_planner.model.kinematics import chain_points  # noqa: E402
from snake_head_planner.model.reasons import ReasonCode  # noqa: E402
from snake_head_planner.model.robot import load_robot  # noqa: E402
from snake_head_planner.motion import trajectory as tj  # noqa: E402
from snake_head_planner.motion.lift import LiftCache  # noqa: E402
from snake_head_planner.motion.plan import plan_head_pose  # noqa: E402
from snake_head_planner.motion.timing import MotionState
from snake_head_sim.core.simulation import Simulation  # noqa: E402
from snake_head_sim.node.sim_params import load_defaults, node_config  # noqa: E402

README_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
GOAL_B = ([-0.35, 0.15, 0.55], [0.0, 1.0, 1.0])
GOALS = [README_GOAL, GOAL_B, ([-0.15, 0.2, 0.25], [0.0, 1.0, 0.0]), ([-0.1, -0.1, 0.55], [0.0, 0.0, 1.0]),
         ([-0.2, 0.05, 0.40], [1.0, 0.0, 0.0])]


def log(text: str) -> None:
    print(f"[faults] {text}", file=sys.stderr, flush=True)


def _planned_trajectory(g: Graph, goal, n_before: int):
    """Plan ``goal`` (retrying a no_state refusal); (status, decoded trajectory or None)."""
    status = g.plan(*goal)
    if status.level != "OK" or not g.spin_until(lambda: len(g.trajectories) > n_before, 20.0):
        return status, None
    return status, joint_trajectory_from_msg(g.trajectories[-1])


def sim_restarts(system: System, n: int) -> dict:
    g, ok, devs = system.graph, 0, []
    for i in range(n):
        status, traj = _planned_trajectory(g, README_GOAL, len(g.trajectories))
        g.spin_for(1.0)
        system.kill("sim")
        last = ns_from_time(g.joint_states[-1].header.stamp)
        system.start_sim()
        g.spin_until(lambda: ns_from_time(g.joint_states[-1].header.stamp) < last, 30.0)
        g.spin_for(0.5)
        measured = g.measured()
        status, traj = _planned_trajectory(g, README_GOAL, len(g.trajectories))  # from rest, as in the issue
        dev = np.inf if traj is None else float(np.abs(traj.positions[0] - measured).max())
        devs.append(dev)
        ok += int(traj is not None and dev <= 0.01)
        log(f"sim restart {i + 1}/{n}: {status.level} {status.message[:80]}, first point {dev:.4f} rad off")
        if traj is None:
            g.spin_for(0.5)
        else:  # its end in sim time: a slow sim just takes longer
            g.spin_until_trajectory_end(g.trajectories[-1], 0.5)
    return {"ok": ok, "n": n, "max_first_point_rad": max(devs)}


def planner_restarts(system: System, n: int) -> dict:
    g, ok, devs, held = system.graph, 0, [], []
    for i in range(n):
        status, traj = _planned_trajectory(g, GOALS[i % 3], len(g.trajectories))
        if traj is None:
            g.spin_for(0.5)
        else:
            g.spin_until_trajectory_end(g.trajectories[-1], 0.5)
        system.kill("planner")
        before, k0 = g.measured(), g.n_joint_states
        g.spin_for(2.0)
        dead = g.joint_states_since(k0)
        held.append(max(float(np.abs(np.array(m.position) - before).max()) for m in dead))
        system.start_planner()
        measured = g.measured()
        status, traj = _planned_trajectory(g, GOALS[(i + 1) % 3], len(g.trajectories))
        dev = np.inf if traj is None else float(np.abs(traj.positions[0] - measured).max())
        devs.append(dev)
        ok += int(traj is not None and dev <= 0.01)
        log(f"planner restart {i + 1}/{n}: sim moved {held[-1]:.4f} rad while it was dead, new plan "
            f"{status.level}, first point {dev:.4f} rad off")
    return {"ok": ok, "n": n, "max_first_point_rad": max(devs), "max_drift_while_dead_rad": max(held)}


def goal_stream(system: System, robot, seconds: float, rate: float, rounds: int) -> dict:
    g, out = system.graph, {"rss_mb": [rss_mb(system.planner.pid)], "rounds": []}
    for r in range(rounds):
        a, b = (np.array(README_GOAL[0]), np.array(GOAL_B[0]))[:: 1 if r % 2 == 0 else -1]
        lines0, n0, start, k, first = len(system.planner_log().splitlines()), len(g.trajectories), time.monotonic(), 0, None
        ids = []
        while (now := time.monotonic() - start) < seconds:
            if now >= k / rate:
                ids.append(g.send_goal(a + (b - a) * min(now / (0.6 * seconds), 1.0), README_GOAL[1]))
                k += 1
            if first is None and len(g.trajectories) > n0:
                first = now
            g.executor.spin_once(timeout_sec=0.002)
        during = len(g.trajectories) - n0
        last = g.status_for(ids[-1], 30.0)
        g.spin_until_trajectory_end(g.trajectories[-1], 1.5)
        tip_error = float(np.linalg.norm(chain_points(robot, g.measured())[-1] - b))
        lines = len(system.planner_log().splitlines()) - lines0
        out["rss_mb"].append(rss_mb(system.planner.pid))
        out["rounds"].append({"goals": k, "first_motion_s": first, "trajectories_during": during,
                              "last_goal": last.level, "tip_error_m": tip_error, "log_lines": lines})
        log(f"stream round {r + 1}: {k} goals, first motion {first} s, {during} trajectories during it, last goal "
            f"{last.level}, tip {tip_error * 1e3:.1f} mm from it, {lines} log lines, RSS {out['rss_mb'][-1]:.1f} MB")
    return out


def executed_sequence(robot, n: int = 20) -> dict:
    config = tj.TrajectoryConfig()
    acceptance, noise, planned = config.acceptance(robot), 0, 0
    lifts = LiftCache(robot)
    with Simulation(robot, node_config(load_defaults()).sim) as sim:
        sim.step(500)
        for k in range(n):
            js, sample = sim.joint_states(), sim.stability()
            start = MotionState(js.positions, js.velocities, np.zeros(robot.n_joints))
            result = tj.plan_trajectory(robot, start, *GOALS[k % len(GOALS)], config, None, acceptance, lifts)
            if not result.ok:
                noise += int(result.reason_code in (ReasonCode.GROUND, ReasonCode.UNSTABLE) and sample.stable)
                log(f"sequence goal {k + 1}: refused ({result.reason_code}) {result.reason}")
                continue
            planned += 1
            t = result.trajectory
            sim.accept_trajectory(robot.joint_names, t.times, t.positions, t.velocities, t.accelerations)
            sim.step(int(round((t.duration + 0.8) / sim.params.world.time_step)))
    return {"planned": planned, "n": n, "noise_refusals": noise}


def sphere_speed(robot, counts=(1000, 10000), steps: int = 2000) -> dict:
    base = node_config(load_defaults()).sim
    params = type(base)(**{**base.__dict__, "max_obstacles": max(counts)})
    rng = np.random.default_rng(0)
    out = {}

    def steps_per_s(spheres, cull: bool) -> float:
        with Simulation(robot, params) as sim:
            sim.step(200)
            if spheres:
                sim.set_obstacles(spheres)
                if not cull:
                    sim.world.set_spheres(spheres)  # every sphere in the physics, for reference
            t0 = time.perf_counter()
            sim.step(steps)
            return steps / (time.perf_counter() - t0)

    bare = steps_per_s({}, True)
    for n in counts:
        centres = rng.uniform(-30.0, 30.0, (n, 3)) + np.array([0.0, 0.0, 30.5])  # all above and around, far
        centres[:, 2] = np.abs(centres[:, 2]) + 2.0
        spheres = {i: (c, 0.05) for i, c in enumerate(centres)}
        out[n] = {"culled": steps_per_s(spheres, True) / bare, "all_in_physics": steps_per_s(spheres, False) / bare}
        log(f"{n} spheres: {out[n]['culled']:.2f}x culled, {out[n]['all_in_physics']:.2f}x all in the physics")
    return {"bare_steps_per_s": bare, "ratios": out}


# a bare rclpy process: a 10 ms timer and a raw subscription to "unheard_joint_trajectory" whose
# callback only notes the size; 2 s after the first message it writes to the file argv[1] the
# size, its own largest timer gap (ms) and the rise of its peak RSS (MB): what rclpy's take of the
# message costs any process, the floor of the sim's row
_LISTENER = """
import pathlib, sys, time, rclpy
from trajectory_msgs.msg import JointTrajectory
from snake_head_msgs_py import qos
def hwm():
    return int(next(l for l in open("/proc/self/status") if l.startswith("VmHWM")).split()[1]) / 1024
rclpy.init()
node = rclpy.create_node("faults_listener")
out, got, ticks = pathlib.Path(sys.argv[1]), [], [time.monotonic()]
node.create_timer(0.01, lambda: ticks.append(time.monotonic()))
node.create_subscription(JointTrajectory, "unheard_joint_trajectory", lambda data: got.append((time.monotonic(), len(data))),
                         qos.JOINT_TRAJECTORY_QOS, raw=True)
for _ in range(100):
    rclpy.spin_once(node, timeout_sec=0.01)
base, ticks[:] = hwm(), [time.monotonic()]
while not got or time.monotonic() < got[0][0] + 2.0:
    rclpy.spin_once(node, timeout_sec=0.01)
gap = max(b - a for a, b in zip(ticks, ticks[1:]))
out.write_text(f"{got[0][1]} bytes, its own timer gap {gap * 1e3:.0f} ms, peak RSS +{hwm() - base:.0f} MB")
"""

_PROBE_SETTLE_S = 3.0  # s watched after a probe's outcome: a stall that follows it counts too


def _probe(system: System, label: str, send, outcome, timeout: float = 120.0) -> dict:
    """Send one bad input (``send()``) and watch until ``outcome()`` says what became of it (a
    string; None while undecided), then ``_PROBE_SETTLE_S`` more: the largest wall gap between
    joint states, the sim's RSS peak over its RSS before, the new log lines of both nodes."""
    g = system.graph
    sim_lines, planner_lines = len(system.sim_log().splitlines()), len(system.planner_log().splitlines())
    statuses = len(g.statuses)
    idle = rss_mb(system.sim.pid)
    peak, start, result, next_rss = idle, time.monotonic(), None, 0.0
    wall = time.time_ns()
    quiet = g.largest_gap(wall - 3_000_000_000, wall)  # the sim's own gaps just before, for scale
    send()
    sent = time.monotonic()
    while True:
        now = time.monotonic()
        if now >= next_rss:
            peak, next_rss = max(peak, rss_mb(system.sim.pid)), now + 0.02
        if result is None:
            result = outcome()
            decided = now
            if result is None and now - sent > timeout:
                result = f"no outcome within {timeout:.0f} s"
        if result is not None and now - decided >= _PROBE_SETTLE_S:
            break
        g.executor.spin_once(timeout_sec=0.005)
    gap = g.largest_gap(wall)
    new = {"sim": system.sim_log().splitlines()[sim_lines:], "planner": system.planner_log().splitlines()[planner_lines:]}
    # the sim's lag warning (at most one per 5 s) says the busy machine is slow, not the probe
    new = {k: [line for line in v if line.strip() and "pybullet build time" not in line
               and "cannot keep real-time factor" not in line] for k, v in new.items()}
    out = {"probe": label, "gap_s": gap, "quiet_gap_s": quiet, "send_s": sent - start, "rss_idle_mb": idle,
           "rss_peak_mb": peak,
           "log_lines": {k: len(v) for k, v in new.items()}, "statuses": len(g.statuses) - statuses,
           "outcome": result, "first_lines": {k: v[0][:160] for k, v in new.items() if v},
           "alive": {"sim": system.sim.poll() is None, "planner": system.planner.poll() is None}}
    log(f"{label}: gap {gap * 1e3:.0f} ms (before it {quiet * 1e3:.0f} ms), RSS +{peak - idle:.1f} MB, lines {out['log_lines']}, statuses "
        f"{out['statuses']}, {result}")
    return out


def bounded_input(system: System, robot) -> list[dict]:
    """The bad-input probes of the module docstring, one after another on one sim and planner."""
    g = system.graph
    events: list = []
    g.node.create_subscription(DiagnosticStatus, topics.SIM_STATUS, lambda m: events.append(
        execution_event_from_msg(m)) if is_execution_event(m) else None, qos.SIM_STATUS_QOS)
    obstacles = g.node.create_publisher(MarkerArray, topics.OBSTACLES, qos.OBSTACLES_QOS)
    states = g.node.create_publisher(JointState, topics.JOINT_STATES, qos.JOINT_STATES_QOS)
    g.spin_until(lambda: obstacles.get_subscription_count() >= 2 and states.get_subscription_count() >= 1, 30.0)
    g.spin_for(1.0)
    names, results = list(robot.joint_names), []

    def holding(n: int):
        """n points 50 ms apart holding the measured pose, starting 0.5 s from now (sim time)."""
        stamp = g.sim_ns() + 500_000_000
        q = np.tile(g.measured(), (n, 1))
        return joint_trajectory_to_msg(names, 0.05 * np.arange(1, n + 1), q, np.zeros_like(q), np.zeros_like(q),
                                       stamp), stamp

    def trajectory(n: int):
        """:func:`holding`'s message, sent; its answer on sim_status."""
        msg, stamp = holding(n)
        n0 = len(events)
        answer = lambda: next((f"{e.event}: {e.message[:110]}" for e in events[n0:]  # noqa: E731
                               if e.trajectory_stamp_ns == stamp and e.event in ("accepted", "refused")), None)
        return (lambda: g.trajectory_pub.publish(msg)), answer

    for label, n in (("trajectory at the cap (12,000 points, 10 min)", 12_000),
                     ("trajectory above the cap (12,001 points)", 12_001),
                     ("trajectory of 100,000 points (40 MB)", 100_000)):
        results.append(_probe(system, label, *trajectory(n)))
    # the floors of the row above: the same message published where no node listens (the sender's
    # serialization alone), and delivered to another process that only takes it (what moving 40 MB
    # between two other processes costs the sim; what the take costs that process, _LISTENER)
    big, _ = holding(100_000)
    unheard = g.node.create_publisher(JointTrajectory, "unheard_joint_trajectory", qos.JOINT_TRAJECTORY_QOS)
    results.append(_probe(system, "the 40 MB trajectory where no node listens (floor)", lambda: unheard.publish(big),
                          lambda: "published"))
    got = system.tmp / "listener_got"
    listener = subprocess.Popen([sys.executable, "-c", _LISTENER, str(got)], env=system.env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        g.spin_until(lambda: unheard.get_subscription_count() >= 1, 30.0)
        g.spin_for(1.0)
        results.append(_probe(system, "the 40 MB trajectory to another process (floor)", lambda: unheard.publish(big),
                              lambda: f"a bare rclpy listener took {got.read_text()}" if got.exists() else None))
    finally:
        listener.kill()
        listener.wait(timeout=20)

    rng = np.random.default_rng(0)
    centres = rng.uniform(-30.0, 30.0, (100_000, 3))
    centres[:, 2] = np.abs(centres[:, 2]) + 30.0
    far = spheres_to_marker_array([Sphere(i, c, 0.05) for i, c in enumerate(centres)], replace_all=True)
    n0 = len(g.statuses)
    results.append(_probe(system, "100,000 far spheres", lambda: obstacles.publish(far), lambda: next(
        (f"planner: {s.message[:110]}" for s in g.statuses[n0:] if s.message.startswith("obstacles")), None)))

    def nan_flood():
        for i in range(1000):
            q = [0.0] * len(names)
            q[i % len(names)] = float("nan")
            states.publish(JointState(header=Header(frame_id=FLOOD_FRAME), name=names, position=q))
            g.executor.spin_once(timeout_sec=0)

    n1 = len(g.statuses)
    results.append(_probe(system, "1,000 NaN joint states, rotating bad index", nan_flood, lambda: (
        f"{sum(s.message.startswith('joint states refused') for s in g.statuses[n1:])} refusal statuses")))

    link = chain_points(robot, g.measured())[5]  # a base joint lying on the ground

    def creep():
        for k in range(50):  # 10 Hz for 5 s, from 0.25 m above the joint into it
            centre = link + np.array([0.0, 0.0, 0.25 - 0.25 * k / 49])
            obstacles.publish(spheres_to_marker_array([Sphere(900, centre, 0.05)], replace_all=True))
            g.spin_for(0.1)

    n2 = len(g.statuses)
    results.append(_probe(system, "a sphere creeping into the robot at 10 Hz (50 sets)", creep, lambda: (
        f"{sum(s.message.startswith('obstacles') for s in g.statuses[n2:])} obstacle refusal statuses")))
    obstacles.publish(marker_array_delete_all())
    g.spin_for(1.0)
    return results


def _random_goals(robot, n: int, seed: int = 1) -> list:
    rng, goals = np.random.default_rng(seed), []
    while len(goals) < n:
        position = rng.uniform([-0.35, -0.1, 0.25], [0.0, 0.25, 0.55])
        tangent = rng.normal(size=3)
        tangent[2] = abs(tangent[2])
        if plan_head_pose(robot, position, tangent).ok:
            goals.append((position.tolist(), (tangent / np.linalg.norm(tangent)).tolist()))
    return goals


def soak(system: System, robot, minutes: float) -> dict:
    g, goals = system.graph, _random_goals(robot, 40)
    start, wall0, sim0 = time.monotonic(), time.monotonic(), ns_from_time(g.joint_states[-1].header.stamp)
    rss = {"sim": [rss_mb(system.sim.pid)], "planner": [rss_mb(system.planner.pid)]}
    k, outcomes = 0, {}
    while time.monotonic() - start < minutes * 60.0:
        status = g.status_for(g.send_goal(*goals[k % len(goals)]))
        key = status.values.get("reason_code") or "planned"
        outcomes[key] = outcomes.get(key, 0) + 1
        k += 1
        g.spin_until(lambda: time.monotonic() - start >= 2.0 * k, 5.0)
        if k % 30 == 0:
            rss["sim"].append(rss_mb(system.sim.pid))
            rss["planner"].append(rss_mb(system.planner.pid))
            log(f"soak {k * 2 / 60:.0f} min: {outcomes}, RSS sim {rss['sim'][-1]:.1f} planner {rss['planner'][-1]:.1f} MB")
        if system.sim.poll() is not None or system.planner.poll() is not None:
            break
    sim_s = (ns_from_time(g.joint_states[-1].header.stamp) - sim0) * 1e-9
    drift = sim_s / (time.monotonic() - wall0) - 1.0
    deaths = int(system.sim.poll() is not None) + int(system.planner.poll() is not None)
    # rss[n][m] is the RSS after minute m (rss[n][0] before the soak)
    growth = {n: max(v[1:]) - min(v[1:]) if len(v) > 2 else float("nan") for n, v in rss.items()}
    later = {n: max(v[2:]) - min(v[2:]) if len(v) > 3 else float("nan") for n, v in rss.items()}
    return {"goals": k, "outcomes": outcomes, "deaths": deaths, "rss_mb": rss, "rss_range_after_1_min_mb": growth,
            "rss_range_after_2_min_mb": later, "sim_clock_drift": drift}


def _table(results: dict) -> str:
    rows = [("check", "target", "result")]
    if "restart" in results:
        r = results["restart"]
        rows.append((f"sim restart x{r['n']}: next goal from the new state", f"{r['n']}/{r['n']}, <= 0.01 rad",
                     f"{r['ok']}/{r['n']}, max {r['max_first_point_rad']:.4f} rad"))
    if "planner" in results:
        r = results["planner"]
        rows.append((f"planner kill -9/restart x{r['n']}", "sim holds; plan from measured",
                     f"{r['ok']}/{r['n']}, first point <= {r['max_first_point_rad']:.4f} rad, sim moved "
                     f"<= {r['max_drift_while_dead_rad']:.4f} rad while it was dead"))
    if "stream" in results:
        r, rss = results["stream"], results["stream"]["rss_mb"]
        worst = max(x["tip_error_m"] for x in r["rounds"])
        rows.append(("100 Hz goals 10 s x3: last goal reached", "tip < 2 cm", f"max {worst * 1e3:.1f} mm"))
        rows.append(("  first motion / log lines per round", "during the stream / few",
                     ", ".join(f"{x['first_motion_s']:.2f} s / {x['log_lines']}" for x in r["rounds"])))
        rows.append(("  planner RSS per round (MB)", "<= 1 MB after round 1",
                     " -> ".join(f"{v:.1f}" for v in rss) + f" (+{rss[-1] - rss[1]:.2f} after round 1)"))
    if "sequence" in results:
        r = results["sequence"]
        rows.append((f"{r['n']}-goal executed sequence", "0 noise refusals",
                     f"{r['noise_refusals']} noise refusals, {r['planned']}/{r['n']} planned"))
    if "spheres" in results:
        for n, r in results["spheres"]["ratios"].items():
            rows.append((f"{n} far spheres: sim speed", ">= 0.9x" if int(n) <= 1000 else "-",
                         f"{r['culled']:.2f}x (all in pybullet: {r['all_in_physics']:.2f}x)"))
    for r in results.get("bounded", []):
        rows.append((r["probe"], "gap <= 100 ms, RSS +50 MB, a line",
                     f"gap {r['gap_s'] * 1e3:.0f} ms (quiet {r['quiet_gap_s'] * 1e3:.0f} ms), RSS +{r['rss_peak_mb'] - r['rss_idle_mb']:.0f} MB, lines sim "
                     f"{r['log_lines']['sim']} / planner {r['log_lines']['planner']}, {r['statuses']} statuses; "
                     f"{r['outcome']}"))
    if "soak" in results:
        r = results["soak"]
        rows.append((f"soak {r['goals']} goals", "no death, RSS flat 5 MB, drift < 1 %",
                     f"{r['deaths']} deaths, RSS range sim {r['rss_range_after_1_min_mb']['sim']:.1f} / planner "
                     f"{r['rss_range_after_1_min_mb']['planner']:.1f} MB (after minute 2: "
                     f"{r['rss_range_after_2_min_mb']['sim']:.1f} / {r['rss_range_after_2_min_mb']['planner']:.1f} MB), "
                     f"drift {r['sim_clock_drift'] * 100:+.2f} %"))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    return "\n".join(" | ".join(c.ljust(w) for c, w in zip(row, widths)) for row in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="sim and planner restarts each")
    parser.add_argument("--only", default="restart,planner,stream,sequence,spheres,bounded")
    parser.add_argument("--soak", type=float, default=0.0, help="minutes of soak (0: none)")
    parser.add_argument("--logs", help="keep the node logs in this folder (default: a temporary one)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    only, robot, results = set(args.only.split(",")), load_robot(), {}
    with tempfile.TemporaryDirectory() as scratch, isolated_domain(Path(args.logs or scratch) / "ros_log") as (domain, env):
        tmp = args.logs or scratch
        Path(tmp).mkdir(parents=True, exist_ok=True)
        graph = Graph(domain)
        system = System(env, Path(tmp), graph)
        try:
            if only & {"restart", "planner", "stream", "bounded"} or args.soak:
                system.start_sim()
                system.start_planner()
            if "restart" in only:
                results["restart"] = sim_restarts(system, args.rounds)
            if "planner" in only:
                results["planner"] = planner_restarts(system, args.rounds)
            if "stream" in only:
                results["stream"] = goal_stream(system, robot, 10.0, 100.0, 3)
            if "bounded" in only:
                results["bounded"] = bounded_input(system, robot)
            if args.soak:
                results["soak"] = soak(system, robot, args.soak)
        finally:
            system.close()
            graph.close()
    if "sequence" in only:
        results["sequence"] = executed_sequence(robot)
    if "spheres" in only:
        results["spheres"] = sphere_speed(robot)
    print(json.dumps(results, indent=2, default=float) if args.json else _table(results))


if __name__ == "__main__":
    main()
