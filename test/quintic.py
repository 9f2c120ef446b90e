"""A receiver's sampling of a joint trajectory, written out independently of the product: the
quintic between two points from their positions, velocities and accelerations, as
ros2_controllers' joint_trajectory_controller interpolates them."""

from __future__ import annotations

import numpy as np


def quintic_at(times, positions, velocities, accelerations, t: float):
    """Position, velocity and acceleration (J,) at ``t`` s of the points (``times`` (N,),
    the rest (N, J))."""
    k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2))
    d, s = times[k + 1] - times[k], t - times[k]
    p0, v0, a0 = positions[k], velocities[k], accelerations[k]
    p1, v1, a1 = positions[k + 1], velocities[k + 1], accelerations[k + 1]
    c3 = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * d - (3 * a0 - a1) * d**2) / (2 * d**3)
    c4 = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * d + (3 * a0 - 2 * a1) * d**2) / (2 * d**4)
    c5 = (12 * (p1 - p0) - (6 * v1 + 6 * v0) * d - (a0 - a1) * d**2) / (2 * d**5)
    q = p0 + v0 * s + a0 / 2 * s**2 + c3 * s**3 + c4 * s**4 + c5 * s**5
    qd = v0 + a0 * s + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4
    qdd = a0 + 6 * c3 * s + 12 * c4 * s**2 + 20 * c5 * s**3
    return q, qd, qdd
