"""Convex hull of ground contact points (the sim's contact polygon)."""

from __future__ import annotations

import numpy as np

from snake_head_planner.model import compiled as _compiled
from snake_head_planner.model.types import FloatArray

_HULL_DECIMALS = 7  # contact points within 0.1 um are one point (the same box corner, step after step)
_HULL_TURN_TOL = 1e-12  # m^2, cross products below this are collinear, not a turn


def _chain_kernel():
    """:mod:`~snake_head_sim.core.hull_kernel` where it can run here, else None (imported on first use)."""
    if not _compiled.available("contact hull", _warm_chain):
        return None
    from snake_head_sim.core import hull_kernel

    return hull_kernel


def _warm_chain() -> None:
    from snake_head_sim.core import hull_kernel

    hull_kernel.monotone_chain(np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]), _HULL_TURN_TOL)


def warm() -> bool:
    """Compile or load the hull's kernel now (the simulation's start-up), not at the first window."""
    return _chain_kernel() is not None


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


def _half(seq: list) -> list:
    out: list = []
    for p in seq:
        while len(out) >= 2:
            (ax, ay), (bx, by) = out[-2], out[-1]
            if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > _HULL_TURN_TOL:
                break
            out.pop()
        out.append(p)
    return out


def hull_ccw(points: FloatArray, compiled: bool = True) -> FloatArray:
    """(M, 2) counter-clockwise convex hull of (N, 2) points, m (Andrew's monotone chain).

    Points equal to ``_HULL_DECIMALS`` decimals are merged and collinear points dropped, so a segment
    gives its two ends and a single point itself. The chain runs compiled
    (:mod:`~snake_head_sim.core.hull_kernel`) where numba builds it; ``compiled=False`` runs it in
    Python. Both give :func:`hull_ccw_reference`'s vertices exactly.
    """
    pts = _merged_sorted(points)
    if pts.shape[0] < 3:
        return pts.copy()
    chain = _chain_kernel() if compiled else None
    if chain is not None:
        return chain.monotone_chain(pts, _HULL_TURN_TOL)
    seq = pts.tolist()
    return np.array(_half(seq)[:-1] + _half(seq[::-1])[:-1], dtype=float)


def hull_ccw_reference(points: FloatArray) -> FloatArray:
    """:func:`hull_ccw` as it was first written, the reference its tests compare with: merged
    with a set of rounded tuples, the chain in Python. Plain Python over a few dozen contact
    points is several times faster here than Qhull's set-up."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points, dtype=float), _HULL_DECIMALS).tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)
    hull = _half(pts)[:-1] + _half(pts[::-1])[:-1]
    return np.array(hull, dtype=float)
