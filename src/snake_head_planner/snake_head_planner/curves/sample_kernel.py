"""The upper curve's samples, compiled: the twin of the Bézier part of
:func:`~snake_head_planner.discretize.discretization.sample_backbone`.

At the parameters of the knots and link nodes (in arc-length order) one pass gives the points
C (Eq. 2), the unit tangents, the curvature vector κB, κ (Eq. 21) and τ (Eq. 22, 0 where
κ < KAPPA_MIN) from C', C'', C''' (the hodographs' Bernstein sums, Eq. 1), and the
rotation-minimizing frame's yaw axis carried through them in order
(:func:`~snake_head_planner.model.frame_kernel.frames`), started from the base arc's normal made
normal to the first tangent. The numpy code of ``sample_backbone`` is the reference; the two
agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.curves.arclength_kernel import bernstein_point
from snake_head_planner.model.compiled import kernel
from snake_head_planner.model.frame_kernel import frames


@kernel
def upper_samples(c0, b0, c1, b1, c2, b2, c3, b3, t, normal, kappa_min):  # pragma: no cover - compiled
    """(points, tangents, κB, κ, τ, yaw axes) at parameters ``t`` (M,) of the curve with control
    points ``c0`` and hodographs ``c1``, ``c2``, ``c3`` (binomials ``b0`` .. ``b3``)."""
    m = t.shape[0]
    d0, d1, d2, d3 = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    tan, kvec = np.empty((m, 3)), np.empty((m, 3))
    kappa, tau = np.empty(m), np.zeros(m)
    for i in range(m):
        d0[i, 0], d0[i, 1], d0[i, 2] = bernstein_point(c0, b0, t[i])
        d1[i, 0], d1[i, 1], d1[i, 2] = bernstein_point(c1, b1, t[i])
        d2[i, 0], d2[i, 1], d2[i, 2] = bernstein_point(c2, b2, t[i])
        d3[i, 0], d3[i, 1], d3[i, 2] = bernstein_point(c3, b3, t[i])
        ax, ay, az = d1[i, 0], d1[i, 1], d1[i, 2]
        bx, by, bz = d2[i, 0], d2[i, 1], d2[i, 2]
        speed = math.sqrt(ax * ax + ay * ay + az * az)
        tan[i, 0], tan[i, 1], tan[i, 2] = ax / speed, ay / speed, az / speed
        cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        cc = cx * cx + cy * cy + cz * cz
        cube = speed * speed * speed
        kvec[i, 0], kvec[i, 1], kvec[i, 2] = cx / cube, cy / cube, cz / cube
        kappa[i] = math.sqrt(cc) / cube
        if kappa[i] >= kappa_min and cc > 0:
            tau[i] = (cx * d3[i, 0] + cy * d3[i, 1] + cz * d3[i, 2]) / cc
    dot = normal[0] * tan[0, 0] + normal[1] * tan[0, 1] + normal[2] * tan[0, 2]
    r0 = np.empty((1, 3))
    for k in range(3):
        r0[0, k] = normal[k] - dot * tan[0, k]
    norm = math.sqrt(r0[0, 0] ** 2 + r0[0, 1] ** 2 + r0[0, 2] ** 2)
    for k in range(3):
        r0[0, k] /= norm
    yaw = frames(d0.reshape((1, m, 3)), tan.reshape((1, m, 3)), r0)[0]
    return d0, tan, kvec, kappa, tau, yaw
