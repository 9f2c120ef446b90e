"""The ``--params-file`` arguments of a node's command line, checked before ``rclpy.init`` (no ROS).

rcl parses a parameter file itself and has two failure modes a user cannot read: a file that is
missing or not YAML is a multi-line traceback out of ``rclpy.init``, and a file that holds nothing
for this node (written for another node, empty, or with a misspelt key) is accepted silently —
the node starts on its defaults, which is the wrong robot behaviour with no word said. This module
reads the same files first, with the rules rcl applies (a section applies when its key, e.g.
``planner_node``, ``/robot1/planner_node``, ``/**`` or ``/robot1/*``, matches the node's fully
qualified name after the ``__ns`` / ``__node`` remaps), and answers with one line.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from snake_head_planner.model.config import read_yaml_file
from snake_head_planner.model.param_spec import ParamSpec, check_values

# parameters rclpy declares on every node: a file may set them
_RCLPY_OWN = frozenset({"use_sim_time", "start_type_description_service"})
_ROS_ARGS, _END = "--ros-args", "--"


def ros_arguments(argv: Sequence[str]) -> list[str]:
    """The arguments of ``argv`` inside its ``--ros-args`` ... [``--``] segments."""
    out, inside = [], False
    for arg in argv:
        if arg == _ROS_ARGS:
            inside = True
        elif arg == _END:
            inside = False
        elif inside:
            out.append(arg)
    return out


def params_files(argv: Sequence[str]) -> list[str]:
    """The files of ``--params-file FILE`` in ``argv``'s ROS arguments, in order."""
    args = ros_arguments(argv)
    return [args[i + 1] for i, a in enumerate(args[:-1]) if a == "--params-file"]


def fully_qualified_name(argv: Sequence[str], node_name: str) -> str:
    """``/ns/name`` of node ``node_name`` after the ``-r __ns:=`` / ``-r __node:=`` remaps of ``argv``
    (also the node-specific ``-r name:__ns:=`` form)."""
    args, name, namespace = ros_arguments(argv), node_name, "/"
    for i, a in enumerate(args[:-1]):
        if a not in ("-r", "--remap"):
            continue
        key, _, value = args[i + 1].partition(":=")
        target, _, key = key.rpartition(":")  # "name:__ns:=..." applies to node "name" only
        if target and target != node_name:
            continue
        if key == "__ns":
            namespace = value if value.startswith("/") else f"/{value}"
        elif key == "__node":
            name = value
    return f"{namespace.rstrip('/')}/{name}"


def section_applies(key: str, fqn: str) -> bool:
    """Whether a parameter file's section ``key`` applies to the node ``fqn``, as rcl decides:
    ``*`` stands for one name token, ``**`` for any number of them; a key without a leading slash
    is in the root namespace."""
    want = [t for t in str(key).split("/") if t]
    have = [t for t in fqn.split("/") if t]

    def match(i: int, j: int) -> bool:
        if i == len(want):
            return j == len(have)
        if want[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(have) + 1))
        return j < len(have) and want[i] in ("*", have[j]) and match(i + 1, j + 1)

    return match(0, 0)


def check_params_file(path: str, fqn: str, specs: Iterable[ParamSpec]) -> None:
    """One parameter file for node ``fqn`` checked against its declaration ``specs``: a one-line
    ValueError naming the file when it cannot be read or is not YAML, is empty, has no
    ``ros__parameters`` section for this node (naming the sections it has), or sets a parameter
    the node does not have or a value of the wrong type or range (naming it)."""
    doc = read_yaml_file(path, "parameter file")
    where = f"parameter file {path}"
    if doc is None:
        raise ValueError(f"{where} is empty (expected {fqn.rsplit('/', 1)[-1]}: ros__parameters: {{name: value}})")
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: expected a mapping NODE: ros__parameters: {{name: value}}, "
                         f"got a {type(doc).__name__}")
    sections = [k for k in doc if section_applies(k, fqn)]
    if not sections:
        raise ValueError(f"{where} has no section for node {fqn} (its sections: "
                         f"{', '.join(map(str, doc)) or 'none'}; a bare name applies in the root namespace only)")
    specs = tuple(specs)
    known = {s.name for s in specs} | _RCLPY_OWN
    for key in sections:
        body = doc[key]
        values = body.get("ros__parameters") if isinstance(body, dict) else None
        if not isinstance(values, dict):
            raise ValueError(f"{where}: section {key} must be a mapping ros__parameters: {{name: value}}")
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"{where}: {fqn} has no parameter {', '.join(map(str, unknown))}")
        check_values(specs, {k: v for k, v in values.items() if k not in _RCLPY_OWN}, where, complete=False)


def check_command_line(argv: Sequence[str], node_name: str, specs: Iterable[ParamSpec]) -> None:
    """Every ``--params-file`` of ``argv`` checked for node ``node_name`` (:func:`check_params_file`)."""
    specs = tuple(specs)
    fqn = fully_qualified_name(argv, node_name)
    for path in params_files(argv):
        if not Path(path).is_file():
            raise ValueError(f"parameter file {path}: no such file")
        check_params_file(path, fqn, specs)
