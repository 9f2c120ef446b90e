"""The ``snake-head demo`` runner's own ROS side: goals out; plan status, trajectories, joint states,
stability, min obstacle distance and robot markers in; and two stand-ins, clearly marked, for
the obstacle and recorder nodes where they are not installed:

* :class:`StandInObstacles` publishes the scenario's spheres (latched, the whole set), as the
  obstacle node will;
* :class:`StandInRecorder` records every SPEC topic to a rosbag2 bag (metadata version 9, MCAP,
  CDR bytes exactly as received on raw subscriptions) with the ``rosbags`` writer, as the
  recorder node will.

Times: sim time from message stamps (ns); bag log times are wall-clock ns like ``ros2 bag``'s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from snake_head_msgs_py import (
    Sphere as MsgSphere,
    goal_id_from_msg,
    goal_to_msg,
    joint_state_from_msg,
    joint_trajectory_from_msg,
    ns_from_time,
    plan_status_from_msg,
    qos,
    robot_markers_from_msg,
    spheres_to_marker_array,
    stability_from_msg,
    topics,
)
from snake_head_msgs_py.goal import x_axis_from_quaternion


def _rosbags_type(cls: type) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


class StandInRecorder:
    """STAND-IN for the recorder node where it is not installed: every SPEC topic to ``bag_dir`` (rosbag2, MCAP)."""

    def __init__(self, node, bag_dir: Path) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._closed = False
        for topic, cls in topics.TYPE_BY_TOPIC.items():
            name = topics.relative(topic)  # in the node's namespace; the bag holds the resolved name
            conn = self._writer.add_connection(node.resolve_topic_name(name), _rosbags_type(cls), typestore=store)
            node.create_subscription(cls, name, lambda raw, c=conn: self._write(c, raw), qos.QOS_BY_TOPIC[topic],
                                     raw=True)

    def _write(self, conn, raw: bytes) -> None:
        if not self._closed:
            self._writer.write(conn, time.time_ns(), raw)

    def close(self) -> None:
        """Finalise the bag (idempotent)."""
        if not self._closed:
            self._closed = True
            self._writer.close()


class StandInObstacles:
    """STAND-IN for the obstacle node where it is not installed: the scenario's spheres, latched, published once."""

    def __init__(self, node, spheres) -> None:
        self.publisher = node.create_publisher(MarkerArray, topics.relative(topics.OBSTACLES), qos.OBSTACLES_QOS)
        msg_spheres = [MsgSphere(id=s.id, centre=s.centre, radius=s.radius) for s in spheres]
        self.publisher.publish(spheres_to_marker_array(msg_spheres, replace_all=True))


@dataclass
class Observations:
    """What the runner has heard, appended by the callbacks (sim times in ns)."""

    joint_t: list = field(default_factory=list)
    joint_q: list = field(default_factory=list)
    joint_wall: list = field(default_factory=list)  # steady s each joint state arrived (the sim's real-time factor)
    statuses: dict = field(default_factory=dict)  # goal id -> [PlanStatus], in arrival order
    trajectories: list = field(default_factory=list)  # (wall ns received, JointTrajectoryData)
    zmp_margin: list = field(default_factory=list)  # (stamp ns, m)
    dmin: list = field(default_factory=list)  # (wall ns received, m)
    head_sim: np.ndarray | None = None  # head tip from the latest robot markers (the sim's true pose), m


class DemoClient:
    """The runner's node on the demo's domain, in the suite's ``namespace`` (its topic names are
    relative, like the nodes'); spin with :meth:`spin_until`."""

    def __init__(self, domain: int, joint_names, head_length: float, namespace: str = "/") -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("snake_head_demo", namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.obs = Observations()
        self._names = tuple(joint_names)
        self._head_length = head_length
        n = self.node
        name = topics.relative
        self.goal_pub = n.create_publisher(PoseStamped, name(topics.GOAL), qos.GOAL_QOS)
        self.trajectory_sub = n.create_subscription(JointTrajectory, name(topics.JOINT_TRAJECTORY),
                                                    self._on_trajectory, qos.JOINT_TRAJECTORY_QOS)
        self.status_sub = n.create_subscription(DiagnosticStatus, name(topics.PLAN_STATUS), self._on_status,
                                                qos.PLAN_STATUS_QOS)
        n.create_subscription(JointState, name(topics.JOINT_STATES), self._on_joints, qos.JOINT_STATES_QOS)
        n.create_subscription(Float64MultiArray, name(topics.STABILITY), self._on_stability, qos.STABILITY_QOS)
        n.create_subscription(Float64, name(topics.MIN_OBSTACLE_DISTANCE),
                              lambda m: self.obs.dmin.append((time.time_ns(), m.data)), qos.MIN_OBSTACLE_DISTANCE_QOS)
        n.create_subscription(MarkerArray, name(topics.ROBOT_MARKERS), self._on_markers, qos.ROBOT_MARKERS_QOS)

    # ---- callbacks: decode, append; a bad message is dropped (the demo judges from the rest) ----
    def _on_joints(self, msg: JointState) -> None:
        try:
            q, _ = joint_state_from_msg(msg, self._names)
        except ValueError:
            return
        self.obs.joint_t.append(ns_from_time(msg.header.stamp))
        self.obs.joint_q.append(q)
        self.obs.joint_wall.append(time.monotonic())

    def _on_status(self, msg: DiagnosticStatus) -> None:
        try:
            status = plan_status_from_msg(msg)
        except ValueError:
            return
        self.obs.statuses.setdefault(status.goal_id, []).append(status)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            self.obs.trajectories.append((time.time_ns(), joint_trajectory_from_msg(msg, self._names)))
        except ValueError:
            pass

    def _on_stability(self, msg: Float64MultiArray) -> None:
        try:
            r = stability_from_msg(msg)
        except ValueError:
            return
        self.obs.zmp_margin.append((r.stamp_ns, r.zmp_margin))

    def _on_markers(self, msg: MarkerArray) -> None:
        try:
            m = robot_markers_from_msg(msg)
        except ValueError:
            return
        self.obs.head_sim = m.centres[-1] + 0.5 * self._head_length * x_axis_from_quaternion(m.quaternions[-1])

    # ---- driving ----------------------------------------------------------------------------
    def spin_until(self, predicate, timeout: float, step: float = 0.02) -> bool:
        """Spin until ``predicate()`` or ``timeout`` s (wall); its last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=step)
        return bool(predicate())

    def send_goal(self, position, tangent) -> str:
        """Publish a goal stamped with the wall clock (its id); return the id."""
        msg = goal_to_msg(position, tangent, time.time_ns())
        self.goal_pub.publish(msg)
        return goal_id_from_msg(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
