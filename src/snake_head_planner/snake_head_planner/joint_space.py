"""Joint-space motion planning with OMPL: a valid path between two configurations.

The fallback for goals whose straight head path (the paper's keyframes, Fig. 21) is refused:
from the rest pose, lifting the flat upper part while it lies beyond the half-disc base tips
the centre of mass out of the support; a path in joint space can first swing the head over
the base. :func:`plan_joint_path` returns waypoints only; time scaling, the ZMP slow-down
and the dense check are the trajectory pipeline's.

* **State space:** the moving joints (default joint_8..joint_16: the upper part and the yaw
  joint where it leaves the base), bounded by their joint limits; the others held at the
  start's values. The base (links 1-8) stays on its arc: it is the support polygon the
  stability test relies on and a plan puts it on the same arc for every goal, so start and
  goal agree on joints 1-7 (checked).
* **State validity:** any callable ``is_valid(q (16,)) -> bool`` (the fast check of
  :mod:`.fast_validity`), wrapped so that an exception counts as invalid.
* **Motion validity:** OMPL's discrete motion validator checks states every ``step`` rad
  (Euclidean joint-space distance) along each edge. A joint-space move ``dq`` moves any
  point of the link boxes by at most ``sum_j |dq_j| r_j <= ||dq|| sqrt(sum_j r_j^2)`` (Cauchy–
  Schwarz), with ``r_j`` = arc length from joint j to the head tip plus the box's half
  diagonal (a bound on the point's distance from joint j's axis). So with
  ``step = resolution / sqrt(sum_j r_j^2)`` no link point moves more than ``resolution``
  (m) between checked states, and a violation thinner than that (a sphere, a box, the
  ground or the support polygon's edge entered and left between two checks) is the only
  kind that can be stepped over; the dense check of the timed trajectory looks again.
* **Planner:** chosen by measurement in ``bench/reach.py`` (RRTConnect by default), seeded
  with ``ompl.util.RNG.setSeed``, after a check of the straight segment (often enough
  valid); the path is shortcut with OMPL's ``reduceVertices`` (bounded by its step count).
* **From a flat upper part** (:func:`plan_joint_motion`): swing it on the ground to a
  lift-off state over the base, then lift (see there).

OMPL is imported on first use (it costs start-up time); its log is silenced, and every OMPL
object is released before returning (nanobind reports objects still alive at interpreter
exit as "leaked" on stderr).

Units: rad; seconds.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from . import stability
from .kinematics import chain_points_from_frames, link_frames
from .robot import Robot
from .types import FloatArray, JointVector

PLANNERS = ("RRTConnect", "RRT", "BKPIECE1", "LBKPIECE1", "KPIECE1", "PRM")
DEFAULT_PLANNER = "RRTConnect"
# m, largest link-point displacement between checked states: half the smallest feature a motion
# must not jump, 1 cm (the 43 mm link section, the paper's 5 cm spheres are far larger; the
# timed trajectory's dense check looks again). bench/reach.py: 2 mm costs 2x the time of 5 mm.
DEFAULT_RESOLUTION = 0.005
DEFAULT_PLANNING_TIME = 2.0  # s
# rad: held joints of start and goal may differ by round-off (the base arc discretized once per
# plan and once for the rest pose agree to ~1e-16 rad); the path's last state is the goal itself
_HELD_TOL = 1e-9
# a validity checker that raises one of these refuses the state instead of ending the plan
_CHECKER_ERRORS = (ValueError, TypeError, ArithmeticError, IndexError)
_MIN_SOLVE_TIME = 1e-3  # s, what the sampling planner gets when the straight check used the budget
_LIFT_SAMPLES = 2000  # yaw configurations drawn for a lift-off state
_LIFT_TRIES = 8  # lift-off states tried for a straight lift to the goal
_LIFT_EXTRA = 0.01  # m of CoM margin beyond the validity's, room for the CoM to move while lifting


@dataclass(frozen=True)
class JointPathInfo:
    """What :func:`plan_joint_path` did.

    Attributes:
        status: "ok", "no_path" (nothing found within the budget), "invalid_start" or
            "invalid_goal".
        reason: "" when ok, else a sentence (with the time spent for "no_path").
        planner: the OMPL planner's name.
        seconds: wall time spent in all, s.
        simplify_seconds: of which path simplification, s.
        step: joint-space distance between checked states along an edge, rad.
        validity_checks: calls of ``is_valid``.
        length: joint-space length of the returned path, rad (0 without one).
    """

    status: str
    reason: str
    planner: str
    seconds: float
    simplify_seconds: float
    step: float
    validity_checks: int
    length: float

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def default_moving_joints(robot: Robot) -> tuple[int, ...]:
    """0-based indices of joint_8..joint_16: the joint where the upper part leaves the base
    and every upper joint."""
    return tuple(range(robot.n_base_links - 1, robot.n_joints))


def motion_step(robot: Robot, moving_joints: Sequence[int], resolution: float) -> float:
    """Joint-space step (rad) that moves no link-box point more than ``resolution`` (m).

    ``r_j`` = arc length from joint j to the head tip + half the section diagonal bounds the
    distance of any box point beyond joint j from its axis, so a move dq displaces a point by
    at most ``||dq|| sqrt(sum_j r_j^2)`` (see the module docstring).
    """
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise ValueError(f"resolution must be a positive length (m), got {resolution!r}")
    s = robot.joint_arclengths  # (18,) tail, joints 1..16, head tip
    rho = 0.5 * math.hypot(*robot.section)
    r = np.array([s[-1] - s[j + 1] + rho for j in moving_joints])
    return resolution / float(np.sqrt(np.sum(r * r)))


def _import_ompl():
    from ompl import base as ob, geometric as og, util as ou  # lazy: the library costs start-up time

    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # also hides the "seed changed after start" notice
    return ob, og, ou


def _check_arguments(robot, start_q, goal_q, moving_joints, planning_time, planner):
    start = np.array(start_q, dtype=float)
    goal = np.array(goal_q, dtype=float)
    n = robot.n_joints
    for name, q in (("start_q", start), ("goal_q", goal)):
        if q.shape != (n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{name} must be {n} finite joint angles (rad), got {q!r}")
    moving = tuple(int(j) for j in moving_joints)
    if not moving or len(set(moving)) != len(moving) or min(moving) < 0 or max(moving) >= n:
        raise ValueError(f"moving_joints must be distinct joint indices in 0..{n - 1}, got {moving_joints!r}")
    held = np.setdiff1d(np.arange(n), moving)
    if np.any(np.abs(start[held] - goal[held]) > _HELD_TOL):
        j = int(held[np.argmax(np.abs(start[held] - goal[held]))])
        raise ValueError(f"{robot.joint_names[j]} is held but differs between start ({start[j]:.6g} rad) "
                         f"and goal ({goal[j]:.6g} rad)")
    if not (math.isfinite(planning_time) and 0.0 < planning_time <= 600.0):
        raise ValueError(f"planning_time must be in (0, 600] s, got {planning_time!r}")
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; expected one of {', '.join(PLANNERS)}")
    return start, goal, moving


def plan_joint_path(
    robot: Robot,
    start_q: JointVector,
    goal_q: JointVector,
    is_valid: Callable[[JointVector], bool],
    moving_joints: Sequence[int] | None = None,
    planning_time: float = DEFAULT_PLANNING_TIME,
    seed: int = 1,
    planner: str = DEFAULT_PLANNER,
    resolution: float = DEFAULT_RESOLUTION,
) -> tuple[FloatArray | None, JointPathInfo]:
    """A valid joint-space path from ``start_q`` to ``goal_q`` (16,) rad, or None.

    Args:
        is_valid: state validity of a whole (16,) joint vector.
        moving_joints: 0-based indices of the joints planned for (default
            :func:`default_moving_joints`); the others are held at the start's values and
            must equal the goal's (to 1e-9 rad).
        planning_time: s, wall-clock budget of the straight-segment check and the sampling
            planner together (the shortcut after it is bounded by its step count, ~0.1-0.5 s).
        seed: OMPL's random seed (same seed, same machine load: same path for RRTConnect).
        planner: one of :data:`PLANNERS`.
        resolution: m, largest link-point displacement between checked states (see
            :func:`motion_step`).

    Returns:
        ``(path, info)``: path (K, 16) rad from start to goal, every waypoint and every
        ``info.step`` along the straight joint-space segments between them valid; None with
        ``info.status`` "no_path", "invalid_start" or "invalid_goal" otherwise.

    Raises:
        ValueError: for malformed arguments (shapes, non-finite values, held joints that
            differ, a budget outside (0, 600] s, an unknown planner).
    """
    t0 = time.perf_counter()
    moving_joints = default_moving_joints(robot) if moving_joints is None else moving_joints
    start, goal, moving = _check_arguments(robot, start_q, goal_q, moving_joints, planning_time, planner)
    step = motion_step(robot, moving, resolution)
    idx = np.array(moving)
    calls = [0]

    def full_valid(values: Sequence[float]) -> bool:
        calls[0] += 1
        q = start.copy()
        q[idx] = values
        try:
            return bool(is_valid(q))
        except _CHECKER_ERRORS:
            return False

    def info(status: str, reason: str, simplify: float = 0.0, length: float = 0.0) -> JointPathInfo:
        return JointPathInfo(status, reason, planner, time.perf_counter() - t0, simplify, step, calls[0], length)

    if not full_valid(start[idx]):
        return None, info("invalid_start", "the start configuration is not valid")
    if not full_valid(goal[idx]):
        return None, info("invalid_goal", "the goal configuration is not valid")
    if segment_valid(start, goal, step, lambda q: full_valid(q[idx])):
        return np.stack((start, goal)), info("ok", "", 0.0, float(np.linalg.norm(goal - start)))
    left = max(planning_time - (time.perf_counter() - t0), _MIN_SOLVE_TIME)
    path, simplify = _solve(robot, start, goal, idx, full_valid, left, seed, planner, step)
    if path is None:
        spent = time.perf_counter() - t0
        return None, info("no_path", f"no joint-space path found in {spent:.2f} s (budget {planning_time:.3g} s)")
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return path, info("ok", "", simplify, length)


def segment_valid(a: JointVector, b: JointVector, step: float, is_valid: Callable[[JointVector], bool]) -> bool:
    """Whether every state at most ``step`` rad apart on the straight segment a -> b (16,) is
    valid (end points included), checked coarse to fine (an obstacle in the middle is found
    after a few calls, as OMPL's discrete motion validator does)."""
    count = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
    if not (is_valid(a) and is_valid(b)):
        return False
    seen = {0, count}
    stride = 1 << max(0, (count - 1).bit_length())
    while stride >= 1:
        for i in range(stride, count, stride):
            if i not in seen:
                seen.add(i)
                if not is_valid(a + (b - a) * (i / count)):
                    return False
        stride //= 2
    return True


def _solve(robot, start, goal, idx, full_valid, planning_time, seed, planner, step):
    """(path (K, 16) or None, simplification seconds); every OMPL object dies here."""
    ob, og, ou = _import_ompl()
    ou.RNG.setSeed(int(seed))
    n = len(idx)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for k, j in enumerate(idx):
        bounds.setLow(k, float(robot.lower_limits[j]))
        bounds.setHigh(k, float(robot.upper_limits[j]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: full_valid([s[k] for k in range(n)]))
    si = setup.getSpaceInformation()
    si.setStateValidityCheckingResolution(step / si.getMaximumExtent())
    a, b = space.allocState(), space.allocState()
    for k, j in enumerate(idx):
        a[k], b[k] = float(start[j]), float(goal[j])
    setup.setStartAndGoalStates(a, b)
    setup.setPlanner(getattr(og, planner)(si))
    try:
        setup.solve(float(planning_time))
        if not setup.haveExactSolutionPath():
            return None, 0.0
        t_simplify = time.perf_counter()
        found = setup.getSolutionPath()
        # bounded shortcutting (simplify(time) keeps perturbing a finished path until the
        # clock runs out); each try is one motion check
        simplifier = og.PathSimplifier(si)
        simplifier.reduceVertices(found)
        simplify = time.perf_counter() - t_simplify
        path = np.tile(start, (found.getStateCount(), 1))
        for i in range(found.getStateCount()):
            s = found.getState(i)
            path[i, idx] = [s[k] for k in range(n)]
        path[0], path[-1] = start, goal  # exact end points (held joints to the last bit)
        return path, simplify
    finally:
        del setup, si, space, bounds, a, b
        gc.collect()  # the checker closure and the setup reference each other


# ---- from a flat upper part: swing it over the base on the ground, then lift -----------------


def base_polygon_margins(robot: Robot, q: FloatArray) -> FloatArray:
    """(N,) signed distance (m, > 0 inside) of the centre of mass of each q (N, 16) to the
    polygon of the tail and base joints alone (Eq. 25): a state with a positive margin stays
    statically stable however its upper part is lifted, as long as the CoM stays put."""
    frames = link_frames(robot, q)
    points = chain_points_from_frames(robot, frames[0]).copy()
    points[robot.n_base_links + 1 :, 2] = 1.0  # m, far above the ground: base support only
    polygon = stability.support_polygon(robot, points)
    return stability.signed_margin(polygon, stability.centre_of_mass(robot, frames)[..., :2])


def grounded(robot: Robot, q: JointVector, com_margin: float) -> bool:
    """Whether lifting the upper part of ``q`` would tip the robot: an upper chain point rests
    on the ground and the CoM is not ``com_margin`` inside the base joints' polygon."""
    points = chain_points_from_frames(robot, link_frames(robot, q))
    on_ground = bool(np.any(points[robot.n_base_links + 1 :, 2] <= stability.CONTACT_HEIGHT))
    return on_ground and float(base_polygon_margins(robot, q[None])[0]) <= com_margin


def lift_off_states(
    robot: Robot, start_q: JointVector, goal_q: JointVector, is_valid: Callable[[JointVector], bool],
    com_margin: float, seed: int, count: int = _LIFT_TRIES, samples: int = _LIFT_SAMPLES,
) -> list[JointVector]:
    """Up to ``count`` valid states with the start's pitch joints (the upper part as flat as at
    the start) and sampled upper yaw joints whose CoM is ``com_margin + _LIFT_EXTRA`` inside
    the base joints' polygon, nearest the goal's yaw angles first (of ``samples`` drawn)."""
    rng = np.random.default_rng(seed)
    yaw = np.array([j for j in default_moving_joints(robot) if robot.joint_types[j] == "yaw"])
    q = np.tile(np.asarray(start_q, dtype=float), (samples, 1))
    q[:, yaw] = rng.uniform(robot.lower_limits[yaw], robot.upper_limits[yaw], (samples, yaw.size))
    q = q[base_polygon_margins(robot, q) > com_margin + _LIFT_EXTRA]
    out = []
    for row in q[np.argsort(np.linalg.norm(q[:, yaw] - np.asarray(goal_q)[yaw], axis=1))]:
        if len(out) == count:
            break
        if is_valid(row):
            out.append(row)
    return out


def plan_joint_motion(
    robot: Robot,
    start_q: JointVector,
    goal_q: JointVector,
    is_valid: Callable[[JointVector], bool],
    com_margin: float = 0.0,
    planning_time: float = DEFAULT_PLANNING_TIME,
    seed: int = 1,
    planner: str = DEFAULT_PLANNER,
    resolution: float = DEFAULT_RESOLUTION,
) -> tuple[FloatArray | None, JointPathInfo]:
    """:func:`plan_joint_path` over joint_8..joint_16, through a lift-off state when needed.

    From a start whose upper part lies on the ground beyond the base (the rest pose), no
    lifted state near the start is stable and the stable flat states are a thin slab (chain
    points within ``stability.CONTACT_HEIGHT`` of the ground) that random sampling never
    hits. Then the motion goes in two phases: the yaw joints alone swing the flat upper part
    to one of the :func:`lift_off_states` (pitch held, a 5-D plan) — the first from which a
    straight lift reaches the goal, else the nearest —, and from there all nine joints lift it
    to the goal. ``com_margin`` is the validity's CoM margin (m).
    """
    t0 = time.perf_counter()
    start = np.asarray(start_q, dtype=float)
    if not grounded(robot, start, com_margin):
        return plan_joint_path(robot, start, goal_q, is_valid, None, planning_time, seed, planner, resolution)
    goal = np.asarray(goal_q, dtype=float)
    step = motion_step(robot, default_moving_joints(robot), resolution)
    calls = [0]

    def counted(q: JointVector) -> bool:
        calls[0] += 1
        try:
            return bool(is_valid(q))
        except _CHECKER_ERRORS:
            return False

    def info(status: str, reason: str = "", simplify: float = 0.0, length: float = 0.0) -> JointPathInfo:
        spent = time.perf_counter() - t0
        if status == "no_path" and not reason:
            reason = f"no joint-space path found in {spent:.2f} s (budget {planning_time:.3g} s)"
        return JointPathInfo(status, reason, planner, spent, simplify, step, calls[0], length)

    if not counted(start):
        return None, info("invalid_start", "the start configuration is not valid")
    if not counted(goal):
        return None, info("invalid_goal", "the goal configuration is not valid")
    candidates = lift_off_states(robot, start, goal, counted, com_margin, seed)
    if not candidates:
        return None, info("no_path", "no valid lift-off state: the flat upper part cannot be swung over the base")
    # a lift-off state from which the goal is a straight lift spares the sampling planner
    straight = next((c for c in candidates if segment_valid(c, goal, step, counted)), None)
    mid = candidates[0] if straight is None else straight
    yaw = [j for j in default_moving_joints(robot) if robot.joint_types[j] == "yaw"]
    first, a = plan_joint_path(robot, start, mid, counted, yaw, planning_time, seed, planner, resolution)
    if first is None:
        return None, info("no_path")
    simplify = a.simplify_seconds
    if straight is not None:
        second = np.stack((mid, goal))
    else:
        left = planning_time - (time.perf_counter() - t0)
        if left <= 0.0:
            return None, info("no_path")
        second, b = plan_joint_path(robot, mid, goal, counted, None, left, seed + 1, planner, resolution)
        if second is None:
            return None, info("no_path")
        simplify += b.simplify_seconds
    path = np.vstack((first, second[1:]))
    return path, info("ok", "", simplify, float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()))
