"""Joint trajectories that raise the head: from the current state to a goal head pose.

The planner node's core (no ROS). :func:`plan_trajectory` works in stages, each in its module:

1. **Goal** (:func:`~snake_head_planner.motion.plan.plan_head_pose`): the goal configuration, judged by the trajectory's
   :class:`~snake_head_planner.judge.acceptance.Acceptance` (centre of mass ``zmp_margin`` inside the support
   polygon, obstacle clearance).
2. **Head path and keyframes** (:mod:`~snake_head_planner.motion.head_path`): a straight head path from the start's
   head pose, a planned and judged configuration every few centimetres (Fig. 21).
3. **Time parameterization** (:mod:`~snake_head_planner.motion.timing`): a C², shape-preserving piecewise quintic
   through the keyframes, stretched until the joint rate limits hold at their exact peaks,
   then slowed down where the planned ZMP would leave the support polygon.
4. **Dense check** (:meth:`~snake_head_planner.judge.acceptance.Acceptance.motion`) of the final timing every
   ``check_dt``: joint limits, self-collision, ground, obstacles.

The support polygon is the convex hull of every chain point resting on the ground (the base
joints of Eq. (25) plus the tail and any upper joint still lying flat): the rest
configuration has its upper part on the ground beyond the base polygon of Eq. (25), which
alone would call the robot at rest unstable.

Replanning while moving (where a new trajectory starts, obstacle changes, stopping) is
:mod:`~snake_head_planner.motion.replan`.

Units: rad, rad/s, rad/s², seconds, metres; world frame (z up, base centre line in z = 0).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import Backbone
from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge import ground_contact
from snake_head_planner.judge.acceptance import Acceptance, Verdict, as_sphere_array, start_penetration
from snake_head_planner.judge.joint_checks import (
    Budget,
    Guarded,
    MotionChecks,
    default_moving_joints,
    motion_checks,
    motion_step,
)
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.param_spec import defaults
from snake_head_planner.model.reasons import Outcome, ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import CONTACT_ACCELERATION_SHARE, HEAD_ANGLE_TOLERANCE, HEAD_TOLERANCE
from snake_head_planner.model.types import FloatArray, Points
from snake_head_planner.motion.head_path import plan_keyframe, plan_keyframes
from snake_head_planner.motion.joint_space import JointPathInfo, check_planning_work, plan_joint_motion
from snake_head_planner.motion.lift import LiftCache, lift_path
from snake_head_planner.motion.plan import Plan, PlanOptions
from snake_head_planner.motion.planner_params import PARAMETERS
from snake_head_planner.motion.replan import (
    START_SPEED_FACTOR,
    rest_state,
    too_fast_joint,
)
from snake_head_planner.motion.timing import ZMP_OVERSAMPLE, MotionState, Timed, Trajectory, sample_output, time_for_zmp

HEAD_PATH, JOINT_SPACE = "head_path", "joint_space"  # the two motions of a trajectory
# Refusals of the head path that a joint-space path may avoid (a bad goal or timing does not go away)
_JOINT_SPACE_CODES = (ReasonCode.UNSTABLE, ReasonCode.GROUND, ReasonCode.SELF_COLLISION, ReasonCode.OBSTACLE)


_P = defaults(PARAMETERS)  # the planner node's declared defaults


@dataclass(frozen=True)
class TrajectoryConfig:
    """Trajectory settings; the fields named like the planner node's parameters
    (:mod:`~snake_head_planner.motion.planner_params`) default to their declared values."""

    joint_velocity_limit: float = _P["joint_velocity_limit"]  # rad/s, every joint
    joint_acceleration_limit: float = _P["joint_acceleration_limit"]  # rad/s², every joint
    keyframe_spacing: float = _P["keyframe_spacing"]  # m of head-tip path between keyframes
    keyframe_angle: float = _P["keyframe_angle"]  # rad of head-tangent turn between keyframes
    check_dt: float = _P["check_dt"]  # s, dense sampling of the limit, ZMP and collision checks
    output_dt: float = _P["output_dt"]  # s, spacing of the returned trajectory points
    # m, smallest accepted ZMP (and keyframe CoM) distance inside the support polygon
    zmp_margin: float = _P["zmp_margin"]
    # 1, the planned ZMP's swing from the CoM is scaled by this before zmp_margin is tested
    zmp_dynamic_factor: float = _P["zmp_dynamic_factor"]
    max_slowdown: float = _P["max_slowdown"]  # largest time stretch of a segment for the ZMP before refusing
    obstacle_clearance: float = _P["obstacle_clearance"]  # m, d_min must stay above this (link envelope to sphere)
    # m, kept on top of obstacle_clearance for the sim's tracking error (the plan's d_min > their sum)
    tracking_allowance: float = _P["tracking_allowance"]
    avoidance: bool = _P["avoidance"]  # plan around obstacles and refuse motions that touch them
    max_obstacles: int = _P["max_obstacles"]  # most spheres an obstacle set may hold (Acceptance.spheres_clear)
    # how keyframes are planned: the node's method, k, energy_threshold, window and head tolerances
    plan_options: PlanOptions = field(default_factory=lambda: _default_plan_options())
    joint_space: bool = _P["joint_space"]  # plan in joint space (OMPL) when the head path is refused
    planning_time: float = _P["planning_time"]  # s, wall-clock safety cap of the joint-space planner
    planning_work: int = _P["planning_work"]  # state checks, the joint-space planner's budget (deterministic)
    seed: int = _P["seed"]  # the joint-space planner's random seed (repeatable plans)
    resolution: float = 0.005  # m, largest link-point travel between checked states of a joint-space edge
    waypoint_step: float = 0.1  # rad, largest joint step between the timed waypoints of a joint-space path

    def __post_init__(self) -> None:
        for name in ("joint_velocity_limit", "joint_acceleration_limit", "keyframe_spacing", "keyframe_angle",
                     "check_dt", "output_dt"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.planning_time) and 0.0 < self.planning_time <= 600.0):
            raise ValueError(f"planning_time must be in (0, 600] s, got {self.planning_time!r}")
        check_planning_work(self.planning_work)
        for name in ("resolution", "waypoint_step"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.zmp_dynamic_factor) and self.zmp_dynamic_factor >= 1.0):
            raise ValueError(f"zmp_dynamic_factor must be >= 1, got {self.zmp_dynamic_factor!r}")
        if not (math.isfinite(self.max_slowdown) and self.max_slowdown >= 1.0):
            raise ValueError(f"max_slowdown must be >= 1, got {self.max_slowdown!r}")
        for name in ("zmp_margin", "obstacle_clearance"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if not (math.isfinite(self.tracking_allowance) and self.tracking_allowance >= 0.0):
            raise ValueError(f"tracking_allowance must be a length >= 0 (m), got {self.tracking_allowance!r}")


    def acceptance(self, robot: Robot, model=None) -> Acceptance:
        """The :class:`~snake_head_planner.judge.acceptance.Acceptance` of these settings (``model``: a collision
        model to share): d_min must stay above ``obstacle_clearance + tracking_allowance``, so
        that the executed motion, which tracks the plan with an error, still clears it."""
        return Acceptance(robot, com_margin=self.zmp_margin, zmp_margin=self.zmp_margin,
                          obstacle_clearance=self.obstacle_clearance + self.tracking_allowance, model=model,
                          max_obstacles=self.max_obstacles)


@dataclass(frozen=True)
class TrajectoryResult(Outcome):
    """The outcome of :func:`plan_trajectory`; ``trajectory`` is None unless it is :attr:`ok`.

    ``reason_code`` is :attr:`ReasonCode.OK` when ok, else why it was refused (``reason``).
    """

    reason_code: ReasonCode
    reason: str
    trajectory: Trajectory | None = None
    goal_plan: Plan | None = None
    head_positions: Points | None = None  # (K, 3) m, head-tip keyframes after the start, goal last
    head_tangents: Points | None = None  # (K, 3) unit tangents of those keyframes
    keyframes_dropped: tuple[str, ...] = ()  # why each dropped intermediate keyframe failed
    # m, planned ZMP (its swing from the CoM scaled by zmp_dynamic_factor) to the support polygon edge (> 0 inside)
    min_zmp_margin: float | None = None
    min_com_margin: float | None = None  # m, centre of mass projection to the edge
    slowdown: float = 1.0  # largest time stretch the ZMP asked of a segment
    min_self_distance: float | None = None  # m, smallest box distance of non-adjacent links
    min_ground_clearance: float | None = None  # m, lowest upper-part box corner above the ground
    min_obstacle_distance: float | None = None  # m, d_min; None without obstacles
    planning_ms: float = 0.0
    motion: str = ""  # "head_path" (the paper's keyframes) or "joint_space" (the OMPL fallback)
    joint_path: JointPathInfo | None = None  # what the joint-space planner did, when it was asked




def _ms(t0: float) -> float:
    """Milliseconds since ``t0`` (a ``time.perf_counter()`` reading)."""
    return (time.perf_counter() - t0) * 1e3


def plan_trajectory(
    robot: Robot,
    start: MotionState,
    position: object,
    tangent: object,
    config: TrajectoryConfig | None = None,
    obstacles: Sequence | FloatArray | None = None,
    acceptance: Acceptance | None = None,
    lifts: LiftCache | None = None,
) -> TrajectoryResult:
    """Plan a checked trajectory from ``start`` to the head goal (see the module docstring).

    Args:
        start: the state the motion starts from (t = 0).
        position: (3,) goal head tip, world frame, m. tangent: (3,) goal end tangent.
        obstacles: spheres as (M, 4) ``[x, y, z, r]`` rows or objects with ``centre`` and
            ``radius``.
        acceptance: the judge of states and motions; default ``config.acceptance(robot)``
            (callers that plan often keep one: it owns the collision model).
        lifts: lifts off the ground found by earlier plans, reused when they fit
            (:class:`~snake_head_planner.motion.lift.LiftCache`); None searches each one anew.

    Never raises for bad goals: the result says why it failed.
    """
    config = TrajectoryConfig() if config is None else config
    acceptance = config.acceptance(robot) if acceptance is None else acceptance
    t0 = time.perf_counter()
    bad_start = _bad_start(robot, start)
    if not bad_start and config.joint_velocity_limit > robot.velocity_limit:
        bad_start = (f"velocity limit {config.joint_velocity_limit:g} rad/s exceeds the robot's "
                     f"{robot.velocity_limit:g} rad/s (robot.yaml joint_velocity_limit)")
    try:
        spheres = as_sphere_array(obstacles)
    except ValueError as exc:
        bad_start = bad_start or str(exc)
    if bad_start:
        return TrajectoryResult(ReasonCode.BAD_INPUT, bad_start, planning_ms=_ms(t0))
    core_obstacles = obstacles if config.avoidance else None
    judged = spheres if config.avoidance else np.zeros((0, 4))
    acceptance = _from_where_it_stands(acceptance, start.q, judged)
    goal_plan = plan_keyframe(robot, position, tangent, config.plan_options, None, core_obstacles, acceptance)
    if not goal_plan.ok:
        reason = goal_plan.reason if goal_plan.q is None else f"goal configuration: {goal_plan.reason}"
        return TrajectoryResult(goal_plan.reason_code, reason, goal_plan=goal_plan, planning_ms=_ms(t0))
    keys = plan_keyframes(robot, start.q, goal_plan, config, core_obstacles, acceptance)
    common = dict(goal_plan=goal_plan, head_positions=keys.tips, head_tangents=keys.tangents,
                  keyframes_dropped=keys.dropped)
    sunk = start_penetration(acceptance, start.q)
    if keys.given_up:  # e.g. the keyframes drag a resting link: no timing of them helps
        timed, verdict = None, Verdict(ReasonCode.GROUND, keys.given_up)
    else:
        timed, verdict = _timed_and_checked(robot, keys.points, start, config, acceptance, judged, sunk)
    motion, joint_info = HEAD_PATH, None
    if not verdict.ok and config.joint_space and verdict.code in _JOINT_SPACE_CODES:
        # the paper's keyframed head path is refused: plan in joint space instead
        head_refusal = verdict
        points, joint_info = _joint_space_points(robot, start, goal_plan.q, config, acceptance, judged, sunk,
                                                     lifts)
        if points is None:
            reason = f"{joint_info.reason}; the head path was refused ({head_refusal.code}: {head_refusal.message})"
            return TrajectoryResult(ReasonCode.NO_PATH, reason, planning_ms=_ms(t0), joint_path=joint_info,
                                    **common)
        motion, keys = JOINT_SPACE, dataclasses.replace(keys, points=points)
        timed, verdict = _timed_and_checked(robot, points, start, config, acceptance, judged, sunk,
                                            contact_acceleration_scale(robot, points, start))
    if not verdict.ok:
        return TrajectoryResult(verdict.code, verdict.message, planning_ms=_ms(t0), motion=motion,
                                joint_path=joint_info, **common)
    d_obs = verdict.values.get("min_obstacle_distance")
    if d_obs is None and spheres.shape[0]:  # avoidance off: measured, not judged
        d_obs = float(acceptance.d_min(timed.frames, spheres).min())
    return TrajectoryResult(
        ReasonCode.OK, "", trajectory=sample_output(timed.spline, timed.knots, config, keys.points),
        min_zmp_margin=float(timed.zmp_margin.min()), min_com_margin=float(timed.com_margin.min()),
        slowdown=timed.slowdown, planning_ms=_ms(t0), min_self_distance=verdict.values["min_self_distance"],
        min_ground_clearance=verdict.values["upper_min_clearance"], min_obstacle_distance=d_obs, motion=motion,
        joint_path=joint_info, **common,
    )


# m, how much nearer than its start a motion from a start inside the clearance may come (round-off)
_NEARER_TOL = 1e-6


def _from_where_it_stands(acceptance: Acceptance, q: FloatArray, spheres: FloatArray) -> Acceptance:
    """The judge of a motion from ``q`` (16,): ``acceptance`` itself, or, when ``q`` is already
    nearer a sphere than its ``obstacle_clearance`` (the sim tracks a plan with an error, which the
    tracking allowance keeps off the plan, not always off the robot), a copy that accepts no d_min
    below the start's own: the robot may move from where it stands, away or along, never nearer
    (else every motion from there is refused at t = 0, the one away included)."""
    if spheres.shape[0] == 0:
        return acceptance
    d_start = float(acceptance.d_min(link_frames(acceptance.robot, q), spheres))
    if d_start > acceptance.obstacle_clearance:
        return acceptance
    return acceptance.with_margins(obstacle_clearance=d_start - _NEARER_TOL)


def _timed_and_checked(robot: Robot, points: FloatArray, start: MotionState, config: TrajectoryConfig,
                       acceptance: Acceptance, spheres: FloatArray, sunk: float,
                       accel_scale: FloatArray | None = None) -> tuple[Timed | None, Verdict]:
    """Time ``points`` (K, 16) (rate limits, ``accel_scale`` of the acceleration limit per
    segment, ZMP slow-down) and judge the timed motion every ``check_dt`` (limits,
    self-collision, ground — no deeper than the start has ``sunk``, m —, obstacles):
    ``(timed, verdict)``."""
    try:
        timed = time_for_zmp(points, start, config, robot, acceptance.zmp_margin, accel_scale)
    except Refusal as exc:
        return None, Verdict(exc.code, str(exc))
    keep = np.unique(np.append(np.arange(0, timed.t.shape[0], ZMP_OVERSAMPLE), timed.t.shape[0] - 1))
    checked = dataclasses.replace(timed, frames=timed.frames[keep])
    verdict = acceptance.motion(timed.t[keep], timed.q[keep], spheres, frames=checked.frames, ground_allowance=sunk)
    return checked, verdict


def _joint_space_points(robot: Robot, start: MotionState, goal_q: FloatArray, config: TrajectoryConfig,
                        acceptance: Acceptance, spheres: FloatArray,
                        sunk: float, lifts: LiftCache | None = None) -> tuple[FloatArray | None, JointPathInfo]:
    """Waypoints (K, 16) rad of a joint-space path from ``start`` to ``goal_q`` by OMPL
    (:func:`~snake_head_planner.motion.joint_space.plan_joint_motion`, state validity = the acceptance's fast checks),
    densified to ``config.waypoint_step`` rad so the timing's quintic stays on the checked
    segments; None and why when no path is found within ``config.planning_work`` state checks
    (or the ``config.planning_time`` cap).

    The base joints are held (the base lies on its arc; joints 8-16 move): a measured start
    whose base differs from the goal's by the sim's tracking error keeps its own base along the
    path, and the last waypoint is the goal configuration itself (the timing's dense check
    judges that last small step)."""
    moving = default_moving_joints(robot)
    held = np.setdiff1d(np.arange(robot.n_joints), moving)
    target = np.asarray(goal_q, dtype=float).copy()
    target[held] = start.q[held]
    path, info = plan_joint_motion(robot, start.q, target, motion_checks(acceptance, spheres, sunk),
                                   planning_time=config.planning_time, seed=config.seed, resolution=config.resolution,
                                   planning_work=config.planning_work, lifts=lifts)
    if path is None:
        return None, info
    if np.abs(path[-1] - goal_q).max() > 0.0:
        path = np.vstack((path, goal_q))
    return densify(path, config.waypoint_step), info


def contact_acceleration_scale(robot: Robot, points: FloatArray, start: MotionState) -> FloatArray:
    """(K − 1,) share of the acceleration limit for the segments of ``points`` (K, 16): those
    with a link resting on the ground at either end (a lift off it, a set-down onto it) get
    :data:`~snake_head_planner.model.tolerances.CONTACT_ACCELERATION_SHARE`, the others 1 — and so does the first when
    ``start`` moves (a splice must brake as it can: at the share a joint started at 2 rad/s
    overshot its limit by 0.02 rad)."""
    resting = ground_contact.resting_points(robot, points).any(axis=-1)
    scale = np.where(resting[:-1] | resting[1:], CONTACT_ACCELERATION_SHARE, 1.0)
    if np.any(start.qd != 0.0) or np.any(start.qdd != 0.0):
        scale[0] = 1.0
    return scale


def prepare(robot: Robot, config: TrajectoryConfig, acceptance: Acceptance, lifts: LiftCache,
            seconds: float = 30.0) -> bool:
    """Find the rest pose's lift off the ground once and keep it in ``lifts``,
    so that the first goal from rest does not spend its time on it (a few thousand state checks,
    ~0.3 s idle). Whether it was found within ``config.planning_work`` state checks, the budget
    a goal's own search has (a lift that search could not find, this does not keep either), and
    within ``seconds``."""
    rest = rest_state(robot).q
    step = motion_step(robot, default_moving_joints(robot), config.resolution)
    calls = [0]
    plain = motion_checks(acceptance)
    checks = MotionChecks(*(Guarded(c, calls) for c in (plain.state, plain.air, plain.lift)))
    return lift_path(robot, rest, checks, step, Budget(config.planning_work, seconds, calls), lifts) is not None


def densify(path: FloatArray, step: float) -> FloatArray:
    """(K', 16) the waypoints of ``path`` (K, 16) rad with points inserted on each straight
    segment so that no joint moves more than ``step`` rad between consecutive ones."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        count = max(1, math.ceil(float(np.abs(b - a).max()) / step))
        u = np.arange(1, count + 1)[:, None] / count
        out.append(a + u * (b - a))
    return np.concatenate(out)


def _bad_start(robot: Robot, start: MotionState) -> str:
    """Why ``start`` cannot be planned from ("" if it can): non-finite or impossibly fast."""
    for name in ("q", "qd", "qdd"):
        value = np.asarray(getattr(start, name), dtype=float)
        if value.shape != (robot.n_joints,) or not np.all(np.isfinite(value)):
            return f"start state {name} must be {robot.n_joints} finite numbers"
    j = too_fast_joint(robot, start.qd)
    if j is not None:
        return (f"start state too fast: {robot.joint_names[j]} at {start.qd[j]:.3g} rad/s, above "
                f"{START_SPEED_FACTOR} x the robot's {robot.velocity_limit:.3g} rad/s limit")
    return ""



_NAMED_LIKE_PARAMETERS = tuple(f.name for f in dataclasses.fields(TrajectoryConfig) if f.name in _P)


def config_from_parameters(p: Mapping[str, object]) -> TrajectoryConfig:
    """:class:`TrajectoryConfig` from a complete set of the planner node's parameters
    (:mod:`~snake_head_planner.motion.planner_params`); ValueError for a value the settings do not take."""
    return TrajectoryConfig(**{name: p[name] for name in _NAMED_LIKE_PARAMETERS}, plan_options=_plan_options_of(p))


def _plan_options_of(p: Mapping[str, object]) -> PlanOptions:
    return plan_options(p["method"], p["k"] or None, p["energy_threshold"], p["window"], p["head_tolerance"],
                        p["head_angle_tolerance"])


def _default_plan_options() -> PlanOptions:
    """The keyframe options of the planner node's declared defaults (the head pose a constraint)."""
    return _plan_options_of(_P)


def plan_options(method: str, k: float | None, energy_threshold: float, window: int,
                 head_tolerance: float = HEAD_TOLERANCE, head_angle_tolerance: float = HEAD_ANGLE_TOLERANCE
                 ) -> PlanOptions:
    """:class:`PlanOptions` for keyframes from the node's settings (the goal's head pose a
    constraint within ``head_tolerance`` m and ``head_angle_tolerance`` rad)."""
    return PlanOptions(k=k, method=method, modified=ModifiedOptions(
        energy_threshold=energy_threshold, window=window, head_constraint=True, head_tolerance=head_tolerance,
        head_angle_tolerance=head_angle_tolerance))


def result_values(result: TrajectoryResult) -> dict[str, float | str]:
    """The numbers of a result for the plan status; keys absent when not computed.

    SPEC §4's values under their SPEC names (``discretization_error``, ``method``,
    ``energy_max`` 1/m, ``min_obstacle_distance`` m, ``stability_margin`` m: the planned ZMP's
    smallest margin, ``planning_ms``), the others with their unit in the key.
    """
    values: dict[str, float | str] = {"reason_code": result.reason_code, "planning_ms": result.planning_ms}
    if result.motion:
        values["motion"] = result.motion
    if result.joint_path is not None:
        values["joint_space_ms"] = result.joint_path.seconds * 1e3
    plan = result.goal_plan
    if plan is not None and plan.discretization is not None:
        values.update(
            method=plan.discretization.method,
            discretization_error=plan.discretization.error,
            energy_max=float(plan.discretization.local_energy.max()),
            head_error_m=float(plan.head_error),
            head_angle_error_rad=float(plan.head_angle_error),
        )
    numbers = {
        "stability_margin": result.min_zmp_margin,
        "com_margin_m": result.min_com_margin,
        "min_obstacle_distance": result.min_obstacle_distance,
        "min_self_distance_m": result.min_self_distance,
        "min_ground_clearance_m": result.min_ground_clearance,
        "duration_s": None if result.trajectory is None else result.trajectory.duration,
    }
    values.update({key: float(v) for key, v in numbers.items() if v is not None})
    values["slowdown"] = result.slowdown
    values["keyframes_dropped"] = float(len(result.keyframes_dropped))
    return values


def backbone_polyline(backbone: Backbone, n_arc: int = 24, n_upper: int = 48) -> Points:
    """(n_arc + n_upper, 3) points along the whole backbone, tail point first, goal last, m."""
    arc = backbone.arc.point(np.linspace(0.0, backbone.arc.central_angle, n_arc, endpoint=False))
    upper = bezier.evaluate(backbone.control_points, np.linspace(0.0, 1.0, n_upper))
    return np.concatenate((arc, upper))
