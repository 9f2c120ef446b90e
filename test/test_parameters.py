"""One declaration per node parameter: the parameter files, the docs' table, the core's defaults
and the command-line options follow it, and a value out of its range is refused in one line."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.param_spec import ParamSpec, by_name, check_values, defaults, node_key, params_yaml
from snake_head_planner.model.tolerances import CONTACT_HEIGHT
from snake_head_planner.motion import planner_params as planner, trajectory as tj
from snake_head_sim.cli.main import build_parser
from snake_head_sim.cli.parameters_command import NODES, node_modules, parameters_page
from snake_head_sim.core.sim_config import SimParams
from snake_head_sim.node import sim_params as sim

ROOT = Path(__file__).resolve().parents[1]
REGENERATE = "regenerate with ./dev run snake-head parameters {node} > config/{file}"


def test_the_four_nodes_are_declared():
    assert sorted(node_modules()) == list(NODES) == ["obstacle_node", "planner_node", "recorder_node", "sim_node"]


@pytest.mark.parametrize("node", NODES)
def test_the_config_file_is_the_declaration(node):
    module = node_modules()[node]
    text = (ROOT / "config" / module.FILE_NAME).read_text()
    assert text == module.parameter_file(), REGENERATE.format(node=node, file=module.FILE_NAME)


def test_the_docs_table_is_the_declaration():
    text = (ROOT / "doc" / "parameters.md").read_text()
    assert text == parameters_page(), "regenerate with ./dev run snake-head parameters --markdown > doc/parameters.md"
    assert "doc/parameters.md" in (ROOT / "README.md").read_text()


@pytest.mark.parametrize("node", NODES)
def test_the_yaml_reads_back_as_the_declared_defaults_and_types(node):
    """Read by YAML (not by our writer): every value, with its type (1.0 stays a double)."""
    module = node_modules()[node]
    values = yaml.safe_load(module.parameter_file())[node_key(node)]["ros__parameters"]
    declared = defaults(module.PARAMETERS)
    assert values == declared
    assert {k: type(v) for k, v in values.items()} == {k: type(v) for k, v in declared.items()}
    for spec in module.PARAMETERS:
        assert spec.problem(values[spec.name]) == ""
        assert spec.low is None or spec.low <= values[spec.name] <= spec.high


@pytest.mark.parametrize("node", NODES)
def test_no_node_takes_a_topic_name_as_a_parameter(node):
    """Names are relative and moved by remapping (-r __ns:=/robot1, -r joint_states:=...)."""
    names = [spec.name for spec in node_modules()[node].PARAMETERS]
    assert names and not [n for n in names if n.endswith("_topic")]
    assert node_key(node) == f"/**/{node}" and f"\n{node_key(node)}:\n" in node_modules()[node].parameter_file()


def test_the_same_setting_has_one_name_and_one_value_in_every_node():
    tables = {node: by_name(m.PARAMETERS) for node, m in node_modules().items()}
    for name in set().union(*tables.values()):
        declared = [t[name] for t in tables.values() if name in t]
        assert len({(s.default if not isinstance(s.default, list) else tuple(s.default)) for s in declared}) == 1, name
    assert "trajectory_topic" not in tables["planner_node"]  # the sim's name for it, joint_trajectory_topic


def test_shared_constants_have_one_home(robot):
    p, s = by_name(planner.PARAMETERS), by_name(sim.PARAMETERS)
    assert p["max_obstacles"].default == s["max_obstacles"].default == Acceptance(robot).max_obstacles
    assert SimParams.__dataclass_fields__["max_obstacles"].default == s["max_obstacles"].default
    assert s["contact_band"].default == CONTACT_HEIGHT
    options = ModifiedOptions()
    assert p["head_tolerance"].default == options.head_tolerance
    assert p["head_angle_tolerance"].default == options.head_angle_tolerance == math.radians(2.0)
    assert p["energy_threshold"].default == options.energy_threshold and p["window"].default == options.window


def test_the_trajectory_settings_default_to_the_node_parameters():
    config, declared = tj.TrajectoryConfig(), planner.load_defaults()
    named = [f.name for f in dataclasses.fields(config) if f.name in declared]
    assert len(named) == 17
    assert {n: getattr(config, n) for n in named} == {n: declared[n] for n in named}
    from_node = tj.config_from_parameters(declared)
    assert {n: getattr(from_node, n) for n in named} == {n: declared[n] for n in named}
    modified = from_node.plan_options.modified
    assert (modified.head_tolerance, modified.head_angle_tolerance, modified.window) == (
        declared["head_tolerance"], declared["head_angle_tolerance"], declared["window"])


def test_command_line_options_take_default_and_help_from_the_declaration():
    p = by_name(planner.PARAMETERS)
    goal = ["--position", "0", "0", "0.4", "--tangent", "1", "0", "0"]
    plan = build_parser().parse_args(["plan", *goal])
    assert (plan.k, plan.method, plan.energy_threshold, plan.window, plan.head_tolerance) == tuple(
        p[n].default for n in ("k", "method", "energy_threshold", "window", "head_tolerance"))
    assert math.radians(plan.head_angle_tolerance) == pytest.approx(p["head_angle_tolerance"].default, rel=1e-15)
    traj = build_parser().parse_args(["trajectory", *goal])
    assert (traj.planning_work, traj.planning_time, traj.seed) == tuple(
        p[n].default for n in ("planning_work", "planning_time", "seed"))
    record = build_parser().parse_args(["record", "--all", "-o", "x"])
    declared = by_name(node_modules()["recorder_node"].PARAMETERS)
    assert (record.max_bag_duration, record.max_bag_size, record.compression) == tuple(
        declared[n].default for n in ("max_bag_duration", "max_bag_size", "compression"))
    helps = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "plan", "--help"], capture_output=True,
                           text=True, timeout=60).stdout
    helps = " ".join(helps.split())
    assert f"{p['energy_threshold'].summary} (default 2.25 1/m; parameter energy_threshold)" in helps


def test_a_parameter_file_is_checked_against_the_declaration(tmp_path):
    path = tmp_path / "planner.yaml"
    values = planner.load_defaults()
    values["joint_velocity_limit"] = 1  # a whole number for a double, as YAML writes it
    path.write_text(yaml.safe_dump({"planner_node": {"ros__parameters": {**values, "use_sim_time": True}}}))
    assert planner.load_defaults(path)["joint_velocity_limit"] == 1.0
    for change, words in (({"zmp_margin": 2.0}, r"zmp_margin 2\.0 is outside \[0\.0, 0\.5\] m"),
                          ({"window": 3.5}, "window must be an integer, got 3.5"),
                          ({"trajectory_topic": "/t"}, r"unknown \['trajectory_topic'\]")):
        path.write_text(yaml.safe_dump({"planner_node": {"ros__parameters": {**values, **change}}}))
        with pytest.raises(ValueError, match=f"^planner parameter file {path}: .*{words}"):
            planner.load_defaults(path)
        res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "parameters", "planner_node", "--check",
                              str(path)], capture_output=True, text=True, timeout=60)
        lines = [line for line in res.stderr.splitlines() if not line.startswith("pybullet build time")]
        assert res.returncode == 1 and res.stdout == "" and len(lines) == 1 and "planner.yaml: " in lines[0]
    with pytest.raises(ValueError, match=r"missing \['gui'\]"):
        check_values(sim.PARAMETERS, {k: v for k, v in sim.load_defaults().items() if k != "gui"}, "f")
    assert check_values(sim.PARAMETERS, {"gui": True}, "f", complete=False) == {"gui": True}


def test_the_generated_yaml_writes_every_kind_of_value():
    specs = (ParamSpec("tiny", 1e-05, "a small double", "m", 0.0, 1.0), ParamSpec("name", 'a "quoted": #', "text"),
             ParamSpec("flags", (1.5, -2.0), "doubles"), ParamSpec("none", (), "empty", type="string_array"),
             ParamSpec("enabled", False, "flag"), ParamSpec("count", 2**40, "big", "", 0, 2**62))
    back = yaml.safe_load(params_yaml("n", specs, "header"))["/**/n"]["ros__parameters"]
    assert back == {"tiny": 1e-05, "name": 'a "quoted": #', "flags": [1.5, -2.0], "none": [], "enabled": False,
                    "count": 2**40}


@pytest.mark.ros
def test_the_node_refuses_out_of_range_values_at_start_and_at_run_time():
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.parameter import Parameter

    from snake_head_msgs_py.parameters import declare_parameters

    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "-p", "window:=4", "-p", "initial_joint_positions:=[0.5]"])
    try:
        node = rclpy.create_node("planner_node", context=context)
        values = declare_parameters(node, planner.PARAMETERS)
        assert values["window"] == 4 and values == {**planner.load_defaults(), "window": 4}
        described = node.describe_parameters(["zmp_margin", "window", "robot_file"])
        assert described[0].floating_point_range[0].to_value == 0.5 and described[0].description.startswith("m, ")
        assert described[1].integer_range[0].to_value == 9 and described[2].read_only
        result = node.set_parameters([Parameter("zmp_margin", value=2.0)])[0]
        assert not result.successful and "zmp_margin out of range" in result.reason
        assert "\n" not in result.reason and node.get_parameter("zmp_margin").value == 0.005
        assert node.set_parameters([Parameter("zmp_margin", value=0.01)])[0].successful
        node.destroy_node()
        node = rclpy.create_node("sim_node", context=context)
        assert declare_parameters(node, sim.PARAMETERS)["initial_joint_positions"] == [0.5]
        node.destroy_node()
        bad = rclpy.create_node("planner_node", context=context, cli_args=["--ros-args", "-p", "window:=20"])
        with pytest.raises(ParameterException, match="window out of range"):
            declare_parameters(bad, planner.PARAMETERS)
        bad.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
