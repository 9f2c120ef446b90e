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


def _integer_bounds(spec: ParameterSpec) -> bool:
    return all(isinstance(b, int) and not isinstance(b, bool) for b in (spec.low, spec.high))


def parameter_default(spec: ParameterSpec, default: object) -> object:
    """``default`` as the type the bounds give the parameter: a whole number written for a
    float-bounded parameter (``joint_velocity_limit: 1``) becomes a float, so that rclpy
    declares a double; ValueError for bounds on a value that is not a number, or a non-whole
    default of an integer-bounded parameter."""
    if spec.low is None:
        return default
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        raise ValueError(f"parameter {spec.name}: bounds [{spec.low}, {spec.high}] need a number, got {default!r}")
    if _integer_bounds(spec):
        if not isinstance(default, int):
            raise ValueError(f"parameter {spec.name}: a whole number in [{spec.low}, {spec.high}], got {default!r}")
        return default
    return float(default)


def parameter_descriptor(spec: ParameterSpec, default: object) -> ParameterDescriptor:
    """The descriptor of ``spec``: an ``IntegerRange`` for whole-number bounds, a
    ``FloatingPointRange`` for float bounds (declare with :func:`parameter_default`), a double
    array type for a list default."""
    parameter_default(spec, default)  # the same ValueErrors for a bad combination
    descriptor = ParameterDescriptor(name=spec.name, description=spec.description, read_only=spec.read_only)
    if spec.low is not None and _integer_bounds(spec):
        descriptor.integer_range = [IntegerRange(from_value=spec.low, to_value=spec.high, step=1)]
    elif spec.low is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    if isinstance(default, list):
        descriptor.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    return descriptor
