"""The rotation-minimizing (Bishop) frame by double reflection, compiled: the twin of
:func:`~snake_head_planner.curves.frenet.rotation_minimizing_frames` and of its batched form
:func:`~snake_head_planner.model.primitives.rotation_minimizing_frames`.

Wang, Jüttler, Zheng & Liu (2008): from sample i to i + 1 the reference vector is reflected in
the plane bisecting the chord ``v1 = x_{i+1} − x_i``, then in the plane that takes the reflected
tangent onto ``T_{i+1}``; each reflection ``r − 2 (v·r)/(v·v) v`` applied to the vector directly, as
the batched twin does (the single-curve twin multiplies the two 3 × 3 maps: rounding apart, the same).
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def frames(points, tangents, r0):  # pragma: no cover - compiled
    """(N, M, 3) unit reference vectors for curves ``points`` (N, M, 3) with unit ``tangents``
    (N, M, 3), from ``r0`` (N, 3) ⊥ the first tangent."""
    n, m = points.shape[0], points.shape[1]
    out = np.empty((n, m, 3))
    for c in range(n):
        rx, ry, rz = r0[c, 0], r0[c, 1], r0[c, 2]
        out[c, 0, 0], out[c, 0, 1], out[c, 0, 2] = rx, ry, rz
        for i in range(m - 1):
            vx = points[c, i + 1, 0] - points[c, i, 0]
            vy = points[c, i + 1, 1] - points[c, i, 1]
            vz = points[c, i + 1, 2] - points[c, i, 2]
            c1 = vx * vx + vy * vy + vz * vz
            a1 = 2.0 / (c1 if c1 > 0 else 1.0)
            tx, ty, tz = tangents[c, i, 0], tangents[c, i, 1], tangents[c, i, 2]
            k = a1 * (vx * tx + vy * ty + vz * tz)
            wx = tangents[c, i + 1, 0] - (tx - k * vx)  # v2 = T_{i+1} − (T_i reflected)
            wy = tangents[c, i + 1, 1] - (ty - k * vy)
            wz = tangents[c, i + 1, 2] - (tz - k * vz)
            c2 = wx * wx + wy * wy + wz * wz
            a2 = 2.0 / (c2 if c2 > 0 else 1.0)
            k = a1 * (vx * rx + vy * ry + vz * rz)
            rx, ry, rz = rx - k * vx, ry - k * vy, rz - k * vz
            k = a2 * (wx * rx + wy * ry + wz * rz)
            rx, ry, rz = rx - k * wx, ry - k * wy, rz - k * wz
            out[c, i + 1, 0], out[c, i + 1, 1], out[c, i + 1, 2] = rx, ry, rz
    return out
