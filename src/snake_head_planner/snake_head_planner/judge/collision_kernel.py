"""The self-collision sweep's axis distances, compiled: the twin of
:meth:`~snake_head_planner.judge.collision.SelfCollisionModel.axis_distances` (its numpy
``_segment_distances``).

The closest points of two segments by Ericson's clamping (Real-Time Collision Detection,
Sec. 5.1.9), pair by pair, by the judge's own compiled distance
(:func:`~snake_head_planner.judge.validity_kernel._segment_distance`): the same clamping as
the numpy code, so the distances agree to rounding.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.judge.validity_kernel import _segment_distance
from snake_head_planner.model.compiled import kernel


@kernel
def axis_distances(start, end, pairs, parallel_tol):  # pragma: no cover - compiled
    """(N, P) distances between segments start -> end (N, L, 3) of ``pairs`` (P, 2) of each state."""
    n, n_links, p = start.shape[0], start.shape[1], pairs.shape[0]
    out = np.empty((n, p))
    ends = np.empty((2 * n_links, 3))  # segment i is [ends[2 i], ends[2 i + 1]]
    for s in range(n):
        for i in range(n_links):
            for c in range(3):
                ends[2 * i, c] = start[s, i, c]
                ends[2 * i + 1, c] = end[s, i, c]
        for k in range(p):
            out[s, k] = _segment_distance(ends, 2 * pairs[k, 0], 2 * pairs[k, 1], parallel_tol)
    return out
