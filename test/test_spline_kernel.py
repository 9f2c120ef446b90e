"""The compiled spline evaluation (motion/spline_kernel.py, timing.evaluate) against SciPy's
BPoly, its twin: bit for bit on 1,000 seeded piecewise polynomials of degree 0-6 (values and
derivatives, points inside, on the breakpoints, beyond both ends, NaN), and SciPy itself for
what the kernel does not take."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BPoly

from snake_head_planner.model import compiled
from snake_head_planner.motion import timing
from snake_head_planner.motion.timing import MotionState, evaluate, fit_quintic

pytestmark = pytest.mark.skipif(not compiled.available("spline", timing.warm_spline_kernel),
                                reason="numba cannot build the spline kernel here (SciPy runs)")


def test_the_kernel_is_scipys_bpoly_bit_for_bit_on_1000_seeded_splines():
    rng = np.random.default_rng(13)
    for _ in range(1000):
        m, degree = int(rng.integers(1, 12)), int(rng.integers(0, 7))
        x = np.concatenate(([0.0], np.cumsum(rng.uniform(0.01, 2.0, m))))
        spline = BPoly(rng.normal(size=(degree + 1, m, int(rng.integers(1, 17)))), x)
        t = np.sort(rng.uniform(-0.5, x[-1] + 0.5, int(rng.integers(1, 200))))
        t = np.concatenate((t, x, [np.nan]))  # every breakpoint, and a NaN
        for nu in range(min(degree, 3) + 1):
            np.testing.assert_array_equal(evaluate(spline, t, nu), spline(t, nu))


def test_the_timings_quintics_are_evaluated_as_scipy_does():
    rng = np.random.default_rng(1)
    for _ in range(50):
        n = int(rng.integers(2, 9))
        times = np.concatenate(([0.0], np.cumsum(rng.uniform(0.05, 1.5, n - 1))))
        start = MotionState(rng.normal(size=16), rng.normal(size=16), rng.normal(size=16))
        spline = fit_quintic(times, rng.normal(size=(n, 16)), start)
        grid = np.linspace(0.0, times[-1], 997)
        for nu in range(3):
            np.testing.assert_array_equal(evaluate(spline, grid, nu), spline(grid, nu))


def test_the_quintics_coefficients_are_scipys_from_derivatives_bit_for_bit():
    from snake_head_planner.motion.spline_kernel import quintic_hermite

    rng = np.random.default_rng(21)
    for _ in range(1000):
        n = int(rng.integers(2, 70))
        x = np.concatenate(([0.0], np.cumsum(rng.uniform(0.01, 3.0, n - 1)))) + rng.uniform(0.0, 5.0)
        y, dy, ddy = (rng.normal(size=(n, 16)) * 10.0 ** rng.integers(-3, 2) for _ in range(3))
        want = BPoly.from_derivatives(x, np.stack((y, dy, ddy), axis=1))
        np.testing.assert_array_equal(quintic_hermite(x, y, dy, ddy, 2.0), want.c)
    start = MotionState(y[0], dy[0], ddy[0])
    got = fit_quintic(x, y, start)
    assert got.extrapolate is True and np.array_equal(got.x, x)


def test_what_the_kernel_does_not_take_goes_to_scipy():
    spline = BPoly(np.random.default_rng(0).normal(size=(3, 2, 4)), [0.0, 1.0, 2.0])
    grid = np.array([[0.1, 0.5], [1.5, 2.5]])  # 2-D times
    np.testing.assert_array_equal(evaluate(spline, grid), spline(grid))
    with pytest.raises(ValueError):  # beyond its degree: SciPy's own error
        evaluate(spline, grid[0], 4)
    closed = BPoly(spline.c, spline.x, extrapolate=False)
    np.testing.assert_array_equal(evaluate(closed, np.array([-1.0, 0.5, 3.0])), closed(np.array([-1.0, 0.5, 3.0])))
