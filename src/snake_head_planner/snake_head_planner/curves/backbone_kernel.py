"""The arc-length root of Eq. (15), compiled: the twin of
:func:`~snake_head_planner.curves.backbone.solve_end_control_point`'s grid and root refinement.

``L(λ)`` is the arc length of ``[P_0 .. P_{h−2}, G − λ r_a, G]`` (Eq. 16's end control point on its
line), each evaluated as :func:`~snake_head_planner.curves.bezier.arc_length` does (the same
hodograph, the same composite Gauss–Legendre rule doubled under the same test,
:mod:`~snake_head_planner.curves.arclength_kernel`). The roots of ``L(λ) − length`` are refined by
Brent's method in the form of scipy's ``brentq`` (inverse quadratic extrapolation or secant
steps kept inside the bracket, bisection otherwise, stopped at ``|bracket| / 2 < (xtol + rtol |x|) / 2``),
the reference the tests compare it with on the same residual.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.curves.arclength_kernel import _adaptive, _composite
from snake_head_planner.model.compiled import kernel


@kernel
def _length(fixed, goal, tangent, lam, coeff1, nodes, weights, pieces, max_pieces, tol, adaptive,
            d1):  # pragma: no cover - compiled
    """L(λ): the hodograph ``h (P_{i+1} − P_i)`` of the curve on the line into ``d1`` (h, 3), then its length."""
    h = fixed.shape[0] + 1
    for c in range(3):
        free = goal[c] - lam * tangent[c]
        for i in range(h):
            a = fixed[i, c] if i < h - 1 else free
            if i + 1 < h - 1:
                b = fixed[i + 1, c]
            elif i + 1 == h - 1:
                b = free
            else:
                b = goal[c]
            d1[i, c] = h * (b - a)
    if adaptive:
        return _adaptive(d1, coeff1, 0.0, 1.0, pieces, max_pieces, nodes, weights, tol)
    return _composite(d1, coeff1, 0.0, 1.0, pieces, nodes, weights)


@kernel
def _accurate(fixed, goal, tangent, length, lam, coeff1, nodes, weights, pieces, max_pieces, tol,
              d1):  # pragma: no cover - compiled
    """The adaptive ``L(λ) − length``."""
    return _length(fixed, goal, tangent, lam, coeff1, nodes, weights, pieces, max_pieces, tol, True, d1) - length


@kernel
def grid_residuals(fixed, goal, tangent, length, grid, coeff1, nodes, weights, pieces):  # pragma: no cover
    """(G,) ``L(λ) − length`` on the grid by the first (fixed) rule: the bracketing values."""
    d1 = np.empty((fixed.shape[0] + 1, 3))
    out = np.empty(grid.shape[0])
    for g in range(grid.shape[0]):
        out[g] = _length(fixed, goal, tangent, grid[g], coeff1, nodes, weights, pieces, pieces, 0.0, False, d1) - length
    return out


@kernel
def refine_roots(fixed, goal, tangent, length, grid, crossing, coeff1, nodes, weights, pieces, max_pieces, tol,
                 xtol, rtol, max_iter):  # pragma: no cover - compiled
    """(roots (K,), how many were found) of the adaptive ``L(λ) − length`` near the grid
    intervals ``crossing`` (K,): backbone._refine_roots, a bracket end whose adaptive residual
    has the other sign moved to the next grid point, then Brent's method."""
    d1 = np.empty((fixed.shape[0] + 1, 3))
    roots = np.empty(crossing.shape[0])
    found = 0
    last = grid.shape[0] - 1
    for k in range(crossing.shape[0]):
        lo, hi = crossing[k], crossing[k] + 1
        f_lo = _accurate(fixed, goal, tangent, length, grid[lo], coeff1, nodes, weights, pieces, max_pieces, tol, d1)
        f_hi = _accurate(fixed, goal, tangent, length, grid[hi], coeff1, nodes, weights, pieces, max_pieces, tol, d1)
        while f_lo * f_hi > 0 and (lo > 0 or hi < last):
            lo, hi = max(lo - 1, 0), min(hi + 1, last)
            f_lo = _accurate(fixed, goal, tangent, length, grid[lo], coeff1, nodes, weights, pieces, max_pieces, tol,
                             d1)
            f_hi = _accurate(fixed, goal, tangent, length, grid[hi], coeff1, nodes, weights, pieces, max_pieces, tol,
                             d1)
        if f_lo == 0.0 or f_hi == 0.0:
            roots[found] = grid[lo] if f_lo == 0.0 else grid[hi]
            found += 1
            continue
        if f_lo * f_hi > 0:
            continue
        # Brent's method on [grid[lo], grid[hi]]: the current estimate x_cur, the previous one
        # x_pre, and x_blk the bracket's other end (the sign opposite x_cur's)
        x_pre, x_cur = grid[lo], grid[hi]
        f_pre, f_cur = f_lo, f_hi
        x_blk = f_blk = s_pre = s_cur = 0.0
        for _ in range(max_iter):
            if f_pre != 0 and f_cur != 0 and (f_pre < 0) != (f_cur < 0):
                x_blk, f_blk = x_pre, f_pre
                s_pre = s_cur = x_cur - x_pre
            if abs(f_blk) < abs(f_cur):  # the better end becomes the estimate
                x_pre, x_cur, x_blk = x_cur, x_blk, x_cur
                f_pre, f_cur, f_blk = f_cur, f_blk, f_cur
            delta = (xtol + rtol * abs(x_cur)) / 2
            s_bis = (x_blk - x_cur) / 2
            if f_cur == 0 or abs(s_bis) < delta:
                break
            if abs(s_pre) > delta and abs(f_cur) < abs(f_pre):
                if x_pre == x_blk:  # secant
                    s_try = -f_cur * (x_cur - x_pre) / (f_cur - f_pre)
                else:  # inverse quadratic
                    d_pre = (f_pre - f_cur) / (x_pre - x_cur)
                    d_blk = (f_blk - f_cur) / (x_blk - x_cur)
                    s_try = -f_cur * (f_blk * d_blk - f_pre * d_pre) / (d_blk * d_pre * (f_blk - f_pre))
                if 2 * abs(s_try) < min(abs(s_pre), 3 * abs(s_bis) - delta):
                    s_pre, s_cur = s_cur, s_try
                else:
                    s_pre = s_cur = s_bis
            else:
                s_pre = s_cur = s_bis
            x_pre, f_pre = x_cur, f_cur
            x_cur += s_cur if abs(s_cur) > delta else (delta if s_bis > 0 else -delta)
            f_cur = _accurate(fixed, goal, tangent, length, x_cur, coeff1, nodes, weights, pieces, max_pieces, tol, d1)
        roots[found] = x_cur
        found += 1
    return roots, found
