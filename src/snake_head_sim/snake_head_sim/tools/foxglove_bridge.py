"""Live topics over the Foxglove WebSocket protocol (``foxglove-sdk``), for ``snake-head demo --foxglove``.

A full ROS install would run ``foxglove_bridge``; here the demo's own node subscribes to the live
topics and logs them to a Foxglove server (ws://localhost:8765 by default):

* ``/snake_head/robot_markers``, ``/snake_head/obstacles`` and ``/snake_head/plan_markers``
  (marker arrays), ``/snake_head/backbone`` (a path), ``/snake_head/support_polygon`` and
  ``/snake_head/zmp`` as ``foxglove.SceneUpdate`` (protobuf), frame ``world``, for the 3D panel;
* ``/snake_head/stability``, ``/snake_head/min_obstacle_distance``, ``/snake_head/plan_status``
  and ``/joint_states`` as JSON, for the plot and table panels of ``config/foxglove/snake_head.json``.

Every message is logged in sim time: at its own stamp where it has one, else at the newest stamp
the bridge has seen (joint states come at 100 Hz). The subscriptions use relative names, so a
node in ``/robot1`` serves ``/robot1/joint_states``, ...; each channel is named by the topic it
serves, and :func:`namespaced_layout` gives the layout with those names.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, PolygonStamped
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from snake_head_msgs_py import ns_from_time, qos, stability_from_msg, topics
from snake_head_planner.model.config import config_dir

DEFAULT_PORT = 8765
_POINT_SIZE = 0.02  # m, the ZMP's sphere
_LINE_WIDTH = 0.004  # m, the backbone's and the support polygon's lines
_BACKBONE_COLOUR, _POLYGON_COLOUR, _ZMP_COLOUR = (0.1, 0.4, 1.0, 1.0), (0.1, 0.8, 0.2, 1.0), (1.0, 0.2, 0.2, 1.0)


def layout_file() -> Path:
    """The suite's Foxglove layout (names of the default namespace)."""
    return config_dir() / "foxglove" / "snake_head.json"


def namespaced_layout(layout: dict, namespace: str) -> dict:
    """``layout`` with every contract topic it names (panel keys, topics and message paths such as
    ``/snake_head/stability.data[6]``) as nodes in ``namespace`` have it (:func:`topics.in_namespace`)."""
    names = sorted(topics.TYPE_BY_TOPIC, key=len, reverse=True)

    def moved(text: str) -> str:
        for t in names:
            if text == t or text.startswith((t + ".", t + "[")):
                return topics.in_namespace(t, namespace) + text[len(t):]
        return text

    def walk(x):
        if isinstance(x, dict):
            return {moved(k): walk(v) for k, v in x.items()}
        if isinstance(x, list):
            return [walk(v) for v in x]
        return moved(x) if isinstance(x, str) else x

    return walk(layout)


def write_layout(path: Path, namespace: str) -> Path:
    """The layout for ``namespace`` written to ``path`` (JSON); ``path``."""
    layout = json.loads(layout_file().read_text(encoding="utf-8"))
    path.write_text(json.dumps(namespaced_layout(layout, namespace), indent=2) + "\n", encoding="utf-8")
    return path


def _port_free(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def scene_update(msg: MarkerArray, entity: str):
    """A ``foxglove.SceneUpdate`` with one entity holding the array's CUBE, SPHERE and LINE_STRIP
    markers (DELETEALL/DELETE markers are dropped: each array carries the whole set)."""
    from foxglove.messages import (
        Color,
        CubePrimitive,
        LinePrimitive,
        LinePrimitiveLineType,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        SpherePrimitive,
        Timestamp,
        Vector3,
    )

    cubes, spheres, lines = [], [], []
    stamp, frame = None, topics.WORLD_FRAME
    for m in msg.markers:
        if m.action != Marker.ADD:
            continue
        stamp, frame = m.header.stamp, m.header.frame_id or frame
        p, o = m.pose.position, m.pose.orientation
        pose = Pose(position=Vector3(x=p.x, y=p.y, z=p.z), orientation=Quaternion(x=o.x, y=o.y, z=o.z, w=o.w))
        size = Vector3(x=m.scale.x, y=m.scale.y, z=m.scale.z)
        color = Color(r=m.color.r, g=m.color.g, b=m.color.b, a=m.color.a)
        if m.type == Marker.CUBE:
            cubes.append(CubePrimitive(pose=pose, size=size, color=color))
        elif m.type == Marker.SPHERE:
            spheres.append(SpherePrimitive(pose=pose, size=size, color=color))
        elif m.type == Marker.LINE_STRIP:
            lines.append(LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=pose, thickness=m.scale.x,
                                       points=[Point3(x=q.x, y=q.y, z=q.z) for q in m.points], color=color))
    ts = None if stamp is None else Timestamp(sec=stamp.sec, nsec=stamp.nanosec)
    return SceneUpdate(entities=[SceneEntity(timestamp=ts, frame_id=frame, id=entity, cubes=cubes,
                                             spheres=spheres, lines=lines)])


def _entity(stamp, frame: str, entity: str, **primitives):
    from foxglove.messages import SceneEntity, SceneUpdate, Timestamp

    ts = None if stamp is None else Timestamp(sec=stamp.sec, nsec=stamp.nanosec)
    return SceneUpdate(entities=[SceneEntity(timestamp=ts, frame_id=frame or topics.WORLD_FRAME, id=entity,
                                             **primitives)])


def _line(points, colour, loop: bool = False):
    from foxglove.messages import Color, LinePrimitive, LinePrimitiveLineType, Point3

    kind = LinePrimitiveLineType.LineLoop if loop else LinePrimitiveLineType.LineStrip
    r, g, b, a = colour
    return LinePrimitive(type=kind, thickness=_LINE_WIDTH, points=[Point3(x=p.x, y=p.y, z=p.z) for p in points],
                         color=Color(r=r, g=g, b=b, a=a))


def path_scene(msg: PathMsg, entity: str):
    """A ``foxglove.SceneUpdate`` of a ``nav_msgs/Path`` (the backbone): one line through its poses."""
    return _entity(msg.header.stamp, msg.header.frame_id, entity,
                   lines=[_line([p.pose.position for p in msg.poses], _BACKBONE_COLOUR)])


def polygon_scene(msg: PolygonStamped, entity: str):
    """A ``foxglove.SceneUpdate`` of a ``geometry_msgs/PolygonStamped`` (the support polygon): a line loop."""
    return _entity(msg.header.stamp, msg.header.frame_id, entity,
                   lines=[_line(msg.polygon.points, _POLYGON_COLOUR, loop=True)])


def point_scene(msg: PointStamped, entity: str):
    """A ``foxglove.SceneUpdate`` of a ``geometry_msgs/PointStamped`` (the ZMP): a small sphere."""
    from foxglove.messages import Color, Pose, Quaternion, SpherePrimitive, Vector3

    p = msg.point
    r, g, b, a = _ZMP_COLOUR
    sphere = SpherePrimitive(pose=Pose(position=Vector3(x=p.x, y=p.y, z=p.z), orientation=Quaternion(w=1.0)),
                             size=Vector3(x=_POINT_SIZE, y=_POINT_SIZE, z=_POINT_SIZE), color=Color(r=r, g=g, b=b, a=a))
    return _entity(msg.header.stamp, msg.header.frame_id, entity, spheres=[sphere])


class FoxgloveBridge:
    """Subscribes ``node`` to the live topics and serves them on ws://``host``:``port``.

    Raises:
        RuntimeError: the port is in use (one line).
    """

    def __init__(self, node, port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> None:
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        if not _port_free(host, port):
            raise RuntimeError(f"Foxglove port {port} is in use")
        self.server = foxglove.start_server(name="snake_head", host=host, port=port)
        self.port = self.server.port
        served = lambda t: node.resolve_topic_name(topics.relative(t))  # noqa: E731 - the channel's name
        self._sim_ns: int | None = None  # the newest stamp seen: the time of unstamped messages
        scenes = (topics.ROBOT_MARKERS, topics.OBSTACLES, topics.PLAN_MARKERS, topics.BACKBONE,
                  topics.SUPPORT_POLYGON, topics.ZMP)
        self._scene = {t: SceneUpdateChannel(served(t)) for t in scenes}
        self._json = {t: foxglove.Channel(served(t), message_encoding="json")
                      for t in (topics.STABILITY, topics.MIN_OBSTACLE_DISTANCE, topics.PLAN_STATUS,
                                topics.JOINT_STATES)}
        name = topics.relative
        for topic, entity in ((topics.ROBOT_MARKERS, "robot"), (topics.OBSTACLES, "obstacles"),
                              (topics.PLAN_MARKERS, "plan")):
            node.create_subscription(MarkerArray, name(topic), lambda m, t=topic, e=entity: self._markers(t, m, e),
                                     qos.QOS_BY_TOPIC[topic])
        for topic, kind, scene, entity in ((topics.BACKBONE, PathMsg, path_scene, "backbone"),
                                           (topics.SUPPORT_POLYGON, PolygonStamped, polygon_scene, "support"),
                                           (topics.ZMP, PointStamped, point_scene, "zmp")):
            node.create_subscription(kind, name(topic),
                                     lambda m, t=topic, f=scene, e=entity: self._log_scene(t, f(m, e), m.header.stamp),
                                     qos.QOS_BY_TOPIC[topic])
        node.create_subscription(Float64MultiArray, name(topics.STABILITY), self._stability, qos.STABILITY_QOS)
        node.create_subscription(Float64, name(topics.MIN_OBSTACLE_DISTANCE),
                                 lambda m: self._json[topics.MIN_OBSTACLE_DISTANCE].log({"data": m.data},
                                                                                       log_time=self._sim_ns),
                                 qos.MIN_OBSTACLE_DISTANCE_QOS)
        node.create_subscription(DiagnosticStatus, name(topics.PLAN_STATUS), self._status, qos.PLAN_STATUS_QOS)
        node.create_subscription(JointState, name(topics.JOINT_STATES), self._joints, qos.JOINT_STATES_QOS)

    def _seen(self, stamp_ns: int | None) -> int | None:
        """The log time of a message stamped ``stamp_ns`` (None or 0: unstamped, the newest seen)."""
        if stamp_ns:
            self._sim_ns = stamp_ns if self._sim_ns is None else max(self._sim_ns, stamp_ns)
            return stamp_ns
        return self._sim_ns

    def _log_scene(self, topic: str, update, stamp) -> None:
        self._scene[topic].log(update, log_time=self._seen(ns_from_time(stamp)))

    def _markers(self, topic: str, msg: MarkerArray, entity: str) -> None:
        stamps = [ns_from_time(m.header.stamp) for m in msg.markers if m.action == Marker.ADD]
        self._scene[topic].log(scene_update(msg, entity), log_time=self._seen(max(stamps) if stamps else None))

    def _stability(self, msg: Float64MultiArray) -> None:
        try:
            r = stability_from_msg(msg)
        except ValueError:
            return  # a malformed report is not forwarded; the viewer keeps the last good one
        self._json[topics.STABILITY].log(
            {"zmp": r.zmp.tolist(), "com": r.com.tolist(), "zmp_margin": r.zmp_margin, "com_margin": r.com_margin,
             "cop_margin": None if r.cop_margin != r.cop_margin else r.cop_margin, "stable": r.stable},
            log_time=self._seen(r.stamp_ns))

    def _status(self, msg: DiagnosticStatus) -> None:
        level = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR"}.get(bytes(msg.level), "STALE")
        self._json[topics.PLAN_STATUS].log({"level": level, "message": msg.message, "goal": msg.hardware_id,
                                           "values": {kv.key: kv.value for kv in msg.values}},
                                          log_time=self._sim_ns)

    def _joints(self, msg: JointState) -> None:
        self._json[topics.JOINT_STATES].log({"name": list(msg.name), "position": list(msg.position)},
                                           log_time=self._seen(ns_from_time(msg.header.stamp)))

    def stop(self) -> None:
        self.server.stop()
