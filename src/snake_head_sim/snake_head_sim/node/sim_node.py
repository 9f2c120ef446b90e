"""``sim_node``: the pybullet simulation of the snake as a ROS 2 node (SPEC §4).

An adapter around :class:`~snake_head_sim.core.simulation.Simulation`: parameters from
``config/sim.yaml``, trajectories and obstacles in, joint states, stability, ZMP, support
polygon, min obstacle distance (only while there are obstacles), the link boxes for viewers
(``robot_markers``, a wall-clock timer), physics watchdog trips (``sim_status``, DiagnosticStatus
ERROR, one ERROR log line each), what it did with each trajectory (``sim_status``: execution events
accepted / refused / executed / aborted, :mod:`snake_head_msgs_py.execution_event`) and ``/clock`` out. A
wall-clock timer asks a :class:`~snake_head_sim.core.pacer.StepPacer` how many fixed physics
steps are due and runs them; each output is read at the step its rate falls on and stamped with
that step's sim time, and the tick's readings are sent together when its steps are done.
Topic names are relative (:func:`snake_head_msgs_py.topics.relative`), and so are the services
``~/reset``, ``~/pause`` and the ``follow_joint_trajectory`` action: ``--ros-args -r
__ns:=/robot1`` puts the whole sim under ``/robot1``; ``/clock``, ``/tf`` and ``/diagnostics``
stay global.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PolygonStamped, PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from snake_head_msgs_py import (
    StabilityReport,
    apply_obstacle_markers,
    clock_msg,
    declare_parameters,
    joint_trajectory_from_cdr,
    qos,
    topics,
)
from snake_head_msgs_py.diagnostics import ERROR, OK, STALE, WARN, DiagnosticsCadence, Health
from snake_head_msgs_py.execution_event import ExecutionEvent, execution_event_to_msg
from snake_head_msgs_py.raw import marker_array_fault, trajectory_fault, trajectory_size
from snake_head_msgs_py.serialized import (
    BasePoseBytes,
    JointStateBytes,
    PointBytes,
    PolygonBytes,
    RobotMarkersBytes,
    SnakeTfBytes,
    StabilityBytes,
)
from snake_head_planner.model.frames import link_frame_ids
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.model.robot import load_robot
from snake_head_planner.node.node_main import spin_node
from snake_head_planner.node.throttle import RefusalThrottle, code_of, suppressed_note
from snake_head_sim.core.pacer import StepPacer
from snake_head_sim.core.simulation import ABORTED, ACCEPTED, EXECUTED, REFUSED, Simulation
from snake_head_sim.core.stability_window import StabilitySample
from snake_head_sim.core.urdf import robot_urdf
from snake_head_sim.node.sim_params import NODE_NAME, PARAMETERS, node_config
from snake_head_sim.node.trajectory_action import TrajectoryActionServer

_POLYGON_REFRESH_NS = 1_000_000_000  # ns sim, longest gap between support polygon messages
# s, wall period of the stepping timer: at real-time factor 1 a tick runs 5 steps (an executor
# turn costs far more than one physics step); an overdue timer fires at once, so factor 0
# runs flat out while callbacks still get their turn between ticks.
_TICK_S = 5e-3
# s, wall time a tick steps at most (at a real-time factor > 0) before it publishes what it
# captured and lets the other callbacks run: 100 steps (max_steps_per_tick) take 50-90 ms at
# 0.5-0.9 ms a step (more while many links touch the ground), and a tick's joint states go out
# only at its end
_TICK_BUDGET_S = 0.02
_DIAGNOSTICS_CHECK_S = 0.1  # steady s between looks at the health (sent at 1 Hz and on change)


class SimNode(Node):
    """pybullet simulation node; see the module docstring and config/sim.yaml."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        cfg = node_config(declare_parameters(self, PARAMETERS))
        self._cfg = cfg
        self._robot = load_robot(cfg.robot_file or None)
        q0 = np.array(cfg.initial_joint_positions) if cfg.initial_joint_positions else None
        self._sim = Simulation(self._robot, cfg.sim, q0=q0)
        self._spheres: dict = {}
        self._polygon_sent: tuple[int, np.ndarray] | None = None  # (stamp ns, vertices) last sent
        name = topics.relative  # resolved in the node's namespace (-r __ns:=/robot1); /clock, /tf stay global
        self._pub_joints = self.create_publisher(JointState, name(topics.JOINT_STATES), qos.JOINT_STATES_QOS)
        self._pub_stability = self.create_publisher(Float64MultiArray, name(topics.STABILITY), qos.STABILITY_QOS)
        self._pub_zmp = self.create_publisher(PointStamped, name(topics.ZMP), qos.ZMP_QOS)
        self._pub_polygon = self.create_publisher(PolygonStamped, name(topics.SUPPORT_POLYGON),
                                                  qos.SUPPORT_POLYGON_QOS)
        self._pub_distance = self.create_publisher(Float64, name(topics.MIN_OBSTACLE_DISTANCE),
                                                   qos.MIN_OBSTACLE_DISTANCE_QOS)
        self._pub_clock = self.create_publisher(Clock, name(topics.CLOCK), qos.CLOCK_QOS)
        self._pub_markers = self.create_publisher(MarkerArray, name(topics.ROBOT_MARKERS), qos.ROBOT_MARKERS_QOS)
        self._pub_base = self.create_publisher(PoseStamped, name(topics.BASE_POSE), qos.BASE_POSE_QOS)
        self._pub_tf = self.create_publisher(TFMessage, name(topics.TF), qos.TF_QOS)
        # the frequent messages go out as bytes rewritten in place (snake_head_msgs_py.serialized)
        self._encode_joints = JointStateBytes(self._robot.joint_names)
        self._encode_base = BasePoseBytes(cfg.frame_id)
        self._encode_markers = RobotMarkersBytes(self._robot.link_lengths, self._robot.section, cfg.frame_id,
                                                 n_base_links=self._robot.n_base_links,
                                                 ground_z=self._robot.ground_z)
        self._encode_stability, self._encode_zmp = StabilityBytes(), PointBytes(cfg.frame_id)
        self._encode_polygon = PolygonBytes(cfg.frame_id)
        self._encode_tf = SnakeTfBytes(link_frame_ids(self._robot.link_names, cfg.frame_prefix),
                                       self._robot.link_lengths, self._robot.joint_axes, cfg.frame_id)
        self.create_publisher(String, name(topics.ROBOT_DESCRIPTION), qos.ROBOT_DESCRIPTION_QOS).publish(
            String(data=robot_urdf(self._robot)))
        self._last_stability: StabilitySample | None = None
        self._pub_status = self.create_publisher(DiagnosticStatus, name(topics.SIM_STATUS), qos.SIM_STATUS_QOS)
        # serialized: the sizes are read before anything is decoded (snake_head_msgs_py.raw)
        self.create_subscription(JointTrajectory, name(topics.JOINT_TRAJECTORY), self._on_trajectory,
                                 qos.JOINT_TRAJECTORY_QOS, raw=True)
        self.create_subscription(MarkerArray, name(topics.OBSTACLES), self._on_obstacles, qos.OBSTACLES_QOS, raw=True)
        self._throttle = RefusalThrottle()
        self._output_periods = [cfg.clock_every, cfg.joint_state_every, cfg.obstacle_distance_every]
        if cfg.sim.stability_period:
            self._output_periods.append(cfg.sim.stability_period)
        self._next_output = 0
        self._clock_stamps: list[int] = []
        self._joint_samples: list = []
        self._distance_snapshots: list = []
        self._pacer = StepPacer(cfg.sim.world.time_step, cfg.real_time_factor, cfg.max_steps_per_tick, time.monotonic())
        self._lag_events = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._paused = False
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self._action = TrajectoryActionServer(self, self._sim, self._robot.joint_names, cfg.max_trajectory_points)
        self.create_timer(_TICK_S, self._tick)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        self._cadence = DiagnosticsCadence()
        # status names on the global /diagnostics: "sim_node: ..." in /, "robot1/sim_node: ..." in /robot1
        self._health_name = self.get_fully_qualified_name().lstrip("/")
        self._counts = {ACCEPTED: 0, REFUSED: 0, EXECUTED: 0, ABORTED: 0}
        self._rate_mark = (time.monotonic(), 0)  # steady s, sim ns at the last diagnostics
        self._trips_mark, self._rtf = 0, float("nan")
        self.create_timer(_DIAGNOSTICS_CHECK_S, self._publish_diagnostics,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        if cfg.robot_markers_rate > 0.0:
            self.create_timer(1.0 / cfg.robot_markers_rate, self._publish_markers)
        self._capture_outputs()  # t = 0: the clock and the initial state
        self._publish_captured()
        self.get_logger().info(
            f"simulating {self._robot.name} at {1.0 / cfg.sim.world.time_step:.0f} Hz, real-time factor "
            f"{cfg.real_time_factor:g}, {'GUI' if cfg.sim.world.gui else 'DIRECT'}"
        )

    def destroy_node(self) -> None:
        self._action.destroy()
        self._sim.close()
        super().destroy_node()

    # ---- callbacks ----------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == "real_time_factor":
                self._pacer.set_real_time_factor(float(p.value), time.monotonic())
        return SetParametersResult(successful=True)

    def _on_trajectory(self, data: bytes) -> None:
        """A serialized trajectory: over the caps it is refused unread; else read into arrays and judged."""
        fault = trajectory_fault(data, self._cfg.max_trajectory_points, self._robot.n_joints)
        try:
            if fault:
                raise ValueError(fault)
            trajectory = joint_trajectory_from_cdr(data)  # arrays from the bytes: no message built
        except ValueError as exc:  # not decodable: never seen by the sim
            stamp = _raw_stamp_ns(data)
            self._publish_event(ExecutionEvent(REFUSED, max(stamp, 0), self._sim.time_ns,
                                               f"rejected joint trajectory, holding on: {exc}"), ReasonCode.BAD_INPUT)
            return
        try:
            self._sim.accept_trajectory(trajectory.joint_names, trajectory.times_s, trajectory.positions,
                                        trajectory.velocities, trajectory.accelerations, trajectory.stamp_ns)
        except ValueError:
            pass  # the simulation's refused event says why
        self._publish_events()

    def on_action_events(self) -> None:
        """The action server changed what the simulation follows: its events go out now."""
        self._publish_events()

    def _publish_events(self) -> None:
        for e in self._sim.drain_events():
            self._action.on_event(e)
            self._publish_event(ExecutionEvent(e.event, e.trajectory_stamp_ns, e.stamp_ns, e.message, e.start_ns,
                                               e.end_ns, e.late_s), e.code)

    def _publish_event(self, event: ExecutionEvent, code: ReasonCode | str = ReasonCode.OK) -> None:
        """One execution event on sim_status (every one: the planner counts on each answer), and
        its log line; refusals throttled by their reason ``code`` (:mod:`snake_head_planner.node.throttle`)."""
        self._counts[event.event] = self._counts.get(event.event, 0) + 1
        self._pub_status.publish(execution_event_to_msg(event, NODE_NAME))
        text = f"trajectory {event.trajectory_stamp_ns * 1e-9:.3f} s {event.event}: {event.message}"
        if event.event == REFUSED:
            self._refusal("joint trajectories", code or ReasonCode.BAD_INPUT, event.message)
        elif event.event == ACCEPTED:
            self.get_logger().info(event.message)
        elif event.event == ABORTED:
            self.get_logger().info(text)
        else:
            self.get_logger().debug(text)

    def _refusal(self, stream: str, code: ReasonCode | str, text: str) -> None:
        """One WARN line for a refused message of ``stream``, at most one a second for each
        (stream, reason code), saying how many were left out since the last."""
        suppressed = self._throttle.offer(stream, code, time.monotonic())
        if suppressed is not None:
            self.get_logger().warning(f"{text}{suppressed_note(suppressed)}")

    def _on_obstacles(self, data: bytes) -> None:
        """A serialized obstacle set: over the cap it is refused unread; else applied whole or not at all."""
        fault = marker_array_fault(data, self._sim.acceptance.max_obstacles)
        try:
            if fault:
                raise ValueError(fault)
            spheres = apply_obstacle_markers(self._spheres, deserialize_message(data, MarkerArray), self._cfg.frame_id)
            self._sim.set_obstacles({i: (s.centre, s.radius) for i, s in spheres.items()})
        except Exception as exc:  # noqa: BLE001 - rclpy raises its own types for bytes it cannot read
            self._refusal("obstacles", code_of(exc), f"ignored obstacle markers, keeping the previous "
                          f"{len(self._spheres)}: {exc}")
            return
        changed = len(spheres) != len(self._spheres)
        self._spheres = spheres
        text = f"{len(self._spheres)} sphere obstacle(s) in the world"
        # moving spheres send a set every 0.1 s: a line when the count changes, at most one a second;
        # a change left out is told with the count of a later set
        now, key = time.monotonic(), ("obstacle set", ReasonCode.OK)
        told_late = self._throttle.suppressed(*key) > 0 and self._throttle.due(*key, now)
        suppressed = self._throttle.offer(*key, now) if changed or told_late else None
        if suppressed is not None:
            self.get_logger().info(f"{text}{suppressed_note(suppressed, 'more changes')}")
        else:
            self.get_logger().debug(text)

    def _on_reset(self, _request, response):
        """``~/reset`` (std_srvs/Trigger): the robot back where it started, at rest."""
        taken_out = self._sim.reset()
        self._publish_events()
        response.success = True
        response.message = f"reset to the initial state at t = {self._sim.time:.3f} s"
        if taken_out:
            response.message += f"; sphere(s) {', '.join(map(str, taken_out))} overlapping it taken out of the world"
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        """``~/pause`` (std_srvs/SetBool): true stops stepping (sim time and /clock stand still,
        nothing is published but the health), false goes on from there."""
        if bool(request.data) != self._paused:
            self._paused = bool(request.data)
            if not self._paused:  # the schedule starts again now: no backlog of the pause
                self._pacer.set_real_time_factor(self._pacer.real_time_factor, time.monotonic())
            self.get_logger().info(f"{'paused' if self._paused else 'resumed'} at t = {self._sim.time:.3f} s")
        response.success = True
        response.message = f"{'paused' if self._paused else 'running'} at t = {self._sim.time:.3f} s"
        return response

    def _tick(self) -> None:
        if self._paused:
            return
        n = self._pacer.due(time.monotonic())
        sim = self._sim
        # flat out (factor 0) a tick runs its max_steps_per_tick: throughput before latency
        deadline = time.perf_counter() + _TICK_BUDGET_S if self._pacer.real_time_factor > 0.0 else math.inf
        done = 0
        while done < n:
            sim.step()
            done += 1
            if sim.steps >= self._next_output:
                self._capture_outputs()
            if time.perf_counter() >= deadline:
                break  # the rest is due at the next tick: the outputs and callbacks go first
        self._pacer.done(done)
        self._publish_captured()
        self._publish_events()
        self._action.tick()
        for event in sim.watchdog.drain():
            self._report_watchdog(event)
        if self._pacer.lag_events != self._lag_events:
            self._lag_events = self._pacer.lag_events
            self.get_logger().warning(
                f"simulation cannot keep real-time factor {self._pacer.real_time_factor:g}: dropped its backlog",
                throttle_duration_sec=5.0,
            )

    def _report_watchdog(self, event) -> None:
        text = (f"physics watchdog at t = {event.stamp_ns * 1e-9:.3f} s: {event.reason}; reset the robot to its "
                f"last sane state at rest and dropped the trajectory")
        self.get_logger().error(text)
        values = {"stamp_ns": str(event.stamp_ns), "trips": str(self._sim.watchdog.trips),
                  "reset_to": " ".join(f"{v:.6f}" for v in event.reset_to)}
        self._pub_status.publish(DiagnosticStatus(level=DiagnosticStatus.ERROR, name=NODE_NAME, message=text,
                                                  values=[KeyValue(key=k, value=v) for k, v in values.items()]))

    # ---- /diagnostics --------------------------------------------------------------------
    def _healths(self, now: float) -> list[Health]:
        """Physics (rate, watchdog), execution and stability, as :mod:`snake_head_msgs_py.diagnostics`."""
        sim, pacer = self._sim, self._pacer
        wall, sim_ns = self._rate_mark
        if now - wall >= 0.5:
            self._rtf = (sim.time_ns - sim_ns) * 1e-9 / (now - wall)
            self._rate_mark = (now, sim.time_ns)
        wanted, trips = pacer.real_time_factor, sim.watchdog.trips
        level, message = OK, f"running at {self._rtf:.2f}x real time (requested {wanted:g})"
        if wanted > 0.0 and self._rtf < 0.8 * wanted:
            level = WARN
        if trips > self._trips_mark:
            level, message = ERROR, f"{trips - self._trips_mark} physics watchdog trip(s): {message}"
        physics = Health(f"{self._health_name}: physics", level, message, {
            "requested real-time factor": wanted, "real-time factor": self._rtf, "sim time s": sim.time,
            "steps": sim.steps, "watchdog trips": trips, "spheres in the physics": len(sim.physical_sphere_ids)})
        following = sim.following_ns
        execution = Health(f"{self._health_name}: execution", OK,
                           "holding" if following is None else f"following trajectory {following * 1e-9:.3f} s",
                           {f"trajectories {k}": v for k, v in self._counts.items()})
        s = self._last_stability
        if s is None:
            stability = Health(f"{self._health_name}: stability", STALE, "no stability sample yet")
        else:
            stability = Health(f"{self._health_name}: stability", OK if s.stable else WARN,
                               "stable" if s.stable else "the ZMP is outside the support polygon",
                               {"zmp margin m": s.zmp_margin, "com margin m": s.com_margin,
                                "sample stamp s": s.stamp_ns * 1e-9})
        return [physics, execution, stability]

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        if self._cadence.offer(self._pub_diagnostics.publish, self._healths(now), now,
                               self.get_clock().now().nanoseconds, self._robot.name):
            self._trips_mark = self._sim.watchdog.trips

    # ---- outputs ------------------------------------------------------------------------
    def _capture_outputs(self) -> None:
        """Take the readings due at this step (cheap); :meth:`_publish_captured` sends them.

        Between physics steps only pybullet is read; decoding, the stability numbers and the
        messages are done once per tick, and /clock needs one message per tick.
        """
        cfg, sim = self._cfg, self._sim
        steps, stamp = sim.steps, sim.time_ns
        self._next_output = min((steps // k + 1) * k for k in self._output_periods)
        if steps % cfg.clock_every == 0:
            self._clock_stamps.append(stamp)
        if steps % cfg.joint_state_every == 0:
            self._joint_samples.append((stamp, sim.joint_states(), sim.world.base_frame()))
        if self._spheres and steps % cfg.obstacle_distance_every == 0:
            self._distance_snapshots.append(sim.link_snapshot())

    def _publish_captured(self) -> None:
        """Send the readings of the last tick, /clock last: every message stamped up to a clock
        value has been sent when that clock value is."""
        for stamp, js, base in self._joint_samples:
            self._pub_joints.publish(self._encode_joints(js.positions, js.velocities, js.efforts, stamp))
            self._pub_base.publish(self._encode_base(base, stamp))
            try:
                self._pub_tf.publish(self._encode_tf(js.positions, base, stamp))
            except ValueError as exc:  # a state the watchdog resets on the next step
                self.get_logger().error(f"no TF for this joint state: {exc}", throttle_duration_sec=2.0)
        # A free fall (Mg + dP_z/dt ~ 0) or a blown-up simulation has no ZMP: say so and go on
        samples = self._sim.stability_samples()
        if self._sim.stability_errors:
            self.get_logger().error(f"{len(self._sim.stability_errors)} stability window(s) without a sample this "
                                    f"tick: {self._sim.stability_errors[0]}", throttle_duration_sec=2.0)
        for sample in samples:
            try:
                self._publish_stability(sample)
            except ValueError as exc:
                self.get_logger().error(f"stability sample not published: {exc}", throttle_duration_sec=2.0)
        for snapshot in self._distance_snapshots:
            distance = self._sim.min_obstacle_distance(snapshot)
            if distance is not None:
                self._pub_distance.publish(Float64(data=distance))
        if self._clock_stamps:
            # Only the newest: a burst arrives at one wall instant, and /clock readers keep
            # the last message only (keep-last 1), so the earlier ones would change nothing.
            self._pub_clock.publish(clock_msg(self._clock_stamps[-1]))
        self._clock_stamps, self._joint_samples, self._distance_snapshots = [], [], []

    def _publish_markers(self) -> None:
        """The link boxes now, with the newest ZMP and support polygon, stamped with sim time."""
        s = self._last_stability
        self._pub_markers.publish(self._encode_markers(
            self._sim.link_motion().frames, self._sim.time_ns, zmp=None if s is None else s.zmp,
            support_polygon=None if s is None else s.support_polygon,
        ))

    def _publish_stability(self, s: StabilitySample) -> None:
        self._last_stability = s
        report = StabilityReport(
            stamp_ns=s.stamp_ns, zmp=s.zmp, com=s.com, zmp_margin=s.zmp_margin, com_margin=s.com_margin,
            stable=s.stable, support_polygon=s.support_polygon, cop=s.cop, cop_margin=s.cop_margin,
            contact_polygon=s.contact_polygon,
        )
        z = self._robot.ground_z
        self._pub_stability.publish(self._encode_stability(report))
        self._pub_zmp.publish(self._encode_zmp((s.zmp[0], s.zmp[1], z), s.stamp_ns))
        # The polygon changes only when ground points move (the simulation hands out the same
        # array until they do): send it then, and every _POLYGON_REFRESH_NS for late viewers.
        changed = self._polygon_sent is None or self._polygon_sent[1] is not s.support_polygon
        if changed or s.stamp_ns - self._polygon_sent[0] >= _POLYGON_REFRESH_NS:
            self._pub_polygon.publish(self._encode_polygon(s.support_polygon, s.stamp_ns, z=z))
            self._polygon_sent = (s.stamp_ns, s.support_polygon)


def _raw_stamp_ns(data: bytes) -> int:
    """The header stamp (ns) of a serialized trajectory, 0 where the bytes have none."""
    try:
        return trajectory_size(data, 0).stamp_ns
    except ValueError:
        return 0


def main(args: list[str] | None = None) -> None:
    spin_node(SimNode, NODE_NAME, args, PARAMETERS)


if __name__ == "__main__":
    main()
