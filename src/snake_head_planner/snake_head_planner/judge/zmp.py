"""Zero-moment point of the snake from the rates of its momenta (the paper's Eqs. 29-42).

Finite-difference derivatives of sampled link states, so that the same code serves a planned
joint trajectory (:func:`zmp_of_motion`) and a simulation that only reports link poses or
velocities (:func:`momenta`, :func:`zmp_from_momentum_rates`).

All positions are in the world frame (z up, base centre line in z = 0), metres; times in
seconds; rotations are link-to-world 3x3 matrices.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.kinematics import link_centres, link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

GRAVITY = 9.81  # m/s^2, the paper's g in Eqs. (38)-(42)
_TIME_STEP_TOL = 1e-12  # s, the smallest sample spacing the finite differences accept
_DENOMINATOR_TOL = 1e-9  # N, |Mg + dP_z/dt| below which the ZMP is undefined (free fall)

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
    compiled: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """Linear and angular momentum of the robot, Eqs. (30)-(33).

    For callers that have link velocities already (e.g. a simulator's link states). ``compiled``:
    states batched as (T, N, ...) go to :func:`~snake_head_planner.judge.zmp_kernel.link_momenta`
    where numba builds it (the same numbers to rounding; the sim's windows), this numpy code
    otherwise.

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
    if compiled and rot.ndim == 4:
        kernel = _zmp_kernel()
        if kernel is not None:
            plain = compiled_kernels.plain
            pl = kernel.link_momenta(plain(masses), plain(inertias), plain(com_positions), plain(rot),
                                     plain(com_velocities), plain(omegas))
            return pl[:, :3], pl[:, 3:]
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
    *,
    compiled: bool = True,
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
        compiled: the momentum rates by :mod:`~snake_head_planner.judge.zmp_kernel` where numba
            builds it (the same formulas, summed in another order), by this numpy code otherwise.

    Returns:
        (T, 2) ZMP ground points (p_x, p_y), m.
    """
    m, inertia, c, rot = _check_link_states(masses, inertias, com_positions, rotations)
    t = _check_times(times, c.shape[0])
    kernel = _zmp_kernel() if compiled else None
    if kernel is not None:
        plain = compiled_kernels.plain
        rates = kernel.momentum_rates(plain(m), plain(inertia), plain(c), plain(rot), plain(t))
        return zmp_from_momentum_rates(float(m.sum()), rates[:, :3], rates[:, 3:6], rates[:, 6:], g=g, p_z=p_z)
    c_dot = _time_derivative(c, t)
    omega_body = _body_rates(rot, _time_derivative(rot, t))
    p_tot, l_tot = _momenta_body(m, inertia, c, rot, c_dot, omega_body)
    p_dot = _time_derivative(p_tot, t)
    l_dot = _time_derivative(l_tot, t)
    com = np.einsum("tjk,j->tk", c, m) / m.sum()
    return zmp_from_momentum_rates(float(m.sum()), com, p_dot, l_dot, g=g, p_z=p_z)


def _zmp_kernel():
    """:mod:`~snake_head_planner.judge.zmp_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("ZMP", "snake_head_planner.judge.zmp_kernel", warm_zmp_kernel)


def zmp_kernel_ready() -> bool:
    """Whether the compiled momentum paths run here (compiling or loading them now: a simulation's start-up)."""
    return _zmp_kernel() is not None


def warm_zmp_kernel() -> None:
    """Compile or load the ZMP kernels (the momentum rates, the link momenta) now (``compile_kernels``)."""
    from snake_head_planner.judge import zmp_kernel

    rot = np.broadcast_to(np.eye(3), (3, 1, 3, 3)).copy()
    zmp_kernel.momentum_rates(np.ones(1), np.eye(3)[None].copy(), np.zeros((3, 1, 3)), rot, np.arange(3.0))
    zmp_kernel.link_momenta(np.ones(1), np.eye(3)[None].copy(), np.zeros((2, 1, 3)), rot[:2].copy(),
                            np.zeros((2, 1, 3)), np.zeros((2, 1, 3)))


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
