"""The boxes' separating-axis gaps of many pairs, compiled: the twin of
:func:`~snake_head_planner.model.primitives.separating_gaps` (Gottschalk's OBB test over the 15
axes), pair by pair by the judge's own compiled test
(:func:`~snake_head_planner.judge.validity_kernel._box_gap`, the same expressions as the numpy
code), so the gaps agree to rounding (numpy's matrix products may group their three products
differently)."""

from __future__ import annotations

import numpy as np

from snake_head_planner.judge.validity_kernel import _box_gap
from snake_head_planner.model.compiled import kernel


@kernel
def separating_gaps(rot, centres, half, a, b, parallel_tol):  # pragma: no cover - compiled
    """(K,) largest gap between boxes a[k] and b[k] over the 15 separating axes, m."""
    out = np.empty(a.shape[0])
    r = np.empty((3, 3))
    ar = np.empty((3, 3))
    t = np.empty(3)
    for k in range(a.shape[0]):
        out[k] = _box_gap(rot, centres, half, a[k], b[k], r, t, ar, parallel_tol)
    return out
