"""The paper's three-sphere scenario (Sec. 4.2) planned offline, scenario files and
`snake-head scenario` / `snake-head plan --obstacles` as a user runs them."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from paper import REFERENCE  # test/data/paper_reference.yaml
from snake_head_planner.avoidance.elevation import base_chain_points
from snake_head_planner.curves import bezier
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.config import default_robot_file
from snake_head_planner.studies.scenario import load_scenario, load_spheres, run_scenario, scenario_from_dict
from snake_head_planner.studies.scenario_report import run_to_dict

CONFIG = default_robot_file().parent
PAPER = CONFIG / "scenarios" / "paper_obstacles.yaml"


def snake_head(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", *args], capture_output=True, text=True,
                          timeout=180)


@pytest.fixture(scope="module")
def paper():
    return load_scenario(PAPER)


@pytest.fixture(scope="module")
def runs(robot, paper):
    return run_scenario(robot, paper, avoidance=True), run_scenario(robot, paper, avoidance=False)


# ---- the scenario file ------------------------------------------------------------------------------


def test_paper_scenario_has_the_three_spheres_of_section_4_2(robot, paper):
    ref = REFERENCE["obstacle_scenario"]  # Sec. 4.2
    assert Acceptance.tolerance_length == ref["tolerance_length"]  # l_t, the one the whole suite uses
    assert {s.radius for s in paper.spheres} == {ref["sphere_radius"]}
    np.testing.assert_allclose(paper.base_points, REFERENCE["base_link_end_points"])
    np.testing.assert_allclose([s.centre for s in paper.spheres], ref["spheres"], atol=0)
    assert [s.id for s in paper.spheres] == [1, 2, 3] and {s.radius for s in paper.spheres} == {0.05}
    # the default base reproduces the paper's base points (checked on load, within 1 cm)
    assert np.abs(base_chain_points(robot) - paper.base_points).max() < 0.01
    assert len(paper.waypoints) >= 12


def test_waypoints_pass_through_the_gap_1_2_then_the_gap_1_3(paper):
    """The head tip crosses the plane of the sphere centres at the middle of the gap between
    sphere 1 and 2, draws back, and crosses again at the middle of the gap between 1 and 3."""
    c = np.array([s.centre for s in paper.spheres])
    normal = np.cross(c[1] - c[0], c[2] - c[0])
    normal /= np.linalg.norm(normal)
    tips = np.array([w.position for w in paper.waypoints])
    side = np.sign((tips - c[0]) @ normal)
    crossings = np.flatnonzero(side[:-1] != side[1:])
    assert len(crossings) == 3  # through 1-2, back, through 1-3
    for k, (a, b) in zip(crossings[[0, 2]], ((0, 1), (0, 2))):
        middle = 0.5 * (c[a] + c[b])
        for tip in tips[k : k + 2]:
            off_axis = (tip - middle) - ((tip - middle) @ normal) * normal
            assert np.linalg.norm(off_axis) < 1e-3  # on the line through the gap's middle


# ---- planned: Fig. 22 offline -------------------------------------------------------------------------


def test_without_avoidance_some_link_collides(runs):
    _, plain = runs
    d_min = plain.d_min
    assert np.all(np.isfinite(d_min))
    assert np.any(d_min <= 0.0)
    assert all(k.degree == 4 and k.iterations == 0 for k in plain.keyframes)
    collided = [k for k in plain.keyframes if k.d_min <= 0.0]
    assert all(k.plan.reason_code == "obstacle" for k in collided)
    assert not plain.ok


def test_with_avoidance_every_keyframe_is_clear_and_valid(robot, runs, paper):
    avoided, plain = runs
    assert avoided.ok, avoided.failures()
    assert np.all(avoided.d_min > 0.0)
    for k, q in zip(avoided.keyframes, plain.keyframes):
        plan = k.plan
        assert plan.ok and plan.validity.valid, (k.waypoint.name, plan.reason)
        assert plan.validity.stability.margin > 0.0
        ctrl = plan.backbone.control_points
        h = ctrl.shape[0] - 1
        assert float(bezier.arc_length(ctrl)) == pytest.approx(robot.upper_length, abs=1e-9)
        end = h * (ctrl[-1] - ctrl[-2])
        np.testing.assert_allclose(end / np.linalg.norm(end), k.waypoint.tangent, atol=1e-12)
        np.testing.assert_allclose(ctrl[-1], k.waypoint.position, atol=0)
        if q.d_min <= 0.0:  # collided without avoidance: reshaped by degree elevation
            assert h >= 5 and k.iterations >= 1
        else:  # clear already: the quartic is kept
            assert h == 4 and k.iterations == 0
    assert avoided.max_joint_jump <= paper.max_joint_jump


def test_keyframes_are_warm_started_from_the_previous_one(robot, paper, runs):
    """A keyframe planned again on its own with the previous keyframe's joint angles as the
    warm start is the run's keyframe: the run passes them on."""
    avoided, _ = runs
    from snake_head_planner.motion.plan import PlanOptions, plan_head_pose

    k = next(k for k in avoided.keyframes if k.degree > 4)
    previous = avoided.keyframes[k.index - 1].plan.q
    again = plan_head_pose(robot, k.waypoint.position, k.waypoint.tangent,
                           PlanOptions(obstacles=paper.spheres, initial_q=previous))
    np.testing.assert_allclose(again.q, k.plan.q, atol=1e-9)


def test_run_to_dict_reports_every_keyframe(runs):
    avoided, _ = runs
    out = run_to_dict(avoided)
    assert out["ok"] is True and out["avoidance"] is True and len(out["keyframes"]) == len(avoided.keyframes)
    first, later = out["keyframes"][0], out["keyframes"][1:]
    assert first["joint_jump"] is None and all(k["joint_jump"] >= 0 for k in later)
    for key in ("min_obstacle_distance", "degree", "avoidance_iterations", "discretization_error",
                "stability_margin", "joint_jump", "joint_positions", "control_points"):
        assert key in first
    json.dumps(out)


def test_a_joint_jump_over_the_bound_fails_the_keyframe(robot, paper):
    tight = scenario_from_dict({**_doc(), "max_joint_jump": 0.01, "waypoints": _doc()["waypoints"][:3]})
    run = run_scenario(robot, tight, avoidance=True)
    assert not run.ok
    assert any("jumps" in f and "more than the 0.6 deg allowed" in f for f in run.failures())


# ---- bad input ----------------------------------------------------------------------------------------------


def _doc() -> dict:
    return yaml.safe_load(PAPER.read_text())


def _bad(**change) -> dict:
    doc = copy.deepcopy(_doc())
    for key, value in change.items():
        doc[key] = value
    return doc


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["spheres"][1].update(radius=0.0), r"spheres\[1\]: sphere 2: radius must be a positive length"),
        (lambda d: d["spheres"][2].update(radius=float("nan")), r"spheres\[2\]: sphere 3: radius must be a positive"),
        (lambda d: d["spheres"][0].update(radius=-0.05), r"spheres\[0\]: sphere 1: radius must be a positive length"),
        (lambda d: d.update(waypoints=[]), r"'waypoints' is empty"),
        (lambda d: d["waypoints"][4].update(tangent=[0, 0, 0]), r"waypoints\[4\] \('e'\): tangent .* zero length"),
        (lambda d: d["waypoints"][2].update(position=[0, 1]), r"waypoints\[2\] \('c'\): position must be 3"),
        (lambda d: d["waypoints"][2].pop("tangent"), r"waypoints\[2\] \('c'\): missing 'tangent'"),
        (lambda d: d.pop("spheres"), r"missing 'spheres'"),
        (lambda d: d.update(obstacles=[]), r"unknown scenario keys \['obstacles'\]"),
        (lambda d: d["spheres"].append({"id": 1, "centre": [0, 0, 1], "radius": 0.1}), r"sphere ids must be unique"),
    ],
)
def test_malformed_scenarios_name_the_entry(edit, message):
    doc = copy.deepcopy(_doc())
    edit(doc)
    with pytest.raises(ValueError, match=message):
        scenario_from_dict(doc)


def test_spheres_no_plan_can_get_around_are_refused_before_planning(robot):
    on_base = _bad(spheres=_doc()["spheres"] + [{"id": 9, "centre": [-0.3, 0.19, 0.0], "radius": 0.04}])
    with pytest.raises(ValueError, match=r"sphere 9 overlaps the base part"):
        run_scenario(robot, scenario_from_dict(on_base))
    goal = _doc()["waypoints"][11]["position"]
    holding = _bad(spheres=_doc()["spheres"] + [{"id": 8, "centre": goal, "radius": 0.01}])
    with pytest.raises(ValueError, match=r"sphere 8 contains the goal point of waypoint 'f7'"):
        run_scenario(robot, scenario_from_dict(holding))
    moved = _bad(base_points=[[x + 0.05, y, z] for x, y, z in _doc()["base_points"]])
    with pytest.raises(ValueError, match=r"the robot's base is 0.05\d* m from base_points at .*: the spheres are placed for another base"):
        run_scenario(robot, scenario_from_dict(moved))


def test_sphere_files_for_plan(tmp_path):
    good = tmp_path / "spheres.yaml"
    good.write_text("- {id: 4, centre: [0.0, 0.0, 1.0], radius: 0.05}\n- {centre: [0.1, 0.0, 1.0], radius: 0.02}\n")
    spheres = load_spheres(good)
    assert [s.id for s in spheres] == [4, 2] and spheres[1].radius == 0.02
    assert len(load_spheres(PAPER)) == 3  # a scenario file works too
    bad = tmp_path / "bad.yaml"
    bad.write_text("- {id: 1, centre: [0, 0, 1], radius: -1}\n")
    with pytest.raises(ValueError, match=r"bad.yaml: spheres\[0\]: sphere 1: radius"):
        load_spheres(bad)
    bad.write_text("spheres: [\n")
    with pytest.raises(ValueError, match=r"bad.yaml: not valid YAML at line"):
        load_spheres(bad)


# ---- the command line -------------------------------------------------------------------------------------


def test_scenario_command_json_and_plot(tmp_path):
    png = tmp_path / "fig22.png"
    res = snake_head("scenario", str(PAPER), "--json", "--plot", str(png))
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["ok"] is True and out["avoidance"] is True
    assert all(k["min_obstacle_distance"] > 0 for k in out["keyframes"])
    assert max(k["degree"] for k in out["keyframes"]) >= 5
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_scenario_command_without_avoidance_reports_the_collisions():
    res = snake_head("scenario", str(PAPER), "--no-avoidance")
    assert res.returncode == 1
    assert "d_min mm" in res.stdout and "obstacles" in res.stdout
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("snake-head scenario: ") and "keyframes failed" in err[0]
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("waypoints: [\n", "not valid YAML"),
        ("spheres: []\nwaypoints: []\n", "'waypoints' is empty"),
        ("spheres: [{id: 2, centre: [0, 0, 1], radius: .nan}]\nwaypoints: [{position: [0, 0, 1], tangent: [0, 0, 1]}]\n",
         "sphere 2: radius must be a positive length"),
    ],
)
def test_scenario_command_bad_files_fail_in_one_line(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    res = snake_head("scenario", str(path))
    assert res.returncode == 1 and res.stdout == ""
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in res.stderr


def test_plan_command_with_obstacles(tmp_path):
    spheres = tmp_path / "spheres.yaml"
    spheres.write_text(yaml.safe_dump([{"id": s["id"], "centre": s["centre"], "radius": s["radius"]}
                                       for s in _doc()["spheres"]]))
    res = snake_head("plan", "--position", "-0.1702", "0.1667", "0.3199", "--tangent", "0.1947", "0.9809", "0",
                     "--obstacles", str(spheres), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "ok" and out["degree"] >= 5 and out["min_obstacle_distance"] > 0
    assert out["avoidance"]["success"] is True and out["avoidance"]["iterations"] >= 1
    assert len(out["control_points"]) == out["degree"] + 1
    spheres.write_text("- {id: 3, centre: [-0.17, 0.16, 0.32], radius: 0.02}\n")
    res = snake_head("plan", "--position", "-0.1702", "0.1667", "0.3199", "--tangent", "0.1947", "0.9809", "0",
                     "--obstacles", str(spheres))
    assert res.returncode == 1 and res.stderr.strip() == (
        "snake-head plan: sphere 3 contains the goal point (0.0067 m from its centre, radius 0.0200 m)")
