"""Small geometry kernels for :mod:`~snake_head_planner.judge.fast_validity`: one configuration at a time, few pairs.

Plain numpy (or plain Python where numpy's per-call overhead exceeds the work) versions of
the segment distance, the oriented-box separating-axis test and the suite's 2-D convex hull
(:func:`hull_indices`), tuned for the <= 120 link pairs and <= 18 ground points of one snake
state. Metres.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model import compiled as compiled_kernels
from snake_head_planner.model.types import FloatArray

_PARALLEL_TOL = 1e-12  # as validity: sin^2 below which two axes count as parallel
# relative area (2 A / span^2) below which a hull counts as a sliver: stability's own
# degenerate handling (a segment) applies, as its SVD spread test would decide
_SLIVER = 1e-6
# m², the cross product a hull vertex's two edges must exceed: a point within ~1e-11 m of the
# line of its neighbours (collinear joints of a straight stretch, to rounding) is no vertex
HULL_TURN_TOL = 1e-12
_NEXT = np.array([1, 2, 0])  # cyclic successor of an axis index
_NEXT2 = np.array([2, 0, 1])


def hull_indices(points: FloatArray, turn_tol: float = HULL_TURN_TOL) -> list[int]:
    """Indices of the convex hull's vertices of (N, 2) points, counter-clockwise from the lowest
    x (then y): Andrew's monotone chain, the one 2-D hull of the suite (the sim's contact
    polygon, the support polygon of Eq. (25), the fast judge). Plain Python: for the few dozen
    points of one snake state it is several times faster than Qhull's set-up.

    A vertex must turn by more than ``turn_tol`` (m², the cross product of its two edges), so
    collinear points, to rounding, and repeated ones are none (as Qhull merges them within its
    precision); degenerate sets give two indices (the ends of a
    segment) or one (a single point), none for no points.
    """
    return _hull_of_list(np.asarray(points, dtype=float).reshape(-1, 2).tolist(), turn_tol)


def _hull_of_list(pts: list, turn_tol: float) -> list[int]:
    """:func:`hull_indices` of points given as a list of [x, y]."""
    order = sorted(range(len(pts)), key=pts.__getitem__)

    def half(seq: list[int]) -> list[int]:
        chain: list[int] = []
        for i in seq:
            px, py = pts[i]
            while len(chain) >= 2:
                (ox, oy), (ax, ay) = pts[chain[-2]], pts[chain[-1]]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > turn_tol:
                    break
                chain.pop()
            chain.append(i)
        return chain[:-1]

    if not order:
        return []
    hull = half(order) + half(order[::-1])
    if len(hull) == 2 and pts[hull[0]] == pts[hull[1]] or not hull:
        return [order[0]]
    return hull


def hull_of_sorted(pts: FloatArray, compiled: bool = True) -> FloatArray:
    """(M, 2) counter-clockwise hull of (N, 2) points sorted by (x, y) without repeats, N >= 3:
    :func:`hull_indices`' vertices, by its compiled twin (:mod:`~snake_head_planner.model.hull_kernel`)
    where numba builds it (``compiled=False``: by ``hull_indices`` itself)."""
    kernel = _hull_kernel() if compiled else None
    if kernel is not None:
        return kernel.monotone_chain(pts, HULL_TURN_TOL)
    return pts[hull_indices(pts)]


def _hull_kernel():
    """:mod:`~snake_head_planner.model.hull_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("2-D hull", "snake_head_planner.model.hull_kernel", warm_hull_kernel)


def hull_kernel_ready() -> bool:
    """Whether :func:`hull_of_sorted` runs compiled here (compiling or loading the kernel now)."""
    return _hull_kernel() is not None


def warm_hull_kernel() -> None:
    """Compile or load the hull's kernel now (``compile_kernels``, a simulation's start-up)."""
    from snake_head_planner.model import hull_kernel

    hull_kernel.monotone_chain(np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]), HULL_TURN_TOL)


def merge_kernel():
    """:func:`~snake_head_planner.model.hull_kernel.merged_sorted` where it can run here, else None
    (the sim's contact points, rounded, merged and sorted before their hull)."""
    module = compiled_kernels.kernel_module("contact merge", "snake_head_planner.model.hull_kernel", warm_merge_kernel)
    return None if module is None else module.merged_sorted


def warm_merge_kernel() -> None:
    """Compile or load the contact merge's kernel now (``compile_kernels``, a simulation's start-up)."""
    from snake_head_planner.model import hull_kernel

    hull_kernel.merged_sorted(np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]), 1e7)


def frame_kernel():
    """:mod:`~snake_head_planner.model.frame_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("Bishop frame", "snake_head_planner.model.frame_kernel", warm_frame_kernel)


def warm_frame_kernel() -> None:
    """Compile or load the Bishop frame's kernel now: a quarter circle's three samples."""
    from snake_head_planner.model import frame_kernel as module

    pts = np.array([[[1.0, 0.0, 0.0], [0.7, 0.7, 0.0], [0.0, 1.0, 0.0]]])
    module.frames(pts, np.array([[[0.0, 1.0, 0.0], [-0.7, 0.7, 0.0], [-1.0, 0.0, 0.0]]]), np.array([[0.0, 0.0, 1.0]]))


def hull_ccw(points: FloatArray) -> list[tuple] | None:
    """Convex hull of (N, 2) points as a counter-clockwise list of (x, y) (:func:`hull_indices`);
    None when it has fewer than 3 vertices or a sliver's area (left to ``stability.support_polygon``)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
    hull = [tuple(pts[i]) for i in _hull_of_list(pts, HULL_TURN_TOL)]
    if len(hull) < 3:
        return None
    xs, ys = [p[0] for p in hull], [p[1] for p in hull]
    span = max(max(xs) - min(xs), max(ys) - min(ys))
    area2 = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(hull, hull[1:] + hull[:1]))
    return hull if area2 > _SLIVER * span * span else None


def _unit_clip(x: FloatArray) -> FloatArray:
    """``x`` clipped to [0, 1] (two ufunc calls: np.clip's wrapper costs more than the work)."""
    return np.minimum(np.maximum(x, 0.0), 1.0)


def segment_distances(p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray) -> FloatArray:
    """(K,) distances between segments [p1, q1] and [p2, q2] (K, 3) (Ericson, Real-Time
    Collision Detection, Sec. 5.1.9; the same clamping as ``validity``). The five dot products
    come from one Gram matrix of (d1, d2, r); segments have positive lengths."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    v = np.stack((d1, d2, r), axis=1)  # (K, 3 vectors, 3)
    g = v @ v.transpose(0, 2, 1)
    a, b, c, e, f = g[:, 0, 0], g[:, 0, 1], g[:, 0, 2], g[:, 1, 1], g[:, 1, 2]
    denom = a * e - b * b
    skew = denom > _PARALLEL_TOL * a * e
    # parallel axes: any s works; s = 0 and the clamping below find the closest pair
    s = np.where(skew, _unit_clip((b * f - c * e) / np.where(skew, denom, 1.0)), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0.0, _unit_clip(-c / a), np.where(t > 1.0, _unit_clip((b - c) / a), s))
    t = _unit_clip(t)
    gap = r + s[:, None] * d1 - t[:, None] * d2
    return np.sqrt((gap * gap).sum(axis=1))


def separating_gaps(rot: FloatArray, centres: FloatArray, half: FloatArray, a: FloatArray, b: FloatArray, *,
                    compiled: bool = False) -> FloatArray:
    """(K,) largest gap between boxes a and b (K,) over the 15 separating axes, m (Gottschalk's
    OBB test): < 0 exactly when the boxes overlap, then by the overlap's depth or less.

    Args:
        rot: (17, 3, 3) box rotations; centres: (17, 3) box centres; half: (17, 3) half extents.
        compiled: pair by pair in :mod:`~snake_head_planner.model.obb_kernel` where numba builds
            it (the self-collision sweep's many pairs); this numpy code, its twin, otherwise (the
            fast judge's numpy path keeps it, the reference of its own kernel).
    """
    kernel = _obb_kernel() if compiled else None
    if kernel is not None:
        plain = compiled_kernels.plain
        return kernel.separating_gaps(plain(rot), plain(centres), plain(half), plain(a, np.int64), plain(b, np.int64),
                                      _PARALLEL_TOL)
    rot_a = rot[a]
    r = np.swapaxes(rot_a, 1, 2) @ rot[b]  # (K, 3, 3) b's axes in a's frame
    t = np.einsum("kci,kc->ki", rot_a, centres[b] - centres[a])  # (K, 3)
    ha, hb = half[a], half[b]
    ar = np.abs(r)
    gap_a = np.abs(t) - ha - np.einsum("kij,kj->ki", ar, hb)
    gap_b = np.abs(np.einsum("ki,kij->kj", t, r)) - np.einsum("ki,kij->kj", ha, ar) - hb
    i1, i2 = _NEXT[:, None], _NEXT2[:, None]
    j1, j2 = _NEXT[None, :], _NEXT2[None, :]
    ii, jj = np.arange(3)[:, None], np.arange(3)[None, :]
    centre_sep = np.abs(t[:, i2] * r[:, i1, jj] - t[:, i1] * r[:, i2, jj])
    reach = ha[:, i1] * ar[:, i2, jj] + ha[:, i2] * ar[:, i1, jj] + hb[:, j1] * ar[:, ii, j2] + hb[:, j2] * ar[:, ii, j1]
    sin2 = 1.0 - r * r
    ok = sin2 > _PARALLEL_TOL
    gap_x = np.where(ok, (centre_sep - reach) / np.sqrt(np.where(ok, sin2, 1.0)), -np.inf)
    return np.maximum(np.maximum(gap_a.max(axis=1), gap_b.max(axis=1)), gap_x.reshape(len(a), 9).max(axis=1))


def _obb_kernel():
    """:mod:`~snake_head_planner.model.obb_kernel` where it can run here, else None (imported on first use)."""
    return compiled_kernels.kernel_module("separating axes", "snake_head_planner.model.obb_kernel", warm_obb_kernel)


def warm_obb_kernel() -> None:
    """Compile or load the separating-axis kernel now (``compile_kernels``)."""
    from snake_head_planner.model import obb_kernel

    rot = np.broadcast_to(np.eye(3), (2, 3, 3)).copy()
    idx = np.zeros(1, dtype=np.int64)
    obb_kernel.separating_gaps(rot, np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.full((2, 3), 0.1), idx, idx + 1, _PARALLEL_TOL)


def certified_hull_edges(points: FloatArray, present: FloatArray, tol: float) -> tuple[FloatArray, FloatArray]:
    """Convex hulls of many small 2-D point sets at once, with a certificate.

    Args:
        points: (M, P, 2) points, m; present: (M, P) bool, which of them belong to each set;
        tol: m, the clearance asked of every hull edge.

    Returns:
        edges (M, P, P) bool: i -> j is a counter-clockwise hull edge of set m, and certain
        (M,) bool: every other point of the set lies more than ``tol`` to the left of every
        edge's line, or on it to rounding (within one ulp of the coordinates) and inside the
        edge by more than ``tol``; and the edges close one polygon of >= 3 vertices with a
        thick area. No near-collinear vertex, duplicate or
        point near the boundary: :func:`hull_indices` returns exactly these vertices (collinear
        points on an edge are no vertices there either). Sets not certain are left to it.
    """
    d = points[:, None, :, :] - points[:, :, None, :]  # d[m, i, j] = p_j - p_i
    # cross[m, i, j, k] > 0: k strictly left of i -> j; along: (p_k - p_i) . (p_j - p_i)
    cross = d[:, :, :, None, 0] * d[:, :, None, :, 1] - d[:, :, :, None, 1] * d[:, :, None, :, 0]
    along = d[:, :, :, None, 0] * d[:, :, None, :, 0] + d[:, :, :, None, 1] * d[:, :, None, :, 1]
    length = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)[..., None]  # (M, P, P, 1)
    scale = np.abs(np.where(present[..., None], points, 0.0)).max(axis=(1, 2))[:, None, None, None]
    on_line = (np.abs(cross) <= np.finfo(float).eps * scale * length) & (along > tol * length) & (
        along < length * (length - tol))
    p = points.shape[1]
    eye = np.eye(p, dtype=bool)
    skip = ~present[:, None, None, :] | eye[None, :, None, :] | eye[None, None, :, :]
    clear = np.all((cross > tol * length) | on_line | skip, axis=-1)
    edges = clear & present[:, :, None] & present[:, None, :] & ~eye
    out_deg, in_deg = edges.sum(axis=2), edges.sum(axis=1)
    n_edges = out_deg.sum(axis=1)
    closed = np.all(out_deg == in_deg, axis=1) & (n_edges >= 3)
    # twice the area (shoelace over the edges) against the spread: not a sliver
    shoelace = points[:, :, None, 0] * points[:, None, :, 1] - points[:, None, :, 0] * points[:, :, None, 1]
    area2 = np.where(edges, shoelace, 0.0).sum(axis=(1, 2))
    big = np.where(present[..., None], points, np.nan)
    span = np.nanmax(np.nanmax(big, axis=1) - np.nanmin(big, axis=1), axis=1)
    return edges, closed & (area2 > _SLIVER * span * span)


def rotation_minimizing_frames(points: FloatArray, tangents: FloatArray, r0: FloatArray, *,
                               compiled: bool = True) -> FloatArray:
    """``geometry.rotation_minimizing_frames`` for a batch (N, M, 3) of curves, r0 (N, 3): the
    same double reflection (Wang et al. 2008), each step's two reflections applied to the
    reference vector directly (r − 2 (v·r)/(v·v) v, twice) instead of building the 3 × 3 maps
    and multiplying them (two tiny BLAS products per step and curve); the values agree to rounding.
    Curve by curve in :mod:`~snake_head_planner.model.frame_kernel` where numba builds it
    (``compiled=False``: this numpy loop over the steps, its reference).
    """
    kernel = frame_kernel() if compiled else None
    if kernel is not None:
        p = compiled_kernels.plain
        return kernel.frames(p(points), p(tangents), p(r0))
    v1 = np.diff(points, axis=-2)  # (N, M - 1, 3)
    c1 = np.einsum("nmi,nmi->nm", v1, v1)
    c1 = np.where(c1 > 0, c1, 1.0)
    t0 = tangents[:, :-1]
    t_l = t0 - ((2.0 / c1) * np.einsum("nmi,nmi->nm", v1, t0))[..., None] * v1
    v2 = tangents[:, 1:] - t_l
    c2 = np.einsum("nmi,nmi->nm", v2, v2)
    c2 = np.where(c2 > 0, c2, 1.0)
    # per step, components as contiguous (N,) rows
    a1 = np.ascontiguousarray((2.0 / c1).T)  # (M - 1, N)
    a2 = np.ascontiguousarray((2.0 / c2).T)
    p1 = np.ascontiguousarray(np.moveaxis(v1, (1, 2), (0, 1)))  # (M - 1, 3, N)
    p2 = np.ascontiguousarray(np.moveaxis(v2, (1, 2), (0, 1)))
    m = points.shape[1]
    out = np.empty((m, 3, points.shape[0]))
    r = np.array(np.asarray(r0, dtype=float).T)  # (3, N)
    out[0] = r
    dot = np.empty(points.shape[0])
    tmp = np.empty(points.shape[0])
    for i in range(m - 1):
        for v, a in ((p1[i], a1[i]), (p2[i], a2[i])):
            np.multiply(v[0], r[0], out=dot)
            dot += np.multiply(v[1], r[1], out=tmp)
            dot += np.multiply(v[2], r[2], out=tmp)
            dot *= a
            r -= dot * v
        out[i + 1] = r
    return np.moveaxis(out, (0, 1), (1, 2))
