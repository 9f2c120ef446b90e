"""Namespaces: every name of the suite is relative (``/clock``, ``/tf``, ``/tf_static``,
``/diagnostics``, ``/rosout``, ``/parameter_events`` stay global), so ``-r __ns:=/robot1`` moves a
whole suite and two robots share one graph; in ``/`` the names are the SPEC table's.

Over DDS: two complete suites (sim + planner) under /robot1 and /robot2 in one domain, each
reaching its own goal, neither seeing the other's messages; and a second sim in a namespace that
already has one says so in one line and exits 1 (a killed one's name is free again)."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ros_env import ClientNode, isolated_domain, stop_process
from snake_head_msgs_py import qos, topics
from snake_head_msgs_py.execution_event import execution_event_from_msg, is_execution_event
from snake_head_msgs_py.geometry import base_pose_from_msg
from snake_head_msgs_py.goal import goal_to_msg
from snake_head_msgs_py.plan_status import plan_status_from_msg
from snake_head_msgs_py.stamps import ns_from_time
from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.model.param_spec import node_key

CONTRACT = [v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str) and v.startswith("/")]
START_S = 90.0  # s for four nodes to start and match on two busy cores
# s wall for a plan and a ~17 s motion at the sim's pace: two robots on two cores shared with
# other work ran at ~0.1x real time (executed after 234 s at load 20), so the cap is generous
REACH_S = 900.0
HEAD_TOL_M = 0.01  # the head tip this close to its goal (the planner re-aims misses over 3 mm)
# goals from rest, 5.8 cm apart: a robot that ran the other's trajectory ends far from its own
GOALS = {"/robot1": ((-0.10, 0.10, 0.45), (0.0, 1.0, 1.0)), "/robot2": ((-0.15, 0.10, 0.42), (0.0, 1.0, 1.0))}


# ---- the names ------------------------------------------------------------------------------
def test_the_default_namespace_gives_the_contract_names_back():
    assert len(CONTRACT) >= 18
    for name in CONTRACT:
        assert topics.in_namespace(name, "/") == topics.in_namespace(name, "") == name
        assert topics.in_namespace(name, None) == name


def test_a_namespace_moves_every_name_but_the_global_ones():
    for name in CONTRACT:
        moved = topics.in_namespace(name, "/robot1")
        if name in topics.GLOBAL:
            assert moved == name == topics.relative(name)
        else:
            assert moved == "/robot1" + name and topics.relative(name) == name[1:]
    assert topics.in_namespace(topics.JOINT_STATES, "/fleet/robot1/") == "/fleet/robot1/joint_states"
    assert topics.relative(topics.ROBOT_DESCRIPTION) == "robot_description"  # like robot_state_publisher
    assert {topics.CLOCK, topics.TF, topics.DIAGNOSTICS, "/tf_static", "/rosout", "/parameter_events"} == topics.GLOBAL


def test_namespaces_are_checked_and_made_absolute():
    assert topics.namespace("robot1") == topics.namespace("/robot1/") == "/robot1"
    assert topics.namespace_args("/") == [] and topics.namespace_args("robot1") == ["-r", "__ns:=/robot1"]
    for bad in ("/1robot", "/robot 1", "/a//b", "/robot-1", "~/x"):
        with pytest.raises(ValueError, match="not a ROS namespace"):
            topics.namespace(bad)


def test_the_demo_starts_every_child_in_its_namespace():
    from argparse import Namespace
    from pathlib import Path

    from snake_head_sim.tools.demo import CHILDREN

    for ns, expected in (("/", []), ("/robot1", ["-r", "__ns:=/robot1"])):
        o = Namespace(namespace=ns, config=Path("config"), rtf=1.0, start_q=None, no_avoidance=False,
                      scenario=Path("s.yaml"), out=Path("out"))
        for child in CHILDREN:
            args = child.args(o)
            assert args[0] == "--ros-args" and args[1:1 + len(expected)] == expected, child.name
            assert "__ns:=/robot1" in " ".join(args) if expected else "__ns" not in " ".join(args)
            # sim and planner name the links alike on the shared /tf: robot1/link_1
            prefixed = "frame_prefix:=robot1/" in args
            assert prefixed == (bool(expected) and child.name in ("sim_node", "planner_node")), child.name


# ---- over DDS -------------------------------------------------------------------------------
@pytest.mark.ros
def test_a_parameter_file_applies_to_its_node_in_any_namespace(tmp_path):
    """The generated files are keyed /**/<node>: rcl matches a bare <node> in / only."""
    from snake_head_msgs_py.parameters import declare_parameters
    from snake_head_planner.motion import planner_params as planner

    text = planner.parameter_file()
    assert f"{node_key('planner_node')}:\n" in text and "    zmp_margin: 0.005" in text
    path = tmp_path / "planner.yaml"
    path.write_text(text.replace("    zmp_margin: 0.005", "    zmp_margin: 0.007"))
    with isolated_domain(tmp_path / "ros_log") as (domain, _env):
        for ns in ("/", "/robot1"):
            context = rclpy.Context()
            rclpy.init(args=["--ros-args", *topics.namespace_args(ns), "--params-file", str(path)], context=context,
                       domain_id=domain)
            try:
                node = rclpy.create_node("planner_node", context=context)
                assert node.get_namespace() == ns
                assert declare_parameters(node, planner.PARAMETERS)["zmp_margin"] == 0.007, ns
                node.destroy_node()
            finally:
                rclpy.try_shutdown(context=context)


class Robot:
    """The test's view of one suite: a node in its namespace with the relative names a user's
    script would use (goal out; joint states, base pose, plan and sim statuses, trajectories in)."""

    def __init__(self, context, executor, ns: str) -> None:
        self.ns = ns
        self.statuses, self.joint_states, self.base, self.trajectories, self.events = [], [], [], [], []
        self.node = n = rclpy.create_node("namespaces_test", namespace=ns, context=context)
        executor.add_node(n)
        name = topics.relative
        self.goal_pub = n.create_publisher(PoseStamped, name(topics.GOAL), qos.GOAL_QOS)
        self.status_sub = n.create_subscription(DiagnosticStatus, name(topics.PLAN_STATUS),
                                                lambda m: self.statuses.append(plan_status_from_msg(m)),
                                                qos.PLAN_STATUS_QOS)
        n.create_subscription(JointState, name(topics.JOINT_STATES), self.joint_states.append, qos.JOINT_STATES_QOS)
        n.create_subscription(PoseStamped, name(topics.BASE_POSE), lambda m: self.base.append(base_pose_from_msg(m)),
                              qos.BASE_POSE_QOS)
        n.create_subscription(JointTrajectory, name(topics.JOINT_TRAJECTORY), self.trajectories.append,
                              qos.JOINT_TRAJECTORY_QOS)
        n.create_subscription(DiagnosticStatus, name(topics.SIM_STATUS), self._on_sim_status, qos.SIM_STATUS_QOS)

    def _on_sim_status(self, msg: DiagnosticStatus) -> None:
        if is_execution_event(msg):
            self.events.append(execution_event_from_msg(msg))

    def send_goal(self, position, tangent) -> str:
        msg = goal_to_msg(position, tangent, time.time_ns())
        self.goal_pub.publish(msg)
        return str(ns_from_time(msg.header.stamp))

    def outcomes(self, goal_id: str) -> list[str]:
        return [s.values.get("outcome") for s in self.statuses if s.goal_id == goal_id]

    def head_tip(self, robot) -> np.ndarray:
        """Where the measured joints put the head, at the measured base pose, m."""
        return chain_points(robot, np.array(self.joint_states[-1].position), self.base[-1])[-1]


class Counter:
    """Messages per absolute topic name (name -> (type, QoS)), heard by a node in ``/``."""

    def __init__(self, node, kinds: dict[str, tuple[type, object]]) -> None:
        self.counts = dict.fromkeys(kinds, 0)
        for topic, (kind, profile) in kinds.items():
            node.create_subscription(kind, topic, lambda _m, t=topic: self.counts.__setitem__(t, self.counts[t] + 1),
                                     profile)


def _start(env, log, module: str, ns: str, *ros_args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, "--ros-args", *topics.namespace_args(ns), *ros_args],
                            env=env, stdout=log, stderr=subprocess.STDOUT)


def _endpoints(node, name: str, ns: str) -> list[str]:
    """Every topic and service name of node ``ns``/``name`` on the graph (actions are topics and
    services under ``<action>/_action/``)."""
    out = []
    for get in (node.get_publisher_names_and_types_by_node, node.get_subscriber_names_and_types_by_node,
                node.get_service_names_and_types_by_node, node.get_client_names_and_types_by_node):
        out += [topic for topic, _types in get(name, ns)]
    return out


@pytest.mark.ros
def test_two_suites_in_two_namespaces_share_a_domain(tmp_path, robot):
    """Sim + planner under /robot1 and under /robot2, each pair on a clock of its own (two sims on
    one /clock would interleave two time bases: -r /clock:=clock puts each in its namespace); both
    goals sent at once. Each robot reaches its own goal; every plan status, trajectory and
    executor answer a robot's topics carry is about its own goal and trajectories; nothing is
    heard on the names of the default namespace."""
    nss = list(GOALS)
    own_clock = ["-r", "/clock:=clock"]
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        client = ClientNode(domain, "namespaces_observer")
        robots = {ns: Robot(client.context, client.executor, ns) for ns in nss}
        root = {t: (k, qos.QOS_BY_TOPIC[t]) for t, k in (
            (topics.GOAL, PoseStamped), (topics.JOINT_TRAJECTORY, JointTrajectory),
            (topics.PLAN_STATUS, DiagnosticStatus), (topics.SIM_STATUS, DiagnosticStatus),
            (topics.JOINT_STATES, JointState), (topics.CLOCK, Clock))}
        clocks = {topics.in_namespace("clock", ns): (Clock, qos.CLOCK_QOS) for ns in nss}
        heard = Counter(client.node, {**root, **clocks})
        logs, procs, t0 = [], [], time.monotonic()
        try:
            for ns in nss:
                planner_args = [*own_clock, "-p", "use_sim_time:=true"]
                for module, args in (("snake_head_sim.node.sim_node", own_clock),
                                     ("snake_head_planner.node.planner_node", planner_args)):
                    logs.append(open(tmp_path / f"{ns[1:]}_{module.rsplit('.', 1)[-1]}.log", "w"))
                    procs.append(_start(env, logs[-1], module, ns, *args))
            for r in robots.values():
                assert client.spin_until(lambda r=r: r.goal_pub.get_subscription_count() > 0
                                         and r.status_sub.get_publisher_count() > 0 and len(r.joint_states) > 20
                                         and r.base, START_S), f"{r.ns}: suite not up"
            client.spin_until(lambda: False, 1.0)  # the planners' joint states matched too
            t_up = time.monotonic()
            sim_up = {ns: ns_from_time(r.joint_states[-1].header.stamp) for ns, r in robots.items()}

            # every endpoint of every node is in its namespace, but the global names
            for ns in nss:
                for name in ("sim_node", "planner_node"):
                    names = _endpoints(client.node, name, ns)
                    assert names and [n for n in names if not n.startswith(ns + "/") and n not in topics.GLOBAL] == []
                    assert f"{ns}/clock" in names, (name, names)
                sim = _endpoints(client.node, "sim_node", ns)
                assert {f"{ns}/joint_states", f"{ns}/robot_description", f"{ns}/sim_node/reset",
                        f"{ns}/sim_node/pause", f"{ns}/follow_joint_trajectory/_action/send_goal",
                        topics.TF, topics.DIAGNOSTICS} <= set(sim)

            goal_ids = {}
            for ns, r in robots.items():
                for _attempt in range(10):  # a planner that just started may have no joint state yet
                    goal_id = r.send_goal(*GOALS[ns])
                    assert client.spin_until(lambda r=r, g=goal_id: r.outcomes(g), START_S), f"{ns}: no plan status"
                    if r.outcomes(goal_id)[0] != "refused":
                        break
                    client.spin_until(lambda: False, 0.5)
                goal_ids[ns] = goal_id
            reached = {}
            for ns, r in robots.items():
                assert client.spin_until(lambda r=r, g=goal_ids[ns]: {"executed", "refused", "aborted"}
                                         & set(r.outcomes(g)), REACH_S), (ns, r.outcomes(goal_ids[ns]))
                assert "executed" in r.outcomes(goal_ids[ns]), [s.message for s in r.statuses]
                reached[ns] = round(time.monotonic() - t_up)
            client.spin_until(lambda: False, 1.0)

            for ns, r in robots.items():
                other = next(o for o in nss if o != ns)
                tip = r.head_tip(robot)
                assert np.linalg.norm(tip - GOALS[ns][0]) < HEAD_TOL_M, (ns, tip)
                assert np.linalg.norm(tip - GOALS[other][0]) > 3 * HEAD_TOL_M
                assert np.abs(np.array(r.joint_states[-1].position) - rest_joint_positions(robot)).max() > 0.3
                # the robot's topics carry its own goal, trajectories and answers only
                assert {s.goal_id for s in r.statuses} == {goal_ids[ns]}
                sent = {round(s.values["trajectory_stamp_s"] * 1e9) for s in r.statuses
                        if s.values.get("outcome") == "planned"}
                received = {ns_from_time(t.header.stamp) for t in r.trajectories}
                assert sent and len(received) == len(r.trajectories) == len(sent)
                assert all(min(abs(a - b) for b in received) < 1000 for a in sent)  # stamps in s, to the us
                assert r.events and all(min(abs(e.trajectory_stamp_ns - b) for b in received) < 1000
                                        for e in r.events)
            assert {t: n for t, n in heard.counts.items() if t in root} == dict.fromkeys(root, 0)
            assert all(heard.counts[c] > 100 for c in clocks), heard.counts
            errors = {ns: round(float(np.linalg.norm(r.head_tip(robot) - GOALS[ns][0])) * 1e3, 1)
                      for ns, r in robots.items()}
            rtf = {ns: round((ns_from_time(r.joint_states[-1].header.stamp) - sim_up[ns]) * 1e-9
                             / (time.monotonic() - t_up), 2) for ns, r in robots.items()}
            print(f"suites up in {t_up - t0:.0f} s; executed after {reached} s (real-time factor {rtf}); "
                  f"head errors {errors} mm")
        finally:
            for proc in procs:
                stop_process(proc)
            for log in logs:
                log.close()
            for r in robots.values():
                r.node.destroy_node()
            client.close()


@pytest.mark.ros
def test_a_second_sim_in_one_namespace_says_so_and_exits_1(tmp_path):
    """The second sim of /robot1 exits 1 with one line naming /robot1/sim_node, without a message
    on the first's topics (its clock never goes back); once the first is killed (kill -9: its
    name stays listed until its DDS lease ends) a new one starts."""
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        client = ClientNode(domain, "namespaces_observer")
        stamps: list[int] = []
        client.node.create_subscription(JointState, "/robot1/joint_states",
                                        lambda m: stamps.append(ns_from_time(m.header.stamp)), qos.JOINT_STATES_QOS)
        logs, procs = [], []

        def sim(n: int) -> subprocess.Popen:
            logs.append(open(tmp_path / f"sim_{n}.log", "w"))
            procs.append(_start(env, logs[-1], "snake_head_sim.node.sim_node", "/robot1"))
            return procs[-1]

        try:
            first = sim(1)
            assert client.spin_until(lambda: len(stamps) > 20, START_S), "the first sim is not up"
            t0 = time.monotonic()
            second = sim(2)
            assert client.spin_until(lambda: second.poll() is not None, START_S), "the second sim did not exit"
            took = time.monotonic() - t0
            assert second.returncode == 1 and first.poll() is None
            lines = [ln for ln in (tmp_path / "sim_2.log").read_text().splitlines()
                     if ln.strip() and not ln.startswith("pybullet build time")]
            assert len(lines) == 1 and "[FATAL]" in lines[0], lines
            assert "/robot1/sim_node is already running" in lines[0] and "__ns:=" in lines[0], lines[0]
            n = len(stamps)
            assert client.spin_until(lambda: len(stamps) > n + 20, START_S)  # the first goes on
            assert all(b > a for a, b in zip(stamps, stamps[1:])), "a second clock on /robot1/joint_states"
            print(f"second sim refused after {took:.1f} s")

            first.kill()  # its endpoints stay listed until the lease runs out
            first.wait(timeout=20)
            last = stamps[-1]
            third = sim(3)
            assert client.spin_until(lambda: stamps[-1] < last, START_S), (tmp_path / "sim_3.log").read_text()
            assert third.poll() is None
        finally:
            for proc in procs:
                stop_process(proc)
            for log in logs:
                log.close()
            client.close()


# ---- the tools ------------------------------------------------------------------------------
def test_the_report_reads_a_bag_recorded_in_a_namespace(tmp_path, robot):
    from bag_util import record_simulated_run
    from snake_head_sim.tools.report import write_report

    bag = tmp_path / "bag"
    record_simulated_run(bag, [], goal=GOALS["/robot1"], start_s=0.05, tail_s=0.0, namespace="/robot1")
    summary = write_report(bag, tmp_path / "report", robot, gif=False, namespace="/robot1")
    assert summary["tracking"]["n_samples"] > 100 and summary["tracking"]["rms_max_deg"] < 1.0
    assert summary["stability"]["n_samples"] > 10
    assert summary["missing_topics"] == ["/robot1/snake_head/min_obstacle_distance"]  # no spheres
    with pytest.raises(ValueError, match="holds none of the report topics"):
        write_report(bag, tmp_path / "report_root", robot, gif=False)


@pytest.mark.ros
def test_record_and_replay_take_a_namespace(tmp_path):
    """``record --namespace /robot1 --topics joint_states`` records /robot1/joint_states (not
    /joint_states) under that name; ``replay --namespace /robot2`` puts the bag's names under
    /robot2 (/robot2/robot1/joint_states), and nothing is published on the others."""
    from bag_check import SNAKE_HEAD, end, start_recorder, wait_matched
    from snake_head_sim.bag.reader import iter_messages, open_bag

    n = 50
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        client = ClientNode(domain, "namespaces_tools")
        try:
            robot1 = client.node.create_publisher(JointState, "/robot1/joint_states", qos.reliable_qos(n))
            root = client.node.create_publisher(JointState, topics.JOINT_STATES, qos.reliable_qos(n))
            recorder = start_recorder(tmp_path / "bag", env, "--namespace", "/robot1", "--topics", "joint_states")
            assert wait_matched(client.executor, [robot1]), "the recorder did not subscribe"
            for k in range(n):
                for pub in (robot1, root):
                    pub.publish(JointState(name=["a"], position=[float(k)]))
            client.spin_until(lambda: False, 1.0)
            code, err = end(recorder)
            assert code == 0, err
            assert root.get_subscription_count() == 0
            bag = open_bag(tmp_path / "bag")
            assert [(t.name, t.message_count) for t in bag.metadata.topics] == [("/robot1/joint_states", n)]

            got = {name: [] for name in ("/robot2/robot1/joint_states", "/robot2/joint_states", "/joint_states")}
            for name, into in got.items():
                client.node.create_subscription(JointState, name, lambda m, into=into: into.append(m.position[0]),
                                                qos.reliable_qos(n))
            # the recorded /robot1/joint_states pushed under /robot2, as a node started there would name it
            proc = subprocess.Popen([SNAKE_HEAD, "replay", str(tmp_path / "bag"), "--namespace", "/robot2"],
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            assert client.spin_until(lambda: proc.poll() is not None and len(got["/robot2/robot1/joint_states"]) == n,
                                     120.0), proc.stderr.read() if proc.poll() is not None else "replay still running"
            assert proc.returncode == 0
            assert got["/robot2/robot1/joint_states"] == [float(k) for k in range(n)]
            assert got["/robot2/joint_states"] == got["/joint_states"] == []
            assert [m.topic for m in iter_messages(bag)] == ["/robot1/joint_states"] * n
        finally:
            client.close()


@pytest.mark.ros
def test_the_demo_runs_in_a_namespace(tmp_path):
    """The reduced demo (one waypoint from the approach pose, flat out) with --namespace /robot1:
    every topic of its bag is under /robot1 but the global ones, and the report reads them."""
    import json

    from snake_head_sim.bag.reader import open_bag

    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "demo", "--out", str(out), "--rtf", "0",
                          "--start", "approach", "--waypoints", "a", "--no-gif", "--namespace", "/robot1"],
                         capture_output=True, text=True, timeout=400)
    result = json.loads((out / "demo.json").read_text())
    assert res.returncode == (1 if result["failures"] else 0), res.stdout + res.stderr
    assert result["namespace"] == "/robot1" and "namespace /robot1" in res.stdout
    assert [w["status"] for w in result["waypoints"]] == ["OK"], result["waypoints"]
    names = {t.name for t in open_bag(out / "bag").metadata.topics}
    assert {"/robot1/joint_states", "/robot1/snake_head/goal", "/robot1/snake_head/joint_trajectory",
            "/robot1/snake_head/stability", "/robot1/robot_description", "/robot1/snake_head/obstacles"} <= names
    assert [n for n in names if not n.startswith("/robot1/") and n not in topics.GLOBAL] == []
    assert result["report"]["missing_topics"] == [] and result["report"]["tracking"]["n_samples"] > 100
