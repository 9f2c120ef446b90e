"""Node parameters as data: a :class:`ParamSpec` per parameter and its ``ParameterDescriptor``.

Both nodes describe their parameters in tables of ParamSpec (plain data, testable without ROS)
and declare each one with :func:`parameter_descriptor`, so that rclpy shows the description and
enforces the bounds and ``read_only`` (STYLE: every parameter declared with a descriptor).
"""

from __future__ import annotations

from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, description (with its unit), numeric bounds (both or neither), and
    whether it is fixed at start-up (``read_only``)."""

    name: str
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = True

    def __post_init__(self) -> None:
        if (self.low is None) != (self.high is None):
            raise ValueError(f"parameter {self.name}: give both bounds or neither, got {self.low}, {self.high}")
        if self.low is not None and not self.low <= self.high:
            raise ValueError(f"parameter {self.name}: low bound {self.low} above high bound {self.high}")


def parameter_descriptor(spec: ParamSpec, default: object) -> ParameterDescriptor:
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
