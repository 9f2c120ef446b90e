"""Where the shared configuration files live.

Search order: ``$SNAKE_HEAD_CONFIG_DIR``, the colcon/ament install share folder
(``share/snake_head_planner/config``), then the source tree's top-level ``config/`` folder.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

_PACKAGE = "snake_head_planner"


def config_dir() -> Path:
    """The folder holding ``robot.yaml``, node parameter files and scenarios."""
    env = os.environ.get("SNAKE_HEAD_CONFIG_DIR")
    if env:
        path = Path(env)
        if not (path / "robot.yaml").is_file():
            raise FileNotFoundError(f"SNAKE_HEAD_CONFIG_DIR={env!r} has no robot.yaml")
        return path
    here = Path(__file__).resolve()
    # installed by colcon: <prefix>/lib/pythonX.Y/site-packages/snake_head_planner/model/config.py
    for parent in here.parents:
        candidate = parent / "share" / _PACKAGE / "config"
        if (candidate / "robot.yaml").is_file():
            return candidate
    # source tree: <repo>/src/snake_head_planner/snake_head_planner/model/config.py
    for parent in here.parents:
        candidate = parent / "config"
        if (candidate / "robot.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        "cannot find the snake_head config folder (robot.yaml); set SNAKE_HEAD_CONFIG_DIR"
    )


def default_robot_file() -> Path:
    """``config/robot.yaml``."""
    return config_dir() / "robot.yaml"


def read_text_file(path: str | Path, what: str = "") -> str:
    """The text of ``path``; ValueError naming the file (after ``what``, e.g. "robot file")
    when it cannot be read or is not UTF-8."""
    path = Path(path)
    name = f"{what} {path}" if what else str(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read {name}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{name}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})") from None


def read_yaml_file(path: str | Path, what: str = "") -> object:
    """The parsed YAML document of ``path``; a one-line ValueError naming the file (and the
    line of a syntax error) when it cannot be read, is not UTF-8 or is not YAML."""
    text = read_text_file(path, what)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        name = f"{what} {path}" if what else str(path)
        raise ValueError(f"{name}: not valid YAML{at}") from None


# the keys under which a parameter file holds one node's section, as rcl matches them: the node
# in any namespace (the generated files), its bare name, and the name in the namespace /
_NODE_KEYS = ("/**/{}", "{}", "/{}")


def ros_parameters(path: str | Path, node_name: str, what: str) -> dict:
    """The ``<node_name>: ros__parameters:`` mapping of a node parameter file (the section may be
    keyed ``/**/<node_name>``, ``<node_name>`` or ``/<node_name>``; one-line ValueError naming
    the file otherwise)."""
    doc = read_yaml_file(path, what)
    try:
        key = next((k.format(node_name) for k in _NODE_KEYS if k.format(node_name) in doc), node_name)
        values = doc[key]["ros__parameters"]
    except (KeyError, TypeError):
        values = None
    if not isinstance(values, dict):
        raise ValueError(f"{what} {path}: expected a mapping {node_name}: ros__parameters: {{name: value, ...}}")
    return values
