"""The planner node's parameters, declared once (:mod:`~snake_head_planner.model.param_spec`; no rclpy).

The node declares every entry of :data:`PARAMETERS` with its descriptor and reads the values
into a :class:`~snake_head_planner.motion.trajectory.TrajectoryConfig` (whose defaults are these);
``config/planner.yaml`` is :func:`parameter_file` (``snake-head parameters planner_node``).
Settings that have a home elsewhere in the core (the head tolerances, the modified method's
E_t and window, the joint-space budget, the obstacle cap) are declared with that value.
"""

from __future__ import annotations

from pathlib import Path

from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge.acceptance import DEFAULT_MAX_OBSTACLES, MAX_OBSTACLES_LIMIT
from snake_head_planner.model.config import ros_parameters
from snake_head_planner.model.param_spec import FRAME_PREFIX, ParamSpec, check_values, defaults, params_yaml, section
from snake_head_planner.model.tolerances import (
    HEAD_ANGLE_TOLERANCE,
    HEAD_TOLERANCE,
    TRACKING_ALLOWANCE,
    ZMP_DYNAMIC_FACTOR,
)
from snake_head_planner.motion.joint_space import DEFAULT_PLANNING_TIME, DEFAULT_PLANNING_WORK

NODE_NAME = "planner_node"
TOPIC, ACTION = "topic", "action"  # the values of the execution parameter
FILE_NAME = "planner.yaml"

_HEADER = """\
Parameters of the planner node (ros2 run snake_head_planner planner_node --ros-args
--params-file config/planner.yaml); every value can be overridden with -p name:=value.
Read-only parameters are fixed at start-up; the ranges are enforced by rclpy. use_sim_time
(rclpy's own) stamps and splices on the sim's /clock: -p use_sim_time:=true.
Generated from snake_head_planner/motion/planner_params.py: ./dev run snake-head parameters planner_node
"""

PARAMETERS: tuple[ParamSpec, ...] = (
    *section(
        "robot and backbone (read-only)",
        ParamSpec("robot_file", "", 'path of the robot description; "" = config/robot.yaml'),
        FRAME_PREFIX,
        ParamSpec("method", "auto", "discretization: auto | curvature_torsion | modified"),
        ParamSpec("energy_threshold", ModifiedOptions.energy_threshold,
                  'E_t: local energy above which "modified" is used (Eq. 23)', "1/m", 0.0, 1e9),
        ParamSpec("window", ModifiedOptions.window,
                  "m0, fitted together by the modified method (the upper part has 9)", "links", 1, 9),
        ParamSpec("k", 0.0, "predefined |P4 - P3| picking the arc-length root; 0 = a quarter of the upper part",
                  "m", 0.0, 2.0),
    ),
    *section(
        "trajectory",
        ParamSpec("joint_velocity_limit", 1.0, "every joint (the robot's hardware limit is robot.yaml's)",
                  "rad/s", 1e-3, 20.0, False),
        ParamSpec("joint_acceleration_limit", 2.0, "every joint", "rad/s^2", 1e-3, 500.0, False),
        ParamSpec("keyframe_spacing", 0.1, "head-tip path between planned keyframes", "m", 1e-3, 2.0, False),
        ParamSpec("keyframe_angle", 0.35, "head-tangent turn between planned keyframes", "rad", 1e-3, 3.2, False),
        ParamSpec("check_dt", 0.02, "dense sampling for the limit, ZMP and collision checks", "s", 1e-3, 0.5, False),
        ParamSpec("output_dt", 0.05, "spacing of the published trajectory points", "s", 1e-3, 1.0, False),
        ParamSpec("zmp_margin", 0.005, "smallest planned ZMP (and keyframe CoM) distance inside the support polygon",
                  "m", 0.0, 0.5, False),
        ParamSpec("zmp_dynamic_factor", ZMP_DYNAMIC_FACTOR, "the planned ZMP's swing away from the CoM is scaled by "
                  "this before zmp_margin is tested (the executed ZMP swings farther: joint lag, a base that gives); "
                  "1 = the rigid model of Eqs. 29-42", "1", 1.0, 10.0, False),
        ParamSpec("max_slowdown", 8.0, "largest time stretch the ZMP may ask before a goal is refused", "1",
                  1.0, 100.0, False),
        ParamSpec("replan_lead", 0.3, "a goal while moving splices onto the running trajectory this far ahead "
                  "(and a standing start begins this far ahead)", "s", 0.0, 5.0, False),
    ),
    *section(
        "reaching the goal",
        ParamSpec("head_tolerance", HEAD_TOLERANCE, "the head tip must end this close to the goal, else "
                  "head_unreachable", "m", 1e-6, 0.1),
        ParamSpec("head_angle_tolerance", HEAD_ANGLE_TOLERANCE, "the head link this close to the goal tangent, "
                  "else head_unreachable", "rad", 1e-5, 0.5),
        ParamSpec("joint_space", True, "when the head path is refused (unstable, ground, collisions): plan in joint "
                  "space (OMPL)", read_only=False),
        ParamSpec("planning_work", DEFAULT_PLANNING_WORK, "budget of the joint-space planner (lifts, OMPL "
                  "RRTConnect over joints 8-16, set-down): the same goal and seed give the same path on an idle "
                  "and a busy machine; used up -> no_path", "state checks", 1, 100_000_000, False),
        ParamSpec("planning_time", DEFAULT_PLANNING_TIME, "wall-clock safety cap of the joint-space planner (an "
                  "overloaded machine; its budget is planning_work)", "s", 0.01, 60.0, False),
        ParamSpec("seed", 1, "random seed of the joint-space planner: the same goal gives the same path",
                  "", 0, 2_147_483_647, False),
    ),
    *section(
        "robot state and goal streams",
        ParamSpec("max_state_age", 0.5, "steady clock, oldest joint state a goal may be planned from; none that "
                  "fresh -> the goal is refused (no_state)", "s", 1e-3, 60.0, False),
        ParamSpec("correction_tolerance", 0.003, "a motion that ends (settled 0.3 s) with the head farther than "
                  "this from its goal (measured joints at the measured base pose) is re-aimed once; 0 = never",
                  "m", 0.0, 0.1, False),
        ParamSpec("min_goal_hold", 0.5, "steady clock, a goal that became motion runs this long before the next "
                  "(newest) goal is planned; goals waiting meanwhile are superseded", "s", 0.0, 60.0, False),
    ),
    *section(
        "execution",
        ParamSpec("execution", TOPIC, f"how trajectories reach the robot: {TOPIC} (the joint_trajectory topic, "
                  f"answers on sim_status) | {ACTION} (a control_msgs/FollowJointTrajectory goal to the "
                  "follow_joint_trajectory action server, answers from the action; ~/cancel cancels it)"),
        ParamSpec("action_timeout", 5.0, "execution = action: a trajectory waits this long for the action server "
                  "(and for its answer to the goal) before its goal is refused no_executor", "s", 0.1, 60.0, False),
    ),
    *section(
        "obstacles",
        ParamSpec("avoidance", True, "plan around sphere obstacles and refuse motions that touch them",
                  read_only=False),
        ParamSpec("obstacle_clearance", 0.0, "smallest accepted d_min (link envelope to sphere surface)", "m",
                  0.0, 1.0, False),
        # the sim's d_min fell 1.2-1.5 mm below the plan's in the demo (the joints lag their
        # reference by up to ~0.5 deg under the raised part): the planner keeps that much more
        ParamSpec("tracking_allowance", TRACKING_ALLOWANCE, "added to obstacle_clearance for the tracking error: "
                  "accepted plans keep d_min above their sum", "m", 0.0, 0.1, False),
        ParamSpec("max_obstacles", DEFAULT_MAX_OBSTACLES, "most an obstacle set may hold (a larger set is refused)",
                  "spheres", 0, MAX_OBSTACLES_LIMIT, False),
    ),
)


def parameter_file() -> str:
    """The text of ``config/planner.yaml``."""
    return params_yaml(NODE_NAME, PARAMETERS, _HEADER)


def load_defaults(path: str | Path | None = None) -> dict:
    """The declared defaults; with ``path``, the values of that parameter file checked against
    the declaration (one-line ValueError naming the file and the parameter otherwise)."""
    if path is None:
        return defaults(PARAMETERS)
    values = ros_parameters(path, NODE_NAME, "planner parameter file")
    return check_values(PARAMETERS, values, f"planner parameter file {path}")
