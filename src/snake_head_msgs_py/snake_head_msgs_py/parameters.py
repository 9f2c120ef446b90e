"""Node parameter descriptors: a parameter's type, description, bounds and ``read_only`` as the
``ParameterDescriptor`` rclpy enforces (STYLE: every parameter declared with a descriptor).

The nodes keep their parameter declarations as plain data (``snake_head_planner.model.param_spec.ParamSpec``:
name, type, default, unit, description, low, high, read_only) and declare them all with
:func:`declare_parameters`. rclpy then refuses an out-of-range or read-only value with one line,
at start-up (``ParameterException``, which the nodes' ``main`` logs as one FATAL line) and on
every later set (an unsuccessful ``SetParametersResult`` naming the range).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "integer": ParameterType.PARAMETER_INTEGER,
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "string_array": ParameterType.PARAMETER_STRING_ARRAY,
}


class ParameterSpec(Protocol):
    """What a parameter declaration provides."""

    name: str
    default: object
    type: str  # a key of _TYPES
    summary: str  # unit and description
    low: float | None
    high: float | None
    read_only: bool


def parameter_descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The descriptor of ``spec``: its type, ``summary`` as the description, ``read_only``, and
    an ``IntegerRange`` or ``FloatingPointRange`` (inclusive, no step) for its bounds."""
    descriptor = ParameterDescriptor(name=spec.name, type=_TYPES[spec.type], description=spec.summary,
                                     read_only=spec.read_only)
    if spec.low is not None and spec.type == "integer":
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif spec.low is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return descriptor


def declare_parameters(node, specs: Iterable[ParameterSpec]) -> dict[str, object]:
    """Declare every parameter of ``specs`` on ``node`` (an ``rclpy.node.Node``) with its
    default and descriptor; the values it starts with (overrides applied), arrays as lists."""
    from rclpy.parameter import Parameter

    values = {}
    for spec in specs:
        default = spec.default
        if isinstance(default, tuple):
            # rclpy takes an empty list for a byte array: an empty array is declared by its type
            empty = Parameter.Type.STRING_ARRAY if spec.type == "string_array" else Parameter.Type.DOUBLE_ARRAY
            default = list(default) or empty
        value = node.declare_parameter(spec.name, default, parameter_descriptor(spec)).value
        values[spec.name] = list(value or []) if spec.type.endswith("_array") else value
    return values

