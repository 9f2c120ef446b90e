"""Signed distances of ground points to a convex polygon, compiled: the twin of
:func:`~snake_head_planner.judge.stability.signed_margin` (its reference, same arithmetic in the
same order: the distances agree bit for bit where numba does not reorder, to rounding anyway).

The sim works out three margins a stability window (ZMP and CoM to the support polygon, CoP to
the contact polygon), and the support margins of many configurations
(:mod:`~snake_head_planner.judge.support_kernel`) call it for each hull: on a few vertices
numpy's per-call overhead is most of the work (``python bench/sim_rtf.py``).
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def signed_margins(poly, pts):  # pragma: no cover - compiled
    """(P,) signed distances of ``pts`` (P, 2) to the polygon ``poly`` (K, 2), K >= 1, CCW when
    K >= 3 (> 0 inside, minus the distance to a segment or point), and twice the polygon's
    signed area (0 for K < 3; the caller refuses a clockwise one)."""
    k_n = poly.shape[0]
    n = pts.shape[0]
    out = np.empty(n)
    area2 = 0.0
    if k_n >= 3:
        for k in range(k_n):
            j = k + 1 if k + 1 < k_n else 0
            area2 += poly[k, 0] * poly[j, 1] - poly[j, 0] * poly[k, 1]
    for p in range(n):
        px, py = pts[p, 0], pts[p, 1]
        if k_n == 1:
            dx, dy = px - poly[0, 0], py - poly[0, 1]
            out[p] = -math.sqrt(dx * dx + dy * dy)
            continue
        best = math.inf
        inside = True
        for k in range(k_n):
            j = k + 1 if k + 1 < k_n else 0
            ax, ay = poly[k, 0], poly[k, 1]
            ex, ey = poly[j, 0] - ax, poly[j, 1] - ay
            rx, ry = px - ax, py - ay
            len2 = ex * ex + ey * ey
            safe = len2 if len2 > 0.0 else 1.0
            u = (rx * ex + ry * ey) / safe
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
            dx, dy = rx - u * ex, ry - u * ey
            d = math.sqrt(dx * dx + dy * dy)
            if d < best or d != d:  # NaN wins, as numpy's min
                best = d
                if d != d:
                    break
            if not ex * ry - ey * rx > 0.0:
                inside = False
        out[p] = best if (k_n >= 3 and inside) else -best
    return out, area2
