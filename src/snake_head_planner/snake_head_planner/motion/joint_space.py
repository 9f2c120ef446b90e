"""Joint-space motion planning with OMPL: a valid path between two configurations.

The fallback for goals whose straight head path (the paper's keyframes, Fig. 21) is refused:
from the rest pose, lifting the flat upper part while it lies beyond the half-disc base tips
the centre of mass out of the support; a path in joint space can first curl it up over the
links still on the ground. :func:`plan_joint_path` returns waypoints only; time scaling, the ZMP slow-down
and the dense check are the trajectory pipeline's.

* **State space:** the moving joints (default joint_8..joint_16: the upper part and the yaw
  joint where it leaves the base), bounded by their joint limits; the others held at the
  start's values. The base (links 1-8) stays on its arc: it is the support polygon the
  stability test relies on and a plan puts it on the same arc for every goal, so start and
  goal agree on joints 1-7 (checked).
* **State validity:** any callable ``is_valid(q (16,)) -> bool`` (the fast check of
  :mod:`~snake_head_planner.judge.fast_validity`), wrapped so that an exception counts as invalid.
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
* **Budget** (:class:`~snake_head_planner.judge.joint_checks.Budget`): ``planning_work`` state checks for the lifts,
  the straight check and the planner together, so that the same goal and seed give the same
  path, or the same refusal, whatever the machine's load; OMPL's termination condition counts
  them (looked at once an iteration, so a search stops at the same iteration every time, up to
  one iteration's checks past the budget). ``planning_time`` is a wall-clock safety cap only.
  The shortcut's checks are counted in ``validity_checks`` but not bounded by the budget.
* **Links resting on the ground** (:func:`plan_joint_motion`, :mod:`~snake_head_planner.judge.ground_contact`): lifted
  first by the pitch joints alone, then the motion in the air, then set down at the goal; a
  resting link is never dragged (that slid the sim's base by 0.3 m).
* **Joint 8 turns alone** (:func:`_air_motion`): link 9 always rests on the ground, and joint 8
  turning it under the raised part's load turned the whole robot in the sim (up to 63 mm,
  9.7 deg). In the air the upper part therefore takes the goal's shape with joint 8 held and
  joint 8 turns last (or turns first, in the start's shape), whichever turn the friction check
  (:mod:`~snake_head_planner.judge.friction`) accepts: the raised part's shape decides how much of the weight link 9
  carries while it is dragged.

OMPL is imported on first use (it costs start-up time); its log is silenced, and every OMPL
object is released before returning (nanobind reports objects still alive at interpreter
exit as "leaked" on stderr).

Units: rad; seconds; work in state checks.
"""

from __future__ import annotations

import gc
import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge import ground_contact
from snake_head_planner.judge.joint_checks import (
    Budget,
    Guarded,
    MotionChecks,
    default_moving_joints,
    motion_step,
    segment_valid,
)
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector
from snake_head_planner.motion.lift import LiftCache, lift_path

PLANNERS = ("RRTConnect", "RRT", "BKPIECE1", "LBKPIECE1", "KPIECE1", "PRM")
DEFAULT_PLANNER = "RRTConnect"
# m, largest link-point displacement between checked states: half the smallest feature a motion
# must not jump, 1 cm (the 43 mm link section, the paper's 5 cm spheres are far larger; the
# timed trajectory's dense check looks again). bench/reach.py: 2 mm costs 2x the time of 5 mm.
DEFAULT_RESOLUTION = 0.005
# state checks of a joint-space motion (lifts, straight check, OMPL). bench/reach.py's 400 from-rest and
# pair plans use at most 6,543 (p95 3,203 from rest, 4,861 between goals); a long OMPL search checks
# ~31,000 states/s on an idle machine (the lift's one-at-a-time checks ~8,000/s), so the 2 s that
# bounded the planner before were at most ~62,000: 80,000 keeps a quarter above that, and an OMPL
# search that finds nothing is refused after ~2.6 s idle
DEFAULT_PLANNING_WORK = 80_000
# s, wall-clock safety cap: the default work takes at most ~10 s idle (all of it single-state lift checks,
# ~8,000/s; ~2.6 s in OMPL), so the cap ends a search only on a machine about 3 times slower than idle
DEFAULT_PLANNING_TIME = 30.0
# rad: held joints of start and goal may differ by round-off (the base arc discretized once per
# plan and once for the rest pose agree to ~1e-16 rad); the path's last state is the goal itself
_HELD_TOL = 1e-9


@dataclass(frozen=True)
class JointPathInfo:
    """What :func:`plan_joint_path` did.

    Attributes:
        code: :attr:`ReasonCode.OK`, :attr:`ReasonCode.NO_PATH` (nothing found within the
            budget) or :attr:`ReasonCode.BAD_INPUT` (the start or the goal itself is not valid:
            :attr:`invalid_end` says which).
        reason: "" when ok, else a sentence (for no path: which bound ran out, the state
            checks and the time spent).
        planner: the OMPL planner's name.
        seconds: wall time spent in all, s.
        simplify_seconds: of which path simplification, s.
        step: joint-space distance between checked states along an edge, rad.
        validity_checks: states judged by ``is_valid`` (the work, planning_work's unit).
        length: joint-space length of the returned path, rad (0 without one).
        exhausted: the bound that ended a search without a path: "planning_work",
            "planning_time" (the load-dependent safety cap) or "" (none).
        invalid_end: "start" or "goal" for a path refused because that end is not valid, else "".
    """

    code: ReasonCode
    reason: str
    planner: str
    seconds: float
    simplify_seconds: float
    step: float
    validity_checks: int
    length: float
    exhausted: str = ""
    invalid_end: str = ""

    @property
    def ok(self) -> bool:
        return self.code is ReasonCode.OK


def _import_ompl():
    from ompl import base as ob, geometric as og, util as ou  # lazy: the library costs start-up time

    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # also hides the "seed changed after start" notice
    return ob, og, ou


def check_planning_work(planning_work: object) -> int:
    """``planning_work`` as an int: ValueError unless it is a whole number of state checks >= 1."""
    if isinstance(planning_work, bool) or not isinstance(planning_work, numbers.Integral) or planning_work < 1:
        raise ValueError(f"planning_work must be a whole number of state checks >= 1, got {planning_work!r}")
    return int(planning_work)


def _check_arguments(robot, start_q, goal_q, moving_joints, planning_time, planner, planning_work):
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
    check_planning_work(planning_work)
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
    planning_work: int = DEFAULT_PLANNING_WORK,
) -> tuple[FloatArray | None, JointPathInfo]:
    """A valid joint-space path from ``start_q`` to ``goal_q`` (16,) rad, or None.

    Args:
        is_valid: state validity of a whole (16,) joint vector.
        moving_joints: 0-based indices of the joints planned for (default
            :func:`default_moving_joints`); the others are held at the start's values and
            must equal the goal's (to 1e-9 rad).
        planning_time: s, wall-clock safety cap of the straight-segment check and the sampling
            planner together (the shortcut after it is bounded by its step count).
        seed: OMPL's random seed (same seed and ``planning_work``: same path for RRTConnect,
            whatever the machine's load, unless the ``planning_time`` cap ends the search).
        planner: one of :data:`PLANNERS`.
        resolution: m, largest link-point displacement between checked states (see
            :func:`motion_step`).
        planning_work: state checks the straight-segment check and the sampling planner may
            use together (:class:`~snake_head_planner.judge.joint_checks.Budget`).

    Returns:
        ``(path, info)``: path (K, 16) rad from start to goal, every waypoint and every
        ``info.step`` along the straight joint-space segments between them valid; None with
        ``info.code`` NO_PATH or BAD_INPUT (``info.invalid_end``) otherwise.

    Raises:
        ValueError: for malformed arguments (shapes, non-finite values, held joints that
            differ, ``planning_time`` outside (0, 600] s, ``planning_work`` not a whole number
            >= 1, an unknown planner).
    """
    t0 = time.perf_counter()
    moving_joints = default_moving_joints(robot) if moving_joints is None else moving_joints
    start, goal, moving = _check_arguments(robot, start_q, goal_q, moving_joints, planning_time, planner,
                                           planning_work)
    step = motion_step(robot, moving, resolution)
    idx = np.array(moving)
    calls = [0]
    checked = Guarded(is_valid, calls)
    budget = Budget(int(planning_work), planning_time, calls, t0)

    def full_valid(values: Sequence[float]) -> bool:
        q = start.copy()
        q[idx] = values
        return checked(q)

    def info(code: ReasonCode, reason: str, simplify: float = 0.0, length: float = 0.0,
             exhausted: str = "", invalid_end: str = "") -> JointPathInfo:
        return JointPathInfo(code, reason, planner, time.perf_counter() - t0, simplify, step, calls[0], length,
                             exhausted, invalid_end)

    for end, q in (("start", start), ("goal", goal)):
        if not full_valid(q[idx]):
            return None, info(ReasonCode.BAD_INPUT, f"the {end} configuration is not valid", invalid_end=end)
    if segment_valid(start, goal, step, checked):
        return np.stack((start, goal)), info(ReasonCode.OK, "", 0.0, float(np.linalg.norm(goal - start)))
    path, simplify = _solve(robot, start, goal, idx, full_valid, budget, seed, planner, step,
                            checked if hasattr(checked, "many") else None)
    if path is None:
        return None, info(ReasonCode.NO_PATH, budget.why("no joint-space path found"), exhausted=budget.exhausted())
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return path, info(ReasonCode.OK, "", simplify, length)


# planners that ask the motion validator only "is this edge valid?" (not the last valid state)
_BATCHED_MOTION_PLANNERS = ("RRTConnect", "RRT", "PRM")


def _batched_motion_validator(ob, si, start: JointVector, idx: FloatArray, step: float, check):
    """An OMPL motion validator that checks an edge as :func:`segment_valid` does, its states in
    batches through ``check.many``: OMPL's discrete validator asks for them one at a time, a
    Python call each. Held joints come from ``start``."""

    class BatchedMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2) -> bool:  # noqa: N802 - OMPL's name
            a, b = start.copy(), start.copy()
            a[idx] = [s1[k] for k in range(idx.size)]
            b[idx] = [s2[k] for k in range(idx.size)]
            return segment_valid(a, b, step, check)

    return BatchedMotionValidator(si)


def _solve(robot, start, goal, idx, full_valid, budget, seed, planner, step, batched=None):
    """(path (K, 16) or None, simplification seconds), the planner stopped when ``budget`` is
    used up; every OMPL object dies here. ``batched``: a checker of whole joint vectors with
    ``many`` for the motion validator (see :func:`_batched_motion_validator`)."""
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
    validator = None
    if batched is not None and planner in _BATCHED_MOTION_PLANNERS:
        validator = _batched_motion_validator(ob, si, start, idx, step, batched)
        si.setMotionValidator(validator)
    a, b = space.allocState(), space.allocState()
    for k, j in enumerate(idx):
        a[k], b[k] = float(start[j]), float(goal[j])
    setup.setStartAndGoalStates(a, b)
    setup.setPlanner(getattr(og, planner)(si))
    # no period: evaluated in the planner's own thread at the top of each iteration, a point
    # that depends on the work done only (a period polls it from a second thread, by the clock)
    done = ob.PlannerTerminationCondition(lambda: bool(budget.exhausted()))
    try:
        setup.solve(done)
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
        del setup, si, space, bounds, a, b, validator, done
        gc.collect()  # the checker closure and the setup reference each other


def _air_motion(robot: Robot, start: JointVector, goal: JointVector, checks: MotionChecks, step: float,
                budget: Budget, seed: int, planner: str, resolution: float) -> tuple[FloatArray | None, JointPathInfo]:
    """The motion in the air from ``start`` to ``goal`` (16,) (:func:`plan_joint_path` with
    ``checks.air``), joint 8 turned on its own where the base holds: the upper part first takes
    the goal's shape with joint 8 held and joint 8 turns last, or joint 8 turns first in the
    start's shape, the first of the two turns that ``checks.air`` (every ``step`` rad) and
    ``checks.slips`` accept; with neither (or no ``checks.slips``) one path over all the
    moving joints, which the trajectory's dense check judges."""
    j8 = robot.n_base_links - 1  # joint 8: the yaw joint where the upper part leaves the base
    if checks.slips is not None and start[j8] != goal[j8]:
        others = tuple(j for j in default_moving_joints(robot) if j != j8)
        for shape in _turn_shapes(robot, start, goal, seed):
            if budget.exhausted():
                break
            a, b = shape.copy(), shape.copy()  # the turn: joint 8 alone, in this shape
            a[j8], b[j8] = start[j8], goal[j8]
            if not (checks.air(a) and checks.air(b)) or checks.slips(_edge_samples(a, b, step)[::_TURN_COARSE]) \
                    or checks.slips(_edge_samples(a, b, step)) or not segment_valid(a, b, step, checks.air):
                continue
            legs = []
            for lo, hi in ((start, a), (b, goal)):
                if np.array_equal(lo, hi):
                    legs.append(lo[None])
                    continue
                work_left, time_left = budget.remaining()
                leg, part = plan_joint_path(robot, lo, hi, checks.air, others, max(time_left, 1e-9), seed, planner,
                                            resolution, work_left)
                if leg is None:
                    break
                legs.append(leg)
            if len(legs) == 2:
                return np.vstack(legs), part
    work_left, time_left = budget.remaining()
    # the clock moved on since the check above: a cap that ran out meanwhile ends the search at once
    return plan_joint_path(robot, start, goal, checks.air, None, max(time_left, 1e-9), seed, planner, resolution,
                           work_left)


# the shapes of the upper part joint 8 may turn in, after the goal's and the start's own: random
# ones folded back over the base (the raised part's weight then rests on the base, not on link 9)
_TURN_CANDIDATES = 48
_TURN_COARSE = 8  # a turn's friction is looked at on every 8th state first (most shapes fail there)
_FOLD_DEG = {"pitch": (30.0, 96.0), "yaw": (-30.0, 30.0)}  # deg, the folded shapes' joint ranges


def _turn_shapes(robot: Robot, start: JointVector, goal: JointVector, seed: int):
    """Shapes (16,) of the upper part (joints 9-16; joint 8 is set by the turn) to turn joint 8
    in: the goal's, the start's, then ``_TURN_CANDIDATES`` folded back over the base (pitch
    joints 30-96 deg, yaw joints within 30 deg), drawn from ``seed``: the same goal, the same
    shapes."""
    yield goal
    yield start
    rng = np.random.default_rng([int(seed), 8])
    first = robot.n_base_links  # joint 9
    kinds = robot.joint_types[first:]
    low = np.radians([_FOLD_DEG[k][0] for k in kinds])
    high = np.radians([_FOLD_DEG[k][1] for k in kinds])
    for _ in range(_TURN_CANDIDATES):
        shape = goal.copy()
        shape[first:] = rng.uniform(low, high)
        yield shape


def _edge_samples(a: JointVector, b: JointVector, step: float) -> FloatArray:
    """(K, 16) states every ``step`` rad (at most) on the straight segment a -> b, both ends included."""
    count = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
    return a + (b - a) * (np.arange(count + 1)[:, None] / count)


def plan_joint_motion(
    robot: Robot,
    start_q: JointVector,
    goal_q: JointVector,
    checks: MotionChecks,
    planning_time: float = DEFAULT_PLANNING_TIME,
    seed: int = 1,
    planner: str = DEFAULT_PLANNER,
    resolution: float = DEFAULT_RESOLUTION,
    planning_work: int = DEFAULT_PLANNING_WORK,
    lifts: LiftCache | None = None,
) -> tuple[FloatArray | None, JointPathInfo]:
    """A joint-space motion over joint_8..joint_16 that drags no link along the ground.

    In three parts (:mod:`~snake_head_planner.judge.ground_contact`): the links resting on the ground at the start
    (the whole flat upper part in the rest pose) are lifted by the pitch joints alone
    (:func:`lift_path`); :func:`plan_joint_path` moves the robot in the air (``checks.air``:
    links 10-17 clear of the ground) to the goal with its resting links lifted; they are set
    down by the reverse of the goal's own lift. ``planning_work`` (state checks) bounds the
    three together, ``planning_time`` (s) is their wall-clock safety cap.

    Returns:
        ``(path (K, 16) rad or None, info)`` as :func:`plan_joint_path`; the lifts' states
        and checks are counted in ``info``.
    """
    t0 = time.perf_counter()
    start, goal, moving = _check_arguments(robot, start_q, goal_q, default_moving_joints(robot), planning_time, planner,
                                           planning_work)
    step = motion_step(robot, moving, resolution)
    calls = [0]
    budget = Budget(int(planning_work), planning_time, calls, t0)
    guarded = MotionChecks(*(Guarded(c, calls) for c in (checks.state, checks.air, checks.lift)), checks.slips)

    def info(code: ReasonCode, reason: str, simplify: float = 0.0, length: float = 0.0,
             invalid_end: str = "") -> JointPathInfo:
        exhausted = budget.exhausted() if code is ReasonCode.NO_PATH else ""
        return JointPathInfo(code, reason, planner, time.perf_counter() - t0, simplify, step, calls[0], length,
                             exhausted, invalid_end)

    for end, q in (("start", start), ("goal", goal)):
        if not guarded.state(q):
            return None, info(ReasonCode.BAD_INPUT, f"the {end} configuration is not valid", invalid_end=end)
    ends = []
    for name, q in (("start", start), ("goal", goal)):
        lift = lift_path(robot, q, guarded, step, budget, lifts) if ground_contact.any_resting(robot, q) else q[None]
        if lift is None:
            return None, info(ReasonCode.NO_PATH,
                              budget.why(f"no lift of the links resting on the ground at the {name} found"))
        ends.append(lift)
    up, down = ends[0], ends[1][::-1]
    if budget.exhausted():
        return None, info(ReasonCode.NO_PATH, budget.why("no joint-space path found"))
    middle, part = _air_motion(robot, up[-1], down[0], guarded, step, budget, seed, planner, resolution)
    if middle is None:
        if part.invalid_end:
            return None, info(ReasonCode.NO_PATH, f"the lifted {part.invalid_end} is not valid in the air")
        return None, info(ReasonCode.NO_PATH, budget.why("no joint-space path found"))
    path = np.vstack((up, middle[1:], down[1:]))
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return path, info(ReasonCode.OK, "", part.simplify_seconds, length)
