"""The compiled arc-length inversion (arclength_kernel) against its numpy twin in bezier and
against the arc length itself (an independent quadrature)."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.curves import bezier

pytestmark = pytest.mark.skipif(bezier._inversion_kernel() is None,
                                reason="numba cannot build the arc-length kernel here (the numpy loop runs)")


def test_matches_the_numpy_twin_and_the_arc_length():
    """2,000 seeded points on 100 random curves of degree 3-7, near-cusp ones included: the same
    parameters as the numpy loop to rounding, and S(t) = s."""
    rng = np.random.default_rng(8)
    cases = 0
    for k in range(100):
        ctrl = rng.normal(size=(int(rng.integers(4, 9)), 3))
        if k % 10 == 0:
            ctrl[2] = ctrl[1]  # a doubled control point: a curve that almost stops
        total = float(bezier.arc_length(ctrl))
        s = np.sort(rng.uniform(0.0, total, 20))
        s[0], s[-1] = 0.0, total
        got = bezier.parameters_at_arclength(ctrl, s)
        want = bezier.parameters_at_arclength(ctrl, s, compiled=False)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        # the inversion's table and the adaptive arc length may differ by _RANGE_TOL (bezier)
        np.testing.assert_allclose(bezier.cumulative_arc_length(ctrl, got[1:]), s[1:], rtol=0, atol=bezier._RANGE_TOL)
        cases += s.size
    assert cases >= 2000


def test_refuses_lengths_off_the_curve():
    ctrl = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [2.0, 1, 0]])
    with pytest.raises(ValueError, match="outside"):
        bezier.parameters_at_arclength(ctrl, np.array([10.0]))
