"""The self-collision sweep's axis distances, compiled: the twin of
:meth:`~snake_head_planner.judge.collision.SelfCollisionModel.axis_distances` (its numpy
``_segment_distances``).

The closest points of two segments by Ericson's clamping (Real-Time Collision Detection,
Sec. 5.1.9), pair by pair, with the same expressions in the same order as the numpy code, so
the distances agree to rounding (numpy's dot products may group their three products
differently).
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def axis_distances(start, end, pairs, parallel_tol):  # pragma: no cover - compiled
    """(N, P) distances between segments start -> end (N, L, 3) of ``pairs`` (P, 2) of each state."""
    n, p = start.shape[0], pairs.shape[0]
    out = np.empty((n, p))
    for s in range(n):
        for k in range(p):
            i, j = pairs[k, 0], pairs[k, 1]
            d1x, d1y, d1z = end[s, i, 0] - start[s, i, 0], end[s, i, 1] - start[s, i, 1], end[s, i, 2] - start[s, i, 2]
            d2x, d2y, d2z = end[s, j, 0] - start[s, j, 0], end[s, j, 1] - start[s, j, 1], end[s, j, 2] - start[s, j, 2]
            rx = start[s, i, 0] - start[s, j, 0]
            ry = start[s, i, 1] - start[s, j, 1]
            rz = start[s, i, 2] - start[s, j, 2]
            a = d1x * d1x + d1y * d1y + d1z * d1z
            e = d2x * d2x + d2y * d2y + d2z * d2z
            f = d2x * rx + d2y * ry + d2z * rz
            c = d1x * rx + d1y * ry + d1z * rz
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            sv = 0.0
            if denom > parallel_tol * a * e:  # skew axes; parallel: s = 0 and the clamping below
                sv = min(max((b * f - c * e) / denom, 0.0), 1.0)
            t = (b * sv + f) / e
            if t < 0.0:
                sv = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                sv = min(max((b - c) / a, 0.0), 1.0)
            t = min(max(t, 0.0), 1.0)
            gx = (start[s, i, 0] + sv * d1x) - (start[s, j, 0] + t * d2x)
            gy = (start[s, i, 1] + sv * d1y) - (start[s, j, 1] + t * d2y)
            gz = (start[s, i, 2] + sv * d1z) - (start[s, j, 2] + t * d2z)
            out[s, k] = np.sqrt(gx * gx + gy * gy + gz * gz)
    return out
