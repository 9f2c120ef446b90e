"""State and edge checks of a joint-space motion: which states a motion may pass through, and
whether a straight joint-space edge between two states is valid at every ``step`` rad.

Shared by the sampling planner (:mod:`~snake_head_planner.motion.joint_space`, OMPL's state and motion validators) and
the lift off the ground (:mod:`~snake_head_planner.motion.lift`). A check is any callable ``q (16,) ->
bool``; one with a
``many`` method (``(N, 16) -> (N,) bool``, :class:`StateCheck` over
:meth:`~snake_head_planner.judge.fast_validity.FastValidity.valid_many`) gets an edge's states in batches. What a search
may spend is a :class:`Budget` of state checks.

Units: rad, m, s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from snake_head_planner.model import tolerances
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector

# a validity checker that raises one of these refuses the state instead of ending the plan
_CHECKER_ERRORS = (ValueError, TypeError, ArithmeticError, IndexError)
# m, how far joints 10..tip stay above the ground in the air: twice the height below which a
# point rests (tolerances.CONTACT_HOLD), so that the timed quintic, which rounds the corners of
# the path, does not dip a point back into "resting" while the motion in the air turns it (at
# 1x a spliced stream goal was refused for dragging joint_11 1.1 mm where the lift ends)
AIR_CLEARANCE = 2.0 * tolerances.CONTACT_HOLD


def default_moving_joints(robot: Robot) -> tuple[int, ...]:
    """0-based indices of joint_8..joint_16: the joint where the upper part leaves the base
    and every upper joint."""
    return tuple(range(robot.n_base_links - 1, robot.n_joints))


def motion_step(robot: Robot, moving_joints: Sequence[int], resolution: float) -> float:
    """Joint-space step (rad) that moves no link-box point more than ``resolution`` (m).

    ``r_j`` = arc length from joint j to the head tip + half the section diagonal bounds the
    distance of any box point beyond joint j from its axis, so a move dq displaces a point by
    at most ``||dq|| sqrt(sum_j r_j^2)`` (see :mod:`~snake_head_planner.motion.joint_space`).
    """
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise ValueError(f"resolution must be a positive length (m), got {resolution!r}")
    s = robot.joint_arclengths  # (18,) tail, joints 1..16, head tip
    rho = robot.box_radius
    r = np.array([s[-1] - s[j + 1] + rho for j in moving_joints])
    return resolution / float(np.sqrt(np.sum(r * r)))


def segment_valid(a: JointVector, b: JointVector, step: float, is_valid: Callable[[JointVector], bool]) -> bool:
    """Whether every state at most ``step`` rad apart on the straight segment a -> b (16,) is
    valid (end points included), checked coarse to fine (an obstacle in the middle is found
    after a few calls, as OMPL's discrete motion validator does). A checker with a ``many``
    method (``(N, 16) -> (N,) bool``, :class:`StateCheck`) gets the states in batches in that
    order."""
    count = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
    order = _coarse_to_fine(count)
    many = getattr(is_valid, "many", None)
    if many is None:
        return all(is_valid(a if i == 0 else b if i == count else a + (b - a) * (i / count)) for i in order)
    order = np.array(order)
    for lo, hi in zip((0, *_BATCH_ENDS), (*_BATCH_ENDS, order.size)):
        chunk = order[lo:hi]
        if chunk.size:
            states = a + (b - a) * (chunk / count)[:, None]
            states[chunk == 0], states[chunk == count] = a, b  # the end points exactly
            if not np.all(many(states)):
                return False
    return True


# segment_valid's batches end after these many states (coarse to fine): a few first, then more;
# beyond the last, the rest in one
_BATCH_ENDS = (8, 72, 328)


def _coarse_to_fine(count: int) -> list[int]:
    """0..count in the order a segment is checked: the ends, the middle, the quarters, ..."""
    order, seen = [0, count], {0, count}
    stride = 1 << max(0, (count - 1).bit_length())
    while stride >= 1:
        for i in range(stride, count, stride):
            if i not in seen:
                seen.add(i)
                order.append(i)
        stride //= 2
    return order


@dataclass(frozen=True)
class MotionChecks:
    """State validity for the three parts of a joint-space motion, each ``q (16,) -> bool``.

    Attributes:
        state: any state (the planner's margins); the start and goal are judged by it.
        air: a state of the motion between the lifts: ``state`` and links 10-17 clear of the
            ground by ``AIR_CLEARANCE`` (nothing rests on the ground that the motion could drag).
        lift: a state of a lift off the ground (or of the set-down at the goal): ``state`` with
            the centre of mass ``LIFT_MARGIN`` further inside the support polygon.
        slips: whether a sampled motion (K, 16) would slide the resting base, by the
            acceptance's friction check (:meth:`~snake_head_planner.judge.acceptance.Acceptance.slip`); None:
            not judged.
    """

    state: Callable[[JointVector], bool]
    air: Callable[[JointVector], bool]
    lift: Callable[[JointVector], bool]
    slips: Callable[[FloatArray], bool] | None = None


@dataclass(frozen=True)
class StateCheck:
    """A fast state validity with its spheres: ``check(q)`` for one state (16,), ``check.many(qs)``
    for a batch (N, 16) (:meth:`~snake_head_planner.judge.fast_validity.FastValidity.valid_many`, what
    :func:`segment_valid` uses)."""

    fast: object  # a FastValidity
    spheres: FloatArray

    def __call__(self, q: JointVector) -> bool:
        return self.fast.is_valid(q, self.spheres)

    def many(self, q: FloatArray) -> FloatArray:
        return self.fast.valid_many(q, self.spheres)


def motion_checks(acceptance, spheres: FloatArray | None = None, ground_allowance: float = 0.0) -> MotionChecks:
    """:class:`MotionChecks` from an :class:`~snake_head_planner.judge.acceptance.Acceptance` (its fast checks, the
    ground grazed by ``ground_allowance`` m more for a measured start) and spheres (M, 4)."""
    state = acceptance.fast(ground_allowance=ground_allowance)
    air = acceptance.fast(ground_allowance=ground_allowance, clear_height=AIR_CLEARANCE)
    lift = acceptance.with_margins(com_margin=acceptance.com_margin + tolerances.LIFT_MARGIN).fast(
        ground_allowance=ground_allowance)
    rows = np.zeros((0, 4)) if spheres is None else np.asarray(spheres, dtype=float)
    return MotionChecks(state=StateCheck(state, rows), air=StateCheck(air, rows), lift=StateCheck(lift, rows),
                        slips=lambda q: acceptance.slip(q)[0] is not None)


class Guarded:
    """``check`` counted in ``calls[0]`` (states), an exception of the checker counting as
    invalid; a batch ``many`` where ``check`` has one."""

    def __init__(self, check: Callable[[JointVector], bool], calls: list[int]) -> None:
        self._check, self._calls = check, calls
        if hasattr(check, "many"):
            self.many = self._many

    def __call__(self, q: JointVector) -> bool:
        self._calls[0] += 1
        try:
            return bool(self._check(q))
        except _CHECKER_ERRORS:
            return False

    def _many(self, q: FloatArray) -> FloatArray:
        self._calls[0] += len(q)
        try:
            return np.asarray(self._check.many(q), dtype=bool)
        except _CHECKER_ERRORS:
            return np.zeros(len(q), dtype=bool)


WORK, TIME = "planning_work", "planning_time"  # the two bounds of a Budget, by their parameter names


class Budget:
    """What a joint-space search may spend: ``work`` state checks, counted in ``calls[0]`` by the
    :class:`Guarded` checks it uses, and at most ``seconds`` of wall time from ``start``
    (``time.perf_counter()``, default now).

    The work bound is what ends a search that finds nothing: the same start, goal and seed ask
    for the same states in the same order on an idle and on a busy machine, so the search stops
    at the same point and a path found is the same path. A state check is the unit because it
    is what a search spends its time on (a few tens of µs batched, ~0.1 ms one at a time) and it
    is counted exactly; an edge costs anything from 2 to hundreds of them. The wall-clock cap is
    only a safety net for a machine too loaded to do that work in reasonable time: a search it
    ends depends on the load.
    """

    def __init__(self, work: int, seconds: float, calls: list[int], start: float | None = None) -> None:
        self.work, self.seconds, self.calls = work, seconds, calls
        self.start = time.perf_counter() if start is None else start

    def exhausted(self) -> str:
        """"" while the search may go on, else the bound used up: :data:`WORK` (looked at first:
        its answer does not depend on the load) or :data:`TIME`."""
        if self.calls[0] >= self.work:
            return WORK
        if time.perf_counter() - self.start >= self.seconds:
            return TIME
        return ""

    def remaining(self) -> tuple[int, float]:
        """(state checks, seconds) left, either <= 0 when used up."""
        return self.work - self.calls[0], self.seconds - (time.perf_counter() - self.start)

    def why(self, what: str) -> str:
        """Why a search for ``what`` (e.g. "no joint-space path found") ended without one, with
        the numbers: which bound ran out, or that the search space was exhausted."""
        spent = time.perf_counter() - self.start
        bound = self.exhausted()
        if bound == WORK:
            return f"{what} within planning_work = {self.work} state checks ({self.calls[0]} used, {spent:.2f} s)"
        if bound == TIME:
            return (f"{what}: the planning_time safety cap of {self.seconds:g} s ran out after {self.calls[0]} "
                    f"of planning_work = {self.work} state checks")
        return f"{what}: the search ended with nothing left to try ({self.calls[0]} state checks, {spent:.2f} s)"
