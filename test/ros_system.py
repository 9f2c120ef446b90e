"""Both nodes as real processes on an isolated ROS domain, and the test's side of the graph:
shared by the fault tests (test_faults.py) and the fault bench (bench/faults.py).

:class:`System` starts, kills (``kill -9`` by pid) and restarts the sim and planner nodes, each
with its own log file; :class:`Graph` publishes goals and trajectories and keeps what the nodes
publish (bounded). Every wait is on a condition with a timeout.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections import deque

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ros_env import spin_until, stop_process
from snake_head_msgs_py import qos, stability_from_msg, topics
from snake_head_msgs_py.execution_event import execution_event_from_msg, is_execution_event
from snake_head_msgs_py.goal import goal_to_msg
from snake_head_msgs_py.plan_status import plan_status_from_msg
from snake_head_msgs_py.stamps import ns_from_time

_JOINT_STATE_HISTORY = 3000  # joint states kept by DDS until taken: 30 s of the sim's 100 Hz
FLOOD_FRAME = "bad input probe"  # frame_id of the joint states a test floods the graph with
START_S = 60.0  # s for a node to start and match (imports, discovery; the machine may be busy)
REPLY_S = 60.0  # s for a plan status (planning takes 4x longer with both cores busy)


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid``, MB (Linux /proc)."""
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024.0


class Graph:
    """The test's side: goals and trajectories out; joint states, stability, statuses in."""

    def __init__(self, domain: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("faults_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joint_states: deque[JointState] = deque(maxlen=2000)  # the newest (bounded: soaks run long)
        self.n_joint_states = 0  # received in all
        # wall ns each joint state was published (the DDS source timestamp): the sim's gaps, not
        # those of this process, which may be busy sending a large message itself
        self.published: deque[int] = deque(maxlen=20000)
        self.stability: deque = deque(maxlen=500)
        self.statuses: list = []
        self.sim_events: list = []  # the sim's execution events (every one, unthrottled)
        self.trajectories: list[JointTrajectory] = []
        n = self.node
        # a deep history: a sample the sim sent while this process was busy (building or sending a
        # large message) is still taken in with its source timestamp, so gaps are the sim's own
        self.js_sub = n.create_subscription(JointState, topics.JOINT_STATES, self._on_joint_state,
                                            QoSProfile(depth=_JOINT_STATE_HISTORY, reliability=ReliabilityPolicy.RELIABLE))
        n.create_subscription(Float64MultiArray, topics.STABILITY, lambda m: self.stability.append(stability_from_msg(m)),
                              qos.STABILITY_QOS)
        self.status_sub = n.create_subscription(DiagnosticStatus, topics.PLAN_STATUS,
                                                lambda m: self.statuses.append(plan_status_from_msg(m)),
                                                qos.PLAN_STATUS_QOS)
        n.create_subscription(DiagnosticStatus, topics.SIM_STATUS, self._on_sim_status, qos.SIM_STATUS_QOS)
        n.create_subscription(JointTrajectory, topics.JOINT_TRAJECTORY, self.trajectories.append,
                              qos.JOINT_TRAJECTORY_QOS)
        self.goal_pub = n.create_publisher(PoseStamped, topics.GOAL, qos.GOAL_QOS)
        self.trajectory_pub = n.create_publisher(JointTrajectory, topics.JOINT_TRAJECTORY, qos.JOINT_TRAJECTORY_QOS)
        self._stamp = time.time_ns()

    def _on_sim_status(self, msg: DiagnosticStatus) -> None:
        if is_execution_event(msg):
            self.sim_events.append(execution_event_from_msg(msg))

    def _on_joint_state(self, msg: JointState, info: dict) -> None:
        if msg.header.frame_id == FLOOD_FRAME:
            return  # the test's own bad joint states
        self.joint_states.append(msg)
        self.published.append(int(info["source_timestamp"]))
        self.n_joint_states += 1

    def largest_gap(self, since_ns: int, until_ns: int | None = None) -> float:
        """The largest wall gap (s) between the sim's joint states published from ``since_ns``
        (wall clock, ``time.time_ns()``) to ``until_ns``: inf for fewer than two."""
        stamps = [t for t in self.published if t >= since_ns and (until_ns is None or t <= until_ns)]
        return float(np.diff(stamps).max()) * 1e-9 if len(stamps) > 1 else float("inf")

    def joint_states_since(self, count: int) -> list[JointState]:
        """The joint states received after the ``count``-th (as many as are kept)."""
        new = min(self.n_joint_states - count, len(self.joint_states))
        return list(self.joint_states)[len(self.joint_states) - new:] if new > 0 else []

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout, step=0.01)

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def send_goal(self, position, tangent) -> str:
        self._stamp += 1_000_000
        self.goal_pub.publish(goal_to_msg(position, tangent, self._stamp))
        return str(self._stamp)

    def status_for(self, goal_id: str, timeout: float = REPLY_S):
        """The planner's first status for the goal (planned, refused or superseded; what the
        robot did with a planned one follows in later statuses)."""
        found = lambda: [s for s in self.statuses if s.goal_id == goal_id]  # noqa: E731
        assert self.spin_until(lambda: bool(found()), timeout), f"no plan status for goal {goal_id}"
        return found()[0]

    def sim_ns(self) -> int:
        """Sim time of the newest joint state, ns (-1 before the first)."""
        return ns_from_time(self.joint_states[-1].header.stamp) if self.joint_states else -1

    def spin_until_sim(self, t_ns: int, stall_s: float = START_S) -> None:
        """Spin until the joint states reach sim time ``t_ns``: a wait on the robot, however
        slowly the sim runs; fails only when no joint state has advanced for ``stall_s`` wall s."""
        while self.sim_ns() < t_ns:
            seen, at = self.sim_ns(), time.monotonic()
            while self.sim_ns() == seen:
                assert time.monotonic() - at < stall_s, f"the sim clock stopped at {seen * 1e-9:.3f} s"
                self.executor.spin_once(timeout_sec=0.01)

    def spin_until_trajectory_end(self, msg: JointTrajectory, after_s: float = 0.0) -> None:
        """Spin until the sim clock passes ``after_s`` s beyond the end of trajectory ``msg``."""
        duration = msg.points[-1].time_from_start
        end_ns = ns_from_time(msg.header.stamp) + duration.sec * 1_000_000_000 + duration.nanosec
        self.spin_until_sim(end_ns + round(after_s * 1e9))

    def plan(self, position, tangent, tries: int = 10):
        """Send a goal until it is not refused for want of a joint state (a node that just
        started may not have matched its peer yet); its last status."""
        for _ in range(tries):
            status = self.status_for(self.send_goal(position, tangent))
            if status.values.get("reason_code") != "no_state":
                return status
            self.spin_for(0.5)
        return status

    def measured(self) -> np.ndarray:
        return np.array(self.joint_states[-1].position)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class System:
    """Starts, kills and restarts the sim and planner nodes (by their own pids)."""

    def __init__(self, env: dict, tmp_path, graph: Graph) -> None:
        self.env, self.tmp, self.graph = env, tmp_path, graph
        self.sim = self.planner = None
        self._logs: list = []
        self.runs = 0

    def _start(self, module: str, *ros_args: str) -> subprocess.Popen:
        self.runs += 1
        log = open(self.tmp / f"{module.rsplit('.', 1)[-1]}_{self.runs}.log", "w")
        self._logs.append(log)
        args = [sys.executable, "-m", module] + (["--ros-args", *ros_args] if ros_args else [])
        return subprocess.Popen(args, env=self.env, stdout=log, stderr=subprocess.STDOUT)

    def start_sim(self, *ros_args: str) -> None:
        g = self.graph
        before = g.n_joint_states
        self.sim = self._start("snake_head_sim.node.sim_node", *ros_args)
        assert g.spin_until(lambda: g.n_joint_states > before + 20, START_S), "no joint states from the sim"

    def start_planner(self, *ros_args: str) -> None:
        """Start a planner (with ``ros_args`` beside ``use_sim_time``) and wait until *its*
        endpoints are on the graph: a killed planner's stay listed until their DDS lease ends, so
        counts alone would not tell."""
        g = self.graph
        old = {topic: self._gids(topic) for topic in (topics.GOAL, topics.PLAN_STATUS, topics.JOINT_STATES)}
        self.planner = self._start("snake_head_planner.node.planner_node", "-p", "use_sim_time:=true", *ros_args)
        assert g.spin_until(lambda: all(self._gids(t) - old[t] for t in old), START_S), "planner not up"
        assert g.spin_until(lambda: g.goal_pub.get_subscription_count() > 0
                            and g.status_sub.get_publisher_count() > 0, START_S), "planner not matched"
        g.spin_for(1.0)  # matching both ways, and a few joint states for it

    def _gids(self, topic: str) -> set:
        """GIDs of the planner's endpoints on ``topic`` (publishers and subscriptions)."""
        n = self.graph.node
        infos = n.get_publishers_info_by_topic(topic) + n.get_subscriptions_info_by_topic(topic)
        return {bytes(i.endpoint_gid) for i in infos if i.node_name == "planner_node"}

    def kill(self, name: str) -> None:
        proc = getattr(self, name)
        proc.kill()  # kill -9, as in the issue
        proc.wait(timeout=20)
        setattr(self, name, None)

    def planner_log(self) -> str:
        return "".join(p.read_text(errors="replace") for p in sorted(self.tmp.glob("planner_node_*.log")))

    def sim_log(self) -> str:
        return "".join(p.read_text(errors="replace") for p in sorted(self.tmp.glob("sim_node_*.log")))

    def close(self) -> None:
        for proc in (self.sim, self.planner):
            if proc is not None:
                stop_process(proc)
        for log in self._logs:
            log.close()
