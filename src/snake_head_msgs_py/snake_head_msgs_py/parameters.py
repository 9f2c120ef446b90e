"""Node parameter descriptors: a parameter's description, bounds and ``read_only`` as the
``ParameterDescriptor`` rclpy enforces (STYLE: every parameter declared with a descriptor).

The nodes keep their parameter tables as plain data (``snake_head_planner.config.ParamSpec``:
name, description, low, high, read_only) and declare each entry with :func:`parameter_descriptor`.
"""

from __future__ import annotations

from typing import Protocol

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType


class ParameterSpec(Protocol):
    """What a parameter table entry provides."""

    name: str
    description: str
    low: float | None
    high: float | None
    read_only: bool


def parameter_descriptor(spec: ParameterSpec, default: object) -> ParameterDescriptor:
    """The descriptor of ``spec``; the range type follows the default's type (an ``int``
    default gets an ``IntegerRange``, a float one a ``FloatingPointRange``), and a list default
    is a double array."""
    descriptor = ParameterDescriptor(name=spec.name, description=spec.description, read_only=spec.read_only)
    if spec.low is not None and isinstance(default, int) and not isinstance(default, bool):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif spec.low is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    if isinstance(default, list):
        descriptor.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    return descriptor
