"""Planner node: head goals in, checked joint trajectories out (SPEC §4; the core is
:mod:`~snake_head_planner.motion.trajectory`).

Subscribes the goal (PoseStamped), ``joint_states``, the measured base pose (PoseStamped of
link_1's frame: goals and spheres are aimed from where the base is, :mod:`~snake_head_planner.node.base_pose`; the
modelled pose until one arrives), the obstacles (MarkerArray) and the executor's answers about
each trajectory (``sim_status``, :mod:`snake_head_msgs_py.execution_event`); publishes the
JointTrajectory, the goal's backbone (Path), plan markers (control points, curve, links) and the
plan statuses of each goal (``hardware_id`` = goal id, ``values["outcome"]``): planned / refused /
superseded / stopped, then what the robot did with the motion: accepted / executed / aborted, or
refused by the robot (replanned once from the state the robot is in, then reported
``executor_refused``). A trajectory the robot refused is never taken as running
(:mod:`~snake_head_planner.motion.execution`). Topic names are relative (:func:`snake_head_msgs_py.topics.relative`):
``--ros-args -r __ns:=/robot1`` puts the node and all its topics under ``/robot1``; only
``/diagnostics`` is global.

With ``execution = action`` each trajectory goes to the ``follow_joint_trajectory`` action server
(:mod:`~snake_head_planner.node.trajectory_client`) instead of the topic, and the action's answers
(first feedback, succeeded, rejected, aborted with the JTC's error code and string, canceled) are
the robot's (:func:`~snake_head_planner.motion.execution.action_event`), reported with the action's
own words; ``~/cancel`` (std_srvs/Trigger) cancels the goal running there. No server within
``action_timeout``: the goal is refused ``no_executor`` and nothing is taken as running.

Planning runs on a worker thread so that the executor keeps taking messages. Goal streams follow
:mod:`~snake_head_planner.node.goal_policy`: a finished plan is published, a goal still waiting when a newer one arrives
is answered WARN "superseded" (logged at most once a second), and a goal that became motion runs
``min_goal_hold`` s before the newest is planned. Plans start only from a joint state at most
``max_state_age`` s old of the one stream the node follows (:mod:`~snake_head_planner.node.robot_state`: a stray state
of another publisher is ignored; a restarted robot drops the running trajectory); from a standing
start only when the measured velocities say the robot stands (else the goal waits for it). A
trajectory's header stamp is the node-clock time of its time_from_start 0: ``replan_lead`` s
after publishing from a standing start, the splice time on the running trajectory for a goal
while moving (a lead that covers the planning time, converted to node-clock seconds at the rate
the clock runs, :mod:`~snake_head_planner.node.clocks`), so the receiver switches over seamlessly.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from snake_head_msgs_py import qos, topics
from snake_head_msgs_py.diagnostics import (
    ERROR as D_ERROR,
    OK as D_OK,
    STALE as D_STALE,
    WARN as D_WARN,
    DiagnosticsCadence,
    Health,
)
from snake_head_msgs_py.execution_event import execution_event_from_msg, is_execution_event
from snake_head_msgs_py.geometry import base_pose_from_msg, path_to_msg
from snake_head_msgs_py.goal import goal_from_msg, goal_id_from_msg
from snake_head_msgs_py.joint_state import joint_state_from_msg
from snake_head_msgs_py.joint_trajectory import joint_trajectory_to_msg
from snake_head_msgs_py.obstacles import apply_obstacle_markers
from snake_head_msgs_py.parameters import declare_parameters
from snake_head_msgs_py.plan_markers import plan_markers_to_msg
from snake_head_msgs_py.plan_status import ERROR, OK, WARN, PlanStatus, plan_status_to_msg
from snake_head_msgs_py.raw import marker_array_fault
from snake_head_msgs_py.stamps import ns_from_time
from snake_head_msgs_py.topics import WORLD_FRAME
from snake_head_planner.model.frames import link_frame_ids
from snake_head_planner.model.kinematics import chain_points, link_frames
from snake_head_planner.model.memory import keep_freed_memory
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion import replan, trajectory as tj
from snake_head_planner.motion.execution import (
    GOAL,
    LATE_JOIN_TOL,
    REFUSED,
    STOP,
    ExecutionLedger,
    SentTrajectory,
    action_event,
    action_status,
    goal_status,
    late_join_offset,
)
from snake_head_planner.motion.lift import LiftCache
from snake_head_planner.motion.planner_params import ACTION, NODE_NAME, PARAMETERS, TOPIC
from snake_head_planner.motion.replan import outgoing, splice_lead, stands
from snake_head_planner.motion.timing import MotionState
from snake_head_planner.node.base_pose import BaseOffset
from snake_head_planner.node.clocks import ClockRate
from snake_head_planner.node.goal_policy import CommitPolicy
from snake_head_planner.node.node_main import spin_node
from snake_head_planner.node.robot_state import RobotStateMonitor, StateSample, clip_measured, splice_or_measured
from snake_head_planner.node.throttle import RefusalThrottle, code_of, suppressed_note
from snake_head_planner.node.trajectory_client import ActionAnswer, TrajectoryActionClient

_BAD_INPUT = {"outcome": "refused", "reason_code": str(ReasonCode.BAD_INPUT)}  # status values of a refused message
_PLANNING_MEMORY = 5  # plans remembered for the splice lead (replan.splice_lead)
_MAX_SPLICE_WAIT_S = 10.0  # s, at most this long waiting for a published splice point to pass
_SETTLE_S = 0.3  # s (node clock) after a motion's end before the head is judged against its goal
_LOG_THROTTLE_S = 1.0  # s, repeated warnings (superseded goals, bad joint states) at most this often
# s (steady), a goal waits at most this long for a robot moving on a motion the planner does not
# know to stand (a trajectory of another node runs out; a refused one's predecessor ends)
_STAND_WAIT_S = 10.0
_STAND_POLL_S = 0.05  # s (steady) between looks at the joint states while a goal waits for that
# s (steady), a goal waits at most this long for a fresh joint state: with both cores busy the sim
# paused 0.5-1.5 s between ticks, and goals arriving then were refused although the robot was there
_STATE_WAIT_S = 2.0
# s (node clock) a robot must show no joint faster than replan.STANDING_SPEED before it stands: a
# motion passes slowly through its keyframes, and a standing start planned there was refused by
# the sim at 49-78 rad/s^2
_STAND_HOLD_S = 0.3
_DIAGNOSTICS_CHECK_S = 0.1  # s (steady) between looks at the health (sent at 1 Hz and on change)


class _Goal:
    """A goal waiting for the worker: id, position, tangent (world frame), the words of its
    plan status, whether it replans a refused trajectory, and the steady time it began waiting
    for a moving robot to stand (None: not waiting)."""

    def __init__(self, goal_id: str, position, tangent, note: str = "planned", retry: bool = False,
                 extra: dict | None = None) -> None:
        self.goal_id, self.position, self.tangent, self.note = goal_id, position, tangent, note
        self.retry, self.extra, self.waiting_since, self.not_before = retry, extra or {}, None, 0.0
        self.late = False  # planned again once already because its first plan came late


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        declare_parameters(self, PARAMETERS)
        self.robot = load_robot(self._p("robot_file") or None)
        self._link_frames = link_frame_ids(self.robot.link_names, self._p("frame_prefix"))  # TF's names
        self._state = RobotStateMonitor(self._p("max_state_age"), time.monotonic())
        self._clock_rate = ClockRate()  # node-clock s per steady s (sim time under use_sim_time)
        self._ledger = ExecutionLedger()
        self._policy = CommitPolicy(self._p("min_goal_hold"))
        self._read_config()
        # before any goal can arrive: the rest pose's lift off the ground (~1 s, then kept), so the
        # first goal from rest does not spend its planning_work on it
        self._lifts = LiftCache(self.robot)
        if not tj.prepare(self.robot, self.config, self.acceptance, self._lifts):
            self.get_logger().warning("no lift of the rest pose found at start-up; a goal from rest will search for it")
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(lambda _changed: self._read_config())
        name = topics.relative  # resolved in the node's namespace (-r __ns:=/robot1)
        self._trajectory_pub = self.create_publisher(JointTrajectory, name(topics.JOINT_TRAJECTORY),
                                                     qos.JOINT_TRAJECTORY_QOS)
        self._status_pub = self.create_publisher(DiagnosticStatus, name(topics.PLAN_STATUS), qos.PLAN_STATUS_QOS)
        self._backbone_pub = self.create_publisher(Path, name(topics.BACKBONE), qos.BACKBONE_QOS)
        self._markers_pub = self.create_publisher(MarkerArray, name(topics.PLAN_MARKERS), qos.PLAN_MARKERS_QOS)
        self.create_subscription(PoseStamped, name(topics.GOAL), self._on_goal, qos.GOAL_QOS)
        self.create_subscription(JointState, name(topics.JOINT_STATES), self._on_joint_state, qos.JOINT_STATES_QOS)
        self.create_subscription(PoseStamped, name(topics.BASE_POSE), self._on_base_pose, qos.BASE_POSE_QOS)
        # serialized: the marker count is read before anything is decoded (snake_head_msgs_py.raw)
        self.create_subscription(MarkerArray, name(topics.OBSTACLES), self._on_obstacles, qos.OBSTACLES_QOS,
                                 raw=True)
        self.create_subscription(DiagnosticStatus, name(topics.SIM_STATUS), self._on_sim_status, qos.SIM_STATUS_QOS)
        if self._p("execution") not in (TOPIC, ACTION):
            raise ValueError(f"execution must be {TOPIC!r} or {ACTION!r}, got {self._p('execution')!r}")
        self._action = (TrajectoryActionClient(self, self._on_action_answer) if self._p("execution") == ACTION
                        else None)
        self.create_service(Trigger, "~/cancel", self._on_cancel)
        self._cv = threading.Condition()
        self._pending: _Goal | None = None  # the newest goal not yet planned
        self._obstacles_changed, self._epoch = False, 0
        self._refused = RefusalThrottle(_LOG_THROTTLE_S)  # bad messages, by stream and reason code
        self._running, self._active, self._spheres = True, None, {}
        self._base = None  # newest measured link_1 frame (4, 4), world
        # the re-aim after a motion: the active trajectory due for / last given a judgement, the goal re-aimed
        self._judge_due, self._judged, self._corrected = None, None, ""
        self._planning_s: list[float] = []  # s, wall time of the last plans (the splice lead)
        self._splice_due = -np.inf  # node-clock s when the last published motion's new part begins
        self._splice_wait_until = -np.inf  # steady s: the cap of that wait (a dead sim stops the node clock)
        self._worker = threading.Thread(target=self._work, name="planner", daemon=True)
        self._worker.start()
        self._last_status: PlanStatus | None = None
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        self._cadence = DiagnosticsCadence()
        # status names on the global /diagnostics: "sim_node: ..." in /, "robot1/sim_node: ..." in /robot1
        self._health_name = self.get_fully_qualified_name().lstrip("/")
        self.create_timer(_DIAGNOSTICS_CHECK_S, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _p(self, name: str):
        return self.get_parameter(name).value

    def _check_parameters(self, changed: list) -> SetParametersResult:
        """Refuse, in one line, a set of values the trajectory settings do not take (rclpy has
        already held each to its declared range and type)."""
        values = {spec.name: self._p(spec.name) for spec in PARAMETERS}
        values.update({p.name: p.value for p in changed if p.name in values})
        try:
            tj.config_from_parameters(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _read_config(self) -> None:
        """Settings and the acceptance built from them (one collision model for the node's life)."""
        config = tj.config_from_parameters({spec.name: self._p(spec.name) for spec in PARAMETERS})
        self._state.set_max_state_age(self._p("max_state_age"))
        self._policy.set_min_goal_hold(self._p("min_goal_hold"))
        model = getattr(self, "acceptance", None)
        self.config, self.acceptance = config, config.acceptance(self.robot, None if model is None else model.model)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _status(self, level: str, message: str, goal_id: str, values: dict, throttled: bool = False) -> None:
        text = f"goal {goal_id or '-'}: {message}"
        if throttled:  # a call site of its own: rclpy keeps one throttle per call site
            self.get_logger().warning(f"{text} ({self._policy.superseded} superseded so far)",
                                      throttle_duration_sec=_LOG_THROTTLE_S)
        elif level == OK:  # one call per severity: rclpy fixes a call site's severity on first use
            self.get_logger().info(text)
        elif level == WARN:
            self.get_logger().warning(text)
        else:
            self.get_logger().error(text)
        self._last_status = PlanStatus(level, message, goal_id, values)
        self._status_pub.publish(plan_status_to_msg(self._last_status))

    def _healths(self, now: float) -> list[Health]:
        """The robot state the node follows and its planning, for /diagnostics (steady ``now``)."""
        sample, why = self._state.fresh(now)
        last = self._state.last
        values = {"state age s": float("nan") if last is None else last.age(now), "stray states ignored":
                  self._state.ignored, "max_state_age s": self._state.max_state_age}
        if last is None:
            state = Health(f"{self._health_name}: robot state", D_STALE, why, values)
        else:
            state = Health(f"{self._health_name}: robot state", D_OK if sample is not None else D_WARN, why or "fresh",
                           values)
        s = self._last_status
        values = {"last plan s": self._planning_s[-1] if self._planning_s else float("nan"),
                  "goals superseded": self._policy.superseded}
        if s is not None:
            values.update({"last goal": s.goal_id, "last outcome": s.values.get("outcome", ""),
                           "last reason": s.values.get("reason_code", "")})
        if not self._worker.is_alive() and self._running:
            planning = Health(f"{self._health_name}: planning", D_ERROR, "the planning thread stopped", values)
        else:
            planning = Health(f"{self._health_name}: planning", D_OK, "waiting for goals" if s is None else
                              f"goal {s.goal_id}: {s.values.get('outcome', '') or s.message}", values)
        return [state, planning]

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        self._cadence.offer(self._diagnostics_pub.publish, self._healths(now), now,
                            self.get_clock().now().nanoseconds, self.robot.name)

    # ---- callbacks: store and wake the worker, never plan ----------------------------------------
    def _on_goal(self, msg: PoseStamped) -> None:
        goal_id = goal_id_from_msg(msg)
        try:
            position, tangent = self._goal_in_world(msg)
        except ValueError as exc:
            self._status(ERROR, f"bad input: {exc}", goal_id, _BAD_INPUT)
            return
        with self._cv:
            if self._pending is not None:
                self._supersede(self._pending.goal_id, goal_id)
            self._pending = _Goal(goal_id, position, tangent)
            self._cv.notify()

    def _goal_in_world(self, msg: PoseStamped):
        """A goal's (position, tangent) in ``world``: given there, or in a link's frame (the
        frames the suite's TF tree has), placed by the newest measured state and base pose at
        arrival (a head pose relative to the robot as it is now). ValueError naming the frame
        for any other, or for a link frame before the first joint state."""
        frame = msg.header.frame_id
        if frame == WORLD_FRAME:
            return goal_from_msg(msg)
        if frame not in self._link_frames:
            names = self._link_frames
            raise ValueError(f"goal frame_id must be {WORLD_FRAME!r} or a link of the robot ({names[0]} .. "
                             f"{names[-1]}), got {frame!r}")
        last = self._state.last
        if last is None:
            raise ValueError(f"goal frame {frame!r} is a link of the robot, but no joint state has come yet "
                             "to place it")
        position, tangent = goal_from_msg(msg, expected_frame=frame)
        f = link_frames(self.robot, last.state.q, self._base)[self._link_frames.index(frame)]
        return f[:3, :3] @ position + f[:3, 3], f[:3, :3] @ tangent

    def _on_joint_state(self, msg: JointState, info: dict) -> None:
        try:
            q, qd = joint_state_from_msg(msg, self.robot.joint_names)
        except ValueError as exc:
            self._refuse_stream("joint states", exc)
            return
        state = MotionState(q, np.zeros_like(q) if qd is None else qd, np.zeros_like(q))
        sequence = None if info is None else info.get("publication_sequence_number")
        steady = time.monotonic()
        reset, ignored = self._state.update(StateSample(state, ns_from_time(msg.header.stamp), steady, sequence))
        if ignored:
            self.get_logger().warning(f"{ignored} ({self._state.ignored} so far)", throttle_duration_sec=5.0)
            return
        if reset:
            self._new_time_base(reset)
        self._clock_rate.update(self._now(), steady)
        active = self._active
        if active is not None and self._judged is not active and self._now() >= active.end + _SETTLE_S:
            with self._cv:  # the motion has settled: is the head where it was sent?
                self._judged = self._judge_due = active
                self._cv.notify()

    def _on_base_pose(self, msg: PoseStamped) -> None:
        try:
            frame = base_pose_from_msg(msg)
            BaseOffset.of_robot(self.robot, frame)  # refuses a base not lying on the ground
        except ValueError as exc:
            self._refuse_stream("base pose", exc)
            return
        self._base = frame

    def _refuse_stream(self, stream: str, exc: Exception, what: str = "refused") -> None:
        """ERROR status (and its line) for a bad message of ``stream``: one a second for each
        (stream, reason code) whatever the text says and whatever good messages come between,
        the next one counting those left out (``values["suppressed"]``)."""
        code = code_of(exc)
        suppressed = self._refused.offer(stream, code, time.monotonic())
        if suppressed is not None:
            self._status(ERROR, f"{stream} {what}: {exc}{suppressed_note(suppressed)}", "",
                         {**_BAD_INPUT, "reason_code": code, "suppressed": float(suppressed)})

    def _offset(self) -> BaseOffset:
        """World -> planning frame from the newest measured base pose (identity without one)."""
        return BaseOffset.of_robot(self.robot, self._base)

    def _new_time_base(self, why: str) -> None:
        """A restarted sim or a clock jump: the running trajectory was timed on the old clock."""
        with self._cv:
            dropped, self._active, self._epoch = self._active, None, self._epoch + 1
            self._base = None  # the restarted robot's own pose follows
            self._policy.released()
            self._splice_due = -np.inf
            self._ledger.clear()
        if dropped is not None:
            self.get_logger().warning(f"new time base ({why}): dropped the active trajectory of goal "
                                      f"{dropped.goal_id}", throttle_duration_sec=_LOG_THROTTLE_S)

    def _on_obstacles(self, data: bytes) -> None:
        try:
            fault = marker_array_fault(data, self.acceptance.max_obstacles)
            if fault:
                raise ValueError(fault)
            spheres = apply_obstacle_markers(self._spheres, deserialize_message(data, MarkerArray))
            last = self._state.last  # judged where the robot was last measured, like the sim
            frames = None if last is None else link_frames(self.robot, last.state.q, self._base)
            verdict = self.acceptance.spheres_clear(frames, list(spheres.values()))
            if not verdict.ok:
                raise Refusal(verdict.code, verdict.message)
        except Exception as exc:  # noqa: BLE001 - rclpy raises its own types for bytes it cannot read
            self._refuse_stream("obstacles", exc, f"refused, keeping the previous {len(self._spheres)}")
            return
        with self._cv:
            self._spheres, self._obstacles_changed = spheres, True
            self._cv.notify()

    def _on_sim_status(self, msg: DiagnosticStatus) -> None:
        """The executor's answer about a trajectory: the goal's status says what the robot did,
        and a refused trajectory is not taken as running (:mod:`~snake_head_planner.motion.execution`)."""
        if not is_execution_event(msg):
            return  # the executor's other diagnostics (watchdog trips)
        if self._action is not None:
            return  # the action's answers are the robot's
        try:
            event = execution_event_from_msg(msg)
        except ValueError as exc:
            self._refuse_stream("execution events", exc)
            return
        self._on_execution(event.event, event.trajectory_stamp_ns, event.message, event.stamp_ns, event.late_s,
                           event.end_ns)

    def _on_action_answer(self, a: ActionAnswer) -> None:
        """An answer of the action about one of the trajectories sent through it."""
        event = action_event(a.answer, a.error_code, a.ran, a.newer_sent)
        self._on_execution(event, a.stamp_ns, a.error_string, self.get_clock().now().nanoseconds,
                           words=lambda status: action_status(status, a.answer, a.action_goal_id, a.error_code,
                                                              a.error_string))

    def _on_cancel(self, _request, response):
        if self._action is None:
            response.success, response.message = False, (f"execution is {TOPIC!r}: no action goal to cancel "
                                                         "(a newer goal replaces the running motion)")
        else:
            response.success, response.message = self._action.cancel()
        self.get_logger().info(f"~/cancel: {response.message}")
        return response

    def _on_execution(self, event: str, stamp_ns: int, message: str, executor_ns: int, late_s: float = 0.0,
                      end_ns: int = 0, words=None) -> None:
        """What the robot did with the trajectory stamped ``stamp_ns``: the goal's status (through
        ``words``, the action's, when given) and what the planner takes as running."""
        with self._cv:
            answer = self._ledger.answer(event, stamp_ns, self._active, message)
            if answer is None:
                return  # not one of this planner's trajectories (another node's, or from before a restart)
            record = answer.record
            if answer.changed:
                self._active = answer.following
                self._splice_due = -np.inf
                if event == REFUSED:
                    self._policy.released()
            replanning = answer.replan and self._pending is None  # else a newer goal is planned next
            if replanning:
                self._pending = _Goal(record.active.goal_id, record.active.position, record.active.tangent,
                                      "replanned after the robot refused its trajectory", retry=True)
                self._cv.notify()
        status = goal_status(answer, event, message, replanning, trajectory_stamp_ns=stamp_ns,
                             executor_ns=executor_ns, late_s=late_s, end_ns=end_ns)
        level, text, values = status if words is None else words(status)
        self._status(level, text, record.active.goal_id, values)

    # ---- worker thread -------------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: not self._running or self._pending is not None or self._obstacles_changed
                                  or self._judge_due is not None)
                if not self._running:
                    return
                steady = time.monotonic()
                hold = self._policy.wait(steady)
                # and the published motion has begun (its new part): the next splice lies on it. A
                # node-clock wait, polled; capped in steady time: a dead sim stops the node clock
                if self._now() < self._splice_due and steady < self._splice_wait_until:
                    hold = max(hold, min(self._clock_rate.node_to_steady(self._splice_due - self._now()),
                                         self._splice_wait_until - steady, _STAND_POLL_S))
                if self._pending is not None:  # a goal waiting for the robot to stand looks again later
                    hold = max(hold, self._pending.not_before - steady)
                if hold > 0.0 and not self._obstacles_changed:  # the committed goal runs min_goal_hold first
                    self._cv.wait(timeout=hold)
                    continue
                goal = None  # a new obstacle set is judged now; a goal still waits out its hold
                if hold <= 0.0:
                    goal, self._pending = self._pending, None
                recheck, self._obstacles_changed = self._obstacles_changed, False
                judge, self._judge_due = self._judge_due, None
            try:
                if goal is not None:
                    self._plan(goal)  # plans with the new obstacles too
                elif recheck:
                    self._recheck()
                elif judge is not None:
                    self._correct(judge)
            except Exception as exc:  # noqa: BLE001 - a bug in one plan must not stop the node serving
                self._status(ERROR, f"internal error: {exc!r}", "" if goal is None else goal.goal_id,
                             {"outcome": "refused"})

    def _correct(self, judged: replan.ActiveTrajectory) -> None:
        """Re-aim once when a motion ended with the head more than ``correction_tolerance`` from
        its goal (measured joints at the measured base pose): the base slips under the raised
        part while it moves (0.3-0.8 deg in one demo motion), which only a plan made after the
        motion sees. The new plan answers the same goal id, ``values["correction"]`` = 1."""
        active, last, tol = self._active, self._state.last, self._p("correction_tolerance")
        if active is not judged or last is None or tol <= 0.0 or self._corrected == active.goal_id:
            return  # a newer motion runs, no state, off, or re-aimed once already
        tip = chain_points(self.robot, last.state.q, self._base)[-1]  # where the robot put its head
        miss = float(np.linalg.norm(tip - active.position))
        if miss > tol:
            self._corrected = active.goal_id
            self._plan(_Goal(active.goal_id, active.position, active.tangent,
                             f"corrected (the head ended {miss * 1e3:.1f} mm from the goal)",
                             extra={"correction": 1.0, "missed_by_m": miss}))

    def _plan(self, goal: _Goal, report_refusal: bool = True):
        """Plan and publish a goal from a fresh measured state; the result, None when not planned
        (no state; the robot moves on a motion the planner does not know: the goal waits)."""
        config, acceptance, offset = self.config, self.acceptance, self._offset()
        spheres = offset.spheres(list(self._spheres.values()))  # all in the planning frame
        goal_id, position, tangent = goal.goal_id, goal.position, goal.tangent
        sample, why = self._state.fresh(time.monotonic())
        if sample is None:
            self._wait_for_robot(goal, why, _STATE_WAIT_S)
            return None
        jump = self._state.note_clock(self._now())
        if jump:
            self._new_time_base(jump)
        now, epoch, age = self._now(), self._epoch, sample.age(time.monotonic())
        measured = clip_measured(self.robot, sample.state)
        active = splice_or_measured(self._active, measured, now - self._clock_rate.steady_to_node(age))
        lead = splice_lead(self._p("replan_lead"), self._planning_s, self._clock_rate.rate)  # covers the planning
        still = self._state.still_for(time.monotonic()) >= self._clock_rate.node_to_steady(_STAND_HOLD_S)
        start, origin = replan.replan_start(active, measured, self.robot, now, lead,
                                            standing=still and stands(measured))
        if start is None:
            joint = int(np.argmax(np.abs(measured.qd)))
            self._wait_for_robot(goal, f"the robot moves on a motion the planner did not send "
                                       f"({self.robot.joint_names[joint]} at {abs(measured.qd[joint]):.2f} rad/s)",
                                 _STAND_WAIT_S)
            return None
        t_plan = time.monotonic()
        result = tj.plan_trajectory(self.robot, start, offset.points(position), offset.vectors(tangent), config,
                                    spheres, acceptance, self._lifts)
        self._planning_s = (self._planning_s + [time.monotonic() - t_plan])[-_PLANNING_MEMORY:]
        values = {**tj.result_values(result), "state_stamp_s": sample.stamp_ns * 1e-9, "state_age_s": age,
                  "spliced": float(origin is not None), "base_shift_m": offset.shift, "base_yaw_rad": offset.yaw,
                  **goal.extra}
        if epoch != self._epoch:  # a new time base while planning: plan again from the new state
            self._requeue(goal)
            return None
        if result.ok and origin is not None and not goal.late:
            off = late_join_offset(active, result.trajectory, origin, self._now())
            if off > LATE_JOIN_TOL:  # the lead has grown by this plan's time: the next one is on time
                goal.late, goal.note = True, (f"{goal.note} again (the first plan came {self._now() - origin:.2f} s "
                                              f"after its splice point, {off:.2f} rad off the running motion)")
                self._requeue(goal)
                return None
        note = f"{goal.note} from the joint state of {sample.stamp_ns * 1e-9:.3f} s ({age * 1e3:.0f} ms old)"
        note += "" if offset.is_identity else f", {offset.describe()}"
        if result.ok:
            late = 0.0 if origin is None else max(self._now() - origin, 0.0)
            traj = result.trajectory
            text = f"{note} ({result.motion}): {traj.duration:.2f} s through {traj.keyframes.shape[0] - 1} waypoints"
            text += f", spliced {late * 1e3:.0f} ms late" if late > 0.0 else ""
            self._publish(traj, result.goal_plan, goal_id, origin, position, tangent, offset, retry=goal.retry,
                          status=(OK, text, {**values, "outcome": "planned", "splice_late_s": late}))
        elif report_refusal:
            self._status(ERROR, f"refused ({result.reason_code}): {result.reason}", goal_id,
                         {**values, "outcome": "refused"})
        return result

    def _requeue(self, goal: _Goal) -> None:
        """Plan ``goal`` again next, unless a newer goal came meanwhile: then it is superseded."""
        with self._cv:
            if self._pending is None:
                self._pending = goal
            else:
                self._supersede(goal.goal_id, self._pending.goal_id)
            self._cv.notify()

    def _supersede(self, goal_id: str, newer_id: str) -> None:
        """Answer goal ``goal_id`` WARN superseded by ``newer_id`` (counted; logged at most once a second)."""
        self._policy.superseded += 1
        self._status(WARN, f"superseded by goal {newer_id}", goal_id, {"outcome": "superseded"}, True)

    def _wait_for_robot(self, goal: _Goal, why: str, limit_s: float) -> None:
        """No state to plan from yet (``why``: no fresh joint state; the robot moves on a motion
        the planner does not know). The goal waits, looked at again every _STAND_POLL_S, unless a
        newer goal came; refused ``no_state`` once it has waited ``limit_s`` (steady s)."""
        steady = time.monotonic()
        goal.waiting_since = steady if goal.waiting_since is None else goal.waiting_since
        if steady - goal.waiting_since >= limit_s:
            waited = f" (waited {steady - goal.waiting_since:.1f} s)" if steady > goal.waiting_since else ""
            self._status(ERROR, f"refused ({ReasonCode.NO_STATE}): {why}{waited}", goal.goal_id,
                         {"outcome": "refused", "reason_code": ReasonCode.NO_STATE})
            return
        self.get_logger().info(f"goal {goal.goal_id}: waiting for the robot: {why}", throttle_duration_sec=2.0)
        with self._cv:
            if self._pending is None:
                goal.not_before = steady + _STAND_POLL_S
                self._pending = goal
                self._cv.notify()
                return
            newer = self._pending.goal_id
        self._status(WARN, f"superseded by goal {newer} while waiting for the robot", goal.goal_id,
                     {"outcome": "superseded"})

    def _recheck(self) -> None:
        active, config, offset = self._active, self.config, self._offset()
        spheres = offset.spheres(list(self._spheres.values()))
        if not replan.needs_replan(self.acceptance, active, self._now(), spheres, config.avoidance):
            return
        result = self._plan(_Goal(active.goal_id, active.position, active.tangent, "replanned for new obstacles"),
                            False)
        if result is not None and not result.ok:
            start, origin = replan.replan_start(active, active.state_at_time(self._now()), self.robot, self._now(),
                                            self._p("replan_lead"))
            stop = replan.stop_trajectory(self.robot, start, config)
            verdict = replan.check_stop(self.acceptance, stop, spheres, config.check_dt)
            text = "" if verdict.ok else f"; the stop itself is not clear either ({verdict.code}: {verdict.message})"
            self._publish(stop, None, active.goal_id, origin, active.position, active.tangent, kind=STOP,
                          status=(ERROR, f"stopped: the running motion would hit an obstacle and replanning failed "
                                         f"({result.reason_code}: {result.reason}){text}",
                                  {**tj.result_values(result), "outcome": "stopped"}))

    def _publish(self, traj: tj.Trajectory, plan, goal_id: str, origin, position, tangent,
                 offset: BaseOffset | None = None, kind: str = GOAL, retry: bool = False,
                 status: tuple[str, str, dict] | None = None) -> None:
        """Send a trajectory (and the goal plan's backbone and markers, if given, planned in the
        frame of ``offset``, shown in the world), make it the active one and remember it for the
        executor's answers; its plan ``status`` (level, message, values) goes out first, so that
        a goal's statuses arrive in order (planned, then what the robot did). With
        ``execution = action`` it goes to the action server; none there within ``action_timeout``,
        or no answer to the goal: refused ``no_executor``, and nothing is taken as running.

        From a standing start (``origin`` None) it begins ``replan_lead`` s from now, like a
        splice: a trajectory stamped "now" arrives late, and the sim, having passed its first
        points, would have to join it on the move."""
        if self._action is not None:
            missing = self._action.ready(self._p("action_timeout"))
            if missing:
                level, text, values = status or (OK, "planned", {})
                self._status(ERROR, f"refused ({ReasonCode.NO_EXECUTOR}): {missing}; {text}", goal_id,
                             {**values, "outcome": "refused", "reason_code": ReasonCode.NO_EXECUTOR})
                return
        send_at = self._now() + self._p("replan_lead")
        spliced, origin = origin is not None, send_at if origin is None else origin
        previous = self._active
        out = outgoing(traj, origin, send_at, previous)  # a far splice carries the old motion up to it
        stamp_ns = self._ledger.stamp(round(out.start * 1e9))
        with self._cv:
            self._active = replan.ActiveTrajectory(origin, traj, goal_id, position, tangent)
            if spliced:  # until its origin the robot goes on with the motion it is spliced onto
                self._active = self._active.spliced_onto(previous)
            self._ledger.sent(SentTrajectory(stamp_ns, self._active, previous, kind, retry))
            if plan is None:  # a stop is not judged against the goal it gave up
                self._judged = self._active
            self._splice_due = origin
            self._splice_wait_until = time.monotonic() + _MAX_SPLICE_WAIT_S
            self._policy.committed(time.monotonic())
        if status is not None:
            self._status(status[0], status[1], goal_id, {**status[2], "trajectory_stamp_s": stamp_ns * 1e-9})
        msg = joint_trajectory_to_msg(self.robot.joint_names, out.times, out.q, out.qd, out.qdd, stamp_ns)
        if self._action is None:
            self._trajectory_pub.publish(msg)
        else:
            unanswered = self._action.send(msg, stamp_ns, self._p("action_timeout"))
            if unanswered:
                self._not_executed(stamp_ns, goal_id, unanswered)
                return
        if plan is not None and plan.backbone is not None:
            world = (offset or BaseOffset()).points_to_world
            polyline = world(tj.backbone_polyline(plan.backbone))
            self._backbone_pub.publish(path_to_msg(polyline, stamp_ns))
            self._markers_pub.publish(plan_markers_to_msg(world(plan.backbone.control_points), polyline,
                                                          world(plan.link_points), stamp_ns))

    def _not_executed(self, stamp_ns: int, goal_id: str, why: str) -> None:
        """A trajectory sent through the action that its server did not answer: refused
        ``no_executor``; the robot goes on with what it followed before (the ledger's refusal)."""
        with self._cv:
            answer = self._ledger.answer(REFUSED, stamp_ns, self._active, why)
            if answer is not None and answer.changed:
                self._active, self._splice_due = answer.following, -np.inf
        self._status(ERROR, f"refused ({ReasonCode.NO_EXECUTOR}): {why}", goal_id, {
            "outcome": "refused", "reason_code": ReasonCode.NO_EXECUTOR, "trajectory_stamp_s": stamp_ns * 1e-9})

    def destroy_node(self) -> None:
        with self._cv:
            self._running = False
            self._cv.notify()
        self._worker.join(timeout=5.0)
        if self._action is not None:
            self._action.destroy()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    keep_freed_memory()  # a flat footprint over a long run (memory.py: the measured swing)
    spin_node(PlannerNode, NODE_NAME, args, PARAMETERS)


if __name__ == "__main__":
    main()
