"""Where the robot's base really is: goals and spheres in the frame the planner plans in.

The planner's model lays link_1 (the tail link) at ``Robot.tail_frame`` (``config/robot.yaml``)
and plans everything relative to it. The robot on the ground does not stay exactly there: in
the sim the whole chain slips as one rigid body while the upper part moves above it (the
demo measured 0.4–1.3° of yaw and 1–5 mm of shift over 28 waypoints, with joint tracking
within 0.3 mm at the head: the head missed its goals by 5–9 mm from the slip alone). A goal is
given in ``world``, so the planner must aim from where the base is, not from where it was put.

:class:`BaseOffset` is the planar rigid motion (yaw about z, shift in x, y) that takes the
measured link_1 frame onto the modelled one. Goals and spheres go through it into the
planning frame before a plan; what the planner shows (backbone, markers) goes back through its
inverse. Planar only: the ground stays the plane it is, and a base lying on it has no roll or
pitch to correct (a tilted one is refused, :data:`MAX_TILT`).

No ROS here: frames are (4, 4) arrays, m and rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_head_planner.judge.clearance import Sphere, to_spheres
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

# rad. A link_1 whose z axis leans more than this from vertical is not lying on the ground (the
# sim's contact noise tilts it by ~1e-4 rad): its pose is refused rather than projected.
MAX_TILT = math.radians(10.0)


@dataclass(frozen=True)
class BaseOffset:
    """Planar rigid motion world → planning frame: p_plan = R(yaw) (p − measured) + modelled,
    in x, y; z unchanged. ``yaw`` rad, ``measured``/``modelled`` the (2,) link_1 origins, m."""

    yaw: float = 0.0
    measured: tuple[float, float] = (0.0, 0.0)
    modelled: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def from_frames(cls, measured: FloatArray, modelled: FloatArray) -> BaseOffset:
        """The offset that takes the measured link_1 frame (4, 4, world) onto the modelled one.

        Raises:
            ValueError: a frame that is not finite, or a measured base tilted more than
                :data:`MAX_TILT` (not lying on the ground).
        """
        m, n = np.asarray(measured, dtype=float), np.asarray(modelled, dtype=float)
        if m.shape != (4, 4) or n.shape != (4, 4) or not (np.isfinite(m).all() and np.isfinite(n).all()):
            raise ValueError("base pose must be a finite (4, 4) frame")
        tilt = math.acos(min(max(float(m[2, 2]), -1.0), 1.0))
        if tilt > MAX_TILT:
            raise ValueError(f"base pose tilted {math.degrees(tilt):.1f} deg from level "
                             f"(> {math.degrees(MAX_TILT):.0f} deg): link_1 is not lying on the ground")
        heading = lambda f: math.atan2(f[1, 0], f[0, 0])  # noqa: E731 - x axis on the ground plane
        yaw = math.remainder(heading(n) - heading(m), math.tau)
        return cls(yaw, (float(m[0, 3]), float(m[1, 3])), (float(n[0, 3]), float(n[1, 3])))

    @classmethod
    def of_robot(cls, robot: Robot, measured: FloatArray | None) -> BaseOffset:
        """From a measured link_1 frame (None: the base is where the model puts it)."""
        return cls() if measured is None else cls.from_frames(measured, robot.tail_frame)

    @property
    def shift(self) -> float:
        """m, horizontal distance between the measured and the modelled link_1 origin."""
        return math.dist(self.measured, self.modelled)

    @property
    def is_identity(self) -> bool:
        return self.yaw == 0.0 and self.measured == self.modelled

    def _rotation(self, sign: float) -> FloatArray:
        c, s = math.cos(self.yaw), math.sin(sign * self.yaw)
        return np.array([[c, -s], [s, c]])

    def points(self, p: FloatArray) -> FloatArray:
        """(..., 3) world points in the planning frame."""
        p = np.array(p, dtype=float)
        p[..., :2] = (p[..., :2] - self.measured) @ self._rotation(1.0).T + self.modelled
        return p

    def vectors(self, v: FloatArray) -> FloatArray:
        """(..., 3) world directions in the planning frame."""
        v = np.array(v, dtype=float)
        v[..., :2] = v[..., :2] @ self._rotation(1.0).T
        return v

    def points_to_world(self, p: FloatArray) -> FloatArray:
        """(..., 3) planning-frame points back in the world frame (the inverse of :meth:`points`)."""
        p = np.array(p, dtype=float)
        p[..., :2] = (p[..., :2] - self.modelled) @ self._rotation(-1.0).T + self.measured
        return p

    def spheres(self, obstacles: object) -> list[Sphere]:
        """World spheres (anything :func:`~snake_head_planner.judge.clearance.to_spheres` takes) in the planning frame."""
        return [Sphere(tuple(self.points(s.centre)), s.radius, s.id) for s in to_spheres(obstacles)]

    def describe(self) -> str:
        return f"base {self.shift * 1e3:.1f} mm, {math.degrees(self.yaw):+.2f} deg from its modelled pose"
