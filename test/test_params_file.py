"""Parameter values that cannot be safe are out of range, and a node's ``--params-file`` is checked
before rclpy reads it (:mod:`snake_head_planner.node.params_file`): each bad file is one line naming the
file and what is wrong with it. The nodes' side (one FATAL line, exit 1) is in test_node_startup.py."""

from __future__ import annotations

import pytest

from snake_head_planner.model.param_spec import check_values
from snake_head_planner.motion import planner_params as planner
from snake_head_planner.node.params_file import check_command_line, fully_qualified_name, params_files, section_applies
from snake_head_sim.node import sim_params as sim


@pytest.mark.parametrize("specs, name, value", [
    (planner.PARAMETERS, "zmp_margin", -0.5),  # a ZMP allowed outside the support polygon
    (planner.PARAMETERS, "obstacle_clearance", -1.0),  # links allowed a metre into a sphere
    (planner.PARAMETERS, "max_obstacles", 100000),  # hours of planning for one goal
    (sim.PARAMETERS, "max_obstacles", 100000),
    (sim.PARAMETERS, "max_steps_per_tick", 10000),  # seconds in one executor turn: no callback meanwhile
    (sim.PARAMETERS, "joint_state_rate", 10000.0),  # 10,000 messages a second from one Python node
])
def test_unsafe_values_are_out_of_range(specs, name, value):
    with pytest.raises(ValueError, match=f"^f: {name} .* is outside"):
        check_values(specs, {name: value}, "f", complete=False)


def test_a_rate_above_the_physics_rate_is_refused_not_rounded():
    values = sim.load_defaults()
    assert sim.node_config({**values, "clock_rate": 1000.0}).clock_every == 1
    too_fast = r"^clock_rate = 400 Hz exceeds the physics rate 200 Hz \(time_step = 0.005 s\)"
    with pytest.raises(ValueError, match=too_fast):
        sim.node_config({**values, "time_step": 0.005, "clock_rate": 400.0})


def test_the_params_files_and_the_node_name_come_from_the_ros_arguments():
    argv = ["prog", "--params-file", "not.yaml", "--ros-args", "--params-file", "a.yaml", "-r", "__ns:=/robot1",
            "--", "x", "--ros-args", "-r", "__node:=other", "--params-file", "b.yaml"]
    assert params_files(argv) == ["a.yaml", "b.yaml"]
    assert fully_qualified_name(argv, "planner_node") == "/robot1/other"
    assert fully_qualified_name(["--ros-args", "-r", "sim_node:__ns:=/r"], "planner_node") == "/planner_node"
    assert fully_qualified_name(["--ros-args", "-r", "planner_node:__ns:=r"], "planner_node") == "/r/planner_node"


@pytest.mark.parametrize("key, applies", [
    ("planner_node", True), ("/planner_node", True), ("/**", True), ("/**/planner_node", True),
    ("/robot1/planner_node", False), ("sim_node", False), ("/*", True), ("/*/planner_node", False)])
def test_a_section_applies_as_rcl_decides(key, applies):
    assert section_applies(key, "/planner_node") is applies


def test_namespaced_sections_apply_in_their_namespace_only():
    assert section_applies("/robot1/*", "/robot1/planner_node")
    assert section_applies("/**/planner_node", "/robot1/planner_node")
    assert not section_applies("planner_node", "/robot1/planner_node")


_GOOD = "planner_node:\n  ros__parameters:\n    zmp_margin: 0.01\n    use_sim_time: true\n"
_BAD_FILES = [
    ("missing", None, "no such file"),
    ("not YAML", "planner_node: [ros__parameters\n", "not valid YAML at line"),
    ("empty", "", "is empty"),
    ("comments only", "# nothing here\n", "is empty"),
    ("a list", "- 1\n", "expected a mapping"),
    ("for another node", "sim_node:\n  ros__parameters:\n    gui: false\n",
     r"has no section for node /planner_node \(its sections: sim_node"),
    ("unknown key", "planner_node:\n  ros__parameters:\n    zmp_margn: 0.01\n",
     "/planner_node has no parameter zmp_margn"),
    ("no ros__parameters", "planner_node:\n  zmp_margin: 0.01\n", "section planner_node must be a mapping"),
    ("out of range", "planner_node:\n  ros__parameters:\n    zmp_margin: -0.5\n", "zmp_margin -0.5 is outside"),
    ("wrong type", "planner_node:\n  ros__parameters:\n    window: three\n", "window must be an integer"),
]


@pytest.mark.parametrize("case, text, words", _BAD_FILES, ids=[c[0] for c in _BAD_FILES])
def test_a_bad_params_file_is_one_line_naming_it(tmp_path, case, text, words):
    path = tmp_path / "planner.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ValueError, match=words) as err:
        check_command_line(["x", "--ros-args", "--params-file", str(path)], "planner_node", planner.PARAMETERS)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_good_files_pass(tmp_path):
    good, other = tmp_path / "planner.yaml", tmp_path / "all.yaml"
    good.write_text(_GOOD)
    # one file for several nodes: the other node's section is not this node's business
    other.write_text(_GOOD + "sim_node:\n  ros__parameters:\n    gui: false\n/**:\n  ros__parameters:\n"
                     "    use_sim_time: true\n")
    for path in (good, other):
        check_command_line(["x", "--ros-args", "--params-file", str(path)], "planner_node", planner.PARAMETERS)
    check_command_line(["x"], "planner_node", planner.PARAMETERS)
    for name, module in (("planner_node", planner), ("sim_node", sim)):
        generated = tmp_path / f"{name}.yaml"
        generated.write_text(module.parameter_file())
        check_command_line(["x", "--ros-args", "--params-file", str(generated)], name, module.PARAMETERS)
