"""robot.yaml validated as a whole at load: each bad value refused in one line naming the key, the
value and the rule, by the loader and by every command and node that loads the file; the edges
of each range accepted, and a robot built from edge values loads into pybullet."""

from __future__ import annotations

import copy
import math
import shutil
import subprocess
import sys

import pybullet
import pytest
import yaml

from ros_env import isolated_domain
from snake_head_planner.model.config import config_dir, default_robot_file
from snake_head_planner.model.robot import load_robot, robot_from_dict
from snake_head_sim.core.urdf import robot_urdf

SHIPPED = yaml.safe_load(default_robot_file().read_text())


def _doc(**changes) -> dict:
    """The shipped robot document with ``section.key`` (``__`` for the dot) set to each value."""
    doc = copy.deepcopy(SHIPPED)
    for path, value in changes.items():
        section, key = path.split("__") if "__" in path else ("", path)
        (doc[section] if section else doc)[key] = value
    return doc


# (change, the words the one line must hold: key, value, rule)
BAD = [
    ({"robot__module_mass": -0.2}, ["robot.module_mass", "-0.2", "[0.001, 100] kg"]),
    ({"robot__module_mass": 0}, ["robot.module_mass", "= 0", "[0.001, 100] kg"]),
    ({"robot__joint_limit_deg": 500}, ["robot.joint_limit_deg", "500", "(0, 180] deg"]),
    ({"robot__joint_limit_deg": 0}, ["robot.joint_limit_deg", "= 0", "(0, 180] deg"]),
    ({"robot__link_lengths": [0.0865] * 16}, ["robot.link_lengths", "16 entries", "17"]),
    ({"robot__modules": 0}, ["robot.modules", "= 0", "[2, 1000]"]),
    ({"robot__modules": 1}, ["robot.modules", "= 1", "[2, 1000]"]),
    ({"robot__modules": 16.5}, ["robot.modules", "16.5", "integer"]),
    ({"robot__link_envelope_radius": float("nan")}, ["robot.link_envelope_radius", "nan"]),
    ({"robot__link_envelope_radius": -0.03}, ["robot.link_envelope_radius", "-0.03", "[0.0215, 1] m"]),
    ({"robot__link_envelope_radius": 0.01}, ["robot.link_envelope_radius", "0.01", "half the section"]),
    ({"robot__module_length": 0}, ["robot.module_length", "= 0", "[0.001, 10] m"]),
    ({"robot__joint_velocity_limit": 1e308}, ["robot.joint_velocity_limit", "1e+308", "(0, 20] rad/s"]),
    ({"robot__joint_velocity_limit": float("inf")}, ["robot.joint_velocity_limit", "inf"]),
    ({"robot__joint_acceleration_limit": 1e6}, ["robot.joint_acceleration_limit", "1000000", "(0, 500] rad/s^2"]),
    ({"robot__joint_effort_limit": -5}, ["robot.joint_effort_limit", "-5", "(0, 1000] N m"]),
    ({"robot__module_section": [0.043, float("nan")]}, ["robot.module_section[1]", "nan"]),
    ({"robot__module_section": [0.043]}, ["robot.module_section", "1 entries", "2"]),
    ({"robot__base_links": 16}, ["robot.base_links", "16", "[1, 15]"]),
    ({"robot__base_links": True}, ["robot.base_links", "True", "integer"]),
    ({"robot__axes": {"pitch": [0, 0, 0], "yaw": [0, 0, 1]}}, ["robot.axes.pitch", "zero vector"]),
    ({"robot__axes": {"pitch": [0, -1, 0]}}, ["robot.axes.yaw", "missing"]),
    ({"robot__joint_types": ["pitch", "roll"]}, ["robot.joint_types[1]", "roll", "pitch, yaw"]),
    ({"robot__name": ""}, ["robot.name", "non-empty"]),
    ({"robot__mass_model": "lumped"}, ["robot.mass_model", "lumped", "linear_density"]),
    ({"robot__joint_limit_degs": 99}, ["robot.joint_limit_degs", "unknown key"]),
    ({"base__tail_position": [0.0, float("inf"), 0.0]}, ["base.tail_position[1]", "inf", "finite"]),
    ({"base__tail_link_heading_deg": "north"}, ["base.tail_link_heading_deg", "north", "finite"]),
    ({"base__central_angle": 7.0}, ["base.central_angle", "7", "(0, 6.28319] rad"]),
    ({"base__turn": "up"}, ["base.turn", "up", "left, right"]),
    ({"ground__surface_z": 0.5}, ["ground.surface_z", "0.5", "[-1, 0] m"]),
    ({"ground__friction": 0.0}, ["ground.friction", "0.0", "(0, 10]"]),
    ({"ground__friction": -0.5}, ["ground.friction", "-0.5", "(0, 10]"]),
    ({"ground__friction": float("nan")}, ["ground.friction", "nan", "(0, 10]"]),
    ({"ground__friction": "rubber"}, ["ground.friction", "rubber", "(0, 10]"]),
    ({"rest_joint_positions": [0.0] * 15}, ["rest_joint_positions", "15 entries", "16"]),
    ({"rest_joint_positions": [0.0] * 15 + [2.0]}, ["rest_joint_positions[15]", "2.0", "joint limit"]),
    ({"robot": [1, 2]}, ["robot", "mapping"]),
    ({"extra": 1}, ["extra", "unknown top-level key"]),
]


@pytest.mark.parametrize("change, words", BAD, ids=[next(iter(c)) + "=" + repr(next(iter(c.values())))[:20]
                                                    for c, _ in BAD])
def test_each_bad_value_is_refused_in_one_line_naming_key_value_and_rule(change, words):
    with pytest.raises(ValueError) as err:
        robot_from_dict(_doc(**change))
    text = str(err.value)
    assert "\n" not in text and text.startswith("robot file: "), text
    for word in words:
        assert word in text, (word, text)


def test_a_missing_key_is_named():
    doc = _doc()
    del doc["robot"]["module_mass"]
    with pytest.raises(ValueError, match=r"robot\.module_mass: missing key"):
        robot_from_dict(doc)
    with pytest.raises(ValueError, match="expected a mapping"):
        robot_from_dict(None)


@pytest.mark.parametrize("change", [
    {"robot__joint_limit_deg": 180},
    {"robot__joint_velocity_limit": 20.0},
    {"robot__joint_acceleration_limit": 500},
    {"robot__link_envelope_radius": 0.0215},  # exactly half the 43 mm section
    {"base__central_angle": 2 * math.pi},
    {"ground__surface_z": 0.0},
    {"ground__friction": 10.0},
    {"rest_joint_positions": [math.radians(99)] * 16},
])
def test_the_edges_of_each_range_are_accepted(change):
    robot = robot_from_dict(_doc(**change))
    key, value = next(iter(change.items()))
    if key == "robot__joint_limit_deg":
        assert robot.upper_limits[0] == pytest.approx(math.pi)


def test_the_shipped_file_passes_and_builds_table_one():
    robot = load_robot()
    assert robot.n_links == SHIPPED["robot"]["modules"] + 1 == 17
    assert robot.total_mass == pytest.approx(SHIPPED["robot"]["modules"] * SHIPPED["robot"]["module_mass"])


def test_the_smallest_robot_the_schema_accepts_loads_into_pybullet(tmp_path):
    # modules 2, the lightest module, the shortest links: what the schema lets through must
    # build a URDF that pybullet loads (a negative mass made it fail in its loader)
    doc = _doc(robot__modules=2, robot__link_lengths=[0.001, 0.001, 0.001], robot__base_links=1,
               robot__module_mass=0.001, robot__module_length=0.001, robot__module_section=[0.001, 0.001],
               robot__link_envelope_radius=0.0005)
    robot = robot_from_dict(doc)
    urdf = tmp_path / "small.urdf"
    urdf.write_text(robot_urdf(robot))
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(urdf), physicsClientId=client)
        assert pybullet.getNumJoints(body, physicsClientId=client) == robot.n_joints == 2
        masses = [pybullet.getDynamicsInfo(body, j, physicsClientId=client)[0] for j in range(-1, 2)]
        assert masses == pytest.approx(list(robot.link_masses))
    finally:
        pybullet.disconnect(client)


def test_the_file_path_is_named_in_the_loader_line(tmp_path):
    bad = tmp_path / "robot.yaml"
    bad.write_text(yaml.safe_dump(_doc(robot__module_mass=-0.2)))
    with pytest.raises(ValueError, match=rf"^robot file {bad}: robot\.module_mass = -0\.2: "):
        load_robot(bad)


def _bad_config(tmp_path):
    config = tmp_path / "config"
    shutil.copytree(config_dir(), config)
    (config / "robot.yaml").write_text(yaml.safe_dump(_doc(robot__module_mass=-0.2)))
    return config


def _one_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip() and not line.startswith("pybullet build time")]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


@pytest.mark.parametrize("command", [["urdf"], ["demo", "--no-gif"], ["plan", "--position", "0", "0", "0.4",
                                                                         "--tangent", "0", "0", "1"]])
def test_every_command_refuses_the_bad_file_in_one_line(tmp_path, command):
    config = _bad_config(tmp_path)
    env = dict(__import__("os").environ, SNAKE_HEAD_CONFIG_DIR=str(config))
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", *command, *(
        ["--out", str(tmp_path / "out")] if command[0] == "demo" else [])],
        env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and res.stdout == ""
    line = _one_line(res.stderr)
    assert line.startswith(f"snake-head {command[0]}: robot file ") and "robot.module_mass = -0.2" in line, line
    assert not (tmp_path / "out").exists()  # the demo refused before making its output folder


@pytest.mark.ros
@pytest.mark.parametrize("module", ["snake_head_sim.node.sim_node", "snake_head_planner.node.planner_node",
                                    "snake_head_sim.node.obstacle_node"])
def test_every_node_refuses_the_bad_file_in_one_fatal_line(tmp_path, module):
    config = _bad_config(tmp_path)
    with isolated_domain(tmp_path / "ros_log") as (_, env):
        env = dict(env, SNAKE_HEAD_CONFIG_DIR=str(config))
        res = subprocess.run([sys.executable, "-m", module, "--ros-args"], env=env, capture_output=True,
                             text=True, timeout=120)
    assert res.returncode == 1, res.stderr
    line = _one_line(res.stderr)
    assert "[FATAL]" in line and "robot.module_mass = -0.2" in line and "[0.001, 100] kg" in line, line
