"""The sim node's parameters, declared once (:mod:`snake_head_planner.model.param_spec`; no rclpy).

:data:`PARAMETERS` declares every parameter (the node declares each with its descriptor through
:func:`snake_head_msgs_py.parameters.declare_parameters`), ``config/sim.yaml`` is
:func:`parameter_file` (``snake-head parameters sim_node``), :func:`load_defaults` gives the
declared values (or a parameter file's, checked), and :func:`node_config` turns a complete set of
values into the frozen :class:`NodeConfig` the node and the bench use.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from snake_head_planner.judge.acceptance import DEFAULT_MAX_OBSTACLES, MAX_OBSTACLES_LIMIT
from snake_head_planner.model.config import ros_parameters
from snake_head_planner.model.frames import frame_prefix
from snake_head_planner.model.param_spec import FRAME_PREFIX, ParamSpec, check_values, defaults, params_yaml, section
from snake_head_planner.model.tolerances import CONTACT_HEIGHT
from snake_head_sim.core.physics import WorldParams
from snake_head_sim.core.sim_config import SimParams

NODE_NAME = "sim_node"
MAX_TRAJECTORY_POINTS = 12_000  # points: 10 min at the planner's 20 Hz
FILE_NAME = "sim.yaml"

_HEADER = """\
Parameters of the pybullet simulation node (ros2 run snake_head_sim sim_node --ros-args
--params-file config/sim.yaml); every value can be overridden with -p name:=value.
Read-only parameters are fixed at start-up; the ranges are enforced by rclpy. The robot itself
(lengths, masses, limits) comes from robot.yaml only.
Generated from snake_head_sim/node/sim_params.py: ./dev run snake-head parameters sim_node
"""

PARAMETERS: tuple[ParamSpec, ...] = (
    *section(
        "world (read-only)",
        ParamSpec("robot_file", "", 'path of the robot description; "" = config/robot.yaml'),
        ParamSpec("gui", False, "open pybullet's GUI instead of DIRECT"),
        ParamSpec("time_step", 0.001, "fixed physics step (1 kHz)", "s", 1e-4, 0.01),
        ParamSpec("real_time_factor", 1.0, "sim seconds per wall-clock second; 0 = as fast as possible", "1",
                  0.0, 100.0, False),
        ParamSpec("gravity", 9.81, "gravitational acceleration along -z", "m/s^2", 0.0, 20.0),
        ParamSpec("solver_iterations", 50, "pybullet constraint-solver iterations per step", "", 1, 1000),
        ParamSpec("initial_joint_positions", (), "joint_1..joint_16 at start; [] = the rest configuration", "rad",
                  type="double_array"),
        # 1,000 steps take ~0.3 s to simulate: more in one turn would hold every callback that long
        ParamSpec("max_steps_per_tick", 100, "simulated per executor turn at most (keeps callbacks flowing)",
                  "steps", 1, 1000),
    ),
    *section(
        "joint control (read-only)",
        # 12 Hz let the base yaw joints give 0.8 deg to the raised part's reaction and a link brush
        # a sphere in the demo; 20 Hz: 0.46 deg, d_min > 0
        ParamSpec("pd_frequency", 20.0, "natural frequency of the joint-space PD loop", "Hz", 0.1, 100.0),
        ParamSpec("pd_damping_ratio", 1.0, "damping ratio of the PD loop", "1", 0.0, 10.0),
        ParamSpec("pd_min_stiffness", 30.0, "diagonal floor of the PD stiffness matrix", "N m/rad", 0.0, 1000.0),
        # the integral action stays within 30 % of the effort limit (control.INTEGRAL_SHARE)
        ParamSpec("pd_integral_time", 0.5, "integral action tau_I += Kp e dt / T_i: removes the static error the "
                  "gravity model leaves; 0 = a pure PD", "s", 0.0, 1000.0),
        ParamSpec("gravity_compensation", True, "add the gravity torques of the model and its ground-support model"),
        # the planner's contact height: one contact model for the planner and the sim
        ParamSpec("contact_band", CONTACT_HEIGHT, "a box corner below this height above the ground supports", "m",
                  1e-5, 0.05),
        ParamSpec("model_period", 10, "between updates of the PD gains and gravity torques", "steps",
                  1, 1000),
    ),
    *section(
        "outputs (read-only)",
        ParamSpec("joint_state_rate", 100.0, "rate of /joint_states (position, velocity, effort)", "Hz",
                  0.1, 1000.0),
        ParamSpec("clock_rate", 100.0, "rate of /clock (at most one message per physics step)", "Hz", 0.1, 1000.0),
        ParamSpec("stability_rate", 25.0, "rate of the stability, ZMP and support polygon messages", "Hz",
                  0.1, 1000.0),
        # a 2-step snapshot caught the contact solver's 1-4 ms ringing, a ZMP 20-30 mm off for one
        # step, at random (bench/sim_zmp.py): the whole period's mean counts every step
        ParamSpec("stability_window", 0, "over which one ZMP / centre-of-pressure sample is taken; 0 = the "
                  "whole period between samples", "steps", 0, 1000),
        ParamSpec("obstacle_distance_rate", 25.0, "rate of the min obstacle distance (only with obstacles)", "Hz",
                  0.1, 1000.0),
        ParamSpec("robot_markers_rate", 30.0, "wall-clock rate of the robot link-box markers for viewers; 0 = none",
                  "Hz", 0.0, 30.0),
        ParamSpec("frame_id", "world", "frame of the ZMP and polygon messages"),
        FRAME_PREFIX,
        ParamSpec("max_obstacles", DEFAULT_MAX_OBSTACLES, "most an obstacle set may hold (a larger set is refused)",
                  "spheres", 0, MAX_OBSTACLES_LIMIT),
        # 10 min at the planner's 20 Hz output (planner.yaml output_dt); counted on the serialized
        # message, so that a larger one is refused before any decoding (20,000 take ~0.1 s to judge)
        ParamSpec("max_trajectory_points", MAX_TRAJECTORY_POINTS, "most points a joint trajectory may hold (a "
                  "longer one is refused before it is decoded)", "points", 1, 20000),
    ),
)


@dataclass(frozen=True)
class NodeConfig:
    """Everything the node needs, converted: periods in physics steps."""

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
    frame_prefix: str  # of the link frames on /tf (msgs_py.tf.frame_prefix)
    max_trajectory_points: int


def parameter_file() -> str:
    """The text of ``config/sim.yaml``."""
    return params_yaml(NODE_NAME, PARAMETERS, _HEADER)


def load_defaults(path: str | Path | None = None) -> dict[str, object]:
    """The declared defaults; with ``path``, the values of that parameter file
    (``sim_node: ros__parameters``) checked against the declaration.

    Raises:
        ValueError: for a file that is not such a mapping, lacks or adds a parameter, or holds
            one of the wrong type or out of its range (one line naming the file and the parameter).
    """
    if path is None:
        return defaults(PARAMETERS)
    values = ros_parameters(path, NODE_NAME, "sim parameter file")
    return check_values(PARAMETERS, values, f"sim parameter file {path}")


def _every(values: Mapping[str, object], key: str, time_step: float) -> int:
    """A rate in Hz as a whole number of physics steps (>= 1); a rate above the physics step's
    is refused (it would be one message a step: not what was asked)."""
    rate = float(values[key])  # type: ignore[arg-type]
    if not rate > 0.0 or not math.isfinite(rate):
        raise ValueError(f"{key} must be a positive rate in Hz, got {rate!r}")
    if rate * time_step > 1.0 + 1e-9:
        raise ValueError(f"{key} = {rate:g} Hz exceeds the physics rate {1.0 / time_step:g} Hz "
                         f"(time_step = {time_step:g} s): at most one message a step")
    return max(1, round(1.0 / (rate * time_step)))


def node_config(values: Mapping[str, object]) -> NodeConfig:
    """Convert a complete parameter set (as from :func:`load_defaults`) to :class:`NodeConfig`."""
    dt = float(values["time_step"])  # type: ignore[arg-type]
    world = WorldParams(
        time_step=dt,
        gravity=float(values["gravity"]),  # type: ignore[arg-type]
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
        frame_prefix=frame_prefix(str(values["frame_prefix"])),
        max_trajectory_points=int(values["max_trajectory_points"]),  # type: ignore[arg-type]
    )
