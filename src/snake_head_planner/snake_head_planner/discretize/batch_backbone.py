"""Batched backbones: many goals solved and discretized in one numpy pass (Sec. 3.1.2).

The per-goal path (``backbone.build_backbone`` + ``discretization.sample_backbone`` +
``discretize_curvature_torsion``) costs ~2 ms a goal; the workspace study has 314,160 goals.
Here the same mathematics runs over arrays of goals:

* Eq. (15) arc-length roots. With ``P0, P1, P2`` fixed by C² continuity (Eqs. 11–12),
  ``P4 = G`` and ``P3 = G − λ r_a`` (Eq. 16), the hodograph is ``C'(t) = u(t) + λ w(t) r_a``
  with ``u = 4 [B0 (P1 − P0) + B1 (P2 − P1) + B2 (G − P2)]`` and ``w = 4 (B3 − B2)``
  (cubic Bernstein B_i). So ``|C'|² = |u|² + 2 λ w (u · r_a) + λ² w²`` and the arc length on
  a λ grid is a quadrature of square roots of quadratics in λ — no curve is rebuilt. The grid,
  the quadrature for bracketing and the root choice (nearest the predefined k) are those of
  ``backbone.solve_end_control_point``; each bracket is refined by safeguarded Newton on a
  rule twice as fine.
* Eqs. (8)–(10), (17), (23): arc-length inversion, Bishop frame, curvature components per link,
  joint angles, E_nm and local energies (adaptive, ``energy.link_energies`` over all curves at
  once), as ``discretization`` does for one curve.

Shapes: N goals; world frame, metres; angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from snake_head_planner.curves import bezier, energy, frenet as geometry
from snake_head_planner.curves.backbone import BaseArc, base_arc, continuity_control_points, lambda_grid
from snake_head_planner.curves.batch_arclength import parameters_at_arclength
from snake_head_planner.discretize.discretization import NODES_PER_LINK
from snake_head_planner.model import primitives
from snake_head_planner.model.kinematics import chain_points_from_frames, link_frames
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray

# The reach test and grid size of backbone.solve_end_control_point, restated for arrays.
_REACH_MARGIN = 1e-6  # m
_ROOT_GRID = 48
_LENGTH_BLOCK = 16  # goals per block of the grid lengths (16 x 63 x 128 values: 1 MB)
_BRACKET_PIECES = 16  # composite Gauss-Legendre pieces of the cheap (bracketing) length
_REFINE_PIECES = 32  # pieces of the accurate length the roots are refined on
_ROOT_TOL = 1e-13  # m, |L(λ) − length| at which a root is final
_ROOT_MAX_ITER = 60
_BRACKET_EPS = 1e-15  # a parameter bracket this narrow is converged

SOLVED, UNREACHABLE, NO_ROOT = 0, 1, 2  # per-goal status codes of solve_lambdas
STATUS_NAMES = {SOLVED: "ok", UNREACHABLE: "unreachable", NO_ROOT: "no_root"}


def _cubic_basis(t: FloatArray) -> FloatArray:
    """Cubic Bernstein basis (..., 4) at parameters t (...)."""
    s = 1.0 - t
    return np.stack((s**3, 3.0 * t * s**2, 3.0 * t**2 * s, t**3), axis=-1)


def _bernstein_any(degree: int, t: FloatArray) -> FloatArray:
    """Bernstein basis (..., degree + 1) at parameters t of any shape."""
    i, coeff = np.arange(degree + 1), np.array([comb(degree, k) for k in range(degree + 1)], dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    return coeff * t**i * (1.0 - t) ** (degree - i)


def _bernstein_family(degree: int, t: FloatArray) -> list[FloatArray]:
    """``[_bernstein_any(d, t) for d in degree, degree − 1, ..., 1]``, bit for bit, from one set
    of powers: t^i and (1 − t)^i by the same pow calls, once instead of once per degree
    (t^0 = 1 and t^1 = t are what pow gives), the products in the same order; pow of arrays
    was a fifth of the discretization's time."""
    t = np.asarray(t, dtype=float)[..., None]
    s = 1.0 - t
    high = np.arange(2, degree + 1)  # the broadcasting of _bernstein_any's t**i
    t_high, s_high = t**high, s**high
    t_pow = [None, t[..., 0]] + [t_high[..., i] for i in range(degree - 1)]
    s_pow = [None, s[..., 0]] + [s_high[..., i] for i in range(degree - 1)]
    out = []
    for d in range(degree, 0, -1):
        basis = np.empty(t.shape[:-1] + (d + 1,))
        for k in range(d + 1):
            col = basis[..., k]
            coeff = float(comb(d, k))
            if k == 0:  # (coeff t^0) (1 - t)^d = (1 - t)^d
                col[...] = s_pow[d]
                continue
            np.multiply(coeff, t_pow[k], out=col)
            if k < d:
                col *= s_pow[d - k]
        out.append(basis)
    return out


def _length_terms(fixed: FloatArray, goals: FloatArray, tangents: FloatArray, pieces: int):
    """(α, β, γ, weights) with ``|C'(t_j)|² = α_j + 2 λ β_j + λ² γ_j`` at the nodes t_j of a
    composite Gauss–Legendre rule of ``pieces`` pieces on [0, 1]: α, β (N, J), γ and weights (J,)."""
    tt, ww = bezier._composite_rule(np.float64(0.0), np.float64(1.0), pieces, bezier._ARC_NODES)
    b = _cubic_basis(tt)  # (J, 4)
    p0, p1, p2 = fixed
    const = 4.0 * (b[:, 0, None] * (p1 - p0) + b[:, 1, None] * (p2 - p1) - b[:, 2, None] * p2)  # (J, 3)
    b2 = 4.0 * b[:, 2]  # u_j = const_j + b2_j G, expanded so that only (N, J) arrays are formed
    w = 4.0 * (b[:, 3] - b[:, 2])  # (J,)
    c_g = goals @ const.T  # (N, J)
    alpha = np.einsum("jk,jk->j", const, const) + b2 * (2.0 * c_g + b2 * np.einsum("nk,nk->n", goals, goals)[:, None])
    beta = w * (tangents @ const.T + b2 * np.einsum("nk,nk->n", goals, tangents)[:, None])
    return alpha, beta, w * w, ww


def _lengths(terms, grid: FloatArray) -> FloatArray:
    """Arc lengths (N, G) at the λ values ``grid`` (G,) (the same for every row) from
    :func:`_length_terms`: ``sqrt(α + λ (2β + λγ))`` at every node, then the weights."""
    alpha, beta, gamma, ww = terms
    n = alpha.shape[0]
    out = np.empty((n, grid.size))
    lam_gamma = grid[:, None] * gamma  # (G, J): λγ is the same for every row
    beta2 = 2.0 * beta
    lam = grid[None, :, None]
    for lo in range(0, n, _LENGTH_BLOCK):  # blocks that stay in cache, arithmetic in place
        b = slice(lo, lo + _LENGTH_BLOCK)
        sq = beta2[b, None, :] + lam_gamma
        sq *= lam
        sq += alpha[b, None, :]
        np.maximum(sq, 0.0, out=sq)
        out[b] = np.sqrt(sq, out=sq) @ ww
    return out


def _length_at(terms, lam: FloatArray) -> FloatArray:
    """L(λ) (M,) for one λ per row of the terms (:func:`_length_and_slope` without the slope)."""
    alpha, beta, gamma, ww = terms
    lam = lam[:, None]
    root = 2.0 * beta + lam * gamma
    root *= lam
    root += alpha
    np.maximum(root, 1e-300, out=root)
    return np.sqrt(root, out=root) @ ww


def _length_and_slope(terms, lam: FloatArray) -> tuple[FloatArray, FloatArray]:
    """L(λ) and dL/dλ, each (M,), for one λ per row of the terms."""
    alpha, beta, gamma, ww = terms
    lam = lam[:, None]
    lam_gamma = lam * gamma
    root = 2.0 * beta + lam_gamma  # in place from here: sqrt(max(α + λ (2β + λγ), 1e-300))
    root *= lam
    root += alpha
    np.maximum(root, 1e-300, out=root)
    np.sqrt(root, out=root)
    lam_gamma += beta
    lam_gamma /= root
    return root @ ww, lam_gamma @ ww


def solve_lambdas(
    robot: Robot, goals: FloatArray, tangents: FloatArray, k: float | None = None, arc: BaseArc | None = None
) -> tuple[FloatArray, FloatArray]:
    """λ of ``P3 = G − λ r_a`` making each upper curve ``robot.upper_length`` long (Eq. 15).

    Args:
        goals: (N, 3) head tip goals, m (z ≥ 0 assumed: the workspace grid is a hemisphere).
        tangents: (N, 3) unit end tangents r_a.
        k: predefined |P4 − P3| choosing among several roots, m (default upper length / 4).

    Returns:
        λ (N,) in m (NaN where unsolved) and status (N,) int: SOLVED, UNREACHABLE, NO_ROOT.
    """
    goals, tangents = np.asarray(goals, dtype=float), np.asarray(tangents, dtype=float)
    arc = base_arc(robot) if arc is None else arc
    fixed = continuity_control_points(arc, degree=4)
    length = robot.upper_length
    k = length / 4.0 if k is None else float(k)
    n = goals.shape[0]
    lam = np.full(n, np.nan)
    status = np.full(n, NO_ROOT, dtype=np.int8)
    reach = np.linalg.norm(goals - fixed[0], axis=1) < length - _REACH_MARGIN
    status[~reach] = UNREACHABLE
    idx = np.flatnonzero(reach)
    if idx.size == 0:
        return lam, status
    coarse = _length_terms(fixed, goals[idx], tangents[idx], _BRACKET_PIECES)
    values = np.empty((idx.size, _ROOT_GRID + _ROOT_GRID // 3 - 1))
    grids = np.empty_like(values)
    todo = np.arange(idx.size)
    scale = 1.0
    for _ in range(6):  # the grid grows until the longest curve is long enough, as in backbone
        grid = lambda_grid(length, k, scale)
        sub = tuple(a[todo] for a in coarse[:2]) + coarse[2:]
        grids[todo] = grid
        values[todo] = _lengths(sub, grid) - length
        todo = todo[values[todo, -1] <= 0]
        if todo.size == 0:
            break
        scale *= 4.0
    rows, cols = np.nonzero(np.sign(values[:, :-1]) * np.sign(values[:, 1:]) <= 0)
    keep = ~np.isin(rows, todo)
    rows, cols = rows[keep], cols[keep]
    if rows.size == 0:
        return lam, status
    roots, good = _refine_adaptive(fixed, goals[idx[rows]], tangents[idx[rows]],
                                   grids[rows, cols], grids[rows, cols + 1], length)
    rows, roots = rows[good], roots[good]
    # the root nearest k of each goal (backbone.solve_end_control_point's choice)
    order = np.lexsort((np.abs(roots - k), rows))
    rows, roots = rows[order], roots[order]
    first = np.ones(rows.size, bool)
    first[1:] = rows[1:] != rows[:-1]
    lam[idx[rows[first]]] = roots[first]
    status[idx[rows[first]]] = SOLVED
    return lam, status


def _refine_adaptive(fixed, goals, tangents, lo, hi, length):
    """Roots in [lo, hi] as ``bezier.arc_length`` would give them: Newton on the rule of
    2 × 16 pieces, accepted where it agrees with the 16-piece rule to bezier._ARC_TOL at the
    root (arc_length returns the finer estimate then), else on 64 pieces checked against 32,
    and so on up to bezier._ARC_MAX_SUBINTERVALS (near-cusp curves)."""
    pieces = _REFINE_PIECES
    todo = np.arange(lo.size)
    roots = np.empty(lo.size)
    good = np.ones(lo.size, bool)
    coarser = _length_terms(fixed, goals, tangents, pieces // 2)
    while todo.size:
        terms = _length_terms(fixed, goals[todo], tangents[todo], pieces)
        r, ok = _refine(terms, lo[todo], hi[todo], length)
        roots[todo], good[todo] = r, ok
        if 2 * pieces > bezier._ARC_MAX_SUBINTERVALS:
            break
        moved = np.abs(_length_at(terms, r) - _length_at(coarser, r)) > bezier._ARC_TOL
        todo, coarser = todo[moved & ok], tuple(a[moved & ok] for a in terms[:2]) + terms[2:]
        pieces *= 2
    return roots, good


def _refine(terms, lo: FloatArray, hi: FloatArray, length: float) -> tuple[FloatArray, FloatArray]:
    """Roots of L(λ) = length in [lo, hi] (M,) by Newton steps kept inside a shrinking bracket
    (bisection when a step leaves it). Returns (roots, ok) where ok means the accurate length
    changes sign over the bracket (the cheap one did: a near-tangent pair may not)."""
    f_lo = _length_at(terms, lo) - length
    f_hi = _length_at(terms, hi) - length
    ok = np.sign(f_lo) * np.sign(f_hi) <= 0
    rising = f_hi > f_lo
    # start at the secant point of the bracket; iterate on the unconverged rows only
    lam = np.where(ok & (f_hi != f_lo), lo - f_lo * (hi - lo) / np.where(f_hi != f_lo, f_hi - f_lo, 1.0), lo)
    lam = np.clip(lam, lo, hi)
    lo, hi = lo.copy(), hi.copy()
    active = np.flatnonzero(ok)
    for _ in range(_ROOT_MAX_ITER):
        if active.size == 0:
            break
        sub = (terms[0][active], terms[1][active]) + terms[2:]
        la = lam[active]
        value, slope = _length_and_slope(sub, la)
        f = value - length
        go = np.abs(f) > _ROOT_TOL
        active, la, f, slope = active[go], la[go], f[go], slope[go]
        below = (f < 0) == rising[active]  # the root lies above la
        lo[active] = np.where(below, la, lo[active])
        hi[active] = np.where(below, hi[active], la)
        newton = la - np.divide(f, slope, out=np.full_like(f, np.inf), where=slope != 0)
        lo_a, hi_a = lo[active], hi[active]
        lam[active] = np.where((newton > lo_a) & (newton < hi_a), newton, 0.5 * (lo_a + hi_a))
        stuck = hi_a - lo_a <= _BRACKET_EPS * np.maximum(1.0, hi_a)
        active = active[~stuck]
    return lam, ok


def upper_control_points(robot: Robot, goals: FloatArray, tangents: FloatArray, lam: FloatArray,
                         arc: BaseArc | None = None) -> FloatArray:
    """(N, 5, 3) control points ``[P0, P1, P2, G − λ r_a, G]`` of the solved quartics, m."""
    arc = base_arc(robot) if arc is None else arc
    fixed = continuity_control_points(arc, degree=4)
    n = goals.shape[0]
    return np.concatenate((np.broadcast_to(fixed, (n, 3, 3)), (goals - lam[:, None] * tangents)[:, None],
                           goals[:, None]), axis=1)


# cubic Bernstein -> monomial coefficients: C'(t) = sum_m t^m (M @ H)_m
@dataclass(frozen=True)
class BatchDiscretization:
    """Curvature–torsion discretization of N backbones (Eqs. 8–10, 17, 23).

    q (N, 16) rad; frames (N, 17, 4, 4); error (N,) E_nm of Eq. (17); local_energy (N, 17) 1/m.
    """

    q: FloatArray
    frames: FloatArray
    error: FloatArray
    local_energy: FloatArray


def _base_samples(robot: Robot, arc: BaseArc, nodes: int):
    """Base links' node arc lengths, weights, points, link rotations and energies (shared)."""
    nb = robot.n_base_links
    x, w = bezier.gauss_legendre(nodes)
    s_joint = robot.joint_arclengths
    lengths = np.diff(s_joint)
    s = s_joint[:-1, None] + lengths[:, None] * x  # (17, n)
    weights = lengths[:, None] * w
    points = arc.point_at_arclength(s[:nb])
    rotation = np.zeros((nb, 3))
    rotation[:, 2] = arc.turn_sign * arc.curvature * weights[:nb].sum(axis=1)  # κB = σκn, n = yaw axis
    base_energy = robot.link_lengths[:nb] * arc.curvature**2  # κ constant, τ = 0 on the arc
    return s, weights, points, rotation, base_energy


def discretize_batch(robot: Robot, ctrl: FloatArray, nodes: int = NODES_PER_LINK,
                     arc: BaseArc | None = None) -> BatchDiscretization:
    """Curvature–torsion discretization of the backbones with upper quartics ``ctrl`` (N, 5, 3),
    as ``discretization.discretize_curvature_torsion`` does for one (same nodes, same frame)."""
    arc = base_arc(robot) if arc is None else arc
    n = ctrl.shape[0]
    nb, n_links = robot.n_base_links, robot.n_links
    n_up = n_links - nb
    s, weights, base_points, base_rot, base_energy = _base_samples(robot, arc, nodes)
    s_joint = robot.joint_arclengths
    # knot, its link's nodes, next knot, ..., last knot (the order the Bishop frame is carried in)
    s_up = np.concatenate((s_joint[nb:, None], np.pad(s[nb:], ((0, 1), (0, 0)), constant_values=np.nan)), axis=1)
    s_up = s_up.ravel()[:-nodes] - arc.length
    upper_len = robot.upper_length
    t_up = parameters_at_arclength(ctrl, np.broadcast_to(np.clip(s_up, 0.0, upper_len), (n, s_up.size)))
    h1 = bezier.hodograph(ctrl)
    h2 = bezier.hodograph(h1)
    d0, d1, d2, d3 = (basis @ c for basis, c in zip(_bernstein_family(4, t_up), (ctrl, h1, h2, bezier.hodograph(h2))))
    tan = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
    r0 = arc.normal - np.einsum("nd,d->n", tan[:, 0], arc.normal)[:, None] * tan[:, 0]
    yaw = primitives.rotation_minimizing_frames(d0, tan, r0 / np.linalg.norm(r0, axis=-1, keepdims=True))
    node_idx = (np.arange(n_up)[:, None] * (nodes + 1) + 1 + np.arange(nodes)).ravel()
    kv = geometry.invariants(d1[:, node_idx], d2[:, node_idx], d3[:, node_idx])[0]
    tn, yn = tan[:, node_idx], yaw[:, node_idx]
    local = np.stack((np.einsum("nmk,nmk->nm", kv, tn),
                      np.einsum("nmk,nmk->nm", kv, geometry.cross(yn, tn)),
                      np.einsum("nmk,nmk->nm", kv, yn)), axis=-1).reshape(n, n_up, nodes, 3)
    up_w = weights[nb:]
    rotation = np.concatenate((np.broadcast_to(base_rot, (n, nb, 3)), np.einsum("ln,Nlnk->Nlk", up_w, local)), axis=1)
    q = np.einsum("nij,ij->ni", rotation[:, :-1] + rotation[:, 1:], robot.joint_axes)
    upper_energy = energy.link_energies(ctrl, t_up[:, :: nodes + 1])[0]  # between the knots s_8 .. s_17
    local_energy = np.concatenate((np.broadcast_to(base_energy, (n, nb)), upper_energy), axis=1)
    frames = link_frames(robot, q)
    curve = np.concatenate((np.broadcast_to(base_points, (n,) + base_points.shape),
                            d0[:, node_idx].reshape(n, n_up, nodes, 3)), axis=1)  # (N, 17, n, 3)
    chain = frames[:, :, None, :3, 3] + (s - s_joint[:-1, None])[None, :, :, None] * frames[:, :, None, :3, 0]
    gap = np.linalg.norm(curve - chain, axis=-1)
    error = np.einsum("ln,Nln->N", weights, gap) / robot.total_length**2
    return BatchDiscretization(q=q, frames=frames, error=error, local_energy=local_energy)


def head_tips(robot: Robot, frames: FloatArray) -> FloatArray:
    """(N, 3) head tip of each chain, m."""
    return chain_points_from_frames(robot, frames)[:, -1]


__all__ = ["solve_lambdas", "upper_control_points", "discretize_batch",
           "BatchDiscretization", "head_tips", "STATUS_NAMES"]
