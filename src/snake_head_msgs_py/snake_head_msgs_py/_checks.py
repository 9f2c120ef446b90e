"""Validation and comparison helpers shared by the codecs (private).

Every check raises ``ValueError`` naming the offending value; none uses ``assert``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from snake_head_msgs_py.shapes import FloatArray

_MAX_REPR = 200  # characters of an offending value quoted in an error message


def short_repr(value: Any) -> str:
    """Return ``repr(value)`` cut to a readable length for error messages."""
    text = repr(value)
    if len(text) > _MAX_REPR:
        return text[: _MAX_REPR - 3] + "..."
    return text


def _shape_text(shape: Sequence[int | None]) -> str:
    dims = ", ".join("N" if s is None else str(s) for s in shape)
    return f"({dims},)" if len(shape) == 1 else f"({dims})"


def float_array(value: Any, name: str, shape: Sequence[int | None], *, allow_nan: bool = False) -> FloatArray:
    """Return a read-only float64 copy of ``value`` after checking its shape and values.

    ``shape`` may hold ``None`` for a free dimension. Non-finite entries are refused
    (NaN is let through with ``allow_nan``; infinities never are).
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers, got {short_repr(value)}") from exc
    if arr.ndim != len(shape) or any(want is not None and want != got for want, got in zip(shape, arr.shape)):
        raise ValueError(
            f"{name} must have shape {_shape_text(shape)}, got shape {arr.shape}: {short_repr(arr.tolist())}"
        )
    bad = np.isinf(arr) if allow_nan else ~np.isfinite(arr)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        kind = "must not be infinite" if allow_nan else "must be finite"
        raise ValueError(f"{name} {kind}, got {float(arr[index])!r} at index {index}: {short_repr(arr.tolist())}")
    arr.setflags(write=False)
    return arr


def finite_float(value: Any, name: str, *, allow_nan: bool = False) -> float:
    """Return ``value`` as a finite float (or NaN with ``allow_nan``)."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {short_repr(value)}") from exc
    if math.isinf(number) or (math.isnan(number) and not allow_nan):
        raise ValueError(f"{name} must be finite, got {number!r}")
    return number


def integer(value: Any, name: str, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as an ``int`` in ``[low, high]``; bools and floats are refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {short_repr(value)}")
    number = int(value)
    if (low is not None and number < low) or (high is not None and number > high):
        raise ValueError(f"{name} must be in [{low}, {high}], got {number}")
    return number


def names_tuple(value: Any, name: str) -> tuple[str, ...]:
    """Return ``value`` as a tuple of unique, non-empty strings (at least one)."""
    if isinstance(value, str):
        raise ValueError(f"{name} must be a sequence of strings, not the string {value!r}")
    names = tuple(value)
    if not names:
        raise ValueError(f"{name} must name at least one joint, got {names!r}")
    for item in names:
        if not isinstance(item, str) or not item:
            raise ValueError(f"{name} must hold non-empty strings, got {item!r}")
    seen: set[str] = set()
    duplicates = [n for n in names if n in seen or seen.add(n)]
    if duplicates:
        raise ValueError(f"{name} must be unique, got duplicate(s) {sorted(set(duplicates))!r}")
    return names


def frame(actual: str, expected: str | None, what: str) -> None:
    """Refuse ``actual`` unless it equals ``expected`` (no check when ``expected`` is None)."""
    if expected is not None and actual != expected:
        raise ValueError(f"{what} frame_id must be {expected!r}, got {actual!r}")


def stable_norm(vector: FloatArray) -> float:
    """Euclidean norm of a finite vector without overflow or underflow of the squares."""
    scale = float(np.max(np.abs(vector))) if vector.size else 0.0
    if scale == 0.0:
        return 0.0
    return scale * float(np.linalg.norm(vector / scale))


def values_equal(a: Any, b: Any) -> bool:
    """Structural equality that treats NaN as equal to NaN and compares arrays by value."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return False
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(values_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(values_equal(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


class ValueEqMixin:
    """``__eq__`` for frozen dataclasses holding arrays: field by field, NaN == NaN.

    Use with ``@dataclass(frozen=True, eq=False)``; instances are unhashable.
    """

    __slots__ = ()

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        fields = self.__dataclass_fields__  # type: ignore[attr-defined]
        return all(values_equal(getattr(self, f), getattr(other, f)) for f in fields)

    __hash__ = None  # type: ignore[assignment]
