"""Joint trajectories that raise the head: from the current state to a goal head pose.

The planner node's core (no ROS). :func:`plan_trajectory` works in six steps:

1. **Head path.** From the head pose of the start configuration to the goal: the tip moves
   on a straight line, the tangent turns by spherical interpolation; a keyframe every
   ``keyframe_spacing`` m or ``keyframe_angle`` rad, whichever asks for more (the
   intermediate backbone states of the paper's Fig. 21).
2. **Keyframes.** A planned backbone configuration per keyframe
   (:func:`plan.plan_head_pose`, warm-started from the previous one), each checked: joint
   limits, self-collision, ground, the centre of mass inside the support polygon, obstacle
   clearance. An intermediate keyframe that fails is dropped (the spline bridges it and the
   dense check of step 6 judges the bridge); the goal keyframe must pass.
3. **Joint-space interpolation.** A piecewise quintic in time through the start and the
   keyframes, C² and shape-preserving (no joint overshoots a keyframe value, see
   :func:`_fit`); it starts with the start state's position, velocity and acceleration and
   comes to rest (zero velocity and acceleration).
4. **Time scaling.** Keyframe-to-keyframe durations are stretched until every joint's speed
   and acceleration are within limits: a segment whose peak ratio ``max(|q̇|/v̄, √(|q̈|/ā))`` is
   r > 1 is r times longer next time (speed scales as 1/r, acceleration as 1/r²). The
   first passes stretch only the asking segments (and their neighbours by √r); later ones
   stretch all segments alike, which always converges (see :func:`_stretch`).
5. **ZMP slow-down** (beyond the paper). The planned ZMP (:func:`stability.zmp_of_motion`)
   is compared with the support polygon at every dense sample. The ZMP differs from the
   centre of mass' ground projection by terms quadratic in the joint rates, so stretching
   a segment's time by s shrinks that shift by 1/s². Where the ZMP margin ``m_zmp`` falls
   below ``zmp_margin`` while the centre of mass margin ``m_com`` is above it, the segment
   is stretched by ``s = √((m_com − m_zmp) / (m_com − zmp_margin))`` (same pass scheme as
   step 4); then steps 4 and 5 run again. A statically unstable sample (no timing helps),
   or a stretch beyond ``max_slowdown``, refuses the goal as unstable.
6. **Dense check** of the final timing: joint limits, self-collision, ground, obstacles.

The support polygon here is the convex hull of every chain point resting on the ground
(the base joints of Eq. (25) plus the tail and any upper joint still lying flat): the
rest configuration has its upper part on the ground beyond the base polygon of Eq. (25),
which alone would call the robot at rest unstable. (Even so, only some goals can be reached
stably from the rest configuration: lifting the flat upper part, which lies beyond the base,
takes the centre of mass outside the support unless the head path brings it over the base
early; the others are refused as unstable.)

Goals while moving: :func:`replan_start` picks the state where the robot will be (on the
active trajectory ``lead`` seconds ahead) so that the new trajectory starts with the old
one's position, velocity and acceleration.

Units: rad, rad/s, rad/s², seconds, metres; world frame (z up, base centre line in z = 0).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BPoly, PPoly

from . import avoidance, bezier, stability, validity
from .backbone import Backbone
from .discretization import rest_joint_positions
from .kinematics import chain_points_from_frames, link_frames
from .modified import ModifiedOptions
from .plan import Plan, PlanOptions, plan_head_pose
from .robot import Robot
from .types import FloatArray, JointVector, Points, Vec3

# Samples whose contact points agree on this grid share one support polygon: its vertices are
# then off by at most half of it, far below the ZMP margin asked for.
_POLYGON_KEY_GRID = 1e-4  # m
# A motion may graze the ground by this much between samples, where it lifts a link lying flat
# (the interpolated chain dips ~1e-7 m there); far below any contact model's slop.
GROUND_GRAZE = 1e-5  # m
OBSTACLE_TOLERANCE = avoidance.TOLERANCE_LENGTH  # m, the paper's l_t in d_min (Sec. 4.2)
_MIN_SEGMENT = 0.05  # s, shortest keyframe-to-keyframe time (keeps the spline well conditioned)
_MIN_SAMPLES_PER_SEGMENT = 8  # dense samples per segment at least, so short segments' peaks are seen
_STRETCH_MARGIN = 1.05  # a violating segment is stretched 5 % beyond the estimate so the loops converge
_RATE_LIMIT_REL_TOL = 1e-6  # relative overshoot of a rate limit accepted (round-off of the spline)
_MAX_TIMING_ITERATIONS = 40
_ZMP_OVERSAMPLE = 4  # ZMP samples per check_dt
_MAX_DURATION = 600.0  # s: a longer motion is refused (and bounds the dense sampling's memory)
# A start state faster than this many times the robot's hardware velocity limit is not a
# state the robot can be in: refused as bad input rather than planned from.
_START_SPEED_FACTOR = 1.5
_PIECEWISE_PASSES = 3  # stretch passes that touch only the asking segments before uniform ones
_MAX_ZMP_ITERATIONS = 12
_MONOTONE_SLOPE_CAP = 2.0  # interior keyframe speed at most this many times the smaller secant
_PARALLEL_TOL = 1e-9  # |sin| of the angle between two tangents below which they are (anti)parallel
_LAST_GAP_FRACTION = 0.25  # an output point closer than this fraction of output_dt to the end is dropped

# The seam for obstacle avoidance (issue 4): the spheres go to the planning façade once it takes them.


@dataclass(frozen=True)
class TrajectoryConfig:
    """Trajectory settings (node defaults in ``config/planner.yaml``)."""

    velocity_limit: float = 1.0  # rad/s, every joint
    acceleration_limit: float = 2.0  # rad/s², every joint
    keyframe_spacing: float = 0.1  # m of head-tip path between keyframes
    keyframe_angle: float = 0.35  # rad of head-tangent turn between keyframes
    check_dt: float = 0.02  # s, dense sampling of the limit, ZMP and collision checks
    output_dt: float = 0.05  # s, spacing of the returned trajectory points
    zmp_margin: float = 0.005  # m, smallest accepted ZMP distance inside the support polygon
    max_slowdown: float = 8.0  # largest time stretch of a segment for the ZMP before refusing
    obstacle_clearance: float = 0.0  # m, smallest accepted d_min (link envelope to sphere)
    avoidance: bool = True  # plan around obstacles and refuse motions that touch them
    plan_options: PlanOptions = PlanOptions(check_validity=False)  # keyframes are checked here

    def __post_init__(self) -> None:
        for name in ("velocity_limit", "acceleration_limit", "keyframe_spacing", "keyframe_angle",
                     "check_dt", "output_dt"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.max_slowdown) and self.max_slowdown >= 1.0):
            raise ValueError(f"max_slowdown must be >= 1, got {self.max_slowdown!r}")
        for name in ("zmp_margin", "obstacle_clearance"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class MotionState:
    """Joint state of the whole robot: (16,) positions rad, velocities rad/s, accelerations rad/s²."""

    q: JointVector
    qd: JointVector
    qdd: JointVector

    @classmethod
    def at_rest(cls, q: JointVector) -> MotionState:
        q = np.array(q, dtype=float)
        return cls(q, np.zeros_like(q), np.zeros_like(q))


@dataclass(frozen=True)
class Trajectory:
    """A time-parameterized joint trajectory starting at t = 0 and ending at rest.

    ``times`` (N,) s strictly increasing from 0; ``positions``, ``velocities``,
    ``accelerations`` (N, 16) sampled every ``output_dt`` from ``spline`` (the exact motion,
    q(t) for t in [0, duration]); the last point has zero velocity and acceleration.
    ``keyframe_times`` (K,) s and ``keyframes`` (K, 16) rad: the start and the keyframes it
    interpolates.
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    spline: BPoly
    keyframe_times: FloatArray
    keyframes: FloatArray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def state_at(self, t: float) -> MotionState:
        """The motion at ``t`` s from the start (the start state before 0, at rest after the end)."""
        if t >= self.duration:
            return MotionState.at_rest(self.positions[-1])
        t = max(float(t), 0.0)
        return MotionState(self.spline(t), self.spline(t, 1), self.spline(t, 2))


@dataclass(frozen=True)
class TrajectoryResult:
    """The outcome of :func:`plan_trajectory`; ``trajectory`` is None unless ``status == "ok"``.

    ``reason_code`` is "" when ok, else a plan code ("bad_input", "unreachable",
    "below_ground", "no_root", ...) or one of "joint_limits", "self_collision", "ground",
    "unstable", "obstacles", "timing".
    """

    status: str
    reason: str
    reason_code: str
    trajectory: Trajectory | None = None
    goal_plan: Plan | None = None
    head_positions: Points | None = None  # (K, 3) m, head-tip keyframes after the start, goal last
    head_tangents: Points | None = None  # (K, 3) unit tangents of those keyframes
    keyframes_dropped: tuple[str, ...] = ()  # why each dropped intermediate keyframe failed
    min_zmp_margin: float | None = None  # m, planned ZMP to the support polygon edge (> 0 inside)
    min_com_margin: float | None = None  # m, centre of mass projection to the edge
    slowdown: float = 1.0  # largest time stretch the ZMP asked of a segment
    min_self_distance: float | None = None  # m, smallest box distance of non-adjacent links
    min_ground_clearance: float | None = None  # m, lowest upper-part box corner above the ground
    min_obstacle_distance: float | None = None  # m, d_min; None without obstacles
    planning_ms: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class _Refused(Exception):
    """A check that refuses the trajectory: ``code`` and a sentence (internal control flow)."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code


# ---- geometry helpers ------------------------------------------------------------------------


def _ms(t0: float) -> float:
    """Milliseconds since ``t0`` (a ``time.perf_counter()`` reading)."""
    return (time.perf_counter() - t0) * 1e3


def head_pose(robot: Robot, q: JointVector) -> tuple[Vec3, Vec3]:
    """Head tip (3,) m and head link direction (3,) unit of configuration ``q`` (16,) rad."""
    frames = link_frames(robot, q)
    return chain_points_from_frames(robot, frames)[-1], frames[-1, :3, 0].copy()


def slerp(a: Vec3, b: Vec3, u: FloatArray) -> Points:
    """(N, 3) unit vectors from unit ``a`` to unit ``b`` at fractions ``u`` (N,) of the turn.

    For opposite vectors the turn goes through the perpendicular nearest +z (raising the
    head), or +x when ``a`` is vertical.
    """
    u = np.asarray(u, dtype=float)[:, None]
    cos = float(np.clip(a @ b, -1.0, 1.0))
    angle = math.acos(cos)
    if math.sin(angle) < _PARALLEL_TOL:
        if cos > 0.0:
            return np.broadcast_to(a, (u.shape[0], 3)).copy()
        helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        perp = helper - (helper @ a) * a
        perp /= np.linalg.norm(perp)
        return np.cos(math.pi * u) * a + np.sin(math.pi * u) * perp
    out = (np.sin((1.0 - u) * angle) * a + np.sin(u * angle) * b) / math.sin(angle)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def head_path(
    start_tip: Vec3, start_tangent: Vec3, goal: Vec3, goal_tangent: Vec3, spacing: float, angle_step: float
) -> tuple[Points, Points]:
    """Keyframe head poses after the start, goal last: ((K, 3) tips m, (K, 3) unit tangents).

    Straight line for the tip, slerp for the tangent, K = max(1, ⌈distance / spacing⌉,
    ⌈angle / angle_step⌉) evenly spaced keyframes.
    """
    start_tangent = start_tangent / np.linalg.norm(start_tangent)
    goal_tangent = goal_tangent / np.linalg.norm(goal_tangent)
    distance = float(np.linalg.norm(goal - start_tip))
    angle = math.acos(float(np.clip(start_tangent @ goal_tangent, -1.0, 1.0)))
    count = max(1, math.ceil(distance / spacing), math.ceil(angle / angle_step))
    u = np.arange(1, count + 1) / count
    tips = start_tip + u[:, None] * (goal - start_tip)
    tips[-1] = goal
    tangents = slerp(start_tangent, goal_tangent, u)
    tangents[-1] = goal_tangent
    return tips, tangents


def sphere_array(obstacles: object) -> FloatArray:
    """(M, 4) spheres ``[x, y, z, radius]`` (m) from anything ``avoidance.to_spheres`` takes
    (an (M, 4) array, objects with ``centre``/``radius``, None); ValueError for a bad one."""
    return avoidance.sphere_array(avoidance.to_spheres(obstacles))


def obstacle_distances(robot: Robot, frames: FloatArray, spheres: FloatArray) -> FloatArray:
    """(...) d_min of the paper's Sec. 4.2 for link frames (..., 17, 4, 4) and spheres (M, 4):
    Algorithm 1's ``d − r_i − R − l_t`` (``avoidance.link_clearances``) minimised over links
    and spheres; +inf without spheres."""
    frames = np.asarray(frames, dtype=float)
    if spheres.shape[0] == 0:
        return np.full(frames.shape[:-3], np.inf)
    return avoidance.link_clearances(robot, frames, spheres, OBSTACLE_TOLERANCE).ds.min(axis=(-2, -1))


def support_margins(robot: Robot, frames: FloatArray, ground_points: FloatArray) -> FloatArray:
    """(T,) signed margin (m, > 0 inside) of ground points (T, 2) to each sample's support
    polygon; samples whose ground points agree to _POLYGON_KEY_GRID share one hull."""
    return stability.support_margins(robot, frames, ground_points, key_grid=_POLYGON_KEY_GRID)


# ---- keyframes -------------------------------------------------------------------------------


def _plan_keyframe(
    robot: Robot, position: Vec3, tangent: Vec3, options: PlanOptions, initial_q: JointVector | None, obstacles
) -> Plan:
    """The façade's plan, warm-started and given the obstacles (None: plan without them)."""
    if initial_q is not None:
        options = dataclasses.replace(options, initial_q=np.asarray(initial_q, dtype=float))
    try:
        return plan_head_pose(robot, position, tangent, options, obstacles=obstacles)
    except ValueError as exc:  # the façade promises not to raise; say so instead of crashing
        return Plan("error", f"planning core failed: {exc}", "core_error", None, None)


def _check_configuration(
    robot: Robot, q: JointVector, config: TrajectoryConfig, spheres: FloatArray
) -> tuple[str, str] | None:
    """``(code, sentence)`` of the first failed keyframe check, or None when ``q`` is valid."""
    v = validity.check_configuration(robot, q)
    if not v.joint_limits.ok:
        names = ", ".join(v.joint_limits.violating_joints)
        return "joint_limits", f"{names} beyond the joint limits by up to {v.joint_limits.max_violation:.3g} rad"
    if v.self_collision.self_collision:
        a, b, d = v.self_collision.colliding_pairs[0]
        return "self_collision", f"self-collision of {a} and {b} ({-d:.3g} m deep)"
    if not v.ground.ok:
        return "ground", f"{v.ground.upper_lowest_link} {-v.ground.upper_min_clearance:.3g} m below the ground"
    margin = v.stability.margin  # the CoM against stability.support_polygon, as in the dense checks
    if margin <= config.zmp_margin:
        return "unstable", (f"centre of mass {margin:.3g} m inside the support polygon "
                            f"(needs > {config.zmp_margin:.3g} m)")
    if config.avoidance and spheres.shape[0]:
        d = float(obstacle_distances(robot, link_frames(robot, q), spheres))
        if d < config.obstacle_clearance:
            return "obstacles", (f"a link comes within {d:.3g} m of an obstacle "
                                 f"(needs >= {config.obstacle_clearance:.3g} m)")
    return None


# ---- interpolation and timing ----------------------------------------------------------------


def _fit(times: FloatArray, points: FloatArray, start: MotionState) -> BPoly:
    """Piecewise quintic q(t) through ``points`` (K, 16) at ``times`` (K,): C², shape-preserving.

    At the start: the start state's velocity and acceleration; at the end: rest. At interior
    keyframes the velocity is the monotone (Fritsch–Butland, as scipy's PCHIP) estimate from
    the neighbouring secants, zero where a joint turns round, capped at twice the smaller
    secant (a quintic Hermite segment with zero end accelerations stays monotone up to about
    2.1 times the secant), and the acceleration is zero. So a joint never overshoots a
    keyframe value, in particular one at its limit, where the modified discretization's
    bounds often put it; a global interpolating spline did.
    """
    h = np.diff(times)[:, None]
    secant = np.diff(points, axis=0) / h
    velocity = np.zeros_like(points)
    acceleration = np.zeros_like(points)
    velocity[0], acceleration[0] = start.qd, start.qdd
    if points.shape[0] > 2:
        d1, d2, h1, h2 = secant[:-1], secant[1:], h[:-1], h[1:]
        w1, w2 = 2.0 * h2 + h1, h2 + 2.0 * h1
        same = d1 * d2 > 0.0
        harmonic = (w1 + w2) / (w1 / np.where(same, d1, 1.0) + w2 / np.where(same, d2, 1.0))
        cap = _MONOTONE_SLOPE_CAP * np.minimum(np.abs(d1), np.abs(d2))
        velocity[1:-1] = np.where(same, np.sign(harmonic) * np.minimum(np.abs(harmonic), cap), 0.0)
    return BPoly.from_derivatives(times, np.stack((points, velocity, acceleration), axis=1))


def _dense_times(knots: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Dense sample times (S,) s covering [0, T] and the segment index (S,) of each."""
    chunks, segment = [], []
    for i in range(knots.shape[0] - 1):
        count = max(_MIN_SAMPLES_PER_SEGMENT, math.ceil((knots[i + 1] - knots[i]) / dt))
        chunks.append(np.linspace(knots[i], knots[i + 1], count, endpoint=False))
        segment.append(np.full(count, i))
    chunks.append(knots[-1:])
    segment.append(np.array([knots.shape[0] - 2]))
    return np.concatenate(chunks), np.concatenate(segment)


def _rate_extreme_times(spline: BPoly, knots: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Times (E,) s at which some joint's velocity or acceleration peaks (the zeros of its
    acceleration and jerk inside the segments), and the segment index (E,) of each: between
    dense samples a peak is otherwise missed (a 2 rad/s² limit was passed by 0.07 % between
    20 ms samples)."""
    pp = PPoly.from_bernstein_basis(spline)
    found = [np.asarray(r, dtype=float) for order in (2, 3)
             for r in np.ravel(pp.derivative(order).roots(discontinuity=False, extrapolate=False))]
    t = np.concatenate(found) if found else np.empty(0)
    t = t[np.isfinite(t)]  # a joint at rest over a segment gives NaN "roots"
    return t, np.clip(np.searchsorted(knots, t, side="right") - 1, 0, knots.shape[0] - 2)


def _segment_max(values: FloatArray, segment: FloatArray, n_segments: int) -> FloatArray:
    out = np.zeros(n_segments)
    np.maximum.at(out, segment, values)
    return out


def _stretch(need: FloatArray, iteration: int) -> FloatArray:
    """Factors (S,) for the segment durations given each segment's required stretch ``need`` (S,).

    The first passes stretch only the segments that ask (their neighbours by the square root,
    so adjacent durations stay comparable: a keyframe's speed depends on both its segments);
    later passes stretch every segment by the largest need, which from a standing start
    scales the whole motion in time exactly (speed 1/s, acceleration and ZMP shift 1/s²).
    """
    need = np.maximum(need, 1.0)
    if iteration >= _PIECEWISE_PASSES:
        return np.full(need.shape, need.max() * _STRETCH_MARGIN if need.max() > 1.0 else 1.0)
    root = np.sqrt(need)
    neighbour = np.maximum(np.concatenate(([1.0], root[:-1])), np.concatenate((root[1:], [1.0])))
    grow = np.maximum(need, neighbour)
    return np.where(grow > 1.0, grow * _STRETCH_MARGIN, 1.0)


def _initial_durations(points: FloatArray, config: TrajectoryConfig) -> FloatArray:
    """First guess (K − 1,) s of the segment durations from the largest joint step Δq.

    Segments that start or end at rest get the rest-to-rest quintic's time (it peaks at
    1.875 Δq / T in speed, 5.77 Δq / T² in acceleration), the others the time at full
    speed; the timing loops only ever stretch, so the guess errs on the short side.
    """
    step = np.abs(np.diff(points, axis=0)).max(axis=1)
    cruise = np.maximum(step / config.velocity_limit, np.sqrt(2.0 * step / config.acceleration_limit))
    rest = np.maximum(1.875 * step / config.velocity_limit, np.sqrt(5.77 * step / config.acceleration_limit))
    durations = cruise.copy()
    durations[[0, -1]] = rest[[0, -1]]
    return np.maximum(durations, _MIN_SEGMENT)


def _time_for_limits(
    points: FloatArray, durations: FloatArray, start: MotionState, config: TrajectoryConfig
) -> tuple[BPoly, FloatArray]:
    """Stretch ``durations`` until the spline keeps every joint within the rate limits.

    A joint that already moves faster than a limit (the start state of a splice, a sim that
    overshoots a little) may keep that rate but never exceed it: no stretch can change the
    start state, and demanding the configured limit there would stretch without end.
    """
    v_limit = np.maximum(config.velocity_limit, np.abs(start.qd) * (1.0 + _RATE_LIMIT_REL_TOL))
    a_limit = np.maximum(config.acceleration_limit, np.abs(start.qdd) * (1.0 + _RATE_LIMIT_REL_TOL))
    for iteration in range(_MAX_TIMING_ITERATIONS):
        knots = np.concatenate(([0.0], np.cumsum(durations)))
        if knots[-1] > _MAX_DURATION:
            raise _Refused("timing", f"no timing within the joint rate limits shorter than {_MAX_DURATION:.0f} s")
        spline = _fit(knots, points, start)

        def need_at(t: FloatArray, segment: FloatArray) -> FloatArray:
            ratio = np.maximum((np.abs(spline(t, 1)) / v_limit).max(axis=1),
                               np.sqrt((np.abs(spline(t, 2)) / a_limit).max(axis=1)))
            return _segment_max(ratio, segment, durations.shape[0])

        need = need_at(*_dense_times(knots, config.check_dt))
        if need.max() <= 1.0 + _RATE_LIMIT_REL_TOL:
            # the samples pass: confirm at the true peaks (found only now: they cost a root search)
            need = np.maximum(need, need_at(*_rate_extreme_times(spline, knots)))
            if need.max() <= 1.0 + _RATE_LIMIT_REL_TOL:
                return spline, durations
        durations = durations * _stretch(need, iteration)
    raise _Refused("timing", f"no timing within the joint rate limits after {_MAX_TIMING_ITERATIONS} stretches "
                             f"(peak ratio {need.max():.3g}); the start state may be too fast")


@dataclass(frozen=True)
class _Timed:
    spline: BPoly
    knots: FloatArray
    t: FloatArray
    q: FloatArray
    frames: FloatArray
    zmp_margin: FloatArray
    com_margin: FloatArray
    slowdown: float


def _time_for_zmp(points: FloatArray, start: MotionState, config: TrajectoryConfig, robot: Robot) -> _Timed:
    """Rate-limited timing, slowed down segment by segment until the planned ZMP keeps ``zmp_margin``."""
    durations = _initial_durations(points, config)
    stretch = np.ones(durations.shape[0])
    for iteration in range(_MAX_ZMP_ITERATIONS):
        spline, durations = _time_for_limits(points, durations, start, config)
        knots = np.concatenate(([0.0], np.cumsum(durations)))
        # the ZMP's finite differences need a finer grid than the other checks: at check_dt
        # they smooth the acceleration peaks away (test_fast_limits_are_slowed_down_for_the_zmp:
        # a planned 5 mm margin was -0.2 mm in between at check_dt)
        t, segment = _dense_times(knots, config.check_dt / _ZMP_OVERSAMPLE)
        q = spline(t)
        frames = link_frames(robot, q)
        zmp = stability.zmp_of_motion(robot, q, t)
        com = stability.centre_of_mass(robot, frames)[:, :2]
        # one support polygon per check_dt (hulls are the costly part; ground points move
        # well under a millimetre in between), the ZMP and CoM tested at every fine sample
        hull_frames = frames[(np.arange(t.shape[0]) // _ZMP_OVERSAMPLE) * _ZMP_OVERSAMPLE]
        both = support_margins(robot, np.concatenate((hull_frames, hull_frames)), np.concatenate((zmp, com)))
        m_zmp, m_com = both[: t.shape[0]], both[t.shape[0]:]
        timed = _Timed(spline, knots, t, q, frames, m_zmp, m_com, float(stretch.max()))
        bad = m_zmp < config.zmp_margin
        if not bad.any():
            return timed
        budget = m_com - config.zmp_margin
        static = bad & (budget <= 0.0)
        if static.any():
            i = int(np.flatnonzero(static)[0])
            raise _Refused("unstable", f"centre of mass {m_com[i]:.3g} m inside the support polygon at "
                                       f"t = {t[i]:.2f} s (needs > {config.zmp_margin:.3g} m): no timing helps")
        factor = np.ones(t.shape[0])
        factor[bad] = np.sqrt((m_com[bad] - m_zmp[bad]) / budget[bad])
        grow = _stretch(_segment_max(factor, segment, durations.shape[0]), iteration)
        stretch *= grow
        if stretch.max() > config.max_slowdown:
            i = int(np.argmin(m_zmp))
            raise _Refused("unstable", f"planned ZMP {m_zmp[i]:.3g} m inside the support polygon at t = {t[i]:.2f} s "
                                       f"even {config.max_slowdown:g} times slower (needs > {config.zmp_margin:.3g} m)")
        durations = durations * grow
    i = int(np.argmin(timed.zmp_margin))
    raise _Refused("unstable", f"planned ZMP {timed.zmp_margin[i]:.3g} m inside the support polygon at "
                               f"t = {timed.t[i]:.2f} s after {_MAX_ZMP_ITERATIONS} slow-downs")


def _output(spline: BPoly, knots: FloatArray, config: TrajectoryConfig, keyframes: FloatArray) -> Trajectory:
    """Sample ``spline`` every ``output_dt`` and at the end into a :class:`Trajectory` (keyframes at ``knots``)."""
    end = float(knots[-1])
    times = np.arange(0.0, end, config.output_dt)
    if times.shape[0] > 1 and end - times[-1] < _LAST_GAP_FRACTION * config.output_dt:
        times = times[:-1]
    times = np.append(times, end)
    pos, vel, acc = spline(times), spline(times, 1), spline(times, 2)
    vel[-1] = 0.0  # the boundary condition, without the spline's round-off
    acc[-1] = 0.0
    for arr in (times, pos, vel, acc):
        arr.setflags(write=False)
    return Trajectory(times, pos, vel, acc, spline, knots.copy(), keyframes.copy())


def _dense_check(robot: Robot, fine: _Timed, config: TrajectoryConfig, spheres: FloatArray) -> dict:
    """Limits, self-collision, ground and obstacles every ``check_dt`` (every _ZMP_OVERSAMPLE-th
    sample of the ZMP grid, and the last); their minima."""
    keep = np.unique(np.append(np.arange(0, fine.t.shape[0], _ZMP_OVERSAMPLE), fine.t.shape[0] - 1))
    timed = dataclasses.replace(fine, t=fine.t[keep], q=fine.q[keep], frames=fine.frames[keep])
    batch = validity.check_configurations(robot, timed.q, self_collision="all")
    bad_limits = ~batch.limits_ok
    if bad_limits.any():
        i = int(np.flatnonzero(bad_limits)[0])
        raise _Refused("joint_limits", f"the motion leaves the joint limits by {batch.max_limit_violation[i]:.3g} rad "
                                       f"at t = {timed.t[i]:.2f} s")
    if not batch.self_collision_free.all():
        i = int(np.flatnonzero(~batch.self_collision_free)[0])
        raise _Refused("self_collision", f"self-collision ({batch.min_self_distance[i]:.3g} m) "
                                         f"at t = {timed.t[i]:.2f} s")
    below = batch.upper_min_clearance < -GROUND_GRAZE
    if below.any():
        i = int(np.flatnonzero(below)[0])
        raise _Refused("ground", f"the upper part goes {-batch.upper_min_clearance[i]:.3g} m below the ground "
                                 f"at t = {timed.t[i]:.2f} s")
    d_obs = obstacle_distances(robot, timed.frames, spheres)
    if config.avoidance and spheres.shape[0] and d_obs.min() < config.obstacle_clearance:
        i = int(np.argmin(d_obs))
        raise _Refused("obstacles", f"a link comes within {d_obs[i]:.3g} m of an obstacle at t = {timed.t[i]:.2f} s")
    return {
        "min_self_distance": float(batch.min_self_distance.min()),
        "min_ground_clearance": float(batch.upper_min_clearance.min()),
        "min_obstacle_distance": float(d_obs.min()) if spheres.shape[0] else None,
    }


# ---- public entry points ---------------------------------------------------------------------


def plan_trajectory(
    robot: Robot,
    start: MotionState,
    position: object,
    tangent: object,
    config: TrajectoryConfig | None = None,
    obstacles: Sequence | FloatArray | None = None,
) -> TrajectoryResult:
    """Plan a checked trajectory from ``start`` to the head goal (see the module docstring).

    Args:
        start: the state the motion starts from (t = 0).
        position: (3,) goal head tip, world frame, m. tangent: (3,) goal end tangent.
        obstacles: spheres as (M, 4) ``[x, y, z, r]`` rows or objects with ``centre`` and
            ``radius``; forwarded unchanged to the planning core when it accepts them.

    Never raises for bad goals: the result says why it failed.
    """
    config = TrajectoryConfig() if config is None else config
    t0 = time.perf_counter()
    bad_start = _bad_start(robot, start)
    if not bad_start and config.velocity_limit > robot.velocity_limit:
        bad_start = (f"velocity limit {config.velocity_limit:g} rad/s exceeds the robot's "
                     f"{robot.velocity_limit:g} rad/s (robot.yaml joint_velocity_limit)")
    if bad_start:
        return TrajectoryResult("error", bad_start, "bad_input", planning_ms=_ms(t0))
    spheres = sphere_array(obstacles)
    core_obstacles = obstacles if config.avoidance else None
    goal_plan = _plan_keyframe(robot, position, tangent, config.plan_options, None, core_obstacles)
    if not goal_plan.ok:
        return TrajectoryResult("error", goal_plan.reason, goal_plan.reason_code, goal_plan=goal_plan,
                                planning_ms=_ms(t0))
    failed = _check_configuration(robot, goal_plan.q, config, spheres)
    if failed is not None:
        return TrajectoryResult("error", f"goal configuration: {failed[1]}", failed[0], goal_plan=goal_plan,
                                planning_ms=_ms(t0))
    tip, head_tangent = head_pose(robot, start.q)
    tips, tangents = head_path(tip, head_tangent, goal_plan.goal, goal_plan.tangent,
                               config.keyframe_spacing, config.keyframe_angle)
    keyframes, dropped, previous = [np.asarray(start.q, dtype=float)], [], start.q
    for i in range(tips.shape[0] - 1):
        p = _plan_keyframe(robot, tips[i], tangents[i], config.plan_options, previous, core_obstacles)
        failed = (p.reason_code, p.reason) if not p.ok else _check_configuration(robot, p.q, config, spheres)
        if failed is None:
            keyframes.append(p.q)
            previous = p.q
        else:
            dropped.append(f"keyframe {i + 1}/{tips.shape[0]}: {failed[1]}")
    keyframes.append(goal_plan.q)
    points = np.array(keyframes)
    common = dict(goal_plan=goal_plan, head_positions=tips, head_tangents=tangents, keyframes_dropped=tuple(dropped))
    try:
        timed = _time_for_zmp(points, start, config, robot)
        minima = _dense_check(robot, timed, config, spheres)
    except _Refused as exc:
        return TrajectoryResult("error", str(exc), exc.code, planning_ms=_ms(t0), **common)
    return TrajectoryResult(
        "ok", "", "", trajectory=_output(timed.spline, timed.knots, config, points),
        min_zmp_margin=float(timed.zmp_margin.min()), min_com_margin=float(timed.com_margin.min()),
        slowdown=timed.slowdown, planning_ms=_ms(t0), **common, **minima,
    )


def _bad_start(robot: Robot, start: MotionState) -> str:
    """Why ``start`` cannot be planned from ("" if it can): non-finite or impossibly fast."""
    for name in ("q", "qd", "qdd"):
        value = np.asarray(getattr(start, name), dtype=float)
        if value.shape != (robot.n_joints,) or not np.all(np.isfinite(value)):
            return f"start state {name} must be {robot.n_joints} finite numbers"
    fast = np.abs(start.qd) > _START_SPEED_FACTOR * robot.velocity_limit
    if np.any(fast):
        j = int(np.argmax(np.abs(start.qd)))
        return (f"start state too fast: {robot.joint_names[j]} at {start.qd[j]:.3g} rad/s, above "
                f"{_START_SPEED_FACTOR} x the robot's {robot.velocity_limit:.3g} rad/s limit")
    return ""


def stop_trajectory(robot: Robot, start: MotionState, config: TrajectoryConfig | None = None) -> Trajectory:
    """Come to rest from ``start`` as fast as the rate limits allow (best effort, unchecked).

    The stop point is where the current speed carries the joints in half the braking time,
    clipped to the joint limits.
    """
    config = TrajectoryConfig() if config is None else config
    brake = max(_MIN_SEGMENT, 2.0 * float(np.abs(start.qd).max()) / config.acceleration_limit)
    target = np.clip(start.q + 0.5 * brake * start.qd, robot.lower_limits, robot.upper_limits)
    points = np.array([start.q, target])
    spline, durations = _time_for_limits(points, np.array([brake]), start, config)
    return _output(spline, np.concatenate(([0.0], np.cumsum(durations))), config, points)


def rest_state(robot: Robot) -> MotionState:
    """The rest configuration of ``config/robot.yaml`` at rest."""
    return MotionState.at_rest(rest_joint_positions(robot))


@dataclass(frozen=True)
class ActiveTrajectory:
    """A trajectory being executed: ``origin`` is the clock time (s) of its t = 0."""

    origin: float
    trajectory: Trajectory
    goal_id: str
    position: Vec3
    tangent: Vec3

    @property
    def end(self) -> float:
        return self.origin + self.trajectory.duration

    def state_at_time(self, clock: float) -> MotionState:
        return self.trajectory.state_at(clock - self.origin)


def replan_start(
    active: ActiveTrajectory | None, measured: MotionState | None, robot: Robot, now: float, lead: float
) -> tuple[MotionState, float | None]:
    """Where a new trajectory starts: ``(state, clock time of its t = 0 or None)``.

    While the active trajectory still moves at ``now + lead`` s the new one starts there, on
    it (position, velocity and acceleration continuous), and must begin at that clock time.
    Otherwise it starts from the measured state (the rest configuration when none has
    arrived) whenever it is sent (None). ``lead`` must cover planning and delivery.
    """
    switch = now + lead
    if active is not None and switch < active.end:
        return active.state_at_time(switch), switch
    return (measured if measured is not None else rest_state(robot)), None


def remaining_clearance(robot: Robot, active: ActiveTrajectory, now: float, spheres: FloatArray,
                        dt: float = 0.02) -> float:
    """Smallest d_min (m) of the active trajectory from ``now`` to its end; +inf without spheres."""
    t = np.arange(max(now - active.origin, 0.0), active.trajectory.duration + dt, dt)
    t = np.minimum(t, active.trajectory.duration)
    q = active.trajectory.spline(t)
    return float(obstacle_distances(robot, link_frames(robot, q), spheres).min())


def needs_replan(
    robot: Robot, active: ActiveTrajectory | None, now: float, obstacles, config: TrajectoryConfig
) -> bool:
    """Whether a new obstacle set makes the rest of the running trajectory unacceptable."""
    if active is None or now >= active.end or not config.avoidance:
        return False
    return remaining_clearance(robot, active, now, sphere_array(obstacles)) < config.obstacle_clearance


def config_from_parameters(p: Mapping[str, object]) -> TrajectoryConfig:
    """:class:`TrajectoryConfig` from the planner node's parameters (``config/planner.yaml`` names)."""
    return TrajectoryConfig(
        velocity_limit=p["joint_velocity_limit"], acceleration_limit=p["joint_acceleration_limit"],
        keyframe_spacing=p["keyframe_spacing"], keyframe_angle=p["keyframe_angle"], check_dt=p["check_dt"],
        output_dt=p["output_dt"], zmp_margin=p["zmp_margin"], max_slowdown=p["max_slowdown"],
        obstacle_clearance=p["obstacle_clearance"], avoidance=bool(p["avoidance"]),
        plan_options=plan_options(p["method"], p["k"] or None, p["energy_threshold"], p["window"]),
    )


def plan_options(method: str, k: float | None, energy_threshold: float, window: int) -> PlanOptions:
    """:class:`PlanOptions` for keyframes from the node's settings.

    The façade's own validity check is off: :func:`plan_trajectory` checks every keyframe
    itself (the same checks, with its stricter ``zmp_margin`` and the obstacle clearance).
    """
    return PlanOptions(k=k, method=method, check_validity=False,
                       modified=ModifiedOptions(energy_threshold=energy_threshold, window=window))


def result_values(result: TrajectoryResult) -> dict[str, float | str]:
    """The numbers of a result for the plan status; keys absent when not computed.

    SPEC §4's values under their SPEC names (``discretization_error``, ``method``,
    ``energy_max`` 1/m, ``min_obstacle_distance`` m, ``stability_margin`` m: the planned ZMP's
    smallest margin, ``planning_ms``), the others with their unit in the key.
    """
    values: dict[str, float | str] = {"reason_code": result.reason_code, "planning_ms": result.planning_ms}
    plan = result.goal_plan
    if plan is not None and plan.discretization is not None:
        values.update(
            method=plan.discretization.method,
            discretization_error=plan.discretization.error,
            energy_max=float(plan.discretization.local_energy.max()),
            head_error_m=float(plan.head_error),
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
