"""``follow_joint_trajectory``: the sim's ``control_msgs/FollowJointTrajectory`` action server,
ros2_controllers' JointTrajectoryController contract beside the trajectory topic.

A goal's trajectory goes through the same gate as one on the topic
(:meth:`~snake_head_sim.core.simulation.Simulation.accept_trajectory`); a zero header stamp means
"start now". What the client gets:

* refused by the gate: aborted with the JTC's code — ``INVALID_JOINTS`` (a joint the robot does
  not have, or one named twice), ``OLD_HEADER_TIMESTAMP`` (it ends in the past), ``INVALID_GOAL``
  (anything else: times, shapes, limits, rates) — and the gate's sentence;
* feedback at :data:`FEEDBACK_PERIOD_S` of sim time: desired (the reference), actual (the
  measured state) and error of the goal's joints;
* a ``path_tolerance`` (position, per joint; 0 = not checked) exceeded while it runs: the robot
  holds where it is, aborted ``PATH_TOLERANCE_VIOLATED``;
* at its end a ``goal_tolerance`` (position, per joint; 0 = not checked) not met within
  ``goal_time_tolerance``: aborted ``GOAL_TOLERANCE_VIOLATED``; met: succeeded, ``SUCCESSFUL``;
* a cancel: the robot holds where it is, canceled; a newer trajectory (goal or topic) replaces
  it: aborted, "replaced";
* a physics watchdog reset or a ``~/reset``: aborted with that reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future
from trajectory_msgs.msg import JointTrajectoryPoint

from snake_head_msgs_py import joint_trajectory_from_msg, topics
from snake_head_msgs_py.stamps import time_from_ns
from snake_head_planner.model.reasons import ReasonCode
from snake_head_sim.core.simulation import ABORTED, EXECUTED, Simulation

ACTION_NAME = topics.relative(topics.FOLLOW_JOINT_TRAJECTORY)  # resolved in the node's namespace
FEEDBACK_PERIOD_S = 0.1  # s of sim time between feedback messages
Result = FollowJointTrajectory.Result


@dataclass
class _Running:
    """The goal being executed: its handle, the trajectory stamp the sim knows it by, the joints
    (robot indices), their tolerances (rad; 0 = not checked) and how it ends."""

    handle: object
    stamp_ns: int
    joints: list[int]
    path_tolerance: np.ndarray
    goal_tolerance: np.ndarray
    goal_time_s: float
    final: np.ndarray
    done: Future
    ended_ns: int | None = None
    next_feedback_ns: int = 0


def _tolerances(names: list[str], entries) -> np.ndarray:
    """Position tolerances (rad) of ``names`` from JointTolerance entries, by name; 0 (not
    checked) for a joint without one or with a negative one (the JTC's -1)."""
    out = np.zeros(len(names))
    for entry in entries:
        if entry.name in names:
            out[names.index(entry.name)] = max(entry.position, 0.0)
    return out


def _code(exc: Exception) -> int:
    text = str(exc)
    if any(words in text for words in ("unknown joints", "joint twice", "names no joints", "names must be unique")):
        return Result.INVALID_JOINTS
    if getattr(exc, "code", None) is ReasonCode.TIMING and "ends in the past" in text:
        return Result.OLD_HEADER_TIMESTAMP
    return Result.INVALID_GOAL


class TrajectoryActionServer:
    """The action server of a sim node (the node's executor runs it; :meth:`tick` after every
    stepping tick, :meth:`on_event` for each trajectory event the simulation drains)."""

    def __init__(self, node, sim: Simulation, joint_names, max_points: int) -> None:
        self._node, self._sim, self._names, self._max_points = node, sim, list(joint_names), max_points
        self._running: _Running | None = None
        self._server = ActionServer(node, FollowJointTrajectory, ACTION_NAME, execute_callback=self._execute,
                                    goal_callback=lambda _goal: GoalResponse.ACCEPT,
                                    cancel_callback=lambda _handle: CancelResponse.ACCEPT)

    def destroy(self) -> None:
        self._server.destroy()

    # ---- the goal's life ------------------------------------------------------------------------
    async def _execute(self, handle):
        goal = handle.request
        sim = self._sim
        try:
            # an action goal arrives decoded (rclpy has no raw action server): the caps by len() first
            if len(goal.trajectory.joint_names) > len(self._names):
                raise ValueError(f"trajectory names {len(goal.trajectory.joint_names)} joints, the robot has "
                                 f"{len(self._names)}")
            if len(goal.trajectory.points) > self._max_points:
                raise ValueError(f"trajectory has {len(goal.trajectory.points)} points, more than "
                                 f"max_trajectory_points = {self._max_points}")
            data = joint_trajectory_from_msg(goal.trajectory)
            stamp_ns = data.stamp_ns or sim.time_ns  # zero: start now
            sim.accept_trajectory(data.joint_names, data.times_s, data.positions, data.velocities,
                                  data.accelerations, stamp_ns)
        except ValueError as exc:
            self._node.get_logger().warning(f"{ACTION_NAME} goal refused: {exc}")
            handle.abort()
            return Result(error_code=_code(exc), error_string=str(exc))
        names = list(data.joint_names)
        done = Future()
        if self._running is not None:
            self._finish(self._running, "abort", Result.INVALID_GOAL, "aborted: replaced by a newer goal")
        self._running = _Running(
            handle, stamp_ns, [self._names.index(n) for n in names], _tolerances(names, goal.path_tolerance),
            _tolerances(names, goal.goal_tolerance),
            goal.goal_time_tolerance.sec + goal.goal_time_tolerance.nanosec * 1e-9,
            np.asarray(data.positions, dtype=float)[-1], done)
        self._node.on_action_events()
        return await done

    def _finish(self, run: _Running, how: str, code: int, text: str) -> None:
        if self._running is run:
            self._running = None
        if run.done.done():
            return
        getattr(run.handle, how)()
        run.done.set_result(Result(error_code=code, error_string=text))

    def on_event(self, event) -> None:
        """A trajectory event of the simulation: the running goal's end, if it is about it."""
        run = self._running
        if run is None or event.trajectory_stamp_ns != run.stamp_ns:
            return
        if event.event == EXECUTED:
            run.ended_ns = event.stamp_ns
        elif event.event == ABORTED:
            if run.handle.is_cancel_requested:
                self._finish(run, "canceled", Result.SUCCESSFUL, "canceled: holding where it was")
            else:
                self._finish(run, "abort", Result.INVALID_GOAL, f"aborted: {event.message}")

    def tick(self) -> None:
        """Feedback, path and goal tolerances, cancels: after each stepping tick."""
        run, sim = self._running, self._sim
        if run is None:
            return
        if run.handle.is_cancel_requested:
            self._finish(run, "canceled", Result.SUCCESSFUL, "canceled: holding where it was")
            sim.hold("canceled by the action client")
            self._node.on_action_events()
            return
        now = sim.time_ns
        actual = sim.joint_states()
        ref = sim.reference()
        j = run.joints
        error = ref.positions[j] - actual.positions[j]
        if now >= run.next_feedback_ns:
            run.next_feedback_ns = now + round(FEEDBACK_PERIOD_S * 1e9)
            feedback = FollowJointTrajectory.Feedback(joint_names=[self._names[k] for k in j])
            feedback.header.stamp = time_from_ns(now)
            feedback.desired = JointTrajectoryPoint(positions=ref.positions[j].tolist(),
                                                    velocities=ref.velocities[j].tolist())
            feedback.actual = JointTrajectoryPoint(positions=actual.positions[j].tolist(),
                                                   velocities=actual.velocities[j].tolist())
            feedback.error = JointTrajectoryPoint(positions=error.tolist(),
                                                  velocities=(ref.velocities[j] - actual.velocities[j]).tolist())
            run.handle.publish_feedback(feedback)
        if run.ended_ns is None:
            over = (run.path_tolerance > 0) & (np.abs(error) > run.path_tolerance)
            if np.any(over):
                k = int(np.flatnonzero(over)[0])
                text = (f"{self._names[j[k]]} {abs(error[k]):.4g} rad off its path, beyond the path tolerance "
                        f"{run.path_tolerance[k]:g} rad: holding where it is")
                self._finish(run, "abort", Result.PATH_TOLERANCE_VIOLATED, text)
                sim.hold(text)
                self._node.on_action_events()
            return
        miss = np.abs(actual.positions[j] - run.final)
        over = (run.goal_tolerance > 0) & (miss > run.goal_tolerance)
        if not np.any(over):
            self._finish(run, "succeed", Result.SUCCESSFUL, "")
        elif (now - run.ended_ns) * 1e-9 > run.goal_time_s:
            k = int(np.flatnonzero(over)[0])
            self._finish(run, "abort", Result.GOAL_TOLERANCE_VIOLATED,
                         f"{self._names[j[k]]} ended {miss[k]:.4g} rad from its goal, beyond the goal tolerance "
                         f"{run.goal_tolerance[k]:g} rad after {run.goal_time_s:g} s")


__all__ = ["ACTION_NAME", "TrajectoryActionServer"]

