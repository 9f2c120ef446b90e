"""The compiled arc-length inversion (arclength_kernel) against its numpy twin in bezier and
against the arc length itself (an independent quadrature)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from snake_head_planner.curves import bezier

pytestmark = pytest.mark.skipif(bezier._arclength_kernel() is None,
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
    _, first_table = bezier._invert_on_grid(_SHARP, s, bezier._INVERSE_TOL, bezier._ARC_SUBINTERVALS)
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


def _curves(rng: np.random.Generator, n: int, degree: int) -> np.ndarray:
    """n random curves of one degree, every tenth with a doubled control point (near a cusp)."""
    ctrl = rng.normal(size=(n, degree + 1, 3))
    ctrl[::10, 2] = ctrl[::10, 1]
    return ctrl


def test_arc_lengths_match_the_numpy_twin_and_an_adaptive_quadrature():
    """1,200 seeded curves of degree 2-7 over random [t0, t1], adaptive and on the first rule:
    the twin's lengths to rounding; 30 of them against scipy's quad of the speed."""
    rng = np.random.default_rng(21)
    cases = 0
    for degree in range(2, 8):
        ctrl = _curves(rng, 200, degree)
        t0, t1 = np.sort(rng.uniform(0.0, 1.0, 2))
        for adaptive in (True, False):
            got = bezier.arc_length(ctrl, t0, t1, adaptive=adaptive)
            want = bezier.arc_length(ctrl, t0, t1, adaptive=adaptive, compiled=False)
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)
        cases += ctrl.shape[0]
        for c in ctrl[:5]:
            d1 = bezier.hodograph(c)
            speed = lambda u: float(np.linalg.norm(bezier.evaluate(d1, np.array([u]))))  # noqa: E731
            ref = quad(speed, t0, t1, epsabs=1e-14, epsrel=1e-13, limit=400)[0]
            assert float(bezier.arc_length(c, t0, t1)) == pytest.approx(ref, rel=1e-10, abs=1e-12)
    assert cases >= 1000


def test_cumulative_arc_lengths_match_the_numpy_twin():
    """1,000 seeded curves, 12 random breaks each: the twin's cumulative lengths to rounding,
    the last one the curve's arc length."""
    rng = np.random.default_rng(22)
    for k in range(1000):
        ctrl = _curves(rng, 1, int(rng.integers(2, 8)))[0] if k % 10 else _curves(rng, 10, 4)[0]
        breaks = np.append(np.sort(rng.uniform(0.0, 1.0, 11)), 1.0)
        got = bezier.cumulative_arc_length(ctrl, breaks)
        np.testing.assert_allclose(got, bezier.cumulative_arc_length(ctrl, breaks, compiled=False),
                                   rtol=1e-13, atol=1e-15)
        assert got[-1] == pytest.approx(float(bezier.arc_length(ctrl)), rel=1e-11, abs=1e-12)


def test_the_batched_quartic_inversion_matches_its_twin_and_the_arc_length():
    """1,000 upper quartics of workspace goals and 200 random quartics (near-cusp ones among
    them), 41 lengths each: the numpy twin's parameters to rounding, and S(t) = s."""
    from snake_head_planner.curves import batch_arclength
    from snake_head_planner.discretize import batch_backbone as bb
    from snake_head_planner.model.robot import load_robot
    from snake_head_planner.studies.workspace import curve_goals

    robot = load_robot()
    goals, tangents = curve_goals(robot, 2000, 20, np.arange(0, 40_000, 35))
    lam, status = bb.solve_lambdas(robot, goals, tangents)
    ok = status == bb.SOLVED
    ctrl = bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok])[:1000]
    assert ctrl.shape[0] == 1000
    rng = np.random.default_rng(23)
    for curves in (ctrl, _curves(rng, 200, 4)):
        total = bezier.arc_length(curves)
        s = total[:, None] * np.sort(rng.uniform(0.0, 1.0, (curves.shape[0], 41)), axis=1)
        s[:, 0] = 0.0
        got = batch_arclength.parameters_at_arclength(curves, s)
        want = batch_arclength.parameters_at_arclength(curves, s, compiled=False)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        for c in range(0, curves.shape[0], 50):  # S(t) by the one-curve adaptive quadrature
            np.testing.assert_allclose(bezier.cumulative_arc_length(curves[c], got[c, 1:], compiled=False),
                                       s[c, 1:], rtol=0, atol=bezier._RANGE_TOL)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_nan_length_is_refused_not_inverted(compiled):
    ctrl = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [2.0, 1, 0]])
    with pytest.raises(ValueError, match="outside"):
        bezier.parameters_at_arclength(ctrl, np.array([0.5, np.nan]), compiled=compiled)
