"""Convex hull of ground contact points (the sim's contact polygon): the suite's one 2-D hull
(:func:`~snake_head_planner.model.primitives.hull_indices`, compiled where numba builds it) over
the contact points merged to ``_HULL_DECIMALS``."""

from __future__ import annotations

import numpy as np

from snake_head_planner.model import primitives
from snake_head_planner.model.compiled import plain
from snake_head_planner.model.types import FloatArray

_HULL_DECIMALS = 7  # contact points within 0.1 um are one point (the same box corner, step after step)
_SCALE = 10.0**_HULL_DECIMALS  # np.round's factor for those decimals (the compiled merge's)


def warm() -> bool:
    """Compile or load the hull's kernels now (the simulation's start-up), not at the first window."""
    merge = primitives.merge_kernel() is not None
    return primitives.hull_kernel_ready() and merge


def _merged_sorted(points: FloatArray) -> FloatArray:
    """(N, 2) ``points`` rounded to ``_HULL_DECIMALS``, repeats merged, sorted by (x, y): the
    ``sorted(set(...))`` of :func:`hull_ccw_reference` in numpy (a stable sort keeps a repeat's
    first occurrence, as the set does)."""
    r = np.round(np.asarray(points, dtype=float).reshape(-1, 2), _HULL_DECIMALS)
    if r.shape[0] < 2:
        return r
    r = r[np.lexsort((r[:, 1], r[:, 0]))]
    keep = np.empty(r.shape[0], dtype=bool)
    keep[0] = True
    np.any(r[1:] != r[:-1], axis=1, out=keep[1:])
    return r[keep]


def hull_ccw(points: FloatArray, compiled: bool = True) -> FloatArray:
    """(M, 2) counter-clockwise convex hull of (N, 2) points, m.

    Points equal to ``_HULL_DECIMALS`` decimals are merged and collinear points dropped, so a segment
    gives its two ends and a single point itself. The merge and the chain run compiled where numba
    builds them (:func:`~snake_head_planner.model.hull_kernel.merged_sorted`,
    :func:`~snake_head_planner.model.primitives.hull_of_sorted`); ``compiled=False`` runs the numpy
    merge and the Python chain. Both give :func:`hull_ccw_reference`'s vertices exactly.
    """
    merge = primitives.merge_kernel() if compiled else None
    flat = np.asarray(points, dtype=float).reshape(-1, 2)
    if merge is not None and np.isfinite(flat).all():  # _merged_sorted's points, compiled (its sort
        pts = merge(plain(flat), _SCALE)  # orders finite points only): ~3x faster for a window's 1,100
    else:
        pts = _merged_sorted(points)
    if pts.shape[0] < 3:
        return pts.copy()
    return primitives.hull_of_sorted(pts, compiled)


def hull_ccw_reference(points: FloatArray) -> FloatArray:
    """:func:`hull_ccw` the plain way, the reference its tests compare with: merged with a set of
    rounded tuples, then :func:`~snake_head_planner.model.primitives.hull_indices`."""
    pts = np.array(sorted(set(map(tuple, np.round(np.asarray(points, dtype=float), _HULL_DECIMALS).tolist()))),
                   dtype=float).reshape(-1, 2)
    if pts.shape[0] < 3:
        return pts
    return pts[primitives.hull_indices(pts)]
