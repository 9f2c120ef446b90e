"""Planner node: head goals in, checked joint trajectories out (SPEC §4; the core is :mod:`.trajectory`).

Subscribes the goal (PoseStamped), ``/joint_states`` and the obstacles (MarkerArray);
publishes the JointTrajectory, the goal's backbone (Path), plan markers (control points,
curve, links) and one plan status per goal (``hardware_id`` = goal id, ``values["outcome"]``
= planned / refused / superseded / stopped). Planning runs on a worker thread so that the
executor keeps taking messages: the newest goal wins, and a goal still waiting when a newer
one arrives, or whose plan finishes after a newer one arrived, is answered WARN
"superseded" and never published. A trajectory's header stamp is the clock time of its
time_from_start 0: the publishing time from a standing start, the splice time (``replan_lead``
ahead, on the running trajectory) for a goal while moving, so the receiver switches over
seamlessly.
"""

from __future__ import annotations

import threading

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import JointState
from snake_head_msgs_py import qos
from snake_head_msgs_py.geometry import path_to_msg
from snake_head_msgs_py.goal import goal_from_msg, goal_id_from_msg
from snake_head_msgs_py.joint_state import joint_state_from_msg
from snake_head_msgs_py.obstacles import apply_obstacle_markers
from snake_head_msgs_py.parameters import parameter_default, parameter_descriptor
from snake_head_msgs_py.plan_markers import plan_markers_to_msg
from snake_head_msgs_py.plan_status import ERROR, OK, WARN, PlanStatus, plan_status_to_msg
from snake_head_msgs_py.trajectory import joint_trajectory_to_msg
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from . import trajectory as tj
from .node_main import spin_node
from .params import NODE_NAME, PARAMETERS, load_defaults
from .robot import load_robot

_BAD_INPUT = {"outcome": "refused", "reason_code": "bad_input"}  # status values of a refused message


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        defaults = load_defaults()
        for spec in PARAMETERS:
            default = parameter_default(spec, defaults[spec.name])
            self.declare_parameter(spec.name, default, parameter_descriptor(spec, default))
        self.robot = load_robot(self._p("robot_file") or None)
        self._read_config()
        self.add_post_set_parameters_callback(lambda _changed: self._read_config())
        pub = lambda kind, topic, profile: self.create_publisher(kind, self._p(f"{topic}_topic"), profile)  # noqa: E731
        self._trajectory_pub = pub(JointTrajectory, "trajectory", qos.JOINT_TRAJECTORY_QOS)
        self._status_pub = pub(DiagnosticStatus, "plan_status", qos.PLAN_STATUS_QOS)
        self._backbone_pub = pub(Path, "backbone", qos.BACKBONE_QOS)
        self._markers_pub = pub(MarkerArray, "plan_markers", qos.PLAN_MARKERS_QOS)
        self.create_subscription(PoseStamped, self._p("goal_topic"), self._on_goal, qos.GOAL_QOS)
        self.create_subscription(JointState, self._p("joint_states_topic"), self._on_joint_state, qos.JOINT_STATES_QOS)
        self.create_subscription(MarkerArray, self._p("obstacles_topic"), self._on_obstacles, qos.OBSTACLES_QOS)
        self._cv = threading.Condition()
        self._pending = None  # (goal id, position, tangent) of the newest goal not yet planned
        self._obstacles_changed = self._joint_state_bad = False
        self._running, self._measured, self._active, self._spheres = True, None, None, {}
        self._worker = threading.Thread(target=self._work, name="planner", daemon=True)
        self._worker.start()

    def _p(self, name: str):
        return self.get_parameter(name).value

    def _read_config(self) -> None:
        """Settings and the acceptance built from them (one collision model for the node's life)."""
        config = tj.config_from_parameters({spec.name: self._p(spec.name) for spec in PARAMETERS})
        model = getattr(self, "acceptance", None)
        self.config, self.acceptance = config, config.acceptance(self.robot, None if model is None else model.model)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _status(self, level: str, message: str, goal_id: str, values: dict) -> None:
        text = f"goal {goal_id or '-'}: {message}"
        if level == OK:  # one call per severity: rclpy fixes a call site's severity on first use
            self.get_logger().info(text)
        elif level == WARN:
            self.get_logger().warning(text)
        else:
            self.get_logger().error(text)
        self._status_pub.publish(plan_status_to_msg(PlanStatus(level, message, goal_id, values)))

    # ---- callbacks: store and wake the worker, never plan ----------------------------------------
    def _on_goal(self, msg: PoseStamped) -> None:
        goal_id = goal_id_from_msg(msg)
        try:
            position, tangent = goal_from_msg(msg)
        except ValueError as exc:
            self._status(ERROR, f"bad input: {exc}", goal_id, _BAD_INPUT)
            return
        with self._cv:
            if self._pending is not None:
                self._status(WARN, f"superseded by goal {goal_id}", self._pending[0], {"outcome": "superseded"})
            self._pending = (goal_id, position, tangent)
            self._cv.notify()

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q, qd = joint_state_from_msg(msg, self.robot.joint_names)
        except ValueError as exc:
            if not self._joint_state_bad:  # one status per run of bad messages, not one per message
                self._status(ERROR, f"joint states refused: {exc}", "", _BAD_INPUT)
            self._joint_state_bad = True
            return
        self._joint_state_bad = False
        self._measured = tj.MotionState(q, np.zeros_like(q) if qd is None else qd, np.zeros_like(q))

    def _on_obstacles(self, msg: MarkerArray) -> None:
        try:
            spheres = apply_obstacle_markers(self._spheres, msg)
        except ValueError as exc:
            self.get_logger().error(f"obstacles refused: {exc}")
            return
        with self._cv:
            self._spheres, self._obstacles_changed = spheres, True
            self._cv.notify()

    # ---- worker thread -------------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: not self._running or self._pending is not None or self._obstacles_changed)
                if not self._running:
                    return
                goal, self._pending = self._pending, None
                recheck, self._obstacles_changed = self._obstacles_changed, False
            try:
                if goal is not None:
                    self._plan(*goal)  # plans with the new obstacles too
                elif recheck:
                    self._recheck()
            except Exception as exc:  # noqa: BLE001 - a bug in one plan must not stop the node serving
                self._status(ERROR, f"internal error: {exc!r}", "" if goal is None else goal[0], {"outcome": "refused"})

    def _plan(self, goal_id: str, position, tangent, note: str = "planned", report_refusal: bool = True):
        """Plan and publish a goal; the result, None when superseded."""
        config, acceptance, spheres = self.config, self.acceptance, list(self._spheres.values())
        start, origin = tj.replan_start(self._active, self._measured, self.robot, self._now(), self._p("replan_lead"))
        result = tj.plan_trajectory(self.robot, start, position, tangent, config, spheres, acceptance)
        values = tj.result_values(result)
        with self._cv:
            newer = None if self._pending is None else self._pending[0]
        if newer is not None:
            self._status(WARN, f"superseded while planning by goal {newer}", goal_id,
                         {**values, "outcome": "superseded"})
            return None
        if result.ok:
            late = 0.0 if origin is None else max(self._now() - origin, 0.0)
            self._publish(result.trajectory, result.goal_plan, goal_id, origin, position, tangent)
            traj = result.trajectory
            text = f"{note} ({result.motion}): {traj.duration:.2f} s through {traj.keyframes.shape[0] - 1} waypoints"
            text += f", spliced {late * 1e3:.0f} ms late" if late > 0.0 else ""
            self._status(OK, text, goal_id, {**values, "outcome": "planned", "splice_late_s": late})
        elif report_refusal:
            self._status(ERROR, f"refused ({result.reason_code}): {result.reason}", goal_id,
                         {**values, "outcome": "refused"})
        return result

    def _recheck(self) -> None:
        active, config, spheres = self._active, self.config, list(self._spheres.values())
        if not tj.needs_replan(self.acceptance, active, self._now(), spheres, config.avoidance):
            return
        result = self._plan(active.goal_id, active.position, active.tangent, "replanned for new obstacles", False)
        if result is not None and not result.ok:
            start, origin = tj.replan_start(active, self._measured, self.robot, self._now(), self._p("replan_lead"))
            stop = tj.stop_trajectory(self.robot, start, config)
            verdict = tj.check_stop(self.acceptance, stop, spheres, config.check_dt)
            self._publish(stop, None, active.goal_id, origin, active.position, active.tangent)
            text = "" if verdict.ok else f"; the stop itself is not clear either ({verdict.code}: {verdict.message})"
            self._status(ERROR, f"stopped: the running motion would hit an obstacle and replanning failed "
                                f"({result.reason_code}: {result.reason}){text}", active.goal_id,
                         {**tj.result_values(result), "outcome": "stopped"})

    def _publish(self, traj: tj.Trajectory, plan, goal_id: str, origin, position, tangent) -> None:
        """Send a trajectory (and the goal plan's backbone and markers, if given) and make it the active one."""
        origin = self._now() if origin is None else origin
        stamp_ns = round(origin * 1e9)
        self._active = tj.ActiveTrajectory(origin, traj, goal_id, position, tangent)
        self._trajectory_pub.publish(joint_trajectory_to_msg(
            self.robot.joint_names, traj.times, traj.positions, traj.velocities, traj.accelerations, stamp_ns))
        if plan is not None and plan.backbone is not None:
            polyline = tj.backbone_polyline(plan.backbone)
            self._backbone_pub.publish(path_to_msg(polyline, stamp_ns))
            self._markers_pub.publish(plan_markers_to_msg(plan.backbone.control_points, polyline, plan.link_points,
                                                          stamp_ns))

    def destroy_node(self) -> None:
        with self._cv:
            self._running = False
            self._cv.notify()
        self._worker.join(timeout=5.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(PlannerNode, NODE_NAME, args)


if __name__ == "__main__":
    main()
