"""Can the robot take a configuration? Joint limits, self-collision, ground, static stability.

The validity conditions of the paper's Section 3.1.2 plus the joint limits of Table I, each
reported on its own with its numbers so that a refused plan can say why:

* joint limits: per-joint violation in radians (nothing is clamped anywhere);
* self-collision of the 0.043 x 0.043 m link boxes with python-fcl, non-adjacent pairs only
  (adjacent boxes overlap at every bent joint by construction);
* the upper part clear of the ground: the lowest box corner of links 9..17 above the ground
  surface (touching is allowed: the first upper links start tangent to the ground);
* static stability: the centre of mass inside the support polygon (:mod:`~snake_head_planner.judge.stability`).

Positions in the world frame (z up, base centre line in z = 0), metres; angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge import kernel as judge
from snake_head_planner.judge.collision import SelfCollisionCheck, SelfCollisionModel
from snake_head_planner.judge.stability import StaticStability, static_stability_from_frames
from snake_head_planner.model.kinematics import link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

__all__ = [  # the self-collision model lives in .collision; re-exported for callers of this module
    "ConfigurationValidity", "GroundCheck", "JointLimitCheck", "SelfCollisionCheck", "SelfCollisionModel",
    "box_corners", "check_configuration", "check_ground", "check_joint_limits", "ground_clearance",
    "link_ground_clearance",
]

# ---- joint limits ---------------------------------------------------------------------------


@dataclass(frozen=True)
class JointLimitCheck:
    """Joint limits of one configuration.

    Attributes:
        violation: (16,) rad by which each joint exceeds its limit (0 inside).
        violating_joints: names of the joints exceeding their limit by more than
            :data:`~snake_head_planner.model.tolerances.JOINT_LIMIT_TOL` (round-off of angles meant to sit on a limit).
        max_violation: the largest violation, rad.
        ok: no joint beyond its limits by more than :data:`~snake_head_planner.model.tolerances.JOINT_LIMIT_TOL`.
    """

    violation: FloatArray
    violating_joints: tuple[str, ...]
    max_violation: float
    ok: bool


def check_joint_limits(robot: Robot, q: FloatArray) -> JointLimitCheck:
    """:class:`JointLimitCheck` of joint angles ``q`` (16,), rad."""
    q = _joint_vector(robot, q)
    violation = robot.limit_violation(q)
    names = tuple(n for n, ok in zip(robot.joint_names, judge.limits_ok(violation)) if not ok)
    return JointLimitCheck(violation=violation, violating_joints=names, max_violation=float(violation.max()),
                           ok=not names)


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
        ok: the upper part does not penetrate the ground (:func:`~snake_head_planner.judge.kernel.ground_ok`).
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
        ok=bool(judge.ground_ok(upper[k])),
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
    out = [judge.limit_sentence(name, limits.violation[robot.joint_index(name)]) for name in limits.violating_joints]
    out += [judge.self_collision_sentence(a, b, d) for a, b, d in collision.colliding_pairs]
    if not ground.ok:
        out.append(judge.ground_sentence(ground.upper_lowest_link, ground.upper_min_clearance))
    if not stability.stable:
        out.append(judge.support_sentence(stability.margin))
    return tuple(out)


def check_configuration(
    robot: Robot,
    q: FloatArray,
    base_frame: FloatArray | None = None,
    model: SelfCollisionModel | None = None,
    frames: FloatArray | None = None,
) -> ConfigurationValidity:
    """Every validity check of joint angles ``q`` (16,), rad.

    Args:
        base_frame: (4, 4) world pose of link_1; default the robot's tail frame.
        model: the robot's :class:`SelfCollisionModel`; default a new one (building it costs
            about a millisecond: callers that check many configurations pass their own).
        frames: (17, 4, 4) link frames of ``q`` when the caller has them (saves the FK).
    """
    q = _joint_vector(robot, q)
    frames = link_frames(robot, q, base_frame) if frames is None else np.asarray(frames, dtype=float)
    limits = check_joint_limits(robot, q)
    collision = (model if model is not None else SelfCollisionModel(robot)).check(frames)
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
