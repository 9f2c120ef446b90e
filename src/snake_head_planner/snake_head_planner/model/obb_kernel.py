"""The boxes' separating-axis gaps, compiled: the twin of
:func:`~snake_head_planner.model.primitives.separating_gaps` (Gottschalk's OBB test over the 15
axes), pair by pair with the same expressions as the numpy code, so the gaps agree to rounding
(numpy's matrix products may group their three products differently)."""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def separating_gaps(rot, centres, half, a, b, parallel_tol):  # pragma: no cover - compiled
    """(K,) largest gap between boxes a[k] and b[k] over the 15 separating axes, m."""
    n = a.shape[0]
    out = np.empty(n)
    r = np.empty((3, 3))
    ar = np.empty((3, 3))
    t = np.empty(3)
    for k in range(n):
        ia, ib = a[k], b[k]
        dx, dy, dz = centres[ib, 0] - centres[ia, 0], centres[ib, 1] - centres[ia, 1], centres[ib, 2] - centres[ia, 2]
        for i in range(3):  # everything in box a's frame: r = R_a^T R_b, t = R_a^T d
            t[i] = rot[ia, 0, i] * dx + rot[ia, 1, i] * dy + rot[ia, 2, i] * dz
            for j in range(3):
                r[i, j] = rot[ia, 0, i] * rot[ib, 0, j] + rot[ia, 1, i] * rot[ib, 1, j] + rot[ia, 2, i] * rot[ib, 2, j]
                ar[i, j] = abs(r[i, j])
        best = -np.inf
        for i in range(3):  # axes of a
            g = abs(t[i]) - half[ia, i] - (ar[i, 0] * half[ib, 0] + ar[i, 1] * half[ib, 1] + ar[i, 2] * half[ib, 2])
            best = max(best, g)
        for j in range(3):  # axes of b
            g = (abs(t[0] * r[0, j] + t[1] * r[1, j] + t[2] * r[2, j])
                 - (half[ia, 0] * ar[0, j] + half[ia, 1] * ar[1, j] + half[ia, 2] * ar[2, j]) - half[ib, j])
            best = max(best, g)
        for i in range(3):  # a_i x b_j, i1, i2 (j1, j2) the other two indices in cyclic order
            i1, i2 = (i + 1) % 3, (i + 2) % 3
            for j in range(3):
                j1, j2 = (j + 1) % 3, (j + 2) % 3
                sin2 = 1.0 - r[i, j] * r[i, j]
                if sin2 > parallel_tol:
                    sep = abs(t[i2] * r[i1, j] - t[i1] * r[i2, j])
                    reach = (half[ia, i1] * ar[i2, j] + half[ia, i2] * ar[i1, j] + half[ib, j1] * ar[i, j2]
                             + half[ib, j2] * ar[i, j1])
                    best = max(best, (sep - reach) / np.sqrt(sin2))
        out[k] = best
    return out
