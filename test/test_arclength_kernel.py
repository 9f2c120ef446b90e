"""The compiled arc-length inversion (arclength_kernel) against its numpy twin in bezier and
against the arc length itself (an independent quadrature)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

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


# a backbone's upper quartic that failed the inversion on its first table (found by
# bench/reach.py's seeded goals): its first three control points on the ground, the speed
# from 0.09 to over 3 m within one of the 16 table intervals
_SHARP = np.array([[-0.4033053499567493, 0.0399773197106317, 0.0],
                   [-0.4133650149205783, -0.01043584903396197, 0.0],
                   [-0.40662029030287605, -0.06420223943316529, 0.0],
                   [-0.3191028389070648, 0.14703201417019027, 0.741645572386665],
                   [-0.3039072058093494, 0.1416714726315072, 0.6817232075704914]])


@pytest.mark.parametrize("compiled", [True, False])
def test_a_sharply_varying_speed_refines_the_table_until_s_of_t_is_s(compiled):
    total = float(bezier.arc_length(_SHARP))
    s = np.linspace(0.0, total, 200)
    _, first_table = bezier._invert_on_grid(_SHARP, s, bezier._INVERSE_TOL, compiled, bezier._ARC_SUBINTERVALS)
    assert first_table > bezier._RANGE_TOL  # the case is real: one rule per interval misses
    t = bezier.parameters_at_arclength(_SHARP, s, compiled=compiled)
    assert np.all(np.diff(t) > 0.0)
    # against an independent adaptive quadrature of the speed
    d1 = bezier.hodograph(_SHARP)
    speed = lambda u: float(np.linalg.norm(bezier.evaluate(d1, np.array([u]))))  # noqa: E731
    got = np.array([quad(speed, 0.0, ti, epsabs=1e-13, epsrel=1e-13, limit=200)[0] for ti in t])
    np.testing.assert_allclose(got, s, rtol=0, atol=1e-10)


def test_refuses_lengths_off_the_curve():
    ctrl = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [2.0, 1, 0]])
    with pytest.raises(ValueError, match="outside"):
        bezier.parameters_at_arclength(ctrl, np.array([10.0]))
