"""The head pose alone: can the raised chain put its head on the goal at all?

The modified discretization (Eq. 24) fits the chain to the backbone and pulls the head onto
the goal pose; that fit is local and can stall in a basin whose head misses the goal although
another configuration meets it. Before a goal is refused ``head_unreachable`` this module asks
the question without the curve: a bounded least-squares IK of the head pose over the upper
joints (joint_8 .. joint_16, the base links staying on their arc, Eqs. 6-7), from several
starts, within the joint limits of ``config/robot.yaml``. Its answers seed the E_nm fit of
:mod:`~snake_head_planner.discretize.modified` among the configurations that meet the head tolerance.

No ROS here. Angles in rad, lengths in m, world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from snake_head_planner.curves.frenet import cross
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames, link_frames_after
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray, JointVector, Vec3

# Random starts drawn uniformly within the joint limits after the given ones. On two seeded
# sets of 60 goals (bench/head_reach.py) the 5 missed heads a 40-start generic IK reaches were
# all reached from the first start (the missed fit), and the 13 it does not reach by none of
# 18 starts here; a fit that stalls costs ~18 ms, so 8 random starts bound a refusal's search.
_RANDOM_STARTS = 8
_SEED = 0  # the starts are the same for the same goal: plans are reproducible
# Two reaching solutions closer than this in every joint are one configuration (rad).
_SAME_SOLUTION = 1e-3
# A fit stops once its head is this fraction of the tolerances off the goal (the E_nm fit that
# follows it refines the pose); scipy's ftol/xtol at their defaults stop the starts that stall.
_STOP_FRACTION = 0.1
# Fits that reach do so in 25-50 evaluations (bench/head_reach.py); a start stalled against the
# limits is cut off here.
_MAX_NFEV = 60


@dataclass(frozen=True)
class HeadSearch:
    """What the search of the head pose found.

    ``solutions``: (K, 16) configurations (upper joints from the IK, base joints as given)
    whose head tip is within the tolerance of the goal and whose head link is within the angle
    tolerance of the goal tangent, in the order found. ``tip_error`` (m) and ``angle_error``
    (rad): the closest start's misses (0-ish when one reaches). ``starts``: IK fits run.
    """

    solutions: FloatArray
    tip_error: float
    angle_error: float
    starts: int

    @property
    def reached(self) -> bool:
        return self.solutions.shape[0] > 0


def head_out_of_reach(robot: Robot, q_base: JointVector, goal: Vec3, tangent: Vec3, tolerance: float,
                      angle_tolerance: float) -> float:
    """How far (m) the goal pose lies beyond what links 9..16 can reach; <= 0 when it may be
    within reach. Joint_16 must sit at ``goal − l_17 r_a`` up to ``tolerance + 2 l_17
    sin(angle_tolerance / 2)`` and within ``l_9 + … + l_16`` of joint_8 (the base's end P0)."""
    nb = robot.n_base_links
    p0 = chain_points_from_frames(robot, link_frames(robot, q_base))[nb]
    slack = tolerance + 2.0 * robot.link_lengths[-1] * math.sin(min(angle_tolerance, math.pi) / 2.0)
    wrist = np.asarray(goal, dtype=float) - robot.link_lengths[-1] * np.asarray(tangent, dtype=float)
    return float(np.linalg.norm(wrist - p0) - robot.link_lengths[nb:-1].sum() - slack)


class _HeadResidual:
    """Residual (6,) and Jacobian (6, 9) of the head pose over x = joint_8 .. joint_16:
    the head tip against the goal and ``l_17`` times the head axis against r_a (both in m)."""

    def __init__(self, robot: Robot, q_base: JointVector, goal: Vec3, tangent: Vec3) -> None:
        self.robot, self.goal, self.tangent = robot, np.asarray(goal, float), np.asarray(tangent, float)
        self.first = robot.n_base_links - 1  # 0-based joint_8, turning link 9
        self.joints = np.arange(self.first, robot.n_joints)
        self.q = np.asarray(q_base, dtype=float).copy()
        self.fixed = link_frames(robot, self.q)  # the base links never move here
        self.l_head = float(robot.link_lengths[-1])

    def configuration(self, x: FloatArray) -> JointVector:
        q = self.q.copy()
        q[self.joints] = x
        return q

    def __call__(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        robot, joints = self.robot, self.joints
        frames = link_frames_after(robot, self.configuration(x), self.fixed, self.first)
        pts = chain_points_from_frames(robot, frames)
        axis = frames[-1, :3, 0]
        r = np.concatenate((pts[-1] - self.goal, self.l_head * (axis - self.tangent)))
        # joint j turns everything beyond chain point j + 1 about its world axis ω_j
        omega = np.einsum("jab,jb->ja", frames[joints, :3, :3], robot.joint_axes[joints])
        jac = np.empty((6, joints.size))
        jac[:3] = cross(omega, pts[-1] - pts[joints + 1]).T
        jac[3:] = self.l_head * cross(omega, axis).T
        return r, jac


def fit_functions(problem):
    """(residual, Jacobian) callables for scipy's least_squares from ``problem(x) -> (r, J)``:
    least_squares asks for the residual and then the Jacobian at the same x, so each x is
    evaluated once (the newest one kept)."""
    cache: dict[bytes, tuple] = {}

    def both(x: FloatArray) -> tuple:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = problem(x)
        return cache[key]

    return (lambda x: both(x)[0]), (lambda x: both(x)[1])


def head_pose_ik(robot: Robot, q_base: JointVector, goal: Vec3, tangent: Vec3, x0: FloatArray,
                 tolerance: float = 0.0, angle_tolerance: float = 0.0) -> tuple[JointVector, float, float]:
    """One bounded least-squares fit (scipy TRF, analytic Jacobian) of joint_8 .. joint_16 to
    the head pose from ``x0`` (9,) rad: (configuration (16,), tip miss m, angle miss rad). The
    fit stops early once the head is within a tenth of ``tolerance`` (m) and
    ``angle_tolerance`` (rad); with 0 it runs to scipy's own stopping rule."""
    problem = _HeadResidual(robot, q_base, goal, tangent)
    lo, hi = robot.lower_limits[problem.joints], robot.upper_limits[problem.joints]
    stop_tip = _STOP_FRACTION * tolerance
    stop_axis = _STOP_FRACTION * problem.l_head * 2.0 * math.sin(min(angle_tolerance, math.pi) / 2.0)

    def close_enough(intermediate_result) -> None:
        r = intermediate_result.fun
        if np.linalg.norm(r[:3]) <= stop_tip and np.linalg.norm(r[3:]) <= stop_axis:
            raise StopIteration  # scipy ends the fit and returns this iterate

    fun, jac = fit_functions(problem)
    sol = least_squares(fun, np.clip(x0, lo, hi), jac=jac, bounds=(lo, hi),
                        method="trf", max_nfev=_MAX_NFEV, callback=close_enough)
    r = problem(sol.x)[0]
    chord = float(np.linalg.norm(r[3:])) / problem.l_head
    return problem.configuration(sol.x), float(np.linalg.norm(r[:3])), 2.0 * math.asin(min(chord / 2.0, 1.0))


def search_head_pose(robot: Robot, q_base: JointVector, goal: Vec3, tangent: Vec3, tolerance: float,
                     angle_tolerance: float, starts: tuple[JointVector, ...] = (), max_solutions: int = 3,
                     random_starts: int = _RANDOM_STARTS) -> HeadSearch:
    """Configurations whose head meets the goal pose within ``tolerance`` (m) and
    ``angle_tolerance`` (rad), by :func:`head_pose_ik` from each of ``starts`` ((16,) rad, their
    upper joints are used) and then ``random_starts`` seeded uniform draws within the limits;
    stops at ``max_solutions`` distinct ones. A goal :func:`head_out_of_reach` rules out runs
    no fit. ``q_base`` (16,) supplies the base joints (joint_1 .. joint_7, on the arc).
    """
    upper = np.arange(robot.n_base_links - 1, robot.n_joints)
    lo, hi = robot.lower_limits[upper], robot.upper_limits[upper]
    beyond = head_out_of_reach(robot, q_base, goal, tangent, tolerance, angle_tolerance)
    if beyond > 0.0:
        return HeadSearch(np.empty((0, robot.n_joints)), beyond, math.pi, 0)
    rng = np.random.default_rng(_SEED)
    x0s = [np.asarray(s, dtype=float)[upper] for s in starts] + list(rng.uniform(lo, hi, (random_starts, upper.size)))
    found: list[JointVector] = []
    best = (math.inf, math.inf)
    runs = 0
    for x0 in x0s:
        q, tip, angle = head_pose_ik(robot, q_base, goal, tangent, x0, tolerance, angle_tolerance)
        runs += 1
        best = min(best, (tip, angle))
        if tip <= tolerance and angle <= angle_tolerance and not any(
                np.max(np.abs(q - other)) < _SAME_SOLUTION for other in found):
            found.append(q)
            if len(found) >= max_solutions:
                break
    solutions = np.array(found) if found else np.empty((0, robot.n_joints))
    return HeadSearch(solutions, float(best[0]), float(best[1]), runs)
