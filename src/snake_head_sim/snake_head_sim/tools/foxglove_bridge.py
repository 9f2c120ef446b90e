"""Live topics over the Foxglove WebSocket protocol (``foxglove-sdk``), for ``snake-head demo --foxglove``.

A full ROS install would run ``foxglove_bridge``; here the demo's own node subscribes to the live
topics and logs them to a Foxglove server (ws://localhost:8765 by default):

* ``/snake_head/robot_markers`` and ``/snake_head/obstacles`` as ``foxglove.SceneUpdate``
  (protobuf): the link boxes (cubes), ZMP (sphere), support polygon (line loop) and the spheres,
  frame ``world``, for the 3D panel;
* ``/snake_head/stability``, ``/snake_head/min_obstacle_distance``, ``/snake_head/plan_status``
  and ``/joint_states`` as JSON, for the plot and table panels of ``config/foxglove/snake_head.json``.

Message log times are the messages' sim stamps where they have one (ns). The subscriptions use
relative names, so a node in ``/robot1`` serves ``/robot1/joint_states``, ...; each channel is
named by the topic it serves (the layout's names are the default namespace's).
"""

from __future__ import annotations

import socket

from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from snake_head_msgs_py import ns_from_time, qos, stability_from_msg, topics

DEFAULT_PORT = 8765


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
        self._scene = {t: SceneUpdateChannel(served(t)) for t in (topics.ROBOT_MARKERS, topics.OBSTACLES)}
        self._json = {t: foxglove.Channel(served(t), message_encoding="json")
                      for t in (topics.STABILITY, topics.MIN_OBSTACLE_DISTANCE, topics.PLAN_STATUS,
                                topics.JOINT_STATES)}
        name = topics.relative
        node.create_subscription(MarkerArray, name(topics.ROBOT_MARKERS),
                                 lambda m: self._markers(topics.ROBOT_MARKERS, m, "robot"), qos.ROBOT_MARKERS_QOS)
        node.create_subscription(MarkerArray, name(topics.OBSTACLES),
                                 lambda m: self._markers(topics.OBSTACLES, m, "obstacles"), qos.OBSTACLES_QOS)
        node.create_subscription(Float64MultiArray, name(topics.STABILITY), self._stability, qos.STABILITY_QOS)
        node.create_subscription(Float64, name(topics.MIN_OBSTACLE_DISTANCE),
                                 lambda m: self._json[topics.MIN_OBSTACLE_DISTANCE].log({"data": m.data}),
                                 qos.MIN_OBSTACLE_DISTANCE_QOS)
        node.create_subscription(DiagnosticStatus, name(topics.PLAN_STATUS), self._status, qos.PLAN_STATUS_QOS)
        node.create_subscription(JointState, name(topics.JOINT_STATES), self._joints, qos.JOINT_STATES_QOS)

    def _markers(self, topic: str, msg: MarkerArray, entity: str) -> None:
        stamps = [ns_from_time(m.header.stamp) for m in msg.markers if m.action == Marker.ADD]
        self._scene[topic].log(scene_update(msg, entity), log_time=max(stamps) if stamps else None)

    def _stability(self, msg: Float64MultiArray) -> None:
        try:
            r = stability_from_msg(msg)
        except ValueError:
            return  # a malformed report is not forwarded; the viewer keeps the last good one
        self._json[topics.STABILITY].log(
            {"zmp": r.zmp.tolist(), "com": r.com.tolist(), "zmp_margin": r.zmp_margin, "com_margin": r.com_margin,
             "cop_margin": None if r.cop_margin != r.cop_margin else r.cop_margin, "stable": r.stable},
            log_time=r.stamp_ns)

    def _status(self, msg: DiagnosticStatus) -> None:
        level = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR"}.get(bytes(msg.level), "STALE")
        self._json[topics.PLAN_STATUS].log({"level": level, "message": msg.message, "goal": msg.hardware_id,
                                           "values": {kv.key: kv.value for kv in msg.values}})

    def _joints(self, msg: JointState) -> None:
        self._json[topics.JOINT_STATES].log({"name": list(msg.name), "position": list(msg.position)},
                                           log_time=ns_from_time(msg.header.stamp))

    def stop(self) -> None:
        self.server.stop()
