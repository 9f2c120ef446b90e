"""snake_head interface contract: topic names, QoS profiles and typed message codecs.

Pure conversion functions between numpy/dataclass values and standard ROS 2 messages
(no node, no ``rclpy.init``). Modules: :mod:`.topics`, :mod:`.qos`, :mod:`.stamps`,
:mod:`.goal`, :mod:`.obstacles`, :mod:`~snake_head_msgs_py.stability_report`, :mod:`.plan_status`,
:mod:`~snake_head_msgs_py.joint_trajectory`, :mod:`.joint_state`, :mod:`.geometry`, :mod:`.plan_markers`,
:mod:`.parameters` (node parameter descriptors), :mod:`.robot_markers` (link boxes for
viewers without TF).

Importing it makes sure ``AMENT_PREFIX_PATH`` names the installed packages
(:func:`.ament_prefix.default_ament_prefix_path`), for this process and the ones it starts.
"""

from snake_head_msgs_py.joint_trajectory import (
    JointTrajectoryData,
    joint_trajectory_from_cdr,
    joint_trajectory_from_msg,
    joint_trajectory_to_msg,
)
from snake_head_msgs_py.stability_report import STABILITY_LABELS, StabilityReport, stability_from_msg, stability_to_msg

from . import qos, topics
from .ament_prefix import default_ament_prefix_path
from .geometry import (
    base_pose_from_msg,
    base_pose_to_msg,
    path_from_msg,
    path_to_msg,
    point_from_msg,
    point_stamped,
    polygon_from_msg,
    polygon_stamped,
)
from .goal import goal_from_msg, goal_id_from_msg, goal_to_msg
from .joint_state import joint_state_from_msg, joint_state_to_msg
from .obstacles import (
    Sphere,
    apply_obstacle_markers,
    delete_sphere_marker,
    marker_array_delete_all,
    spheres_from_marker_array,
    spheres_to_marker_array,
)
from .parameters import declare_parameters, parameter_descriptor
from .plan_markers import plan_markers_from_msg, plan_markers_to_msg
from .plan_status import PlanStatus, plan_status_from_msg, plan_status_to_msg
from .robot_markers import RobotMarkers, robot_markers_from_msg, robot_markers_to_msg
from .stamps import clock_msg, duration_from_ns, ns_from_duration, ns_from_time, time_from_ns
from .topics import WORLD_FRAME

default_ament_prefix_path()

__all__ = [
    "JointTrajectoryData",
    "PlanStatus",
    "RobotMarkers",
    "STABILITY_LABELS",
    "Sphere",
    "StabilityReport",
    "WORLD_FRAME",
    "apply_obstacle_markers",
    "base_pose_from_msg",
    "base_pose_to_msg",
    "clock_msg",
    "declare_parameters",
    "delete_sphere_marker",
    "duration_from_ns",
    "goal_from_msg",
    "goal_id_from_msg",
    "goal_to_msg",
    "joint_state_from_msg",
    "joint_state_to_msg",
    "joint_trajectory_from_cdr",
    "joint_trajectory_from_msg",
    "joint_trajectory_to_msg",
    "marker_array_delete_all",
    "ns_from_duration",
    "ns_from_time",
    "path_from_msg",
    "parameter_descriptor",
    "path_to_msg",
    "plan_markers_from_msg",
    "plan_markers_to_msg",
    "plan_status_from_msg",
    "plan_status_to_msg",
    "point_from_msg",
    "point_stamped",
    "polygon_from_msg",
    "polygon_stamped",
    "qos",
    "robot_markers_from_msg",
    "robot_markers_to_msg",
    "spheres_from_marker_array",
    "spheres_to_marker_array",
    "stability_from_msg",
    "stability_to_msg",
    "time_from_ns",
    "topics",
]
