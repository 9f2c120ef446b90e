"""Sphere obstacle avoidance by degree elevation of the upper Bézier (Sec. 4.1, Algorithm 1).

Distances (Algorithm 1, lines 4–13). Each link is a segment ``Q_j Q_{j+1}`` of the chain's
centre line wrapped in an envelope of radius ``R`` (``Robot.envelope_radius``, 0.0304 m). For
sphere i (centre ``c_i``, radius ``r_i``) the closest point of link j's segment is
``p(i, j) = Q_j + t (Q_{j+1} − Q_j)``, t clamped to [0, 1], and the clearance is
``ds(i, j) = ||c_i − p(i, j)|| − r_i − R − l_t`` (l_t: tolerance length, 1e-4 m). The envelope
is therefore a swept sphere (capsule), not a flat-ended cylinder. ``d_min`` = min ds; the
robot collides when d_min <= 0 (Sec. 4.2).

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

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import nnls

from . import bezier
from .backbone import Backbone, PlanningError, solve_end_control_point
from .discretization import Discretization, rest_joint_positions
from .kinematics import chain_points_from_frames, link_frames
from .modified import ModifiedResult
from .robot import Robot
from .stability import signed_margin, static_stability_from_frames, support_polygon
from .types import ControlPoints, FloatArray, JointVector, Points, Vec3
from .validity import CONTACT_TOL, link_ground_clearance

TOLERANCE_LENGTH = 1e-4  # m, l_t of Algorithm 1 (Sec. 4.2)
# A sphere centre this close to a link axis has no repulsion direction of its own: any
# direction perpendicular to the link is as good (it has to leave the axis one way or the other).
_ON_AXIS = 1e-12  # m
# Newton solve of the model's λ after a move (the accepted curve is re-solved to 1e-10 m).
_MODEL_LENGTH_TOL = 1e-9  # m
_NEWTON_MAX_ITER = 12
_LAMBDA_MIN = 1e-6  # m, P_{h-1} must stay distinct from P_h (Eq. 16)
# Regularisation of the QP's dual (Gram matrix J J^T + ε I): keeps opposing constraints (a
# link between two spheres) solvable; they then meet half way instead of blowing the step up.
_DUAL_DAMPING = 1e-6  # m² of control-point move per m² of clearance
_MIN_STEP_FRACTION = 1.0 / 64.0  # backtracking gives up below this fraction of the QP move
_ARMIJO = 1e-4  # required decrease of Φ, relative to the step fraction
_GRADIENT_NODES = 64  # GL nodes of the arc-length gradient (smooth integrand, degree <= 10)
# Chord-length table of the model's arc-length parameters: chords of ~3 mm miss the arc by
# ~1e-8 m each, the scaled table puts the model joints within ~10 µm of their arc lengths.
_TABLE_POINTS = 257
# A model pair this close below the target counts as reached: the target's own 1.5 mm margin
# dwarfs it, and chasing it costs iterations of ever smaller steps.
_DEFICIT_TOL = 2e-5  # m
# A quartic whose model chain clears every sphere by this much is discretized and checked
# directly; the model sits up to a few centimetres off the real chain (p90 2.7 cm in
# bench/avoidance.py's placements), so closer ones are first estimated.
_FAR = 0.05  # m
# Secant gains of the model (real ds change per model ds change): taken from pairs whose model
# ds moved by more than _SECANT_MIN between two discretizations, clipped to _GAIN_RANGE (a
# real chain that seems not to follow at all must still be pushed, one that overshoots damped).
_SECANT_MIN = 1e-3  # m
_GAIN_RANGE = (0.25, 1.5)
# Before the first candidate is discretized the model has no gains: the real chain typically
# follows 85 % of a move (bench/avoidance.py), so the first round aims this fraction of the
# collision depth higher, up to _EXTRA_MAX; later rounds aim at the target itself.
_EXTRA_FRACTION = 0.15
_EXTRA_MAX = 8e-3  # m
_PROGRESS = 1e-4  # m, a round that stalls without improving d_min by this much ends the search


@dataclass(frozen=True)
class Sphere:
    """A sphere obstacle: ``centre`` (x, y, z) m in the world frame, ``radius`` m (> 0)."""

    centre: tuple[float, float, float]
    radius: float
    id: int = 0

    def __post_init__(self) -> None:
        try:
            centre = tuple(float(c) for c in np.asarray(self.centre, dtype=float).reshape(-1))
        except (TypeError, ValueError):
            raise ValueError(f"sphere {self.id}: centre must be 3 numbers, got {self.centre!r}") from None
        if len(centre) != 3 or not all(math.isfinite(c) for c in centre):
            raise ValueError(f"sphere {self.id}: centre must be 3 finite numbers, got {self.centre!r}")
        try:
            radius = math.nan if isinstance(self.radius, (bool, str)) else float(self.radius)
        except (TypeError, ValueError):
            radius = math.nan
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"sphere {self.id}: radius must be a positive length (m), got {self.radius!r}")
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "id", _sphere_id(self.id))

    @property
    def position(self) -> Vec3:
        """(3,) centre as an array, m."""
        return np.array(self.centre)


def to_spheres(obstacles: object) -> tuple[Sphere, ...]:
    """Core spheres from ``Sphere``s, objects with ``centre``/``radius`` (and ``id``) such as
    ``snake_head_msgs_py.Sphere``, mappings ``{"centre"|"center", "radius", "id"}`` or an
    (M, 4) array of ``[x, y, z, radius]`` rows. Ids default to 1, 2, ... in order.

    Raises ValueError naming the offending entry.
    """
    if obstacles is None:
        return ()
    if isinstance(obstacles, np.ndarray):
        if obstacles.size == 0:
            return ()
        if obstacles.ndim != 2 or obstacles.shape[1] != 4:
            raise ValueError(f"sphere array must be (M, 4) rows [x, y, z, radius], got shape {obstacles.shape}")
        return tuple(Sphere(row[:3], row[3], i + 1) for i, row in enumerate(obstacles))
    out = []
    for i, item in enumerate(obstacles if isinstance(obstacles, Iterable) else [obstacles]):
        if isinstance(item, Sphere):
            out.append(item)
        elif isinstance(item, Mapping):
            ident = item.get("id", i + 1)
            centre = item.get("centre", item.get("center"))
            if centre is None or "radius" not in item:
                raise ValueError(f"sphere {ident}: needs 'centre' [x, y, z] and 'radius', got keys {sorted(item)}")
            unknown = set(item) - {"id", "centre", "center", "radius"}
            if unknown:
                raise ValueError(f"sphere {ident}: unknown keys {sorted(unknown)}")
            out.append(Sphere(centre, item["radius"], _sphere_id(ident)))
        elif hasattr(item, "centre") and hasattr(item, "radius"):
            out.append(Sphere(item.centre, item.radius, _sphere_id(getattr(item, "id", i + 1))))
        else:
            row = np.asarray(item, dtype=float).reshape(-1)
            if row.shape != (4,):
                raise ValueError(f"sphere {i + 1}: expected [x, y, z, radius], got {item!r}")
            out.append(Sphere(row[:3], row[3], i + 1))
    ids = [s.id for s in out]
    if len(set(ids)) != len(ids):
        dup = sorted({k for k in ids if ids.count(k) > 1})
        raise ValueError(f"sphere ids must be unique, {dup} repeated")
    return tuple(out)


def _sphere_id(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"sphere id must be a whole number, got {value!r}")
    return int(value)


def sphere_array(spheres: Iterable[Sphere]) -> FloatArray:
    """(M, 4) ``[x, y, z, radius]`` rows, m."""
    rows = [[*s.centre, s.radius] for s in spheres]
    return np.array(rows, dtype=float).reshape(-1, 4)


# ---- distances (Algorithm 1, lines 4–13) ------------------------------------------------------


@dataclass(frozen=True)
class Clearance:
    """Link–sphere clearances of one or many chains.

    Shapes: ``(..., M, n)`` for M spheres and n links, ``(..., M, n, 3)`` for points.

    Attributes:
        ds: ``d − r_i − R − l_t``, m (< 0: inside the envelope by that much).
        t: segment parameter of the closest point, in [0, 1].
        closest: the closest point ``p(i, j)`` on each link's centre segment, m.
        away: unit repulsion direction ``v = (p − c) / ||p − c||`` (Algorithm 1, line 18).
    """

    ds: FloatArray
    t: FloatArray
    closest: FloatArray
    away: FloatArray

    @property
    def d_min(self) -> FloatArray:
        """(...) smallest clearance over spheres and links, m (+inf without spheres)."""
        if self.ds.shape[-2] == 0:
            return np.full(self.ds.shape[:-2], np.inf)
        return self.ds.min(axis=(-2, -1))


def segment_clearances(
    starts: Points,
    ends: Points,
    spheres: FloatArray,
    envelope_radius: float,
    tolerance: float = TOLERANCE_LENGTH,
) -> Clearance:
    """Algorithm 1, lines 4–13, for every segment and sphere at once.

    Args:
        starts, ends: (..., n, 3) segment end points ``Q_j``, ``Q_{j+1}``, m.
        spheres: (M, 4) ``[x, y, z, r_i]`` rows, m.
        envelope_radius: ``R_j`` (the same for every link), m.
        tolerance: ``l_t``, m.
    """
    starts = np.asarray(starts, dtype=float)[..., None, :, :]  # (..., 1, n, 3)
    ends = np.asarray(ends, dtype=float)[..., None, :, :]
    spheres = np.asarray(spheres, dtype=float).reshape(-1, 4)
    centres = spheres[:, None, :3]  # (M, 1, 3)
    seg = ends - starts
    length2 = np.einsum("...k,...k->...", seg, seg)
    # line 5: (Q_{j+1} − Q_j) · (p − c) = 0; lines 6–11: clamp to the segment
    raw = np.einsum("...k,...k->...", centres - starts, seg)
    t = np.clip(np.divide(raw, length2, out=np.zeros(np.broadcast_shapes(raw.shape, length2.shape)),
                          where=length2 > 0.0), 0.0, 1.0)
    closest = starts + t[..., None] * seg
    offset = closest - centres
    d = np.sqrt(np.einsum("...k,...k->...", offset, offset))  # line 12
    ds = d - spheres[:, None, 3] - envelope_radius - tolerance  # line 13
    away = np.where((d > _ON_AXIS)[..., None], offset / np.maximum(d, _ON_AXIS)[..., None],
                    _perpendicular(np.broadcast_to(seg, offset.shape)))
    return Clearance(ds=ds, t=t, closest=closest, away=away)


def _perpendicular(direction: FloatArray) -> FloatArray:
    """Unit vectors perpendicular to ``direction`` (..., 3) (any one; for centres on an axis)."""
    length = np.linalg.norm(direction, axis=-1, keepdims=True)
    unit = np.divide(direction, length, out=np.zeros_like(direction), where=length > 0.0)
    trial = np.where(np.abs(unit[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    perp = np.cross(unit, trial)
    norm = np.linalg.norm(perp, axis=-1, keepdims=True)
    return np.where(norm > 0.0, perp / np.where(norm > 0.0, norm, 1.0), trial)


def chain_clearances(
    robot: Robot, points: Points, spheres: FloatArray, tolerance: float = TOLERANCE_LENGTH
) -> Clearance:
    """Clearances ``(..., M, 17)`` of every link of chains given by their points (..., 18, 3)."""
    points = np.asarray(points, dtype=float)
    return segment_clearances(points[..., :-1, :], points[..., 1:, :], spheres, robot.envelope_radius, tolerance)


def link_clearances(
    robot: Robot, frames: FloatArray, spheres: FloatArray, tolerance: float = TOLERANCE_LENGTH
) -> Clearance:
    """Clearances ``(..., M, 17)`` of every link for link frames (..., 17, 4, 4)."""
    return chain_clearances(robot, chain_points_from_frames(robot, np.asarray(frames, dtype=float)), spheres, tolerance)


# ---- input checks -----------------------------------------------------------------------------


def base_chain_points(robot: Robot) -> Points:
    """(n_base_links + 1, 3) tail point and base joints 1..n_base_links, m: the base part's
    chain, the same in every plan (the base arc is discretized alone)."""
    return chain_points_from_frames(robot, link_frames(robot, rest_joint_positions(robot)))[: robot.n_base_links + 1]


def check_obstacles(
    robot: Robot, spheres: Iterable[Sphere], goal: Vec3, tolerance: float = TOLERANCE_LENGTH
) -> None:
    """PlanningError("bad_input") for a sphere no curve can avoid: one overlapping the base
    part's envelope (the base lies fixed on the ground) or containing the goal point."""
    spheres = tuple(spheres)
    if not spheres:
        return
    arr = sphere_array(spheres)
    base = chain_clearances(robot, base_chain_points(robot), arr, tolerance).ds[:, : robot.n_base_links]
    for k, sphere in enumerate(spheres):
        j = int(np.argmin(base[k]))
        if base[k, j] < 0.0:
            raise PlanningError(
                "bad_input",
                f"sphere {sphere.id} overlaps the base part: {-base[k, j] * 1e3:.1f} mm inside the envelope of "
                f"{robot.link_names[j]} (the base lies fixed on the ground)",
            )
        inside = float(np.linalg.norm(np.asarray(goal, dtype=float) - sphere.position))
        if inside <= sphere.radius:
            raise PlanningError(
                "bad_input",
                f"sphere {sphere.id} contains the goal point ({inside:.4f} m from its centre, radius {sphere.radius:.4f} m)",
            )


# ---- avoidance ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class AvoidanceOptions:
    """Settings of :func:`avoid_obstacles` (defaults: the paper's l_t, up to degree 7).

    The moves are planned on a model chain (module docstring) and aim at ``target`` clearance
    rather than 0, so that the real chain, which sits a little off the curve, still clears;
    pairs within ``band`` of their target take part in a move (they may not be pushed below
    it). The centre of mass is kept ``stability_buffer`` inside the support polygon (or as far
    inside as the quartic had it, if less) and the upper links above the ground.
    """

    tolerance: float = TOLERANCE_LENGTH  # m, l_t
    target: float = 1.5e-3  # m, clearance the model moves aim at
    band: float = 0.01  # m, pairs closer than their target + band constrain a move
    max_degree: int = 7  # degree 5 frees G3, each further elevation one more control point
    max_iterations: int = 80  # accepted control-point moves, all degrees together
    max_rounds: int = 4  # discretizations of candidate curves
    max_move: float = 0.05  # m, largest move of one control point in one iteration
    stability_buffer: float = 0.005  # m, CoM margin the moves keep

    def __post_init__(self) -> None:
        for name in ("tolerance", "target", "band", "max_move", "stability_buffer"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a non-negative length (m), got {value!r}")
        if self.max_move <= 0.0:
            raise ValueError(f"max_move must be positive, got {self.max_move!r}")
        for name, low in (("max_degree", 5), ("max_iterations", 0), ("max_rounds", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < low:
                raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")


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


@dataclass(frozen=True)
class _Measure:
    """The three kinds of clearance the avoidance keeps, of a model or a real chain, m."""

    ds: FloatArray  # (M, 17) link–sphere clearances
    ground: FloatArray  # (n_upper,) upper links above the ground surface (model: lowest joint)
    margin: float  # CoM margin in the support polygon (> 0 inside)


def _measure_real(robot: Robot, frames: FloatArray, spheres: FloatArray, tolerance: float) -> _Measure:
    return _Measure(
        ds=link_clearances(robot, frames, spheres, tolerance).ds,
        ground=link_ground_clearance(robot, frames)[robot.n_base_links :],
        margin=float(static_stability_from_frames(robot, frames).margin),
    )


@dataclass(frozen=True)
class _State:
    """The model chain of one candidate curve: raw measures and offset-corrected ones."""

    u: FloatArray  # (n_upper + 1,) curve parameters of joints n_base_links .. head tip
    points: Points  # (18, 3) model chain, m
    clearance: Clearance  # of the model chain, (M, 17)
    com: FloatArray  # (3,) model centre of mass, m
    raw: _Measure
    corrected: _Measure  # raw + (real − model) of the last discretization


class _Model:
    """The cheap chain of a candidate curve: base joints fixed, upper joints on the curve at the
    chain's arc lengths. Its clearances, their targets, the penalty Φ and the linearised
    constraints of a move of the free control points."""

    def __init__(self, robot: Robot, backbone: Backbone, spheres: FloatArray, options: AvoidanceOptions):
        self.robot, self.spheres, self.options = robot, spheres, options
        self.goal, self.tangent, self.length = backbone.goal, backbone.tangent, backbone.upper.length
        self.nb = robot.n_base_links
        self.base = base_chain_points(robot)
        self.s_upper = robot.joint_arclengths[self.nb :] - robot.base_length  # (10,) m along the upper curve
        self.s_upper[-1] = min(self.s_upper[-1], self.length)
        # the base's support polygon (Eq. 25): upper points put off the ground so that none counts;
        # upper joints lying on the ground widen the real one, the margin offset carries that
        off_ground = np.tile([0.0, 0.0, 1.0], (robot.n_links - self.nb, 1))
        self.polygon = support_polygon(robot, np.concatenate((self.base, off_ground)))
        self.mass = robot.link_masses / robot.link_masses.sum()
        n_upper = robot.n_links - self.nb
        self.offset = _Measure(np.zeros((spheres.shape[0], robot.n_links)), np.zeros(n_upper), 0.0)
        # real ds per model ds of each pair (secant over the last two discretizations): the
        # real chain often follows a move of the curve only in part
        self.gain = np.ones((spheres.shape[0], robot.n_links))
        self._last: tuple[FloatArray, FloatArray] | None = None  # (model raw ds, real ds) fed back last
        self.margin_target = options.stability_buffer
        self.extra = 0.0  # m, added to the pairs' target (first round only, see avoid_obstacles)

    def curve(self, fixed: ControlPoints, lam: float) -> ControlPoints:
        """``[fixed..., G_h − λ r_a, G_h]``."""
        return np.concatenate((fixed, (self.goal - lam * self.tangent)[None], self.goal[None]))

    def evaluate(self, ctrl: ControlPoints) -> _State:
        u = self._parameters(ctrl)
        points = np.concatenate((self.base[:-1], bezier.evaluate(ctrl, u)))
        clearance = chain_clearances(self.robot, points, self.spheres, self.options.tolerance)
        com = self.mass @ (0.5 * (points[:-1] + points[1:]))
        z = points[self.nb :, 2]
        raw = _Measure(clearance.ds, np.minimum(z[:-1], z[1:]), float(signed_margin(self.polygon, com[None, :2])[0]))
        off = self.offset
        corrected = _Measure(self.gain * raw.ds + off.ds, raw.ground + off.ground, raw.margin + off.margin)
        return _State(u=u, points=points, clearance=clearance, com=com, raw=raw, corrected=corrected)

    def _parameters(self, ctrl: ControlPoints) -> FloatArray:
        """Curve parameters of the chain's arc lengths from a chord-length table of
        _TABLE_POINTS points scaled to the curve's length (a model needs micrometres, not the
        picometres of :func:`bezier.parameters_at_arclength`, at a tenth of its cost)."""
        t = np.linspace(0.0, 1.0, _TABLE_POINTS)
        pts = bezier.evaluate(ctrl, t)
        table = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
        return np.interp(self.s_upper, table * (self.length / table[-1]), t)

    def feed_back(self, state: _State, real: _Measure) -> None:
        """Make the model read the real chain at ``state``'s curve: ``corrected = g · model + offset``
        with the offset matching ``real`` there and, for each pair that moved by more than
        _SECANT_MIN on the model since the last feedback, the gain g = Δreal / Δmodel (clipped)."""
        if self._last is not None:
            d_model = state.raw.ds - self._last[0]
            d_real = real.ds - self._last[1]
            moved = np.abs(d_model) > _SECANT_MIN
            ratio = np.divide(d_real, d_model, out=np.ones_like(d_model), where=moved)
            self.gain = np.where(moved, np.clip(ratio, *_GAIN_RANGE), self.gain)
        self._last = (state.raw.ds, real.ds)
        self.offset = _Measure(real.ds - self.gain * state.raw.ds, real.ground - state.raw.ground,
                               real.margin - state.raw.margin)

    def deficits(self, m: _Measure) -> FloatArray:
        """How far each clearance is below its target, m (obstacle pairs, ground, CoM)."""
        return np.concatenate((self.options.target + self.extra - m.ds.ravel(), -m.ground, [self.margin_target - m.margin]))

    def penalty(self, state: _State) -> float:
        """Φ = Σ max(0, deficit)² over the deficits above _DEFICIT_TOL, m²."""
        d = self.deficits(state.corrected)
        return float(np.sum(np.where(d > _DEFICIT_TOL, d, 0.0) ** 2))

    def solve_lambda(self, fixed: ControlPoints, lam: float) -> float | None:
        """λ giving the model curve the upper part's length, by Newton from ``lam`` (None if
        lost). The model's length is one Gauss–Legendre rule (micrometres are plenty: the
        accepted curve is re-solved exactly by :func:`backbone.solve_end_control_point`)."""
        for _ in range(_NEWTON_MAX_ITER):
            length, grad = self._length_and_gradient(self.curve(fixed, lam))
            f = length - self.length
            if abs(f) <= _MODEL_LENGTH_TOL:
                return lam
            slope = grad[-2] @ (-self.tangent)
            if not slope > 0.0:
                return None
            lam = lam - f / slope
            if not (lam > _LAMBDA_MIN and math.isfinite(lam)):
                return None
        return None

    def _length_and_gradient(self, ctrl: ControlPoints) -> tuple[float, FloatArray]:
        """Arc length (Eq. 15's integral) and its gradient ``∂L/∂G_m = ∫ T(t) B'_{h,m}(t) dt``
        (h + 1, 3) from one Gauss–Legendre rule."""
        h = ctrl.shape[0] - 1
        t, w = bezier.gauss_legendre(_GRADIENT_NODES)
        d1 = bezier.evaluate(bezier.hodograph(ctrl), t)
        speed = np.linalg.norm(d1, axis=-1)
        unit = d1 / speed[:, None]
        basis = bezier.bernstein(h - 1, t)  # B'_{h,m} = h (B_{h-1,m-1} − B_{h-1,m})
        dbasis = np.zeros((t.size, h + 1))
        dbasis[:, 1:] += h * basis
        dbasis[:, :-1] -= h * basis
        return float(w @ speed), np.einsum("n,nm,nk->mk", w, dbasis, unit)

    def point_jacobian(self, ctrl: ControlPoints, state: _State, free: FloatArray) -> FloatArray:
        """(18, 3, 3 F) d(model chain points)/d(free control points), λ re-solved to first order
        (points at fixed curve parameters; base points do not move).

        ``dQ/dG_m = B_m(u) I + B_{h−1}(u) r_a g_mᵀ / L_λ``: moving G_m changes the length by
        ``g_m · δ`` and λ makes up for it, moving ``G_{h−1} = G_h − λ r_a``.
        """
        h = ctrl.shape[0] - 1
        _, grad = self._length_and_gradient(ctrl)
        l_lam = grad[-2] @ (-self.tangent)
        basis = bezier.bernstein(h, state.u)  # (10, h + 1)
        jac = np.zeros((self.robot.n_links + 1, 3, 3 * free.size))
        for f, m in enumerate(free):
            jac[self.nb :, :, 3 * f : 3 * f + 3] = (basis[:, m, None, None] * np.eye(3)
                                                    + (basis[:, h - 1, None, None] / l_lam) * np.outer(self.tangent, grad[m]))
        jac[self.nb] = 0.0  # P0 is fixed
        return jac

    def constraints(self, ctrl: ControlPoints, state: _State, free: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Linearised rows ``A δ >= b`` of a move δ (3 F,): every clearance within the band of its
        target reaches the target (a colliding pair is lifted, a near one not pushed below)."""
        band = self.options.band
        pj = self.point_jacobian(ctrl, state, free)
        need = self.deficits(state.corrected)
        n_pairs = state.raw.ds.size
        rows = np.flatnonzero(need[:n_pairs] > -band)
        sphere_idx, link_idx = np.divmod(rows, self.robot.n_links)
        t = state.clearance.t[sphere_idx, link_idx][:, None, None]
        seg = (1.0 - t) * pj[link_idx] + t * pj[link_idx + 1]  # (K, 3, 3F): closest points' motion
        a = [self.gain.ravel()[rows, None] * np.einsum("kc,kcd->kd", state.clearance.away[sphere_idx, link_idx], seg)]
        b = [need[rows]]
        # ground: the lower end of each upper link rises with its z
        upper = self.nb + np.arange(state.raw.ground.size)
        z = state.points[:, 2]
        lower_end = np.where(z[upper] <= z[upper + 1], upper, upper + 1)
        near = np.flatnonzero(need[n_pairs:-1] > -band)
        a.append(pj[lower_end[near], 2, :])
        b.append(need[n_pairs:-1][near])
        if need[-1] > -band:
            step = 1e-6  # m, finite difference of the margin in the CoM ground position
            grad = np.array([(signed_margin(self.polygon, (state.com[:2] + step * e)[None])[0] - state.raw.margin) / step
                             for e in np.eye(2)])
            com_jac = np.einsum("j,jcd->cd", self.mass, 0.5 * (pj[:-1] + pj[1:]))[:2]
            a.append((grad @ com_jac)[None])
            b.append(need[-1:])
        return np.concatenate(a), np.concatenate(b)


def _qp_move(jac: FloatArray, need: FloatArray) -> FloatArray:
    """Smallest δ with ``jac δ >= need`` (least-norm, damped): δ = Jᵀ μ, μ >= 0 from NNLS on the
    dual ``min ½ μᵀ (J Jᵀ + ε I) μ − needᵀ μ`` (the Cholesky factor L of the Gram matrix makes
    it ``min ||Lᵀ μ − L⁻¹ need||``)."""
    if jac.shape[0] == 0:
        return np.zeros(jac.shape[1])
    gram = jac @ jac.T + _DUAL_DAMPING * np.eye(jac.shape[0])
    chol = np.linalg.cholesky(gram)
    mu, _ = nnls(chol.T, np.linalg.solve(chol, need))
    return jac.T @ mu


def _accepted(m: _Measure, quartic: _Measure) -> bool:
    """A reshaped chain is accepted when it clears every sphere and keeps the upper part above
    the ground and the CoM inside the support polygon (unless the quartic itself did not)."""
    return bool(m.ds.min() > 0.0 and m.ground.min() >= min(-CONTACT_TOL, float(quartic.ground.min()))
                and m.margin > min(0.0, quartic.margin))


def _rank(m: _Measure) -> tuple[bool, float]:
    """Collision-free chains first, then the smallest of the three clearances (larger is better)."""
    return bool(m.ds.min() > 0.0), min(float(m.ds.min()), float(m.ground.min()), m.margin)


def _shortfall(robot: Robot, spheres: tuple[Sphere, ...], m: _Measure) -> str:
    """In words, what keeps a real chain from being accepted."""
    out = []
    if m.ds.min() <= 0.0:
        si, lj = divmod(int(np.argmin(m.ds)), robot.n_links)
        out.append(f"{robot.link_names[lj]} is {-m.ds.flat[si * robot.n_links + lj] * 1e3:.1f} mm inside the "
                   f"envelope of sphere {spheres[si].id}")
    if m.ground.min() < -CONTACT_TOL:
        j = int(np.argmin(m.ground))
        out.append(f"{robot.link_names[robot.n_base_links + j]} {-m.ground[j] * 1e3:.1f} mm below the ground")
    if m.margin <= 0.0:
        out.append(f"centre of mass {-m.margin * 1e3:.1f} mm outside the support polygon")
    return "; ".join(out)


def avoid_obstacles(
    robot: Robot,
    backbone: Backbone,
    spheres: Iterable[Sphere],
    discretize: Discretize,
    options: AvoidanceOptions | None = None,
    initial_q: JointVector | None = None,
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

    Returns an :class:`Avoidance`; never raises for a curve it cannot clear (success False,
    the best chain found, and why).
    """
    options = AvoidanceOptions() if options is None else options
    spheres = tuple(spheres)
    arr = sphere_array(spheres)
    model = _Model(robot, backbone, arr, options)
    history: list[float] = []
    counts = {"rounds": 0, "estimates": 0}
    best: list = []  # [(score, backbone, disc, details, measure)] of the best checked chain so far

    def real(bb: Backbone, warm: JointVector | None, estimate: bool = False) -> tuple[Discretization, _Measure]:
        disc, details = discretize(bb, warm, estimate)
        measure = _measure_real(robot, disc.frames, arr, options.tolerance)
        history.append(float(measure.ds.min()))
        counts["estimates" if estimate else "rounds"] += 1
        if not estimate and (not best or _rank(measure) > best[0][0]):
            best[:] = [(_rank(measure), bb, disc, details, measure)]
        return disc, measure

    def result(ok: bool, iterations: int, message: str) -> Avoidance:
        _, bb, disc, details, measure = best[0]
        k = int(np.argmin(measure.ds))
        si, lj = divmod(k, robot.n_links)
        return Avoidance(ok, bb, disc, details, measure.ds, float(measure.ds.flat[k]), robot.link_names[lj],
                         spheres[si].id, bb.degree, iterations, counts["rounds"], message, tuple(history),
                         counts["estimates"])

    quartic = model.evaluate(backbone.control_points)
    warm = initial_q
    # The quartic: far from every sphere on the model, it is discretized and checked at once;
    # otherwise an estimate decides whether it is worth discretizing (the model chain sits up
    # to centimetres off the real one near the base, where link 9 can only yaw).
    disc = measure = None
    if quartic.raw.ds.min() < _FAR:
        disc, measure = real(backbone, warm, estimate=True)
    if measure is None or measure.ds.min() > 0.0:
        disc, measure = real(backbone, warm)
        if measure.ds.min() > 0.0:
            return result(True, 0, "the quartic clears every sphere")
    quartic_measure = measure
    model.feed_back(quartic, measure)
    warm = disc.q
    quartic = model.evaluate(backbone.control_points)
    margin0 = quartic.corrected.margin
    # keep the CoM as far inside as the quartic had it, up to the buffer (a quartic outside is
    # pushed towards the buffer)
    model.margin_target = min(options.stability_buffer, margin0) if margin0 > 0.0 else options.stability_buffer

    # the head link ends at the goal along r_a whatever the curve: a sphere at it cannot be avoided
    head_start = backbone.goal - robot.link_lengths[-1] * backbone.tangent
    head_ds = segment_clearances(head_start[None], backbone.goal[None], arr, robot.envelope_radius,
                                 options.tolerance).ds[:, 0]
    if head_ds.min() <= 0.0:
        if not best:
            real(backbone, warm)
        si = int(np.argmin(head_ds))
        return result(False, 0, f"{robot.link_names[-1]} is {-head_ds[si] * 1e3:.1f} mm inside the envelope of sphere "
                      f"{spheres[si].id}: the head link is fixed by the goal and its tangent, no curve can clear it")

    ctrl = bezier.elevate(backbone.control_points)  # Eq. (47): G0..G5, the same curve
    lam = float(np.linalg.norm(ctrl[-1] - ctrl[-2]))
    model.extra = min(_EXTRA_MAX, _EXTRA_FRACTION * max(0.0, -float(quartic.corrected.ds.min())))
    state = model.evaluate(ctrl)
    phi = model.penalty(state)
    iterations = 0
    stalled = False
    last, previous = "", -math.inf
    for _ in range(options.max_rounds):
        stalled = False
        while phi > 0.0 and iterations < options.max_iterations:
            h = ctrl.shape[0] - 1
            free = np.arange(3, h - 1)  # G3 .. G_{h-2}; G_{h-1} follows from the arc length
            a, b = model.constraints(ctrl, state, free)
            move = _qp_move(a, b).reshape(-1, 3)
            scale = float(np.max(np.linalg.norm(move, axis=1)))
            if scale > options.max_move:
                if h < options.max_degree:
                    # the free points have too little leverage where the collision is: free one
                    # more, nearer the goal, before moving (the curve itself is unchanged)
                    ctrl = bezier.elevate(ctrl)
                    lam = float(np.linalg.norm(ctrl[-1] - ctrl[-2]))
                    state = model.evaluate(ctrl)
                    continue
                move *= options.max_move / scale
            step = 1.0
            while step >= _MIN_STEP_FRACTION:  # backtracking on Φ
                trial = ctrl[:-2].copy()
                trial[free] += step * move
                new_lam = model.solve_lambda(trial, lam)
                if new_lam is not None:
                    trial_ctrl = model.curve(trial, new_lam)
                    trial_state = model.evaluate(trial_ctrl)
                    trial_phi = model.penalty(trial_state)
                    if trial_phi < phi * (1.0 - _ARMIJO * step):
                        ctrl, lam, state, phi = trial_ctrl, new_lam, trial_state, trial_phi
                        break
                step *= 0.5
            else:
                if h >= options.max_degree:
                    stalled = True  # Φ > 0 is as small as the free points make it
                    break
                ctrl = bezier.elevate(ctrl)  # stuck: free one more control point
                lam = float(np.linalg.norm(ctrl[-1] - ctrl[-2]))
                state = model.evaluate(ctrl)
                continue
            iterations += 1
        try:
            # the official curve: every λ root listed, the one nearest the model's λ chosen
            upper = solve_end_control_point(ctrl[:-2], backbone.goal, backbone.tangent, backbone.upper.length, lam)
        except PlanningError:
            break
        bb = Backbone(arc=backbone.arc, upper=upper, goal=backbone.goal, tangent=backbone.tangent)
        disc, measure = real(bb, warm)
        if _accepted(measure, quartic_measure):
            return result(True, iterations, f"cleared at degree {bb.degree} after {iterations} moves")
        last = _shortfall(robot, spheres, measure)
        score = _rank(measure)[1]
        if iterations >= options.max_iterations or (stalled and score < previous + _PROGRESS):
            break
        previous = score
        warm = disc.q
        model.extra = 0.0
        model.feed_back(state, measure)  # the next moves aim at the real chain
        state = model.evaluate(ctrl)
        phi = model.penalty(state)
    why = ("the moves stalled at the largest degree" if stalled else
           "the iteration limit was reached" if iterations >= options.max_iterations else
           "the discretized chain stayed off the model")
    if not best:
        real(backbone, warm)  # nothing checked yet (the curve could not be re-solved): the quartic
    best_text = _shortfall(robot, spheres, best[0][4]) or last
    if best[0][0][0]:
        return result(False, iterations, f"collision-free at degree {best[0][1].degree} after {iterations} moves, "
                      f"but {best_text}")
    return result(False, iterations, f"no collision-free curve up to degree {options.max_degree} ({why}, "
                  f"{iterations} moves, {counts['rounds']} discretizations): {best_text}")
