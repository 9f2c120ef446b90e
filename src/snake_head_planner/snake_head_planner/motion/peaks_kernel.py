"""The rate check's segment peaks, compiled: the twin of the numpy path of
:meth:`~snake_head_planner.motion.reference.TrajectoryReference._segment_peaks`.

Per segment, the largest |speed| and |acceleration| of any joint over ``per_segment`` equally
spaced local times ``d k / P``, k = 0..P-1, of its power-basis polynomial (coefficients in local
seconds). The numpy path builds (S, J, P) arrays a chunk at a time (12,000 points: 6 million
samples of each, ~35 ms on the receiver's executor thread); this walks them without storing
one (~12 ms). Equal to the numpy path within rounding: the same polynomial, evaluated in Horner form.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.compiled import kernel


@kernel
def segment_peaks(coef, d, segments, per_segment, speed, accel):  # pragma: no cover - compiled
    """Fill ``speed[s]`` and ``accel[s]`` for each ``s`` of ``segments`` (the others untouched):
    coefficients ``coef`` (S, J, 6), durations ``d`` (S,) s."""
    n_joints = coef.shape[1]
    u = np.empty(per_segment)
    for k in range(per_segment):
        u[k] = k / per_segment
    t, v, a = np.empty(per_segment), np.empty(per_segment), np.empty(per_segment)
    for i in range(segments.shape[0]):
        s = segments[i]
        for k in range(per_segment):
            t[k] = d[s] * u[k]
        top_v, top_a = 0.0, 0.0
        for j in range(n_joints):
            v1, v2, v3, v4, v5 = (coef[s, j, 1], 2.0 * coef[s, j, 2], 3.0 * coef[s, j, 3], 4.0 * coef[s, j, 4],
                                  5.0 * coef[s, j, 5])
            a3, a4, a5 = 6.0 * coef[s, j, 3], 12.0 * coef[s, j, 4], 20.0 * coef[s, j, 5]
            for k in range(per_segment):  # the samples first, the peaks after: the first loop vectorizes
                x = t[k]
                v[k] = v1 + x * (v2 + x * (v3 + x * (v4 + x * v5)))
                a[k] = v2 + x * (a3 + x * (a4 + x * a5))
            for k in range(per_segment):
                top_v = max(top_v, abs(v[k]))
                top_a = max(top_a, abs(a[k]))
        speed[s] = top_v
        accel[s] = top_a
