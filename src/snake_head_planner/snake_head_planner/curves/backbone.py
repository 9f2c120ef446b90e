"""The piecewise backbone curve: a planar base arc (Eqs. 6–7) and an upper Bézier (Eqs. 11–16).

The base arc ``C_a(t), t ∈ [0, θ]`` (θ = π by default) starts at the tail point and lies in
the ground plane z = 0; the upper curve ``C_b(t), t ∈ [0, 1]`` starts at the arc's end with
C² continuity and ends at the goal point with the goal tangent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from snake_head_planner.curves import bezier
from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import ControlPoints, FloatArray, Vec3

# Goal checks. A goal must be strictly closer to P0 than the upper part is long, by more than
# this, for a curve of that length to bend at all (a chord equal to the length is a line).
_REACH_MARGIN = 1e-6  # m
_GOAL_BELOW_GROUND_TOL = 1e-9  # m, below the base centre-line plane z = 0
_TANGENT_MIN_NORM = 1e-9  # a shorter tangent has no direction
_LENGTH_TOL = 1e-10  # m, arc-length root tolerance (well below any link tolerance)
_ROOT_GRID = 48  # samples of lambda when bracketing arc-length roots
_ROOT_XTOL, _ROOT_RTOL = 1e-14, 1e-13  # m and relative: Brent's method stops within both
_ROOT_MAX_ITER = 100  # Brent iterations at most (scipy's default; ~10 are used)
_LAMBDA_MIN = 1e-6  # m, P3 must stay distinct from P4 for the end tangent to exist (Eq. 16)


@dataclass(frozen=True)
class BaseArc:
    """Planar base arc ``C_a(t) = c + r (cos(α0 + σ t), sin(α0 + σ t), 0)``, ``t ∈ [0, θ]``.

    ``σ`` = +1 turns left (counter-clockwise seen from +z). Arc length ``s = r t``.
    """

    centre: Vec3
    radius: float  # m, r = l / θ (Eq. 6)
    central_angle: float  # rad, θ
    start_angle: float  # rad, α0: polar angle of the start point about the centre
    turn_sign: float  # +1 left, -1 right
    normal: Vec3  # unit normal of the arc plane: the binormal of a left turn (+z)

    @property
    def length(self) -> float:
        return self.radius * self.central_angle

    @property
    def curvature(self) -> float:
        return 1.0 / self.radius

    def _angle(self, t: FloatArray) -> FloatArray:
        return self.start_angle + self.turn_sign * np.asarray(t, dtype=float)

    def point(self, t: FloatArray) -> FloatArray:
        """``(N, 3)`` points at parameters ``t`` (N,) (rad)."""
        a = self._angle(t)
        return self.centre + self.radius * np.stack((np.cos(a), np.sin(a), np.zeros_like(a)), axis=-1)

    def first_derivative(self, t: FloatArray) -> FloatArray:
        """``C_a'(t)``, ``(N, 3)``, metres per radian."""
        a = self._angle(t)
        return self.turn_sign * self.radius * np.stack((-np.sin(a), np.cos(a), np.zeros_like(a)), axis=-1)

    def second_derivative(self, t: FloatArray) -> FloatArray:
        """``C_a''(t)``, ``(N, 3)``: towards the centre, magnitude r."""
        a = self._angle(t)
        return -self.radius * np.stack((np.cos(a), np.sin(a), np.zeros_like(a)), axis=-1)

    def point_at_arclength(self, s: FloatArray) -> FloatArray:
        return self.point(np.asarray(s, dtype=float) / self.radius)

    def tangent_at_arclength(self, s: FloatArray) -> FloatArray:
        return self.first_derivative(np.asarray(s, dtype=float) / self.radius) / self.radius

    @property
    def start(self) -> Vec3:
        return self.point(np.array([0.0]))[0]

    @property
    def end(self) -> Vec3:
        return self.point(np.array([self.central_angle]))[0]

    @property
    def curvature_vector(self) -> Vec3:
        """``T × dT/ds`` on the arc: ``σ κ n`` (constant)."""
        return self.turn_sign * self.curvature * self.normal

    def as_dict(self) -> dict:
        return {
            "center": self.centre.tolist(),
            "radius": self.radius,
            "start": self.start.tolist(),
            "end": self.end.tolist(),
            "normal": self.normal.tolist(),
            "central_angle": self.central_angle,
            "turn": "left" if self.turn_sign > 0 else "right",
        }


def base_arc(robot: Robot) -> BaseArc:
    """The base arc of ``robot`` (Eqs. 6–7): length = base links, r = l / θ, in z = 0.

    The tail link lies along the arc tangent at s_1 (the end of link 1), so the arc's start
    heading is the tail link heading minus σ l_1 / r (SPEC §2, fits the paper's base points).
    """
    theta = robot.base_central_angle
    r = robot.base_length / theta
    sigma = robot.turn_sign
    h0 = robot.tail_heading - sigma * robot.link_lengths[0] / r
    start = np.asarray(robot.tail_position, dtype=float)
    left = np.array([-math.sin(h0), math.cos(h0), 0.0])
    centre = start + sigma * r * left
    alpha0 = math.atan2(start[1] - centre[1], start[0] - centre[0])
    return BaseArc(
        centre=centre,
        radius=r,
        central_angle=theta,
        start_angle=alpha0,
        turn_sign=sigma,
        normal=np.array([0.0, 0.0, 1.0]),
    )


def continuity_control_points(arc: BaseArc, degree: int = 4) -> ControlPoints:
    """``P0, P1, P2`` of a degree-``h`` upper curve joined to the arc with C² (Eqs. 11–12).

    ``C_b'(0) = h (P1 − P0) = C_a'(θ)`` and ``C_b''(0) = h (h − 1)(P2 − 2 P1 + P0) = C_a''(θ)``.
    """
    theta = np.array([arc.central_angle])
    p0 = arc.point(theta)[0]
    d1 = arc.first_derivative(theta)[0]
    d2 = arc.second_derivative(theta)[0]
    p1 = p0 + d1 / degree
    p2 = 2.0 * p1 - p0 + d2 / (degree * (degree - 1))
    return np.stack((p0, p1, p2))


def validate_goal(position: FloatArray, tangent: FloatArray) -> tuple[Vec3, Vec3]:
    """Finite goal point and unit tangent, or Refusal(ReasonCode.BAD_INPUT, ...)."""
    p = np.asarray(position, dtype=float).reshape(-1)
    r = np.asarray(tangent, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise Refusal(ReasonCode.BAD_INPUT,
                      f"goal position must be 3 finite numbers, got {np.asarray(position).tolist()}")
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise Refusal(ReasonCode.BAD_INPUT,
                      f"goal tangent must be 3 finite numbers, got {np.asarray(tangent).tolist()}")
    scale = float(np.abs(r).max())  # normalise in two steps: 1e308-sized input must not overflow
    if scale == 0.0 or scale * float(np.linalg.norm(r / scale)) < _TANGENT_MIN_NORM:
        raise Refusal(ReasonCode.BAD_INPUT, f"goal tangent {r.tolist()} has zero length")
    unit = r / scale
    return p, unit / np.linalg.norm(unit)


@dataclass(frozen=True)
class UpperCurve:
    """The solved upper Bézier: control points and the arc-length root that fixed them."""

    control_points: ControlPoints  # (h + 1, 3), m
    lam: float  # m, P_{h-1} = P_h − λ r_a
    roots: tuple[float, ...]  # every λ root found (the chosen one is the nearest to k)
    length: float  # m, arc length of the curve (= the upper part's length)


def _curves_on_line(fixed: ControlPoints, goal: Vec3, tangent: Vec3, lam: FloatArray) -> FloatArray:
    """Control points ``(M, h + 1, 3)`` of ``[fixed..., goal − λ r_a, goal]`` for λ (M,)."""
    lam = np.asarray(lam, dtype=float)
    m = lam.shape[0]
    free = goal - lam[:, None] * tangent
    return np.concatenate(
        (np.broadcast_to(fixed, (m,) + fixed.shape), free[:, None, :], np.broadcast_to(goal, (m, 1, 3))),
        axis=1,
    )


def solve_end_control_point(
    fixed: ControlPoints, goal: Vec3, tangent: Vec3, length: float, k: float, *, compiled: bool = True
) -> UpperCurve:
    """Solve ``P_{h−1} = P_h − λ r_a`` (λ > 0) so that the curve is ``length`` long (Eq. 15).

    With ``P_{h−1}`` on that line, ``C_b'(1) = h λ r_a`` satisfies the end-tangent condition
    (Eq. 16) and points along ``r_a``. Roots of ``L(λ) − length`` are bracketed on a grid of λ
    and refined by a bracketing root finder; of several, the one nearest the predefined
    ``P_{h−1} = P_h − k r_a`` is taken (Sec. 2.2.2).

    Args:
        fixed: ``(h − 1, 3)`` control points ``P_0 .. P_{h−2}`` that stay put.
        goal: ``(3,)`` end point ``P_h``; tangent: ``(3,)`` unit ``r_a``.
        length: required arc length, m; k: predefined distance ``|P_h − P_{h−1}|``, m.
        compiled: the grid and the refinement in :mod:`~snake_head_planner.curves.backbone_kernel`
            where numba builds it (False: bezier.arc_length's numpy twin and scipy's brentq).
    """
    fixed = np.asarray(fixed, dtype=float)
    kernel = _backbone_kernel() if compiled else None
    chord = math.dist(goal, fixed[0])  # no overflow for a 1e308 m goal
    if chord >= length - _REACH_MARGIN:
        raise Refusal(
            ReasonCode.UNREACHABLE,
            f"goal is {chord:.4g} m from the upper part's start P0, farther than its length {length:.4f} m allows",
        )

    def residual(lam: FloatArray, adaptive: bool = True) -> FloatArray:
        return bezier.arc_length(_curves_on_line(fixed, goal, tangent, lam), adaptive=adaptive,
                                 compiled=False) - length

    if kernel is not None:
        p = compiled_kernels.plain
        x, w = bezier.gauss_legendre(bezier._ARC_NODES)
        line = (p(fixed), p(goal), p(tangent), float(length))
        rule = (p(bezier.binomial_coefficients(fixed.shape[0])), p(x), p(w), bezier._ARC_SUBINTERVALS)

    # L(λ) grows at least linearly for large λ: extend the grid until the residual is positive.
    # The grid only brackets sign changes, so it takes the cheap fixed-rule length.
    for i in range(6):
        grid = lambda_grid(length, k, 4.0**i)
        values = residual(grid, adaptive=False) if kernel is None else kernel.grid_residuals(*line, p(grid), *rule)
        if values[-1] > 0:
            break
    else:
        raise Refusal(ReasonCode.NO_ROOT,
                      f"no arc-length root: the curve stays shorter than {length:.4f} m for every λ")
    crossing = np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) <= 0)[0]
    if crossing.size == 0:
        shortest = float(values.min() + length)
        raise Refusal(
            ReasonCode.NO_ROOT,
            f"no arc-length root: every curve through this goal and tangent is at least "
            f"{shortest:.4f} m long, the upper part is {length:.4f} m",
        )
    if kernel is None:
        roots = _refine_roots(residual, grid, crossing)
    else:
        found, count = kernel.refine_roots(*line, p(grid), crossing.astype(np.int64), *rule,
                                           bezier._ARC_MAX_SUBINTERVALS, bezier._ARC_TOL, _ROOT_XTOL, _ROOT_RTOL,
                                           _ROOT_MAX_ITER)
        roots = _distinct_roots(list(found[:count]))
    chosen = float(roots[np.argmin(np.abs(roots - k))])
    ctrl = _curves_on_line(fixed, goal, tangent, np.array([chosen]))[0]
    return UpperCurve(
        control_points=ctrl,
        lam=chosen,
        roots=tuple(float(r) for r in roots),
        length=float(bezier.arc_length(ctrl)),
    )


@lru_cache(maxsize=64)
def lambda_grid(length: float, k: float, top_scale: float = 1.0) -> FloatArray:
    """The λ grid (m, read-only) that brackets the roots of Eq. (15): geometric from _LAMBDA_MIN
    to 5 % of its top, then even up to ``top = max(4 length, 2 k) × top_scale``."""
    top = max(4.0 * length, 2.0 * k) * top_scale
    grid = np.concatenate((np.geomspace(_LAMBDA_MIN, 0.05 * top, _ROOT_GRID // 3),
                           np.linspace(0.05 * top, top, _ROOT_GRID)[1:]))
    grid.setflags(write=False)
    return grid


def _refine_roots(residual, grid: FloatArray, crossing: FloatArray) -> FloatArray:
    """Roots of the accurate ``residual`` near the grid intervals ``crossing`` where the cheap
    one changes sign (scipy's brentq). A bracket end whose accurate residual has the other sign
    (the two differ by < 1e-6 m) is moved to the next grid point."""
    roots = []
    for i in crossing:
        lo, hi = int(i), int(i) + 1
        f_lo, f_hi = residual(grid[[lo, hi]])
        while f_lo * f_hi > 0 and (lo > 0 or hi < grid.size - 1):
            lo, hi = max(lo - 1, 0), min(hi + 1, grid.size - 1)
            f_lo, f_hi = residual(grid[[lo, hi]])
        if f_lo == 0.0 or f_hi == 0.0:
            roots.append(grid[lo] if f_lo == 0.0 else grid[hi])
        elif f_lo * f_hi < 0:
            roots.append(brentq(lambda lam: float(residual(np.array([lam]))[0]), grid[lo], grid[hi],
                                xtol=_ROOT_XTOL, rtol=_ROOT_RTOL, maxiter=_ROOT_MAX_ITER))
    return _distinct_roots(roots)


def _distinct_roots(roots: list) -> FloatArray:
    """The roots found, without repeats (to 1e-12 m), or a Refusal when there are none."""
    if not roots:
        raise Refusal(ReasonCode.NO_ROOT, "arc-length root lost when refining the bracket")
    return np.unique(np.round(np.array(roots), 12))


def _backbone_kernel():
    """:mod:`~snake_head_planner.curves.backbone_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("arc-length root", "snake_head_planner.curves.backbone_kernel",
                                          warm_backbone_kernel)


def warm_backbone_kernel() -> None:
    """Compile (or load) the root kernel: a quarter circle's quadratic stretched to length 2."""
    from snake_head_planner.curves import backbone_kernel

    x, w = (np.array(a) for a in bezier.gauss_legendre(2))
    line = (np.zeros((1, 3)), np.array([1.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), 2.0)
    rule = (np.array([1.0, 1.0]), x, w, 2)
    backbone_kernel.grid_residuals(*line, np.array([0.5, 4.0]), *rule)
    backbone_kernel.refine_roots(*line, np.array([0.5, 4.0]), np.array([0], dtype=np.int64), *rule, 4, 1e-12,
                                 _ROOT_XTOL, _ROOT_RTOL, _ROOT_MAX_ITER)


@dataclass(frozen=True)
class Backbone:
    """The whole backbone: base arc then upper Bézier. Arc length runs from the tail point."""

    arc: BaseArc
    upper: UpperCurve
    goal: Vec3
    tangent: Vec3

    @property
    def control_points(self) -> ControlPoints:
        return self.upper.control_points

    @property
    def degree(self) -> int:
        return self.upper.control_points.shape[0] - 1

    @property
    def base_length(self) -> float:
        return self.arc.length

    @property
    def length(self) -> float:
        return self.arc.length + self.upper.length


def build_backbone(
    robot: Robot, position: FloatArray, tangent: FloatArray, *, k: float | None = None, arc: BaseArc | None = None
) -> Backbone:
    """Base arc + C²-joined quartic through the goal (Sec. 2.2), or a Refusal.

    Args:
        position: (3,) goal head tip, world frame, m. tangent: (3,) desired end tangent r_a.
        k: predefined |P4 − P3| that picks among arc-length roots (m); default a quarter of the
            upper part's length, the spacing of evenly spread control points of a straight quartic.
    """
    goal, r_a = validate_goal(position, tangent)
    if goal[2] < -_GOAL_BELOW_GROUND_TOL:
        raise Refusal(ReasonCode.BELOW_GROUND,
                      f"goal z = {goal[2]:.4f} m is below the ground plane of the backbone (z = 0)")
    arc = base_arc(robot) if arc is None else arc
    k = robot.upper_length / 4.0 if k is None else float(k)
    if not (k > 0 and math.isfinite(k)):
        raise Refusal(ReasonCode.BAD_INPUT, f"k must be a positive length, got {k}")
    fixed = continuity_control_points(arc, degree=4)
    upper = solve_end_control_point(fixed, goal, r_a, robot.upper_length, k)
    return Backbone(arc=arc, upper=upper, goal=goal, tangent=r_a)
