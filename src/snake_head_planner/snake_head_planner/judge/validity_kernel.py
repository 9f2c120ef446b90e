"""The judge's cheap path for one state, compiled:
:meth:`~snake_head_planner.judge.fast_validity.FastValidity.is_valid`.

The same tests in the same order as the numpy twin in :mod:`~snake_head_planner.judge.fast_validity` (whose module
docstring derives each bound), on the same numbers and thresholds, written as loops over one
state so that numba compiles them into one call: joint limits, forward kinematics, the upper
part's lowest box corner above the ground, the clear height, Algorithm 1's d_min against the
spheres, the centre of mass (Eq. 26) inside the support polygon (the base joints' hull first,
then the hull of every chain point on the ground: Andrew's monotone chain as
``primitives.hull_ccw``), and self-collision of the non-adjacent link boxes (centre bound,
quarter balls, capsule distance, then the 15 separating axes).

A state's answer is a code: :data:`VALID`, :data:`REFUSED`, or :data:`UNDECIDED` where the twin
must decide (a support polygon that is a sliver or a segment, or a centre of mass on or
outside the hull with no margin asked: the twin's exact ``stability.signed_margin``); a
refusal the kernel finds on the way is final. Metres, radians, world frame.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.discretize.window_kernel import chain_frames
from snake_head_planner.judge import kernel as judge
from snake_head_planner.model.compiled import kernel
from snake_head_planner.model.obb_kernel import box_gap

# the judge's own comparisons, compiled from its code: nothing here writes one again, and a
# judge whose functions were replaced (a test refusing every state) is not this kernel's —
# FastValidity then runs its numpy steps (see judged_here)
_JUDGE = (judge.limits_ok, judge.self_free, judge.ground_ok, judge.support_ok, judge.obstacle_ok)
_limits_ok, _self_free, _ground_ok, _support_ok, _obstacle_ok = (kernel(f) for f in _JUDGE)


def judged_here() -> bool:
    """Whether the judge's comparisons are still those this kernel was compiled from."""
    return _JUDGE == (judge.limits_ok, judge.self_free, judge.ground_ok, judge.support_ok, judge.obstacle_ok)

VALID, REFUSED, UNDECIDED = 0, 1, 2

# prm: the thresholds, in this order (FastValidity._kernel_parameters fills it)
P_JOINT_TOL, P_GROUND_TOL, P_GROUND_Z, P_CLEAR_LIMIT, P_SPHERE_PAD, P_OBSTACLE_NEED, P_COM_NEED, \
    P_CONTACT_HEIGHT, P_RHO, P_SELF_TOL, P_HALF_W, P_HALF_H, P_SLIVER, P_PARALLEL = range(14)
N_PARAMETERS = 14


@kernel
def _hull_lines(xy, count, lines, sliver):  # pragma: no cover - compiled
    """Edge lines (n_x, n_y, offset) with inward unit normals of the CCW convex hull of the
    first ``count`` rows of ``xy`` (K, 2) into ``lines``; their number, or 0 for fewer than
    3 vertices or a sliver (area below ``sliver`` times the squared span), as hull_ccw."""
    pts = np.empty((count, 2))
    k = 0
    for i in range(count):  # sorted, distinct (insertion sort: <= 18 points)
        x, y = xy[i, 0], xy[i, 1]
        pos = k
        duplicate = False
        for j in range(k):
            if pts[j, 0] == x and pts[j, 1] == y:
                duplicate = True
                break
            if x < pts[j, 0] or (x == pts[j, 0] and y < pts[j, 1]):
                pos = j
                break
        if duplicate:
            continue
        for j in range(k, pos, -1):
            pts[j, 0], pts[j, 1] = pts[j - 1, 0], pts[j - 1, 1]
        pts[pos, 0], pts[pos, 1] = x, y
        k += 1
    if k < 3:
        return 0
    hull = np.empty((2 * k, 2))
    h = 0
    for sweep in range(2):
        start = h
        for idx in range(k):
            i = idx if sweep == 0 else k - 1 - idx
            px, py = pts[i, 0], pts[i, 1]
            while h - start >= 2:
                ox, oy = hull[h - 2, 0], hull[h - 2, 1]
                ax, ay = hull[h - 1, 0], hull[h - 1, 1]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 0.0:
                    break
                h -= 1
            hull[h, 0], hull[h, 1] = px, py
            h += 1
        h -= 1  # each chain's last point starts the other
    if h < 3:
        return 0
    xmin = xmax = hull[0, 0]
    ymin = ymax = hull[0, 1]
    area2 = 0.0
    for i in range(h):
        x0, y0 = hull[i, 0], hull[i, 1]
        x1, y1 = hull[(i + 1) % h, 0], hull[(i + 1) % h, 1]
        area2 += x0 * y1 - x1 * y0
        xmin, xmax = min(xmin, x0), max(xmax, x0)
        ymin, ymax = min(ymin, y0), max(ymax, y0)
    span = max(xmax - xmin, ymax - ymin)
    if not area2 > sliver * span * span:
        return 0
    for i in range(h):
        x0, y0 = hull[i, 0], hull[i, 1]
        x1, y1 = hull[(i + 1) % h, 0], hull[(i + 1) % h, 1]
        ex, ey = x1 - x0, y1 - y0
        norm = math.hypot(ex, ey)
        nx, ny = -ey / norm, ex / norm
        lines[i, 0], lines[i, 1], lines[i, 2] = nx, ny, nx * x0 + ny * y0
    return h


@kernel
def _inner_margin(lines, count, x, y):  # pragma: no cover - compiled
    """Distance of (x, y) to the nearest of ``count`` edge lines (> 0 inside)."""
    margin = np.inf
    for i in range(count):
        margin = min(margin, lines[i, 0] * x + lines[i, 1] * y - lines[i, 2])
    return margin


@kernel
def _segment_distance(pts, i, j, parallel):  # pragma: no cover - compiled
    """Distance between segments [pts[i], pts[i + 1]] and [pts[j], pts[j + 1]]
    (primitives.segment_distances), in scalars: no temporaries."""
    d1x, d1y, d1z = pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1], pts[i + 1, 2] - pts[i, 2]
    d2x, d2y, d2z = pts[j + 1, 0] - pts[j, 0], pts[j + 1, 1] - pts[j, 1], pts[j + 1, 2] - pts[j, 2]
    rx, ry, rz = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1], pts[i, 2] - pts[j, 2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    b = d1x * d2x + d1y * d2y + d1z * d2z
    c = d1x * rx + d1y * ry + d1z * rz
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    denom = a * e - b * b
    s = 0.0
    if denom > parallel * a * e:
        s = min(max((b * f - c * e) / denom, 0.0), 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / a, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    gx, gy, gz = rx + s * d1x - t * d2x, ry + s * d1y - t * d2y, rz + s * d1z - t * d2z
    return math.sqrt(gx * gx + gy * gy + gz * gz)


@kernel
def state_code(q, spheres, base, axes, lengths, lower, upper, mass, half, pa, pb, reach2, ball_reach2, nb,
               prm):  # pragma: no cover - compiled
    """:data:`VALID` / :data:`REFUSED` / :data:`UNDECIDED` of joint angles ``q`` (16,) rad,
    finite, against ``spheres`` (M, 4). ``pa``, ``pb`` (P,): every non-adjacent link pair;
    ``reach2``, ``ball_reach2``: their centre and quarter-ball bounds squared (m²)."""
    n = lengths.shape[0]
    violation = 0.0
    for j in range(q.shape[0]):
        violation = max(violation, max(q[j] - upper[j], 0.0) + max(lower[j] - q[j], 0.0))
    if not _limits_ok(violation, prm[P_JOINT_TOL]):
        return REFUSED
    frames = np.zeros((n, 4, 4))
    frames[0] = base
    chain_frames(axes, lengths, q, frames, 0)
    rot = np.empty((n, 3, 3))
    origin = np.empty((n, 3))
    for i in range(n):
        for c in range(3):
            origin[i, c] = frames[i, c, 3]
            for d in range(3):
                rot[i, c, d] = frames[i, c, d]
    lowest = np.inf
    for i in range(nb, n):
        corner = lengths[i] * rot[i, 2, 0]
        z = origin[i, 2] + min(corner, 0.0) - prm[P_HALF_W] * abs(rot[i, 2, 1]) - prm[P_HALF_H] * abs(rot[i, 2, 2])
        lowest = min(lowest, z)
    if not _ground_ok(lowest - prm[P_GROUND_Z], prm[P_GROUND_TOL]):
        return REFUSED
    points = np.empty((n + 1, 3))
    for i in range(n):
        points[i, 0], points[i, 1], points[i, 2] = origin[i, 0], origin[i, 1], origin[i, 2]
    for c in range(3):
        points[n, c] = origin[n - 1, c] + rot[n - 1, c, 0] * lengths[n - 1]
    clear = np.inf
    for i in range(nb + 2, n + 1):
        clear = min(clear, points[i, 2])
    if not _ground_ok(clear - prm[P_CLEAR_LIMIT], 0.0):
        return REFUSED
    if spheres.shape[0]:
        d_min = np.inf
        for k in range(n):
            sx = points[k + 1, 0] - points[k, 0]
            sy = points[k + 1, 1] - points[k, 1]
            sz = points[k + 1, 2] - points[k, 2]
            seg2 = sx * sx + sy * sy + sz * sz
            for m in range(spheres.shape[0]):
                rx, ry, rz = spheres[m, 0] - points[k, 0], spheres[m, 1] - points[k, 1], spheres[m, 2] - points[k, 2]
                t = min(max((rx * sx + ry * sy + rz * sz) / seg2, 0.0), 1.0)
                gx, gy, gz = rx - t * sx, ry - t * sy, rz - t * sz
                d_min = min(d_min, math.sqrt(gx * gx + gy * gy + gz * gz) - spheres[m, 3] - prm[P_SPHERE_PAD])
        if not _obstacle_ok(d_min, prm[P_OBSTACLE_NEED]):
            return REFUSED
    centres = np.empty((n, 3))
    com_x = com_y = 0.0
    for i in range(n):
        for c in range(3):
            centres[i, c] = origin[i, c] + rot[i, c, 0] * (0.5 * lengths[i])
        com_x += mass[i] * centres[i, 0]
        com_y += mass[i] * centres[i, 1]
    code = VALID
    need = prm[P_COM_NEED]
    ground = np.empty((n + 1, 2))
    lines = np.empty((2 * (n + 1), 3))
    for i in range(nb + 1):
        ground[i, 0], ground[i, 1] = points[i, 0], points[i, 1]
    count = _hull_lines(ground, nb + 1, lines, prm[P_SLIVER])
    margin = _inner_margin(lines, count, com_x, com_y) if count else -np.inf
    if not _support_ok(margin, need):  # the base joints' polygon does not decide it: every point on the ground
        k = nb + 1
        for i in range(nb + 1, n + 1):
            if points[i, 2] <= prm[P_CONTACT_HEIGHT]:
                ground[k, 0], ground[k, 1] = points[i, 0], points[i, 1]
                k += 1
        if k > nb + 1:
            count = _hull_lines(ground, k, lines, prm[P_SLIVER])
        if count == 0:
            code = UNDECIDED  # a sliver or a segment: stability's degenerate polygon
        else:
            margin = _inner_margin(lines, count, com_x, com_y)
            if margin <= 0.0 and not need > 0.0:
                code = UNDECIDED  # on or outside the boundary: the exact signed margin decides
            elif not _support_ok(margin, need):
                return REFUSED
    rho2 = 2.0 * prm[P_RHO]
    r, ar, t3 = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    for k in range(pa.shape[0]):
        a, b = pa[k], pb[k]
        dx, dy, dz = centres[a, 0] - centres[b, 0], centres[a, 1] - centres[b, 1], centres[a, 2] - centres[b, 2]
        if not dx * dx + dy * dy + dz * dz < reach2[k]:
            continue
        near = np.inf
        for i in range(4):  # each quarter of a capsule lies in a ball about its middle
            fa = lengths[a] * (2 * i + 1) / 8.0
            ax = origin[a, 0] + rot[a, 0, 0] * fa
            ay = origin[a, 1] + rot[a, 1, 0] * fa
            az = origin[a, 2] + rot[a, 2, 0] * fa
            for j in range(4):
                fb = lengths[b] * (2 * j + 1) / 8.0
                dx = ax - (origin[b, 0] + rot[b, 0, 0] * fb)
                dy = ay - (origin[b, 1] + rot[b, 1, 0] * fb)
                dz = az - (origin[b, 2] + rot[b, 2, 0] * fb)
                near = min(near, dx * dx + dy * dy + dz * dz)
        if not near < ball_reach2[k]:
            continue
        if not _segment_distance(points, a, b, prm[P_PARALLEL]) - rho2 < 0.0:
            continue
        if not _self_free(box_gap(rot, centres, half, a, b, r, t3, ar, prm[P_PARALLEL]), prm[P_SELF_TOL]):
            return REFUSED
    return code


@kernel
def state_codes(qs, spheres, base, axes, lengths, lower, upper, mass, half, pa, pb, reach2, ball_reach2, nb,
                prm):  # pragma: no cover - compiled
    """(N,) :func:`state_code` of each row of ``qs`` (N, 16) (rows not finite: REFUSED)."""
    out = np.empty(qs.shape[0], dtype=np.int64)
    for i in range(qs.shape[0]):
        q = np.ascontiguousarray(qs[i])
        if not np.all(np.isfinite(q)):
            out[i] = REFUSED
            continue
        out[i] = state_code(q, spheres, base, axes, lengths, lower, upper, mass, half, pa, pb, reach2, ball_reach2,
                            nb, prm)
    return out
