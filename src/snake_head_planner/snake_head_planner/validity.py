"""Can the robot take a configuration? Joint limits, self-collision, ground, static stability.

The validity conditions of the paper's Section 3.1.2 plus the joint limits of Table I, each
reported on its own with its numbers so that a refused plan can say why:

* joint limits: per-joint violation in radians (nothing is clamped anywhere);
* self-collision of the 0.043 x 0.043 m link boxes with python-fcl, non-adjacent pairs only
  (adjacent boxes overlap at every bent joint by construction);
* the upper part clear of the ground: the lowest box corner of links 9..17 above the ground
  surface (touching is allowed: the first upper links start tangent to the ground);
* static stability: the centre of mass inside the support polygon (:mod:`.stability`).

Positions in the world frame (z up, base centre line in z = 0), metres; angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
import numpy.typing as npt

from .kinematics import link_frames
from .robot import Robot
from .stability import StaticStability, static_margins_from_frames, static_stability_from_frames
from .types import FloatArray

BoolArray = npt.NDArray[np.bool_]

# Touching is allowed, penetrating is not. Contact computed from exact geometry (the flat chain
# on the ground, two boxes meeting face to face) comes out as 0 up to round-off of ~1e-16 m;
# 1e-9 m is far below any mechanical tolerance.
CONTACT_TOL = 1e-9  # m
# rad: angles meant to sit on a limit (the modified fit's active bounds, the quintic through them)
# land a few ulp beyond it; far below any real violation and the sim's 1e-6 rad tolerance
JOINT_LIMIT_TOL = 1e-9
_PARALLEL_TOL = 1e-12  # sin^2 of the angle between two link axes below which they count as parallel
_MIN_LINK_GAP = 2  # links i, j are checked for self-collision when |i - j| >= 2
_NEXT = np.array([1, 2, 0])  # cyclic successor of an axis index
_NEXT2 = np.array([2, 0, 1])


# ---- joint limits ---------------------------------------------------------------------------


@dataclass(frozen=True)
class JointLimitCheck:
    """Joint limits of one configuration.

    Attributes:
        violation: (16,) rad by which each joint exceeds its limit (0 inside).
        violating_joints: names of the joints exceeding their limit by more than
            :data:`JOINT_LIMIT_TOL` (round-off of angles meant to sit on a limit).
        max_violation: the largest violation, rad.
        ok: no joint beyond its limits by more than :data:`JOINT_LIMIT_TOL`.
    """

    violation: FloatArray
    violating_joints: tuple[str, ...]
    max_violation: float
    ok: bool


def check_joint_limits(robot: Robot, q: FloatArray) -> JointLimitCheck:
    """:class:`JointLimitCheck` of joint angles ``q`` (16,), rad."""
    q = _joint_vector(robot, q)
    violation = robot.limit_violation(q)
    names = tuple(n for n, v in zip(robot.joint_names, violation) if v > JOINT_LIMIT_TOL)
    return JointLimitCheck(violation=violation, violating_joints=names, max_violation=float(violation.max()), ok=not names)


# ---- self-collision ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SelfCollisionCheck:
    """Self-collision of the link boxes (non-adjacent pairs) in one configuration.

    Attributes:
        min_distance: smallest signed distance over the checked pairs, m (< 0: penetration).
        closest_pair: link names of the pair that attains it.
        colliding_pairs: ``(link_a, link_b, signed distance in m)`` for every pair that
            penetrates by more than :data:`CONTACT_TOL`, deepest first.
        self_collision: whether any pair penetrates.
    """

    min_distance: float
    closest_pair: tuple[str, str]
    colliding_pairs: tuple[tuple[str, str, float], ...]
    self_collision: bool


def _segment_distances(p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray) -> FloatArray:
    """(...) distance between segments [p1, q1] and [p2, q2] (..., 3), positive lengths.

    The closest-point clamping of Ericson, Real-Time Collision Detection, Sec. 5.1.9, vectorised.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...k,...k->...", d1, d1)
    e = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    c = np.einsum("...k,...k->...", d1, r)
    b = np.einsum("...k,...k->...", d1, d2)
    denom = a * e - b * b
    skew = denom > _PARALLEL_TOL * a * e
    # Parallel axes: any s works; s = 0 and the clamping below find the closest pair.
    s = np.where(skew, np.clip((b * f - c * e) / np.where(skew, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.linalg.norm(gap, axis=-1)


def _box_mesh(length: float, width: float, height: float) -> fcl.BVHModel:
    """A 12-triangle FCL mesh of the box [0, length] x [-w/2, w/2] x [-h/2, h/2] centred at 0."""
    hx, hy, hz = 0.5 * length, 0.5 * width, 0.5 * height
    vertices = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    triangles = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    mesh = fcl.BVHModel()
    mesh.beginModel(len(vertices), len(triangles))
    mesh.addSubModel(vertices, triangles)
    mesh.endModel()
    return mesh


class SelfCollisionModel:
    """FCL geometry of one robot's link boxes, built once and moved to each configuration.

    Box i is ``section``-wide and ``l_i`` long, centred on the mid-point of link i's axis and
    oriented by the link frame. Only pairs with ``|i - j| >= 2`` are checked.

    Two FCL representations of every box, because python-fcl's primitive box/box distance is
    wrong for separated boxes: its binding hands ``gjk_solver_type`` to FCL's ``rel_err``
    argument, so the libccd GJK always runs, and that overestimates the distance of separated
    boxes in ordinary poses (FCL issue #508; 1 cm too far for links 1 and 3 of the straight
    chain, up to 7 cm in random poses). Its penetration depths (EPA with
    ``enable_signed_distance``) are right, and a 12-triangle ``BVHModel`` of the same box
    gives exact separated distances. So: ``fcl.Box`` for the depth of an overlap, the mesh
    for a positive distance.

    Which pairs overlap is decided first by the separating-axis test of the two boxes (15 axes,
    exact for boxes, in numpy), and FCL's EPA runs only on pairs that overlap by more than
    :data:`CONTACT_TOL`: EPA is fragile on touching contacts (FCL issue #493) and python-fcl
    does not translate C++ exceptions, so a failure there would abort the process.

    A numpy pre-pass bounds every pair: the link axis lies inside its box and the box inside a
    cylinder of radius rho (half the section diagonal) around the axis, so
    ``d_axis - 2 rho <= d_box <= d_axis``. Only pairs with ``d_axis - 2 rho`` below the
    smallest ``d_axis`` can hold the minimum; among them the smallest distance is found
    branch-and-bound in order of the better of that bound and the separating-axis gap. The
    results equal those of :meth:`pair_distances` over all pairs.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        n = robot.n_links
        i, j = np.triu_indices(n, k=_MIN_LINK_GAP)
        self.pairs = np.stack((i, j), axis=1)  # (P, 2) 0-based link indices, i < j
        w, h = robot.section
        self._rho = 0.5 * float(np.hypot(w, h))  # m, radius of the cylinder around each box
        self._half = 0.5 * robot.link_lengths
        self._boxes = [fcl.Box(float(length), float(w), float(h)) for length in robot.link_lengths]
        self._meshes = [_box_mesh(float(length), float(w), float(h)) for length in robot.link_lengths]
        self._box_objects = [fcl.CollisionObject(g, fcl.Transform()) for g in self._boxes]
        self._mesh_objects = [fcl.CollisionObject(g, fcl.Transform()) for g in self._meshes]
        self._signed = fcl.DistanceRequest(enable_signed_distance=True)
        self._unsigned = fcl.DistanceRequest()
        names = robot.link_names
        self._pair_names = tuple((names[a], names[b]) for a, b in self.pairs)
        w_h = np.array([0.5 * w, 0.5 * h])
        self._half_extents = np.column_stack((self._half, np.tile(w_h, (n, 1))))  # (17, 3) m

    @property
    def pair_names(self) -> tuple[tuple[str, str], ...]:
        """Link names of every checked pair, in the order of :attr:`pairs`."""
        return self._pair_names

    def _check_frames(self, frames: FloatArray, single: bool) -> FloatArray:
        frames = np.asarray(frames, dtype=float)
        n = self.robot.n_links
        if frames.shape[-3:] != (n, 4, 4) or (single and frames.ndim != 3):
            want = f"({n}, 4, 4)" if single else f"(..., {n}, 4, 4)"
            raise ValueError(f"expected link frames {want}, got shape {frames.shape}")
        return frames

    def _transform(self, link: int, frames: FloatArray) -> fcl.Transform:
        rot = frames[link, :3, :3]
        return fcl.Transform(rot, frames[link, :3, 3] + rot[:, 0] * self._half[link])

    def _place(self, links, frames: FloatArray) -> None:
        for k in links:
            tf = self._transform(int(k), frames)
            self._box_objects[int(k)].setTransform(tf)
            self._mesh_objects[int(k)].setTransform(tf)

    def _overlap_distance(self, a: int, b: int) -> float:
        """Signed box/box distance of placed boxes; exact when negative (the depth), unreliable
        when positive."""
        return float(fcl.distance(self._box_objects[a], self._box_objects[b], self._signed, fcl.DistanceResult()))

    def _separated_distance(self, a: int, b: int) -> float:
        """Exact distance of two placed boxes that do not overlap (0 if their surfaces touch)."""
        return float(fcl.distance(self._mesh_objects[a], self._mesh_objects[b], self._unsigned, fcl.DistanceResult()))

    def axis_distances(self, frames: FloatArray) -> FloatArray:
        """(..., P) distances between the link axes of every checked pair, m (upper bounds)."""
        frames = self._check_frames(frames, single=False)
        start = frames[..., :, :3, 3]
        end = start + frames[..., :, :3, 0] * self.robot.link_lengths[:, None]
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        return _segment_distances(start[..., i, :], end[..., i, :], start[..., j, :], end[..., j, :])

    def pair_distances(self, frames: FloatArray) -> FloatArray:
        """(P,) exact signed distance of every checked pair for one configuration, m.

        Brute force over all pairs, for diagnostics and tests; :meth:`check` gives the same
        minimum and colliding pairs with far fewer FCL calls.

        Args:
            frames: (17, 4, 4) link frames.
        """
        frames = self._check_frames(frames, single=True)
        self._place(range(self.robot.n_links), frames)
        overlapping = self._separating_gaps(frames, self.pairs) < -CONTACT_TOL
        return np.array(
            [
                self._overlap_distance(int(a), int(b)) if hit else self._separated_distance(int(a), int(b))
                for (a, b), hit in zip(self.pairs, overlapping)
            ]
        )

    def _separating_gaps(self, frames: FloatArray, pairs: FloatArray) -> FloatArray:
        """(K,) largest gap between the boxes of ``pairs`` (K, 2) along the 15 separating axes, m.

        A lower bound of the signed distance (equal to it when the boxes overlap), tight when
        faces are parallel, as they often are for single-axis joints.
        """
        a, b = pairs[:, 0], pairs[:, 1]
        rot_a = frames[a, :3, :3]
        centre = frames[:, :3, 3] + frames[:, :3, 0] * self._half[:, None]
        # Everything in box a's frame (Gottschalk's OBB test): r = R_a^T R_b, t = R_a^T d.
        r = np.swapaxes(rot_a, 1, 2) @ frames[b, :3, :3]  # (K, 3, 3)
        t = np.einsum("kci,kc->ki", rot_a, centre[b] - centre[a])  # (K, 3)
        ha, hb = self._half_extents[a], self._half_extents[b]  # (K, 3)
        ar = np.abs(r)
        gap_a = np.abs(t) - ha - np.einsum("kij,kj->ki", ar, hb)  # axes of a
        gap_b = np.abs(np.einsum("ki,kij->kj", t, r)) - np.einsum("ki,kij->kj", ha, ar) - hb  # axes of b
        # Axes a_i x b_j, with i1, i2 (j1, j2) the other two indices in cyclic order.
        i1, i2 = _NEXT[:, None], _NEXT2[:, None]
        j1, j2 = _NEXT[None, :], _NEXT2[None, :]
        ii, jj = np.arange(3)[:, None], np.arange(3)[None, :]
        centre_sep = np.abs(t[:, i2] * r[:, i1, jj] - t[:, i1] * r[:, i2, jj])
        reach = ha[:, i1] * ar[:, i2, jj] + ha[:, i2] * ar[:, i1, jj] + hb[:, j1] * ar[:, ii, j2] + hb[:, j2] * ar[:, ii, j1]
        sin2 = 1.0 - r * r  # |a_i x b_j|^2
        ok = sin2 > _PARALLEL_TOL
        gap_x = np.where(ok, (centre_sep - reach) / np.sqrt(np.where(ok, sin2, 1.0)), -np.inf)
        return np.maximum(np.maximum(gap_a.max(axis=1), gap_b.max(axis=1)), gap_x.reshape(len(a), 9).max(axis=1))

    def _evaluate(self, frames: FloatArray, axis: FloatArray) -> tuple[float, int, list[tuple[int, float]]]:
        """(min distance, index of its pair, [(pair index, signed distance), ...] of the
        overlapping pairs, deepest first) of one configuration."""
        lower = axis - 2.0 * self._rho
        bound = float(axis.min())  # the true minimum is at most the smallest axis distance
        transforms: dict[int, fcl.Transform] = {}
        boxes_placed: set[int] = set()
        meshes_placed: set[int] = set()

        def place(objects, placed: set[int], pair) -> None:
            for k in (int(pair[0]), int(pair[1])):
                if k not in placed:
                    if k not in transforms:
                        transforms[k] = self._transform(k, frames)
                    objects[k].setTransform(transforms[k])
                    placed.add(k)

        near = np.flatnonzero(lower <= bound)
        gaps = self._separating_gaps(frames, self.pairs[near])
        colliding = []
        for k in near[gaps < -CONTACT_TOL]:
            place(self._box_objects, boxes_placed, self.pairs[k])
            colliding.append((int(k), self._overlap_distance(int(self.pairs[k, 0]), int(self.pairs[k, 1]))))
        if colliding:
            colliding.sort(key=lambda kd: kd[1])
            return colliding[0][1], colliding[0][0], colliding
        best, best_k = np.inf, -1
        for k, low in sorted(zip(near.tolist(), np.maximum(lower[near], gaps).tolist()), key=lambda kl: kl[1]):
            if best_k >= 0 and low > min(bound, best):
                break
            place(self._mesh_objects, meshes_placed, self.pairs[k])
            d = self._separated_distance(int(self.pairs[k, 0]), int(self.pairs[k, 1]))
            if d < best:
                best, best_k = d, k
        return float(best), best_k, []

    def check(self, frames: FloatArray) -> SelfCollisionCheck:
        """:class:`SelfCollisionCheck` for one configuration's (17, 4, 4) link frames."""
        frames = self._check_frames(frames, single=True)
        best, best_k, colliding = self._evaluate(frames, self.axis_distances(frames))
        names = self.pair_names
        return SelfCollisionCheck(
            min_distance=best,
            closest_pair=names[best_k],
            colliding_pairs=tuple((*names[k], d) for k, d in colliding),
            self_collision=bool(colliding),
        )

    def min_distances(self, frames: FloatArray) -> FloatArray:
        """(...) smallest signed box distance over the checked pairs, m, for (..., 17, 4, 4) frames.

        The batched form for workspace studies: one numpy pass bounds all pairs of all
        configurations, FCL sees only the few pairs that can matter.
        """
        frames = self._check_frames(frames, single=False)
        batch = frames.shape[:-3]
        flat = frames.reshape((-1,) + frames.shape[-3:])
        axis = self.axis_distances(flat)  # (B, P)
        out = np.array([self._evaluate(flat[b], axis[b])[0] for b in range(flat.shape[0])])
        return out.reshape(batch)


_MODELS: dict[int, SelfCollisionModel] = {}
_MODEL_CACHE_SIZE = 8  # robots per process are few; the bound only stops growth in long test runs


def collision_model(robot: Robot) -> SelfCollisionModel:
    """The cached :class:`SelfCollisionModel` of ``robot``, built on first use."""
    model = _MODELS.get(id(robot))
    if model is not None and model.robot is robot:
        return model
    model = SelfCollisionModel(robot)
    if len(_MODELS) >= _MODEL_CACHE_SIZE:
        del _MODELS[next(iter(_MODELS))]
    _MODELS[id(robot)] = model
    return model


# ---- ground clearance -----------------------------------------------------------------------


@dataclass(frozen=True)
class GroundCheck:
    """Clearance of the link boxes above the ground surface (``robot.ground_z``).

    Attributes:
        link_clearance: (17,) lowest box corner of each link above the ground, m.
        upper_min_clearance: the minimum over the upper part (links n_base_links+1..17), m.
        upper_lowest_link: the upper link that attains it.
        base_min_clearance: the minimum over the base links, m (for information: the base
            lies on the ground, so 0 is expected).
        ok: the upper part does not penetrate the ground (``>= -CONTACT_TOL``).
    """

    link_clearance: FloatArray
    upper_min_clearance: float
    upper_lowest_link: str
    base_min_clearance: float
    ok: bool


def box_corners(robot: Robot) -> FloatArray:
    """(17, 8, 3) corners of each link box in its link frame, m (x from 0 to l_i)."""
    w, h = robot.section
    sx = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])
    sy = np.array([-1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0]) * 0.5 * w
    sz = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0]) * 0.5 * h
    corners = np.empty((robot.n_links, 8, 3))
    corners[..., 0] = robot.link_lengths[:, None] * sx
    corners[..., 1] = sy
    corners[..., 2] = sz
    return corners


def link_ground_clearance(robot: Robot, frames: FloatArray) -> FloatArray:
    """(..., 17) height of each link box's lowest corner above the ground surface, m.

    Args:
        frames: (..., 17, 4, 4) link frames.
    """
    frames = np.asarray(frames, dtype=float)
    if frames.shape[-3:] != (robot.n_links, 4, 4):
        raise ValueError(f"expected link frames (..., {robot.n_links}, 4, 4), got shape {frames.shape}")
    # z of a corner = origin z + (third row of R) . corner
    z = frames[..., :, 2, 3, None] + np.einsum("...ja,jka->...jk", frames[..., :, 2, :3], box_corners(robot))
    return z.min(axis=-1) - robot.ground_z


def ground_clearance(robot: Robot, q: FloatArray, base_frame: FloatArray | None = None) -> FloatArray:
    """(..., 17) link box clearance above the ground for joint angles q (..., 16), m."""
    return link_ground_clearance(robot, link_frames(robot, q, base_frame))


def check_ground(robot: Robot, frames: FloatArray) -> GroundCheck:
    """:class:`GroundCheck` of one configuration's (17, 4, 4) link frames."""
    clearance = link_ground_clearance(robot, frames)
    if clearance.ndim != 1:
        raise ValueError(f"check_ground takes one configuration, got shape {np.shape(frames)}")
    nb = robot.n_base_links
    upper = clearance[nb:]
    k = int(np.argmin(upper))
    return GroundCheck(
        link_clearance=clearance,
        upper_min_clearance=float(upper[k]),
        upper_lowest_link=robot.link_names[nb + k],
        base_min_clearance=float(clearance[:nb].min()),
        ok=bool(upper[k] >= -CONTACT_TOL),
    )


# ---- everything at once -------------------------------------------------------------------


@dataclass(frozen=True)
class ConfigurationValidity:
    """All validity checks of one configuration, each with its numbers.

    Attributes:
        q: (16,) joint angles checked, rad.
        joint_limits, self_collision, ground, stability: the separate checks.
        valid: every check passed.
        reasons: one human-readable sentence per failure, empty when valid.
    """

    q: FloatArray
    joint_limits: JointLimitCheck
    self_collision: SelfCollisionCheck
    ground: GroundCheck
    stability: StaticStability
    valid: bool
    reasons: tuple[str, ...]


def _joint_vector(robot: Robot, q: FloatArray) -> FloatArray:
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.n_joints,):
        raise ValueError(f"expected {robot.n_joints} joint angles, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"joint angles must be finite, got {q!r}")
    return q


def _reasons(
    robot: Robot,
    limits: JointLimitCheck,
    collision: SelfCollisionCheck,
    ground: GroundCheck,
    stability: StaticStability,
) -> tuple[str, ...]:
    out = [
        f"{name} exceeds its limit by {limits.violation[robot.joint_index(name)]:.3g} rad"
        for name in limits.violating_joints
    ]
    out += [f"self-collision {a}/{b} ({d:.3g} m)" for a, b, d in collision.colliding_pairs]
    if not ground.ok:
        out.append(f"upper part below the ground by {-ground.upper_min_clearance:.3g} m at {ground.upper_lowest_link}")
    if not stability.stable:
        if stability.margin < 0.0:
            out.append(f"centre of mass {-stability.margin:.3g} m outside the support polygon")
        else:
            out.append("centre of mass on the boundary of the support polygon")
    return tuple(out)


def check_configuration(
    robot: Robot,
    q: FloatArray,
    base_frame: FloatArray | None = None,
    model: SelfCollisionModel | None = None,
) -> ConfigurationValidity:
    """Every validity check of joint angles ``q`` (16,), rad.

    Args:
        base_frame: (4, 4) world pose of link_1; default the robot's tail frame.
        model: the robot's :class:`SelfCollisionModel`; default the cached one.
    """
    q = _joint_vector(robot, q)
    frames = link_frames(robot, q, base_frame)
    limits = check_joint_limits(robot, q)
    collision = (model if model is not None else collision_model(robot)).check(frames)
    ground = check_ground(robot, frames)
    stability = static_stability_from_frames(robot, frames)
    reasons = _reasons(robot, limits, collision, ground, stability)
    return ConfigurationValidity(
        q=q,
        joint_limits=limits,
        self_collision=collision,
        ground=ground,
        stability=stability,
        valid=not reasons,
        reasons=reasons,
    )


@dataclass(frozen=True)
class BatchValidity:
    """Validity numbers of a batch of configurations (arrays of the batch shape).

    Attributes:
        max_limit_violation: rad.
        min_self_distance: smallest signed box distance over non-adjacent pairs, m (NaN when
            not computed).
        upper_min_clearance: m.
        com: (..., 3) centre of mass, m.
        stability_margin: m.
        limits_ok, self_collision_free, ground_ok, stable, valid: bool arrays.
    """

    max_limit_violation: FloatArray
    min_self_distance: FloatArray
    upper_min_clearance: FloatArray
    com: FloatArray
    stability_margin: FloatArray
    limits_ok: BoolArray
    self_collision_free: BoolArray
    ground_ok: BoolArray
    stable: BoolArray
    valid: BoolArray


_BATCH_CHUNK = 4096  # configurations per numpy pass: (4096, 17, 4, 4) frames are 9 MB


def check_configurations(
    robot: Robot,
    q: FloatArray,
    base_frame: FloatArray | None = None,
    self_collision: str = "all",
    model: SelfCollisionModel | None = None,
) -> BatchValidity:
    """Batched validity of joint angles q (..., 16), rad, in chunks of bounded memory.

    Args:
        base_frame: (4, 4) world pose of link_1 shared by the batch; default the tail frame.
        self_collision: ``"all"`` computes the self-distance of every configuration,
            ``"survivors"`` only of those that pass the cheap checks (limits, ground,
            stability), ``"none"`` skips it. Skipped entries read NaN and count as colliding.
        model: the robot's :class:`SelfCollisionModel`; default the cached one.
    """
    if self_collision not in ("all", "survivors", "none"):
        raise ValueError(f"self_collision must be 'all', 'survivors' or 'none', got {self_collision!r}")
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (robot.n_joints,) or not np.all(np.isfinite(q)):
        raise ValueError(f"expected finite joint angles (..., {robot.n_joints}), got shape {q.shape}")
    batch = q.shape[:-1]
    flat = q.reshape(-1, robot.n_joints)
    n = flat.shape[0]
    max_violation = robot.limit_violation(flat).max(axis=-1)
    upper = np.empty(n)
    com = np.empty((n, 3))
    margin = np.empty(n)
    min_dist = np.full(n, np.nan)
    if self_collision != "none" and model is None:
        model = collision_model(robot)
    for lo in range(0, n, _BATCH_CHUNK):
        part = slice(lo, min(lo + _BATCH_CHUNK, n))
        frames = link_frames(robot, flat[part], base_frame)
        upper[part] = link_ground_clearance(robot, frames)[:, robot.n_base_links :].min(axis=-1)
        com[part], margin[part] = static_margins_from_frames(robot, frames)
        if self_collision == "none":
            continue
        todo = np.ones(frames.shape[0], bool)
        if self_collision == "survivors":
            todo = (max_violation[part] <= JOINT_LIMIT_TOL) & (upper[part] >= -CONTACT_TOL) & (margin[part] > 0.0)
        if np.any(todo):
            min_dist[lo + np.flatnonzero(todo)] = model.min_distances(frames[todo])
    limits_ok = max_violation <= JOINT_LIMIT_TOL
    ground_ok = upper >= -CONTACT_TOL
    stable = margin > 0.0
    free = np.where(np.isnan(min_dist), False, min_dist >= -CONTACT_TOL)
    return BatchValidity(
        max_limit_violation=max_violation.reshape(batch),
        min_self_distance=min_dist.reshape(batch),
        upper_min_clearance=upper.reshape(batch),
        com=com.reshape(batch + (3,)),
        stability_margin=margin.reshape(batch),
        limits_ok=limits_ok.reshape(batch),
        self_collision_free=free.reshape(batch),
        ground_ok=ground_ok.reshape(batch),
        stable=stable.reshape(batch),
        valid=(limits_ok & ground_ok & stable & free).reshape(batch),
    )
