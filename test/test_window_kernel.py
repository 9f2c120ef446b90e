"""The compiled window fit (window_kernel) against its twins: the numpy residual/Jacobian of
modified._WindowResidual and SciPy's least_squares (trf) on the same problems."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import least_squares

from snake_head_planner.curves import bezier
from snake_head_planner.discretize import modified, window_kernel
from snake_head_planner.discretize.discretization import sample_backbone
from snake_head_planner.discretize.head_search import fit_functions
from snake_head_planner.model import compiled
from snake_head_planner.model.kinematics import link_frames
from test_modified import random_backbones

pytestmark = pytest.mark.skipif(not compiled.available("window fit", modified._warm_window_kernel),
                                reason="numba cannot build the window fit here (the SciPy twin runs)")


def _problems(robot, n_goals, seed):
    """Every window fit the modified method runs (SciPy path) for seeded goals: (problem, x0,
    lower, upper)."""
    seen = []
    original = modified._window_fit

    def spy(robot_, ctrl, q, links, t_start, knots0, goal, tangent, options):
        problem = modified._WindowResidual(robot_, ctrl, q.copy(), links, t_start, goal, tangent, options)
        joints, n = problem.joints, problem.n
        lower = np.concatenate((robot_.lower_limits[joints], np.zeros(n)))
        upper = np.concatenate((robot_.upper_limits[joints], np.ones(n)))
        dt0 = np.diff(np.concatenate(([t_start], knots0)))
        x0 = np.clip(np.concatenate((q[joints], np.maximum(dt0, 0.0))), lower, upper)
        seen.append((problem, x0, lower, upper))
        return original(robot_, ctrl, q, links, t_start, knots0, goal, tangent, options)

    modified._window_fit = spy
    try:
        for bb in random_backbones(robot, n_goals, seed):
            modified.discretize_modified(robot, bb, sample_backbone(robot, bb),
                                         modified.ModifiedOptions(solver="scipy"), gate=False)
    finally:
        modified._window_fit = original
    return seen


@pytest.fixture(scope="module")
def problems(robot):
    return _problems(robot, 25, seed=11)


def _kernel_residual(robot, problem, x):
    n = problem.n
    r = np.empty(3 * n + 1 + (6 if problem.last else 0))
    jac = np.empty((r.size, 2 * n))
    frames = link_frames(robot, problem.q)
    goal = problem.goal if problem.last else np.zeros(3)
    tangent = problem.tangent if problem.last else np.zeros(3)
    window_kernel.window_residual(problem.ctrl, bezier.binomial_coefficients(problem.ctrl.shape[0] - 1),
                                  problem.d1_ctrl, bezier.binomial_coefficients(problem.d1_ctrl.shape[0] - 1),
                                  robot.joint_axes,
                                  robot.link_lengths, frames, problem.q.copy(), problem.joints, problem.joints + 2,
                                  problem.t_start, x, goal, tangent, problem.last, float(problem.w_pos),
                                  float(problem.w_tan), modified._KNOT_PAST_END_WEIGHT, r, jac, True)
    return r, jac


def test_residual_and_jacobian_match_the_numpy_twin(robot, problems):
    """>= 1,000 seeded points (x around each fit's start, knots past t = 1 included): the
    compiled residual and Jacobian equal _WindowResidual's to rounding."""
    rng = np.random.default_rng(5)
    cases = 0
    for problem, x0, _, _ in problems:
        n = problem.n
        for _ in range(12):
            x = x0 + np.concatenate((rng.normal(0.0, 0.3, n), rng.uniform(-0.02, 0.15, n)))
            r_ref, j_ref = problem(x)
            r, jac = _kernel_residual(robot, problem, x)
            np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-13)
            np.testing.assert_allclose(jac, j_ref, rtol=0, atol=1e-12)
            cases += 1
    assert cases >= 1000


def test_jacobian_is_the_derivative_of_the_residual(robot, problems):
    """Central differences of the compiled residual (independent of either Jacobian)."""
    rng = np.random.default_rng(6)
    for problem, x0, _, _ in problems[::7]:
        x = x0 + np.concatenate((rng.normal(0.0, 0.2, problem.n), rng.uniform(0.0, 0.05, problem.n)))
        _, jac = _kernel_residual(robot, problem, x)
        h = 1e-6
        for k in range(x.size):
            step = np.zeros(x.size)
            step[k] = h
            up, down = _kernel_residual(robot, problem, x + step)[0], _kernel_residual(robot, problem, x - step)[0]
            num = (up - down) / (2 * h)
            np.testing.assert_allclose(jac[:, k], num, atol=1e-6)


def _scipy(problem, x0, lower, upper):
    fun, jac = fit_functions(problem)
    return least_squares(fun, x0, jac=jac, bounds=(lower, upper), method="trf", ftol=modified._FTOL,
                         xtol=modified._XTOL, max_nfev=modified._MAX_NFEV)


def test_fit_follows_scipy(robot, problems):
    """The same trust-region iteration: most fits take SciPy's number of evaluations and stop
    for its reason at its optimum (x within 1e-9); the rest end elsewhere in the flat valley
    SciPy stops in (where a start moved by 1e-15..1e-13, relative, moves SciPy's answer too),
    never at a cost worse than SciPy's runs by more than its stopping tolerance."""
    same = 0
    for problem, x0, lower, upper in problems:
        ref = _scipy(problem, x0, lower, upper)
        x, status, nfev = modified._compiled_fit(problem, x0, lower, upper)
        assert np.all(x >= lower) and np.all(x <= upper)
        dx = np.abs(x - ref.x).max()
        if dx <= 1e-9:
            same += nfev == ref.nfev and status == ref.status
            continue
        # SciPy's own stops from starts a hair away (1e-15 .. 1e-13 relative): one valley, many stops
        nudged = [_scipy(problem, np.clip(x0 * (1 + e), lower, upper), lower, upper)
                  for e in (1e-15, -1e-15, 1e-14, -1e-14, 1e-13, -1e-13)]
        spread = max(np.abs(v.x - ref.x).max() for v in nudged)
        cost = 0.5 * np.sum(problem(x)[0] ** 2)
        worst = max(ref.cost, *(v.cost for v in nudged))
        # a flat valley: another point of it (often a nudged SciPy's answer), at a cost no SciPy
        # run of the seven exceeds by more than its ftol
        assert dx <= 1e-2 and cost <= worst * (1 + 1e-6), (dx, spread, cost, worst)
    assert same >= 0.9 * len(problems)


def test_discretization_same_optimum_as_scipy(robot, monkeypatch):
    """Whole modified discretizations: E_nm (s(t_m)) within 1e-9 relative and the same joints on
    a limit for most goals. SciPy's stop (ftol 1e-8) leaves the flat valleys of the final refit
    undetermined to more than that: SciPy itself, started 1e-15 (relative) away, agrees with its
    own answer about as often; the compiled path must agree with SciPy at least as often (less
    two goals), and stay within 0.1 % of its E_nm where it does not."""
    backbones = random_backbones(robot, 30, seed=21)
    reference_ls = modified.least_squares

    def nudged(fun, x0, **kw):
        lower, upper = kw["bounds"]
        return reference_ls(fun, np.clip(x0 * (1 + 1e-15), lower, upper), **kw)

    def same(a, b):
        return abs(a.error_stm - b.error_stm) <= 1e-9 * b.error_stm and a.at_limit == b.at_limit

    close = own = 0
    for bb in backbones:
        samples = sample_backbone(robot, bb)
        _, ref = modified.discretize_modified(robot, bb, samples, modified.ModifiedOptions(solver="scipy"))
        _, got = modified.discretize_modified(robot, bb, samples, modified.ModifiedOptions(solver="compiled"))
        monkeypatch.setattr(modified, "least_squares", nudged)
        _, again = modified.discretize_modified(robot, bb, samples, modified.ModifiedOptions(solver="scipy"))
        monkeypatch.setattr(modified, "least_squares", reference_ls)
        close += same(got, ref)
        own += same(again, ref)
        assert abs(got.error_stm - ref.error_stm) <= 1e-3 * ref.error_stm, (got.error_stm, ref.error_stm)
    assert close >= min(own - 2, 0.9 * len(backbones)), (close, own)
    assert close >= 0.75 * len(backbones), close


def test_solver_option_is_checked():
    with pytest.raises(ValueError, match="unknown solver"):
        modified.ModifiedOptions(solver="fast")
    assert dataclasses.replace(modified.ModifiedOptions(), solver="scipy").solver == "scipy"
