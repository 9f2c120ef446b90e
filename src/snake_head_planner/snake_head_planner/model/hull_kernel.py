"""The 2-D hull's monotone chain, compiled: the twin of :func:`~snake_head_planner.model.primitives.hull_indices`.

Andrew's monotone chain over points already sorted by (x, y) without repeats, the same
comparisons in the same order as ``hull_indices`` (its reference), so the hull is the same
vertices, bit for bit (:func:`~snake_head_planner.model.primitives.hull_of_sorted`). The sim's
contact polygon needs it: a stability window of 40 steps has ~1,200 contact points, ~220
distinct after rounding, and the Python chain took ~0.5 ms of the window's 2 ms.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def monotone_chain(pts, turn_tol):  # pragma: no cover - compiled
    """(M, 2) counter-clockwise hull of ``pts`` (N, 2), N >= 3, sorted by (x, y) without repeats;
    a turn counts when its cross product exceeds ``turn_tol`` (m^2)."""
    n = pts.shape[0]
    out = np.empty((2 * n, 2))
    k = 0
    for i in range(n):  # lower half, left to right
        px, py = pts[i, 0], pts[i, 1]
        while k >= 2:
            ax, ay, bx, by = out[k - 2, 0], out[k - 2, 1], out[k - 1, 0], out[k - 1, 1]
            if (bx - ax) * (py - ay) - (by - ay) * (px - ax) > turn_tol:
                break
            k -= 1
        out[k, 0], out[k, 1] = px, py
        k += 1
    lower = k - 1  # its last point starts the upper half
    start = k - 1
    k = start
    for i in range(n - 1, -1, -1):  # upper half, right to left, on a stack of its own
        px, py = pts[i, 0], pts[i, 1]
        while k - start >= 2:
            ax, ay, bx, by = out[k - 2, 0], out[k - 2, 1], out[k - 1, 0], out[k - 1, 1]
            if (bx - ax) * (py - ay) - (by - ay) * (px - ax) > turn_tol:
                break
            k -= 1
        out[k, 0], out[k, 1] = px, py
        k += 1
    # as hull_indices: the lower half and the upper half, each without its last point
    hull = np.empty((lower + (k - start - 1), 2))
    hull[:lower] = out[:lower]
    hull[lower:] = out[start:k - 1]
    return hull


@kernel
def merged_sorted(pts, scale):  # pragma: no cover - compiled
    """(K, 2) finite ``pts`` (N, 2) rounded to 1 / ``scale`` (np.round's steps: x * scale, rint,
    / scale), repeats merged, sorted by (x, y): the twin of ``snake_head_sim``'s numpy merge
    (np.lexsort, stable, keeping a repeat's first occurrence). One quicksort by x, each run of
    equal x put in order of y by insertion (a run is mostly one point's repeats: nothing moves),
    then each group of equal points written as its first occurrence (the lowest index: what
    np.lexsort's stable order keeps, which tells 0.0 from -0.0)."""
    n = pts.shape[0]
    r = np.empty((n, 2))
    for i in range(n):
        r[i, 0] = np.rint(pts[i, 0] * scale) / scale
        r[i, 1] = np.rint(pts[i, 1] * scale) / scale
    if n < 2:
        return r
    order = np.argsort(r[:, 0])
    i = 0
    while i < n:
        x = r[order[i], 0]
        j = i + 1
        while j < n and r[order[j], 0] == x:
            j += 1
        for a in range(i + 1, j):
            v = order[a]
            yv = r[v, 1]
            b = a - 1
            while b >= i and r[order[b], 1] > yv:
                order[b + 1] = order[b]
                b -= 1
            order[b + 1] = v
        i = j
    out = np.empty((n, 2))
    k = 0
    first = n  # index of the current group's first occurrence
    for i in order:
        x, y = r[i, 0], r[i, 1]
        if k == 0 or x != out[k - 1, 0] or y != out[k - 1, 1]:
            out[k, 0], out[k, 1] = x, y
            first = i
            k += 1
        elif i < first:
            out[k - 1, 0], out[k - 1, 1] = x, y
            first = i
    return out[:k].copy()
