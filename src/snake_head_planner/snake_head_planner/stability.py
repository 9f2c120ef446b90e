"""Static and dynamic stability of the snake: support polygon, centre of mass, ZMP.

Section 2.4 of the paper. The support polygon is the convex hull of the base part's joint
ground points (Eq. 25), the centre of mass the mass-weighted mean of the link centres (Eq. 26),
and the zero-moment point follows from the rates of the robot's linear and angular momentum
(Eqs. 29-42), here with finite-difference derivatives of sampled link states so that the same
code serves a planned joint trajectory and a simulation that only reports link poses.

All positions are in the world frame (z up, base centre line in z = 0), metres; times in
seconds; rotations are link-to-world 3x3 matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import chain_points_from_frames, link_centres, link_frames
from .robot import Robot
from .types import FloatArray

GRAVITY = 9.81  # m/s^2, the paper's g in Eqs. (38)-(42)
# m: a chain point (on the link centre line) this close to the base plane z = 0 rests on the
# ground; a link lying flat has its centre line exactly there, a raised one leaves it at once
CONTACT_HEIGHT = 1e-3

_COLLINEAR_TOL = 1e-9  # relative thickness of the support points below which they form a segment
_POINT_TOL = 1e-12  # m, support points closer than this span a single point
_TIME_STEP_TOL = 1e-12  # s, the smallest sample spacing the finite differences accept
_DENOMINATOR_TOL = 1e-9  # N, |Mg + dP_z/dt| below which the ZMP is undefined (free fall)


# ---- support polygon, centre of mass, margins ---------------------------------------------


def _hull_ccw(points: FloatArray) -> FloatArray:
    """(K, 2) convex hull of (N, 2) points, counter-clockwise; a segment or point if degenerate."""
    centred = points - points.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    if points.shape[0] >= 3 and sv.shape[0] == 2 and sv[1] > _COLLINEAR_TOL * sv[0]:
        # Qhull rejects collinear input; the spread test above lets the straight chain (all
        # base joints on one line) give its segment instead of an exception.
        from scipy.spatial import ConvexHull, QhullError  # lazy: scipy costs start-up time

        try:
            hull = ConvexHull(points)
        except QhullError:
            pass  # nearly collinear beyond Qhull's precision: fall through to the segment
        else:
            return points[hull.vertices].copy()  # 2-D hulls come out counter-clockwise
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


def ground_contact_mask(robot: Robot, frames_or_points: FloatArray) -> FloatArray:
    """(..., 18) bool: the chain points that rest on the ground — the tail and base joints
    (Eq. 25) always, and any upper joint or the head tip within CONTACT_HEIGHT of the base
    plane z = 0 (an upper part still lying on the ground, as at rest, supports the robot)."""
    pts = _chain_points(robot, frames_or_points)
    mask = pts[..., 2] <= CONTACT_HEIGHT
    mask[..., : robot.n_base_links + 1] = True
    return mask


def support_polygon(robot: Robot, frames_or_points: FloatArray) -> FloatArray:
    """Support polygon: (K, 2) convex hull, CCW, of the chain points resting on the ground.

    For a raised upper part these are the tail point and joints 1..n_base_links, Eq. (25);
    upper joints still lying on the ground (:func:`ground_contact_mask`) widen it, so the rest
    configuration is stable. A base whose points are collinear gives its end points (K = 2).

    Args:
        frames_or_points: (17, 4, 4) link frames or (18, 3) chain points, world frame, metres.

    Returns:
        (K, 2) hull vertices, metres, counter-clockwise seen from +z.
    """
    pts = _chain_points(robot, frames_or_points)
    if pts.ndim != 2:
        raise ValueError(f"support_polygon takes one configuration, got batch shape {pts.shape[:-2]}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"support points must be finite, got {pts!r}")
    return _hull_ccw(pts[ground_contact_mask(robot, pts), :2])


def centre_of_mass(robot: Robot, frames: FloatArray) -> FloatArray:
    """Centre of mass of Eq. (26): (..., 3) link centres weighted by link masses, metres.

    Args:
        frames: (..., 17, 4, 4) link frames, world frame.
    """
    centres = link_centres(robot, np.asarray(frames, dtype=float))  # (..., 17, 3)
    m = robot.link_masses
    return np.einsum("...jk,j->...k", centres, m) / m.sum()


def signed_margin(polygon: FloatArray, points: FloatArray) -> FloatArray:
    """Signed distance (...) of ground points to the boundary of a convex polygon, metres.

    Positive inside, negative outside, zero on the boundary. A degenerate polygon (a segment
    or a point, K <= 2) has no inside: the result is minus the distance to it.

    Args:
        polygon: (K, 2) convex polygon vertices, counter-clockwise (as from
            :func:`support_polygon`).
        points: (..., 2) ground points, metres.

    Raises:
        ValueError: for an empty or clockwise polygon, or points not of shape (..., 2).
    """
    poly = np.asarray(polygon, dtype=float)
    pts = np.asarray(points, dtype=float)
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
    return StaticStability(com=com, com_xy=com[:2].copy(), polygon=polygon, margin=margin, stable=margin > 0.0)


def static_stability(robot: Robot, q: FloatArray, base_frame: FloatArray | None = None) -> StaticStability:
    """:class:`StaticStability` of joint angles ``q`` (16,) rad; ``base_frame`` (4, 4) or default."""
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.n_joints,):
        raise ValueError(f"expected {robot.n_joints} joint angles, got shape {q.shape}")
    return static_stability_from_frames(robot, link_frames(robot, q, base_frame))


def support_margins(
    robot: Robot, frames: FloatArray, ground_points: FloatArray, key_grid: float = 1e-12
) -> FloatArray:
    """Signed margins (...), m (> 0 inside), of ground points (..., 2) to the support polygon
    (:func:`support_polygon`) of each configuration's link frames (..., 17, 4, 4).

    One convex hull per distinct set of ground points: configurations whose ground points
    agree on a ``key_grid`` (m) grid share a hull. The default only absorbs float noise in the
    FK (the workspace study shares one base over its raised configurations: a handful of
    hulls for any batch size); a coarser grid trades exactness for fewer hulls.
    """
    pts = chain_points_from_frames(robot, np.asarray(frames, dtype=float))
    batch = pts.shape[:-2]
    flat_pts = pts.reshape((-1,) + pts.shape[-2:])
    flat_mask = ground_contact_mask(robot, flat_pts)
    flat_xy = np.asarray(ground_points, dtype=float).reshape(-1, 2)
    margins = np.empty(flat_pts.shape[0])
    # points off the ground are zeroed so they do not split groups
    grid = np.round(flat_pts[..., :2] * flat_mask[..., None] / key_grid).reshape(flat_pts.shape[0], -1)
    _, first, inverse = np.unique(np.concatenate((flat_mask, grid), axis=1), axis=0,
                                  return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    for group, idx in enumerate(first):
        members = inverse == group
        margins[members] = signed_margin(_hull_ccw(flat_pts[idx][flat_mask[idx], :2]), flat_xy[members])
    return margins.reshape(batch)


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


def _check_times(times: FloatArray, n: int) -> FloatArray:
    t = np.asarray(times, dtype=float)
    if t.shape != (n,):
        raise ValueError(f"times must have shape ({n},), got {t.shape}")
    if n < 2:
        raise ValueError(f"finite differences need at least 2 samples, got {n}")
    dt = np.diff(t)
    if not np.all(dt > _TIME_STEP_TOL):
        bad = int(np.argmin(dt))
        raise ValueError(f"times must increase strictly; t[{bad}] = {t[bad]!r}, t[{bad + 1}] = {t[bad + 1]!r}")
    return t


def _time_derivative(values: FloatArray, times: FloatArray) -> FloatArray:
    """d/dt along axis 0: second-order central differences inside (non-uniform spacing), one-sided
    at the ends (second order when there are 3 or more samples)."""
    return np.gradient(values, times, axis=0, edge_order=2 if times.shape[0] >= 3 else 1)


_VEE_PLUS = np.array([7, 2, 3])  # flat indices of (2,1), (0,2), (1,0) in a 3x3 matrix
_VEE_MINUS = np.array([5, 6, 1])  # flat indices of (1,2), (2,0), (0,1)


def _vee_of_skew(a: FloatArray) -> FloatArray:
    """(..., 3) vector of the skew-symmetric part of (..., 3, 3) matrices."""
    flat = a.reshape(a.shape[:-2] + (9,))
    return 0.5 * (flat[..., _VEE_PLUS] - flat[..., _VEE_MINUS])


def _body_rates(rotations: FloatArray, rotation_rates: FloatArray) -> FloatArray:
    """(..., 3) body-frame angular velocity vee(skew(R^T dR/dt)), rad/s.

    Equal to R^T vee(skew(dR/dt R^T)) for orthonormal R; the skew part drops the symmetric
    error of a finite-difference dR/dt. Kept in the body frame because the spin term of Eq. (32)
    then needs no R^T product.
    """
    return _vee_of_skew(np.swapaxes(rotations, -1, -2) @ rotation_rates)


def angular_velocities(rotations: FloatArray, times: FloatArray) -> FloatArray:
    """(T, N, 3) world angular velocities, rad/s, from (T, N, 3, 3) rotations sampled at ``times``.

    omega = vee(skew(dR/dt R^T)) with dR/dt by the finite differences of
    :func:`zmp_from_link_states`.
    """
    rot = np.asarray(rotations, dtype=float)
    t = _check_times(times, rot.shape[0])
    return _vee_of_skew(_time_derivative(rot, t) @ np.swapaxes(rot, -1, -2))


def _momenta_body(
    masses: FloatArray,
    inertias: FloatArray,
    com_positions: FloatArray,
    rotations: FloatArray,
    com_velocities: FloatArray,
    omegas_body: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """P (..., 3) and L (..., 3) of Eqs. (30)-(33) from body-frame angular velocities."""
    weighted = masses[:, None] * com_velocities  # Eq. (30), per link
    # sum_j c_j x m_j dc_j/dt = -2 vee(skew(A)) with A = sum_j c_j (m_j dc_j)^T: one
    # (3 x N) @ (N x 3) product instead of N cross products.
    orbital = -2.0 * _vee_of_skew(np.swapaxes(com_positions, -1, -2) @ weighted)
    # R I R^T omega = R (I omega_body), summed over the links.
    spin = np.einsum("...jab,...jb->...a", rotations, (inertias @ omegas_body[..., None])[..., 0])
    return weighted.sum(axis=-2), orbital + spin  # Eqs. (31), (33)


def momenta(
    masses: FloatArray,
    inertias: FloatArray,
    com_positions: FloatArray,
    rotations: FloatArray,
    com_velocities: FloatArray,
    omegas: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Linear and angular momentum of the robot, Eqs. (30)-(33).

    For callers that have link velocities already (e.g. a simulator's link states).

    Args:
        masses: (N,) kg.
        inertias: (N, 3, 3) inertia of each link about its centre of mass, link frame, kg m^2.
        com_positions: (..., N, 3) link centres of mass, world, m.
        rotations: (..., N, 3, 3) link-to-world rotations.
        com_velocities: (..., N, 3) m/s, world.
        omegas: (..., N, 3) world angular velocities, rad/s.

    Returns:
        P (..., 3) kg m/s and L (..., 3) kg m^2/s about the world origin.
    """
    rot = np.asarray(rotations, dtype=float)
    omega_body = (np.swapaxes(rot, -1, -2) @ np.asarray(omegas, dtype=float)[..., None])[..., 0]
    return _momenta_body(
        np.asarray(masses, dtype=float),
        np.asarray(inertias, dtype=float),
        np.asarray(com_positions, dtype=float),
        rot,
        np.asarray(com_velocities, dtype=float),
        omega_body,
    )


def zmp_from_momentum_rates(
    total_mass: float,
    com: FloatArray,
    p_dot: FloatArray,
    l_dot: FloatArray,
    g: float = GRAVITY,
    p_z: float = 0.0,
) -> FloatArray:
    """ZMP ground point (..., 2), m, of Eqs. (41)-(42).

    Args:
        total_mass: M, kg.
        com: (..., 3) centre of mass c, world, m.
        p_dot: (..., 3) rate of linear momentum, N.
        l_dot: (..., 3) rate of angular momentum about the world origin, N m.
        g: gravity, m/s^2 (acting along -z).
        p_z: height of the plane the ZMP lies in, m (the paper takes 0).

    Raises:
        ValueError: where M g + dP_z/dt vanishes (the robot in free fall has no ZMP).
    """
    com = np.asarray(com, dtype=float)
    p_dot = np.asarray(p_dot, dtype=float)
    l_dot = np.asarray(l_dot, dtype=float)
    mg = total_mass * g
    denom = mg + p_dot[..., 2]
    if np.any(np.abs(denom) < _DENOMINATOR_TOL):
        raise ValueError(f"M g + dP_z/dt vanishes (min |.| = {np.min(np.abs(denom)):.3g} N): no ZMP in free fall")
    px = (mg * com[..., 0] + p_z * p_dot[..., 0] - l_dot[..., 1]) / denom  # Eq. (41)
    py = (mg * com[..., 1] + p_z * p_dot[..., 1] + l_dot[..., 0]) / denom  # Eq. (42)
    return np.stack((px, py), axis=-1)


def _check_link_states(masses, inertias, com_positions, rotations):
    m = np.asarray(masses, dtype=float)
    inertia = np.asarray(inertias, dtype=float)
    c = np.asarray(com_positions, dtype=float)
    rot = np.asarray(rotations, dtype=float)
    n = m.shape[0] if m.ndim == 1 else -1
    if m.ndim != 1 or inertia.shape != (n, 3, 3):
        raise ValueError(f"masses (N,) and inertias (N, 3, 3) expected, got {m.shape} and {inertia.shape}")
    if c.ndim != 3 or c.shape[1:] != (n, 3) or rot.shape != c.shape[:2] + (3, 3):
        raise ValueError(
            f"com_positions (T, {n}, 3) and rotations (T, {n}, 3, 3) expected, got {c.shape} and {rot.shape}"
        )
    return m, inertia, c, rot


def zmp_from_link_states(
    masses: FloatArray,
    inertias: FloatArray,
    com_positions: FloatArray,
    rotations: FloatArray,
    times: FloatArray,
    g: float = GRAVITY,
    p_z: float = 0.0,
) -> FloatArray:
    """ZMP (T, 2), m, of a sampled motion by the momentum formulation, Eqs. (29)-(42).

    Link velocities dc/dt and angular velocities (from dR/dt R^T) by finite differences of the
    samples, then P and L (Eqs. 30-33), their rates again by finite differences, then
    Eqs. (41)-(42). Differences are second-order central inside (non-uniform spacing allowed)
    and one-sided at the two ends; the first and last two ZMP samples therefore rest on
    one-sided differences of one-sided velocities and are only first-order accurate.

    Args:
        masses: (N,) link masses, kg.
        inertias: (N, 3, 3) link inertias about their centres, link frame, kg m^2.
        com_positions: (T, N, 3) link centres of mass, world frame, m.
        rotations: (T, N, 3, 3) link-to-world rotations.
        times: (T,) strictly increasing sample times, s (T >= 2).
        g: gravity, m/s^2.
        p_z: height of the ZMP plane, m (the paper: 0).

    Returns:
        (T, 2) ZMP ground points (p_x, p_y), m.
    """
    m, inertia, c, rot = _check_link_states(masses, inertias, com_positions, rotations)
    t = _check_times(times, c.shape[0])
    c_dot = _time_derivative(c, t)
    omega_body = _body_rates(rot, _time_derivative(rot, t))
    p_tot, l_tot = _momenta_body(m, inertia, c, rot, c_dot, omega_body)
    p_dot = _time_derivative(p_tot, t)
    l_dot = _time_derivative(l_tot, t)
    com = np.einsum("tjk,j->tk", c, m) / m.sum()
    return zmp_from_momentum_rates(float(m.sum()), com, p_dot, l_dot, g=g, p_z=p_z)


def zmp_of_motion(
    robot: Robot,
    q: FloatArray,
    times: FloatArray,
    base_frames: FloatArray | None = None,
    g: float = GRAVITY,
    p_z: float | None = None,
) -> FloatArray:
    """ZMP (T, 2), m, of a joint trajectory: forward kinematics, then :func:`zmp_from_link_states`.

    Args:
        q: (T, 16) joint angles, rad.
        times: (T,) s, strictly increasing.
        base_frames: (4, 4) fixed or (T, 4, 4) moving pose of link_1; default the robot's tail
            frame.
        g: gravity, m/s^2.
        p_z: ZMP plane height, m; default the ground surface ``robot.ground_z`` (the plane the
            sim measures contact forces in). The paper's p_z = 0 is its base centre line, which
            it takes as the ground; the two differ by 0.0215 m · a/g.
    """
    p_z = robot.ground_z if p_z is None else float(p_z)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.n_joints:
        raise ValueError(f"q must be (T, {robot.n_joints}), got shape {q.shape}")
    frames = link_frames(robot, q, base_frames)
    return zmp_from_link_states(
        robot.link_masses, robot.link_inertias, link_centres(robot, frames), frames[..., :3, :3], times, g=g, p_z=p_z
    )
