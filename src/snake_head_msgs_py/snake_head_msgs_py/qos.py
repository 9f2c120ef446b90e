"""QoS profiles of SPEC §4 as named constants.

* Command and stream topics (goal, joint trajectory, joint states, stability, ZMP,
  support polygon, min obstacle distance, robot markers): reliable, volatile, keep last 10.
* Latched topics (backbone, plan markers, obstacles): reliable, transient local, keep
  last 1. A late subscriber receives only the last message, so every message on these
  topics should carry the whole state (for obstacles: ``spheres_to_marker_array(...,
  replace_all=True)``), not an increment.
* Goal: reliable, volatile, keep last :data:`GOAL_DEPTH` (1,000): a reliable keep-last
  writer or reader drops the oldest sample once its history is full, so a burst of goals
  reaches the planner only through histories as deep as the burst.
* Plan status: reliable, transient local, keep last :data:`PLAN_STATUS_DEPTH` (1,000).
  Every goal gets its statuses (planned or refused, superseded, then what the robot did:
  accepted, executed, aborted), a burst of goals a burst of statuses; readers pick their
  goal's statuses by ``hardware_id``. Sim status (the executor's answer about each
  trajectory): the same profile.
* Clock: ``rclcpp::ClockQoS`` (best effort, volatile, keep last 1), which is what
  rclpy's ``TimeSource`` subscribes with. rclpy has no ``qos_profile_clock`` constant.

Publishers and subscribers must use the same profile: a transient-local subscription
does not match a volatile publisher.

``QoSProfile`` objects are mutable; every constant below is its own instance, so
changing one (please don't) does not change the others.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final, Mapping

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import topics

STREAM_DEPTH: Final[int] = 10
LATCHED_DEPTH: Final[int] = 1
PLAN_STATUS_DEPTH: Final[int] = 1000
GOAL_DEPTH: Final[int] = 1000
# s a process gives discovery before it concludes a peer is not there (a node of its name, a
# subscriber of a replayed topic): between new processes a peer is listed after 0.1-3 s here,
# later on two busy cores (a sim behind real time beside the test suite's other worker was once
# not listed after 3 s)
DISCOVERY_S: Final[float] = 5.0


def reliable_qos(depth: int = STREAM_DEPTH) -> QoSProfile:
    """Return a new reliable, volatile, keep-last profile of the given depth."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def latched_qos(depth: int = LATCHED_DEPTH) -> QoSProfile:
    """Return a new reliable, transient-local, keep-last profile of the given depth."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def clock_qos() -> QoSProfile:
    """Return a new ``rclcpp::ClockQoS`` profile: best effort, volatile, keep last 1."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )


GOAL_QOS: Final[QoSProfile] = reliable_qos(GOAL_DEPTH)
JOINT_TRAJECTORY_QOS: Final[QoSProfile] = reliable_qos()
PLAN_STATUS_QOS: Final[QoSProfile] = latched_qos(PLAN_STATUS_DEPTH)
BACKBONE_QOS: Final[QoSProfile] = latched_qos()
PLAN_MARKERS_QOS: Final[QoSProfile] = latched_qos()
JOINT_STATES_QOS: Final[QoSProfile] = reliable_qos()
STABILITY_QOS: Final[QoSProfile] = reliable_qos()
ZMP_QOS: Final[QoSProfile] = reliable_qos()
SUPPORT_POLYGON_QOS: Final[QoSProfile] = reliable_qos()
MIN_OBSTACLE_DISTANCE_QOS: Final[QoSProfile] = reliable_qos()
OBSTACLES_QOS: Final[QoSProfile] = latched_qos()
# a stream for viewers: reliable keep-last 10 like the other sim outputs (RViz and Foxglove match it)
ROBOT_MARKERS_QOS: Final[QoSProfile] = reliable_qos()
BASE_POSE_QOS: Final[QoSProfile] = reliable_qos()
SIM_STATUS_QOS: Final[QoSProfile] = latched_qos(PLAN_STATUS_DEPTH)
TF_QOS: Final[QoSProfile] = reliable_qos(100)  # tf2's DynamicBroadcasterQoS
ROBOT_DESCRIPTION_QOS: Final[QoSProfile] = latched_qos(1)  # robot_state_publisher's
DIAGNOSTICS_QOS: Final[QoSProfile] = reliable_qos()
CLOCK_QOS: Final[QoSProfile] = clock_qos()

QOS_BY_TOPIC: Final[Mapping[str, QoSProfile]] = MappingProxyType(
    {
        topics.GOAL: GOAL_QOS,
        topics.JOINT_TRAJECTORY: JOINT_TRAJECTORY_QOS,
        topics.PLAN_STATUS: PLAN_STATUS_QOS,
        topics.BACKBONE: BACKBONE_QOS,
        topics.PLAN_MARKERS: PLAN_MARKERS_QOS,
        topics.JOINT_STATES: JOINT_STATES_QOS,
        topics.STABILITY: STABILITY_QOS,
        topics.ZMP: ZMP_QOS,
        topics.SUPPORT_POLYGON: SUPPORT_POLYGON_QOS,
        topics.MIN_OBSTACLE_DISTANCE: MIN_OBSTACLE_DISTANCE_QOS,
        topics.OBSTACLES: OBSTACLES_QOS,
        topics.ROBOT_MARKERS: ROBOT_MARKERS_QOS,
        topics.BASE_POSE: BASE_POSE_QOS,
        topics.SIM_STATUS: SIM_STATUS_QOS,
        topics.TF: TF_QOS,
        topics.ROBOT_DESCRIPTION: ROBOT_DESCRIPTION_QOS,
        topics.DIAGNOSTICS: DIAGNOSTICS_QOS,
        topics.CLOCK: CLOCK_QOS,
    }
)
"""QoS profile of every contract topic (SPEC §4), by its name in ``/``."""
