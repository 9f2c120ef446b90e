"""One declaration per node parameter, and what follows from it (no ROS).

The discipline of ``PickNikRobotics/generate_parameter_library`` without its code generation:
each node's parameters are a tuple of :class:`ParamSpec` — name, type, default, unit, range,
description, read-only — and everything else is derived from that tuple:

* the node declares each entry with its ``ParameterDescriptor``
  (:func:`snake_head_msgs_py.parameters.declare_parameters`; rclpy enforces the ranges at
  start-up and on every later set);
* ``config/<node>.yaml`` is :func:`params_yaml` (a test compares the file with it; ``snake-head
  parameters NODE > config/FILE`` rewrites it);
* ``doc/parameters.md`` holds :func:`markdown_table` of every node (checked by the same test);
* a command-line option of the same setting takes its default and help from the entry
  (:func:`cli_help`);
* a parameter file a user writes is checked against it by :func:`check_values`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import textwrap
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

TYPES = ("bool", "integer", "double", "string", "double_array", "string_array")
_COMMENT_COLUMN = 36  # column of the YAML comments (after the 4-space indent)
_LINE = 110  # longest generated YAML line
_A_TYPE = {"bool": "true or false", "integer": "an integer", "double": "a number", "string": "a string",
           "double_array": "a list of numbers", "string_array": "a list of strings"}
_RCLPY_OWN = frozenset({"use_sim_time"})  # declared by rclpy itself on every node; a file may set it


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    ``type`` is one of :data:`TYPES` (rclpy's parameter types), inferred from ``default``
    unless given; an empty tuple needs it. Array defaults are tuples (the declaration is
    immutable). ``low``/``high`` bound a number (both or neither, inclusive); ``unit`` is the
    SI unit ("1" for a ratio, "" for none); ``read_only`` parameters are fixed at start-up;
    ``section`` groups the parameter in the YAML file and the docs.
    """

    name: str
    default: object
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    read_only: bool = True
    type: str = ""
    section: str = ""

    def __post_init__(self) -> None:
        kind = self.type or _infer_type(self.name, self.default)
        if kind not in TYPES:
            raise ValueError(f"parameter {self.name}: type must be one of {TYPES}, got {kind!r}")
        object.__setattr__(self, "type", kind)
        if (self.low is None) != (self.high is None):
            raise ValueError(f"parameter {self.name}: give both bounds or neither, got {self.low}, {self.high}")
        if self.low is not None:
            if kind not in ("integer", "double"):
                raise ValueError(f"parameter {self.name}: bounds [{self.low}, {self.high}] need a number, "
                                 f"got a {kind} default {self.default!r}")
            if kind == "integer" and not all(_is_int(b) for b in (self.low, self.high)):
                raise ValueError(f"parameter {self.name}: an integer needs whole-number bounds, "
                                 f"got {self.low}, {self.high}")
            if not self.low <= self.high:
                raise ValueError(f"parameter {self.name}: low bound {self.low} above high bound {self.high}")
        problem = self.problem(self.default)
        if problem:
            raise ValueError(f"parameter {self.name}: default {problem}")

    @property
    def summary(self) -> str:
        """Unit and description, as the descriptor and the YAML comment show them."""
        return f"{self.unit}, {self.description}" if self.unit else self.description

    def problem(self, value: object) -> str:
        """Why ``value`` cannot be this parameter ("" if it can): its type, or its range."""
        if not _has_type(self.type, value):
            return f"must be {_A_TYPE[self.type]}, got {value!r}"
        if self.low is not None and not (self.low <= value <= self.high):  # type: ignore[operator]
            return f"{value!r} is outside [{self.low}, {self.high}]" + (f" {self.unit}" if self.unit else "")
        return ""


def section(title: str, *specs: ParamSpec) -> tuple[ParamSpec, ...]:
    """``specs`` under the heading ``title``."""
    return tuple(dataclasses.replace(s, section=title) for s in specs)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _infer_type(name: str, default: object) -> str:
    if isinstance(default, bool):
        return "bool"
    if _is_int(default):
        return "integer"
    if isinstance(default, float):
        return "double"
    if isinstance(default, str):
        return "string"
    if isinstance(default, tuple) and default:
        if all(isinstance(v, str) for v in default):
            return "string_array"
        return "double_array"
    raise ValueError(f"parameter {name}: give the type of default {default!r}")


def _has_type(kind: str, value: object) -> bool:
    if kind == "bool":
        return isinstance(value, bool)
    if kind == "integer":
        return _is_int(value)
    if kind == "double":
        return isinstance(value, float) and not math.isnan(value)
    if kind == "string":
        return isinstance(value, str)
    if not isinstance(value, (list, tuple)):
        return False
    if kind == "string_array":
        return all(isinstance(v, str) for v in value)
    return all(isinstance(v, float) for v in value)


def defaults(specs: Iterable[ParamSpec]) -> dict[str, object]:
    """``{name: default}``, arrays as lists (what rclpy hands back)."""
    return {s.name: list(s.default) if isinstance(s.default, tuple) else s.default for s in specs}


def by_name(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    return {s.name: s for s in specs}


def check_values(specs: Iterable[ParamSpec], values: Mapping[str, object], where: str,
                 complete: bool = True) -> dict[str, object]:
    """A parameter set (``values``, e.g. a node's YAML file; every parameter unless not
    ``complete``) checked against the declaration: one-line ValueError naming ``where`` and the
    first parameter missing, unknown, of the wrong type or out of range (``use_sim_time``,
    rclpy's own, may be there too). A whole number given for a double is taken as a double
    (``joint_velocity_limit: 1``), as YAML writes it."""
    table = by_name(specs)
    missing, extra = sorted(set(table) - set(values)), sorted(set(values) - set(table) - _RCLPY_OWN)
    if (missing and complete) or extra:
        raise ValueError(f"{where}: missing {missing if complete else []}, unknown {extra}")
    out = {}
    for name, spec in table.items():
        if name not in values:
            continue
        value = values[name]
        if spec.type == "double" and _is_int(value):
            value = float(value)
        elif spec.type == "double_array" and isinstance(value, list):
            value = [float(v) if _is_int(v) else v for v in value]
        problem = spec.problem(value)
        if problem:
            raise ValueError(f"{where}: {name} {problem}")
        out[name] = value
    return out


def cli_help(spec: ParamSpec, text: str = "", default: str = "") -> str:
    """argparse help of the option that sets ``spec``: ``text`` (the declaration's summary if
    empty) and the default (``default``, or the declaration's in its unit)."""
    shown = default or (f"{spec.default:g}" if spec.type == "double" else str(spec.default))
    unit = f" {spec.unit}" if spec.unit and spec.unit != "1" and not default else ""
    return f"{text or spec.summary} (default {shown}{unit}; parameter {spec.name})"


def _yaml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:  # YAML 1.1 floats need a dot: 1.0e-05
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def _entry(spec: ParamSpec) -> list[str]:
    """The YAML lines of one parameter: value, then its unit and description as a comment
    wrapped at :data:`_LINE` (above a long value; below a long array, which wraps first)."""
    head = f"    {spec.name}: {_yaml_value(spec.default)}"
    if len(head) > _LINE:
        items = [_yaml_value(v) for v in spec.default]  # type: ignore[union-attr]
        lines, line = [], f"    {spec.name}: ["
        for i, item in enumerate(items):
            piece = item + ("]" if i == len(items) - 1 else ", ")
            if len(line) + len(piece.rstrip()) > _LINE:
                lines.append(line.rstrip())
                line = " " * (len(spec.name) + 7)
            line += piece
        lines.append(line)
        indent = " " * _COMMENT_COLUMN
        return lines + [f"{indent}# {t}" for t in textwrap.wrap(spec.summary, _LINE - _COMMENT_COLUMN - 2)]
    if len(head) >= _COMMENT_COLUMN:  # no room beside the value: the comment above it
        return [f"    # {t}" for t in textwrap.wrap(spec.summary, _LINE - 6)] + [head]
    text = textwrap.wrap(spec.summary, _LINE - _COMMENT_COLUMN - 2)
    lines = [f"{head.ljust(_COMMENT_COLUMN)}# {text[0]}"]
    lines += [f"{' ' * _COMMENT_COLUMN}# {t}" for t in text[1:]]
    return lines


def node_key(node_name: str) -> str:
    """The key of ``node_name``'s section in a parameter file that applies in every namespace."""
    return f"/**/{node_name}"


def params_yaml(node_name: str, specs: Iterable[ParamSpec], header: str) -> str:
    """The parameter file of ``node_name``: ``header`` as comment lines, then every parameter
    with its default, unit and description, grouped by section. Keyed ``/**/<node_name>``: rcl
    matches a plain ``<node_name>`` only in the namespace ``/``, so a node started with ``-r
    __ns:=/robot1`` would ignore the file."""
    lines = [f"# {t}" if t else "#" for t in header.strip().splitlines()]
    lines += [f"{node_key(node_name)}:", "  ros__parameters:"]
    current = None
    for spec in specs:
        if spec.section != current:
            if current is not None:
                lines.append("")
            current = spec.section
            if current:
                lines.append(f"    # --- {current} ---")
        lines += _entry(spec)
    return "\n".join(lines) + "\n"


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(node_name: str, specs: Iterable[ParamSpec]) -> str:
    """The docs' table of ``node_name``'s parameters (name, type, default, unit, range,
    read-only, description)."""
    rows = [f"### {node_name}", "", "| parameter | type | default | unit | range | read-only | description |",
            "|---|---|---|---|---|---|---|"]
    for s in specs:
        bounds = "" if s.low is None else f"[{s.low:g}, {s.high:g}]"
        rows.append(f"| `{s.name}` | {s.type} | `{_md(_yaml_value(s.default))}` | {_md(s.unit)} | {bounds} | "
                    f"{'yes' if s.read_only else 'no'} | {_md(s.description)} |")
    return "\n".join(rows) + "\n"


# declared by the sim and the planner alike (the two must name the links alike)
FRAME_PREFIX = ParamSpec("frame_prefix", "", "prefix of the robot's link frames on /tf, as robot_state_publisher's "
                         "frame_prefix (e.g. robot1/ when robots share /tf): the sim publishes <prefix>link_i, the "
                         "planner takes goals in them; sim and planner of one robot need the same")
