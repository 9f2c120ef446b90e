"""The rate check's compiled segment peaks (peaks_kernel) against the numpy path of
TrajectoryReference._segment_peaks, and the gate's verdicts with either."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.model import compiled
from snake_head_planner.motion import reference
from snake_head_planner.motion.reference import JointReference, TrajectoryReference, validated_reference

pytestmark = pytest.mark.skipif(not compiled.available("segment peaks", reference.warm_peaks_kernel),
                                reason="numba cannot build the segment peaks here (the numpy path runs)")

J = 16


def _random_trajectory(rng):
    """Points of a random degree (positions; + velocities; + accelerations), random spacing
    from 1 ms to 1 s with an occasional repeated time left out (times increase strictly)."""
    n = int(rng.integers(1, 60))
    times = np.cumsum(rng.uniform(1e-3, 1.0, n)) + rng.uniform(0.0, 0.5)
    pos = rng.normal(scale=0.8, size=(n, J))
    degree = int(rng.choice([1, 3, 5]))
    vel = rng.normal(scale=2.0, size=(n, J)) if degree >= 3 else None
    acc = rng.normal(scale=20.0, size=(n, J)) if degree == 5 else None
    return times, pos, vel, acc


def _start(rng):
    return JointReference(rng.normal(scale=0.5, size=J), rng.normal(size=J), rng.normal(size=J))


def test_the_kernel_finds_the_numpy_paths_peaks_on_1000_seeded_trajectories():
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(1000):
        times, pos, vel, acc = _random_trajectory(rng)
        start, per_segment = _start(rng), int(rng.integers(2, 40))
        now = float(rng.uniform(0.0, times[-1]))  # on time or late
        refs = [TrajectoryReference(now, 0.0, start, range(J), times, pos, vel, acc, compiled=c) for c in (True, False)]
        fast, slow = (r._segment_peaks(per_segment) for r in refs)
        for a, b in zip(fast, slow):
            assert np.array_equal(a < 0.0, b < 0.0)  # the same jumps left out
            worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300), initial=0.0)))
        for (peak, value, at, joint), (peak0, value0, at0, joint0) in zip(*(r.peak_rates(per_segment) for r in refs)):
            assert (peak, value) == pytest.approx((peak0, value0), rel=1e-12) and (at, joint) == (at0, joint0)
    assert worst < 1e-12


def test_the_gate_judges_alike_with_either_path(monkeypatch):
    """validated_reference's verdict (accepted, or the refusal's text) on trajectories near the
    robot's rate limits is the same with the compiled peaks and with numpy's."""
    rng = np.random.default_rng(9)
    names = [f"joint_{i + 1}" for i in range(J)]
    verdicts = {True: [], False: []}
    cases = [(_random_trajectory(rng), _start(rng)) for _ in range(300)]
    for path in (True, False):
        monkeypatch.setattr(reference, "_peaks_kernel", (lambda k=reference._peaks_kernel(): k) if path else
                            (lambda: None))
        for (times, pos, vel, acc), start in cases:
            try:
                join, _ = validated_reference(names, names, times, pos, vel, acc, origin=0.0, now=0.0,
                                              rate_limits=(3.0, 30.0), start_state=start)
                verdicts[path].append(("ok", join))
            except ValueError as exc:
                verdicts[path].append(("refused", str(exc)))
    assert verdicts[True] == verdicts[False]
    assert {v[0] for v in verdicts[True]} == {"ok", "refused"}
