"""Stability report on ``/snake_head/stability``: ``std_msgs/Float64MultiArray`` ↔ dataclass.

Layout (the contract; a reader may locate any field through its dim):

* ``layout.data_offset`` = 0.
* ``layout.dim`` holds one ``MultiArrayDimension`` per field, always these ten, in this
  order. ``label`` = field name, ``size`` = number of float64 values of the field,
  ``stride`` = index in ``data`` of the field's first value (this is a record layout,
  not the row-major strides of a dense array). Fields are contiguous, in dim order,
  and cover ``data`` exactly.

::

    dim  label             size  values (world frame, metres unless stated)
    ---  ----------------  ----  ---------------------------------------------------------
    0    stamp             2     sec, nanosec of the instant: integral values (the message
                                 has no header, and float64 cannot hold int64 ns exactly)
    1    zmp               2     ZMP x, y (Eqs. 27-42)
    2    com               2     centre-of-mass ground projection x, y
    3    zmp_margin        1     signed distance of the ZMP to the support polygon, > 0 inside
    4    com_margin        1     the same for the CoM projection
    5    stable            1     1.0 stable, 0.0 not (the producer's verdict)
    6    support_polygon   2K    K vertices x0, y0, x1, y1, ..., counter-clockwise from +z
    7    cop               2     centre of pressure of the contact forces x, y;
                                 NaN, NaN when not measured or no contact
    8    cop_margin        1     signed distance of the CoP to the contact polygon (dim 9),
                                 > 0 inside, -> 0 when about to tip; NaN with the CoP
    9    contact_polygon   2M    M vertices of the measured contact hull, counter-clockwise

So with K support and M contact vertices ``len(data) = 12 + 2K + 2M``, ``zmp_margin`` is
``data[6]`` and ``support_polygon`` starts at ``data[9]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from snake_head_msgs_py import _checks
from snake_head_msgs_py.shapes import Polygon2, Vec2
from snake_head_msgs_py.stamps import MAX_STAMP_NS, NS_PER_S, time_from_ns

CCW_AREA_TOL = 1e-12  # m², signed-area slack: collinear or float-noise polygons still pass

VARIABLE = -1  # size marker of the polygon fields: any even size
STABILITY_FIELDS: tuple[tuple[str, int], ...] = (
    ("stamp", 2),
    ("zmp", 2),
    ("com", 2),
    ("zmp_margin", 1),
    ("com_margin", 1),
    ("stable", 1),
    ("support_polygon", VARIABLE),
    ("cop", 2),
    ("cop_margin", 1),
    ("contact_polygon", VARIABLE),
)
"""(label, size) of every dim of the stability layout, in order; VARIABLE = 2 × vertices."""
STABILITY_LABELS: tuple[str, ...] = tuple(label for label, _ in STABILITY_FIELDS)


def _nan2() -> Vec2:
    arr = np.full(2, np.nan)
    arr.setflags(write=False)
    return arr


def _empty_polygon() -> Polygon2:
    arr = np.zeros((0, 2))
    arr.setflags(write=False)
    return arr


def _polygon(value: object, name: str, min_vertices: int) -> Polygon2:
    size = value.size if isinstance(value, np.ndarray) else np.asarray(value, dtype=object).size
    poly = _checks.float_array(np.zeros((0, 2)) if size == 0 else value, name, (None, 2))
    if poly.shape[0] < min_vertices:
        raise ValueError(f"{name} must have at least {min_vertices} vertex, got {poly.shape[0]}")
    if poly.shape[0] >= 3:
        x, y = poly[:, 0], poly[:, 1]
        # the next vertex's coordinates: np.roll(., -1)'s values by slicing, without np.roll's
        # per-call overhead (the sim checks a report 25 times a sim second)
        x_next, y_next = np.concatenate((x[1:], x[:1])), np.concatenate((y[1:], y[:1]))
        area = 0.5 * float(np.sum(x * y_next - x_next * y))
        if area < -CCW_AREA_TOL:
            raise ValueError(f"{name} must be counter-clockwise seen from +z, got signed area {area!r} m²")
    return poly


@dataclass(frozen=True, eq=False)
class StabilityReport(_checks.ValueEqMixin):
    """Stability of the robot at one instant; ground-plane (x, y) in the world frame, metres.

    Attributes:
        stamp_ns: time of the instant, integer ns.
        zmp: (2,) zero-moment point, Eqs. 27–42.
        com: (2,) centre-of-mass ground projection.
        zmp_margin: signed distance of ``zmp`` to ``support_polygon``, > 0 inside, m.
        com_margin: signed distance of ``com`` to ``support_polygon``, > 0 inside, m.
        stable: the producer's verdict.
        support_polygon: (K, 2) vertices, counter-clockwise seen from +z, K ≥ 1.
        cop: (2,) centre of pressure of the measured contact forces; NaN when none.
        cop_margin: signed distance of ``cop`` to ``contact_polygon``, > 0 inside, m; it
            tends to 0 as the real robot starts to tip. NaN together with ``cop``.
        contact_polygon: (M, 2) hull of the measured contact points, counter-clockwise;
            M may be 0.

    Arrays are stored as read-only float64 copies.
    """

    stamp_ns: int
    zmp: Vec2
    com: Vec2
    zmp_margin: float
    com_margin: float
    stable: bool
    support_polygon: Polygon2
    cop: Vec2 = field(default_factory=_nan2)
    cop_margin: float = math.nan
    contact_polygon: Polygon2 = field(default_factory=_empty_polygon)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "stamp_ns", _checks.integer(self.stamp_ns, "stamp_ns", 0, MAX_STAMP_NS))
        put(self, "zmp", _checks.float_array(self.zmp, "zmp", (2,)))
        put(self, "com", _checks.float_array(self.com, "com", (2,)))
        put(self, "zmp_margin", _checks.finite_float(self.zmp_margin, "zmp_margin"))
        put(self, "com_margin", _checks.finite_float(self.com_margin, "com_margin"))
        if not isinstance(self.stable, (bool, np.bool_)):
            raise ValueError(f"stable must be a bool, got {_checks.short_repr(self.stable)}")
        put(self, "stable", bool(self.stable))
        put(self, "support_polygon", _polygon(self.support_polygon, "support_polygon", 1))
        cop = _checks.float_array(self.cop, "cop", (2,), allow_nan=True)
        cop_margin = _checks.finite_float(self.cop_margin, "cop_margin", allow_nan=True)
        n_nan = int(np.isnan(cop).sum())
        if n_nan == 1 or (n_nan == 2) != math.isnan(cop_margin):
            raise ValueError(
                f"cop and cop_margin must both be NaN (no contact) or both finite, "
                f"got cop {cop.tolist()} and cop_margin {cop_margin!r}"
            )
        put(self, "cop", cop)
        put(self, "cop_margin", cop_margin)
        put(self, "contact_polygon", _polygon(self.contact_polygon, "contact_polygon", 0))


def stability_layout(n_support: int, n_contact: int) -> MultiArrayLayout:
    """Return the layout for ``n_support`` support and ``n_contact`` contact polygon vertices."""
    dims = []
    offset = 0
    for label, size in STABILITY_FIELDS:
        if label == "support_polygon":
            size = 2 * n_support
        elif label == "contact_polygon":
            size = 2 * n_contact
        dims.append(MultiArrayDimension(label=label, size=size, stride=offset))
        offset += size
    return MultiArrayLayout(dim=dims, data_offset=0)


def stability_to_msg(report: StabilityReport) -> Float64MultiArray:
    """Encode ``report`` with the labelled layout of this module's docstring."""
    data = stability_data(report)
    layout = stability_layout(report.support_polygon.shape[0], report.contact_polygon.shape[0])
    return Float64MultiArray(layout=layout, data=data.tolist())


def stability_data(report: StabilityReport) -> np.ndarray:
    """The ``data`` of ``report``'s message, (12 + 2K + 2M,) in the layout of the module docstring."""
    if not isinstance(report, StabilityReport):
        raise ValueError(f"report must be a StabilityReport, got {_checks.short_repr(report)}")
    stamp = time_from_ns(report.stamp_ns)
    return np.concatenate(
        [
            [float(stamp.sec), float(stamp.nanosec)],
            report.zmp,
            report.com,
            [report.zmp_margin, report.com_margin, 1.0 if report.stable else 0.0],
            report.support_polygon.ravel(),
            report.cop,
            [report.cop_margin],
            report.contact_polygon.ravel(),
        ]
    )


def _check_layout(msg: Float64MultiArray) -> dict[str, np.ndarray]:
    layout = msg.layout
    if layout.data_offset != 0:
        raise ValueError(f"stability layout data_offset must be 0, got {layout.data_offset}")
    labels = tuple(d.label for d in layout.dim)
    if labels != STABILITY_LABELS:
        raise ValueError(f"stability layout labels must be {list(STABILITY_LABELS)}, got {list(labels)}")
    data = np.asarray(msg.data, dtype=np.float64)
    fields: dict[str, np.ndarray] = {}
    offset = 0
    for dim, (label, size) in zip(layout.dim, STABILITY_FIELDS):
        if size == VARIABLE:
            if dim.size % 2:
                raise ValueError(f"stability dim {label!r} must have an even size (x, y pairs), got {dim.size}")
        elif dim.size != size:
            raise ValueError(f"stability dim {label!r} must have size {size}, got {dim.size}")
        if dim.stride != offset:
            raise ValueError(f"stability dim {label!r} must have stride (offset) {offset}, got {dim.stride}")
        fields[label] = data[offset : offset + dim.size]
        offset += dim.size
    if offset != data.shape[0]:
        raise ValueError(f"stability data must hold {offset} values for its layout, got {data.shape[0]}")
    return fields


def stability_from_msg(msg: Float64MultiArray) -> StabilityReport:
    """Decode a stability message; raises ``ValueError`` on a malformed layout or bad values."""
    fields = _check_layout(msg)
    sec, nanosec = (float(v) for v in fields["stamp"])
    if not (sec.is_integer() and nanosec.is_integer() and sec >= 0 and 0 <= nanosec < NS_PER_S):
        raise ValueError(f"stability stamp must be integral sec >= 0, 0 <= nanosec < 1e9, got {[sec, nanosec]}")
    stable = float(fields["stable"][0])
    if stable not in (0.0, 1.0):
        raise ValueError(f"stability 'stable' must be 0.0 or 1.0, got {stable!r}")
    stamp_ns = int(sec) * NS_PER_S + int(nanosec)
    if stamp_ns > MAX_STAMP_NS:
        raise ValueError(f"stability stamp must be at most {MAX_STAMP_NS} ns, got sec {sec!r}")
    return StabilityReport(
        stamp_ns=stamp_ns,
        zmp=fields["zmp"],
        com=fields["com"],
        zmp_margin=float(fields["zmp_margin"][0]),
        com_margin=float(fields["com_margin"][0]),
        stable=stable == 1.0,
        support_polygon=fields["support_polygon"].reshape(-1, 2),
        cop=fields["cop"],
        cop_margin=float(fields["cop_margin"][0]),
        contact_polygon=fields["contact_polygon"].reshape(-1, 2),
    )
