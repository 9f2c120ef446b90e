"""Topic names and the world frame of SPEC §4.

The constants are the names as they resolve in the default namespace ``/`` (the SPEC table,
and the names in a bag recorded there). Nodes do not use them as they are: they give
:func:`relative` names, which ROS resolves in the node's namespace, so that
``--ros-args -r __ns:=/robot1`` moves a whole suite to ``/robot1/joint_states``,
``/robot1/snake_head/goal``, ... and two robots share one graph; in ``/`` that is the constant
again. The names of :data:`GLOBAL` stay absolute everywhere, by ROS convention. Code that
compares names with a graph's or a bag's takes them through :func:`in_namespace`. Remapping
(``-r joint_states:=/other``) is how one name is moved; the nodes have no topic parameters.
"""

from __future__ import annotations

import re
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
FOLLOW_JOINT_TRAJECTORY: Final[str] = "/follow_joint_trajectory"
"""The ``control_msgs/FollowJointTrajectory`` action (an action, not a topic: not in :data:`TYPE_BY_TOPIC`):
the sim serves it, the planner's client uses it with ``execution = action``."""

GLOBAL: Final[frozenset[str]] = frozenset({CLOCK, TF, "/tf_static", DIAGNOSTICS, "/rosout", "/parameter_events"})
"""Names that stay absolute in every namespace, as ROS has them: one clock and one TF tree for the
graph (two sims in one domain each publish /clock: give each suite its own with
``-r /clock:=clock``), the diagnostics a single aggregator reads, and rcl's own log and
parameter-event topics."""

_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"  # a ROS name token: no leading digit
_NAMESPACE = re.compile(rf"(/{_TOKEN})+")


def relative(name: str) -> str:
    """The name a node gives for contract topic ``name``: without its leading ``/``, so that it
    resolves in the node's namespace (``relative(JOINT_STATES)`` = ``joint_states``); a name of
    :data:`GLOBAL` (or one already relative) as it is."""
    return name if name in GLOBAL or not name.startswith("/") else name[1:]


def namespace(value: str | None) -> str:
    """``value`` as a fully qualified ROS namespace: ``""``/None/``"/"`` -> ``"/"``, ``robot1`` or
    ``/robot1/`` -> ``/robot1``.

    Raises:
        ValueError: not a namespace (a token that starts with a digit or holds other than
            letters, digits and ``_``; an empty token inside), with the value.
    """
    text = (value or "").strip()
    if text in ("", "/"):
        return "/"
    ns = "/" + text.strip("/")
    if not _NAMESPACE.fullmatch(ns):
        raise ValueError(f"not a ROS namespace: {value!r} (tokens of letters, digits and _, "
                         "none starting with a digit, e.g. /robot1)")
    return ns


def in_namespace(name: str, ns: str | None) -> str:
    """The absolute name contract topic ``name`` has for nodes in namespace ``ns``:
    ``in_namespace(JOINT_STATES, "/robot1")`` = ``/robot1/joint_states``; a :data:`GLOBAL` name
    as it is; ``name`` itself in ``/``. ValueError for a bad ``ns`` (:func:`namespace`)."""
    ns = namespace(ns)
    rel = relative(name)
    if rel.startswith("/"):
        return rel
    return f"/{rel}" if ns == "/" else f"{ns}/{rel}"


def namespace_args(ns: str | None) -> list[str]:
    """The ROS arguments that start a node in ``ns`` (to follow a ``--ros-args``): none for
    ``/``, else ``-r __ns:=<ns>``."""
    ns = namespace(ns)
    return [] if ns == "/" else ["-r", f"__ns:={ns}"]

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
"""Message class of every contract topic (SPEC §4, names in ``/``), e.g. for a recorder."""
