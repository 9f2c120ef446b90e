"""Forward kinematics of the snake chain (batched over leading axes with numpy).

Link frame i has its origin at the tail end of link i, x along the link, and joint i at
x = l_i. Link i+1's frame is link i's frame translated by l_i along x and turned by q_i about
the joint axis (given in link i's frame by ``config/robot.yaml``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray


def axis_rotations(axes: FloatArray, angles: FloatArray) -> FloatArray:
    """Rodrigues rotations: (..., 3, 3) for unit ``axes`` (..., 3) and ``angles`` (...) rad,
    ``R = (cos q I + sin q [u]x) + (1 - cos q) u u^T`` — entry by entry the textbook
    ``c + x x v``, ``x y v - z s``, ... (the same roundings), as three array products with the
    axes' constant matrices (cached): FK runs this hundreds of times a fit."""
    axes = np.asarray(axes, dtype=float)
    angles = np.asarray(angles, dtype=float)
    skew, outer = _axis_matrices(axes.tobytes(), axes.shape)
    c, s = np.cos(angles)[..., None, None], np.sin(angles)[..., None, None]
    return (c * _EYE + s * skew) + (1.0 - c) * outer


_EYE = np.eye(3)


@lru_cache(maxsize=64)
def _axis_matrices(raw: bytes, shape: tuple) -> tuple[FloatArray, FloatArray]:
    """Cross-product matrices [u]x and outer products u u^T (..., 3, 3) of axes (..., 3)."""
    u = np.frombuffer(raw, dtype=float).reshape(shape)
    x, y, z = np.moveaxis(u, -1, 0)
    skew = np.zeros(shape[:-1] + (3, 3))
    skew[..., 0, 1], skew[..., 0, 2], skew[..., 1, 2] = -z, y, -x
    skew[..., 1, 0], skew[..., 2, 0], skew[..., 2, 1] = z, -y, x
    outer = u[..., :, None] * u[..., None, :]
    skew.setflags(write=False)
    outer.setflags(write=False)
    return skew, outer


def link_frames(robot: Robot, q: FloatArray, base_frame: FloatArray | None = None,
                compiled: bool = True) -> FloatArray:
    """World frames of all links.

    Args:
        q: (..., 16) joint angles, rad.
        base_frame: (4, 4) or (..., 4, 4) world pose of link_1's frame; default the robot's
            tail frame from ``config/robot.yaml``.
        compiled: with :mod:`~snake_head_planner.model.kinematics_kernel` where numba builds
            it (False: the numpy steps below, its reference; the two agree to rounding).

    Returns:
        (..., 17, 4, 4) homogeneous transforms; frame i's origin is the tail end of link i+1
        (0-based), its x axis the link direction.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != robot.n_joints:
        raise ValueError(f"expected {robot.n_joints} joint angles, got shape {q.shape}")
    batch = q.shape[:-1]
    base = robot.tail_frame if base_frame is None else np.asarray(base_frame, dtype=float)
    kernel = _kinematics_kernel() if compiled else None
    if kernel is not None and base.shape[:-2] in ((), batch):
        frames = np.empty(batch + (robot.n_links, 4, 4))
        kernel.chain_frames(compiled_kernels.plain(q.reshape(-1, robot.n_joints)),
                            compiled_kernels.plain(base.reshape(-1, 4, 4)), compiled_kernels.plain(robot.joint_axes),
                            compiled_kernels.plain(robot.link_lengths), frames.reshape(-1, robot.n_links, 4, 4))
        return frames
    base = np.broadcast_to(base, batch + (4, 4))
    rot = axis_rotations(robot.joint_axes, q)  # (..., 16, 3, 3)
    frames = np.zeros(batch + (robot.n_links, 4, 4))
    frames[..., 3, 3] = 1.0
    r = base[..., :3, :3]
    frames[..., 0, :3, :3] = r
    for i in range(robot.n_joints):
        r = r @ rot[..., i, :, :]
        frames[..., i + 1, :3, :3] = r
    # each link's origin is the previous origin plus its length along the previous x axis
    steps = frames[..., :-1, :3, 0] * robot.link_lengths[:-1, None]
    frames[..., 0, :3, 3] = base[..., :3, 3]
    frames[..., 1:, :3, 3] = base[..., None, :3, 3] + np.cumsum(steps, axis=-2)
    return frames


def _kinematics_kernel():
    """:mod:`~snake_head_planner.model.kinematics_kernel` where it can run here, else None."""
    return compiled_kernels.kernel_module("forward kinematics", "snake_head_planner.model.kinematics_kernel",
                                          warm_kinematics_kernel)


def warm_kinematics_kernel() -> None:
    """Compile or load the forward kinematics kernel now: one joint of a two-link chain."""
    from snake_head_planner.model import kinematics_kernel

    kinematics_kernel.chain_frames(np.zeros((1, 1)), np.eye(4)[None], np.array([[0.0, 0.0, 1.0]]), np.ones(2),
                                   np.empty((1, 2, 4, 4)))


def link_frames_after(robot: Robot, q: FloatArray, fixed: FloatArray, first: int) -> FloatArray:
    """(17, 4, 4) :func:`link_frames` of one ``q`` (16,) whose joints before ``first`` (0-based)
    are those of ``fixed`` (17, 4, 4), the frames computed for them: the numbers of
    ``link_frames(..., compiled=False)`` bit for bit, with the rotation chain recomputed from
    joint ``first`` on only (a fit that moves the upper joints evaluates the chain hundreds of
    times)."""
    q = np.asarray(q, dtype=float)
    rot = axis_rotations(robot.joint_axes[first:], q[first:])
    frames = fixed.copy()
    r = frames[first, :3, :3]
    for k in range(rot.shape[0]):
        r = r @ rot[k]
        frames[first + k + 1, :3, :3] = r
    steps = frames[:-1, :3, 0] * robot.link_lengths[:-1, None]
    frames[1:, :3, 3] = frames[0, :3, 3] + np.cumsum(steps, axis=-2)
    return frames


def chain_points_from_frames(robot: Robot, frames: FloatArray) -> FloatArray:
    """(..., 18, 3) tail tip, joints 1..16 and head tip from link frames (..., 17, 4, 4)."""
    origins = frames[..., :, :3, 3]
    head_tip = origins[..., -1, :] + frames[..., -1, :3, 0] * robot.link_lengths[-1]
    return np.concatenate((origins, head_tip[..., None, :]), axis=-2)


def chain_points(robot: Robot, q: FloatArray, base_frame: FloatArray | None = None) -> FloatArray:
    """(..., 18, 3) world positions: tail tip, joints 1..16, head tip (metres)."""
    return chain_points_from_frames(robot, link_frames(robot, q, base_frame))


def link_centres(robot: Robot, frames: FloatArray) -> FloatArray:
    """(..., 17, 3) centre of mass of each uniform link (mid-point of its axis), metres."""
    return frames[..., :, :3, 3] + frames[..., :, :3, 0] * (0.5 * robot.link_lengths)[:, None]
