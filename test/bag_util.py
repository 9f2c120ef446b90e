"""Test helpers: write rosbag2 MCAP bags of real messages, and record a short simulated run into one.

Messages are built with rclpy's classes and the snake_head_msgs_py codecs, converted field by
field to ``rosbags`` objects and CDR-serialised by rosbags (rclpy's serialize_message pads
JointState, which rosbags refuses).
"""

from __future__ import annotations

import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Float64

from snake_head_msgs_py import (
    PlanStatus,
    Sphere,
    StabilityReport,
    joint_state_to_msg,
    joint_trajectory_to_msg,
    plan_status_to_msg,
    spheres_to_marker_array,
    stability_to_msg,
    topics,
)

STORE = get_typestore(Stores.ROS2_JAZZY)
NS = 1_000_000_000


def _value(v):
    if hasattr(v, "get_fields_and_field_types"):
        return to_rosbags(v)
    if isinstance(v, array.array):
        return np.array(v)
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, bytes) and len(v) == 1:
        return v[0]
    if isinstance(v, (list, tuple)):
        return [_value(x) for x in v]
    return v


def to_rosbags(msg):
    """The rosbags object equal to the rclpy message ``msg``."""
    name = f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"
    cls = STORE.types[name]
    return cls(**{f: _value(getattr(msg, f)) for f in msg.get_fields_and_field_types()})


class BagWriter:
    """rosbag2 (metadata version 9) + MCAP writer of rclpy messages, log time = the given ns."""

    def __init__(self, path: Path) -> None:
        self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, object] = {}

    def write(self, topic: str, msg, log_ns: int) -> None:
        obj = to_rosbags(msg)
        if topic not in self._conns:
            self._conns[topic] = self._writer.add_connection(topic, obj.__msgtype__, typestore=STORE)
        self._writer.write(self._conns[topic], int(log_ns), STORE.serialize_cdr(obj, obj.__msgtype__))

    def close(self) -> None:
        self._writer.close()


@dataclass
class RecordedRun:
    """What the simulated run recorded, for independent checks: joint-state stamps (ns),
    measured positions, the sim's own reference at each, the sim's min obstacle distances,
    stability reports, spheres and the plan."""

    js_t: list = field(default_factory=list)
    js_q: list = field(default_factory=list)
    ref_q: list = field(default_factory=list)
    dmin: list = field(default_factory=list)
    reports: list = field(default_factory=list)
    spheres: list = field(default_factory=list)
    trajectory_start_ns: int = 0


def record_simulated_run(path: Path, spheres: list[Sphere], *, goal=((-0.1, 0.1, 0.45), (0.0, 1.0, 1.0)),
                         start_s: float = 0.2, tail_s: float = 0.5, topics_out: set[str] | None = None,
                         sim_spheres: bool = True, namespace: str = "/") -> RecordedRun:
    """Plan rest -> ``goal``, track it in the pybullet Simulation and record every output to ``path``.

    The trajectory is accepted at ``start_s`` s sim time (its message logged then, stamped 0),
    the run ends ``tail_s`` after it. ``topics_out`` limits the recorded topics.
    ``sim_spheres`` False keeps the spheres out of the physics (only in the bag). ``namespace``:
    the names as nodes started there publish them (``/robot1/joint_states``, ...).
    """
    from snake_head_planner.model.robot import load_robot
    from snake_head_planner.motion.replan import rest_state
    from snake_head_planner.motion.trajectory import plan_trajectory
    from snake_head_sim.core.simulation import Simulation
    from snake_head_sim.node.sim_params import load_defaults, node_config

    robot = load_robot()
    cfg = node_config(load_defaults())
    result = plan_trajectory(robot, rest_state(robot), goal[0], goal[1])
    assert result.ok, result.reason
    traj = result.trajectory
    out = RecordedRun(spheres=list(spheres))
    wanted = topics_out if topics_out is not None else set(topics.TYPE_BY_TOPIC)
    bag = BagWriter(path)

    def write(topic, msg, t):
        if topic in wanted:
            bag.write(topics.in_namespace(topic, namespace), msg, t)

    with Simulation(robot, cfg.sim) as sim:
        if spheres and sim_spheres:
            sim.set_obstacles({s.id: (s.centre, s.radius) for s in spheres})
        write(topics.OBSTACLES, spheres_to_marker_array(spheres, 0, replace_all=True), 0)
        start_step = round(start_s * NS / sim.step_ns)
        end_step = start_step + round((traj.duration + tail_s) * NS / sim.step_ns)
        for step in range(end_step + 1):
            if step == start_step:
                sim.accept_trajectory(robot.joint_names, traj.times, traj.positions, traj.velocities,
                                      traj.accelerations)
                out.trajectory_start_ns = sim.time_ns
                msg = joint_trajectory_to_msg(robot.joint_names, traj.times, traj.positions, traj.velocities,
                                              traj.accelerations, stamp_ns=0)
                write(topics.JOINT_TRAJECTORY, msg, sim.time_ns)
                status = PlanStatus("OK", "planned", "42", {"planning_ms": result.planning_ms, "outcome": "planned"})
                write(topics.PLAN_STATUS, plan_status_to_msg(status), sim.time_ns)
            if step > 0:
                sim.step()
            t = sim.time_ns
            if step % cfg.joint_state_every == 0:
                js = sim.joint_states()
                write(topics.JOINT_STATES, joint_state_to_msg(robot.joint_names, js.positions, js.velocities,
                                                              js.efforts, t), t)
                out.js_t.append(t)
                out.js_q.append(np.array(js.positions))
                out.ref_q.append(sim.reference().positions.copy())
            if spheres and sim_spheres and step % cfg.obstacle_distance_every == 0:
                d = sim.min_obstacle_distance()
                write(topics.MIN_OBSTACLE_DISTANCE, Float64(data=d), t)
                out.dmin.append((t, d))
            for s in sim.stability_samples():
                report = StabilityReport(stamp_ns=s.stamp_ns, zmp=s.zmp, com=s.com, zmp_margin=s.zmp_margin,
                                         com_margin=s.com_margin, stable=s.stable, support_polygon=s.support_polygon,
                                         cop=s.cop, cop_margin=s.cop_margin, contact_polygon=s.contact_polygon)
                write(topics.STABILITY, stability_to_msg(report), t)
                out.reports.append(report)
    bag.close()
    return out
