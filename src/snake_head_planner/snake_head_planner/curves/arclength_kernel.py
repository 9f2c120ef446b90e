"""Arc-length inversion of one Bézier curve, compiled:
:func:`~snake_head_planner.curves.bezier.parameters_at_arclength`.

The same safeguarded Newton iteration on ``S(t) − s`` (Eq. 20's ``ds = ||C'(t)|| dt``, the
integral from the tabulated ``S`` at the bracket's grid point by an 8-node Gauss–Legendre rule),
point by point instead of all points at once: each point's sequence of iterates is the numpy
twin's (which stops updating a point once it is converged), so the parameters agree to the
rounding of the speed's evaluation. The numpy loop in :mod:`~snake_head_planner.curves.bezier` is the reference.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def _speed(d1, coeff1, t):  # pragma: no cover - compiled
    """||C'(t)|| from the hodograph's control points (h, 3) and their binomials."""
    h = d1.shape[0] - 1
    x = y = z = 0.0
    for i in range(h + 1):
        b = coeff1[i] * t**i * (1.0 - t) ** (h - i)
        x += b * d1[i, 0]
        y += b * d1[i, 1]
        z += b * d1[i, 2]
    return math.sqrt(x * x + y * y + z * z)


@kernel
def invert(d1, coeff1, grid, table, s, nodes, weights, tol, bracket_eps, max_iter):  # pragma: no cover - compiled
    """(t (M,), largest |S(t) − s| left (m)) for arc lengths ``s`` (M,) within [0, table[-1]]:
    ``grid`` (P + 1,) parameters and ``table`` their arc lengths from 0."""
    m = s.shape[0]
    pieces = grid.shape[0] - 1
    out = np.empty(m)
    worst = 0.0
    for i in range(m):
        si = s[i]
        j = np.searchsorted(table, si, side="right") - 1
        j = min(max(j, 0), pieces - 1)
        anchor, base = grid[j], table[j]
        lo, hi = anchor, grid[j + 1]
        span = table[j + 1] - base
        t = lo + (hi - lo) * ((si - base) / span if span > 0 else 0.5)
        f = 0.0
        for _ in range(max_iter):
            acc = 0.0
            for k in range(nodes.shape[0]):
                acc += _speed(d1, coeff1, anchor + (t - anchor) * nodes[k]) * weights[k]
            f = base + acc * (t - anchor) - si
            if abs(f) <= tol or hi - lo <= bracket_eps:
                break
            if f < 0:
                lo = t
            if f > 0:
                hi = t
            v = _speed(d1, coeff1, t)
            newton = t - f / v if v > 0 else np.inf
            t = newton if lo < newton < hi else 0.5 * (lo + hi)
        out[i] = t
        worst = max(worst, abs(f))
    return out, worst
