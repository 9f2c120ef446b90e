"""Soak: planner and robot agree. Goals every 2 s through the whole suite for minutes, counted
against the execution contract (``snake_head_msgs_py.execution_event``, the planner's plan statuses).

Starts sim_node (at ``--rtf``), planner_node (``use_sim_time``), obstacle_node
(``bench/soak_obstacles.yaml``: the paper's spheres, two of them moving slowly) and recorder_node
(unless ``--no-recorder``) on an isolated ROS domain, and with ``--busy`` two CPU-bound processes
beside them; sends a goal every 2 s (wall) from a fixed seeded set of goals, each valid against
every sampled position of the moving spheres; after the last one waits (in sim time, with a wall
cap) until the robot's motions have ended, then counts from the plan statuses
(``/snake_head/plan_status``) and from the sim's own answers (``/snake_head/sim_status``):

* per goal, its first outcome: planned, refused by the planner (by ``reason_code``), superseded;
* per planned trajectory (named by ``trajectory_stamp_s``; replans after a refusal, re-aims and
  obstacle replans included): what the sim did with it (accepted, refused, never answered; then
  executed, replaced by the planner's next trajectory, or aborted otherwise) and what the planner
  said the robot did (accepted, executed, aborted, refused_by_robot, refused ``executor_refused``);
* contract violations: a trajectory the sim refused whose goal got no refused_by_robot / refused
  status for it (**unreported refusal**), a planner status that contradicts the sim's answer, a
  planned trajectory the sim never answered, a goal with no status at all, a refused_by_robot that
  announced a replan after which the goal got no status, a plan from a standing start that
  reached the sim while it still followed another trajectory (and the planner's "moves on a
  motion the planner did not send" lines while the sim followed the planner's own);
* RSS of each node per minute, log lines per minute of each node (its log file), the sim's
  achieved real-time factor (sim time of its joint states over wall time), physics watchdog trips,
  and how far the measured base got from its modelled pose (the planner's plan statuses).

*Share executed* = planned trajectories the robot accepted and followed to their end or until
the planner's own next trajectory replaced them, over planned trajectories (target >= 98 %).

A table at the end (``--json``: one JSON object instead), progress lines every 30 s on stderr.
It stops by itself; every child is ended by its own pid (SIGINT, then SIGKILL), on Ctrl-C too.

    python bench/soak.py --minutes 5 --rtf 1 [--busy] [--no-recorder] [--obstacles FILE] [--json] [--out DIR]
"""

from __future__ import annotations

import argparse
import bisect
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from ros_env import ClientNode, isolated_domain  # noqa: E402
from ros_system import rss_mb  # noqa: E402
from snake_head_msgs_py import ns_from_time, qos, topics  # noqa: E402
from snake_head_msgs_py.execution_event import ExecutionEvent, execution_event_from_msg, is_execution_event  # noqa: E402
from snake_head_msgs_py.goal import goal_to_msg  # noqa: E402
from snake_head_msgs_py.joint_trajectory import joint_trajectory_from_msg  # noqa: E402
from snake_head_msgs_py.plan_status import PlanStatus, plan_status_from_msg  # noqa: E402
from snake_head_planner.judge.clearance import Sphere  # noqa: E402
from snake_head_planner.model.config import config_dir, ros_parameters  # noqa: E402
from snake_head_planner.model.robot import Robot, load_robot  # noqa: E402
from snake_head_planner.motion.plan import plan_head_pose  # noqa: E402
from snake_head_sim.node.obstacle_motion import MovingSphere, load_obstacles  # noqa: E402
from snake_head_sim.tools import demo_children as dc  # noqa: E402

SCENARIO = Path(__file__).resolve().with_name("soak_obstacles.yaml")
GOAL_PERIOD_S = 2.0  # s wall between goals
N_GOALS, GOAL_SEED = 40, 1  # the goal set, cycled (bench/faults.py's soak uses the same)
GOAL_BOX = ([-0.35, -0.1, 0.25], [0.0, 0.25, 0.55])  # m, world: where random goals are drawn (bench/faults.py)
SWEEP_SAMPLES = 8  # positions per moving sphere's loop a goal must clear
_GOAL_TRIES = 20  # random candidates per goal wanted before giving up (about 1 in 2.5 clears here)
PROGRESS_S = 30.0  # s wall between progress lines
SAMPLE_S = 60.0  # s wall between RSS / log-line samples
UP_TIMEOUT_S = 90.0  # s wall for a node to be up (imports, pybullet, discovery; loaded machine)
QUIET_S = 3.0  # s wall without a pending answer before the count (a re-aim may follow a motion's end)
SETTLE_NS = 500_000_000  # ns sim after the last motion's end (the planner judges a motion 0.3 s after it)
MOVING_LEFT_S = 0.2  # s sim, a followed trajectory with more than this left at a new start: still moving
_SAME_RAD = 1e-6  # rad, a trajectory's first point "is" a given state (both sent as doubles)
BIG_JOIN_RAD = 0.05  # rad, a late join this far off the trajectory's own state is listed
ROBOT_OUTCOMES = ("accepted", "executed", "aborted", "refused_by_robot")
_REPLAN_WORDS = "replanning from the state the robot is in"  # the planner's refused_by_robot that promises a replan
# the sim's event each planner word about a trajectory stands for
_SIM_EVENT_OF = {"accepted": "accepted", "executed": "executed", "aborted": "aborted", "refused_by_robot": "refused",
                 "refused": "refused"}
_JOIN = re.compile(r"joined ([0-9.]+) rad off")
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def log(text: str) -> None:
    print(f"[soak] {text}", file=sys.stderr, flush=True)


def soak_goals(robot: Robot, obstacles: tuple[MovingSphere, ...], n: int = N_GOALS, seed: int = GOAL_SEED) -> list:
    """``n`` seeded random goals ((3,) position m, (3,) unit tangent; world) whose configuration
    the planner accepts with every moving sphere at each of SWEEP_SAMPLES points of its loop at
    once (and the still ones where they are): valid whenever a goal is sent."""
    sweep: list[Sphere] = []
    for ob in obstacles:
        if ob.velocity is not None and any(ob.velocity):
            raise ValueError(f"sphere {ob.sphere.id} moves with a velocity: the soak's goals need looping spheres")
        times = np.linspace(0.0, ob.period, SWEEP_SAMPLES, endpoint=False) if ob.loop else [0.0]
        sweep += [ob.at(t) for t in times]
    sweep = [Sphere(s.centre, s.radius, k + 1) for k, s in enumerate(sweep)]  # one id per sampled position
    rng, goals = np.random.default_rng(seed), []
    for _ in range(_GOAL_TRIES * n):
        if len(goals) == n:
            return goals
        position = rng.uniform(*GOAL_BOX)
        tangent = rng.normal(size=3)
        tangent[2] = abs(tangent[2])
        if plan_head_pose(robot, position, tangent, obstacles=sweep).ok:
            goals.append((position.tolist(), (tangent / np.linalg.norm(tangent)).tolist()))
    if len(goals) < n:
        raise ValueError(f"only {len(goals)} of {_GOAL_TRIES * n} random goals clear the spheres' loops, wanted {n}")
    return goals


class SoakClient(ClientNode):
    """The bench's side of the graph: goals out; plan statuses, the sim's answers, trajectory
    stamps and (stamp, speed) of every joint state in."""

    def __init__(self, domain: int) -> None:
        super().__init__(domain, "soak_bench")
        n = self.node
        self.states: list[tuple[int, float]] = []  # (stamp ns sim, max |qd| rad/s) of every joint state
        self.state_wall: list[float] = []  # s, wall clock (time.time, as in the node logs) each state arrived
        self.positions: dict[int, np.ndarray] = {}  # stamp ns sim -> (16,) measured joint positions, rad
        self.statuses: list[PlanStatus] = []
        self.status_wall: list[float] = []  # s, wall clock each plan status arrived
        self.events: list[ExecutionEvent] = []
        self.event_wall: list[float] = []  # s, wall clock (time.time, as in the node logs) each event arrived
        self.trajectories: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # stamp ns -> (times (K,) s, (K, 16) rad)
        self.watchdog_trips = self.bad_messages = 0
        n.create_subscription(JointState, topics.JOINT_STATES, self._on_joint_state, qos.JOINT_STATES_QOS)
        self.status_sub = n.create_subscription(DiagnosticStatus, topics.PLAN_STATUS, self._on_plan_status,
                                                qos.PLAN_STATUS_QOS)
        n.create_subscription(DiagnosticStatus, topics.SIM_STATUS, self._on_sim_status, qos.SIM_STATUS_QOS)
        n.create_subscription(JointTrajectory, topics.JOINT_TRAJECTORY, self._on_trajectory, qos.JOINT_TRAJECTORY_QOS)
        self.goal_pub = n.create_publisher(PoseStamped, topics.GOAL, qos.GOAL_QOS)
        self._goal_stamp = time.time_ns()

    def _on_joint_state(self, msg: JointState) -> None:
        speed = float(np.abs(np.asarray(msg.velocity)).max()) if len(msg.velocity) else 0.0
        stamp = ns_from_time(msg.header.stamp)
        self.states.append((stamp, speed))
        self.state_wall.append(time.time())
        self.positions[stamp] = np.asarray(msg.position, dtype=float)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            data = joint_trajectory_from_msg(msg)
        except ValueError:
            self.bad_messages += 1
            return
        self.trajectories[data.stamp_ns] = (data.times_ns * 1e-9, np.asarray(data.positions))

    def _on_plan_status(self, msg: DiagnosticStatus) -> None:
        try:
            self.statuses.append(plan_status_from_msg(msg))
        except ValueError:
            self.bad_messages += 1
            return
        self.status_wall.append(time.time())

    def _on_sim_status(self, msg: DiagnosticStatus) -> None:
        if not is_execution_event(msg):
            self.watchdog_trips += int(msg.level == DiagnosticStatus.ERROR)
            return
        try:
            self.events.append(execution_event_from_msg(msg))
        except ValueError:
            self.bad_messages += 1
            return
        self.event_wall.append(time.time())

    def sim_ns(self) -> int:
        return self.states[-1][0] if self.states else 0

    def send_goal(self, position, tangent) -> str:
        """Publish a goal; its id (the header stamp, ns, distinct for each goal)."""
        self._goal_stamp = max(self._goal_stamp + 1, time.time_ns())
        self.goal_pub.publish(goal_to_msg(position, tangent, self._goal_stamp))
        return str(self._goal_stamp)


def _children(rtf: float, out: Path, recorder: bool, obstacles: Path) -> list[dc.ChildSpec]:
    """The nodes as the demo starts them (snake_head_sim.tools.demo), on the soak's obstacles."""
    config = config_dir()
    specs = [
        dc.ChildSpec("sim_node", "snake_head_sim.node.sim_node", lambda _o: [
            "--ros-args", "--params-file", str(config / "sim.yaml"), "-p", f"real_time_factor:={float(rtf)!r}"],
            lambda c: len(c.states) > 20, "joint states received"),
        dc.ChildSpec("planner_node", "snake_head_planner.node.planner_node", lambda _o: [
            "--ros-args", "--params-file", str(config / "planner.yaml"), "-p", "use_sim_time:=true"],
            lambda c: (c.goal_pub.get_subscription_count() > 0 and c.status_sub.get_publisher_count() > 0
                       and c.node.count_subscribers(topics.JOINT_STATES) >= 2), "goal, status, joint states matched"),
        dc.ChildSpec("obstacle_node", "snake_head_sim.node.obstacle_node", lambda _o: [
            "--ros-args", "-p", "use_sim_time:=true", "-p", f"obstacles_file:={obstacles}"],
            lambda c: c.node.count_publishers(topics.OBSTACLES) > 0, "obstacles publisher seen"),
    ]
    if recorder:
        specs.append(dc.ChildSpec("recorder_node", "snake_head_sim.node.recorder_node", lambda _o: [
            "--ros-args", "-p", "use_sim_time:=true", "-p", f"output:={out / 'bag'}", "-p", "all:=true"],
            lambda c: c.node.count_subscribers(topics.ZMP) > 0, "recording subscriptions seen"))
    return specs


def _sample(client: SoakClient, children: list[dc.Child], t0: float) -> dict:
    """RSS (MB) and log lines so far of each live node, with the wall and sim time."""
    rss, lines = {}, {}
    for c in children:
        if c.proc.poll() is None:
            try:
                rss[c.spec.name] = rss_mb(c.proc.pid)
            except OSError:
                pass
        lines[c.spec.name] = len(c.log.read_text(errors="replace").splitlines())
    return {"wall_s": time.monotonic() - t0, "sim_ns": client.sim_ns(), "rss_mb": rss, "log_lines": lines}


def _values_stamp(status: PlanStatus) -> int | None:
    v = status.values.get("trajectory_stamp_s")
    return round(v * 1e9) if isinstance(v, float) else None


def _followed(events: list[ExecutionEvent]) -> list[tuple[int, int, int, int]]:
    """(from ns, to ns, trajectory stamp, planned end ns) of each trajectory the sim followed,
    sim time; ``to`` = its executed / aborted event (the end of time while still running)."""
    spans, open_ = [], {}
    for e in sorted(events, key=lambda e: e.stamp_ns):
        if e.event == "accepted":
            open_[e.trajectory_stamp_ns] = e
        elif e.event in ("executed", "aborted") and e.trajectory_stamp_ns in open_:
            a = open_.pop(e.trajectory_stamp_ns)
            spans.append((a.stamp_ns, e.stamp_ns, a.trajectory_stamp_ns, a.end_ns))
    spans += [(a.stamp_ns, 2**63 - 1, a.trajectory_stamp_ns, a.end_ns) for a in open_.values()]
    return sorted(spans)


def first_outcomes(goal_ids: list[str], statuses: list[PlanStatus]) -> dict[str, int]:
    """How many goals had each first status: planned, superseded, ``refused <reason_code>``, or
    no status at all."""
    first: dict[str, PlanStatus] = {}
    for s in statuses:
        first.setdefault(s.goal_id, s)
    counts = Counter()
    for g in goal_ids:
        s = first.get(g)
        outcome = "no status" if s is None else str(s.values.get("outcome", "?"))
        counts[f"refused {s.values.get('reason_code', 'internal')}" if outcome == "refused" else outcome] += 1
    return dict(counts)


def _planner_said(statuses: list[PlanStatus]) -> dict[int, list[str]]:
    """Trajectory stamp ns -> what the planner's statuses said the robot did with it."""
    said: dict[int, list[str]] = {}
    for s in statuses:
        outcome, stamp = s.values.get("outcome"), _values_stamp(s)
        # a refusal with the executor's time is the robot's (executor_refused), not the planner's
        robots = outcome in ROBOT_OUTCOMES or (outcome == "refused" and "executor_time_s" in s.values)
        if stamp is not None and robots:
            said.setdefault(stamp, []).append(str(outcome))
    return said


def _fate(s: PlanStatus, stamp: int, answer: dict[str, ExecutionEvent], words: list[str], t: Counter,
          found: dict[str, list]) -> None:
    """Count one planned trajectory (status ``s``) against the sim's ``answer`` (event -> event)
    and the planner's ``words`` about it; violations go into ``found``."""
    item = {"goal_id": s.goal_id, "trajectory_stamp_s": stamp * 1e-9}
    t["planned"] += 1
    t["retries"] += int("replanned after the robot refused" in s.message)
    t["re-aims"] += int(s.values.get("correction") == 1.0)
    t["spliced"] += int(s.values.get("spliced") == 1.0)
    for w in words:
        t[f"said {w}"] += 1
        if _SIM_EVENT_OF[w] not in answer:
            found["contradictions"].append({**item, "planner_said": w, "sim_said": sorted(answer)})
    if "refused" in answer:
        t["sim refused"] += 1
        if not {"refused_by_robot", "refused"} & set(words):
            found["unreported_refusals"].append({**item, "sim_message": answer["refused"].message,
                                                 "planner_said": words})
        return
    if "accepted" not in answer:
        t["sim never answered"] += 1
        found["unanswered"].append(item)
        return
    t["sim accepted"] += 1
    a = answer["accepted"]
    t["joined late"] += int(a.late_s > 0.0)
    joined = _JOIN.search(a.message)
    if joined and float(joined.group(1)) > BIG_JOIN_RAD:
        found["big_joins"].append({**item, "message": a.message})
    if "executed" in answer:
        t["sim executed"] += 1
    elif "aborted" in answer:
        t["sim replaced" if answer["aborted"].message.startswith("replaced by") else "sim aborted"] += 1
    else:
        t["sim still running"] += 1


def analyse(goal_ids: list[str], statuses: list[PlanStatus], events: list[ExecutionEvent],
            states: list[tuple[int, float]], trajectories: dict | None = None, positions: dict | None = None) -> dict:
    """The counts of the module docstring from what was received (no ROS: plain data).

    ``goal_ids``: the goals sent, in order; ``statuses``: plan statuses in arrival order;
    ``events``: the sim's execution events; ``states``: (stamp ns, max |qd| rad/s) of the joint
    states, in arrival order; ``trajectories``: stamp ns -> (times (K,) s, positions (K, 16) rad)
    of the trajectories seen; ``positions``: joint-state stamp ns -> (16,) rad (both optional:
    where a standing start while moving began)."""
    sent = set(goal_ids)
    planned = [(s, _values_stamp(s)) for s in statuses if s.goal_id in sent and s.values.get("outcome") == "planned"]
    planned_stamps = {stamp: s for s, stamp in planned if stamp is not None}
    sim: dict[int, dict[str, ExecutionEvent]] = {}
    for e in events:
        sim.setdefault(e.trajectory_stamp_ns, {})[e.event] = e
    said, t = _planner_said(statuses), Counter()
    found: dict[str, list] = {"unreported_refusals": [], "contradictions": [], "unanswered": [], "big_joins": []}
    for stamp, s in planned_stamps.items():
        _fate(s, stamp, sim.get(stamp, {}), said.get(stamp, []), t, found)
    other = [st for st in sim if st not in planned_stamps]  # stops, and trajectories of no goal sent here
    t["stops"] = sum(1 for s in statuses if s.values.get("outcome") == "stopped")
    t["other trajectories answered"] = len(other)
    t["other refused"] = sum(1 for st in other if "refused" in sim[st])
    found["replans_never_made"] = _replans_never_made(statuses)
    n = max(t["planned"], 1)
    refusal_kinds = Counter(_NUMBER.sub("#", e.message)[:120] for e in events if e.event == "refused")
    return {"goals": len(goal_ids), "first_outcome": first_outcomes(goal_ids, statuses), "trajectories": dict(t),
            "share_accepted": t["sim accepted"] / n, "share_executed": (t["sim executed"] + t["sim replaced"]) / n,
            **found, "standing_starts_while_moving": _standing_while_moving(planned, events, states, trajectories or {},
                                                                            positions or {}),
            "sim_refusal_kinds": dict(refusal_kinds.most_common(6)), "base_drift": _base_drift(statuses)}


def _replans_never_made(statuses: list[PlanStatus]) -> list[dict]:
    """Goals whose last status is a refused_by_robot that announced a replan ("replanning from
    the state the robot is in"): the goal was left without an outcome."""
    last: dict[str, PlanStatus] = {}
    for s in statuses:
        last[s.goal_id] = s
    return [{"goal_id": g, "trajectory_stamp_s": _values_stamp(s) * 1e-9, "message": s.message}
            for g, s in last.items() if s.values.get("outcome") == "refused_by_robot" and _REPLAN_WORDS in s.message]


def _base_drift(statuses: list[PlanStatus]) -> dict:
    """The largest measured base shift (m) and yaw (rad) off the modelled base pose the planner
    reported in its planned statuses, with the sim time of the state it was seen at."""
    planned = [s.values for s in statuses if s.values.get("outcome") == "planned"
               and isinstance(s.values.get("base_shift_m"), float)]
    if not planned:
        return {}
    shift = max(planned, key=lambda v: v["base_shift_m"])
    yaw = max(planned, key=lambda v: abs(v["base_yaw_rad"]))
    return {"max_shift_m": shift["base_shift_m"], "at_s": shift.get("state_stamp_s"),
            "max_abs_yaw_rad": abs(yaw["base_yaw_rad"]), "yaw_at_s": yaw.get("state_stamp_s"),
            "last_shift_m": planned[-1]["base_shift_m"], "last_yaw_rad": planned[-1]["base_yaw_rad"]}


def _tracking_gap(trajectory, t_s: float, measured) -> tuple[float, int] | None:
    """(largest |reference - measured| rad, its joint index) of ``trajectory`` (times s from its
    stamp, positions) sampled linearly at ``t_s`` s after its stamp; None without both."""
    if trajectory is None or measured is None:
        return None
    times, q = trajectory
    ref = np.array([np.interp(t_s, times, q[:, j]) for j in range(q.shape[1])])
    diff = np.abs(ref - measured)
    return float(diff.max()), int(np.argmax(diff))


def _start_kind(new, followed, measured) -> str:
    """Where a standing start's first point lies: on the followed trajectory's last point (the
    planner took that motion as ended), on the measured state it was planned from, or neither."""
    if new is None:
        return "?"
    first = new[1][0]
    if followed is not None and np.abs(first - followed[1][-1]).max() <= _SAME_RAD:
        return "the followed trajectory's last point"
    if measured is not None and np.abs(first - measured).max() <= _SAME_RAD:
        return "the measured state"
    return "neither"


def _standing_while_moving(planned, events, states, trajectories: dict, positions: dict) -> list[dict]:
    """Plans from a standing start (``spliced`` 0) that reached the sim while it followed another
    trajectory with more than MOVING_LEFT_S s still to run at the new one's start: planned from
    rest while the robot moved. Each with the measured speed of the joint state it was planned
    from, and how far that state lay from the followed trajectory (the planner drops a running
    trajectory farther than its splice tolerance from the measured state)."""
    spans, arrival = _followed(events), {}
    for e in sorted(events, key=lambda e: e.stamp_ns):
        if e.event in ("accepted", "refused"):
            arrival.setdefault(e.trajectory_stamp_ns, e.stamp_ns)
    speed_at = dict(states)
    out = []
    for s, stamp in planned:
        if s.values.get("spliced") != 0.0 or stamp not in arrival:
            continue
        at = arrival[stamp]
        span = next((sp for sp in spans if sp[2] != stamp and sp[0] <= at <= sp[1]
                     and sp[3] - stamp > MOVING_LEFT_S * 1e9), None)
        if span is None:
            continue
        state_ns = round(s.values["state_stamp_s"] * 1e9) if isinstance(s.values.get("state_stamp_s"), float) else None
        gap = None if state_ns is None else _tracking_gap(trajectories.get(span[2]), (state_ns - span[2]) * 1e-9,
                                                           positions.get(state_ns))
        out.append({"goal_id": s.goal_id, "trajectory_stamp_s": stamp * 1e-9, "followed_stamp_s": span[2] * 1e-9,
                    "followed_left_s": (span[3] - stamp) * 1e-9, "state_stamp_s": None if state_ns is None else
                    state_ns * 1e-9, "state_speed_rad_s": speed_at.get(state_ns, float("nan")),
                    "gap_to_followed_rad": None if gap is None else gap[0],
                    "gap_joint": None if gap is None else f"joint_{gap[1] + 1}",
                    "starts_at": _start_kind(trajectories.get(stamp), trajectories.get(span[2]),
                                             positions.get(state_ns)),
                    "sim_answer": "accepted" if any(e.trajectory_stamp_ns == stamp and e.event == "accepted"
                                                    for e in events) else "refused"})
    return out


def _settled(client: SoakClient, last_goal: str) -> bool:
    """The last goal has a status, every planned trajectory an answer, every accepted one its end,
    and the sim clock has passed the last end by SETTLE_NS."""
    if not any(s.goal_id == last_goal for s in client.statuses):
        return False
    answered = {e.trajectory_stamp_ns for e in client.events}
    planned = {_values_stamp(s) for s in client.statuses if s.values.get("outcome") in ("planned", "stopped")}
    if planned - answered - {None}:
        return False
    open_ = {e.trajectory_stamp_ns for e in client.events if e.event == "accepted"}
    ended = [e for e in client.events if e.event in ("executed", "aborted")]
    if open_ - {e.trajectory_stamp_ns for e in ended}:
        return False
    last_end = max((e.stamp_ns for e in ended), default=0)
    return client.sim_ns() >= last_end + SETTLE_NS


_LOG_WALL = re.compile(r"^\[\w+\] \[(\d+\.\d+)\]")


def own_motion_waits(planner_log: Path, client: SoakClient, min_goal_hold: float) -> dict:
    """The planner's "waiting for the robot: the robot moves on a motion the planner did not
    send" lines (throttled to one in 2 s per goal by the node: a lower bound), how many of them
    came while the sim followed a trajectory this planner sent (between its accepted event and
    its end, by arrival wall time), how many sooner than ``min_goal_hold`` s (wall) after the
    planner's last published plan, and how many before the sim clock reached the start (stamp) of
    the planner's last published trajectory (the planner waits for that start before it plans)."""
    statuses = client.statuses
    mine = {_values_stamp(s) for s in statuses if s.values.get("outcome") in ("planned", "stopped")}
    spans, opened = [], {}
    for e, wall in zip(client.events, client.event_wall):
        if e.trajectory_stamp_ns not in mine:
            continue
        if e.event == "accepted":
            opened[e.trajectory_stamp_ns] = wall
        elif e.event in ("executed", "aborted") and e.trajectory_stamp_ns in opened:
            spans.append((opened.pop(e.trajectory_stamp_ns), wall))
    spans += [(w, float("inf")) for w in opened.values()]
    try:
        text = planner_log.read_text(errors="replace").splitlines()
    except OSError:
        text = []
    lines = [ln for ln in text if "moves on a motion the planner did not send" in ln]
    planned_lines = [ln for ln in text if re.search(r"goal \d+: (planned|replanned|corrected)", ln)]
    walls = [float(m.group(1)) for m in map(_LOG_WALL.match, lines) if m]
    during = [w for w in walls if any(a <= w < b for a, b in spans)]
    # the line is written when a plan starts: sooner than min_goal_hold after the last commit
    # (the planned line, written just before the trajectory goes out) means the hold was skipped
    commits = sorted(float(m.group(1)) for m in map(_LOG_WALL.match, planned_lines) if m)
    early = [w for w in walls if (k := bisect.bisect_right(commits, w)) and w - commits[k - 1] < min_goal_hold]
    published = [(w, _values_stamp(st)) for st, w in zip(statuses, client.status_wall)
                 if st.values.get("outcome") in ("planned", "stopped")]
    before_start = 0
    for w in walls:
        last = [stamp for pw, stamp in published if pw <= w]
        k = bisect.bisect_right(client.state_wall, w)
        if last and k and last[-1] is not None and client.states[k - 1][0] < last[-1]:
            before_start += 1
    return {"lines": len(lines), "while_following_own": len(during), "within_goal_hold": len(early),
            "before_last_start": before_start, "example": lines[0] if lines else ""}


def _log_lines(path: Path, needles: list[str], limit: int = 12) -> list[str]:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return []
    return [ln for ln in lines if any(n in ln for n in needles)][:limit]


def run(args: argparse.Namespace, out: Path) -> dict:
    robot = load_robot()
    goals = soak_goals(robot, load_obstacles(args.obstacles, robot))
    log(f"{len(goals)} goals valid against the spheres' loops; starting the nodes (rtf {args.rtf:g}, "
        f"{'busy' if args.busy else 'idle'}, recorder {'off' if args.no_recorder else 'on'})")
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    busy: list[subprocess.Popen] = []
    children: list[dc.Child] = []
    with isolated_domain(out / "ros_log") as (domain, env):
        client = SoakClient(domain)
        try:
            for spec in _children(args.rtf, out, not args.no_recorder, args.obstacles):
                child = dc.start_child(spec, None, env, logs)
                children.append(child)
                if not client.spin_until(lambda: spec.ready(client) or child.proc.poll() is not None, UP_TIMEOUT_S) \
                        or child.proc.poll() is not None:
                    raise RuntimeError(f"{spec.name} not up ({spec.up}): {child.tail()}")
            if args.busy:
                busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
                        for _ in range(2)]
            result = _soak(args, client, children, goals)
        finally:
            interrupt = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not leave children
            try:
                for proc in busy:
                    proc.kill()
                    proc.wait()
                for child in reversed(children):
                    dc.stop_child(child)
                client.close()
            finally:
                signal.signal(signal.SIGINT, interrupt)
    planner_log = logs / "planner_node.log"
    sim_log = logs / "sim_node.log"
    for item in (result["unreported_refusals"] + result["contradictions"] + result["unanswered"]
                 + result["replans_never_made"] + result["standing_starts_while_moving"]):
        item["planner_log"] = _log_lines(planner_log, [item["goal_id"]])
        item["sim_log"] = _log_lines(sim_log, [f"{item['trajectory_stamp_s']:.3f} s"], 4)
    hold = float(ros_parameters(config_dir() / "planner.yaml", "planner_node", "planner parameters")["min_goal_hold"])
    result["own_motion_waits"] = own_motion_waits(planner_log, client, hold)
    if args.out:
        raw = {"statuses": [{"goal_id": st.goal_id, "level": st.level, "message": st.message, "values": dict(st.values)}
                            for st in client.statuses],
               "events": [dict(e.__dict__, wall=w) for e, w in zip(client.events, client.event_wall)]}
        (out / "raw.json").write_text(json.dumps(raw, default=float) + "\n")
    return result


def _soak(args: argparse.Namespace, client: SoakClient, children: list[dc.Child], goals: list) -> dict:
    n_goals = max(1, int(round(args.minutes * 60.0 / GOAL_PERIOD_S)))
    t0 = time.monotonic()
    samples, ids, dead = [_sample(client, children, t0)], [], None
    next_sample, next_progress, last_progress = SAMPLE_S, PROGRESS_S, (0.0, client.sim_ns())
    while len(ids) < n_goals and dead is None:
        now = time.monotonic() - t0
        if now >= len(ids) * GOAL_PERIOD_S:
            ids.append(client.send_goal(*goals[len(ids) % len(goals)]))
        if now >= next_sample:
            samples.append(_sample(client, children, t0))
            next_sample += SAMPLE_S
        if now >= next_progress:
            r = analyse(ids, client.statuses, client.events, client.states)  # counts only: no gaps
            rtf = (client.sim_ns() - last_progress[1]) * 1e-9 / max(now - last_progress[0], 1e-9)
            last_progress, next_progress = (now, client.sim_ns()), next_progress + PROGRESS_S
            tr = r["trajectories"]
            log(f"{now / 60:.1f} min: {len(ids)} goals, first outcomes {r['first_outcome']}; trajectories planned "
                f"{tr.get('planned', 0)}, accepted {tr.get('sim accepted', 0)}, refused by the sim "
                f"{tr.get('sim refused', 0)} (unreported {len(r['unreported_refusals'])}); sim RTF {rtf:.2f}")
        dead = dc.first_dead(children)
        client.executor.spin_once(timeout_sec=0.01)
    sent_s = time.monotonic() - t0
    sim_sent = client.sim_ns()
    # the last motion ends in sim time; at a low RTF that is long in wall time
    cap = time.monotonic() + 30.0 + 60.0 / max(args.rtf if args.rtf > 0 else 1.0, 0.05)
    quiet_since = None
    while dead is None and time.monotonic() < cap:
        if _settled(client, ids[-1]):
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since >= QUIET_S:
                break
        else:
            quiet_since = None
        dead = dc.first_dead(children)
        client.executor.spin_once(timeout_sec=0.01)
    settled = _settled(client, ids[-1])
    samples.append(_sample(client, children, t0))
    result = analyse(ids, client.statuses, client.events, client.states, client.trajectories, client.positions)
    wall = samples[-1]["wall_s"]
    result.update(
        rtf=args.rtf, busy=args.busy, recorder=not args.no_recorder, minutes=args.minutes,
        obstacles=str(args.obstacles),
        wall_s=wall, goals_wall_s=sent_s, end_wait_s=wall - sent_s, settled=settled,
        achieved_rtf=(sim_sent - samples[0]["sim_ns"]) * 1e-9 / max(sent_s, 1e-9),
        watchdog_trips=client.watchdog_trips, bad_messages=client.bad_messages,
        trajectories_on_topic=len(client.trajectories),
        dead=None if dead is None else {"node": dead.spec.name, "returncode": dead.proc.returncode,
                                        "tail": dead.tail()},
        samples=samples, rss_range_mb=_rss_range(samples), log_lines_per_min=_log_rate(samples),
        planner_statuses=len(client.statuses),
    )
    return result


def _rss_range(samples: list[dict]) -> dict:
    """Per node (min, max) RSS MB over the samples from the end of the first minute on (all when
    shorter)."""
    later = samples[1:] if len(samples) > 2 else samples
    names = {n for s in later for n in s["rss_mb"]}
    return {n: (min(s["rss_mb"][n] for s in later if n in s["rss_mb"]),
                max(s["rss_mb"][n] for s in later if n in s["rss_mb"])) for n in sorted(names)}


def _log_rate(samples: list[dict]) -> dict:
    """Per node log lines per minute over the run (start-up lines excluded)."""
    minutes = max((samples[-1]["wall_s"] - samples[0]["wall_s"]) / 60.0, 1e-9)
    return {n: (samples[-1]["log_lines"][n] - samples[0]["log_lines"][n]) / minutes for n in samples[0]["log_lines"]}


def table(r: dict) -> str:
    """The result as a two-column table."""
    t, first = r["trajectories"], r["first_outcome"]
    refused = {k[len("refused "):]: v for k, v in first.items() if k.startswith("refused ")}
    rows = [
        ("run", f"rtf {r['rtf']:g}, {'busy (2 CPU-bound processes)' if r['busy'] else 'idle'}, recorder "
                f"{'on' if r['recorder'] else 'off'}, {r['minutes']:g} min of goals every {GOAL_PERIOD_S:g} s, "
                f"obstacles {Path(r['obstacles']).name}"),
        ("goals sent", str(r["goals"])),
        ("  first outcome planned / superseded / no status", f"{first.get('planned', 0)} / "
                                                             f"{first.get('superseded', 0)} / {first.get('no status', 0)}"),
        ("  refused by the planner", ", ".join(f"{k} {v}" for k, v in sorted(refused.items())) or "0"),
        ("planned trajectories (retries, re-aims, spliced)", f"{t.get('planned', 0)} ({t.get('retries', 0)}, "
                                                              f"{t.get('re-aims', 0)}, {t.get('spliced', 0)})"),
        ("  sim: accepted / refused / never answered", f"{t.get('sim accepted', 0)} / {t.get('sim refused', 0)} / "
                                                        f"{t.get('sim never answered', 0)}"),
        ("  sim: executed / replaced by the next / aborted / running", f"{t.get('sim executed', 0)} / "
         f"{t.get('sim replaced', 0)} / {t.get('sim aborted', 0)} / {t.get('sim still running', 0)}"),
        ("  planner said: accepted / executed / aborted", f"{t.get('said accepted', 0)} / {t.get('said executed', 0)} / "
                                                          f"{t.get('said aborted', 0)}"),
        ("  planner said: refused_by_robot / refused executor_refused",
         f"{t.get('said refused_by_robot', 0)} / {t.get('said refused', 0)}"),
        ("UNREPORTED refusals (target 0)", str(len(r["unreported_refusals"]))),
        ("contradictions / unanswered (target 0)", f"{len(r['contradictions'])} / {len(r['unanswered'])}"),
        ("refused_by_robot 'replanning' with no later status (target 0)", str(len(r["replans_never_made"]))),
        ("standing starts while moving (target 0)", str(len(r["standing_starts_while_moving"]))),
        ("'moves on a motion the planner did not send' (its own / in hold / before start)",
         f"{r['own_motion_waits']['lines']} ({r['own_motion_waits']['while_following_own']} / "
         f"{r['own_motion_waits']['within_goal_hold']} / {r['own_motion_waits']['before_last_start']})"
         if "own_motion_waits" in r else "-"),
        ("joins > 0.05 rad off / joined late", f"{len(r['big_joins'])} / {t.get('joined late', 0)}"),
        ("stops; other trajectories answered (refused)", f"{t.get('stops', 0)}; {t.get('other trajectories answered', 0)}"
                                                         f" ({t.get('other refused', 0)})"),
        ("share accepted / executed (target >= 98 %)", f"{r['share_accepted'] * 100:.1f} % / "
                                                      f"{r['share_executed'] * 100:.1f} %"),
        ("RSS range from minute 1 on (MB)", ", ".join(f"{n.replace('_node', '')} {lo:.0f}-{hi:.0f}"
                                                     for n, (lo, hi) in r["rss_range_mb"].items())),
        ("log lines / min", ", ".join(f"{n.replace('_node', '')} {v:.1f}" for n, v in r["log_lines_per_min"].items())),
        ("sim achieved RTF", f"{r['achieved_rtf']:.3f}"),
        ("base off its modelled pose: largest shift / yaw", "-" if not r["base_drift"] else
         f"{r['base_drift']['max_shift_m'] * 1e3:.1f} mm / {np.degrees(r['base_drift']['max_abs_yaw_rad']):.1f} deg"),
        ("watchdog trips / node deaths", f"{r['watchdog_trips']} / {0 if r['dead'] is None else r['dead']['node']}"),
        ("end wait (settled)", f"{r['end_wait_s']:.1f} s wall ({'yes' if r['settled'] else 'NO: wall cap'})"),
    ]
    for kind, n in r["sim_refusal_kinds"].items():
        rows.append((f"  sim refusal x{n}", kind))
    width = max(len(a) for a, _ in rows)
    return "\n".join(f"{a.ljust(width)} | {b}" for a, b in rows)


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt  # SIGTERM ends the run as Ctrl-C does: every child by its pid


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0, help="minutes of goals (default %(default)s)")
    parser.add_argument("--rtf", type=float, default=1.0, help="the sim's real_time_factor (default %(default)s)")
    parser.add_argument("--busy", action="store_true", help="two CPU-bound processes beside the nodes")
    parser.add_argument("--no-recorder", action="store_true", help="without the recorder node")
    parser.add_argument("--obstacles", type=Path, default=SCENARIO,
                        help="obstacle or scenario file of the obstacle node (default bench/soak_obstacles.yaml)")
    parser.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    parser.add_argument("--out", type=Path, help="keep logs, bag and soak.json here (default: a temporary folder)")
    args = parser.parse_args()
    if not (args.minutes > 0.0 and 0.0 <= args.rtf <= 100.0):
        parser.error(f"--minutes must be > 0 and --rtf in [0, 100], got {args.minutes}, {args.rtf}")
    args.obstacles = args.obstacles.resolve()
    # Ctrl-C even when started as a background job (SIGINT inherited ignored), SIGTERM alike
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    with tempfile.TemporaryDirectory() as scratch:
        out = (args.out or Path(scratch)).resolve()
        out.mkdir(parents=True, exist_ok=True)
        try:
            result = run(args, out)
        except KeyboardInterrupt:
            log("interrupted: every node and busy process stopped; no counts")
            raise SystemExit(130) from None
        if args.out:
            (out / "soak.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(json.dumps(result, indent=2, default=float) if args.json else table(result))
    for kind in ("unreported_refusals", "contradictions", "unanswered", "replans_never_made",
                 "standing_starts_while_moving"):
        for item in result[kind][:5]:
            log(f"{kind}: {json.dumps(item, default=float)}")


if __name__ == "__main__":
    main()
