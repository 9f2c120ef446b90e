"""Piecewise Bernstein polynomials evaluated, compiled: the twin of ``scipy.interpolate.BPoly``'s
``__call__`` (with extrapolation) for the timing's dense grids.

The same interval search (closed on the right at the last breakpoint, extrapolating beyond
both ends, NaN for NaN), the same local parameter, derivative coefficients and Bernstein sums
with the same operations in the same order as SciPy's compiled evaluation (``pow`` for the
powers), so the values are SciPy's bit for bit; what changes is that each point's basis is
formed once for all columns and each interval's derivative coefficients once for all its
points.
"""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def _interval(x, xval, interval):  # pragma: no cover - compiled
    """Index i with x[i] <= xval < x[i + 1] (the last one at x[-1], the end ones beyond), -1 for NaN."""
    n = x.shape[0]
    a, b = x[0], x[n - 1]
    if not (a <= xval <= b):
        if xval < a:
            return 0
        if xval > b:
            return n - 2
        return -1
    if xval == b:
        return n - 2
    if interval < 0 or interval >= n:
        interval = 0
    if xval >= x[interval]:
        low, high = interval, n - 2
    else:
        low, high = 0, interval
    if xval < x[low + 1]:
        high = low
    while low < high:
        mid = (high + low) // 2
        if xval < x[mid]:
            high = mid
        elif xval >= x[mid + 1]:
            low = mid + 1
        else:
            low = mid
            break
    return low


@kernel
def evaluate(c, x, t, nu):  # pragma: no cover - compiled
    """(T, D) values of the ``nu``-th derivative, at times ``t`` (T,), of the piecewise Bernstein
    polynomial with coefficients ``c`` (K + 1, M, D) on breakpoints ``x`` (M + 1,), ascending."""
    k, m, d = c.shape[0] - 1, c.shape[1], c.shape[2]
    if nu > 0:  # the derivative's coefficients, interval by interval
        poch = 1.0
        for a in range(nu):
            poch *= k - a
        cd = np.empty((k - nu + 1, m, d))
        for i in range(m):
            for jp in range(d):
                for a in range(k - nu + 1):
                    term, comb = 0.0, 1.0
                    for j in range(nu + 1):
                        sign = 1.0 if (j + nu) % 2 == 0 else -1.0
                        term += c[j + a, i, jp] * sign * comb
                        comb *= 1.0 * (nu - j) / (j + 1)
                    cd[a, i, jp] = term * poch
    else:
        cd = c
    kk = cd.shape[0] - 1
    out = np.empty((t.shape[0], d))
    basis = np.empty(kk + 1)
    interval = 0
    for ip in range(t.shape[0]):
        xval = t[ip]
        i = _interval(x, xval, interval)
        if i < 0:
            out[ip, :] = np.nan
            continue
        interval = i
        ds = x[i + 1] - x[i]
        scale = math.pow(ds, float(nu)) if nu > 0 else 1.0
        s = (xval - x[i]) / ds
        s1 = 1.0 - s
        if kk >= 4:
            comb = 1.0
            for j in range(kk + 1):
                basis[j] = comb * math.pow(s, float(j)) * math.pow(s1, float(kk - j))
                comb *= 1.0 * (kk - j) / (j + 1.0)
        for jp in range(d):
            if kk == 0:
                res = cd[0, i, jp]
            elif kk == 1:
                res = cd[0, i, jp] * s1 + cd[1, i, jp] * s
            elif kk == 2:
                res = cd[0, i, jp] * s1 * s1 + cd[1, i, jp] * 2.0 * s1 * s + cd[2, i, jp] * s * s
            elif kk == 3:
                res = (cd[0, i, jp] * s1 * s1 * s1 + cd[1, i, jp] * 3.0 * s1 * s1 * s
                       + cd[2, i, jp] * 3.0 * s1 * s * s + cd[3, i, jp] * s * s * s)
            else:
                res = 0.0
                for j in range(kk + 1):
                    res += basis[j] * cd[j, i, jp]
            out[ip, jp] = res / scale if nu > 0 else res
    return out


@kernel
def quintic_hermite(x, y, dy, ddy, two):  # pragma: no cover - compiled
    """(6, M, D) Bernstein coefficients of the quintics through ``y`` (M + 1, D) with first and
    second derivatives ``dy``, ``ddy`` at breakpoints ``x`` (M + 1,): ``BPoly.from_derivatives``
    of (y, dy, ddy) at every breakpoint, by its left-to-right and right-to-left walks (the
    Pochhammer divisors 1, 5, 20 and the binomial signs as SciPy forms them). ``two`` = 2.0:
    SciPy's ``(xb - xa)**2`` is libm's pow, not always h * h to the last bit, and LLVM would
    make a pow of the constant 2.0 into h * h."""
    m, d = x.shape[0] - 1, y.shape[1]
    c = np.empty((6, m, d))
    for i in range(m):
        h = x[i + 1] - x[i]
        h2 = math.pow(h, two)
        for jp in range(d):
            c0 = y[i, jp] / 1.0 * 1.0
            c1 = dy[i, jp] / 5.0 * h
            c1 -= -1.0 * c0
            c2 = ddy[i, jp] / 20.0 * h2
            c2 -= 1.0 * c0
            c2 -= -2.0 * c1
            c5 = y[i + 1, jp] / 1.0 * 1.0 * 1.0
            c4 = dy[i + 1, jp] / 5.0 * -1.0 * h
            c4 -= -1.0 * c5
            c3 = ddy[i + 1, jp] / 20.0 * 1.0 * h2
            c3 -= -2.0 * c4
            c3 -= 1.0 * c5
            c[0, i, jp], c[1, i, jp], c[2, i, jp] = c0, c1, c2
            c[3, i, jp], c[4, i, jp], c[5, i, jp] = c3, c4, c5
    return c
