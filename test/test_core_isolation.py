"""The layers of the code base (README.md, "Layout"): which subpackage may import which, and the
planning core and the simulator importable without what they must not need (ROS, pybullet)."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import snake_head_msgs_py
import snake_head_planner
import snake_head_sim

P, S, M = "snake_head_planner", "snake_head_sim", "snake_head_msgs_py"
_PLANNER_ORDER = ("model", "curves", "discretize", "judge", "avoidance", "motion", "studies")
_BELOW = {layer: {f"{P}.{x}" for x in _PLANNER_ORDER[:i]} for i, layer in enumerate(_PLANNER_ORDER)}
_PLANNER_CORE = {f"{P}.{x}" for x in _PLANNER_ORDER}
# layer -> the layers it may import (its own always); the README's table says the same
ALLOWED = {
    **{f"{P}.{layer}": below for layer, below in _BELOW.items()},
    f"{P}.discretize": _BELOW["discretize"] | {f"{P}.judge.kernel"},  # the head-pose test of the fit
    f"{P}.node": _PLANNER_CORE | {M},
    f"{P}.cli": _PLANNER_CORE | {f"{P}.node", M},
    f"{S}.core": _PLANNER_CORE,
    f"{S}.bag": {P, M},
    f"{S}.tools": {P, M, f"{S}.bag"},
    f"{S}.node": {P, M, f"{S}.core", f"{S}.bag"},
    f"{S}.cli": {P, M, S},
    M: set(),
}


def _modules(package, packages: bool = True) -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")
                  if packages or not m.ispkg)


ALL = _modules(snake_head_planner) + _modules(snake_head_sim) + _modules(snake_head_msgs_py)
KNOWN = set(ALL) | {P, S, M}


def _path_of(module: str) -> Path:
    base = Path(sys.modules[module.split(".")[0]].__file__).parent.joinpath(*module.split(".")[1:])
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def _first_party_imports(module: str) -> set[str]:
    """Every module of ours that ``module`` imports, at its top or inside a function
    (``from package import module`` counts as the module, not the package)."""
    path = _path_of(module)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            if base.startswith("snake_head"):
                subs = {f"{base}.{a.name}" for a in node.names} & KNOWN
                found.update(subs if subs else {base})
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("snake_head"))
    return found


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[0] if parts[0] == M else ".".join(parts[:2])


def _allowed(layer: str, target: str) -> bool:
    allowed = ALLOWED[layer] | {layer}
    return any(target == a or target.startswith(a + ".") for a in allowed)




def test_every_subpackage_has_a_rule():
    layers = {_layer(m) for m in ALL if m.count(".") >= 2 or m.startswith(M)}
    assert layers <= set(ALLOWED), sorted(layers - set(ALLOWED))
    assert {f"{P}.{x}" for x in _PLANNER_ORDER} <= layers


def test_each_layer_imports_only_what_its_rule_allows():
    broken = []
    for module in ALL:
        if module.count(".") < 2 and not module.startswith(M):
            continue  # the packages' own __init__ (empty)
        layer = _layer(module)
        for target in _first_party_imports(module) - {P, S}:
            if not _allowed(layer, target):
                broken.append(f"{module} imports {target}")
    assert not broken, "\n".join(broken)


def test_the_rule_check_sees_a_broken_rule():
    """The check itself: a judge module importing the motion layer would be reported."""
    assert not _allowed(f"{P}.judge", f"{P}.motion.trajectory")
    assert not _allowed(f"{S}.tools", f"{S}.core.simulation")
    assert _allowed(f"{P}.motion", f"{P}.judge.acceptance")
    assert f"{P}.model.robot" in _first_party_imports(f"{P}.model.kinematics")


def _import_blocked(modules: list[str], blocked: list[str]) -> subprocess.CompletedProcess:
    code = "import sys\n" + "".join(f"sys.modules[{b!r}] = None\n" for b in blocked)
    code += "".join(f"import {m}\n" for m in modules)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


ROS = ["rclpy", "geometry_msgs", "sensor_msgs", "trajectory_msgs", "std_msgs", "visualization_msgs"]
ROS_ADAPTERS = {f"{P}.cli.goal_command"}  # sends goals over DDS


@pytest.mark.parametrize("where", ["planner core", "sim core"])
def test_cores_import_without_ros_or_pybullet(where):
    if where == "planner core":
        modules = [m for m in _modules(snake_head_planner) if _layer(m) in _PLANNER_CORE | {f"{P}.cli"}
                   and m not in ROS_ADAPTERS]
        blocked = [*ROS, "pybullet"]
        assert {f"{P}.curves.backbone", f"{P}.judge.acceptance", f"{P}.motion.plan"} <= set(modules)
    else:
        modules = [m for m in _modules(snake_head_sim) if _layer(m) == f"{S}.core"]
        blocked = ROS
        assert f"{S}.core.simulation" in modules
    res = _import_blocked(modules, blocked)
    assert res.returncode == 0, res.stderr


def test_tools_bag_and_command_never_load_the_simulator():
    modules = [m for m in _modules(snake_head_sim) if _layer(m) in {f"{S}.tools", f"{S}.bag"}]
    modules.append(f"{S}.cli.main")
    res = _import_blocked(modules, ["pybullet"])
    assert res.returncode == 0, res.stderr


def test_one_module_per_name():
    names = {}
    for package in (snake_head_planner, snake_head_sim, snake_head_msgs_py):
        for m in _modules(package, packages=False):
            names.setdefault(m.rsplit(".", 1)[1], []).append(m)
    twice = {k: v for k, v in names.items() if len(v) > 1}
    assert not twice, twice


def _top_level_names(module: str) -> tuple[set[str], set[str]]:
    """(names ``module`` defines, names it imports) at its top level."""
    path = _path_of(module)
    defined, imported = set(), set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                defined.update(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            imported.update(a.asname or a.name.split(".")[0] for a in node.names)
    return defined, imported - defined


def test_names_are_imported_from_their_home():
    """No module passes on a name it imported itself (a re-export): ``from m import name`` takes
    what ``m`` defines, so moving a name moves its importers' lines with it. The interface
    package's ``__init__`` is its public face and may gather its codecs."""
    passed_on = []
    for module in ALL:
        if module.count(".") < 2 and not module.startswith(M):
            continue
        for node in ast.walk(ast.parse(_path_of(module).read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                    and node.module.startswith((P, S)) and node.module in KNOWN):
                continue
            _, imported = _top_level_names(node.module)
            passed_on += [f"{module}: {a.name} via {node.module}" for a in node.names
                          if a.name in imported and f"{node.module}.{a.name}" not in KNOWN]
    assert not passed_on, "\n".join(passed_on)
