"""State validity for a sampling planner's inner loop: one bool per configuration, fast.

:class:`FastValidity` answers the question of :func:`validity.check_configuration` (plus the
trajectory's centre-of-mass margin and the obstacle clearance of Algorithm 1) with a plain
``True``/``False`` and no diagnostics, about 10-20x faster, cheap tests first:

1. joint limits (tolerance :data:`~snake_head_planner.model.tolerances.JOINT_LIMIT_TOL`);
2. forward kinematics for one state in plain numpy; the frames of links 1..8 depend only on
   joints 1..7 and are cached per distinct base (a joint-space planner holds the base);
3. the upper part clear of the ground: the lowest corner of a box ``[0, l] x [-w/2, w/2] x
   [-h/2, h/2]`` with world rotation R lies ``min(0, l R_zx) - w/2 |R_zy| - h/2 |R_zz|`` below
   its origin (exactly the minimum over the 8 corners);
4. obstacle clearance ``d - r_i - R - l_t`` (``clearance.link_clearances``) of every link
   segment and sphere;
5. the centre of mass (Eq. 26) inside the support polygon (``stability.support_polygon``:
   the tail and base joints plus chain points still on the ground) by more than the margin.
   A convex polygon containing another gives every inner point at least the same distance to
   its boundary, so a CoM inside the base joints' polygon (cached per base) by more than the
   margin passes without the full hull; otherwise the hull is computed once per distinct set
   of ground points (cached) and the margin is the smallest distance to its edge lines;
6. self-collision of non-adjacent link boxes, in three stages of growing cost, each
   conservative (the box lies inside a capsule of radius rho = half its section diagonal
   around its axis segment, so ``d_axis - 2 rho <= d_box``): link centres farther apart than
   the half lengths plus ``2 rho`` cannot touch; of the rest, segment (capsule) distances
   above ``2 rho`` cannot; the few remaining pairs get the exact separating-axis test of two
   boxes (15 axes; a pair collides when every axis' gap is below ``-CONTACT_TOL``, as
   ``collision.SelfCollisionModel`` decides it).

Every decision is the judge's (:mod:`~snake_head_planner.judge.kernel`), on numbers measured here; each keeps a
round-off slack of :data:`_SLACK` on the refusing side, so the fast
check never calls a state valid that the full check refuses (it may refuse states within
1e-12 m of a boundary that the full check accepts).

Where numba builds it, one state (and each row of a batch) is judged by the compiled twin of
these steps, :func:`~snake_head_planner.judge.validity_kernel.state_code`, in one call; the numpy steps below remain the
reference it is tested against and decide what it leaves undecided (degenerate support
polygons, a centre of mass on the boundary) — ``compiled=False`` runs them alone.

An instance keeps caches and its own :class:`collision.SelfCollisionModel` (for
:meth:`FastValidity.explain`): use one instance per thread.

Positions in the world frame (z up, base centre line in z = 0), metres; angles in radians.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.judge import collision, kernel as judge, stability, validity
from snake_head_planner.model import compiled as compiled_kernels, primitives
from snake_head_planner.model.kinematics import axis_rotations
from snake_head_planner.model.primitives import hull_ccw, segment_distances, separating_gaps
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import CONTACT_TOL, JOINT_LIMIT_TOL, TOLERANCE_LENGTH
from snake_head_planner.model.types import FloatArray, JointVector

# m (or rad for limits): refusing-side slack that covers the round-off by which this module's
# arithmetic may differ from validity's / stability's on the same state (~1e-16 m)
_SLACK = 1e-12
_CACHE_SIZE = 4096  # distinct bases / ground-point sets kept before a cache is cleared
_BATCH = 256  # states per batch of valid_many (its temporaries: ~1 MB per 10 spheres)


class FastValidity:
    """Validity of whole-robot joint vectors (16,) rad, built once per robot and settings.

    Args:
        robot: the robot.
        com_margin: m, the centre of mass must lie more than this inside the support polygon
            (0: strictly inside, as ``check_configuration``; the trajectory uses its
            ``zmp_margin``).
        ground_tolerance: m, the upper part's lowest box corner may be this far below the
            ground surface (``tolerances.CONTACT_TOL``).
        joint_limit_tolerance: rad beyond a limit still accepted (``tolerances.JOINT_LIMIT_TOL``).
        obstacle_clearance: m, smallest accepted d_min (Algorithm 1) to any sphere.
        obstacle_tolerance: m, the l_t of d_min (``clearance.TOLERANCE_LENGTH``).
        spheres: (M, 4) default ``[x, y, z, radius]`` obstacles, m (a call may pass others).
        base_frame: (4, 4) world pose of link_1; default the robot's tail frame.
        clear_height: m, if given, the chain points from joint 10 to the head tip must lie
            this far above the base plane: the states of a motion "in the air", where nothing
            rests on the ground to be dragged (:mod:`~snake_head_planner.judge.ground_contact`).
        compiled: judge with :mod:`~snake_head_planner.judge.validity_kernel` where numba builds it (False: the numpy
            steps of this module alone, the kernel's reference).
    """

    def __init__(
        self,
        robot: Robot,
        com_margin: float = 0.0,
        ground_tolerance: float = CONTACT_TOL,
        joint_limit_tolerance: float = JOINT_LIMIT_TOL,
        obstacle_clearance: float = 0.0,
        obstacle_tolerance: float = TOLERANCE_LENGTH,
        spheres: FloatArray | None = None,
        base_frame: FloatArray | None = None,
        clear_height: float | None = None,
        compiled: bool = True,
    ) -> None:
        for name, value in (("com_margin", com_margin), ("ground_tolerance", ground_tolerance),
                            ("joint_limit_tolerance", joint_limit_tolerance),
                            ("obstacle_clearance", obstacle_clearance), ("obstacle_tolerance", obstacle_tolerance)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        self.robot = robot
        self.com_margin = float(com_margin)
        self.ground_tolerance = float(ground_tolerance)
        self.joint_limit_tolerance = float(joint_limit_tolerance)
        self.obstacle_clearance = float(obstacle_clearance)
        self.obstacle_tolerance = float(obstacle_tolerance)
        self.spheres = self._sphere_rows(spheres)
        self.model = collision.SelfCollisionModel(robot)  # this instance's own FCL objects
        self._base = robot.tail_frame if base_frame is None else np.array(base_frame, dtype=float)
        if self._base.shape != (4, 4):
            raise ValueError(f"base_frame must be (4, 4), got shape {self._base.shape}")
        n, nb = robot.n_links, robot.n_base_links
        self._nb, self._n = nb, n
        self._shape = (robot.n_joints,)
        self._lengths = np.array(robot.link_lengths, dtype=float)
        self._half = 0.5 * self._lengths
        self._mass = robot.link_masses / robot.total_mass
        w, h = robot.section
        self._half_w, self._half_h = 0.5 * w, 0.5 * h
        self._rho = robot.box_radius
        self._half_extents = np.column_stack((self._half, np.tile([0.5 * w, 0.5 * h], (n, 1))))
        pairs = self.model.pairs
        upper = pairs[:, 1] >= nb  # pairs with an upper link; base/base pairs are judged per base
        self._pa, self._pb = pairs[upper, 0], pairs[upper, 1]
        self._base_pairs = pairs[~upper]
        self._reach = self._half[self._pa] + self._half[self._pb] + 2.0 * self._rho  # centre bound, m
        self._quarters = (np.arange(1, 8, 2) / 8.0)[None, :, None] * self._lengths[:, None, None]  # (17, 4, 1)
        self._reach2 = self._reach**2
        self._ball_reach2 = ((self._lengths[self._pa] + self._lengths[self._pb]) / 8.0 + 2.0 * self._rho) ** 2
        self._ground_tol = self.ground_tolerance - _SLACK  # the refusing side's slack
        if clear_height is not None and not (math.isfinite(clear_height) and clear_height > 0.0):
            raise ValueError(f"clear_height must be a positive length (m), got {clear_height!r}")
        self.clear_height = clear_height
        self._clear_limit = -math.inf if clear_height is None else clear_height + _SLACK
        self._contact_height = stability.CONTACT_HEIGHT - _SLACK  # fewer contacts = smaller polygon
        self._upper_axes = np.ascontiguousarray(robot.joint_axes[nb - 1 :])  # joint_8 .. joint_16
        self._base_cache: dict[bytes, tuple] = {}
        self._polygon_cache: dict[bytes, tuple] = {}
        self._kernel = self._kernel_arguments() if compiled and compiled_kernels.available(
            "validity", _warm_validity_kernel) else None
        if self._kernel is not None:
            from snake_head_planner.judge import validity_kernel  # numba's import, only where it runs

            self._codes = validity_kernel

    # ---- public ---------------------------------------------------------------------------

    def is_valid(self, q: JointVector, spheres: FloatArray | None = None) -> bool:
        """Whether joint angles ``q`` (16,) rad are valid; ``spheres`` (M, 4) m replace the
        default obstacles (an empty array: none). Non-finite or misshapen ``q``: False."""
        q = np.asarray(q, dtype=float)
        if q.shape != self._shape or not np.isfinite(q).all():
            return False
        spheres = self.spheres if spheres is None else self._sphere_rows(spheres)
        if self._kernel is not None:
            if not self._codes.judged_here():  # the judge was replaced: only the numpy steps ask it
                return self._is_valid_steps(q, spheres)
            code = self._codes.state_code(compiled_kernels.plain(q), compiled_kernels.plain(spheres), *self._kernel)
            if code != self._codes.UNDECIDED:
                return code == self._codes.VALID
        return self._is_valid_steps(q, spheres)

    def _is_valid_steps(self, q: JointVector, spheres: FloatArray) -> bool:
        """:meth:`is_valid` by the numpy steps (finite ``q`` (16,), checked ``spheres``)."""
        if not judge.limits_ok(self.robot.limit_violation(q).max(), self.joint_limit_tolerance):
            return False
        rot, origin, (base_polygon, base_free) = self._forward(q)
        if not base_free:
            return False
        nb = self._nb
        corner = self._lengths[nb:] * rot[nb:, 2, 0]
        lowest = origin[nb:, 2] + np.minimum(corner, 0.0) - self._half_w * np.abs(rot[nb:, 2, 1]) \
            - self._half_h * np.abs(rot[nb:, 2, 2])
        if not judge.ground_ok(lowest.min() - self.robot.ground_z, self._ground_tol):
            return False
        axis = rot[:, :, 0]
        points = np.empty((origin.shape[0] + 1, 3))  # (18, 3) chain points: tail, joints, head tip
        points[:-1] = origin
        points[-1] = origin[-1] + axis[-1] * self._lengths[-1]
        if not judge.ground_ok(points[nb + 2 :, 2].min() - self._clear_limit, 0.0):
            return False
        if spheres.shape[0] and not self._clear_of(points, spheres):
            return False
        centres = origin + axis * self._half[:, None]
        if not self._stable(points, self._mass @ centres, base_polygon):
            return False
        return not self._self_collides(rot, centres, origin, points)

    def valid_many(self, q: FloatArray, spheres: FloatArray | None = None) -> FloatArray:
        """(N,) bool, :meth:`is_valid` of each row of ``q`` (N, 16) rad, the same tests batched
        over the rows (a motion validator's states along an edge: 5-10x cheaper per state)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.robot.n_joints)
        out = np.isfinite(q).all(axis=1)
        out[out] = judge.limits_ok(self.robot.limit_violation(q[out]).max(axis=1), self.joint_limit_tolerance)
        rows = np.flatnonzero(out)
        if rows.size == 0:
            return out
        spheres = self.spheres if spheres is None else self._sphere_rows(spheres)
        if self._kernel is not None and self._codes.judged_here():
            codes = self._codes.state_codes(q[rows], compiled_kernels.plain(spheres), *self._kernel)
            out[rows] = codes == self._codes.VALID
            for i in rows[codes == self._codes.UNDECIDED]:
                out[i] = self._is_valid_steps(q[i], spheres)
            return out
        for start in range(0, rows.size, _BATCH):  # bounded temporaries (the sphere distances)
            chunk = rows[start : start + _BATCH]
            out[chunk] = self._valid_batch(q[chunk], spheres)
        return out

    def explain(self, q: JointVector) -> validity.ConfigurationValidity:
        """The full :func:`validity.check_configuration` of ``q`` with this instance's model
        (diagnostics for a refused state; obstacles and the margin are not part of it)."""
        return validity.check_configuration(self.robot, q, self._base, model=self.model)

    def _kernel_arguments(self) -> tuple:
        """The arrays and thresholds :func:`~snake_head_planner.judge.validity_kernel.state_code` takes after ``q`` and
        the spheres: the same numbers the numpy steps use, every non-adjacent pair staged."""
        from snake_head_planner.judge import validity_kernel as k

        robot = self.robot
        pairs = self.model.pairs
        pa, pb = pairs[:, 0], pairs[:, 1]
        reach2 = (self._half[pa] + self._half[pb] + 2.0 * self._rho) ** 2
        ball_reach2 = ((self._lengths[pa] + self._lengths[pb]) / 8.0 + 2.0 * self._rho) ** 2
        prm = np.empty(k.N_PARAMETERS)
        prm[k.P_JOINT_TOL] = self.joint_limit_tolerance
        prm[k.P_GROUND_TOL] = self._ground_tol
        prm[k.P_GROUND_Z] = robot.ground_z
        prm[k.P_CLEAR_LIMIT] = self._clear_limit
        prm[k.P_SPHERE_PAD] = robot.envelope_radius + self.obstacle_tolerance
        prm[k.P_OBSTACLE_NEED] = self.obstacle_clearance + _SLACK
        prm[k.P_COM_NEED] = self.com_margin + _SLACK
        prm[k.P_CONTACT_HEIGHT] = self._contact_height
        prm[k.P_RHO] = self._rho
        prm[k.P_SELF_TOL] = CONTACT_TOL - _SLACK
        prm[k.P_HALF_W], prm[k.P_HALF_H] = self._half_w, self._half_h
        prm[k.P_SLIVER] = primitives._SLIVER
        prm[k.P_PARALLEL] = primitives._PARALLEL_TOL
        c = compiled_kernels.plain
        return (c(self._base), c(robot.joint_axes), c(self._lengths), c(robot.lower_limits), c(robot.upper_limits),
                c(self._mass), c(self._half_extents), c(pa, np.int64), c(pb, np.int64), c(reach2), c(ball_reach2),
                int(self._nb), c(prm))

    # ---- batched steps (valid_many): the per-state steps below over (N, ...) arrays ------------

    def _valid_batch(self, q: FloatArray, spheres: FloatArray) -> FloatArray:
        """(N,) bool for rows ``q`` (N, 16) within the limits."""
        nb, n = self._nb, self._n
        groups = [self._base_part(row) for row in q]  # cached: one FK per distinct base
        rot = np.empty((q.shape[0], n, 3, 3))
        origin = np.empty((q.shape[0], n, 3))
        rot[:, :nb] = [g[0] for g in groups]
        origin[:, : nb + 1] = [g[1] for g in groups]
        ok = np.array([g[3] for g in groups], dtype=bool)
        turns = axis_rotations(self._upper_axes, q[:, nb - 1 :])  # (N, 9, 3, 3)
        r = rot[:, nb - 1]
        for i in range(nb, n):
            r = r @ turns[:, i - nb]
            rot[:, i] = r
        origin[:, nb + 1 :] = origin[:, nb : nb + 1] + np.cumsum(rot[:, nb:-1, :, 0] * self._lengths[nb:-1, None],
                                                                  axis=1)
        corner = self._lengths[nb:] * rot[:, nb:, 2, 0]
        lowest = origin[:, nb:, 2] + np.minimum(corner, 0.0) - self._half_w * np.abs(rot[:, nb:, 2, 1]) \
            - self._half_h * np.abs(rot[:, nb:, 2, 2])
        ok &= judge.ground_ok(lowest.min(axis=1) - self.robot.ground_z, self._ground_tol)
        axis = rot[:, :, :, 0]
        points = np.empty((q.shape[0], n + 1, 3))
        points[:, :-1] = origin
        points[:, -1] = origin[:, -1] + axis[:, -1] * self._lengths[-1]
        ok &= judge.ground_ok(points[:, nb + 2 :, 2].min(axis=1) - self._clear_limit, 0.0)
        if spheres.shape[0] and ok.any():
            ok[ok] = self._clear_of_many(points[ok], spheres)
        centres = origin + axis * self._half[:, None]
        com = np.einsum("l,nlc->nc", self._mass, centres)
        for i in np.flatnonzero(ok):  # the base polygon's margin first, the full hull rarely
            ok[i] = self._stable(points[i], com[i], groups[i][2])
        live = np.flatnonzero(ok)
        if live.size:
            ok[live[self._collide_many(rot[live], centres[live], origin[live], points[live])]] = False
        return ok

    def _clear_of_many(self, points: FloatArray, spheres: FloatArray) -> FloatArray:
        """(N,) :meth:`_clear_of` of chain points (N, 18, 3)."""
        start, seg = points[:, :-1], np.diff(points, axis=1)  # (N, 17, 3)
        rel = spheres[None, :, None, :3] - start[:, None]  # (N, M, 17, 3)
        t = np.clip(np.einsum("nmkc,nkc->nmk", rel, seg) / np.einsum("nkc,nkc->nk", seg, seg)[:, None], 0.0, 1.0)
        gap = rel - t[..., None] * seg[:, None]
        d = np.sqrt(np.einsum("nmkc,nmkc->nmk", gap, gap))
        ds = d - spheres[None, :, 3, None] - self.robot.envelope_radius - self.obstacle_tolerance
        return judge.obstacle_ok(ds.reshape(points.shape[0], -1).min(axis=1), self.obstacle_clearance + _SLACK)

    def _collide_many(self, rot: FloatArray, centres: FloatArray, origin: FloatArray, points: FloatArray) -> FloatArray:
        """(N,) bool :meth:`_self_collides` of N states ((N, 17, 3, 3) rotations, (N, 17, 3)
        centres and origins, (N, 18, 3) chain points): the same three stages over the
        (state, pair) entries that survive each."""
        n_states, n = centres.shape[0], self._n
        gap = centres[:, self._pa] - centres[:, self._pb]  # (N, P, 3)
        s, k = np.nonzero(np.einsum("npc,npc->np", gap, gap) < self._reach2)
        out = np.zeros(n_states, dtype=bool)
        if s.size == 0:
            return out
        a, b = self._pa[k], self._pb[k]
        axis = rot[:, :, :, 0]
        balls = origin[:, :, None, :] + axis[:, :, None, :] * self._quarters  # (N, 17, 4, 3)
        diff = balls[s, a][:, :, None, :] - balls[s, b][:, None, :, :]  # (K, 4, 4, 3)
        near = np.einsum("kijc,kijc->kij", diff, diff).reshape(s.size, -1).min(axis=1) < self._ball_reach2[k]
        s, a, b = s[near], a[near], b[near]
        if s.size == 0:
            return out
        d_axis = segment_distances(points[s, a], points[s, a + 1], points[s, b], points[s, b + 1])
        close = d_axis - 2.0 * self._rho < 0.0
        s, a, b = s[close], a[close], b[close]
        if s.size == 0:
            return out
        flat_rot, flat_centres = rot.reshape(-1, 3, 3), centres.reshape(-1, 3)
        half = np.broadcast_to(self._half_extents, (n_states, n, 3)).reshape(-1, 3)
        gaps = separating_gaps(flat_rot, flat_centres, half, s * n + a, s * n + b)
        out[s[~judge.self_free(gaps, CONTACT_TOL - _SLACK)]] = True
        return out

    # ---- steps -----------------------------------------------------------------------------

    @staticmethod
    def _sphere_rows(spheres: FloatArray | None) -> FloatArray:
        if spheres is None:
            return np.empty((0, 4))
        rows = np.asarray(spheres, dtype=float).reshape(-1, 4)
        if not np.all(np.isfinite(rows)) or np.any(rows[:, 3] <= 0.0):
            raise ValueError(f"spheres must be finite [x, y, z, radius > 0] rows, got {rows!r}")
        return rows

    def _base_part(self, q: JointVector) -> tuple:
        """Cached per joints 1..nb-1: link rotations (nb, 3, 3), origins (nb + 1, 3), the base
        joints' polygon entry, and whether the base links' own non-adjacent pairs are free."""
        nb = self._nb
        key = q[: nb - 1].tobytes()
        hit = self._base_cache.get(key)
        if hit is not None:
            return hit
        robot = self.robot
        rot = np.empty((nb, 3, 3))
        rot[0] = self._base[:3, :3]
        turns = axis_rotations(robot.joint_axes[: nb - 1], q[: nb - 1])
        for i in range(1, nb):
            rot[i] = rot[i - 1] @ turns[i - 1]
        steps = rot[:, :, 0] * self._lengths[:nb, None]
        origin = np.vstack((self._base[:3, 3], self._base[:3, 3] + np.cumsum(steps, axis=0)))
        rot.setflags(write=False)
        polygon = _polygon_entry(stability.support_polygon(robot, _pad_points(origin, robot)))
        a, b = self._base_pairs[:, 0], self._base_pairs[:, 1]
        centres = origin[:nb] + rot[:, :, 0] * self._half[:nb, None]
        base_free = bool(np.all(judge.self_free(separating_gaps(rot, centres, self._half_extents, a, b),
                                                CONTACT_TOL - _SLACK)))
        if len(self._base_cache) >= _CACHE_SIZE:
            self._base_cache.clear()
        hit = (rot, origin, polygon, base_free)
        self._base_cache[key] = hit
        return hit

    def _forward(self, q: JointVector) -> tuple[FloatArray, FloatArray, tuple]:
        """(17, 3, 3) link rotations, (17, 3) link origins (world), and the base's (polygon
        entry, whether its own link pairs are free)."""
        nb, n = self._nb, self._n
        base_rot, base_origin, polygon, base_free = self._base_part(q)
        turns = axis_rotations(self._upper_axes, q[nb - 1 :])
        rot = np.empty((n, 3, 3))
        rot[:nb] = base_rot
        r = base_rot[-1]
        for i in range(nb, n):
            r = r @ turns[i - nb]
            rot[i] = r
        origin = np.empty((n, 3))
        origin[: nb + 1] = base_origin
        origin[nb + 1 :] = base_origin[-1] + np.cumsum(rot[nb:-1, :, 0] * self._lengths[nb:-1, None], axis=0)
        return rot, origin, (polygon, base_free)

    def _clear_of(self, points: FloatArray, spheres: FloatArray) -> bool:
        """d_min of Algorithm 1 (link segments (17,) against spheres (M,)) >= the clearance."""
        start, seg = points[:-1], np.diff(points, axis=0)  # (17, 3)
        rel = spheres[:, None, :3] - start  # (M, 17, 3)
        t = np.clip(np.einsum("mkc,kc->mk", rel, seg) / np.einsum("kc,kc->k", seg, seg), 0.0, 1.0)
        gap = rel - t[..., None] * seg
        d = np.sqrt(np.einsum("mkc,mkc->mk", gap, gap))
        ds = d - spheres[:, 3, None] - self.robot.envelope_radius - self.obstacle_tolerance
        return bool(judge.obstacle_ok(ds.min(), self.obstacle_clearance + _SLACK))

    def _stable(self, points: FloatArray, com: FloatArray, base_polygon: tuple) -> bool:
        """CoM ground projection more than ``com_margin`` inside the support polygon."""
        need = self.com_margin + _SLACK
        xy = com[:2]
        if judge.support_ok(_inner_margin(base_polygon, xy), need):
            return True  # the full polygon contains the base one
        nb = self._nb
        on_ground = np.flatnonzero(points[nb + 1 :, 2] <= self._contact_height)
        if on_ground.size == 0:
            entry = base_polygon
        else:
            ground = np.vstack((points[: nb + 1, :2], points[nb + 1 + on_ground, :2]))
            key = ground.tobytes()
            entry = self._polygon_cache.get(key)
            if entry is None:
                hull = hull_ccw(ground)
                if hull is None:  # (nearly) collinear: the stability module's own degenerate hull
                    hull = stability.support_polygon(self.robot, _pad_points(ground, self.robot))
                entry = _polygon_entry(hull)
                if len(self._polygon_cache) >= _CACHE_SIZE:
                    self._polygon_cache.clear()
                self._polygon_cache[key] = entry
        margin = _inner_margin(entry, xy)
        if margin <= 0.0:  # outside or on the boundary: the true margin is <= 0
            if need > 0.0:
                return False
            margin = float(stability.signed_margin(np.asarray(entry[0], dtype=float).reshape(-1, 2), xy))
        return bool(judge.support_ok(margin, need))

    def _self_collides(self, rot: FloatArray, centres: FloatArray, origin: FloatArray, points: FloatArray) -> bool:
        """Whether two non-adjacent link boxes overlap by more than ``tolerances.CONTACT_TOL``."""
        a, b = self._pa, self._pb
        axis = rot[:, :, 0]
        gap = centres[a] - centres[b]
        near = np.flatnonzero(np.einsum("kc,kc->k", gap, gap) < self._reach2)
        if near.size == 0:
            return False
        a, b = a[near], b[near]
        # each quarter of a link's capsule lies in a ball of radius l/8 + rho about its middle
        balls = origin[:, None, :] + axis[:, None, :] * self._quarters  # (17, 4, 3)
        diff = balls[a][:, :, None, :] - balls[b][:, None, :, :]  # (K, 4, 4, 3)
        near = np.einsum("kijc,kijc->kij", diff, diff).reshape(a.shape[0], -1).min(axis=1) < self._ball_reach2[near]
        if not near.any():
            return False
        a, b = a[near], b[near]
        d_axis = segment_distances(points[a], points[a + 1], points[b], points[b + 1])
        close = d_axis - 2.0 * self._rho < 0.0  # a capsule gap >= 0 means no box overlap
        if not close.any():
            return False
        a, b = a[close], b[close]
        gaps = separating_gaps(rot, centres, self._half_extents, a, b)
        return not bool(np.all(judge.self_free(gaps, CONTACT_TOL - _SLACK)))


def _warm_validity_kernel() -> None:
    """Compile (or load from the cache) the state kernel: the rest pose of the default robot,
    one sphere, one state and a batch of two."""
    from snake_head_planner.judge import validity_kernel
    from snake_head_planner.model.robot import load_robot

    check = FastValidity(load_robot(), compiled=False)
    args = check._kernel_arguments()
    sphere = np.array([[1.0, 1.0, 1.0, 0.1]])
    q = np.zeros(check.robot.n_joints)
    validity_kernel.state_code(q, sphere, *args)
    validity_kernel.state_codes(np.zeros((2, q.size)), sphere, *args)


def _pad_points(ground: FloatArray, robot: Robot) -> FloatArray:
    """(18, 3) chain points whose ground contacts (``stability.ground_contact_mask``) are
    exactly ``ground`` (K, 2 or 3): the base points first, the others at z = 0, the rest of
    the chain high above the ground."""
    pts = np.full((robot.n_links + 1, 3), 1.0)  # m: far above CONTACT_HEIGHT
    k = ground.shape[0]
    pts[:k, :2] = ground[:, :2]
    pts[:k, 2] = 0.0
    return pts


def _polygon_entry(polygon) -> tuple:
    """(polygon (K, 2) array or list of (x, y), edge lines [(n_x, n_y, offset), ...] with inward
    unit normals, or None for a degenerate polygon) of a CCW polygon."""
    pts = polygon if isinstance(polygon, list) else np.asarray(polygon, dtype=float).tolist()
    if len(pts) < 3:
        return polygon, None
    lines = []
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]):
        ex, ey = x1 - x0, y1 - y0
        norm = math.hypot(ex, ey)
        nx, ny = -ey / norm, ex / norm
        lines.append((nx, ny, nx * x0 + ny * y0))
    return polygon, lines


def _inner_margin(entry: tuple, xy: FloatArray) -> float:
    """Distance of ``xy`` (2,) to the nearest edge line of the polygon: its distance to the
    boundary when it is inside (> 0), <= 0 otherwise (-inf for a degenerate polygon)."""
    lines = entry[1]
    if lines is None:
        return -math.inf
    x, y = float(xy[0]), float(xy[1])
    return min(nx * x + ny * y - off for nx, ny, off in lines)
