"""Default topic names and the world frame of SPEC §4.

Names are defaults: every node takes its topic names as parameters, so code that
listens to a remapped graph must look topics up by role, not by these strings.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PolygonStamped, PoseStamped
from nav_msgs.msg import Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

WORLD_FRAME: Final[str] = "world"
"""The world frame of SPEC §2: z up, base centre line in the plane z = 0."""

GOAL: Final[str] = "/snake_head/goal"
JOINT_TRAJECTORY: Final[str] = "/snake_head/joint_trajectory"
PLAN_STATUS: Final[str] = "/snake_head/plan_status"
BACKBONE: Final[str] = "/snake_head/backbone"
PLAN_MARKERS: Final[str] = "/snake_head/plan_markers"
JOINT_STATES: Final[str] = "/joint_states"
STABILITY: Final[str] = "/snake_head/stability"
ZMP: Final[str] = "/snake_head/zmp"
SUPPORT_POLYGON: Final[str] = "/snake_head/support_polygon"
MIN_OBSTACLE_DISTANCE: Final[str] = "/snake_head/min_obstacle_distance"
OBSTACLES: Final[str] = "/snake_head/obstacles"
ROBOT_MARKERS: Final[str] = "/snake_head/robot_markers"
"""The sim's link boxes (and ZMP, support polygon) for viewers without TF."""
BASE_POSE: Final[str] = "/snake_head/base_pose"
"""The measured pose of link_1's frame in ``world`` (the sim's ground truth; a real robot's localisation):
the planner aims goals from where the base is (the base slips ~1 deg over the demo)."""
SIM_STATUS: Final[str] = "/snake_head/sim_status"
"""The executor's answers about each trajectory (:mod:`~snake_head_msgs_py.execution_event`) and its watchdog trips."""
TF: Final[str] = "/tf"
"""The link frames (:mod:`.tf`), tf2's topic."""
ROBOT_DESCRIPTION: Final[str] = "/robot_description"
"""The URDF (``std_msgs/String``, latched), robot_state_publisher's topic."""
DIAGNOSTICS: Final[str] = "/diagnostics"
"""The nodes' health (:mod:`.diagnostics`): absolute, as diagnostic_updater publishes it."""
CLOCK: Final[str] = "/clock"

TYPE_BY_TOPIC: Final[Mapping[str, type]] = MappingProxyType(
    {
        GOAL: PoseStamped,
        JOINT_TRAJECTORY: JointTrajectory,
        PLAN_STATUS: DiagnosticStatus,
        BACKBONE: Path,
        PLAN_MARKERS: MarkerArray,
        JOINT_STATES: JointState,
        STABILITY: Float64MultiArray,
        ZMP: PointStamped,
        SUPPORT_POLYGON: PolygonStamped,
        MIN_OBSTACLE_DISTANCE: Float64,
        OBSTACLES: MarkerArray,
        ROBOT_MARKERS: MarkerArray,
        BASE_POSE: PoseStamped,
        SIM_STATUS: DiagnosticStatus,
        TF: TFMessage,
        ROBOT_DESCRIPTION: String,
        DIAGNOSTICS: DiagnosticArray,
        CLOCK: Clock,
    }
)
"""Message class of every default topic (SPEC §4), e.g. for a recorder."""
