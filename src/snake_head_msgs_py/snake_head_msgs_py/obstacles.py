"""Sphere obstacles on ``/snake_head/obstacles``: ``visualization_msgs/MarkerArray`` ↔ spheres.

Each obstacle is one ``SPHERE`` marker in frame ``world``: ``id`` = obstacle id,
``pose.position`` = centre (m), ``scale.x = scale.y = scale.z`` = diameter (m); the
orientation, colour, lifetime and namespace carry no obstacle information. A
MarkerArray is a list of edits applied in order: ``ADD`` adds or moves a sphere,
``DELETE`` removes one id (absent ids are ignored, as RViz does), ``DELETEALL`` removes
all. Ids are global: the namespace is not interpreted.

The topic is latched with a history of 1, so a late subscriber sees only the last
array: publish the whole set each time (``replace_all=True`` puts a ``DELETEALL``
first), not increments.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_head_msgs_py.shapes import Vec3

from . import _checks
from .stamps import make_header
from .topics import WORLD_FRAME

OBSTACLE_NAMESPACE = "snake_head_obstacles"
OBSTACLE_RGBA = (0.875, 0.25, 0.125, 0.625)  # (r, g, b, a): translucent red, exact in float32
SCALE_REL_TOL = 1e-9  # scale.x/y/z may differ by this fraction (float noise), no more
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


@dataclass(frozen=True, eq=False)
class Sphere(_checks.ValueEqMixin):
    """A sphere obstacle in the world frame.

    Attributes:
        id: marker id, int32.
        centre: (3,) centre, metres, read-only.
        radius: metres, > 0.
    """

    id: int
    centre: Vec3
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", _checks.integer(self.id, "sphere id", _INT32_MIN, _INT32_MAX))
        object.__setattr__(self, "centre", _checks.float_array(self.centre, f"sphere {self.id} centre", (3,)))
        radius = _checks.finite_float(self.radius, f"sphere {self.id} radius")
        if radius <= 0.0:
            raise ValueError(f"sphere {self.id} radius must be > 0 m, got {radius!r}")
        object.__setattr__(self, "radius", radius)


def _sphere_marker(sphere: Sphere, stamp_ns: int, frame_id: str, ns: str, rgba: tuple[float, ...]) -> Marker:
    diameter = 2.0 * sphere.radius
    cx, cy, cz = (float(c) for c in sphere.centre)
    return Marker(
        header=make_header(stamp_ns, frame_id),
        ns=ns,
        id=sphere.id,
        type=Marker.SPHERE,
        action=Marker.ADD,
        pose=Pose(position=Point(x=cx, y=cy, z=cz), orientation=Quaternion(w=1.0)),
        scale=Vector3(x=diameter, y=diameter, z=diameter),
        color=ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3])),
    )


def spheres_to_marker_array(
    spheres: Iterable[Sphere],
    stamp_ns: int = 0,
    frame_id: str = WORLD_FRAME,
    ns: str = OBSTACLE_NAMESPACE,
    *,
    replace_all: bool = False,
    rgba: tuple[float, float, float, float] = OBSTACLE_RGBA,
) -> MarkerArray:
    """Return one ``SPHERE``/``ADD`` marker per sphere, in the given order.

    With ``replace_all`` the array starts with a ``DELETEALL`` marker, so applying it
    yields exactly ``spheres`` whatever the receiver held before. Raises ``ValueError``
    for a non-``Sphere`` item or a repeated id.
    """
    items = list(spheres)
    seen: set[int] = set()
    for item in items:
        if not isinstance(item, Sphere):
            raise ValueError(f"spheres must hold Sphere objects, got {_checks.short_repr(item)}")
        if item.id in seen:
            raise ValueError(f"sphere ids must be unique, got id {item.id} twice")
        seen.add(item.id)
    markers = [delete_all_marker(stamp_ns, frame_id, ns)] if replace_all else []
    markers += [_sphere_marker(s, stamp_ns, frame_id, ns, rgba) for s in items]
    return MarkerArray(markers=markers)


def delete_all_marker(stamp_ns: int = 0, frame_id: str = WORLD_FRAME, ns: str = OBSTACLE_NAMESPACE) -> Marker:
    """Return a ``DELETEALL`` marker."""
    return Marker(header=make_header(stamp_ns, frame_id), ns=ns, action=Marker.DELETEALL)


def marker_array_delete_all(
    stamp_ns: int = 0, frame_id: str = WORLD_FRAME, ns: str = OBSTACLE_NAMESPACE
) -> MarkerArray:
    """Return a MarkerArray holding one ``DELETEALL`` marker: clears every obstacle."""
    return MarkerArray(markers=[delete_all_marker(stamp_ns, frame_id, ns)])


def delete_sphere_marker(
    sphere_id: int, stamp_ns: int = 0, frame_id: str = WORLD_FRAME, ns: str = OBSTACLE_NAMESPACE
) -> Marker:
    """Return a ``DELETE`` marker for obstacle ``sphere_id`` (put it in a MarkerArray to publish)."""
    marker_id = _checks.integer(sphere_id, "sphere id", _INT32_MIN, _INT32_MAX)
    return Marker(
        header=make_header(stamp_ns, frame_id), ns=ns, id=marker_id, type=Marker.SPHERE, action=Marker.DELETE
    )


def _sphere_from_marker(marker: Marker, frame_id: str | None) -> Sphere:
    where = f"obstacle marker id {marker.id}"
    _checks.frame(marker.header.frame_id, frame_id, where)
    if marker.type != Marker.SPHERE:
        raise ValueError(f"{where} must be of type SPHERE ({Marker.SPHERE}), got type {marker.type}")
    scale = (marker.scale.x, marker.scale.y, marker.scale.z)
    if not all(math.isfinite(s) and s > 0.0 for s in scale):
        raise ValueError(f"{where} must have a finite positive diameter, got scale {scale}")
    if max(scale) - min(scale) > SCALE_REL_TOL * max(scale):
        raise ValueError(f"{where} must have a uniform scale (x = y = z = diameter), got scale {scale}")
    p = marker.pose.position
    centre = _checks.float_array([p.x, p.y, p.z], f"{where} centre", (3,))
    return Sphere(id=marker.id, centre=centre, radius=0.5 * scale[0])


def apply_obstacle_markers(
    current: Mapping[int, Sphere], msg: MarkerArray, frame_id: str | None = WORLD_FRAME
) -> dict[int, Sphere]:
    """Return the obstacle set after applying ``msg``'s markers in order to ``current``.

    ``current`` is not modified; on a ``ValueError`` nothing is applied. ``ADD`` markers
    must be ``SPHERE``s in ``frame_id`` (no check when None) with a finite, positive,
    uniform scale; ``DELETE``/``DELETEALL`` markers may have an empty frame_id. Any
    other action is refused. Errors name the marker id.
    """
    result = dict(current)
    for marker in msg.markers:
        if marker.action == Marker.ADD:
            result[marker.id] = _sphere_from_marker(marker, frame_id)
        elif marker.action in (Marker.DELETE, Marker.DELETEALL):
            if marker.header.frame_id != "":
                _checks.frame(marker.header.frame_id, frame_id, f"obstacle marker id {marker.id}")
            if marker.action == Marker.DELETE:
                result.pop(marker.id, None)
            else:
                result.clear()
        else:
            raise ValueError(
                f"obstacle marker id {marker.id} has unknown action {marker.action} "
                f"(ADD={Marker.ADD}, DELETE={Marker.DELETE}, DELETEALL={Marker.DELETEALL})"
            )
    return result


def spheres_from_marker_array(msg: MarkerArray, frame_id: str | None = WORLD_FRAME) -> list[Sphere]:
    """Return the spheres ``msg`` describes on its own (applied to an empty set), in id order."""
    return sorted(apply_obstacle_markers({}, msg, frame_id).values(), key=lambda s: s.id)
