"""Convex hull of ground contact points (the sim's contact polygon)."""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.types import FloatArray

_HULL_DECIMALS = 7  # contact points within 0.1 um are one point (the same box corner, step after step)
_HULL_TURN_TOL = 1e-12  # m^2, cross products below this are collinear, not a turn


def hull_ccw(points: FloatArray) -> FloatArray:
    """(M, 2) counter-clockwise convex hull of (N, 2) points, m (Andrew's monotone chain).

    Points equal to ``_HULL_DECIMALS`` decimals are merged and collinear points dropped, so a segment
    gives its two ends and a single point itself. Plain Python over a few dozen contact
    points is several times faster here than Qhull's set-up.
    """
    pts = sorted(set(map(tuple, np.round(np.asarray(points, dtype=float), _HULL_DECIMALS).tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def half(seq: list) -> list:
        out: list = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > _HULL_TURN_TOL:
                    break
                out.pop()
            out.append(p)
        return out

    hull = half(pts)[:-1] + half(pts[::-1])[:-1]
    return np.array(hull, dtype=float)
