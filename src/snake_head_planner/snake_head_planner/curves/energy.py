"""Local energies of Eq. (23), ``∫ (κ² + τ²) ds`` over each link of a Bézier curve, integrated
adaptively to a stated relative tolerance.

A fixed rule per link is not enough: where ``C' × C''`` nearly vanishes τ (Eq. 22) peaks
sharply, and where the curve nearly stops (near cusps) κ (Eq. 21) does. On the README's example
goal an 8-node Gauss–Legendre rule put link 9 at 1,253.1 1/m; the integral is 840.48 1/m
(τ peaks at 557 1/m near t = 0.01). The energies decide the modified method's gate
(Sec. 2.3.2), so they are integrated until their error estimate is below ``_ENERGY_RTOL`` of
their value, as the arc length is (``bezier.arc_length``).

In the curve parameter t (``ds = |C'| dt``, Eq. 20) the integrand is
``g(t) = (κ(t)² + τ(t)²) |C'(t)|``. Each link's interval is integrated by the 15-point Kronrod
rule with QUADPACK's error estimate (qk15, what ``scipy.integrate.quad`` uses), built on the
difference from the 7-point Gauss rule on the same nodes. A sub-interval whose estimate exceeds
its share of its link's tolerance (the tolerance times its width over the link's width) is cut
into ``_SPLIT`` equal pieces; the others are final, so the estimates of a link's final
sub-intervals add up to at most its tolerance. All links of all curves are integrated together:
only the sub-intervals still over their share are evaluated again. Measured against
``scipy.integrate.quad`` (relative 1e-12) on 206 curves, near-cusp ones among them: the largest
relative difference is 7e-13; on links where κ dips below KAPPA_MIN (τ's jump) 4e-9, within
their own error estimates (test_energy).

Shapes: N curves of degree h, M links per curve; metres, 1/m.
"""

from __future__ import annotations

from math import comb

import numpy as np

from snake_head_planner.curves import frenet as geometry
from snake_head_planner.model import compiled as _compiled
from snake_head_planner.model.types import FloatArray

_ENERGY_RTOL = 1e-10  # relative: far below any use of E_t (whose study grid steps by 0.3 in log10)
_ENERGY_ATOL = 1e-12  # 1/m: the floor for a straight link (κ = τ = 0), 12 orders below E_t ≥ 2 1/m
_ROUNDING = 50.0 * np.finfo(float).eps  # QUADPACK's floor of an error estimate, relative
_SPLIT = 4  # pieces an interval over its share is cut into (fewer rounds than bisection)
# refinement rounds at most: 4^24 pieces of a link are 3.6e-15 of its width in t, the
# resolution of the knots themselves; what is left after them is returned with its estimate
_MAX_ROUNDS = 24
_MAX_PIECES = 16384  # sub-intervals of one link under refinement at most (a bound on memory and time)
# sub-intervals per block of evaluation: 15,360 points, temporaries that stay in cache (3x
# faster than blocks of 20,000)
_BLOCK = 1024

# Gauss–Kronrod (7, 15) on [−1, 1]: QUADPACK's qk15 abscissae (non-negative half, descending)
# and weights; the Gauss nodes are every other one, from the second.
_XGK = np.array([0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                 0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                 0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                 0.207784955007898467600689403773245, 0.0])
_WGK = np.array([0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                 0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                 0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                 0.204432940075298892414161999234649, 0.209482141084727828012999174891714])
_WG = np.array([0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
                0.381830050505118944950369775488975, 0.417959183673469387755102040816327])


def kronrod_rule() -> tuple[FloatArray, FloatArray, FloatArray]:
    """The 15 nodes on [−1, 1] (ascending), their Kronrod weights and the Gauss weights of the
    7-point rule embedded in them (0 at the 8 Kronrod-only nodes)."""
    nodes = np.concatenate((-_XGK[:-1], _XGK[::-1]))
    kronrod = np.concatenate((_WGK[:-1], _WGK[::-1]))
    gauss = np.zeros(15)
    gauss[1:7:2] = _WG[:3]
    gauss[7] = _WG[3]
    gauss[9:15:2] = _WG[2::-1]
    return nodes, kronrod, gauss


_NODES, _W_KRONROD, _W_GAUSS = kronrod_rule()
_RULES = np.stack((_W_KRONROD, _W_KRONROD - _W_GAUSS), axis=1)  # (15, 2): estimate, error


def _monomial_matrix(degree: int) -> FloatArray:
    """(h + 1, h + 1) M with ``C(t) = Σ_m t^m (M @ P)_m`` for Bézier control points P (Eq. 2)."""
    m = np.zeros((degree + 1, degree + 1))
    for j in range(degree + 1):
        for i in range(j + 1):
            m[j, i] = comb(degree, j) * comb(j, i) * (-1.0) ** (j - i)
    return m


def stacked_coefficients(ctrl: FloatArray) -> FloatArray:
    """Monomial coefficients (ascending powers) of C', C'' and C''' of curves (N, h + 1, 3),
    side by side: (N, h, 9), C' in columns 0–2, C'' in 3–5, C''' in 6–8 (zero-padded)."""
    ctrl = np.asarray(ctrl, dtype=float)
    degree = ctrl.shape[-2] - 1
    a = _monomial_matrix(degree) @ ctrl  # (N, h + 1, 3): C
    out = np.zeros(ctrl.shape[:1] + (degree, 9))
    for j in range(3):
        a = a[:, 1:] * np.arange(1.0, a.shape[1])[:, None]  # the derivative's coefficients
        out[:, : a.shape[1], 3 * j : 3 * j + 3] = a
    return out


def energy_density_dt(coef: FloatArray, t: FloatArray) -> FloatArray:
    """``(κ² + τ²) |C'|`` (K, n) at parameters t (K, n): the integrand of Eq. (23) in t, for
    :func:`stacked_coefficients` rows (K, h, 9), one curve per row.

    κ² = |C' × C''|² / |C'|⁶ (Eq. 21) and τ = (C' × C'') · C''' / |C' × C''|² (Eq. 22), 0 where
    κ < geometry.KAPPA_MIN as in ``geometry.invariants``; fused here (one product for the three
    derivatives, no curvature vector) because the studies evaluate it at ~10⁸ points."""
    powers = np.empty(t.shape + (coef.shape[1],))
    powers[..., 0] = 1.0
    for m in range(1, coef.shape[1]):
        np.multiply(powers[..., m - 1], t, out=powers[..., m])
    d = powers @ coef  # (K, n, 9)
    d1, d2, d3 = d[..., 0:3], d[..., 3:6], d[..., 6:9]
    c = geometry.cross(d1, d2)
    c2 = np.einsum("...i,...i->...", c, c)
    v2 = np.einsum("...i,...i->...", d1, d1)
    num = np.einsum("...i,...i->...", c, d3)
    out = c2 / (v2 * v2 * v2)  # κ²
    tau = np.divide(num, c2, out=np.zeros_like(num), where=(out >= geometry.KAPPA_MIN**2) & (c2 > 0))
    out += tau * tau
    out *= np.sqrt(v2)
    return out


def _gauss_kronrod(coef: FloatArray, rows: FloatArray, lo: FloatArray,
                   hi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """K15 estimates of ∫_lo^hi g dt on curves ``rows`` (K,), their error estimates (K,),
    QUADPACK's qk15: ``ρ · min(1, (200 |K15 − G7| / ρ)^1.5)`` with ρ = ∫ |g − mean g| by K15,
    and never below 50 ε ∫ |g| (what double precision can resolve), and (K,) bool: the
    estimate is that floor (splitting cannot improve it)."""
    est = np.empty(lo.size)
    err = np.empty(lo.size)
    rounding = np.empty(lo.size, dtype=bool)
    for start in range(0, lo.size, _BLOCK):
        b = slice(start, start + _BLOCK)
        half = 0.5 * (hi[b] - lo[b])
        t = (0.5 * (hi[b] + lo[b]))[:, None] + half[:, None] * _NODES
        g = energy_density_dt(coef[rows[b]], t)
        sums = g @ _RULES  # (B, 2): K15 and K15 − G7 on [−1, 1]
        spread = np.abs(g - 0.5 * sums[:, :1]) @ _W_KRONROD  # ρ on [−1, 1] (g ≥ 0: ∫ |g| = K15)
        raw = np.abs(sums[:, 1])
        ratio = np.divide(200.0 * raw, spread, out=np.zeros_like(raw), where=spread > 0)
        scaled = spread * np.minimum(1.0, ratio**1.5)
        floor = _ROUNDING * np.abs(sums[:, 0])
        estimate = np.where(spread > 0, scaled, raw)
        est[b] = half * sums[:, 0]
        err[b] = half * np.maximum(estimate, floor)
        rounding[b] = estimate <= floor
    return est, err, rounding


def _split(entry: FloatArray, lo: FloatArray, hi: FloatArray, pieces: int):
    """Each interval [lo, hi] (K,) cut into ``pieces`` equal ones: (entry, lo, hi), each (K pieces,)."""
    edges = lo[:, None] + (hi - lo)[:, None] * (np.arange(pieces + 1) / pieces)
    edges[:, -1] = hi
    return np.repeat(entry, pieces), edges[:, :-1].ravel(), edges[:, 1:].ravel()


def _energy_kernel():
    """:mod:`~snake_head_planner.curves.energy_kernel` where it can run here, else None (imported on first use)."""
    return _compiled.kernel_module("local energies", "snake_head_planner.curves.energy_kernel", warm_energy_kernel)


def warm_energy_kernel() -> None:
    """Compile (or load) the local-energy kernel: one link of a cubic."""
    ctrl = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]]])
    _compiled_energies(stacked_coefficients(ctrl), np.array([[0.0, 1.0]]), _ENERGY_RTOL)


def _compiled_energies(coef: FloatArray, knots: FloatArray, rtol: float) -> tuple[FloatArray, FloatArray]:
    from snake_head_planner.curves import energy_kernel

    p = _compiled.plain
    return energy_kernel.link_energies(p(coef), p(knots), float(rtol), _ENERGY_ATOL, _NODES, _W_KRONROD,
                                       _W_KRONROD - _W_GAUSS, _ROUNDING, geometry.KAPPA_MIN**2, _SPLIT,
                                       _MAX_ROUNDS, _MAX_PIECES)


def link_energies(ctrl: FloatArray, knots: FloatArray, rtol: float = _ENERGY_RTOL, *,
                  compiled: bool = True) -> tuple[FloatArray, FloatArray]:
    """Local energies of Eq. (23) of the links between consecutive knots and their error
    estimates, both (N, M) in 1/m.

    Args:
        ctrl: (N, h + 1, 3) Bézier control points, m.
        knots: (N, M + 1) increasing parameters in [0, 1]: link j of curve n spans
            ``[knots[n, j], knots[n, j + 1]]``.
        rtol: relative tolerance of each energy: its error estimate is at most
            ``rtol × energy + _ENERGY_ATOL`` unless _MAX_ROUNDS refinements or _MAX_PIECES
            sub-intervals did not get there.

    A sub-interval is final when its error estimate is within its share of the tolerance, or
    at the rounding floor (where g is ~10⁴ times its link's mean and the share is below what
    double precision resolves: such pieces would be split for ever, 4× more each round), or
    when its link's estimates add up to the tolerance. A jump of g (τ set to 0 below
    geometry.KAPPA_MIN) is never within its share: it is left to the last rule, its piece's
    error shrinking 4× a round.

    Link by link in :mod:`~snake_head_planner.curves.energy_kernel` where numba builds it
    (``compiled=False``: this numpy code, its reference). The two agree to rounding except on a
    link through the torsion cutoff: there g peaks at ~1e11 next to its jump, its rounding
    noise (1e-12 relative: C' × C'' cancels) decides the rounding-floor test of a few pieces,
    and the piece bound is reached a round earlier or later; both stay within their error
    estimates, which _MAX_PIECES keeps below 1e-7 of the energy (test_energy).
    """
    ctrl = np.asarray(ctrl, dtype=float)
    knots = np.asarray(knots, dtype=float)
    n, m = knots.shape[0], knots.shape[1] - 1
    coef = stacked_coefficients(ctrl)
    if compiled and _energy_kernel() is not None:
        return _compiled_energies(coef, knots, rtol)
    size = n * m
    entry = np.arange(size)
    lo, hi = knots[:, :-1].ravel(), knots[:, 1:].ravel()
    link_width = hi - lo
    value, error = np.zeros(size), np.zeros(size)  # sums over the final sub-intervals
    for _ in range(_MAX_ROUNDS):
        est, err, rounding = _gauss_kronrod(coef, entry // m, lo, hi)
        tol = rtol * np.abs(value + np.bincount(entry, est, minlength=size)) + _ENERGY_ATOL
        done = error + np.bincount(entry, err, minlength=size) <= tol
        done |= np.bincount(entry, minlength=size) * _SPLIT > _MAX_PIECES  # give up: no more pieces
        width = link_width[entry]
        share = np.divide(hi - lo, width, out=np.ones_like(lo), where=width > 0)
        final = done[entry] | rounding | (err <= tol[entry] * share)
        value += np.bincount(entry[final], est[final], minlength=size)
        error += np.bincount(entry[final], err[final], minlength=size)
        if final.all():
            return value.reshape(n, m), error.reshape(n, m)
        entry, lo, hi = _split(entry[~final], lo[~final], hi[~final], _SPLIT)
    est, err, _ = _gauss_kronrod(coef, entry // m, lo, hi)
    value += np.bincount(entry, est, minlength=size)
    error += np.bincount(entry, err, minlength=size)
    return value.reshape(n, m), error.reshape(n, m)


__all__ = ["link_energies", "energy_density_dt", "stacked_coefficients", "kronrod_rule"]
