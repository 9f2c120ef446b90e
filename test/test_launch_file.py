"""launch/demo.launch.py (for full ROS 2 installs; launch_ros is not installable here): parsed with
``ast``, every executable it starts is an entry point of its package and every parameter file it
names is in config/."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch" / "demo.launch.py"
NODES = {("snake_head_sim", "sim_node"), ("snake_head_planner", "planner_node"), ("snake_head_sim", "obstacle_node"),
         ("snake_head_sim", "recorder_node")}


def _entry_points(package: str) -> set[str]:
    text = (ROOT / "src" / package / "setup.py").read_text()
    return set(re.findall(r'"([\w-]+)\s*=\s*[\w.]+:\w+"', text))


def _nodes(tree: ast.AST) -> list[dict]:
    out = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            out.append({"package": ast.literal_eval(kw["package"]), "executable": ast.literal_eval(kw["executable"]),
                        "parameters": kw.get("parameters")})
    return out


def _config_paths(node: ast.AST) -> list[list[str]]:
    """Path parts of every ``os.path.join(config, ...)`` under ``node``."""
    found = []
    for call in ast.walk(node):
        if (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) and call.func.attr == "join"
                and call.args and getattr(call.args[0], "id", None) == "config"):
            found.append([ast.literal_eval(a) for a in call.args[1:]])
    return found


def test_launch_file_parses_and_defines_generate_launch_description():
    tree = ast.parse(LAUNCH.read_text())
    assert "generate_launch_description" in {f.name for f in tree.body if isinstance(f, ast.FunctionDef)}


def test_every_executable_is_an_entry_point_of_its_package():
    nodes = _nodes(ast.parse(LAUNCH.read_text()))
    assert {(n["package"], n["executable"]) for n in nodes} == NODES
    for n in nodes:
        assert n["executable"] in _entry_points(n["package"]), n


def test_every_parameter_file_exists_in_config():
    tree = ast.parse(LAUNCH.read_text())
    paths = _config_paths(tree)
    assert ["sim.yaml"] in paths and ["planner.yaml"] in paths and ["scenarios", "paper_obstacles.yaml"] in paths
    for parts in paths:
        assert (ROOT / "config" / Path(*parts)).is_file(), parts
    # the config folder the launch file reads is the one snake_head_planner installs
    assert 'get_package_share_directory("snake_head_planner")' in LAUNCH.read_text()


def test_planner_runs_on_sim_time():
    for n in _nodes(ast.parse(LAUNCH.read_text())):
        if n["executable"] == "planner_node":
            assert "'use_sim_time': True" in ast.unparse(n["parameters"])


def test_every_node_is_started_in_the_namespace_argument():
    tree = ast.parse(LAUNCH.read_text())
    declared = [ast.literal_eval(c.args[0]) for c in ast.walk(tree) if isinstance(c, ast.Call)
                and getattr(c.func, "id", None) == "DeclareLaunchArgument"]
    assert "namespace" in declared
    assert 'namespace = LaunchConfiguration("namespace")' in LAUNCH.read_text()
    nodes = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", None) == "Node"]
    assert len(nodes) == len(NODES)
    for call in nodes:
        assert ast.unparse({k.arg: k.value for k in call.keywords}["namespace"]) == "namespace"
