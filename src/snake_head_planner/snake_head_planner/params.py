"""Parameters of the planner node: descriptions, units and bounds; defaults from
``config/planner.yaml``.

No rclpy here (like ``snake_head_sim.params``): the node declares every entry of
:data:`PARAMETERS` with its descriptor and reads the values into a
:class:`~snake_head_planner.trajectory.TrajectoryConfig`.
"""

from __future__ import annotations

from pathlib import Path

from .config import ParamSpec, config_dir, ros_parameters

NODE_NAME = "planner_node"
TOPICS = ("goal", "joint_states", "base_pose", "obstacles", "sim_status", "trajectory", "plan_status", "backbone",
          "plan_markers")
PARAMETERS = (  # descriptions with units and bounds; defaults: config/planner.yaml
    ParamSpec("robot_file", "robot description file; empty = config/robot.yaml"),
    ParamSpec("method", "discretization: auto, curvature_torsion or modified"),
    ParamSpec("energy_threshold", "E_t of the modified method, 1/m (Eq. 23)", 0.0, 1e9),
    ParamSpec("window", "m0, links fitted together by the modified method (the upper part has 9)", 1, 9),
    ParamSpec("k", "predefined |P4 - P3|, m; 0 = a quarter of the upper part", 0.0, 2.0),
    ParamSpec("joint_velocity_limit", "rad/s, every joint", 1e-3, 20.0, False),
    ParamSpec("joint_acceleration_limit", "rad/s^2, every joint", 1e-3, 500.0, False),
    ParamSpec("keyframe_spacing", "m of head-tip path between keyframes", 1e-3, 2.0, False),
    ParamSpec("keyframe_angle", "rad of head-tangent turn between keyframes", 1e-3, 3.2, False),
    ParamSpec("check_dt", "s, dense sampling of the trajectory checks", 1e-3, 0.5, False),
    ParamSpec("output_dt", "s, spacing of the published points", 1e-3, 1.0, False),
    ParamSpec("zmp_margin", "m, smallest planned ZMP margin inside the support polygon", -0.5, 0.5, False),
    ParamSpec("max_slowdown", "largest time stretch the ZMP may ask for", 1.0, 100.0, False),
    ParamSpec("replan_lead", "s, how far ahead a new goal splices onto the running trajectory", 0.0, 5.0, False),
    ParamSpec("avoidance", "plan around obstacles and refuse motions that touch them", read_only=False),
    ParamSpec("obstacle_clearance", "m, smallest accepted link-to-sphere d_min", -1.0, 1.0, False),
    ParamSpec("joint_space", "plan in joint space (OMPL) when the head path is refused", read_only=False),
    ParamSpec("planning_time", "s, wall-clock safety cap of the joint-space planner (its budget is planning_work)",
              0.01, 60.0, False),
    ParamSpec("planning_work", "state checks the joint-space planner may use (lifts, OMPL, set-down): the same "
              "goal and seed plan the same on any load", 1, 100_000_000, False),
    ParamSpec("seed", "random seed of the joint-space planner (repeatable plans)", 0, 2_147_483_647, False),
    ParamSpec("head_tolerance", "m, largest head-tip miss of the goal before it is head_unreachable", 1e-6, 0.1),
    ParamSpec("head_angle_tolerance", "rad, largest head-link angle to the goal tangent before head_unreachable",
              1e-5, 0.5),
    ParamSpec("max_obstacles", "most spheres an obstacle set may hold; a larger set is refused", 0, 100000, False),
    ParamSpec("max_state_age", "s (steady clock), oldest joint state a goal may be planned from", 1e-3, 60.0, False),
    ParamSpec("correction_tolerance", "m, a motion ending with the head farther from its goal is re-aimed once "
              "(measured joints and base pose); 0 = never", 0.0, 0.1, False),
    ParamSpec("min_goal_hold", "s (steady clock), shortest time a committed goal runs before the next plan",
              0.0, 60.0, False),
    *(ParamSpec(f"{t}_topic", f"{t.replace('_', ' ')} topic name") for t in TOPICS),
)


def load_defaults(path: str | Path | None = None) -> dict:
    """Parameter values of ``config/planner.yaml`` (or ``path``): ValueError naming the file
    when it is malformed or lacks a parameter."""
    path = config_dir() / "planner.yaml" if path is None else path
    values = ros_parameters(path, NODE_NAME, "planner parameter file")
    missing = [spec.name for spec in PARAMETERS if spec.name not in values]
    if missing:
        raise ValueError(f"planner parameter file {path}: missing {missing}")
    return values
