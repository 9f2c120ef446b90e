"""Arc lengths of Bézier curves and their inversion, compiled: the twins of
:func:`~snake_head_planner.curves.bezier.arc_length`, :func:`~snake_head_planner.curves.bezier.cumulative_arc_length`,
:func:`~snake_head_planner.curves.bezier.parameters_at_arclength` and the workspace study's
:func:`~snake_head_planner.curves.batch_arclength.parameters_at_arclength`.

The quadratures are the numpy twins' composite Gauss–Legendre rules (Eq. 20's
``ds = ||C'(t)|| dt``), doubled curve by curve (interval by interval) under the same test, node
by node in the same order within a piece: they agree with the twins to the rounding of a sum.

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
def bernstein_point(ctrl, coeff, t):  # pragma: no cover - compiled
    """C(t) as (x, y, z) of control points (h + 1, 3) with binomials ``coeff`` (Eqs. 1, 2; the
    powers by repeated products: a few ulp from the numpy twins' pow)."""
    h = ctrl.shape[0] - 1
    u = 1.0 - t
    x = y = z = 0.0
    ti = 1.0  # t^i
    for i in range(h + 1):
        b = coeff[i] * ti
        for _ in range(h - i):
            b *= u
        x += b * ctrl[i, 0]
        y += b * ctrl[i, 1]
        z += b * ctrl[i, 2]
        ti *= t
    return x, y, z


@kernel
def _speed(d1, coeff1, t):  # pragma: no cover - compiled
    """||C'(t)|| from the hodograph's control points (h, 3) and their binomials."""
    x, y, z = bernstein_point(d1, coeff1, t)
    return math.sqrt(x * x + y * y + z * z)


@kernel
def _composite(d1, coeff1, t0, t1, pieces, nodes, weights):  # pragma: no cover - compiled
    """``∫_{t0}^{t1} ||C'||`` by ``pieces`` equal pieces of the Gauss–Legendre rule (nodes, weights on [0, 1])."""
    width = (t1 - t0) / pieces
    acc = 0.0
    for j in range(pieces):
        start = t0 + width * j
        for k in range(nodes.shape[0]):
            acc += _speed(d1, coeff1, start + width * nodes[k]) * (width * weights[k])
    return acc


@kernel
def _adaptive(d1, coeff1, t0, t1, pieces, max_pieces, nodes, weights, tol):  # pragma: no cover - compiled
    """:func:`_composite` from ``pieces`` pieces, doubled while two estimates differ by more than ``tol``."""
    result = _composite(d1, coeff1, t0, t1, pieces, nodes, weights)
    while pieces < max_pieces:
        pieces *= 2
        finer = _composite(d1, coeff1, t0, t1, pieces, nodes, weights)
        changed = abs(finer - result) > tol
        result = finer
        if not changed:
            break
    return result


@kernel
def arc_lengths(d1s, coeff1, t0, t1, pieces, max_pieces, nodes, weights, tol, adaptive):  # pragma: no cover - compiled
    """(N,) arc lengths over [t0, t1] of the curves with hodographs ``d1s`` (N, h, 3): the
    ``pieces``-piece rule, doubled (``adaptive``) up to ``max_pieces``."""
    out = np.empty(d1s.shape[0])
    for c in range(d1s.shape[0]):
        if adaptive:
            out[c] = _adaptive(d1s[c], coeff1, t0, t1, pieces, max_pieces, nodes, weights, tol)
        else:
            out[c] = _composite(d1s[c], coeff1, t0, t1, pieces, nodes, weights)
    return out


@kernel
def cumulative(d1, coeff1, breaks, pieces, max_pieces, nodes, weights, tol):  # pragma: no cover - compiled
    """(M,) arc lengths from 0 to each of the increasing ``breaks``, interval by interval adaptive."""
    out = np.empty(breaks.shape[0])
    total = 0.0
    lo = 0.0
    for i in range(breaks.shape[0]):
        total += _adaptive(d1, coeff1, lo, breaks[i], pieces, max_pieces, nodes, weights, tol)
        out[i] = total
        lo = breaks[i]
    return out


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


@kernel
def _poly_speed(coef, c, t):  # pragma: no cover - compiled
    """|C'(t)| of curve ``c`` from the monomial coefficients (N, 7) of |C'|² (Horner, as batch_arclength)."""
    v = coef[c, 6] * t
    v += coef[c, 5]
    for m in range(4, -1, -1):
        v *= t
        v += coef[c, m]
    return math.sqrt(max(v, 0.0))


@kernel
def invert_quartics(coef, grid, s, nodes, weights, table_tol, max_subs, tol, bracket_eps, max_iter):  # pragma: no cover
    """t (N, M) with arc length ``s`` (N, M) on the quartics whose |C'|² has coefficients
    ``coef`` (N, 7): each curve's table at ``grid`` (P + 1,) (each piece's rule on 1, 2, 4, ...
    sub-pieces until two estimates agree to ``table_tol``), then safeguarded Newton in the
    table's bracket: batch_arclength.parameters_at_arclength, curve by curve."""
    n, m = s.shape
    pieces = grid.shape[0] - 1
    h = 1.0 / pieces
    out = np.empty((n, m))
    table = np.empty(pieces + 1)
    for c in range(n):
        table[0] = 0.0
        for p in range(pieces):
            subs = 1
            width = grid[p + 1] - grid[p]
            acc = 0.0
            for k in range(nodes.shape[0]):
                acc += _poly_speed(coef, c, grid[p] + width * nodes[k]) * weights[k]
            length = acc * width
            while subs < max_subs:
                subs *= 2
                width = (grid[p + 1] - grid[p]) / subs
                tot = 0.0
                for q in range(subs):
                    acc = 0.0
                    for k in range(nodes.shape[0]):
                        acc += _poly_speed(coef, c, grid[p] + width * (q + nodes[k])) * weights[k]
                    tot += acc
                finer = tot * width
                moved = abs(finer - length) > table_tol
                length = finer
                if not moved:
                    break
            table[p + 1] = table[p] + length
        for i in range(m):
            si = min(max(s[c, i], 0.0), table[pieces])
            j = 0
            for q in range(1, pieces):
                if table[q] <= si:
                    j += 1
            base = table[j]
            span = table[j + 1] - base
            anchor = grid[j]
            t = anchor + h * ((si - base) / span if span > 0 else 0.5)
            lo, hi = anchor, grid[j + 1]
            for _ in range(max_iter):
                width = t - anchor
                acc = 0.0
                for k in range(nodes.shape[0]):
                    acc += _poly_speed(coef, c, nodes[k] * width + anchor) * weights[k]
                f = base + acc * width - si
                if f < 0:
                    lo = t
                if f > 0:
                    hi = t
                if not (abs(f) > tol and hi - lo > bracket_eps):
                    break
                v = _poly_speed(coef, c, t)
                newton = t - f / v if v > 0 else np.inf
                t = newton if lo < newton < hi else 0.5 * (lo + hi)
            out[c, i] = t
    return out


@kernel
def invert_curve(d1, coeff1, s, pieces, max_pieces, nodes, weights, arc_tol, tol, bracket_eps, max_iter,
                 range_tol):  # pragma: no cover - compiled
    """bezier.parameters_at_arclength in one call: (t (M,), largest |S(t) − s| left, S(1), status
    0 done / 1 some s outside [0, S(1)] by more than ``range_tol`` / 2 not converged). The
    table of ``pieces`` equal intervals (cumulative, each interval's rule from 2 pieces
    doubled) is made 8 times finer while the inversion leaves more than ``range_tol``."""
    m = s.shape[0]
    while True:
        grid = np.empty(pieces + 1)
        for i in range(pieces + 1):
            grid[i] = i / pieces
        table = np.empty(pieces + 1)
        table[0] = 0.0
        table[1:] = cumulative(d1, coeff1, grid[1:], 2, max_pieces, nodes, weights, arc_tol)
        total = table[pieces]
        clipped = np.empty(m)
        for i in range(m):
            if not (-range_tol <= s[i] <= total + range_tol):  # NaN too
                return np.empty(0), np.inf, total, 1
            clipped[i] = min(max(s[i], 0.0), total)
        t, worst = invert(d1, coeff1, grid, table, clipped, nodes, weights, tol, bracket_eps, max_iter)
        if worst <= range_tol:
            return t, worst, total, 0
        if pieces >= max_pieces:
            return t, worst, total, 2
        pieces = min(8 * pieces, max_pieces)
