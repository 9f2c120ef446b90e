"""Bézier curves of any degree as plain functions over numpy arrays (Eqs. 1–5, 47).

Control points are ``(..., h + 1, 3)`` arrays: leading axes batch independent curves, so the
workspace study can evaluate thousands of curves in one call. Parameters ``t`` are 1-D.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np

from snake_head_planner.model import compiled as _compiled
from snake_head_planner.model.types import FloatArray

# Gauss–Legendre rule used for arc lengths: _ARC_SUBINTERVALS equal pieces of [t0, t1], each
# with _ARC_NODES nodes (doubled where needed, see arc_length).
_ARC_SUBINTERVALS = 16
_ARC_NODES = 8
_ARC_TOL = 1e-12  # m, arc-length estimates that agree this well on doubling are final
_ARC_MAX_SUBINTERVALS = 1024
_INVERSE_TOL = 1e-11  # m, arc-length inversion (10 pm: far below link tolerances)
_INVERSE_MAX_ITER = 60
# m: the inversion's table may differ from arc_length() by this much on a near-cusp curve
_RANGE_TOL = 1e-6
# a parameter bracket this narrow is converged whatever the residual says (bisection alone would
# reach 1e-18 of a sub-interval)
_BRACKET_EPS = 1e-15


def _arclength_kernel():
    """:mod:`~snake_head_planner.curves.arclength_kernel` where it can run here, else None (imported on first use)."""
    return _compiled.kernel_module("arc lengths", "snake_head_planner.curves.arclength_kernel", _warm_arclength)


def _warm_arclength() -> None:
    from snake_head_planner.curves import arclength_kernel

    d1 = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    x, w = np.array([0.5]), np.array([1.0])
    arclength_kernel.invert(d1, np.ones(2), np.array([0.0, 1.0]), np.array([0.0, 1.2]), np.array([0.5]),
                            x, w, 1e-11, 1e-15, 60)
    arclength_kernel.arc_lengths(d1[None], np.ones(2), 0.0, 1.0, 2, 4, x, w, 1e-12, True)
    arclength_kernel.cumulative(d1, np.ones(2), np.array([0.5, 1.0]), 2, 4, x, w, 1e-12)
    arclength_kernel.invert_quartics(np.ones((1, 7)), np.array([0.0, 0.5, 1.0]), np.full((1, 1), 0.5), x, w,
                                     1e-13, 4, 1e-11, 1e-15, 60)


@lru_cache(maxsize=None)
def _binomials(degree: int) -> tuple[FloatArray, FloatArray]:
    i = np.arange(degree + 1)
    coeff = np.array([comb(degree, k) for k in range(degree + 1)], dtype=float)
    return i, coeff


def binomial_coefficients(degree: int) -> FloatArray:
    """(h + 1,) binomial coefficients C(h, i) of Eq. (1)'s basis (read-only)."""
    coeff = _binomials(degree)[1]
    coeff.setflags(write=False)
    return coeff


def bernstein(degree: int, t: FloatArray) -> FloatArray:
    """Bernstein basis B_{h,i}(t), Eq. (1): ``(N, h + 1)`` for ``t`` of shape ``(N,)``."""
    t = np.asarray(t, dtype=float)[:, None]
    i, coeff = _binomials(degree)
    return coeff * t**i * (1.0 - t) ** (degree - i)


def evaluate(ctrl: FloatArray, t: FloatArray) -> FloatArray:
    """Points C_h(t), Eq. (2): ``(..., N, 3)`` for control points ``(..., h + 1, 3)``."""
    ctrl = np.asarray(ctrl, dtype=float)
    return bernstein(ctrl.shape[-2] - 1, t) @ ctrl


def hodograph(ctrl: FloatArray) -> FloatArray:
    """Control points of C'(t): ``h (P_{i+1} - P_i)``, shape ``(..., h, 3)``."""
    ctrl = np.asarray(ctrl, dtype=float)
    return (ctrl.shape[-2] - 1) * np.diff(ctrl, axis=-2)


def derivatives(ctrl: FloatArray, t: FloatArray, order: int = 3) -> list[FloatArray]:
    """``[C, C', ..., C^(order)]`` at ``t``, each ``(..., N, 3)``; zero beyond the degree."""
    out = [evaluate(ctrl, t)]
    d = np.asarray(ctrl, dtype=float)
    for _ in range(order):
        if d.shape[-2] > 1:
            d = hodograph(d)
            out.append(evaluate(d, t))
        else:
            out.append(np.zeros_like(out[0]))
    return out


def elevate(ctrl: FloatArray, times: int = 1) -> FloatArray:
    """Degree elevation, Eq. (47), applied ``times`` times: same curve, one more point each.

    ``G_0 = P_0``, ``G_i = i/(h+1) P_{i-1} + (1 - i/(h+1)) P_i``, ``G_{h+1} = P_h``.
    """
    if times < 0:
        raise ValueError(f"elevation count must be >= 0, got {times}")
    g = np.asarray(ctrl, dtype=float)
    for _ in range(times):
        h = g.shape[-2] - 1
        a = (np.arange(1, h + 1) / (h + 1))[:, None]
        inner = a * g[..., :-1, :] + (1.0 - a) * g[..., 1:, :]
        g = np.concatenate((g[..., :1, :], inner, g[..., -1:, :]), axis=-2)
    return g


@lru_cache(maxsize=None)
def gauss_legendre(n: int) -> tuple[FloatArray, FloatArray]:
    """Gauss–Legendre nodes and weights on [0, 1] (numpy's rule, rescaled)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _composite_rule(t0: FloatArray, t1: FloatArray, pieces: int, nodes: int) -> tuple[FloatArray, FloatArray]:
    """Nodes ``(..., pieces * nodes)`` and weights of a composite GL rule on [t0, t1]."""
    x, w = gauss_legendre(nodes)
    t0 = np.asarray(t0, dtype=float)[..., None]
    width = (np.asarray(t1, dtype=float)[..., None] - t0) / pieces
    starts = t0 + width * np.arange(pieces)
    tt = (starts[..., :, None] + width[..., :, None] * x).reshape(t0.shape[:-1] + (-1,))
    ww = np.broadcast_to(width[..., :, None] * w, starts.shape + (nodes,)).reshape(tt.shape)
    return tt, ww


def speed(ctrl: FloatArray, t: FloatArray) -> FloatArray:
    """``||C'(t)||``, shape ``(..., N)`` (metres per unit parameter)."""
    return _norm(evaluate(hodograph(ctrl), t))


def _norm(v: FloatArray) -> FloatArray:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def arc_length(ctrl: FloatArray, t0: float = 0.0, t1: float = 1.0, *, adaptive: bool = True,
               compiled: bool = True) -> FloatArray:
    """Arc length ``∫_{t0}^{t1} ||C'(t)|| dt``, shape ``(...)``: Eq. (15)'s second term for
    ``t0 = 0, t1 = 1``, with ``ds = ||C'(t)|| dt`` (Eq. 20).

    Composite Gauss–Legendre, doubling the number of pieces for the curves whose estimate
    still changes by more than _ARC_TOL: smooth curves converge at the first comparison, a curve
    that almost stops (a near cusp, where the speed has a kink) takes a few more doublings.
    ``adaptive=False`` returns the first estimate only (for bracketing roots on a grid). The
    rule runs curve by curve in :mod:`~snake_head_planner.curves.arclength_kernel` where numba
    builds it (``compiled=False``: this numpy code, its reference).
    """
    ctrl = np.asarray(ctrl, dtype=float)
    batch = ctrl.shape[:-2]
    d1 = hodograph(ctrl.reshape((-1,) + ctrl.shape[-2:]))
    degree = d1.shape[-2] - 1
    if compiled and _arclength_kernel() is not None:
        p = _compiled.plain
        x, w = gauss_legendre(_ARC_NODES)
        out = _arclength_kernel().arc_lengths(p(d1), p(binomial_coefficients(degree)), float(t0), float(t1),
                                              _ARC_SUBINTERVALS, _ARC_MAX_SUBINTERVALS, p(x), p(w), _ARC_TOL,
                                              bool(adaptive))
        return out.reshape(batch)

    def estimate(curves: FloatArray, pieces: int) -> FloatArray:
        basis, weights = _speed_rule(degree, pieces, float(t0), float(t1))
        return _norm(basis @ curves) @ weights

    pieces = _ARC_SUBINTERVALS
    result = estimate(d1, pieces)
    todo = np.arange(d1.shape[0]) if adaptive else np.arange(0)
    while todo.size and pieces < _ARC_MAX_SUBINTERVALS:
        pieces *= 2
        finer = estimate(d1[todo], pieces)
        changed = np.abs(finer - result[todo]) > _ARC_TOL
        result[todo] = finer
        todo = todo[changed]
    return result.reshape(batch)


@lru_cache(maxsize=256)
def _speed_rule(degree: int, pieces: int, t0: float, t1: float) -> tuple[FloatArray, FloatArray]:
    """Bernstein basis at the nodes of a composite GL rule on [t0, t1], and its weights."""
    tt, ww = _composite_rule(np.float64(t0), np.float64(t1), pieces, _ARC_NODES)
    basis = bernstein(degree, tt)
    basis.setflags(write=False)
    return basis, ww


def cumulative_arc_length(ctrl: FloatArray, breaks: FloatArray, *, compiled: bool = True) -> FloatArray:
    """Arc length from 0 to each of the increasing parameters ``breaks`` (M,) of one curve
    ``(h + 1, 3)``: shape ``(M,)``. Each interval's rule is doubled until it agrees with the
    previous one to _ARC_TOL, as in :func:`arc_length` (compiled likewise)."""
    breaks = np.asarray(breaks, dtype=float)
    d1 = hodograph(np.asarray(ctrl, dtype=float))
    if compiled and _arclength_kernel() is not None:
        p = _compiled.plain
        x, w = gauss_legendre(_ARC_NODES)
        return _arclength_kernel().cumulative(p(d1), p(binomial_coefficients(d1.shape[0] - 1)), p(breaks), 2,
                                              _ARC_MAX_SUBINTERVALS, p(x), p(w), _ARC_TOL)
    lo = np.concatenate(([0.0], breaks[:-1]))

    def estimate(a: FloatArray, b: FloatArray, pieces: int) -> FloatArray:
        tt, ww = _composite_rule(a, b, pieces, _ARC_NODES)
        return (_norm(evaluate(d1, tt.ravel())).reshape(tt.shape) * ww).sum(axis=-1)

    pieces = 2
    lengths = estimate(lo, breaks, pieces)
    todo = np.arange(breaks.size)
    while todo.size and pieces < _ARC_MAX_SUBINTERVALS:
        pieces *= 2
        finer = estimate(lo[todo], breaks[todo], pieces)
        changed = np.abs(finer - lengths[todo]) > _ARC_TOL
        lengths[todo] = finer
        todo = todo[changed]
    return np.cumsum(lengths)


def parameters_at_arclength(ctrl: FloatArray, s: FloatArray, *, tol: float = _INVERSE_TOL,
                            compiled: bool = True) -> FloatArray:
    """Parameters ``t`` with arc length ``S(t) = s`` for one curve ``(h + 1, 3)``, ``s`` (M,).

    Newton's method on ``S(t) − s`` safeguarded by a bracket taken from a tabulated ``S``: a
    step that leaves the bracket is replaced by bisection, so the iteration always converges
    (S is monotone). Within a table interval ``S`` is one Gauss–Legendre rule; where that rule
    disagrees with the (adaptive) table by more than ``_RANGE_TOL`` (a speed that changes
    sharply inside the interval, as it does near a cusp) the table is made 8 times finer, up to
    ``_ARC_MAX_SUBINTERVALS`` intervals. Raises ValueError for ``s`` outside ``[0, S(1)]`` (or
    NaN). Tables and iteration run in :mod:`~snake_head_planner.curves.arclength_kernel` where
    numba builds it (``compiled=False``: this numpy loop, its reference).
    """
    ctrl = np.asarray(ctrl, dtype=float)
    s = np.asarray(s, dtype=float)
    if compiled and _arclength_kernel() is not None:  # the same tables and iteration, in one call
        p = _compiled.plain
        d1 = hodograph(ctrl)
        x, w = gauss_legendre(_ARC_NODES)
        t, worst, total, status = _arclength_kernel().invert_curve(
            p(d1), p(binomial_coefficients(d1.shape[0] - 1)), p(s), _ARC_SUBINTERVALS, _ARC_MAX_SUBINTERVALS, p(x),
            p(w), _ARC_TOL, tol, _BRACKET_EPS, _INVERSE_MAX_ITER, _RANGE_TOL)
        if status == 1:
            raise ValueError(_outside(s, total))
        if status == 2:
            raise ValueError(f"arc-length inversion did not converge (residual {worst:.3g} m)")
        return t
    subintervals = _ARC_SUBINTERVALS
    while True:
        t, worst = _invert_on_grid(ctrl, s, tol, subintervals)
        if worst <= _RANGE_TOL:
            return t  # converged to tol, or to the quadrature's own accuracy below _RANGE_TOL
        if subintervals >= _ARC_MAX_SUBINTERVALS:
            raise ValueError(f"arc-length inversion did not converge (residual {worst:.3g} m)")
        subintervals = min(8 * subintervals, _ARC_MAX_SUBINTERVALS)


def _outside(s: FloatArray, total: float) -> str:
    return f"arc lengths {s.min():.6g}..{s.max():.6g} m outside the curve's [0, {total:.9g}] m"


def _invert_on_grid(ctrl: FloatArray, s: FloatArray, tol: float, subintervals: int) -> tuple[FloatArray, float]:
    """:func:`parameters_at_arclength` on a table of ``subintervals`` equal parameter intervals:
    ``t`` and the largest residual ``|S(t) − s|`` (m) left."""
    grid = np.linspace(0.0, 1.0, subintervals + 1)
    table = np.concatenate(([0.0], cumulative_arc_length(ctrl, grid[1:], compiled=False)))
    total = table[-1]
    if not np.all((s >= -_RANGE_TOL) & (s <= total + _RANGE_TOL)):  # NaN too
        raise ValueError(_outside(s, total))
    s = np.clip(s, 0.0, total)
    j = np.clip(np.searchsorted(table, s, side="right") - 1, 0, subintervals - 1)
    anchor, base = grid[j], table[j]
    lo, hi = anchor.copy(), grid[j + 1].copy()
    span = table[j + 1] - base
    t = lo + (hi - lo) * np.divide(s - base, span, out=np.full_like(s, 0.5), where=span > 0)
    d1 = hodograph(ctrl)
    x, w = gauss_legendre(_ARC_NODES)
    for _ in range(_INVERSE_MAX_ITER):
        nodes = anchor[:, None] + (t - anchor)[:, None] * x  # S(t) = table[j] + ∫_{grid[j]}^{t}
        v_nodes = _norm(evaluate(d1, np.append(nodes.ravel(), t)))
        f = base + (v_nodes[:-t.size].reshape(nodes.shape) @ w) * (t - anchor) - s
        done = (np.abs(f) <= tol) | (hi - lo <= _BRACKET_EPS)
        if np.all(done):
            return t, float(np.max(np.abs(f), initial=0.0))
        lo = np.where(f < 0, t, lo)
        hi = np.where(f > 0, t, hi)
        v = v_nodes[-t.size :]
        newton = t - np.divide(f, v, out=np.full_like(t, np.inf), where=v > 0)
        step = np.where((newton > lo) & (newton < hi), newton, 0.5 * (lo + hi))
        t = np.where(done, t, step)
    return t, float(np.max(np.abs(f), initial=0.0))
