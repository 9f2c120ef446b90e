"""Support margins of many configurations, compiled: the twin of
:func:`~snake_head_planner.judge.stability.support_margins_many`.

Per configuration: the chain points resting on the ground (Eq. 25's tail and base joints, and
any point within its contact height), sorted by (x, y) as :func:`~snake_head_planner.model.primitives.hull_indices`
sorts them, their hull by the same monotone chain (:mod:`~snake_head_planner.model.hull_kernel`),
and the signed distance of each ground point to it by
:func:`~snake_head_planner.judge.margin_kernel.signed_margins` (``signed_margin``'s arithmetic,
edge by edge). A configuration is *certain* when its points are finite, span a polygon of three
or more vertices and are far from collinear (the smaller singular value of the centred points above
``thin`` times the larger, where ``support_polygon`` asks for 1e-9): there it has the same
hull and the same margins as ``signed_margin(support_polygon(...))``; the others are left to it.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.judge.margin_kernel import signed_margins
from snake_head_planner.model.compiled import kernel
from snake_head_planner.model.hull_kernel import monotone_chain


@kernel
def support_margins(pts, xy, height, n_base, turn_tol, thin):  # pragma: no cover - compiled
    """(N, Q) margins, m, of the points ``xy`` (N, Q, 2) to the support polygon of chain points
    ``pts`` (N, P, 3) (ground: index <= ``n_base`` or z <= ``height`` (N, P)), and (N,) bool
    certain."""
    n, p, q = pts.shape[0], pts.shape[1], xy.shape[1]
    out = np.zeros((n, q))
    certain = np.zeros(n, np.bool_)
    ground = np.empty((p, 2))
    for c in range(n):
        finite = True
        for i in range(p):
            for d in range(3):
                if not np.isfinite(pts[c, i, d]):
                    finite = False
        for j in range(q):
            if not (np.isfinite(xy[c, j, 0]) and np.isfinite(xy[c, j, 1])):
                finite = False
        if not finite:
            continue
        k = 0
        for i in range(p):
            if i > n_base and not pts[c, i, 2] <= height[c, i]:
                continue
            x, y = pts[c, i, 0], pts[c, i, 1]
            s = k  # insertion by (x, y), stable as Python's sort
            while s > 0 and (ground[s - 1, 0] > x or (ground[s - 1, 0] == x and ground[s - 1, 1] > y)):
                ground[s, 0], ground[s, 1] = ground[s - 1, 0], ground[s - 1, 1]
                s -= 1
            ground[s, 0], ground[s, 1] = x, y
            k += 1
        if k < 3:
            continue
        mx, my = 0.0, 0.0
        for i in range(k):
            mx += ground[i, 0]
            my += ground[i, 1]
        mx, my = mx / k, my / k
        sxx, sxy, syy = 0.0, 0.0, 0.0
        for i in range(k):
            dx, dy = ground[i, 0] - mx, ground[i, 1] - my
            sxx += dx * dx
            sxy += dx * dy
            syy += dy * dy
        big = 0.5 * (sxx + syy) + np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)  # the larger eigenvalue
        if not big > 0.0 or not (sxx * syy - sxy * sxy) > thin * thin * big * big:
            continue
        hull = monotone_chain(ground[:k], turn_tol)
        m = hull.shape[0]
        if m < 3:
            continue
        certain[c] = True
        out[c] = signed_margins(hull, xy[c])[0]
    return out, certain
