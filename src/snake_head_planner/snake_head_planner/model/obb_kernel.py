"""The boxes' separating-axis gaps, compiled: the twin of
:func:`~snake_head_planner.model.primitives.separating_gaps` (Gottschalk's OBB test over the 15
axes), one pair at a time (:func:`box_gap`, also the fast judge's test in
:mod:`~snake_head_planner.judge.validity_kernel`) with the same expressions as the numpy code,
so the gaps agree to rounding (numpy's matrix products may group their three products
differently)."""

from __future__ import annotations

import math

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def box_gap(rot, centres, half, a, b, r, t, ar, parallel):  # pragma: no cover - compiled
    """Largest gap between boxes a and b over the 15 separating axes
    (primitives.separating_gaps); ``r``, ``ar`` (3, 3) and ``t`` (3,) are scratch."""
    ha, hb = half[a], half[b]
    for i in range(3):
        t[i] = rot[a, 0, i] * (centres[b, 0] - centres[a, 0]) + rot[a, 1, i] * (centres[b, 1] - centres[a, 1]) \
            + rot[a, 2, i] * (centres[b, 2] - centres[a, 2])
        for j in range(3):
            r[i, j] = rot[a, 0, i] * rot[b, 0, j] + rot[a, 1, i] * rot[b, 1, j] + rot[a, 2, i] * rot[b, 2, j]
            ar[i, j] = abs(r[i, j])
    gap = -np.inf
    for i in range(3):
        gap = max(gap, abs(t[i]) - ha[i] - (ar[i, 0] * hb[0] + ar[i, 1] * hb[1] + ar[i, 2] * hb[2]))
    for j in range(3):
        proj = t[0] * r[0, j] + t[1] * r[1, j] + t[2] * r[2, j]
        gap = max(gap, abs(proj) - (ha[0] * ar[0, j] + ha[1] * ar[1, j] + ha[2] * ar[2, j]) - hb[j])
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            sin2 = 1.0 - r[i, j] * r[i, j]
            if sin2 > parallel:
                sep = abs(t[i2] * r[i1, j] - t[i1] * r[i2, j])
                reach = ha[i1] * ar[i2, j] + ha[i2] * ar[i1, j] + hb[j1] * ar[i, j2] + hb[j2] * ar[i, j1]
                gap = max(gap, (sep - reach) / math.sqrt(sin2))
    return gap


@kernel
def separating_gaps(rot, centres, half, a, b, parallel_tol):  # pragma: no cover - compiled
    """(K,) largest gap between boxes a[k] and b[k] over the 15 separating axes, m."""
    out = np.empty(a.shape[0])
    r = np.empty((3, 3))
    ar = np.empty((3, 3))
    t = np.empty(3)
    for k in range(a.shape[0]):
        out[k] = box_gap(rot, centres, half, a[k], b[k], r, t, ar, parallel_tol)
    return out
