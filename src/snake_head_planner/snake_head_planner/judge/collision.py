"""Self-collision of the link boxes (non-adjacent pairs) with python-fcl.

The 0.043 x 0.043 m link boxes of SPEC §2; adjacent boxes overlap at every bent joint by
construction, so only pairs with ``|i - j| >= 2`` are checked. A :class:`SelfCollisionModel`
is owned by whoever checks (an :class:`~snake_head_planner.judge.acceptance.Acceptance`, a study's worker): its FCL
objects are moved to each configuration, so one model serves one thread at a time (a lock
makes concurrent calls wait rather than corrupt each other's transforms).

Positions in the world frame, metres.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import fcl
import numpy as np

from snake_head_planner.judge import kernel as judge
from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.primitives import separating_gaps
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

_SAT_CLEAR = 1e-6  # m: boxes this far apart on a separating axis are certainly disjoint
# m: boxes overlapping this deep on every separating axis certainly collide. The separating-axis
# gap of overlapping boxes is their penetration depth, which FCL's EPA (``min_distances``)
# finds to ~1e-6 m (largest difference seen: 9.8e-7 m over 3,364 colliding configurations).
_SAT_DEEP = 1e-4

_PARALLEL_TOL = 1e-12  # sin^2 of the angle between two link axes below which they count as parallel
_MIN_LINK_GAP = 2  # links i, j are checked for self-collision when |i - j| >= 2
_NEXT = np.array([1, 2, 0])  # cyclic successor of an axis index
_NEXT2 = np.array([2, 0, 1])

@dataclass(frozen=True)
class SelfCollisionCheck:
    """Self-collision of the link boxes (non-adjacent pairs) in one configuration.

    Attributes:
        min_distance: smallest signed distance over the checked pairs, m (< 0: penetration).
        closest_pair: link names of the pair that attains it.
        colliding_pairs: ``(link_a, link_b, signed distance in m)`` for every pair that
            penetrates by more than :data:`~snake_head_planner.model.tolerances.CONTACT_TOL`, deepest first.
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


def _collision_kernel():
    """:mod:`~snake_head_planner.judge.collision_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("axis distances", "snake_head_planner.judge.collision_kernel",
                                          warm_collision_kernel)


def warm_collision_kernel() -> None:
    """Compile or load the axis distances' kernel now (``compile_kernels``)."""
    from snake_head_planner.judge import collision_kernel

    start = np.zeros((1, 2, 3))
    end = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    collision_kernel.axis_distances(start, end, np.array([[0, 1]], dtype=np.int64), _PARALLEL_TOL)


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
    boxes in ordinary poses (github.com/flexible-collision-library/fcl/issues/508; 1 cm too far
    for links 1 and 3 of the straight chain, up to 7 cm in random poses). Its penetration depths
    (EPA with ``enable_signed_distance``) are right, and a 12-triangle ``BVHModel`` of the same
    box gives exact separated distances. So: ``fcl.Box`` for the depth of an overlap, the mesh
    for a positive distance.

    Which pairs overlap is decided first by the separating-axis test of the two boxes (15 axes,
    exact for boxes, in numpy), and FCL's EPA runs only on pairs that overlap by more than
    :data:`~snake_head_planner.model.tolerances.CONTACT_TOL`: EPA is fragile on touching contacts
    (github.com/flexible-collision-library/fcl/issues/493) and python-fcl does not translate C++
    exceptions, so a failure there would abort the process.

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
        self._rho = robot.box_radius  # m, radius of the cylinder around each box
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
        # the FCL objects are moved to each configuration: one caller at a time
        self._lock = threading.Lock()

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

    def axis_distances(self, frames: FloatArray, *, compiled: bool = True) -> FloatArray:
        """(..., P) distances between the link axes of every checked pair, m (upper bounds):
        state by state in :mod:`~snake_head_planner.judge.collision_kernel` where numba builds
        it (``compiled=False``: ``_segment_distances``, its numpy twin)."""
        frames = self._check_frames(frames, single=False)
        start = frames[..., :, :3, 3]
        end = start + frames[..., :, :3, 0] * self.robot.link_lengths[:, None]
        kernel = _collision_kernel() if compiled else None
        if kernel is not None:
            plain = compiled_kernels.plain
            flat = (-1,) + start.shape[-2:]
            out = kernel.axis_distances(plain(start.reshape(flat)), plain(end.reshape(flat)), plain(self.pairs, np.int64),
                                        _PARALLEL_TOL)
            return out.reshape(start.shape[:-2] + (self.pairs.shape[0],))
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
        overlapping = ~judge.self_free(self._separating_gaps(frames, self.pairs))
        with self._lock:
            self._place(range(self.robot.n_links), frames)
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
        for k in near[~judge.self_free(gaps)]:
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
        axis = self.axis_distances(frames)
        with self._lock:
            best, best_k, colliding = self._evaluate(frames, axis)
        names = self.pair_names
        return SelfCollisionCheck(
            min_distance=best,
            closest_pair=names[best_k],
            colliding_pairs=tuple((*names[k], d) for k, d in colliding),
            self_collision=bool(colliding),
        )

    def _candidate_gaps(self, frames: FloatArray) -> tuple:
        """For frames (N, 17, 4, 4): the axis distances (N, P), and the (state, pair) entries
        :meth:`_evaluate` looks at (capsule bound ``axis - 2 rho`` at most the state's smallest
        axis distance, which bounds its minimum from above) with their separating-axis gaps
        (a lower bound of the signed box distance, equal to it for overlapping boxes)."""
        n, n_links = frames.shape[0], self.robot.n_links
        axis = self.axis_distances(frames)  # (N, P)
        lower = axis - 2.0 * self._rho
        rows, cols = np.nonzero(lower <= axis.min(axis=1, keepdims=True))
        rot = frames[:, :, :3, :3].reshape(-1, 3, 3)
        centres = (frames[:, :, :3, 3] + frames[:, :, :3, 0] * self._half[:, None]).reshape(-1, 3)
        extents = np.tile(self._half_extents, (n, 1))
        pairs = self.pairs[cols]
        gaps = separating_gaps(rot, centres, extents, rows * n_links + pairs[:, 0], rows * n_links + pairs[:, 1],
                               compiled=True)
        return axis, lower, rows, cols, gaps

    def collision_free(self, frames: FloatArray) -> FloatArray:
        """(N,) :func:`~snake_head_planner.judge.kernel.self_free` of ``min_distances(frames)`` for frames (N, 17, 4, 4), with FCL only
        where the answer is close.

        :meth:`min_distances` asks FCL for the exact distance of the nearest pairs even when no
        boxes overlap (its minimum is then >= 0: free), and for the depth of every overlapping
        pair. The separating-axis gaps of the pairs it looks at (one numpy pass): all above
        ``_SAT_CLEAR`` -> free; one below ``-_SAT_DEEP`` -> a collision (depth > CONTACT_TOL);
        else FCL decides.
        """
        return self.sweep(frames, smallest=False)[0]

    def sweep(self, frames: FloatArray, smallest: bool = True) -> tuple[FloatArray, float]:
        """A sampled motion's self-collision: ``(free, d)`` for frames (N, 17, 4, 4), N >= 1.

        ``free`` (N,) bool is :meth:`collision_free`; ``d`` (m) is ``min_distances(frames).min()``
        exactly (NaN if not ``smallest``), from FCL at a few states only: each state's minimum
        is at least the smallest over its looked-at pairs of max(capsule bound, separating-axis
        gap), so the states are evaluated in the order of that bound until it reaches the
        smallest distance found (on the planner's motions: 1-5 of 760-1,040 states, 9x faster
        than ``min_distances`` of all, the same number)."""
        frames = self._check_frames(frames, single=False)
        frames = frames.reshape((-1,) + frames.shape[-3:])
        n = frames.shape[0]
        axis, lower, rows, cols, gaps = self._candidate_gaps(frames)
        least = np.full(n, np.inf)
        np.minimum.at(least, rows, gaps)
        free = least >= _SAT_CLEAR
        unsure = np.flatnonzero((least < _SAT_CLEAR) & (least >= -_SAT_DEEP))
        if unsure.size:
            free[unsure] = judge.self_free(self.min_distances(frames[unsure]))
        if not smallest:
            return free, math.nan
        bound = np.full(n, np.inf)
        np.minimum.at(bound, rows, np.maximum(gaps, lower[rows, cols]))
        best = math.inf
        with self._lock:
            for s in np.argsort(bound, kind="stable"):
                if bound[s] >= best:
                    break
                best = min(best, self._evaluate(frames[s], axis[s])[0])
        return free, float(best)

    def min_distances(self, frames: FloatArray) -> FloatArray:
        """(...) smallest signed box distance over the checked pairs, m, for (..., 17, 4, 4) frames.

        The batched form for workspace studies: one numpy pass bounds all pairs of all
        configurations, FCL sees only the few pairs that can matter.
        """
        frames = self._check_frames(frames, single=False)
        batch = frames.shape[:-3]
        flat = frames.reshape((-1,) + frames.shape[-3:])
        axis = self.axis_distances(flat)  # (B, P)
        with self._lock:
            out = np.array([self._evaluate(flat[b], axis[b])[0] for b in range(flat.shape[0])])
        return out.reshape(batch)
