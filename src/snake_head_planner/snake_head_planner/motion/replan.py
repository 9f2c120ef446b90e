"""Replanning while a trajectory runs: where a new trajectory starts, whether new obstacles
make the running one unacceptable, and the stop when replanning fails.

Goals while moving: :func:`replan_start` picks the state where the robot will be (on the
active trajectory ``lead`` seconds ahead) so that the new trajectory starts with the old
one's position, velocity and acceleration. Obstacle changes: :func:`needs_replan` judges the
rest of the running trajectory with the acceptance's obstacle clearance;
:func:`stop_trajectory` brings the robot to rest when no new plan avoids them.

Units: rad, rad/s, rad/s², seconds (clock times on the planner's clock), metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.judge.acceptance import Acceptance, Verdict
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, Vec3
from snake_head_planner.motion.timing import (
    MIN_SEGMENT,
    MotionState,
    Trajectory,
    sample_output,
    time_for_limits,
    with_breakpoints,
)

# A start state faster than this many times the velocity limit is refused (a flung robot),
# never smoothed over.
START_SPEED_FACTOR = 1.5
# rad/s: a robot whose measured joints all move slower than this stands (the loop settling after
# a motion: up to 0.1 rad/s on a base joint 0.3 s after its end; held joints 2.5-5 mrad/s of
# noise). A standing start from a reference moving this slowly asks the receiver's catch-up
# over replan_lead for a few mrad, well inside its rate limits.
STANDING_SPEED = 0.1


def stands(state: MotionState) -> bool:
    """Whether the measured ``state`` says the robot stands (every joint below
    :data:`STANDING_SPEED`)."""
    return float(np.abs(state.qd).max()) <= STANDING_SPEED


def too_fast_joint(robot: Robot, qd: FloatArray) -> int | None:
    """Index of the fastest joint of ``qd`` (16,) rad/s when it moves faster than
    :data:`START_SPEED_FACTOR` x the velocity limit (a state to refuse), else None."""
    j = int(np.argmax(np.abs(qd)))
    return j if abs(qd[j]) > START_SPEED_FACTOR * robot.velocity_limit else None


def rest_state(robot: Robot) -> MotionState:
    """The rest configuration of ``config/robot.yaml`` at rest."""
    return MotionState.at_rest(rest_joint_positions(robot))


@dataclass(frozen=True)
class ActiveTrajectory:
    """A trajectory being executed: ``origin`` is the clock time (s) of its t = 0; ``before``
    the motion it was spliced onto, which the robot follows until ``origin`` (None: it stands
    on the start until then)."""

    origin: float
    trajectory: Trajectory
    goal_id: str
    position: Vec3
    tangent: Vec3
    before: ActiveTrajectory | None = None

    @property
    def end(self) -> float:
        return self.origin + self.trajectory.duration

    def state_at_time(self, clock: float) -> MotionState:
        """The state at clock time ``clock`` (s): the motion spliced onto (or the start) before
        ``origin``, the end after."""
        if clock < self.origin and self.before is not None:
            return self.before.state_at_time(clock)
        return self.trajectory.state_at(min(max(clock - self.origin, 0.0), self.trajectory.duration))

    def spliced_onto(self, previous: ActiveTrajectory | None) -> ActiveTrajectory:
        """This trajectory continuing ``previous`` until its origin (only one motion back is
        kept: before ``previous``'s own origin nothing is asked of it any more)."""
        if previous is None:
            return self
        return replace(self, before=replace(previous, before=None))


def replan_start(
    active: ActiveTrajectory | None, measured: MotionState | None, robot: Robot, now: float, lead: float,
    standing: bool | None = None,
) -> tuple[MotionState | None, float | None]:
    """Where a new trajectory starts: ``(state, clock time of its t = 0 or None)``, or
    ``(None, None)`` when there is no state the robot will surely be in.

    While the active trajectory still moves at ``now + lead`` s the new one starts there, on
    it (position, velocity and acceleration continuous), and must begin at that clock time.
    Otherwise it starts at rest where the robot holds. On the planner's own trajectory that is
    its last point, the receiver's hold reference (a JTC holds the last point), from the clock
    time it gets there (``active.end``; whenever it is sent once that has passed: None), so the
    new motion begins exactly on the reference: sent to begin earlier it cut the running
    motion short (the sim refused 4-11 rad/s), and from the measured positions the tracking
    error made a trajectory delivered late under load jump (700 rad/s^2). Without one (a
    restarted planner or sim) it is the measured positions at rest (the rest configuration
    when none has arrived) — but only while the measured velocities say it stands
    (:func:`stands`): the measured velocity of a standing robot is the loop settling (0.1 rad/s
    seen on a base joint 0.3 s after a motion ended), and carried into the new trajectory it
    sank a resting link 0.13-0.16 mm into the ground. A robot that moves on a trajectory the
    planner does not know (it refused the planner's, or another node sent one) has no start
    the planner can name: ``(None, None)``, plan once it stands. A measured speed above
    ``START_SPEED_FACTOR`` x the limit is kept, for the planner to refuse (a flung robot).
    ``lead`` must cover planning and delivery. ``standing`` overrides :func:`stands` with what
    the caller knows of the robot's recent past (a motion passes slowly through its keyframes:
    one slow sample is not a robot that stands).
    """
    switch = now + lead
    if active is not None and switch < active.end:
        return active.state_at_time(switch), switch
    if measured is None:
        return rest_state(robot), None
    if too_fast_joint(robot, measured.qd) is not None:
        return measured, None
    if active is not None:  # it ends before the switch: start on its last point, once it is there
        return MotionState.at_rest(active.trajectory.positions[-1]), (active.end if active.end > now else None)
    if not (stands(measured) if standing is None else standing):
        return None, None
    return MotionState.at_rest(measured.q), None


# A splice lies this many times the longest recent planning time ahead, at least (a splice
# planned later than its start is refused by the sim and the goal lost).
LEAD_FACTOR = 1.5
PREFIX_DT = 0.05  # s, spacing of the old motion's points sent ahead of a far splice
_MIN_GAP = 1e-3  # s, shortest interval between two points sent (far above the nanosecond stamps)


def splice_lead(replan_lead: float, planning_times: Sequence[float], clock_rate: float = 1.0) -> float:
    """s of the node clock ahead of now that a new goal splices onto the running trajectory:
    ``replan_lead``, or :data:`LEAD_FACTOR` x the longest recent planning time when plans took
    longer (a joint-space plan takes 1-3 s). ``planning_times`` are steady seconds, turned into
    node-clock seconds at ``clock_rate`` (node s per steady s, :class:`~snake_head_planner.node.clocks.ClockRate`): at
    a real-time factor of 3 one second of planning lets three of sim time pass."""
    return max(replan_lead, LEAD_FACTOR * max(planning_times, default=0.0) * clock_rate)


@dataclass(frozen=True)
class Outgoing:
    """The points of a trajectory message: ``start`` (clock s of time_from_start 0), ``times``
    (N,) s from it, ``q``, ``qd``, ``qdd`` (N, 16)."""

    start: float
    times: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray


def outgoing(traj: Trajectory, origin: float, send_at: float, previous: ActiveTrajectory | None,
             dt: float = PREFIX_DT) -> Outgoing:
    """The message for ``traj`` starting at clock time ``origin``, sent to arrive by ``send_at``.

    A receiver replaces its trajectory on arrival (as ros2_controllers' JTC does), so a splice
    further ahead than ``send_at`` + ``dt`` (a long plan) carries the old motion (``previous``)
    up to it, sampled every ``dt`` s from ``send_at`` and at its spline's breakpoints (so that
    the receiver's quintic between points is that spline), and the new one after it; otherwise
    the message is ``traj`` itself from ``origin``.
    """
    times, q, qd, qdd = traj.times, traj.positions, traj.velocities, traj.accelerations
    if previous is None or origin <= send_at + dt:
        return Outgoing(origin, times, q, qd, qdd)
    t_old = np.arange(send_at, origin - 0.5 * dt, dt)
    breaks = previous.origin + np.asarray(previous.trajectory.spline.x, dtype=float)
    breaks = breaks[(breaks > send_at + _MIN_GAP) & (breaks < origin - _MIN_GAP)]
    t_old = with_breakpoints(t_old, breaks, 0.25 * dt)
    old = [previous.state_at_time(t) for t in t_old]
    return Outgoing(
        send_at, np.concatenate((t_old - send_at, times + (origin - send_at))),
        np.vstack([[s.q for s in old], q]), np.vstack([[s.qd for s in old], qd]),
        np.vstack([[s.qdd for s in old], qdd]),
    )


def remaining_clearance(acceptance: Acceptance, active: ActiveTrajectory, now: float, spheres: FloatArray,
                        dt: float = 0.02) -> float:
    """Smallest d_min (m) of the active trajectory from ``now`` to its end; +inf without spheres."""
    t = np.arange(max(now - active.origin, 0.0), active.trajectory.duration + dt, dt)
    t = np.minimum(t, active.trajectory.duration)
    q = active.trajectory.spline(t)
    return float(acceptance.d_min(link_frames(acceptance.robot, q), spheres).min())


def needs_replan(acceptance: Acceptance, active: ActiveTrajectory | None, now: float, spheres, avoidance: bool) -> bool:
    """Whether a new obstacle set makes the rest of the running trajectory unacceptable
    (d_min at or below the acceptance's obstacle clearance); never without ``avoidance``."""
    if active is None or now >= active.end or not avoidance:
        return False
    return not acceptance.obstacle_ok(remaining_clearance(acceptance, active, now, spheres))


def stop_trajectory(robot: Robot, start: MotionState, config) -> Trajectory:
    """Come to rest from ``start`` as fast as the rate limits of ``config`` allow.

    The stop point is where the current speed carries the joints in half the braking time,
    clipped to the joint limits. Judge it with :func:`check_stop` (it is the least bad motion
    when it fails too: the running one is worse).
    """
    brake = max(MIN_SEGMENT, 2.0 * float(np.abs(start.qd).max()) / config.joint_acceleration_limit)
    target = np.clip(start.q + 0.5 * brake * start.qd, robot.lower_limits, robot.upper_limits)
    points = np.array([start.q, target])
    spline, durations = time_for_limits(points, np.array([brake]), start, config)
    return sample_output(spline, np.concatenate(([0.0], np.cumsum(durations))), config, points)


def check_stop(acceptance: Acceptance, stop: Trajectory, spheres, dt: float) -> Verdict:
    """The acceptance's motion check of a stop trajectory, every ``dt`` s."""
    t = np.append(np.arange(0.0, stop.duration, dt), stop.duration)
    return acceptance.motion(t, stop.spline(t), spheres)

