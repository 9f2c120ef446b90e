"""Parameters of the sim node: their descriptions and bounds, defaults from ``config/sim.yaml``.

No rclpy here: :data:`PARAMETERS` describes every parameter (the node turns each into a
``ParameterDescriptor`` with :func:`snake_head_msgs_py.parameters.parameter_descriptor`), :func:`load_defaults` reads the values of ``config/sim.yaml``, and
:func:`node_config` turns a complete set of values into the frozen :class:`NodeConfig` the node
and the bench use.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path


from snake_head_planner.config import ParamSpec, config_dir, ros_parameters

from .physics import WorldParams
from .sim_config import SimParams

NODE_NAME = "sim_node"


PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("robot_file", 'path of the robot description; "" = config/robot.yaml'),
    ParamSpec("gui", "open pybullet's GUI instead of DIRECT"),
    ParamSpec("time_step", "s, fixed physics step", 1e-4, 0.01),
    ParamSpec("real_time_factor", "sim seconds per wall-clock second; 0 = as fast as possible", 0.0, 100.0, False),
    ParamSpec("gravity", "m/s^2, gravitational acceleration along -z", 0.0, 20.0),
    ParamSpec("lateral_friction", "Coulomb friction coefficient of the links and the ground", 0.0, 5.0),
    ParamSpec("solver_iterations", "pybullet constraint-solver iterations per step", 1, 1000),
    ParamSpec("initial_joint_positions", "rad, joint_1..joint_16 at start; [] = the rest configuration"),
    ParamSpec("max_steps_per_tick", "steps simulated per executor turn at most", 1, 10000),
    ParamSpec("pd_frequency", "Hz, natural frequency of the joint-space PD loop", 0.1, 100.0),
    ParamSpec("pd_damping_ratio", "damping ratio of the joint-space PD loop", 0.0, 10.0),
    ParamSpec("pd_min_stiffness", "N m/rad, diagonal floor of the PD stiffness matrix", 0.0, 1000.0),
    ParamSpec("pd_integral_time", "s, integral time of the loop's integral action; 0 = a pure PD", 0.0, 1000.0),
    ParamSpec("gravity_compensation", "add gravity torques from the model and its ground-support model"),
    ParamSpec("contact_band", "m, a box corner below this height above the ground supports", 1e-5, 0.05),
    ParamSpec("model_period", "physics steps between updates of the PD gains and gravity torques", 1, 1000),
    ParamSpec("joint_state_rate", "Hz, rate of the joint states", 0.1, 10000.0),
    ParamSpec("clock_rate", "Hz, rate of /clock (at most once per physics step)", 0.1, 10000.0),
    ParamSpec("stability_rate", "Hz, rate of the stability, ZMP and support polygon messages", 0.1, 10000.0),
    ParamSpec("stability_window", "physics steps over which one ZMP / centre-of-pressure sample is taken "
              "(0: the whole period between samples)", 0, 1000),
    ParamSpec("obstacle_distance_rate", "Hz, rate of the min obstacle distance (only with obstacles)", 0.1, 10000.0),
    ParamSpec("robot_markers_rate", "Hz, wall-clock rate of the robot link-box markers for viewers; 0 = none",
              0.0, 30.0),
    ParamSpec("frame_id", "frame of the ZMP and polygon messages"),
    ParamSpec("max_obstacles", "most spheres an obstacle set may hold; a larger set is refused", 0, 100000),
    ParamSpec("joint_trajectory_topic", "input: trajectory_msgs/JointTrajectory"),
    ParamSpec("obstacles_topic", "input: visualization_msgs/MarkerArray of SPHERE obstacles"),
    ParamSpec("joint_states_topic", "output: sensor_msgs/JointState"),
    ParamSpec("stability_topic", "output: std_msgs/Float64MultiArray stability report"),
    ParamSpec("zmp_topic", "output: geometry_msgs/PointStamped ZMP"),
    ParamSpec("support_polygon_topic", "output: geometry_msgs/PolygonStamped support polygon (Eq. 25)"),
    ParamSpec("min_obstacle_distance_topic", "output: std_msgs/Float64 min link-envelope to sphere distance"),
    ParamSpec("clock_topic", "output: rosgraph_msgs/Clock"),
    ParamSpec("robot_markers_topic", "output: visualization_msgs/MarkerArray of link boxes, ZMP, support polygon"),
    ParamSpec("base_pose_topic", "output: geometry_msgs/PoseStamped, link_1's frame in world, with each joint state"),
    ParamSpec("sim_status_topic", "output: diagnostic_msgs/DiagnosticStatus of the physics watchdog and rejected trajectories"),
)


@dataclass(frozen=True)
class NodeConfig:
    """Everything the node needs, converted: periods in physics steps, topics by role."""

    robot_file: str
    sim: SimParams
    real_time_factor: float
    initial_joint_positions: tuple[float, ...]
    max_steps_per_tick: int
    joint_state_every: int
    clock_every: int
    obstacle_distance_every: int
    robot_markers_rate: float  # Hz wall clock, 0 = off
    frame_id: str
    topics: Mapping[str, str]


def default_sim_file() -> Path:
    """``config/sim.yaml``."""
    return config_dir() / "sim.yaml"


def load_defaults(path: str | Path | None = None) -> dict[str, object]:
    """The parameter values of ``sim.yaml`` (``sim_node: ros__parameters``).

    Raises:
        ValueError: for a file that is not such a mapping or lacks or adds a parameter.
    """
    path = Path(path) if path is not None else default_sim_file()
    values = ros_parameters(path, NODE_NAME, "sim parameter file")
    names = {p.name for p in PARAMETERS}
    missing, extra = sorted(names - set(values)), sorted(set(values) - names)
    if missing or extra:
        raise ValueError(f"sim parameter file {path}: missing {missing}, unknown {extra}")
    return dict(values)


def _every(values: Mapping[str, object], key: str, time_step: float) -> int:
    """A rate in Hz as a whole number of physics steps (>= 1)."""
    rate = float(values[key])  # type: ignore[arg-type]
    if not rate > 0.0 or not math.isfinite(rate):
        raise ValueError(f"{key} must be a positive rate in Hz, got {rate!r}")
    return max(1, round(1.0 / (rate * time_step)))


def node_config(values: Mapping[str, object]) -> NodeConfig:
    """Convert a complete parameter set (as from :func:`load_defaults`) to :class:`NodeConfig`."""
    dt = float(values["time_step"])  # type: ignore[arg-type]
    world = WorldParams(
        time_step=dt,
        gravity=float(values["gravity"]),  # type: ignore[arg-type]
        lateral_friction=float(values["lateral_friction"]),  # type: ignore[arg-type]
        solver_iterations=int(values["solver_iterations"]),  # type: ignore[arg-type]
        gui=bool(values["gui"]),
    )
    period = _every(values, "stability_rate", dt)
    sim = SimParams(
        world=world,
        pd_frequency=float(values["pd_frequency"]),  # type: ignore[arg-type]
        pd_damping_ratio=float(values["pd_damping_ratio"]),  # type: ignore[arg-type]
        pd_min_stiffness=float(values["pd_min_stiffness"]),  # type: ignore[arg-type]
        gravity_compensation=bool(values["gravity_compensation"]),
        contact_band=float(values["contact_band"]),  # type: ignore[arg-type]
        model_period=int(values["model_period"]),  # type: ignore[arg-type]
        stability_period=period,
        stability_window=int(values["stability_window"]) or period,  # type: ignore[arg-type]
        max_obstacles=int(values["max_obstacles"]),  # type: ignore[arg-type]
        pd_integral_time=float(values["pd_integral_time"]),  # type: ignore[arg-type]
    )
    q0 = tuple(float(v) for v in values["initial_joint_positions"])  # type: ignore[union-attr]
    if not all(math.isfinite(v) for v in q0):
        raise ValueError(f"initial_joint_positions must be finite, got {list(q0)!r}")
    return NodeConfig(
        robot_file=str(values["robot_file"]),
        sim=sim,
        real_time_factor=float(values["real_time_factor"]),  # type: ignore[arg-type]
        initial_joint_positions=q0,
        max_steps_per_tick=int(values["max_steps_per_tick"]),  # type: ignore[arg-type]
        joint_state_every=_every(values, "joint_state_rate", dt),
        clock_every=_every(values, "clock_rate", dt),
        obstacle_distance_every=_every(values, "obstacle_distance_rate", dt),
        robot_markers_rate=float(values["robot_markers_rate"]),  # type: ignore[arg-type]
        frame_id=str(values["frame_id"]),
        topics={p.name[: -len("_topic")]: str(values[p.name]) for p in PARAMETERS if p.name.endswith("_topic")},
    )
