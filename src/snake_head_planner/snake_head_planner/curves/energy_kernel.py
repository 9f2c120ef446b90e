"""Local energies of Eq. (23), compiled: the twin of :func:`~snake_head_planner.curves.energy.link_energies`.

The same adaptive Gauss–Kronrod (7, 15) integration of ``g(t) = (κ² + τ²) |C'|`` (Eqs. 21, 22,
``ds = |C'| dt``), link by link instead of all links at once: a link's sub-intervals are kept in
the twin's order, judged by the same tests each round (its share of the link's tolerance, the
rounding floor, the link's sum within tolerance, the piece bound) and summed in the same order,
so the energies and their error estimates agree with the numpy twin to the rounding of a dot
product (the twin's matrix products sum in another order).
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def _density(coef, t, kappa_min2):  # pragma: no cover - compiled
    """g(t) of one curve from its stacked monomial coefficients (h, 9) (energy.energy_density_dt)."""
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = a8 = 0.0  # C', C'', C''' at t: scalars, no array a node
    power = 1.0
    for m in range(coef.shape[0]):
        if m > 0:
            power *= t
        row = coef[m]
        a0 += power * row[0]
        a1 += power * row[1]
        a2 += power * row[2]
        a3 += power * row[3]
        a4 += power * row[4]
        a5 += power * row[5]
        a6 += power * row[6]
        a7 += power * row[7]
        a8 += power * row[8]
    cx = a1 * a5 - a2 * a4
    cy = a2 * a3 - a0 * a5
    cz = a0 * a4 - a1 * a3
    c2 = cx * cx + cy * cy + cz * cz
    v2 = a0 * a0 + a1 * a1 + a2 * a2
    num = cx * a6 + cy * a7 + cz * a8
    out = c2 / (v2 * v2 * v2)
    tau = num / c2 if (out >= kappa_min2 and c2 > 0) else 0.0
    out += tau * tau
    return out * math.sqrt(v2)


@kernel
def _kronrod(coef, lo, hi, nodes, w_kronrod, w_diff, rounding_floor, kappa_min2, g):  # pragma: no cover
    """(estimate, error estimate, at the rounding floor) of ∫_lo^hi g dt (energy._gauss_kronrod)."""
    half = 0.5 * (hi - lo)
    mid = 0.5 * (hi + lo)
    k15 = 0.0
    diff = 0.0
    for k in range(nodes.shape[0]):
        g[k] = _density(coef, mid + half * nodes[k], kappa_min2)
        k15 += g[k] * w_kronrod[k]
        diff += g[k] * w_diff[k]
    spread = 0.0
    for k in range(nodes.shape[0]):
        spread += abs(g[k] - 0.5 * k15) * w_kronrod[k]
    raw = abs(diff)
    ratio = 200.0 * raw / spread if spread > 0 else 0.0
    estimate = spread * min(1.0, ratio**1.5) if spread > 0 else raw
    floor = rounding_floor * abs(k15)
    return half * k15, half * max(estimate, floor), estimate <= floor


@kernel
def link_energies(coef, knots, rtol, atol, nodes, w_kronrod, w_diff, rounding_floor, kappa_min2,
                  split, max_rounds, max_pieces):  # pragma: no cover - compiled
    """(energies (N, M), error estimates (N, M)) of the links between consecutive ``knots``
    (N, M + 1) of the curves with stacked coefficients ``coef`` (N, h, 9)."""
    n, m = knots.shape[0], knots.shape[1] - 1
    value = np.zeros((n, m))
    error = np.zeros((n, m))
    cap = max_pieces * split + split
    lo = np.empty(cap)
    hi = np.empty(cap)
    est = np.empty(cap)
    err = np.empty(cap)
    rnd = np.zeros(cap, dtype=np.bool_)
    nlo = np.empty(cap)
    nhi = np.empty(cap)
    g = np.empty(nodes.shape[0])
    for c in range(n):
        cc = coef[c]
        for j in range(m):
            lo[0], hi[0] = knots[c, j], knots[c, j + 1]
            width = hi[0] - lo[0]
            count = 1
            v = 0.0
            e = 0.0
            finished = False
            for _ in range(max_rounds):
                sum_est = 0.0
                sum_err = 0.0
                for p in range(count):
                    est[p], err[p], rnd[p] = _kronrod(cc, lo[p], hi[p], nodes, w_kronrod, w_diff,
                                                      rounding_floor, kappa_min2, g)
                    sum_est += est[p]
                    sum_err += err[p]
                tol = rtol * abs(v + sum_est) + atol
                done = e + sum_err <= tol or count * split > max_pieces
                add_est = 0.0
                add_err = 0.0
                kept = 0
                for p in range(count):
                    share = (hi[p] - lo[p]) / width if width > 0 else 1.0
                    if done or rnd[p] or err[p] <= tol * share:
                        add_est += est[p]
                        add_err += err[p]
                    else:
                        span = hi[p] - lo[p]
                        for q in range(split):  # energy._split's edges
                            nlo[kept] = lo[p] + span * (q / split)
                            nhi[kept] = lo[p] + span * ((q + 1) / split) if q < split - 1 else hi[p]
                            kept += 1
                v += add_est
                e += add_err
                if kept == 0:
                    finished = True
                    break
                count = kept
                lo[:count] = nlo[:count]
                hi[:count] = nhi[:count]
            if not finished:
                add_est = 0.0
                add_err = 0.0
                for p in range(count):
                    a, b, _r = _kronrod(cc, lo[p], hi[p], nodes, w_kronrod, w_diff, rounding_floor, kappa_min2, g)
                    add_est += a
                    add_err += b
                v += add_est
                e += add_err
            value[c, j] = v
            error[c, j] = e
    return value, error
