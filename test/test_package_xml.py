"""Each package.xml is what rosdep and colcon users expect: every dependency key is a real rosdep
key or ROS package (the allow-list below, each with where it comes from), and every third-party
module the package's source imports is declared — as a key, or as a pip-only comment for the few
that have no rosdep key (and those are in requirements.txt)."""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("snake_head_msgs_py", "snake_head_planner", "snake_head_sim")
_PYTHON_YAML = "rosdistro rosdep/python.yaml"
_ROS = "ros package (Jazzy, rosdistro jazzy/distribution.yaml)"
# key -> its source: rosdistro's rosdep files (checked at ros/rosdistro 8468e88, 2026-08-22) or a
# package of the Jazzy distribution. "-pip" keys are installed by rosdep with pip.
ALLOWED = {
    "python3-numpy": _PYTHON_YAML, "python3-scipy": _PYTHON_YAML, "python3-yaml": _PYTHON_YAML,
    "python3-matplotlib": _PYTHON_YAML, "python3-tqdm": _PYTHON_YAML, "python3-imageio": _PYTHON_YAML,
    "python3-pytest": _PYTHON_YAML, "python3-hypothesis": _PYTHON_YAML, "python3-websockets": _PYTHON_YAML,
    "python-fcl-pip": _PYTHON_YAML, "python3-pybullet-pip": _PYTHON_YAML, "python3-rosbags-pip": _PYTHON_YAML,
    "mcap-ros2-support": _PYTHON_YAML,
    **{name: _ROS for name in (
        "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "geometry_msgs", "sensor_msgs",
        "trajectory_msgs", "nav_msgs", "visualization_msgs", "diagnostic_msgs", "rosgraph_msgs", "std_srvs",
        "tf2_msgs", "control_msgs", "action_msgs", "launch", "launch_ros", "ament_index_python")},
    **{name: "this repository" for name in PACKAGES},
}
# imported module -> the key that provides it
PROVIDES = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm", "imageio": "python3-imageio", "fcl": "python-fcl-pip", "pybullet": "python3-pybullet-pip",
    "rosbags": "python3-rosbags-pip", "mcap": "mcap-ros2-support", "mcap_ros2": "mcap-ros2-support",
}
# imported module -> its pip name, for the pip-only comments
PIP_NAME = {"ompl": "ompl", "numba": "numba", "dask": "dask[distributed]", "distributed": "dask[distributed]",
            "pyarrow": "pyarrow", "zstandard": "zstandard", "foxglove": "foxglove-sdk"}
_DEPENDS = ("depend", "exec_depend", "build_depend", "build_export_depend", "test_depend", "buildtool_depend")


def _manifest(package: str) -> tuple[set[str], set[str]]:
    """(keys, pip-only names) of a package.xml."""
    text = (ROOT / "src" / package / "package.xml").read_text()
    root = ET.fromstring(text)
    keys = {e.text.strip() for tag in _DEPENDS for e in root.iter(tag)}
    return keys, set(re.findall(r"<!--\s*pip-only:\s*(\S+)", text))


def _imports(package: str) -> set[str]:
    """Top-level modules the package's source imports, minus the standard library."""
    names = set()
    for path in (ROOT / "src" / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"__future__", package}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_key_is_a_rosdep_key_or_a_ros_package(package):
    keys, _ = _manifest(package)
    unknown = sorted(keys - set(ALLOWED))
    assert not unknown, f"{package}/package.xml: not rosdep keys: {unknown}"
    assert "python3-pybullet" not in keys  # the key users reported: rosdep has python3-pybullet-pip


@pytest.mark.parametrize("package", PACKAGES)
def test_every_third_party_import_is_declared(package):
    keys, pip_only = _manifest(package)
    missing = []
    for module in sorted(_imports(package)):
        if module in PIP_NAME:
            ok = PIP_NAME[module] in pip_only
        else:
            ok = PROVIDES.get(module, module) in keys
        if not ok:
            missing.append(module)
    assert not missing, f"{package}: imported but not declared in package.xml: {missing}"


def test_pip_only_dependencies_are_in_requirements():
    pinned = {re.split(r"[=<>\[ ]", line)[0].lower() for line in (ROOT / "requirements.txt").read_text().splitlines()
              if line and not line.startswith("#")}
    for package in PACKAGES:
        for name in _manifest(package)[1]:
            assert name.split("[")[0].lower() in pinned, f"{package}: pip-only {name} not in requirements.txt"
