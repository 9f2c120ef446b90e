"""``snake-head report``: a short simulated run recorded into a rosbag2 MCAP bag, reported from the
bag alone, and its numbers checked against independent recomputations."""

from __future__ import annotations

import json
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

from bag_util import record_simulated_run
from snake_head_msgs_py import Sphere, topics
from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.trajectory import plan_trajectory, rest_state
from snake_head_sim.cli import main as cli

GOAL = ((-0.1, 0.1, 0.45), (0.0, 1.0, 1.0))  # reachable from rest by the head path (README)
START_S = 0.2
L_T = 1e-4  # m, Algorithm 1's tolerance length (the report's and the sim's default)
SPHERES = [Sphere(id=1, centre=(-0.1, 0.1, 0.62), radius=0.05), Sphere(id=2, centre=(0.25, 0.3, 0.15), radius=0.05)]


def _segment_distance(p, a, b):
    """Distance of point p to segment ab, plain vector algebra (independent of the avoidance code)."""
    ab = b - a
    t = min(max(float(np.dot(p - a, ab) / np.dot(ab, ab)), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def _dmin_by_hand(robot, q, sphere):
    pts = chain_points(robot, q)
    c = np.asarray(sphere.centre)
    return min(_segment_distance(c, pts[k], pts[k + 1]) for k in range(robot.n_links)) - sphere.radius \
        - robot.envelope_radius - L_T


@pytest.fixture(scope="module")
def plan():
    robot = load_robot()
    result = plan_trajectory(robot, rest_state(robot), *GOAL)
    assert result.ok
    return result.trajectory


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    bag = tmp_path_factory.mktemp("bags") / "run"
    return bag, record_simulated_run(bag, SPHERES, goal=GOAL, start_s=START_S)


@pytest.fixture(scope="module")
def report(recorded, tmp_path_factory):
    bag, _ = recorded
    out = tmp_path_factory.mktemp("report")
    assert cli.main(["report", str(bag), "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_report_writes_every_plot_and_the_summary(report):
    out, summary = report
    expected = {"dmin.png", "stability.png", "stability_top.png", "tracking.png", "head_path.png", "robot.gif"}
    assert set(summary["plots"]) == expected and summary["missing_topics"] == []
    for name in expected:
        assert (out / name).stat().st_size > 5000
        assert imageio.imread(out / name).ndim == 3  # a real image
    frames = imageio.mimread(out / "robot.gif")
    assert len(frames) > 10 and frames[0].shape == frames[-1].shape


def test_dmin_matches_an_independent_recomputation_and_the_sim(recorded, report):
    _, run = recorded
    _, summary = report
    robot = load_robot()
    by_sphere = {s.id: min(_dmin_by_hand(robot, q, s) for q in run.js_q[::5]) for s in SPHERES}
    d = summary["d_min"]
    for sid, value in by_sphere.items():
        # every 5th state by hand vs every state in the report: equal within the motion in 40 ms
        assert d["per_sphere_min_m"][str(sid)] == pytest.approx(value, abs=2e-3)
        assert d["per_sphere_min_m"][str(sid)] <= value + 1e-12
    assert d["min_m"] == pytest.approx(min(by_sphere.values()), abs=2e-3)
    # the sim's own distance (pybullet link poses with the real base, which slides ~5 cm while the
    # upper part is dragged up from rest) and its gap to the recomputation at the same stamps
    assert d["sim_min_m"] == pytest.approx(min(v for _, v in run.dmin))
    stamps = list(run.js_t)
    gap = max(abs(v - min(_dmin_by_hand(robot, run.js_q[stamps.index(t)], s) for s in SPHERES)) for t, v in run.dmin)
    assert d["sim_vs_recomputed_max_abs_m"] == pytest.approx(gap, abs=1e-9)
    assert d["min_m"] > 0.0 and d["n_collisions"] == 0


def test_tracking_error_is_measured_against_the_planned_motion(recorded, report, plan):
    _, run = recorded
    _, summary = report
    t = np.array(run.js_t) / 1e9
    q = np.array(run.js_q)
    start = run.trajectory_start_ns / 1e9
    after = t >= start
    # the commanded motion: the planner's exact spline (the sim samples the 50 ms points as quintics)
    commanded = np.array([plan.state_at(ti - start).q for ti in t[after]])
    rms = np.degrees(np.sqrt(np.mean((q[after] - commanded) ** 2, axis=0)))
    tracking = summary["tracking"]
    assert tracking["n_trajectories"] == 1
    np.testing.assert_allclose(list(tracking["rms_deg"].values()), rms, atol=0.002)
    assert tracking["rms_max_deg"] == pytest.approx(rms.max(), abs=0.002)
    assert 0.0 < tracking["rms_max_deg"] < 1.0  # the sim tracks a planned head raise within 1 deg


def test_stability_and_head_numbers_come_from_the_recorded_messages(recorded, report):
    _, run = recorded
    _, summary = report
    st = summary["stability"]
    assert st["n_samples"] == len(run.reports)
    assert st["zmp_margin_min_m"] == min(r.zmp_margin for r in run.reports)
    assert st["com_margin_min_m"] == min(r.com_margin for r in run.reports)
    assert st["stable_fraction"] == pytest.approx(np.mean([r.stable for r in run.reports]))
    robot = load_robot()
    np.testing.assert_allclose(summary["head"]["final_position"], chain_points(robot, run.js_q[-1])[-1], atol=1e-12)
    assert np.linalg.norm(np.subtract(summary["head"]["final_position"], GOAL[0])) < 0.01
    assert summary["plan_status"][0]["level"] == "OK" and summary["plan_status"][0]["planning_ms"] > 0


def test_no_avoidance_bag_shows_the_collision(recorded, plan, tmp_path):
    bag, _ = recorded
    robot = load_robot()
    # a sphere the final pose cuts: centred on joint 13 (only in the bag; the physics never had it)
    hit = chain_points(robot, plan.positions[-1])[13]
    other = tmp_path / "no_avoidance"
    sphere = Sphere(id=1, centre=hit, radius=0.03)
    run = record_simulated_run(other, [sphere], goal=GOAL, start_s=START_S, sim_spheres=False)
    out = tmp_path / "report"
    assert cli.main(["report", str(bag), str(other), "--out", str(out), "--no-gif"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    na = summary["no_avoidance"]["d_min"]
    # the link axis passes within a few mm of the centre: nearly r + R deep
    assert na["min_m"] == pytest.approx(min(_dmin_by_hand(robot, q, sphere) for q in run.js_q), abs=1e-9)
    assert na["min_m"] < -0.05
    assert na["n_collisions"] >= 1
    assert {c["link"] for c in na["collisions"]} & {"link_13", "link_14"}
    assert all(c["depth_m"] > 0 and c["to_s"] >= c["from_s"] for c in na["collisions"])
    assert summary["d_min"]["min_m"] > 0.0  # the run with avoidance did not touch its spheres


def test_missing_topics_are_named_and_the_rest_is_plotted(tmp_path):
    bag = tmp_path / "joints_only"
    record_simulated_run(bag, [], goal=GOAL, start_s=0.05, tail_s=0.0, topics_out={topics.JOINT_STATES})
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "report", str(bag), "--out", str(out),
                          "--no-gif"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and topics.STABILITY in lines[0] and topics.JOINT_TRAJECTORY in lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["missing_topics"]) == {topics.JOINT_TRAJECTORY, topics.STABILITY, topics.OBSTACLES,
                                              topics.MIN_OBSTACLE_DISTANCE, topics.PLAN_STATUS}
    assert summary["plots"] == ["head_path.png"] and (out / "head_path.png").exists()
    assert "tracking.png" in summary["skipped_plots"] and not (out / "dmin.png").exists()


def test_unreadable_bag_is_one_line(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("not: a bag\n")
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "report", str(tmp_path / "bag"),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1
    assert res.stderr.startswith("snake-head report: cannot read bag")


def test_a_trajectory_the_sim_rejected_is_not_the_commanded_motion():
    # the sim says which trajectory it rejected (sim_status: a refused execution event); the
    # report's commanded reference holds on then, as the sim did, instead of counting its
    # motion as tracking error (a demo run under load showed 1.7 deg "error" for a rejected one)
    from snake_head_msgs_py.joint_trajectory import JointTrajectoryData
    from snake_head_sim.tools import report_data as rd

    robot = load_robot()
    q0 = rest_state(robot).q
    t_ns = np.arange(0, 3_000_000_000, 10_000_000, dtype=np.int64)
    run = rd.RunData(counts={}, js_t=t_ns, js_q=np.tile(q0, (t_ns.size, 1)), js_log=t_ns)
    target = q0.copy()
    target[8] += 0.2
    times = np.array([0, 1_000_000_000], dtype=np.int64)
    moving = JointTrajectoryData(tuple(robot.joint_names), times, np.vstack((q0, target)), np.zeros((2, 16)),
                                 np.zeros((2, 16)), 500_000_000, "")
    run.trajectories = [(400_000_000, moving)]
    followed = rd.commanded_positions(run, robot)
    assert followed[-1, 8] == pytest.approx(target[8])
    run.rejected = {500_000_000}
    np.testing.assert_array_equal(rd.commanded_positions(run, robot), run.js_q)
