"""``snake-head demo``: bad input refused in one line before anything starts; a reduced run (the
sim starting at the approach pose, waypoint a, flat-out sim) end to end, its bag read back with
the independent ``mcap`` + ``mcap_ros2`` reader, its report numbers recomputed from the bag, and
its exit status consistent with the checks; ``--no-avoidance`` through a sphere on the path."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.plan import plan_head_pose
from snake_head_planner.motion.timing import MotionState
from snake_head_planner.motion.trajectory import plan_trajectory
from snake_head_planner.studies.scenario import load_scenario
from snake_head_sim.tools.demo import DEFAULT_APPROACH, write_manifest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "config" / "scenarios" / "paper_obstacles.yaml"
REDUCED = ["--rtf", "0", "--start", "approach", "--waypoints", "a", "--no-gif"]
L_T = 1e-4  # m, l_t of the scenario and the sim


def _demo(*args: str, timeout: float = 400) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "demo", *args], capture_output=True,
                          text=True, timeout=timeout)


def _one_line(res: subprocess.CompletedProcess, pattern: str) -> None:
    assert res.returncode != 0 and res.stdout == "", res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("snake-head demo:") and re.search(pattern, lines[0]), res.stderr


# ---- bad input: one line, nothing started -----------------------------------------------------
def test_missing_and_malformed_scenarios(tmp_path):
    _one_line(_demo("--scenario", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")), "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("spheres: [\n")
    _one_line(_demo("--scenario", str(bad), "--out", str(tmp_path / "o")), "bad.yaml")
    assert not (tmp_path / "o").exists()


def test_sphere_inside_the_robot_is_refused(tmp_path):
    doc = yaml.safe_load(SCENARIO.read_text())
    doc["spheres"] = [{"id": 9, "centre": [-0.3, 0.18, 0.0], "radius": 0.05}]  # on the base at rest
    doc.pop("base_points")
    path = tmp_path / "inside.yaml"
    path.write_text(yaml.safe_dump(doc))
    _one_line(_demo("--scenario", str(path), "--out", str(tmp_path / "o")), r"sphere 9|link_\d+")


def test_previous_run_port_in_use_and_unknown_waypoint(tmp_path):
    out = tmp_path / "o"
    (out / "report").mkdir(parents=True)
    write_manifest(out, complete=True)
    _one_line(_demo("--out", str(out)), "previous run.*--overwrite")
    _one_line(_demo("--out", str(tmp_path / "p"), "--waypoints", "a-zz"), "names no waypoint")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        _one_line(_demo("--out", str(tmp_path / "q"), "--foxglove", "--foxglove-port", str(port)),
                  f"port {port} is in use")


# ---- a reduced run end to end -------------------------------------------------------------------
def _bag_messages(bag: Path, topic: str) -> list:
    """(log ns, decoded) of ``topic`` read with mcap + mcap_ros2 (independent of rosbags)."""
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert summary.schemas[channel.schema_id].encoding == "ros2msg"
        return [(m.log_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=[topic])]


def _base_frames(bag: Path, stamps: list[int]) -> np.ndarray:
    """(N, 4, 4) link_1 frames of /snake_head/base_pose at the joint-state ``stamps`` (scipy's
    quaternion conversion, not the codec's)."""
    from scipy.spatial.transform import Rotation

    by_stamp = {}
    for _, m in _bag_messages(bag, "/snake_head/base_pose"):
        f = np.eye(4)
        o, p = m.pose.orientation, m.pose.position
        f[:3, :3] = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix()
        f[:3, 3] = (p.x, p.y, p.z)
        by_stamp[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = f
    assert sum(t in by_stamp for t in stamps) >= 0.9 * len(stamps)  # sent with every joint state
    return np.array([by_stamp.get(t, np.full((4, 4), np.nan)) for t in stamps])


def _dmin_by_hand(robot, q, base, spheres) -> float:
    if np.isnan(base).any():
        return np.inf
    pts = chain_points(robot, q, base)
    best = np.inf
    for s in spheres:
        c = np.asarray(s.centre)
        for a, b in zip(pts[:-1], pts[1:]):
            t = min(max(float(np.dot(c - a, b - a) / np.dot(b - a, b - a)), 0.0), 1.0)
            best = min(best, float(np.linalg.norm(c - (a + t * (b - a)))) - s.radius - robot.envelope_radius - L_T)
    return best


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "run"
    res = _demo("--out", str(out), *REDUCED)
    return out, res


@pytest.mark.ros
def test_reduced_demo_exit_status_matches_its_checks(reduced):
    out, res = reduced
    result = json.loads((out / "demo.json").read_text())
    assert res.returncode == (1 if result["failures"] else 0), res.stdout + res.stderr
    if result["failures"]:
        assert res.stderr.strip().splitlines() == [f"snake-head demo: {result['failures'][0]}"]
    progress = [ln for ln in res.stdout.splitlines() if re.match(r"\[\d+/\d+\] ", ln)]
    assert len(progress) == 1 and progress[0].startswith("[1/1] a: ")
    assert re.search(r"planning \d+ ms, d_min [-\d.]+ mm, ZMP margin [-\d.]+ mm", progress[0])
    (wp,) = result["waypoints"]
    assert wp["status"] == "OK" and wp["tracked"] and wp["planning_ms"] > 0
    assert wp["final_joint_error_deg"] < 1.0
    head_failed = wp["head_error_sim_m"] > 0.005
    assert head_failed == any(f.startswith("waypoint a: head") for f in result["failures"])
    assert set(result["stand_ins"]) <= {"obstacle_node", "recorder_node"}
    for name in ("sim_node", "planner_node"):
        assert "Traceback" not in (out / "logs" / f"{name}.log").read_text()


@pytest.mark.ros
def test_reduced_demo_bag_and_report_match_a_recomputation(reduced):
    out, _ = reduced
    robot = load_robot()
    scenario = load_scenario(SCENARIO)
    joints = _bag_messages(out / "bag", "/joint_states")
    assert len(joints) > 100 and _bag_messages(out / "bag", "/snake_head/robot_markers")
    q = np.array([[dict(zip(m.name, m.position))[n] for n in robot.joint_names] for _, m in joints])
    summary = json.loads((out / "report" / "summary.json").read_text())
    assert {"dmin.png", "stability.png", "stability_top.png", "tracking.png", "head_path.png"} <= set(summary["plots"])
    for name in summary["plots"]:
        assert (out / "report" / name).stat().st_size > 5000
    base = _base_frames(out / "bag", [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in joints])
    by_hand = min(_dmin_by_hand(robot, qi, bi, scenario.spheres) for qi, bi in zip(q[::3], base[::3]))
    assert summary["d_min"]["min_m"] == pytest.approx(by_hand, abs=1e-3)  # the issue's 1 mm
    sim = [m.data for _, m in _bag_messages(out / "bag", "/snake_head/min_obstacle_distance")]
    assert summary["d_min"]["sim_min_m"] == pytest.approx(min(sim))
    zmp = [m.data[6] for _, m in _bag_messages(out / "bag", "/snake_head/stability")]  # the codec's zmp_margin
    assert summary["stability"]["zmp_margin_min_m"] == pytest.approx(min(zmp))


# ---- without avoidance through a sphere ---------------------------------------------------------
@pytest.mark.ros
def test_no_avoidance_run_collides_and_fails(tmp_path):
    robot = load_robot()
    scenario = load_scenario(SCENARIO)
    start = plan_head_pose(robot, DEFAULT_APPROACH[:3], DEFAULT_APPROACH[3:], obstacles=scenario.spheres)
    a = scenario.waypoints[0]
    motion = plan_trajectory(robot, MotionState.at_rest(start.q), a.position, a.tangent)
    assert motion.ok
    # one sphere on link 14's path to waypoint a, clear of the start pose
    hit = chain_points(robot, motion.trajectory.positions[-1])[14]
    doc = yaml.safe_load(SCENARIO.read_text())
    doc["spheres"] = [{"id": 1, "centre": [float(v) for v in hit], "radius": 0.03}]
    path = tmp_path / "one_sphere.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    res = _demo("--out", str(out), "--scenario", str(path), "--no-avoidance", *REDUCED)
    assert res.returncode == 1, res.stdout + res.stderr
    summary = json.loads((out / "report" / "summary.json").read_text())
    assert summary["d_min"]["min_m"] < 0.0 and summary["d_min"]["n_collisions"] >= 1
    assert "d_min" in res.stderr or "obstacle distance" in res.stderr or "waypoint a" in res.stderr


# ---- the pure parts -----------------------------------------------------------------------------
def test_waypoint_selection_by_names_and_ranges():
    from snake_head_planner.cli.plan_command import CommandError
    from snake_head_sim.tools.demo import select_waypoints

    waypoints = load_scenario(SCENARIO).waypoints
    assert [w.name for w in select_waypoints(waypoints, "e-f2")] == ["e", "f1", "f2"]
    assert [w.name for w in select_waypoints(waypoints, "j8,a,b-c")] == ["a", "b", "c", "j8"]  # scenario order
    assert len(select_waypoints(waypoints, None)) == 27
    for bad in ("f2-e", "zz", "a-b-c"):
        with pytest.raises(CommandError):
            select_waypoints(waypoints, bad)


def test_final_checks_name_the_first_failure_in_the_issue_order():
    from snake_head_sim.tools.demo_run import _final_checks

    ok_wp = {"d_min_m": 0.01, "zmp_margin_min_m": 0.012}
    summary = {"d_min": {"min_m": 0.009, "link_of_min": "link_15", "sphere_of_min": 1, "time_of_min_s": 2.0},
               "stability": {"n_samples": 10}, "tracking": {"n_samples": 10, "rms_max_deg": 0.4,
                                                            "rms_deg": {"joint_1": 0.4}}, "missing_topics": []}
    assert _final_checks(summary, [ok_wp]) == []
    bad = {"d_min_m": -0.002, "zmp_margin_min_m": -0.001}
    failures = _final_checks({**summary,
                              "tracking": {"n_samples": 10, "rms_max_deg": 1.5, "rms_deg": {"joint_9": 1.5}}},
                             [ok_wp, bad])
    assert failures[0] == "the sim's min obstacle distance reached -2.0 mm"
    assert failures[1].startswith("the sim's ZMP left the support polygon")
    assert failures[2] == "tracking RMS 1.50 deg on joint_9 (> 1 deg)"
    no_bag = _final_checks({"error": "no bag at x"}, [ok_wp])
    assert no_bag == ["report: no bag at x"]


def test_a_goal_replanned_while_the_robot_moves_is_followed_to_its_newest_trajectory():
    """The obstacles can reach the planner after the first goal was planned: it replans the goal
    ("replanned for new obstacles") and the robot switches to the new trajectory. The runner
    judges the head at the end of the newest one, not at the end of the one it first saw."""
    import numpy as np

    from snake_head_msgs_py import JointTrajectoryData
    from snake_head_msgs_py.plan_status import PlanStatus
    from snake_head_sim.tools import demo_run
    from snake_head_sim.tools.demo_client import Observations

    def trajectory(stamp_s: float, duration_s: float) -> JointTrajectoryData:
        return JointTrajectoryData(("joint_1",), np.array([int(duration_s * 1e9)]), np.zeros((1, 1)), None, None,
                                   int(stamp_s * 1e9), "world")

    def status(outcome: str, stamp_s: float) -> PlanStatus:
        return PlanStatus("OK", outcome, "g", {"outcome": outcome, "trajectory_stamp_s": stamp_s})

    class Client:
        obs = Observations(joint_t=[int(100e9)], joint_q=[np.zeros(1)], joint_wall=[0.0],
                           head_sim=np.array([0.1, 0.0, 0.3]))

        def spin_until(self, check, timeout):
            return check()

    first = status("planned", 1.0)
    Client.obs.statuses["g"] = [first, status("accepted", 1.0), status("planned", 3.0), status("accepted", 3.0)]
    Client.obs.trajectories = [(0, trajectory(1.0, 25.0)), (0, trajectory(3.0, 34.0))]
    run = demo_run.DemoRun.__new__(demo_run.DemoRun)
    run.client, run.children = Client(), []
    goal = demo_run.Waypoint("approach", (0.1, 0.0, 0.3), (1.0, 0.0, 0.0))
    tracked = run._follow("g", goal, first)
    assert tracked["failure"] == "" and tracked["duration_s"] == 34.0 and tracked["head_error_sim_m"] == 0.0
