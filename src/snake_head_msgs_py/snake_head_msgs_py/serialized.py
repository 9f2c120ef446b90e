"""Messages of a fixed layout sent as bytes: serialized once, then only their numbers rewritten.

A message whose strings and sequence lengths never change between sends (the sim's joint
states, base pose and TF at 100 Hz) has every number at a fixed byte offset of its CDR
serialization. :class:`Template` serializes one such message with rclpy, walks the same layout
(XCDR1, the ROS 2 default: each primitive aligned to its size from the start of the payload,
after the 4-byte encapsulation header; strings and sequences prefixed by a uint32 length) to
find where each number lies, and then writes new values straight into a copy of the bytes,
which ``Publisher.publish`` sends as they are. Building the Python message and rclpy's
conversion of it cost ~20x more for the 17 transforms of the TF (bench/sim_rtf.py).

The bytes equal ``rclpy.serialization.serialize_message`` of the message with those values
(test/test_msgs_serialized.py, compared after decoding: rclpy leaves
the alignment padding uninitialised); a layout :class:`Template` cannot walk is refused at start-up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from rclpy.serialization import serialize_message
from visualization_msgs.msg import MarkerArray

from snake_head_msgs_py.shapes import FloatArray

from .geometry import _FLOAT32_MAX, base_pose_to_msg, point_stamped, polygon_stamped
from .joint_state import joint_state_to_msg
from .robot_markers import quaternions_from_matrices, robot_markers_to_msg
from .stability_report import StabilityReport, stability_data, stability_to_msg
from .stamps import time_from_ns
from .tf import _checked as _tf_checked, _time as _tf_time, axis_quaternions, snake_tf, unit_axes
from .topics import WORLD_FRAME

_HEADER = 4  # bytes, the CDR encapsulation header before the payload
_LITTLE_ENDIAN_CDR = b"\x00\x01"  # CDR_LE, what rmw_fastrtps writes on every platform ROS 2 Jazzy runs on
_PRIMITIVES = {  # ROS IDL type: (numpy dtype of a view, size in bytes)
    "double": ("<f8", 8), "float": ("<f4", 4), "int64": ("<i8", 8), "uint64": ("<u8", 8),
    "int32": ("<i4", 4), "uint32": ("<u4", 4), "int16": ("<i2", 2), "uint16": ("<u2", 2),
    "int8": ("i1", 1), "uint8": ("u1", 1), "octet": ("u1", 1), "char": ("u1", 1), "byte": ("u1", 1),
    "boolean": ("u1", 1),
}


def _align(pos: int, size: int) -> int:
    return (pos + size - 1) // size * size


def _walk(value: object, ros_type: str, pos: int, path: str, out: dict[str, tuple[str, int]]) -> int:
    """Payload offset after ``value`` of IDL type ``ros_type`` starting at ``pos``; every
    primitive's (dtype, offset) recorded in ``out`` under its path ("a.b[3].c")."""
    if ros_type in _PRIMITIVES:
        dtype, size = _PRIMITIVES[ros_type]
        pos = _align(pos, size)
        out[path] = (dtype, pos)
        return pos + size
    if ros_type == "string" or ros_type.startswith("string<"):
        return _align(pos, 4) + 4 + len(str(value).encode("utf-8")) + 1
    if ros_type.startswith("sequence<"):
        inner = ros_type[len("sequence<"):-1].split(",")[0].strip()
        pos = _align(pos, 4) + 4
        for k, item in enumerate(value):  # type: ignore[arg-type]
            pos = _walk(item, inner, pos, f"{path}[{k}]", out)
        return pos
    if ros_type.endswith("]"):
        inner = ros_type[: ros_type.index("[")]
        for k, item in enumerate(value):  # type: ignore[arg-type]
            pos = _walk(item, inner, pos, f"{path}[{k}]", out)
        return pos
    if "/" not in ros_type:
        raise ValueError(f"no fixed CDR layout for the field {path!r} of type {ros_type!r}")
    prefix = f"{path}." if path else ""
    for name, field_type in value.get_fields_and_field_types().items():  # type: ignore[attr-defined]
        pos = _walk(getattr(value, name), field_type, pos, prefix + name, out)
    return pos


class Template:
    """The serialization of ``message`` with its numbers rewritable by path.

    Args:
        message: a message whose strings and sequence lengths are those of every later send.

    Use :meth:`index` once to get the positions of fields, then :meth:`view` to write them and
    :meth:`to_bytes` for what to publish.
    """

    def __init__(self, message: object) -> None:
        data = serialize_message(message)
        if data[:2] != _LITTLE_ENDIAN_CDR:
            raise ValueError(f"expected little-endian CDR, the encapsulation header is {data[:4].hex()}")
        self._fields: dict[str, tuple[str, int]] = {}
        end = _walk(message, type(message).__module__.split(".")[0] + "/" + type(message).__name__, 0, "",
                    self._fields)
        if not 0 <= len(data) - _HEADER - end < 4:  # the payload may be padded to 4 bytes
            raise ValueError(
                f"walked {end} payload bytes of {type(message).__name__}, rclpy wrote {len(data) - _HEADER}")
        self._buffer = bytearray(data)
        self._views: dict[str, np.ndarray] = {}

    def index(self, paths: list[str], dtype: str) -> np.ndarray:
        """Positions of the fields ``paths`` (all of ``dtype``, e.g. "<f8") in :meth:`view` (dtype)."""
        _, size = next(v for v in _PRIMITIVES.values() if v[0] == dtype)
        out = []
        for path in paths:
            if path not in self._fields:
                raise ValueError(f"no field {path!r} in the template")
            field_dtype, offset = self._fields[path]
            if field_dtype != dtype:
                raise ValueError(f"field {path!r} is {field_dtype}, not {dtype}")
            out.append(offset // size)  # aligned to its size: a whole element of the view
        return np.array(out, dtype=np.intp)

    def view(self, dtype: str) -> np.ndarray:
        """The payload as an array of ``dtype`` (writes go into the bytes :meth:`to_bytes` returns)."""
        view = self._views.get(dtype)
        if view is None:
            _, size = next(v for v in _PRIMITIVES.values() if v[0] == dtype)
            count = (len(self._buffer) - _HEADER) // size
            view = self._views[dtype] = np.frombuffer(self._buffer, dtype=dtype, count=count, offset=_HEADER)
        return view

    def to_bytes(self) -> bytes:
        """The serialized message as it stands."""
        return bytes(self._buffer)


def _stamp_into(template: Template, sec_index: np.ndarray, nanosec_index: np.ndarray, stamp_ns: int) -> None:
    stamp = time_from_ns(stamp_ns)  # the codecs' range check
    template.view("<i4")[sec_index] = stamp.sec
    template.view("<u4")[nanosec_index] = stamp.nanosec


class JointStateBytes:
    """:func:`~snake_head_msgs_py.joint_state.joint_state_to_msg` for ``names``, as bytes to publish."""

    def __init__(self, names: Sequence[str]) -> None:
        self._n = len(names)
        zero = np.zeros(self._n)
        self._template = Template(joint_state_to_msg(names, zero, zero, zero, 0))
        self._names = list(names)
        t = self._template
        self._sec, self._nanosec = t.index(["header.stamp.sec"], "<i4"), t.index(["header.stamp.nanosec"], "<u4")
        fields = ("position", "velocity", "effort")
        self._values = t.index([f"{field}[{k}]" for field in fields for k in range(self._n)], "<f8")

    def __call__(self, positions: FloatArray, velocities: FloatArray, efforts: FloatArray, stamp_ns: int) -> bytes:
        """(J,) rad, rad/s, N m at ``stamp_ns``; refused (ValueError) as the codec refuses them."""
        values = np.concatenate((positions, velocities, efforts)).astype(float, copy=False)
        if values.shape != (3 * self._n,) or not np.isfinite(values).all():
            joint_state_to_msg(self._names, positions, velocities, efforts, stamp_ns)  # raises the codec's error
            raise ValueError(f"joint state of {self._n} joints expected")
        _stamp_into(self._template, self._sec, self._nanosec, stamp_ns)
        self._template.view("<f8")[self._values] = values
        return self._template.to_bytes()


class BasePoseBytes:
    """:func:`~snake_head_msgs_py.geometry.base_pose_to_msg` in ``frame_id``, as bytes to publish."""

    def __init__(self, frame_id: str) -> None:
        self._frame_id = frame_id
        self._template = t = Template(base_pose_to_msg(np.eye(4), 0, frame_id))
        self._sec, self._nanosec = t.index(["header.stamp.sec"], "<i4"), t.index(["header.stamp.nanosec"], "<u4")
        self._values = t.index([f"pose.position.{c}" for c in "xyz"] + [f"pose.orientation.{c}" for c in "xyzw"], "<f8")

    def __call__(self, frame: FloatArray, stamp_ns: int) -> bytes:
        """The (4, 4) pose of link_1's frame, m, at ``stamp_ns``."""
        f = np.asarray(frame, dtype=float)
        if f.shape != (4, 4) or not np.isfinite(f).all():
            base_pose_to_msg(frame, stamp_ns, self._frame_id)  # raises the codec's error
            raise ValueError("base frame must be a finite (4, 4) transform")
        _stamp_into(self._template, self._sec, self._nanosec, stamp_ns)
        values = self._template.view("<f8")
        values[self._values[:3]] = f[:3, 3]
        values[self._values[3:]] = quaternions_from_matrices(f[:3, :3])
        return self._template.to_bytes()


class SnakeTfBytes:
    """:func:`~snake_head_msgs_py.tf.snake_tf` for one robot, as bytes to publish."""

    def __init__(self, link_names: Sequence[str], link_lengths: FloatArray, joint_axes: FloatArray,
                 world_frame: str = WORLD_FRAME) -> None:
        self._n_joints = len(link_names) - 1
        self._axes = np.asarray(joint_axes, dtype=float)
        message = snake_tf(link_names, link_lengths, self._axes, np.zeros(self._n_joints), np.eye(4), 0, world_frame)
        self._template = t = Template(message)
        links = range(self._n_joints + 1)
        self._sec = t.index([f"transforms[{k}].header.stamp.sec" for k in links], "<i4")
        self._nanosec = t.index([f"transforms[{k}].header.stamp.nanosec" for k in links], "<u4")
        self._translation = t.index([f"transforms[0].transform.translation.{c}" for c in "xyz"], "<f8")
        self._rotations = t.index([f"transforms[{k}].transform.rotation.{c}" for k in links for c in "xyzw"],
                                  "<f8").reshape(-1, 4)
        self._unit_axes = unit_axes(self._axes)  # normalised once, not per message
        self._rotation_values = np.empty((self._n_joints + 1, 4))  # the root's and the joints', written at once

    def __call__(self, q: FloatArray, base_frame: FloatArray, stamp_ns: int) -> bytes:
        """The tree at joint angles ``q`` (J,) rad with link_1 at ``base_frame`` (4, 4), stamped ``stamp_ns``."""
        q, base = _tf_checked(self._n_joints, q, base_frame)
        stamp = _tf_time(stamp_ns)
        t = self._template
        t.view("<i4")[self._sec] = stamp.sec
        t.view("<u4")[self._nanosec] = stamp.nanosec
        values = t.view("<f8")
        values[self._translation] = base[:3, 3]
        rotations = self._rotation_values
        rotations[0] = quaternions_from_matrices(base[:3, :3])
        axis_quaternions(self._unit_axes, q, out=rotations[1:])
        values[self._rotations] = rotations
        return t.to_bytes()


class RobotMarkersBytes:
    """:func:`~snake_head_msgs_py.robot_markers.robot_markers_to_msg` for one robot, as bytes to
    publish: one :class:`Template` for each layout met (with or without the ZMP, and each count
    of support polygon vertices: at most 2 x 19 for the 18 chain points), made from the codec's
    message the first time that layout is sent."""

    def __init__(self, link_lengths: FloatArray, section: tuple[float, float], frame_id: str = WORLD_FRAME, *,
                 n_base_links: int = 0, ground_z: float = 0.0) -> None:
        self._lengths = np.asarray(link_lengths, dtype=float)
        self._options = {"frame_id": frame_id, "n_base_links": n_base_links, "ground_z": ground_z}
        self._section = section
        self._layouts: dict[tuple[bool, int], tuple[Template, dict[str, np.ndarray]]] = {}

    def _encode(self, frames, stamp_ns, zmp, polygon) -> MarkerArray:
        return robot_markers_to_msg(frames, self._lengths, self._section, stamp_ns, zmp=zmp, support_polygon=polygon,
                                    **self._options)

    def __call__(self, frames: FloatArray, stamp_ns: int, zmp: FloatArray | None = None,
                 support_polygon: FloatArray | None = None) -> bytes:
        """Link frames (L, 4, 4) m, stamp ns, ZMP (2,) m or None, support polygon (K, 2) m or None."""
        f = np.asarray(frames, dtype=float)
        poly = None if support_polygon is None else np.asarray(support_polygon, dtype=float).reshape(-1, 2)
        z = None if zmp is None else np.asarray(zmp, dtype=float)
        key = (z is not None, 0 if poly is None else poly.shape[0])
        finite = (f.shape == (self._lengths.shape[0], 4, 4) and np.isfinite(f).all()
                  and (z is None or (z.shape == (2,) and np.isfinite(z).all()))
                  and (poly is None or np.isfinite(poly).all()))
        layout = self._layouts.get(key)
        if layout is None or not finite:
            template = Template(self._encode(frames, stamp_ns, zmp, support_polygon))  # the codec's checks
            if not finite:
                raise ValueError("robot markers must be finite")
            self._layouts[key] = (template, self._index(template, key))
            return template.to_bytes()
        template, index = layout
        stamp = time_from_ns(stamp_ns)
        template.view("<i4")[index["sec"]] = stamp.sec
        template.view("<u4")[index["nanosec"]] = stamp.nanosec
        values = template.view("<f8")
        values[index["centres"]] = f[:, :3, 3] + f[:, :3, 0] * (0.5 * self._lengths)[:, None]
        values[index["orientations"]] = quaternions_from_matrices(f[:, :3, :3])
        if z is not None:
            values[index["zmp"]] = z
        if key[1]:
            values[index["polygon"]] = np.vstack((poly, poly[:1]))
        return template.to_bytes()

    def _index(self, template: Template, key: tuple[bool, int]) -> dict[str, np.ndarray]:
        n_links = self._lengths.shape[0]
        markers = range(1 + n_links + key[0] + (key[1] > 0))  # DELETEALL, the links, the ZMP, the polygon
        links = range(1, 1 + n_links)
        index = {
            "sec": template.index([f"markers[{m}].header.stamp.sec" for m in markers], "<i4"),
            "nanosec": template.index([f"markers[{m}].header.stamp.nanosec" for m in markers], "<u4"),
            "centres": template.index([f"markers[{m}].pose.position.{c}" for m in links for c in "xyz"],
                                      "<f8").reshape(-1, 3),
            "orientations": template.index([f"markers[{m}].pose.orientation.{c}" for m in links for c in "xyzw"],
                                           "<f8").reshape(-1, 4),
        }
        if key[0]:
            index["zmp"] = template.index([f"markers[{1 + n_links}].pose.position.{c}" for c in "xy"], "<f8")
        if key[1]:
            m = 1 + n_links + key[0]
            index["polygon"] = template.index([f"markers[{m}].points[{k}].{c}" for k in range(key[1] + 1)
                                               for c in "xy"], "<f8").reshape(-1, 2)
        return index


class StabilityBytes:
    """:func:`~snake_head_msgs_py.stability_report.stability_to_msg` as bytes to publish: one
    :class:`Template` for each (support, contact) vertex count met, from the codec's message the
    first time."""

    def __init__(self) -> None:
        self._layouts: dict[tuple[int, int], tuple[Template, np.ndarray]] = {}

    def __call__(self, report: StabilityReport) -> bytes:
        data = stability_data(report)
        key = (report.support_polygon.shape[0], report.contact_polygon.shape[0])
        layout = self._layouts.get(key)
        if layout is None:
            template = Template(stability_to_msg(report))
            self._layouts[key] = (template, template.index([f"data[{k}]" for k in range(data.shape[0])], "<f8"))
            return template.to_bytes()
        template, index = layout
        template.view("<f8")[index] = data
        return template.to_bytes()


class PointBytes:
    """:func:`~snake_head_msgs_py.geometry.point_stamped` in ``frame_id``, as bytes to publish."""

    def __init__(self, frame_id: str = WORLD_FRAME) -> None:
        self._frame_id = frame_id
        self._template = t = Template(point_stamped((0.0, 0.0, 0.0), 0, frame_id))
        self._sec, self._nanosec = t.index(["header.stamp.sec"], "<i4"), t.index(["header.stamp.nanosec"], "<u4")
        self._values = t.index([f"point.{c}" for c in "xyz"], "<f8")

    def __call__(self, xyz: FloatArray, stamp_ns: int) -> bytes:
        """The (3,) point, m, at ``stamp_ns``."""
        p = np.asarray(xyz, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            point_stamped(xyz, stamp_ns, self._frame_id)  # raises the codec's error
            raise ValueError("point must be 3 finite numbers")
        _stamp_into(self._template, self._sec, self._nanosec, stamp_ns)
        self._template.view("<f8")[self._values] = p
        return self._template.to_bytes()


class PolygonBytes:
    """:func:`~snake_head_msgs_py.geometry.polygon_stamped` of (K, 2) vertices at a height ``z``
    in ``frame_id``, as bytes to publish: one :class:`Template` for each vertex count met, made
    from the codec's message the first time it is sent (the sim's support polygon, ~19 a sim second).
    The float32 coordinates are numpy's casts of the doubles, as rclpy's (round to nearest)."""

    def __init__(self, frame_id: str = WORLD_FRAME) -> None:
        self._frame_id = frame_id
        self._layouts: dict[int, tuple[Template, np.ndarray, np.ndarray, np.ndarray]] = {}

    def __call__(self, vertices: FloatArray, stamp_ns: int, z: float = 0.0) -> bytes:
        """(K, 2) vertices, m, at height ``z`` m, stamped ``stamp_ns``; refused (ValueError) as the
        codec refuses them."""
        v = np.asarray(vertices, dtype=float)
        fits = (v.ndim == 2 and v.shape[0] > 0 and v.shape[1] == 2 and isinstance(z, (int, float))
                and math.isfinite(z) and abs(z) <= _FLOAT32_MAX and np.isfinite(v).all()
                and float(np.abs(v).max()) <= _FLOAT32_MAX)
        layout = self._layouts.get(v.shape[0]) if fits else None
        if layout is None:
            template = Template(polygon_stamped(vertices, stamp_ns, self._frame_id, z=z))  # the codec's checks
            if fits:
                k = v.shape[0]
                self._layouts[k] = (template, template.index(["header.stamp.sec"], "<i4"),
                                    template.index(["header.stamp.nanosec"], "<u4"),
                                    template.index([f"polygon.points[{i}].{c}" for i in range(k) for c in "xyz"],
                                                   "<f4").reshape(-1, 3))
            return template.to_bytes()
        template, sec, nanosec, points = layout
        _stamp_into(template, sec, nanosec, stamp_ns)
        values = template.view("<f4")
        values[points[:, :2]] = v
        values[points[:, 2]] = z
        return template.to_bytes()
