"""Batched arc-length inversion of Bézier curves: parameters at given arc lengths for many
curves in one numpy pass (Eq. 8, as :func:`~snake_head_planner.curves.bezier.parameters_at_arclength` does for one).

The squared speed |C'(t)|² of a quartic is a degree-6 polynomial (its coefficients from the
hodograph), so each curve's length table is a Gauss–Legendre quadrature of the square root of a
polynomial; the parameter at a length is found by safeguarded Newton inside its table bracket,
with the same first guess, tolerance and iterates as the one-curve function.

Shapes: N curves, M lengths per curve; metres.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.curves import bezier
from snake_head_planner.model import compiled as _compiled
from snake_head_planner.model.types import FloatArray

_QUADRATURE_BLOCK = 8192  # entries per block of the arc-length inversion's quadratures (8 x 8192: 512 kB)
_TABLE_PIECES = bezier._ARC_SUBINTERVALS  # pieces of the s -> t table (as bezier.parameters_at_arclength)
_INVERSE_TOL = bezier._INVERSE_TOL  # m
_INVERSE_MAX_ITER = 60
_BRACKET_EPS = 1e-15  # a parameter bracket this narrow is converged
_TABLE_TOL = 0.1 * bezier._ARC_TOL  # m, a table piece whose estimates agree this well on doubling is final


_BERNSTEIN_TO_MONOMIAL = np.array([[1.0, 0.0, 0.0, 0.0], [-3.0, 3.0, 0.0, 0.0],
                                   [3.0, -6.0, 3.0, 0.0], [-1.0, 3.0, -3.0, 1.0]])


def _speed2_coefficients(hodo: FloatArray) -> FloatArray:
    """(N, 7) monomial coefficients of ``|C'(t)|²`` (degree 6) for hodographs (N, 4, 3)."""
    a = _BERNSTEIN_TO_MONOMIAL @ hodo  # (N, 4, 3)
    dots = a @ np.swapaxes(a, 1, 2)  # (N, 4, 4): a_i . a_j
    coef = np.zeros((hodo.shape[0], 7))
    for i in range(4):
        for j in range(4):
            coef[:, i + j] += dots[:, i, j]
    return coef


def _speed_at(coef: FloatArray, t: FloatArray) -> FloatArray:
    """|C'(t)| (N, ...) from :func:`_speed2_coefficients` (N, 7) at parameters t (N, ...) (Horner)."""
    c = coef.reshape(coef.shape[:1] + (1,) * (t.ndim - 1) + (7,))
    v = np.multiply(c[..., 6], t)  # in place from here: the same operations, no temporaries
    v += c[..., 5]
    for m in range(4, -1, -1):
        v *= t
        v += c[..., m]
    np.maximum(v, 0.0, out=v)
    return np.sqrt(v, out=v)


def _speed_rows(coef_t: FloatArray, t: FloatArray) -> FloatArray:
    """|C'(t)| (..., K) from coefficients by row (7, K) at parameters t (..., K): the operations
    of :func:`_speed_at`, on contiguous rows."""
    v = np.multiply(coef_t[6], t)
    v += coef_t[5]
    for m in range(4, -1, -1):
        v *= t
        v += coef_t[m]
    np.maximum(v, 0.0, out=v)
    return np.sqrt(v, out=v)


def _speed_quadrature(coef_t: FloatArray, start: FloatArray, width: FloatArray, x: FloatArray,
                      w: FloatArray) -> FloatArray:
    """(K,) the Gauss–Legendre sum ``sum_k w_k |C'(start + width x_k)|`` of every entry (times
    width: ∫ |C'| over [start, start + width]), coefficients by row (7, K).

    The values of ``_speed_at(coef, start[:, None] + width[:, None] * x) @ w``, bit for bit:
    the nodes are evaluated node by node over blocks of entries that stay in cache (the
    (K, 8) layout made every operation an 8-long inner loop), the weighted sum is the same
    matrix-vector product (blocks of a multiple of 16 rows)."""
    out = np.empty(start.size)
    for lo in range(0, start.size, _QUADRATURE_BLOCK):
        b = slice(lo, lo + _QUADRATURE_BLOCK)
        inner = np.multiply(x[:, None], width[b])  # (8, B)
        inner += start[b]
        out[b] = np.ascontiguousarray(_speed_rows(coef_t[:, b], inner).T) @ w
    return out


def parameters_at_arclength(ctrl: FloatArray, s: FloatArray, *, compiled: bool = True) -> FloatArray:
    """Parameters t (N, M) with arc length S(t) = s (N, M) on each quartic (N, 5, 3).

    A table of S at _TABLE_PIECES + 1 parameters (8-node Gauss–Legendre per piece) brackets
    each s; Newton steps on ``S(t_j) + ∫_{t_j}^{t} |C'| − s`` (8-node rule) refine it, bisecting
    when a step leaves the bracket. Curve by curve in
    :func:`~snake_head_planner.curves.arclength_kernel.invert_quartics` where numba builds it
    (``compiled=False``: this numpy code, its reference).
    """
    coef = _speed2_coefficients(bezier.hodograph(ctrl))  # (N, 7)
    x, w = bezier.gauss_legendre(bezier._ARC_NODES)
    grid = np.linspace(0.0, 1.0, _TABLE_PIECES + 1)
    if compiled and bezier._arclength_kernel() is not None:
        p = _compiled.plain
        return bezier._arclength_kernel().invert_quartics(p(coef), grid, p(s), p(x), p(w), _TABLE_TOL,
                                                          bezier._ARC_MAX_SUBINTERVALS, _INVERSE_TOL,
                                                          _BRACKET_EPS, _INVERSE_MAX_ITER)
    h = 1.0 / _TABLE_PIECES
    piece = _piece_lengths(coef, grid)
    table = np.concatenate((np.zeros((ctrl.shape[0], 1)), np.cumsum(piece, axis=1)), axis=1)
    s = np.clip(s, 0.0, table[:, -1:])
    j = np.clip((table[:, None, 1:-1] <= s[..., None]).sum(axis=-1), 0, _TABLE_PIECES - 1)  # (N, M)
    base = np.take_along_axis(table, j, axis=1)
    span = np.take_along_axis(table, j + 1, axis=1) - base
    anchor = grid[j]
    # first guess: linear in the piece, as bezier.parameters_at_arclength (same iterates, same t)
    t = anchor + h * np.divide(s - base, span, out=np.full_like(s, 0.5), where=span > 0)
    # Newton on the still unconverged entries only (a few near-cusp ones need many steps); the
    # entries still iterating are kept packed (compressed as they finish, not gathered by index)
    shape = t.shape
    out = np.empty(t.size)
    active = np.arange(t.size)
    ta, aa, ba, sa = t.ravel(), anchor.ravel(), base.ravel(), s.ravel()
    la, ha = aa.copy(), grid[j + 1].ravel()
    ra = np.repeat(coef.T, shape[1], axis=1)  # (7, K): each entry's speed polynomial, by coefficient
    for _ in range(_INVERSE_MAX_ITER):
        width = ta - aa
        f = ba + _speed_quadrature(ra, aa, width, x, w) * width - sa
        la = np.where(f < 0, ta, la)
        ha = np.where(f > 0, ta, ha)
        go = (np.abs(f) > _INVERSE_TOL) & (ha - la > _BRACKET_EPS)
        if not go.all():
            out[active[~go]] = ta[~go]
            active, ta, aa, ba, sa, la, ha, f = (a[go] for a in (active, ta, aa, ba, sa, la, ha, f))
            ra = ra[:, go]
        if active.size == 0:
            break
        v = _speed_rows(ra, ta)
        newton = ta - np.divide(f, v, out=np.full_like(ta, np.inf), where=v > 0)
        ta = np.where((newton > la) & (newton < ha), newton, 0.5 * (la + ha))
    out[active] = ta
    return out.reshape(shape)


def _piece_lengths(coef: FloatArray, grid: FloatArray) -> FloatArray:
    """(N, P) arc length of each piece [grid_p, grid_p+1] of every curve: 8-node Gauss–Legendre
    on 1, 2, 4, ... sub-pieces until two estimates agree to bezier._ARC_TOL (near cusps)."""
    x, w = bezier.gauss_legendre(bezier._ARC_NODES)
    n, p = coef.shape[0], grid.size - 1

    def estimate(rows: FloatArray, cols: FloatArray, subs: int) -> FloatArray:
        width = (grid[cols + 1] - grid[cols]) / subs
        tt = grid[cols, None, None] + width[:, None, None] * (np.arange(subs)[:, None] + x)  # (K, subs, 8)
        return (_speed_at(coef[rows], tt) @ w).sum(axis=1) * width

    rows, cols = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(p), indexing="ij"))
    out = estimate(rows, cols, 1)
    todo = np.arange(rows.size)
    subs = 1
    while todo.size and subs < bezier._ARC_MAX_SUBINTERVALS:
        subs *= 2
        finer = estimate(rows[todo], cols[todo], subs)
        moved = np.abs(finer - out[todo]) > _TABLE_TOL
        out[todo] = finer
        todo = todo[moved]
    return out.reshape(n, p)
