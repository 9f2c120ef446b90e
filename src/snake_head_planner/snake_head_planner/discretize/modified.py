"""The modified discretization of Sec. 2.3.2 (Eq. 24): energy-gated windowed optimisation.

Links before the first one whose local energy (Eq. 23) exceeds ``E_t`` keep their
curvature–torsion angles (Eqs. 8–10). From that link ``n_k`` on, windows of ``m0`` links are
fitted one after the other: the joints that turn the window's links and the knot parameters
``t_1 < … < t_m ≤ 1`` of their end points are the unknowns, the joint limits their bounds, and
the end points are pulled onto the curve at their knots (scipy's bounded trust-region
least squares with an analytic Jacobian; compiled in :mod:`~snake_head_planner.discretize.window_kernel` where numba runs,
the SciPy call its reference twin). The last window also pulls the head tip onto the
curve's end and — beyond the paper, on by default — the head link along the goal tangent.

Knots are parameterised by increments ``δ_i ≥ 0`` (``t_i = t_{i−1} + δ_i``), so they stay
ordered; ``t ≤ 1`` is a hinge penalty (a point past the end of the curve is pulled back).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import Backbone
from snake_head_planner.curves.frenet import cross
from snake_head_planner.discretize.discretization import (
    BackboneSamples,
    Discretization,
    discretization_error,
    discretize_curvature_torsion,
)
from snake_head_planner.discretize.head_search import HeadSearch, fit_functions, search_head_pose
from snake_head_planner.judge import kernel as judge
from snake_head_planner.model import compiled
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames, link_frames_after
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import HEAD_ANGLE_TOLERANCE, HEAD_TOLERANCE, JOINT_LIMIT_TOL
from snake_head_planner.model.types import FloatArray, JointVector

# Weight of the hinge that keeps the last knot at or before the curve's end (per unit t).
_KNOT_PAST_END_WEIGHT = 10.0
# The optimiser stops when the cost (or x) changes by less than this, relative; 1e-10 gave the
# same fits in bench/discretization.py at 1.3x the time.
_FTOL = 1e-8
_XTOL = 1e-8
_MAX_NFEV = 200
# Head constraint continuation: each refit multiplies the pull of a missed head term by
# _HEAD_GROWTH, at most _HEAD_STEPS times (5 -> 5 * 4^6 = 20480: a 1 mm miss then weighs as
# much as 20 m of link end points off the curve, far beyond any E_nm trade)
_HEAD_GROWTH = 4.0
_HEAD_STEPS = 6
_GTOL = 1e-8  # least_squares' default, stated for the compiled twin
SOLVERS = ("auto", "compiled", "scipy")


@dataclass(frozen=True)
class ModifiedOptions:
    """Settings of the modified discretization (defaults: the paper's E_t = 2.25 1/m, m0 = 3)."""

    energy_threshold: float = 2.25  # 1/m, E_t of Sec. 2.3.2
    window: int = 3  # m0, links fitted at a time
    # pull of the head tip onto the curve's end (the goal), relative to the end points' pull
    # onto the curve: a trade between the head pose and E_nm. bench/discretization.py, 1,000
    # goals: 3 gives tip median 1.7 mm / p90 9.7 mm at a hard-curve E_nm reduction of 4.12x,
    # 5 gives 0.66 / 4.2 mm at 4.00x; 10 (300 goals) gives 0.18 / 1.4 mm but a stiffer chain
    # that avoids fewer spheres (bench/avoidance.py: 88.0 % vs 90.0 % at 5, 90.5 % at 3).
    head_position_weight: float = 5.0
    head_tangent_weight: float = 1.0  # beyond the paper: head link along r_a (0 = paper)
    global_refine: bool = True  # beyond the paper: refit all windows together, from their result
    # the head pose as a constraint: a fit whose head tip misses the goal by more
    # than head_tolerance (m) or whose head link is more than head_angle_tolerance (rad) off
    # r_a is refitted with that pull 4x stronger, until met (see discretize_modified). Off by
    # default until the planner refuses head_unreachable: with it on, the avoidance's first
    # (cold) fit is pulled harder onto the head pose and one of test_avoidance's seeded
    # spheres is no longer avoided. The errors and head_met are reported either way.
    head_constraint: bool = False
    head_tolerance: float = HEAD_TOLERANCE  # m
    head_angle_tolerance: float = HEAD_ANGLE_TOLERANCE  # rad
    # the window fit's solver: "scipy" least_squares (the reference), "compiled" (the same
    # trust-region iteration in :mod:`~snake_head_planner.discretize.window_kernel`, ~30x less CPU), "auto" compiled where
    # numba builds it, else SciPy
    solver: str = "auto"

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; expected one of {', '.join(SOLVERS)}")
        if not (self.energy_threshold > 0 and np.isfinite(self.energy_threshold)):
            raise ValueError(f"energy threshold must be a positive number (1/m), got {self.energy_threshold}")
        if int(self.window) != self.window or self.window < 1:
            raise ValueError(f"window m0 must be a positive whole number of links, got {self.window}")
        for name in ("head_position_weight", "head_tangent_weight"):
            value = getattr(self, name)
            if not (value >= 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be >= 0, got {value}")
        for name in ("head_tolerance", "head_angle_tolerance"):
            value = getattr(self, name)
            if not (value > 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be a positive number, got {value}")


def first_link_over_threshold(local_energy: FloatArray, threshold: float) -> int | None:
    """1-based index n_k of the first link whose local energy exceeds ``threshold``, or None."""
    over = np.nonzero(np.asarray(local_energy) > threshold)[0]
    return None if over.size == 0 else int(over[0]) + 1


class _WindowResidual:
    """Residual and Jacobian of one window fit over x = (joint angles of ``joints``, knot steps δ):
    each fitted link's end point (chain combinations A @ pts) against the curve at its knot
    t_start + B @ δ, a penalty on knots past t = 1 and, for the window that ends at the head, the
    head position and tangent terms."""

    def __init__(self, robot: Robot, ctrl: FloatArray, q: JointVector, links: range, t_start: float,
                 goal: FloatArray | None, tangent: FloatArray | None, options: ModifiedOptions) -> None:
        self.robot, self.ctrl, self.q, self.t_start, self.goal, self.tangent = robot, ctrl, q, t_start, goal, tangent
        self.joints = np.array([i - 1 for i in links]) - 1  # 0-based joint turning each link (joint i-1)
        ends = np.array(list(links))  # chain point index of each link's end
        self.n = len(self.joints)
        self.last = goal is not None
        self.d1_ctrl = bezier.hodograph(ctrl)
        self.w_pos = options.head_position_weight
        self.w_tan = options.head_tangent_weight * robot.link_lengths[-1]
        self.ends = ends
        self.n_pts = ends.size

    # the numpy residual's constants, made on its first call (the compiled fit needs none of them)
    @functools.cached_property
    def a_mat(self) -> FloatArray:
        return np.eye(self.robot.n_links + 1)[self.ends]

    @functools.cached_property
    def b_mat(self) -> FloatArray:
        return np.tril(np.ones((self.n, self.n)))  # t_i depends on δ_1..δ_i

    @functools.cached_property
    def moves(self) -> FloatArray:
        return np.arange(self.robot.n_links + 1)[None, :] > self.joints[:, None] + 1  # joint j moves points after it

    @functools.cached_property
    def fixed(self) -> FloatArray:
        return link_frames(self.robot, self.q, compiled=False)  # the links before the first fitted joint never move here

    def unpack(self, x: FloatArray) -> tuple[JointVector, FloatArray]:
        qq = self.q.copy()
        qq[self.joints] = x[: self.n]
        return qq, self.t_start + np.cumsum(x[self.n :])

    def __call__(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        robot, joints, n, n_pts, b_mat = self.robot, self.joints, self.n, self.n_pts, self.b_mat
        qq, t = self.unpack(x)
        frames = link_frames_after(robot, qq, self.fixed, int(joints.min()))
        pts = chain_points_from_frames(robot, frames)
        tr = self.t_start + b_mat @ x[n:]
        tc = np.clip(tr, 0.0, 1.0)
        res = [(self.a_mat @ pts - bezier.evaluate(self.ctrl, tc)).ravel()]
        past = max(t[-1] - 1.0, 0.0)
        res.append([_KNOT_PAST_END_WEIGHT * past])
        head_axis = frames[-1, :3, 0]
        if self.last:
            res.append(self.w_pos * (pts[-1] - self.goal))
            res.append(self.w_tan * (head_axis - self.tangent))
        r = np.concatenate(res)
        # joint j turns everything beyond chain point j + 1 about its world axis ω_j
        omega = np.einsum("jab,jb->ja", frames[joints, :3, :3], robot.joint_axes[joints])
        arm = pts[None, :, :] - pts[joints + 1][:, None, :]  # (n, 18, 3)
        dpts = cross(omega[:, None, :], arm) * self.moves[..., None]  # cross broadcasts
        jac = np.zeros((r.size, 2 * n))
        jac[: 3 * n_pts, :n] = (self.a_mat @ dpts).transpose(1, 2, 0).reshape(3 * n_pts, n)
        dc = bezier.evaluate(self.d1_ctrl, tc) * ((tr >= 0.0) & (tr <= 1.0))[:, None]  # dC/dt, (rows, 3)
        jac[: 3 * n_pts, n:] = -(dc[:, :, None] * b_mat[:, None, :]).reshape(3 * n_pts, n)
        if past > 0:
            jac[3 * n_pts, n:] = _KNOT_PAST_END_WEIGHT
        if self.last:
            row = 3 * n_pts + 1
            jac[row : row + 3, :n] = self.w_pos * dpts[:, -1, :].T
            jac[row + 3 : row + 6, :n] = self.w_tan * cross(omega, head_axis).T
        return r, jac


def _window_fit(
    robot: Robot,
    ctrl: FloatArray,
    q: JointVector,
    links: range,
    t_start: float,
    knots0: FloatArray,
    goal: FloatArray | None,
    tangent: FloatArray | None,
    options: ModifiedOptions,
) -> tuple[JointVector, FloatArray]:
    """Fit links ``links`` (1-based) of the chain: returns the new q and their end-point knots."""
    problem = _WindowResidual(robot, ctrl, q, links, t_start, goal, tangent, options)
    joints, n = problem.joints, problem.n
    dt0 = np.diff(np.concatenate(([t_start], knots0)))
    x0 = np.concatenate((q[joints], np.maximum(dt0, 0.0)))
    lower = np.concatenate((robot.lower_limits[joints], np.zeros(n)))
    upper = np.concatenate((robot.upper_limits[joints], np.ones(n)))
    x0 = np.clip(x0, lower, upper)
    if _use_compiled(options.solver):
        x, _status, _nfev = _compiled_fit(problem, x0, lower, upper)
        qq, t = problem.unpack(x)
        return qq, np.minimum(t, 1.0)
    fun, jac = fit_functions(problem)
    sol = least_squares(
        fun,
        x0,
        jac=jac,
        bounds=(lower, upper),
        method="trf",
        ftol=_FTOL,
        xtol=_XTOL,
        max_nfev=_MAX_NFEV,
    )
    qq, t = problem.unpack(sol.x)
    return qq, np.minimum(t, 1.0)


def _use_compiled(solver: str) -> bool:
    if solver == "scipy":
        return False
    ok = compiled.available("window fit", _warm_window_kernel)
    if solver == "compiled" and not ok:
        raise ValueError("solver 'compiled' asked for, but the window fit kernel cannot be built here")
    return ok


def _compiled_fit(problem: _WindowResidual, x0: FloatArray, lower: FloatArray, upper: FloatArray):
    """:func:`~snake_head_planner.discretize.window_kernel.fit_window` of ``problem`` from ``x0``: (x, SciPy's status, nfev)."""
    from snake_head_planner.discretize import window_kernel

    robot = problem.robot
    last = problem.last
    goal = problem.goal if last else _NO_POINT
    tangent = problem.tangent if last else _NO_POINT
    p = compiled.plain
    return window_kernel.fit_window(
        p(problem.ctrl), p(bezier.binomial_coefficients(problem.ctrl.shape[0] - 1)), p(problem.d1_ctrl),
        p(bezier.binomial_coefficients(problem.d1_ctrl.shape[0] - 1)), p(robot.tail_frame), p(robot.joint_axes),
        p(robot.link_lengths), p(problem.q), p(problem.joints, np.int64), p(problem.joints + 2, np.int64),
        float(problem.t_start), p(x0), p(lower), p(upper), p(goal), p(tangent), bool(last), float(problem.w_pos),
        float(problem.w_tan), _KNOT_PAST_END_WEIGHT, _FTOL, _XTOL, _GTOL, _MAX_NFEV)


_NO_POINT = np.zeros(3)


def _warm_window_kernel() -> None:
    """Compile (or load from the cache) the window fit on a small case: the rest pose fitted
    to a straight curve."""
    from snake_head_planner.model.robot import load_robot

    robot = load_robot()
    ctrl = np.linspace([0.0, 0.0, 0.0], [0.0, 0.0, 0.5], 4)
    problem = _WindowResidual(robot, ctrl, np.zeros(robot.n_joints), range(16, 18), 0.5, ctrl[-1], np.array([0.0, 0, 1]),
                              ModifiedOptions())
    x0 = np.array([0.0, 0.0, 0.1, 0.1])
    _compiled_fit(problem, x0, np.array([-1.0, -1.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0, 1.0]))


@dataclass(frozen=True)
class ModifiedResult:
    """What the modified discretization did, beyond the Discretization it returns."""

    first_link: int | None  # n_k (1-based), None if no link exceeds E_t
    knots: FloatArray  # (links n_k..17,) Bézier parameters of the fitted end points
    s_tm: float  # m, arc length from the tail to the last knot C(t_m)
    error_stm: float  # E_nm with L replaced by s(t_m) (Sec. 2.3.2)
    at_limit: tuple[str, ...]  # joints the optimiser left on a limit (bound active)
    head_error: float = 0.0  # m, head tip to the goal point
    head_angle_error: float = 0.0  # rad, head link axis to the goal tangent r_a
    head_met: bool = True  # both within ModifiedOptions' head_tolerance / head_angle_tolerance
    head_refits: int = 0  # continuation refits the head constraint took
    # the search of the head pose alone run before the head pose is given up (None: not needed)
    head_search: HeadSearch | None = None


def discretize_modified(
    robot: Robot,
    backbone: Backbone,
    samples: BackboneSamples,
    options: ModifiedOptions | None = None,
    initial_q: JointVector | None = None,
    gate: bool = True,
    accepts: Callable[[JointVector, FloatArray], bool] | None = None,
    curvature_torsion: Discretization | None = None,
) -> tuple[Discretization, ModifiedResult]:
    """Modified discretization (Sec. 2.3.2, Eq. 24) of ``backbone``.

    Args:
        samples: the backbone sampled by ``discretization.sample_backbone``.
        initial_q: (16,) warm start for the optimised joints (e.g. the previous keyframe);
            default the curvature–torsion angles. With a warm start (and ``global_refine``)
            the windows are skipped: they only provide the joint fit's initial guess.
        gate: the paper's energy gate; False optimises from the first upper link even when
            no local energy exceeds E_t (``--method modified``).
        accepts: the judge's answer for a configuration (q (16,) rad, link frames (17, 4, 4))
            apart from its head pose, e.g. ``Acceptance.state(q, spheres, frames).ok``: when
            the curve fit misses the head and the search of the head pose finds several
            configurations that meet it, the accepted ones are preferred to a lower E_nm the
            judge would refuse (see :func:`_head_search_fit`). None: E_nm alone.
        curvature_torsion: ``discretize_curvature_torsion(robot, backbone, samples)`` when the
            caller has it already (the threshold study fits one curve at many E_t).

    With ``head_constraint`` the head pose is a constraint (``head_tolerance``,
    ``head_angle_tolerance``) of cold starts with ``global_refine``: a warm-started fit (an intermediate trajectory
    keyframe, an obstacle avoidance candidate moving the curve) or a one-fit estimate keeps
    the weighted pull, whose chain follows the curve's moves; its head errors are reported
    all the same (``head_met``).

    Returns the Discretization (method "modified", or "curvature_torsion" when no local
    energy exceeds E_t) and the details of the fit.
    """
    options = ModifiedOptions() if options is None else options
    ct = discretize_curvature_torsion(robot, backbone, samples) if curvature_torsion is None else curvature_torsion
    energy = ct.local_energy  # Eq. (23), already computed with the curvature–torsion angles
    n_k = first_link_over_threshold(energy, options.energy_threshold)
    if n_k is None and gate:
        tip, angle = _head_errors(robot, backbone, ct.frames)
        if _head_ok(tip, angle, options) or not (options.head_constraint and initial_q is None and options.global_refine):
            return ct, ModifiedResult(None, np.empty(0), robot.total_length, ct.error, (), tip, angle, True)
        # the head pose is a constraint: optimise even below E_t when the angles miss it
    nb = robot.n_base_links
    n_k = nb + 1 if n_k is None else n_k
    n_k = max(n_k, nb + 1)  # the base arc is exact for curvature–torsion; windows start upstairs
    q = ct.q.copy()
    if initial_q is not None:
        warm = np.asarray(initial_q, dtype=float)
        if warm.shape != q.shape or not np.all(np.isfinite(warm)):
            raise ValueError(f"initial_q must be {q.shape[0]} finite joint angles, got shape {warm.shape}")
        q[n_k - 2 :] = warm[n_k - 2 :]
    q, knots, t_first = _windows(robot, backbone, samples, options, q, n_k, warm_start=initial_q is not None)
    if options.global_refine:
        # greedy windows cannot undo the drift of early ones; one joint fit of every optimised
        # link from the windows' result removes it (the head terms then reach the goal)
        q, knots = _window_fit(robot, backbone.control_points, q, range(n_k, robot.n_links + 1), t_first,
                               np.array(knots), backbone.goal, backbone.tangent, options)
    best = _scored(robot, backbone, samples, q, np.array(knots), n_k)
    if best[2] > ct.error and options.global_refine:
        # rare (about 1 goal in 300): the windows led the fit into a worse basin than the
        # curvature-torsion angles themselves; refit everything from those angles instead
        q2, t2 = _window_fit(robot, backbone.control_points, ct.q.copy(), range(n_k, robot.n_links + 1), t_first,
                             samples.knot_parameters[n_k - nb :], backbone.goal, backbone.tangent, options)
        other = _scored(robot, backbone, samples, q2, t2, n_k)
        best = min(best, other, key=lambda c: c[2])
    tip, angle = _head_errors(robot, backbone, best[3])
    refits = 0
    constrain = options.head_constraint and initial_q is None and options.global_refine
    if constrain:
        best, tip, angle, refits = _meet_head(robot, backbone, samples, options, best, n_k, t_first)
    if constrain and not _head_ok(tip, angle, options):
        # the continuation can stall in the basin the E_nm fit chose (about 1 miss in 4 in
        # bench/discretization.py): one more fit at the strongest pull
        alt, alt_tip, alt_angle = _strongest_pull(robot, backbone, samples, options, ct.q, n_k, t_first)
        refits += 1
        if _head_ok(alt_tip, alt_angle, options):
            best, tip, angle = alt, alt_tip, alt_angle
    search = None
    if constrain and not _head_ok(tip, angle, options):
        # both fits start where the curve leads them and can end in a basin whose head misses
        # the goal although another configuration meets it: search the head pose alone
        found, search = _head_search_fit(robot, backbone, samples, options, ct.q, best[0], accepts)
        refits += search.solutions.shape[0]
        if found is not None:
            best, tip, angle = found
            n_k = robot.n_base_links + 1  # the search moves every upper joint
    q, knots, error_stm, frames, s_tm = best
    tol = JOINT_LIMIT_TOL  # a bound the fit ended on counts as active
    at_limit = tuple(robot.joint_names[j] for j in range(n_k - 2, robot.n_joints)
                     if q[j] <= robot.lower_limits[j] + tol or q[j] >= robot.upper_limits[j] - tol)
    disc = Discretization(
        q=q,
        method="modified",
        error=discretization_error(robot, samples, frames),
        local_energy=energy,
        frames=frames,
    )
    return disc, ModifiedResult(n_k, knots, s_tm, error_stm, at_limit, tip, angle, _head_ok(tip, angle, options),
                                refits, search)


def _head_search_fit(robot, backbone, samples, options, ct_q, missed_q, accepts=None):
    """The head pose before "cannot": the configurations :func:`~snake_head_planner.discretize.head_search.search_head_pose`
    finds with the head on the goal pose (starts: the missed fit ``missed_q``, the
    curvature-torsion angles ``ct_q``, then seeded random ones), each refitted to the curve
    (Eq. 24 over links 9..17, the head terms at their strongest continuation weight) so as to
    lower E_nm while the head stays on the goal. The search's own solutions compete too (a
    refit may pull one off the goal).

    Among the candidates within the head tolerances, those ``accepts`` (the judge: limits,
    collisions, ground, support and obstacle margins) answers True for come first, then the
    least E_nm (s(t_m), Eq. 24's energy): the configurations differ in more than E_nm — one
    may tip the centre of mass out or touch a sphere where another stands — and a plan the
    judge refuses is no plan, however well it follows the curve. Without ``accepts`` (or
    when it accepts none) the least E_nm. Returns ((scored candidate, tip error m, angle
    error rad) of the first in that order, or None; the search)."""
    nb = robot.n_base_links
    search = search_head_pose(robot, ct_q, backbone.goal, backbone.tangent, options.head_tolerance,
                              options.head_angle_tolerance,
                              starts=(missed_q, np.clip(ct_q, robot.lower_limits, robot.upper_limits)))
    growth = _HEAD_GROWTH**_HEAD_STEPS
    strong = dataclasses.replace(options, head_position_weight=options.head_position_weight * growth,
                                 head_tangent_weight=options.head_tangent_weight * growth)
    knots0 = samples.knot_parameters[1:]  # the chain's own s_9..s_17: the solution's knots before its refit
    candidates = []
    for q_head in search.solutions:
        q_fit, t_fit = _window_fit(robot, backbone.control_points, q_head, range(nb + 1, robot.n_links + 1),
                                   float(samples.knot_parameters[0]), knots0, backbone.goal, backbone.tangent, strong)
        for fit in (_scored(robot, backbone, samples, q_fit, t_fit, nb + 1),
                    _scored(robot, backbone, samples, q_head, knots0, nb + 1)):
            tip, angle = _head_errors(robot, backbone, fit[3])
            if _head_ok(tip, angle, options):
                candidates.append((fit, tip, angle))
    if accepts is None or len(candidates) < 2:
        return min(candidates, key=lambda c: c[0][2], default=None), search
    # the judge runs only here, on the few candidates of a rescued goal (two per solution)
    return min(candidates, key=lambda c: (not accepts(c[0][0], c[0][3]), c[0][2])), search


def _strongest_pull(robot, backbone, samples, options, ct_q, n_k, t_first):
    """One fit of links n_k..17 from the curvature-torsion angles ``ct_q`` (clipped to the
    limits) at the head terms' strongest continuation weight: (scored candidate, tip error m,
    angle error rad)."""
    growth = _HEAD_GROWTH**_HEAD_STEPS
    strong = dataclasses.replace(options, head_position_weight=options.head_position_weight * growth,
                                 head_tangent_weight=options.head_tangent_weight * growth)
    q3, t3 = _window_fit(robot, backbone.control_points, np.clip(ct_q, robot.lower_limits, robot.upper_limits),
                         range(n_k, robot.n_links + 1), t_first, samples.knot_parameters[n_k - robot.n_base_links :],
                         backbone.goal, backbone.tangent, strong)
    alt = _scored(robot, backbone, samples, q3, t3, n_k)
    tip, angle = _head_errors(robot, backbone, alt[3])
    return alt, tip, angle


def _windows(robot, backbone, samples, options, q, n_k, warm_start):
    """Fit windows of m0 links in turn from link n_k: (q, knots of links n_k..17, t of the
    first fitted link's start). With a warm start (and global_refine) only the knots."""
    nb = robot.n_base_links
    knots0 = samples.knot_parameters  # knot k sits at s_{nb + k}
    start_link = n_k
    t_first = t_start = float(knots0[start_link - 1 - nb])
    knots = []
    if warm_start and options.global_refine:
        # a warm start (the previous keyframe, the previous avoidance candidate) already is
        # the initial guess the windows exist to provide: go straight to the joint fit
        return q, list(np.maximum.accumulate(np.maximum(knots0[n_k - nb :], t_first))), t_first
    while start_link <= robot.n_links:
        stop = min(start_link + options.window - 1, robot.n_links)
        is_last = stop == robot.n_links
        guess = np.maximum.accumulate(np.maximum(knots0[start_link - nb : stop - nb + 1], t_start))
        q, t = _window_fit(robot, backbone.control_points, q, range(start_link, stop + 1), t_start, guess,
                           backbone.goal if is_last else None, backbone.tangent if is_last else None, options)
        knots.extend(t.tolist())
        t_start = float(t[-1])
        start_link = stop + 1
    return q, knots, t_first


def _head_errors(robot: Robot, backbone: Backbone, frames: FloatArray) -> tuple[float, float]:
    """(head tip to goal, m; head link to r_a, rad) of link frames (17, 4, 4)."""
    tip = frames[-1, :3, 3] + frames[-1, :3, 0] * robot.link_lengths[-1]
    angle = math.acos(float(np.clip(frames[-1, :3, 0] @ backbone.tangent, -1.0, 1.0)))
    return float(np.linalg.norm(tip - backbone.goal)), angle


def _head_ok(tip: float, angle: float, options: ModifiedOptions) -> bool:
    return judge.head_ok(tip, angle, options.head_tolerance, options.head_angle_tolerance)


def _meet_head(robot, backbone, samples, options, best, n_k, t_first):
    """The head pose as a constraint, by continuation on the joint fit's penalty weights.

    While the head tip misses the goal by more than ``head_tolerance`` (or the head link
    r_a by more than ``head_angle_tolerance``), the fit of every optimised link is redone
    from the last one with that term's weight multiplied by _HEAD_GROWTH: each refit gives
    up only as much E_nm as the stronger pull needs, and the first fit within tolerance is
    kept (a quadratic penalty's minimiser approaches the constrained minimum of E_nm as the
    weight grows). Returns (scored fit, tip error m, angle error rad, refits); when no
    weight meets the tolerance, the last fit (the closest the joint limits allow).
    """
    tip, angle = _head_errors(robot, backbone, best[3])
    w_pos, w_tan = options.head_position_weight, options.head_tangent_weight
    refits = 0
    while not _head_ok(tip, angle, options) and refits < _HEAD_STEPS:
        grow_pos = tip > options.head_tolerance and w_pos > 0.0
        grow_tan = angle > options.head_angle_tolerance and w_tan > 0.0
        if not (grow_pos or grow_tan):
            break  # the missed term is switched off (weight 0): nothing to strengthen
        w_pos *= _HEAD_GROWTH if grow_pos else 1.0
        w_tan *= _HEAD_GROWTH if grow_tan else 1.0
        stronger = dataclasses.replace(options, head_position_weight=w_pos, head_tangent_weight=w_tan)
        q, t = _window_fit(robot, backbone.control_points, best[0], range(n_k, robot.n_links + 1), t_first,
                           best[1], backbone.goal, backbone.tangent, stronger)
        best = _scored(robot, backbone, samples, q, t, n_k)
        tip, angle = _head_errors(robot, backbone, best[3])
        refits += 1
    return best, tip, angle, refits


def _scored(robot: Robot, backbone: Backbone, samples: BackboneSamples, q: JointVector, knots: FloatArray, n_k: int):
    """(q, knots, E_nm with s(t_m), frames, s(t_m)) of a fitted configuration."""
    nb = robot.n_base_links
    frames = link_frames(robot, q)
    knot_t = np.concatenate((samples.knot_parameters[1 : n_k - nb], knots))
    knot_s = np.concatenate((robot.joint_arclengths[: nb + 1],
                             robot.base_length + bezier.cumulative_arc_length(backbone.control_points, knot_t)))
    return q, knots, knot_matched_error(robot, backbone, frames, knot_s), frames, float(knot_s[-1])


def knot_matched_error(
    robot: Robot, backbone: Backbone, frames: FloatArray, knot_s: FloatArray, nodes: int = 8
) -> float:
    """E_nm with the paper's s(t_m) convention (Sec. 2.3.2): each link i is matched to the
    curve between its end points' knots, ``[S_{i−1}, S_i]`` (arc lengths from the tail), both
    parameterized by arc length, and the integral is normalised by ``s(t_m)² = S_17²``:
    ``∫_0^{S_17} ||C(s) − C_d(s)|| ds / S_17²``. With knots at the chain's own s_i this is Eq. (17).

    Args:
        knot_s: (18,) arc lengths S_0 = 0 .. S_17 = s(t_m) of the knot points, increasing.
    """
    knot_s = np.asarray(knot_s, dtype=float)
    x, w = bezier.gauss_legendre(nodes)
    span = np.diff(knot_s)  # (17,) curve arc length matched to each link
    s_curve = knot_s[:-1, None] + span[:, None] * x  # (17, n)
    u = x[None, :] * robot.link_lengths[:, None]  # chain arc length inside each link
    chain = frames[:, None, :3, 3] + u[..., None] * frames[:, None, :3, 0]
    curve = np.empty_like(chain)
    base = s_curve <= backbone.base_length
    curve[base] = backbone.arc.point_at_arclength(s_curve[base])
    s_up = np.clip(s_curve[~base] - backbone.base_length, 0.0, backbone.upper.length)
    curve[~base] = bezier.evaluate(backbone.control_points, bezier.parameters_at_arclength(backbone.control_points, s_up))
    gap = np.linalg.norm(curve - chain, axis=-1)
    return float(np.sum(span[:, None] * w * gap) / knot_s[-1] ** 2)
