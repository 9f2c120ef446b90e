"""Sphere obstacles and their distances to the links (the paper's Sec. 4.2, Algorithm 1 lines 4–13).

Each link is a segment ``Q_j Q_{j+1}`` of the chain's centre line wrapped in an envelope of
radius ``R`` (``Robot.envelope_radius``, 0.0304 m). For sphere i (centre ``c_i``, radius
``r_i``) the closest point of link j's segment is ``p(i, j) = Q_j + t (Q_{j+1} − Q_j)``, t
clamped to [0, 1], and the clearance is ``ds(i, j) = ||c_i − p(i, j)|| − r_i − R − l_t``
(l_t: :data:`~snake_head_planner.model.tolerances.TOLERANCE_LENGTH`, 1e-4 m). The envelope is therefore a swept
sphere (capsule), not a flat-ended cylinder. ``d_min`` = min ds; the robot collides when
d_min <= 0 (Sec. 4.2).

Positions in the world frame, metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames
from snake_head_planner.model.reasons import ReasonCode, Refusal
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.tolerances import TOLERANCE_LENGTH
from snake_head_planner.model.types import FloatArray, Points, Vec3

# A sphere centre this close to a link axis has no repulsion direction of its own: any
# direction perpendicular to the link is as good (it has to leave the axis one way or the other).
_ON_AXIS = 1e-12  # m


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
    ds, t, closest, offset, d, seg = _segment_distances(starts, ends, spheres, envelope_radius, tolerance)
    away = np.where((d > _ON_AXIS)[..., None], offset / np.maximum(d, _ON_AXIS)[..., None],
                    _perpendicular(np.broadcast_to(seg, offset.shape)))
    return Clearance(ds=ds, t=t, closest=closest, away=away)


def segment_distances(
    starts: Points,
    ends: Points,
    spheres: FloatArray,
    envelope_radius: float,
    tolerance: float = TOLERANCE_LENGTH,
) -> FloatArray:
    """``segment_clearances(...).ds`` alone (the same computation, without the away directions,
    which cost 4 of its 5 parts: the sim's min obstacle distance, 25 times a sim second)."""
    return _segment_distances(starts, ends, spheres, envelope_radius, tolerance)[0]


def _segment_distances(starts, ends, spheres, envelope_radius, tolerance):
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
    return ds, t, closest, offset, d, seg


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
    """Refusal(ReasonCode.BAD_INPUT) for a sphere no curve can avoid: one overlapping the base
    part's envelope (the base lies fixed on the ground) or containing the goal point."""
    spheres = tuple(spheres)
    if not spheres:
        return
    arr = sphere_array(spheres)
    base = chain_clearances(robot, base_chain_points(robot), arr, tolerance).ds[:, : robot.n_base_links]
    for k, sphere in enumerate(spheres):
        j = int(np.argmin(base[k]))
        if base[k, j] < 0.0:
            raise Refusal(
                ReasonCode.BAD_INPUT,
                f"sphere {sphere.id} overlaps the base part: {-base[k, j] * 1e3:.1f} mm inside the envelope of "
                f"{robot.link_names[j]} (the base lies fixed on the ground)",
            )
        inside = float(np.linalg.norm(np.asarray(goal, dtype=float) - sphere.position))
        if inside <= sphere.radius:
            raise Refusal(
                ReasonCode.BAD_INPUT,
                f"sphere {sphere.id} contains the goal point ({inside:.4f} m from its centre, radius {sphere.radius:.4f} m)",
            )
