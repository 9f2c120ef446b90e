"""Static and dynamic stability of the snake: support polygon, centre of mass, ZMP.

Section 2.4 of the paper. The support polygon is the convex hull of the base part's joint
ground points (Eq. 25), the centre of mass the mass-weighted mean of the link centres (Eq. 26);
the zero-moment point (Eqs. 29-42) is computed in :mod:`~snake_head_planner.judge.zmp`.

All positions are in the world frame (z up, base centre line in z = 0), metres; times in
seconds; rotations are link-to-world 3x3 matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge import kernel as judge
from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.compiled import plain
from snake_head_planner.model.kinematics import chain_points_from_frames, link_centres, link_frames
from snake_head_planner.model.primitives import HULL_TURN_TOL, certified_hull_edges, hull_indices
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import CONTACT_HEIGHT, CONTACT_HOLD
from snake_head_planner.model.types import FloatArray

_COLLINEAR_TOL = 1e-9  # relative thickness of the support points below which they form a segment
_POINT_TOL = 1e-12  # m, support points closer than this span a single point
# m^2, twice the area below which the compiled margins leave the orientation check to numpy's
# sum (the kernel sums the edges in another order: a sign near 0 could differ)
_AREA_SIGN_TOL = 1e-12


# ---- support polygon, centre of mass, margins ---------------------------------------------


def _hull_ccw(points: FloatArray) -> FloatArray:
    """(K, 2) convex hull of (N, 2) points, counter-clockwise; a segment or point if degenerate."""
    centred = points - points.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    if points.shape[0] >= 3 and sv.shape[0] == 2 and sv[1] > _COLLINEAR_TOL * sv[0]:
        # the spread test gives a nearly straight chain (all base joints on one line, to
        # rounding) its segment rather than a sliver of a polygon
        hull = hull_indices(points)
        if len(hull) >= 3:
            return points[hull].copy()
    direction = vt[0]
    along = centred @ direction
    lo, hi = int(np.argmin(along)), int(np.argmax(along))
    if along[hi] - along[lo] <= _POINT_TOL:
        return points[[lo]].copy()
    return points[[lo, hi]].copy()


def _chain_points(robot: Robot, frames_or_points: FloatArray) -> FloatArray:
    arr = np.asarray(frames_or_points, dtype=float)
    n = robot.n_links
    if arr.ndim >= 3 and arr.shape[-3:] == (n, 4, 4):
        return chain_points_from_frames(robot, arr)
    if arr.ndim >= 2 and arr.shape[-2:] == (n + 1, 3):
        return arr
    raise ValueError(f"expected link frames (..., {n}, 4, 4) or chain points (..., {n + 1}, 3), got shape {arr.shape}")


def support_points(robot: Robot, frames_or_points: FloatArray) -> FloatArray:
    """(..., n_base_links + 1, 2) ground points of the tail and base joints (Eq. 25's p_i).

    Args:
        frames_or_points: (..., 17, 4, 4) link frames or (..., 18, 3) chain points (tail,
            joints 1..16, head tip), world frame, metres.
    """
    return _chain_points(robot, frames_or_points)[..., : robot.n_base_links + 1, :2]


def ground_contact_mask(robot: Robot, frames_or_points: FloatArray, height: FloatArray | float = CONTACT_HEIGHT
                        ) -> FloatArray:
    """(..., 18) bool: the chain points that rest on the ground — the tail and base joints
    (Eq. 25) always, and any upper joint or the head tip within ``height`` (m, default
    CONTACT_HEIGHT; an (18,) array gives each point its own, see :func:`held_contact_heights`)
    of the base plane z = 0 (an upper part still lying on the ground, as at rest, supports the
    robot)."""
    pts = _chain_points(robot, frames_or_points)
    mask = pts[..., 2] <= np.asarray(height, dtype=float)
    mask[..., : robot.n_base_links + 1] = True
    return mask


def support_polygon(robot: Robot, frames_or_points: FloatArray,
                    contact_height: FloatArray | float = CONTACT_HEIGHT) -> FloatArray:
    """Support polygon: (K, 2) convex hull, CCW, of the chain points resting on the ground.

    For a raised upper part these are the tail point and joints 1..n_base_links, Eq. (25);
    upper joints still lying on the ground (:func:`ground_contact_mask`) widen it, so the rest
    configuration is stable. A base whose points are collinear gives its end points (K = 2).

    Args:
        frames_or_points: (17, 4, 4) link frames or (18, 3) chain points, world frame, metres.
        contact_height: as for :func:`ground_contact_mask`.

    Returns:
        (K, 2) hull vertices, metres, counter-clockwise seen from +z.
    """
    pts = _chain_points(robot, frames_or_points)
    if pts.ndim != 2:
        raise ValueError(f"support_polygon takes one configuration, got batch shape {pts.shape[:-2]}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"support points must be finite, got {pts!r}")
    return _hull_ccw(pts[ground_contact_mask(robot, pts, contact_height), :2])


def centre_of_mass(robot: Robot, frames: FloatArray) -> FloatArray:
    """Centre of mass of Eq. (26): (..., 3) link centres weighted by link masses, metres.

    Args:
        frames: (..., 17, 4, 4) link frames, world frame.
    """
    centres = link_centres(robot, np.asarray(frames, dtype=float))  # (..., 17, 3)
    m = robot.link_masses
    return np.einsum("...jk,j->...k", centres, m) / m.sum()


def signed_margin(polygon: FloatArray, points: FloatArray, compiled: bool = False) -> FloatArray:
    """Signed distance (...) of ground points to the boundary of a convex polygon, metres.

    Positive inside, negative outside, zero on the boundary. A degenerate polygon (a segment
    or a point, K <= 2) has no inside: the result is minus the distance to it.

    Args:
        polygon: (K, 2) convex polygon vertices, counter-clockwise (as from
            :func:`support_polygon`).
        points: (..., 2) ground points, metres.
        compiled: run :mod:`~snake_head_planner.judge.margin_kernel` where numba builds it
            (the same answers to rounding; the sim's windows), this numpy code otherwise.

    Raises:
        ValueError: for an empty or clockwise polygon, or points not of shape (..., 2).
    """
    poly = np.asarray(polygon, dtype=float)
    pts = np.asarray(points, dtype=float)
    if compiled and poly.ndim == 2 and poly.shape[1] == 2 and poly.shape[0] > 0 and pts.shape[-1:] == (2,):
        kernel = _margin_kernel()
        if kernel is not None:
            flat = plain(pts.reshape(-1, 2))
            margins, area2 = kernel.signed_margins(plain(poly), flat)
            if area2 >= _AREA_SIGN_TOL or poly.shape[0] < 3:  # a clockwise (or nearly flat) one: below
                return margins.reshape(pts.shape[:-1]) if pts.ndim > 1 else margins[0]
    if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] == 0:
        raise ValueError(f"polygon must be (K, 2) with K >= 1, got shape {poly.shape}")
    if pts.shape[-1:] != (2,):
        raise ValueError(f"points must be (..., 2), got shape {pts.shape}")
    if poly.shape[0] == 1:
        return -np.linalg.norm(pts - poly[0], axis=-1)
    a = poly
    b = np.roll(poly, -1, axis=0)
    edge = b - a  # (K, 2)
    if poly.shape[0] >= 3:
        area2 = float(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))
        if area2 < 0.0:
            raise ValueError(f"polygon must be counter-clockwise, got signed area {0.5 * area2:.6g} m^2")
    rel = pts[..., None, :] - a  # (..., K, 2)
    edge_len2 = np.einsum("kd,kd->k", edge, edge)
    safe_len2 = np.where(edge_len2 > 0.0, edge_len2, 1.0)
    u = np.clip(np.einsum("...kd,kd->...k", rel, edge) / safe_len2, 0.0, 1.0)
    dist = np.linalg.norm(rel - u[..., None] * edge, axis=-1).min(axis=-1)
    if poly.shape[0] < 3:
        return -dist
    cross = edge[:, 0] * rel[..., 1] - edge[:, 1] * rel[..., 0]  # (..., K), >= 0 left of edge
    inside = np.all(cross > 0.0, axis=-1)
    return np.where(inside, dist, -dist)


def _margin_kernel():
    """:mod:`~snake_head_planner.judge.margin_kernel` where it can run here, else None."""
    return compiled_kernels.kernel_module("polygon margins", "snake_head_planner.judge.margin_kernel",
                                          warm_margin_kernel)


def margin_kernel_ready() -> bool:
    """Whether :func:`signed_margin` can run compiled here (compiling or loading the kernel now)."""
    return _margin_kernel() is not None


def warm_margin_kernel() -> None:
    """Compile or load the margins' kernel now (``compile_kernels``, a simulation's start-up)."""
    from snake_head_planner.judge import margin_kernel

    margin_kernel.signed_margins(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.zeros((1, 2)))


@dataclass(frozen=True)
class StaticStability:
    """Support polygon test of one configuration (Eqs. 25-26).

    Attributes:
        com: (3,) centre of mass, world frame, m.
        com_xy: (2,) its ground projection, m.
        polygon: (K, 2) support polygon, CCW, m.
        margin: signed distance of ``com_xy`` to the polygon boundary, m (> 0 inside).
        stable: ``margin > 0`` (strictly inside the support polygon).
    """

    com: FloatArray
    com_xy: FloatArray
    polygon: FloatArray
    margin: float
    stable: bool


def static_stability_from_frames(robot: Robot, frames: FloatArray) -> StaticStability:
    """:class:`StaticStability` of one configuration given its (17, 4, 4) link frames."""
    frames = np.asarray(frames, dtype=float)
    if frames.shape != (robot.n_links, 4, 4):
        raise ValueError(f"expected link frames ({robot.n_links}, 4, 4), got shape {frames.shape}")
    com = centre_of_mass(robot, frames)
    polygon = support_polygon(robot, frames)
    margin = float(signed_margin(polygon, com[:2]))
    return StaticStability(com=com, com_xy=com[:2].copy(), polygon=polygon, margin=margin,
                           stable=bool(judge.support_ok(margin)))


def static_stability(robot: Robot, q: FloatArray, base_frame: FloatArray | None = None) -> StaticStability:
    """:class:`StaticStability` of joint angles ``q`` (16,) rad; ``base_frame`` (4, 4) or default."""
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.n_joints,):
        raise ValueError(f"expected {robot.n_joints} joint angles, got shape {q.shape}")
    return static_stability_from_frames(robot, link_frames(robot, q, base_frame))


def held_contact_heights(robot: Robot, start_frames_or_points: FloatArray) -> FloatArray:
    """(18,) m: per chain point, the height below which it rests on the ground along a motion
    from a *measured* start (the contact model's hysteresis, tolerances.CONTACT_HOLD): a point
    measured within CONTACT_HOLD of the base plane keeps its support until it rises
    CONTACT_HEIGHT above its measured height; the others use CONTACT_HEIGHT."""
    z = _chain_points(robot, start_frames_or_points)[..., 2]
    return np.where(z <= CONTACT_HOLD, np.maximum(z, 0.0) + CONTACT_HEIGHT, CONTACT_HEIGHT)


def support_margins(robot: Robot, frames: FloatArray, ground_points: FloatArray,
                    contact_height: FloatArray | float = CONTACT_HEIGHT) -> FloatArray:
    """Signed margins (...), m (> 0 inside), of ground points (..., 2) to the support polygon
    (:func:`support_polygon`) of each configuration's link frames (..., 17, 4, 4): the values
    of ``signed_margin(support_polygon(...), ...)`` configuration by configuration, bit for bit
    (tested), with the hulls found in batches (:func:`support_margins_many`).
    ``contact_height``: as for :func:`ground_contact_mask`."""
    frames = np.asarray(frames, dtype=float)
    batch = frames.shape[:-3]
    flat = frames.reshape((-1,) + frames.shape[-3:])
    xy = np.asarray(ground_points, dtype=float).reshape(-1, 1, 2)
    return support_margins_many(robot, flat, xy, contact_height).reshape(batch)


_HULL_TOL = 1e-9  # m: hull edges clearing every other support point by this much are certain
_HULL_BLOCK = 256  # configurations per block of the batched hulls: (256, P, P, P) temporaries


_THIN = 1e-7  # the compiled margins' certainty: singular values 100x farther from collinear than _COLLINEAR_TOL


def support_margins_many(robot: Robot, frames_or_points: FloatArray, xy: FloatArray,
                         contact_height: FloatArray | float = CONTACT_HEIGHT, *, compiled: bool = True) -> FloatArray:
    """(N, Q) signed margins, m, of Q ground points per configuration, xy (N, Q, 2), to each
    configuration's own support polygon (link frames (N, 17, 4, 4) or chain points (N, 18, 3)), as :func:`signed_margin`
    of :func:`support_polygon` computes them, without one hull and one call per configuration.

    Configuration by configuration in :mod:`~snake_head_planner.judge.support_kernel` where
    numba builds it (the same hull vertices and arithmetic); ``compiled=False`` runs this
    function's numpy path, its reference. Either way a configuration whose hull is not
    certain (near-collinear points, non-finite values) is asked of :func:`support_polygon`.

    The numpy path: the hulls of configurations with the same number of ground points are found at once
    (``primitives.certified_hull_edges``); where one is not certain (a near-collinear
    vertex, a point on the boundary) :func:`support_polygon` is asked. The distances
    to the edges follow ``signed_margin``'s arithmetic, edge by edge, as one array expression.
    Configurations sharing their base points bit for bit (a motion that holds the base, a
    study's raised curves) use the corners of that base's own hull only: its other points
    (collinear joints of straight stretches) are no vertices of any larger hull either.
    """
    pts = _chain_points(robot, frames_or_points)  # (N, 18, 3)
    n = pts.shape[0]
    xy = np.asarray(xy, dtype=float)
    kernel = _support_kernel() if compiled else None
    if kernel is not None:
        height = np.broadcast_to(np.asarray(contact_height, dtype=float), pts.shape[:2])
        out, certain = kernel.support_margins(plain(pts), plain(xy), plain(height), robot.n_base_links,
                                              HULL_TURN_TOL, _THIN)
        for i in np.flatnonzero(~certain):
            out[i] = signed_margin(support_polygon(robot, pts[i], height[i]), xy[i])
        return out
    mask = ground_contact_mask(robot, pts, contact_height)
    nb = robot.n_base_links
    if n and np.all(pts[:, : nb + 1, :2] == pts[:1, : nb + 1, :2]):
        corners = hull_indices(pts[0, : nb + 1, :2])
        if len(corners) < 3:  # a straight base: no reduction (its hulls are left to support_polygon)
            corners = np.arange(nb + 1)
        mask[:, : nb + 1] = False
        mask[:, corners] = True
    count = mask.sum(axis=1)
    order = np.argsort(~mask, axis=1, kind="stable")  # each configuration's ground points first
    ground = np.take_along_axis(pts[..., :2], order[..., None], axis=1)
    out = np.empty(xy.shape[:2])
    uncertain = []
    for k in np.unique(count):
        rows_k = np.flatnonzero(count == k)
        for lo in range(0, rows_k.size, _HULL_BLOCK):
            rows = rows_k[lo : lo + _HULL_BLOCK]
            p = ground[rows, :k]
            edges, certain = certified_hull_edges(p, np.ones(p.shape[:2], bool), _HULL_TOL)
            uncertain.append(rows[~certain])
            rows, p, edges, c = rows[certain], p[certain], edges[certain], xy[rows[certain]]
            if rows.size == 0:
                continue
            edge = (p[:, None, :, :] - p[:, :, None, :])[:, None]  # [m, 1, i, j] = p_j - p_i: edge i -> j
            rel = (c[:, :, None, :] - p[:, None])[:, :, :, None, :]  # [m, q, i, 1] = point - p_i
            edge_len2 = edge[..., 0] * edge[..., 0] + edge[..., 1] * edge[..., 1]
            safe_len2 = np.where(edge_len2 > 0.0, edge_len2, 1.0)
            u = np.clip((rel[..., 0] * edge[..., 0] + rel[..., 1] * edge[..., 1]) / safe_len2, 0.0, 1.0)
            gap = rel - u[..., None] * edge
            on = edges[:, None]
            dist = np.where(on, np.sqrt(gap[..., 0] * gap[..., 0] + gap[..., 1] * gap[..., 1]), np.inf)
            dist = dist.reshape(rows.size, c.shape[1], -1).min(axis=2)
            cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
            inside = np.all(((cross > 0.0) | ~on).reshape(rows.size, c.shape[1], -1), axis=2)
            out[rows] = np.where(inside, dist, -dist)
    for i in np.concatenate(uncertain) if uncertain else ():
        out[i] = signed_margin(support_polygon(robot, pts[i], contact_height), xy[i])
    return out


def _support_kernel():
    """:mod:`~snake_head_planner.judge.support_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("support margins", "snake_head_planner.judge.support_kernel",
                                          warm_support_kernel)


def warm_support_kernel() -> None:
    """Compile or load the support margins' kernel now (``compile_kernels``)."""
    from snake_head_planner.judge import support_kernel

    pts = np.zeros((1, 4, 3))
    pts[0, :, :2] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    support_kernel.support_margins(pts, np.full((1, 1, 2), 0.5), np.zeros((1, 4)), 3, HULL_TURN_TOL, _THIN)


def static_margins_from_frames(robot: Robot, frames: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Batched static stability: CoM (..., 3) and its signed margin (...), m, for link frames
    (..., 17, 4, 4) (:func:`support_margins` of the CoM's ground projection)."""
    frames = np.asarray(frames, dtype=float)
    com = centre_of_mass(robot, frames)
    return com, support_margins(robot, frames, com[..., :2])


def static_margins(
    robot: Robot, q: FloatArray, base_frame: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Batched static stability: CoM (..., 3) and its signed margin (...), m, for q (..., 16) rad."""
    return static_margins_from_frames(robot, link_frames(robot, np.asarray(q, dtype=float), base_frame))


# ---- ZMP (Eqs. 29-42) -------------------------------------------------------------------
