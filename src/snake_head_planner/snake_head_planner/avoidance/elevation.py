"""Sphere obstacle avoidance by degree elevation of the upper Bézier (Sec. 4.1, Algorithm 1).


The distances are those of :mod:`~snake_head_planner.judge.clearance` (Algorithm 1, lines 4–13).

Avoidance (Algorithm 1 and beyond). A colliding quartic is elevated to degree 5 (Eq. 47: same
curve, one more control point). ``G0, G1, G2`` stay (C² at the base, Eqs. 11–12), the goal
point ``G_h`` stays, ``G_{h−1} = G_h − λ r_a`` is re-solved from the arc length after every
move (Eqs. 15–16), so the arc length and the end tangent hold exactly; the free points
``G3 .. G_{h−2}`` move along the repulsion directions ``v = (p − c) / ||p − c||`` of the
colliding pairs. Beyond the paper:

* several spheres at once: every (link, sphere) pair within a band of the target clearance
  takes part in a move; the move is the smallest one that, linearised, lifts every colliding
  pair to the target without pushing a near pair below it, and keeps the upper links above
  the ground and the centre of mass inside the support polygon (a small QP, solved through
  its NNLS dual). A link squeezed between two spheres is thus centred, not pushed into the
  other one;
* a step size that converges: backtracking on the penalty ``Φ = Σ max(0, deficit)²`` of the
  same clearances — a move is taken only if Φ decreases (Armijo), so the loop ends with Φ = 0
  or a line search that cannot decrease it;
* further elevations: when the line search fails, or when the QP asks a free point to move
  more than ``max_move`` (too little leverage where the collision is: Bernstein weights of
  G3 are small near the head), the curve is elevated again (degree 6, 7, ...), freeing one more
  control point nearer the goal;
* model and check: the moves are planned on a cheap model chain (base joints fixed, upper
  joints on the curve at the chain's arc lengths, ~1 ms an evaluation) and every candidate
  curve is discretized for real and checked. The real chain sits up to centimetres off the
  model (link 9 can only yaw, so it lies flat where the curve already rises), so what the
  real chain measures is fed back: an offset per pair (real − model) and, from two
  discretizations, a secant gain per pair (how much of a model change the real chain
  follows). The quartic is first *estimated* (the plan's discretization from one fit of all
  upper links, ~40 % of its cost) to aim the first round; only accepted curves and failed
  rounds cost a full discretization;
* a clear failure: which link, which sphere, how close (or why else the best chain found is
  refused: ground, centre of mass), and the head link, which the goal and its tangent fix, is
  reported at once as unavoidable.

Positions in the world frame, metres.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from snake_head_planner.avoidance.obstacle_model import (
    AvoidanceOptions,
    ChainModel,
    Measure,
    ModelState,
    measure_real,
    qp_move,
)
from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import Backbone, solve_end_control_point
from snake_head_planner.discretize.discretization import Discretization
from snake_head_planner.discretize.modified import ModifiedResult
from snake_head_planner.judge import kernel as judge
from snake_head_planner.judge.clearance import (
    Sphere,
    segment_clearances,
    sphere_array,
)
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import ControlPoints, FloatArray, JointVector

if TYPE_CHECKING:
    from snake_head_planner.judge.acceptance import Acceptance

_MIN_STEP_FRACTION = 1.0 / 64.0  # backtracking gives up below this fraction of the QP move
_ARMIJO = 1e-4  # required decrease of Φ, relative to the step fraction
# A quartic whose model chain clears every sphere by this much is discretized and checked
# directly; the model sits up to a few centimetres off the real chain (p90 2.7 cm in
# bench/avoidance.py's placements), so closer ones are first estimated.
_FAR = 0.05  # m
# Before the first candidate is discretized the model has no gains: the real chain typically
# follows 85 % of a move (bench/avoidance.py), so the first round aims this fraction of the
# collision depth higher, up to _EXTRA_MAX; later rounds aim at the target itself.
_EXTRA_FRACTION = 0.15
_EXTRA_MAX = 8e-3  # m
_PROGRESS = 1e-4  # m, a round that stalls without improving d_min by this much ends the search


# ---- avoidance ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Avoidance:
    """What :func:`avoid_obstacles` did.

    Attributes:
        success: the returned chain clears every sphere (d_min > 0) and, if it was reshaped,
            keeps the upper part above the ground and the centre of mass inside the support
            polygon (as far as the quartic did).
        backbone, discretization, modified: the returned curve (degree ``degree``) and its
            discretization (the best one found when ``success`` is False).
        clearance: ``ds`` (M, 17) of the returned chain, m.
        d_min: its smallest entry, m; ``closest_link`` / ``closest_sphere`` attain it.
        iterations: accepted control-point moves; rounds: discretizations done (the plan's
            own, each checked); estimates: cheaper ones that only aimed the moves.
        message: what happened, in words (for a failure: which link, which sphere, how close).
        history: d_min of each discretization (estimates included), m, in order.
    """

    success: bool
    backbone: Backbone
    discretization: Discretization
    modified: ModifiedResult | None
    clearance: FloatArray
    d_min: float
    closest_link: str
    closest_sphere: int
    degree: int
    iterations: int
    rounds: int
    message: str
    history: tuple[float, ...] = field(default=())
    estimates: int = 0


# (backbone, warm start q or None, estimate) -> (Discretization, details). ``estimate=True`` may
# return a cheaper approximation of the plan's discretization (used to aim the moves, never
# returned as the result).
Discretize = Callable[[Backbone, "JointVector | None", bool], tuple[Discretization, "ModifiedResult | None"]]



def _accepted(m: Measure, quartic: Measure, acceptance: Acceptance) -> bool:
    """A reshaped chain is accepted when it clears every sphere and keeps the upper part above
    the ground and the CoM inside the support polygon by the acceptance's margins (or as far
    as the quartic itself did, if that is less)."""
    return bool(acceptance.obstacle_ok(float(m.ds.min()))
                and judge.ground_ok(m.ground.min(), -min(-acceptance.contact_tol, float(quartic.ground.min())))
                and judge.support_ok(m.margin, min(acceptance.com_margin, quartic.margin)))


def _rank(m: Measure, acceptance: Acceptance) -> tuple[bool, float]:
    """Collision-free chains first, then the smallest of the three clearances (larger is better)."""
    return acceptance.obstacle_ok(float(m.ds.min())), min(float(m.ds.min()), float(m.ground.min()), m.margin)


def _shortfall(robot: Robot, spheres: tuple[Sphere, ...], m: Measure, acceptance: Acceptance) -> str:
    """In the judge's words, what keeps a real chain from being accepted."""
    out = []
    d_min = float(m.ds.min())
    if not acceptance.obstacle_ok(d_min):
        si, lj = divmod(int(np.argmin(m.ds)), robot.n_links)
        out.append(judge.obstacle_sentence(robot.link_names[lj], spheres[si].id, d_min, acceptance.obstacle_clearance))
    if not judge.ground_ok(m.ground.min(), acceptance.contact_tol):
        j = int(np.argmin(m.ground))
        out.append(judge.ground_sentence(robot.link_names[robot.n_base_links + j], float(m.ground[j])))
    if not judge.support_ok(m.margin, acceptance.com_margin):
        out.append(judge.support_sentence(m.margin, acceptance.com_margin))
    return "; ".join(out)


# ---- one iteration ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Iterate:
    """A point of the search: control points G0..G_h, λ = |G_h − G_{h−1}| (m), the model
    chain there and its penalty Φ (m²)."""

    ctrl: ControlPoints
    lam: float
    state: ModelState
    phi: float


def start_iterate(model: ChainModel, ctrl: ControlPoints) -> Iterate:
    """The iterate of control points ``ctrl`` (λ read off them)."""
    state = model.evaluate(ctrl)
    return Iterate(ctrl, float(np.linalg.norm(ctrl[-1] - ctrl[-2])), state, model.penalty(state))


def _elevate(model: ChainModel, it: Iterate) -> Iterate:
    """The same curve one degree higher (Eq. 47): one more free control point, nearer the goal."""
    ctrl = bezier.elevate(it.ctrl)
    return Iterate(ctrl, float(np.linalg.norm(ctrl[-1] - ctrl[-2])), model.evaluate(ctrl), it.phi)


def avoidance_step(model: ChainModel, it: Iterate, options: AvoidanceOptions) -> tuple[Iterate, str]:
    """One iteration of the search (Algorithm 1's loop body, extended; a pure function of its
    arguments): the QP move of the free control points G3..G_{h−2} (:meth:`ChainModel.constraints`,
    :func:`qp_move`), λ re-solved for the arc length (Eq. 15), backtracking on Φ (Armijo).

    Returns the next iterate and what happened:

    * ``"moved"``: a step of the move decreased Φ;
    * ``"elevated"``: the degree was raised instead (the move needed more than ``max_move``,
      or no step decreased Φ, below ``max_degree``): the same curve, one more free point;
    * ``"stalled"``: no step decreased Φ at ``max_degree``; the iterate is returned unchanged.

    Example: a quintic whose model chain has Φ > 0 gives ``"moved"`` with a smaller Φ, or
    ``"elevated"`` with a sextic of the same shape.
    """
    h = it.ctrl.shape[0] - 1
    free = np.arange(3, h - 1)  # G3 .. G_{h-2}; G_{h-1} follows from the arc length
    a, b = model.constraints(it.ctrl, it.state, free)
    move = qp_move(a, b).reshape(-1, 3)
    scale = float(np.max(np.linalg.norm(move, axis=1)))
    if scale > options.max_move:
        if h < options.max_degree:
            # too little leverage where the collision is: free one more point before moving
            return _elevate(model, it), "elevated"
        move *= options.max_move / scale
    step = 1.0
    while step >= _MIN_STEP_FRACTION:
        trial = it.ctrl[:-2].copy()
        trial[free] += step * move
        lam = model.solve_lambda(trial, it.lam)
        if lam is not None:
            ctrl = model.curve(trial, lam)
            state = model.evaluate(ctrl)
            phi = model.penalty(state)
            if phi < it.phi * (1.0 - _ARMIJO * step):
                return Iterate(ctrl, lam, state, phi), "moved"
        step *= 0.5
    if h >= options.max_degree:
        return it, "stalled"  # Φ > 0 is as small as the free points make it
    return _elevate(model, it), "elevated"


def descend(model: ChainModel, it: Iterate, options: AvoidanceOptions, budget: int) -> tuple[Iterate, int, bool]:
    """:func:`avoidance_step` until Φ = 0, ``budget`` moves were taken, or it stalls:
    ``(iterate, moves taken, stalled)``."""
    moves = 0
    while it.phi > 0.0 and moves < budget:
        it, outcome = avoidance_step(model, it, options)
        if outcome == "stalled":
            return it, moves, True
        moves += outcome == "moved"
    return it, moves, False


# ---- the search ---------------------------------------------------------------------------------


class _Checks:
    """The real chains of the search: each candidate discretized and measured, the best kept."""

    def __init__(self, robot: Robot, spheres: tuple[Sphere, ...], discretize: Discretize, acceptance: Acceptance):
        self.robot, self.spheres, self.discretize, self.acceptance = robot, spheres, discretize, acceptance
        self.arr = sphere_array(spheres)
        self.history: list[float] = []
        self.rounds = self.estimates = 0
        self.best: tuple | None = None  # (rank, backbone, disc, details, measure) of the best checked chain

    def measure(self, bb: Backbone, warm: JointVector | None, estimate: bool = False) -> tuple[Discretization, Measure]:
        disc, details = self.discretize(bb, warm, estimate)
        m = measure_real(self.robot, disc.frames, self.arr, self.acceptance.tolerance_length)
        self.history.append(float(m.ds.min()))
        if estimate:
            self.estimates += 1
        else:
            self.rounds += 1
            rank = _rank(m, self.acceptance)
            if self.best is None or rank > self.best[0]:
                self.best = (rank, bb, disc, details, m)
        return disc, m

    def result(self, ok: bool, iterations: int, message: str) -> Avoidance:
        _, bb, disc, details, m = self.best
        k = int(np.argmin(m.ds))
        si, lj = divmod(k, self.robot.n_links)
        return Avoidance(ok, bb, disc, details, m.ds, float(m.ds.flat[k]), self.robot.link_names[lj],
                         self.spheres[si].id, bb.degree, iterations, self.rounds, message, tuple(self.history),
                         self.estimates)

    def failure(self, iterations: int, why: str, last: str, backbone: Backbone, warm: JointVector | None) -> Avoidance:
        if self.best is None:
            self.measure(backbone, warm)  # nothing checked yet (the curve could not be re-solved): the quartic
        best_text = _shortfall(self.robot, self.spheres, self.best[4], self.acceptance) or last
        if self.best[0][0]:
            return self.result(False, iterations, f"collision-free at degree {self.best[1].degree} after "
                               f"{iterations} moves, but {best_text}")
        return self.result(False, iterations, f"no collision-free curve up to degree {why[0]} ({why[1]}, "
                           f"{iterations} moves, {self.rounds} discretizations): {best_text}")


def avoid_obstacles(
    robot: Robot,
    backbone: Backbone,
    spheres: Iterable[Sphere],
    discretize: Discretize,
    options: AvoidanceOptions | None = None,
    initial_q: JointVector | None = None,
    acceptance: Acceptance | None = None,
) -> Avoidance:
    """Algorithm 1 with the extensions of the module docstring.

    Args:
        backbone: the quartic backbone of the goal (Sec. 2.2).
        spheres: the obstacles (checked with :func:`check_obstacles` beforehand).
        discretize: ``(backbone, initial_q, estimate) -> (Discretization, details)``, the
            plan's discretization (modified method by default) warm-started from
            ``initial_q``; with ``estimate`` a cheaper approximation of it may be returned
            (used to aim the moves only, never returned).
        initial_q: (16,) warm start of the first discretization, rad (previous keyframe).
        acceptance: the tolerances and margins a chain is accepted by (l_t, contact, CoM
            margin, obstacle clearance); default those of a plain
            :class:`~snake_head_planner.judge.acceptance.Acceptance`.

    Returns an :class:`Avoidance`; never raises for a curve it cannot clear (success False,
    the best chain found, and why).
    """
    if acceptance is None:
        from snake_head_planner.judge.acceptance import Acceptance  # the acceptance module imports this one's distances

        acceptance = Acceptance(robot)
    options = AvoidanceOptions() if options is None else options
    # the moves aim their margin above the clearance the acceptance asks for (a tracking
    # allowance raises it), not above 0: a chain at the bare clearance would be refused
    options = dataclasses.replace(options, target=options.target + max(0.0, acceptance.obstacle_clearance))
    spheres = tuple(spheres)
    checks = _Checks(robot, spheres, discretize, acceptance)
    model = ChainModel(robot, backbone, checks.arr, options, acceptance.tolerance_length)
    warm = initial_q
    # The quartic: far from every sphere on the model, it is discretized and checked at once;
    # otherwise an estimate decides whether it is worth discretizing (the model chain sits up
    # to centimetres off the real one near the base, where link 9 can only yaw).
    quartic = model.evaluate(backbone.control_points)
    disc = measure = None
    if quartic.raw.ds.min() < _FAR:
        disc, measure = checks.measure(backbone, warm, estimate=True)
    if measure is None or acceptance.obstacle_ok(float(measure.ds.min())):
        disc, measure = checks.measure(backbone, warm)
        if acceptance.obstacle_ok(float(measure.ds.min())):
            return checks.result(True, 0, "the quartic clears every sphere")
    quartic_measure = measure
    model.feed_back(quartic, measure)
    warm = disc.q
    corrected = model.evaluate(backbone.control_points).corrected
    margin0 = corrected.margin
    # keep the CoM as far inside as the quartic had it, up to the buffer (a quartic outside is
    # pushed towards the buffer)
    model.margin_target = min(options.stability_buffer, margin0) if margin0 > 0.0 else options.stability_buffer
    unavoidable = _head_link_blocked(robot, backbone, checks.arr, spheres, acceptance)
    if unavoidable:
        if checks.best is None:
            checks.measure(backbone, warm)
        return checks.result(False, 0, unavoidable)
    model.extra = min(_EXTRA_MAX, _EXTRA_FRACTION * max(0.0, -float(corrected.ds.min())))
    it = start_iterate(model, bezier.elevate(backbone.control_points))  # Eq. (47): G0..G5, the same curve
    iterations, stalled, last, previous = 0, False, "", -math.inf
    for _ in range(options.max_rounds):
        it, moves, stalled = descend(model, it, options, options.max_iterations - iterations)
        iterations += moves
        try:
            # the official curve: every λ root listed, the one nearest the model's λ chosen
            upper = solve_end_control_point(it.ctrl[:-2], backbone.goal, backbone.tangent,
                                            backbone.upper.length, it.lam)
        except Refusal:
            break
        bb = Backbone(arc=backbone.arc, upper=upper, goal=backbone.goal, tangent=backbone.tangent)
        disc, measure = checks.measure(bb, warm)
        if _accepted(measure, quartic_measure, acceptance):
            return checks.result(True, iterations, f"cleared at degree {bb.degree} after {iterations} moves")
        last = _shortfall(robot, spheres, measure, acceptance)
        score = _rank(measure, acceptance)[1]
        if iterations >= options.max_iterations or (stalled and score < previous + _PROGRESS):
            break
        previous, warm = score, disc.q
        model.extra = 0.0
        model.feed_back(it.state, measure)  # the next moves aim at the real chain
        it = start_iterate(model, it.ctrl)
    why = ("the moves stalled at the largest degree" if stalled else
           "the iteration limit was reached" if iterations >= options.max_iterations else
           "the discretized chain stayed off the model")
    return checks.failure(iterations, (options.max_degree, why), last, backbone, warm)


def _head_link_blocked(robot: Robot, backbone: Backbone, arr: FloatArray, spheres: tuple[Sphere, ...],
                       acceptance: Acceptance) -> str:
    """Why no curve can clear the spheres ("" if one may): the head link ends at the goal along
    r_a whatever the curve, so a sphere at it cannot be avoided."""
    head_start = backbone.goal - robot.link_lengths[-1] * backbone.tangent
    head_ds = segment_clearances(head_start[None], backbone.goal[None], arr, robot.envelope_radius,
                                 acceptance.tolerance_length).ds[:, 0]
    if head_ds.min() > 0.0:
        return ""
    si = int(np.argmin(head_ds))
    return (f"{robot.link_names[-1]} is {-head_ds[si] * 1e3:.1f} mm inside the envelope of sphere "
            f"{spheres[si].id}: the head link is fixed by the goal and its tangent, no curve can clear it")
