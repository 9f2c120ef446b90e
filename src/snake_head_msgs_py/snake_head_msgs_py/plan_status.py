"""Plan status on ``/snake_head/plan_status``: ``diagnostic_msgs/DiagnosticStatus`` ↔ dataclass.

Wire form: ``name`` = ``"snake_head_planner"``, ``hardware_id`` = goal id, ``level`` =
OK / WARN / ERROR bytes, ``message`` = what happened in words, ``values`` = one
``KeyValue`` per entry in insertion order. Numbers are written with ``repr(float(v))``
(the shortest string that parses back to the same double, ``nan``/``inf`` included) and
read back as ``float`` whenever the string has that form; any other string stays a
``str``. So a text value that looks like a number (``"1e3"``) decodes as a float, and
ints decode as floats.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Union

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from . import _checks

PLANNER_NAME = "snake_head_planner"
OK, WARN, ERROR = "OK", "WARN", "ERROR"
LEVELS: Mapping[str, bytes] = MappingProxyType(
    {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}
)
_LEVEL_NAMES = {code: name for name, code in LEVELS.items()}
_FLOAT_REPR = re.compile(r"[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|nan)")

Value = Union[float, str]


@dataclass(frozen=True, eq=False)
class PlanStatus(_checks.ValueEqMixin):
    """The outcome of one goal.

    Attributes:
        level: ``"OK"``, ``"WARN"`` or ``"ERROR"``.
        message: what happened, in words (for a refused goal: why).
        goal_id: the goal's id (see ``goal_id_from_msg``).
        values: numbers and short texts, e.g. ``{"discretization_error": 0.003}`` (SI
            units, named in the key); stored read-only, ints as floats.
    """

    level: str
    message: str
    goal_id: str
    values: Mapping[str, Value]

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"plan status level must be one of {list(LEVELS)}, got {self.level!r}")
        for name in ("message", "goal_id"):
            value = getattr(self, name)
            if not isinstance(value, str):
                raise ValueError(f"plan status {name} must be a string, got {_checks.short_repr(value)}")
        if not isinstance(self.values, Mapping):
            raise ValueError(f"plan status values must be a mapping, got {_checks.short_repr(self.values)}")
        values: dict[str, Value] = {}
        for key, value in self.values.items():
            if not isinstance(key, str) or not key:
                raise ValueError(f"plan status value keys must be non-empty strings, got {key!r}")
            values[key] = _normalise_value(key, value)
        object.__setattr__(self, "values", MappingProxyType(values))


def _normalise_value(key: str, value: object) -> Value:
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"plan status value {key!r} must be a float, int or str, got {_checks.short_repr(value)}")
    return float(value)


def _format_value(value: Value) -> str:
    return value if isinstance(value, str) else repr(value)


def _parse_value(text: str) -> Value:
    return float(text) if _FLOAT_REPR.fullmatch(text) else text


def plan_status_to_msg(status: PlanStatus) -> DiagnosticStatus:
    """Encode ``status`` (see the module docstring for the wire form)."""
    if not isinstance(status, PlanStatus):
        raise ValueError(f"status must be a PlanStatus, got {_checks.short_repr(status)}")
    return DiagnosticStatus(
        level=LEVELS[status.level],
        name=PLANNER_NAME,
        message=status.message,
        hardware_id=status.goal_id,
        values=[KeyValue(key=k, value=_format_value(v)) for k, v in status.values.items()],
    )


def plan_status_from_msg(msg: DiagnosticStatus, expected_name: str | None = PLANNER_NAME) -> PlanStatus:
    """Decode a plan status; raises ``ValueError`` for a level other than OK/WARN/ERROR,
    a ``name`` other than ``expected_name`` (no check when None) or a repeated key."""
    if expected_name is not None and msg.name != expected_name:
        raise ValueError(f"plan status name must be {expected_name!r}, got {msg.name!r}")
    level = _LEVEL_NAMES.get(msg.level)
    if level is None:
        raise ValueError(
            f"plan status level must be one of OK/WARN/ERROR {list(LEVELS.values())}, got {msg.level!r}"
        )
    values: dict[str, Value] = {}
    for kv in msg.values:
        if kv.key in values:
            raise ValueError(f"plan status value key {kv.key!r} appears more than once")
        values[kv.key] = _parse_value(kv.value)
    return PlanStatus(level=level, message=msg.message, goal_id=msg.hardware_id, values=values)
