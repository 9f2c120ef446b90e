"""Joint-space PD control with gravity compensation for a snake lying on the ground.

The paper's controller (Sec. 4.2): tau = Kp (q_ref - q) + Kd (qd_ref - qd) + g, clipped to
the effort limit. No pybullet and no ROS here: plain numpy over link states.

Gravity compensation
--------------------
pybullet's floating-base inverse dynamics treats link_1 as the only support, which is wrong
for a snake that rests on the ground with most of its body. Here g(q) is the joint torque that
holds every link in static equilibrium under gravity *and* a modelled ground reaction:

1. Support points: the corners of every link box (0.043 x 0.043 m x l_i) whose height above
   the ground surface is below ``contact_band`` (1 mm by default), with a weight that falls
   linearly from the link's mass share at the surface to 0 at the band's top, so a link that
   lifts off hands its load over smoothly instead of in one step.
2. Vertical reactions at those points: the pressure of a rigid body on a uniform elastic
   ground, linear in (x, y) and weighted by the points' mass shares, chosen so that the
   reactions carry the robot's weight with their centre of pressure under the centre of mass
   (3 equations: force and the two horizontal moments; a least-squares solution when the
   points are collinear). For a chain lying flat this reproduces gravity link by link, so g = 0.
3. For joint i (between links i and i+1): g_i = -a_i . sum over the child side (links i+1..17)
   of (c_k - p_i) x (-m_k g z) + sum over its support points (x_j - p_i) x (f_j z), with a_i the
   joint axis and p_i the joint position in the world frame.

So a joint whose child side is off the ground gets exactly the gravity moment of its child
side (the fixed-base value), a joint whose child side lies on the ground gets ~0, and the pitch
joints of the base, which hold the base flat against the cantilever of a raised head, get the
moment the modelled ground pressure implies. Friction and inertial forces are left to the PD.

The simulation evaluates g on the *reference* configuration (placed at the measured planar
pose of link_1), not on the measured one: supports judged from measured heights would close a
positive loop (a joint lifting a link makes the model call it unsupported, which adds torque
that lifts it further -- it chattered at the effort limit when tried). It is recomputed every
``model_period`` steps (10 ms), like the gain matrices below.

Gains
-----
A diagonal PD with gains scaled to each joint's own load cannot be stiff and stable at once
with an explicit 1 ms step: a 0.2 kg link can spin about its centre through two neighbouring
joints moving in opposite senses, a mode whose inertia (~1e-4 kg m^2) is a thousand times
below that of the raised part, and the damping the raised part needs makes that mode blow up
(kd dt / I >> 2). The gains are therefore matrices shaped by the joint-space inertia Lambda of
the free-floating chain (:func:`joint_space_inertia`, from pybullet's mass matrix):
Kp = Lambda w^2, Kd = 2 zeta w Lambda. Every joint-space mode of the free chain then has the
same natural frequency w and damping ratio zeta, and the step stays far inside its stability
limit (w dt ~ 0.08); ground contacts only take mobility away, so they slow modes, never
destabilise them. It is still a PD on joint errors, with symmetric positive-definite gains.
A diagonal floor ``min_stiffness`` is added to Kp: Lambda w^2 alone leaves the end links
(Lambda ~ 1e-4 kg m^2) limp against loads the model does not know (friction, the real ground
pressure under the base); with it the static errors stay below 0.25 deg. At 30 N m/rad it
lifts the lightest mode (4e-5 kg m^2) to w dt ~ 0.9, still inside the explicit step's limit of
2: the linearised free-chain loop keeps a spectral radius of 0.94 per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge import validity
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

_CORNERS_ON_A_FACE = 4.0  # a box lying flat rests on 4 corners: each carries a quarter of its mass
_SINGULAR_TOL = 1e-12  # kg m^2, no support-point spread at all (a single point)
_SPREAD_RATIO_TOL = 1e-9  # det / trace^2 of the spread below which the points are collinear


@dataclass(frozen=True)
class Gains:
    """PD gain matrices: kp (16, 16) N m/rad, kd (16, 16) N m s/rad, and the effort limit N m."""

    kp: FloatArray
    kd: FloatArray
    effort_limit: float


@dataclass(frozen=True)
class LinkState:
    """Poses of all links in the world frame.

    Attributes:
        com: (17, 3) link centres of mass, m.
        rotation: (17, 3, 3) link-to-world rotations.
    """

    com: FloatArray
    rotation: FloatArray


def box_corners(robot: Robot) -> FloatArray:
    """(17, 3, 8) corners of each link box relative to its centre of mass, link frame, m: the
    judge's corners (:func:`~snake_head_planner.judge.validity.box_corners`, x from 0 to l) moved by
    -l/2 along x, one corner a column."""
    corners = validity.box_corners(robot).copy()
    corners[..., 0] -= 0.5 * robot.link_lengths[:, None]
    return np.ascontiguousarray(np.swapaxes(corners, 1, 2))


def joint_geometry(robot: Robot, state: LinkState) -> tuple[FloatArray, FloatArray]:
    """World joint positions (16, 3), m, and joint axes (16, 3) from link poses."""
    joints = state.com[:-1] + state.rotation[:-1, :, 0] * (0.5 * robot.link_lengths[:-1, None])
    axes = (state.rotation[:-1] @ robot.joint_axes[:, :, None])[:, :, 0]
    return joints, axes


def _solve_sym2(a: float, b: float, c: float, rhs: FloatArray) -> FloatArray:
    """Least-squares (pseudo-inverse) solution of [[a, b], [b, c]] x = rhs, a, c >= 0."""
    det = a * c - b * b
    trace = a + c
    if trace <= _SINGULAR_TOL:
        return np.zeros(2)
    if det > _SPREAD_RATIO_TOL * trace * trace:
        return np.array((c * rhs[0] - b * rhs[1], a * rhs[1] - b * rhs[0])) / det
    # Rank one (collinear points): only the principal direction u is determined.
    u = np.array((a, b)) if a >= c else np.array((b, c))
    u /= np.hypot(u[0], u[1])
    return u * (u @ rhs) / trace


def ground_reactions(
    robot: Robot,
    state: LinkState,
    corners: FloatArray,
    contact_band: float,
    gravity: float,
) -> tuple[FloatArray, FloatArray]:
    """Modelled vertical ground reactions at the support corners (steps 1-2 of the module doc).

    Args:
        corners: (17, 3, 8) from :func:`box_corners`.
        contact_band: m, height above the ground below which a corner supports.
        gravity: m/s^2.

    Returns:
        points (17, 3, 8) corner positions (world frame, m; axis 1 is x, y, z) and
        forces (17, 8) N upwards, zero at corners that do not support.
    """
    points = state.rotation @ corners
    points += state.com[:, :, None]
    share = 1.0 - (points[:, 2, :] - robot.ground_z) / contact_band
    np.clip(share, 0.0, 1.0, out=share)
    weights = share * (robot.link_masses[:, None] / _CORNERS_ON_A_FACE)
    total_w = float(weights.sum())
    if total_w <= 0.0:
        return points, np.zeros_like(weights)
    weight = robot.total_mass * gravity
    com = robot.link_masses @ state.com / robot.total_mass
    x, y = points[:, 0, :], points[:, 1, :]
    mean_x = float((weights * x).sum()) / total_w
    mean_y = float((weights * y).sum()) / total_w
    dx, dy = x - mean_x, y - mean_y
    wdx, wdy = weights * dx, weights * dy
    # Pseudo-inverse: a collinear base leaves the moment about its own line undetermined
    # (the ground and the joints cannot be told apart there); that part is left to the PD.
    slope = _solve_sym2(
        float((wdx * dx).sum()), float((wdx * dy).sum()), float((wdy * dy).sum()),
        weight * np.array((com[0] - mean_x, com[1] - mean_y)),
    )
    forces = weights * (weight / total_w) + wdx * slope[0] + wdy * slope[1]
    return points, forces


def gravity_torques(
    robot: Robot,
    state: LinkState,
    corners: FloatArray,
    contact_band: float,
    gravity: float,
) -> FloatArray:
    """(16,) joint torques, N m, that hold the links against gravity and the modelled ground.

    Args: as :func:`ground_reactions`.
    """
    joints, axes = joint_geometry(robot, state)
    points, forces = ground_reactions(robot, state, corners, contact_band, gravity)
    m_g = robot.link_masses * gravity
    com = state.com
    # Per link: net vertical force and its moment about the world origin (z forces only:
    # r x (0, 0, f) = (r_y f, -r_x f, 0)).
    f_link = forces.sum(axis=1) - m_g
    mx = (points[:, 1, :] * forces).sum(axis=1) - com[:, 1] * m_g
    my = com[:, 0] * m_g - (points[:, 0, :] * forces).sum(axis=1)
    # Child side of joint i = links i+1..17: reverse cumulative sums, shifted by one link.
    sums = np.cumsum(np.stack((f_link, mx, my))[:, ::-1], axis=1)[:, ::-1][:, 1:]
    # Moment about p_i: M - p_i x (0, 0, F) = (M_x - p_y F, M_y + p_x F, 0).
    moment_x = sums[1] - joints[:, 1] * sums[0]
    moment_y = sums[2] + joints[:, 0] * sums[0]
    return -(axes[:, 0] * moment_x + axes[:, 1] * moment_y)


def joint_space_inertia(mass_matrix: FloatArray, n_base: int = 6) -> FloatArray:
    """(n, n) joint-space inertia of a free-floating chain, kg m^2: the Schur complement
    M_jj - M_jb M_bb^-1 M_bj of the (6 + n, 6 + n) floating-base mass matrix.

    Its inverse is the joint block of M^-1, i.e. how joint torques accelerate the joints when
    the base is free; ground contacts can only remove mobility, never add it.
    """
    m = np.asarray(mass_matrix, dtype=float)
    m_bb, m_bj, m_jj = m[:n_base, :n_base], m[:n_base, n_base:], m[n_base:, n_base:]
    return m_jj - m_bj.T @ np.linalg.solve(m_bb, m_bj)


def pd_gains(
    inertia: FloatArray, frequency_hz: float, damping_ratio: float, min_stiffness: float, effort_limit: float
) -> Gains:
    """:class:`Gains` Kp = Lambda w^2 + k_min I, Kd = 2 zeta w Lambda for ``inertia`` Lambda (n, n).

    ``min_stiffness`` k_min (N m/rad) is a diagonal floor on the stiffness: Lambda w^2 alone
    leaves the light end links (Lambda ~ 1e-4 kg m^2) nearly limp against loads the model
    does not know (friction, the real ground pressure under the base).
    """
    if not frequency_hz > 0.0 or not damping_ratio >= 0.0 or not min_stiffness >= 0.0:
        raise ValueError(
            f"need frequency > 0 Hz, damping ratio >= 0 and min stiffness >= 0 N m/rad, got "
            f"{frequency_hz!r}, {damping_ratio!r}, {min_stiffness!r}"
        )
    omega = 2.0 * np.pi * frequency_hz
    kp = inertia * omega**2 + min_stiffness * np.eye(inertia.shape[0])
    return Gains(kp=kp, kd=inertia * (2.0 * damping_ratio * omega), effort_limit=effort_limit)


def pd_torques(
    gains: Gains,
    q: FloatArray,
    qd: FloatArray,
    q_ref: FloatArray,
    qd_ref: FloatArray,
    feedforward: FloatArray,
) -> FloatArray:
    """(16,) N m: Kp (q_ref - q) + Kd (qd_ref - qd) + ``feedforward``, clipped to the effort limit."""
    tau = gains.kp @ (q_ref - q) + gains.kd @ (qd_ref - qd) + feedforward
    return np.clip(tau, -gains.effort_limit, gains.effort_limit)
