"""The modified discretization (Sec. 2.3.2, Eq. 24) against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.discretization import discretize_curvature_torsion, sample_backbone
from snake_head_planner.discretize.modified import (
    ModifiedOptions,
    discretize_modified,
    first_link_over_threshold,
    knot_matched_error,
)
from snake_head_planner.model.kinematics import chain_points, chain_points_from_frames
from snake_head_planner.model.reasons import Refusal


def random_backbones(robot, n, seed):
    rng = np.random.default_rng(seed)
    p0 = base_arc(robot).end
    out = []
    while len(out) < n:
        rho, az, el = rng.uniform(0.15, 0.65), rng.uniform(0, 2 * math.pi), rng.uniform(0.05, math.pi / 2)
        goal = p0 + rho * np.array([math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)])
        try:
            out.append(build_backbone(robot, goal, rng.normal(size=3)))
        except Refusal:
            continue
    return out


@pytest.fixture(scope="module")
def fits(robot):
    result = []
    for bb in random_backbones(robot, 40, seed=3):
        samples = sample_backbone(robot, bb)
        ct = discretize_curvature_torsion(robot, bb, samples)
        mod, info = discretize_modified(robot, bb, samples)
        result.append((bb, samples, ct, mod, info))
    return result


@pytest.fixture(scope="module")
def head_fits(robot, fits):
    """The same goals with the head pose as a constraint."""
    return [(bb, samples, ct, *discretize_modified(robot, bb, samples, HEAD)) for bb, samples, ct, _, _ in fits]


def test_first_link_over_threshold():
    energy = np.array([1.0, 2.0, 2.3, 5.0])
    assert first_link_over_threshold(energy, 2.25) == 3
    assert first_link_over_threshold(energy, 10.0) is None


# tolerances no fit misses: the head constraint never refits
LOOSE_HEAD = dict(head_constraint=True, head_tolerance=1.0, head_angle_tolerance=math.pi)
HEAD = ModifiedOptions(head_constraint=True)


def test_never_worse_than_curvature_torsion_within_limits(robot, fits):
    """Where the curvature–torsion angles respect the joint limits, the modified fit's E_nm
    (s(t_m) convention) is never larger (the bounded fit cannot use angles beyond 99°) — with
    the head free to miss its tolerance; the constraint may cost E_nm (the CT head misses)."""
    compared = 0
    for bb, samples, ct, mod, info in fits:
        if np.any(robot.limit_violation(ct.q) > 0):
            continue
        compared += 1
        _, loose = discretize_modified(robot, bb, samples, ModifiedOptions(**LOOSE_HEAD))
        assert loose.error_stm <= ct.error + 1e-12
        assert loose.head_refits == 0
    assert compared >= 20


def _head_pose_errors(robot, bb, frames):
    tip = chain_points_from_frames(robot, frames)[-1]
    return float(np.linalg.norm(tip - bb.goal)), math.acos(np.clip(frames[-1, :3, 0] @ bb.tangent, -1.0, 1.0))


def test_head_constraint_met_within_tolerance(robot, head_fits):
    """Every fit that reports the head met is within 1 mm and 2 degrees, measured on its chain;
    the reported errors are the chain's; most goals are met."""
    options = HEAD
    met = 0
    for bb, samples, ct, mod, info in head_fits:
        tip, angle = _head_pose_errors(robot, bb, mod.frames)
        assert info.head_error == pytest.approx(tip, abs=1e-12)
        assert info.head_angle_error == pytest.approx(angle, abs=1e-9)
        assert info.head_met == (tip <= options.head_tolerance and angle <= options.head_angle_tolerance)
        met += info.head_met
    assert met >= 0.8 * len(head_fits)


def test_head_errors_are_reported_without_the_constraint(robot, fits):
    for bb, samples, ct, mod, info in fits:
        tip, angle = _head_pose_errors(robot, bb, mod.frames)
        assert info.head_error == pytest.approx(tip, abs=1e-12) and info.head_refits == 0
        assert info.head_met == (tip <= 1e-3 and angle <= math.radians(2.0))


def test_head_constraint_tightens_with_the_tolerance(robot, head_fits):
    bb, samples, _, _, _ = next(f for f in head_fits if f[4].head_met)
    _, tight = discretize_modified(robot, bb, samples, ModifiedOptions(head_constraint=True, head_tolerance=1e-4,
                                                                       head_angle_tolerance=math.radians(0.2)))
    if tight.head_met:
        assert tight.head_error <= 1e-4 and tight.head_angle_error <= math.radians(0.2)


def test_head_refused_when_the_chain_cannot_reach(robot, backbone):
    """With joints limited to +-10 deg the nearly straight upper part cannot put its head on a
    goal the backbone curls to: not met, and the misses are the chain's own."""
    import dataclasses

    stiff = dataclasses.replace(robot, lower_limits=np.full(robot.n_joints, -math.radians(10)),
                                upper_limits=np.full(robot.n_joints, math.radians(10)))
    samples = sample_backbone(stiff, backbone)
    mod, info = discretize_modified(stiff, backbone, samples, HEAD, gate=False)
    tip, angle = _head_pose_errors(stiff, backbone, mod.frames)
    assert not info.head_met
    assert info.head_error == pytest.approx(tip, abs=1e-12) and tip > 0.05
    assert info.head_angle_error == pytest.approx(angle, abs=1e-9)
    assert info.head_refits >= 1
    assert np.all(np.abs(mod.q[robot.n_base_links - 1 :]) <= math.radians(10) + 1e-9)


def test_optimised_angles_respect_limits_and_base_is_untouched(robot, fits):
    for bb, samples, ct, mod, info in fits:
        assert mod.method == "modified" and info.first_link >= robot.n_base_links + 1
        assert np.all(mod.q <= robot.upper_limits + 1e-12) and np.all(mod.q >= robot.lower_limits - 1e-12)
        # joints before the first optimised link's joint keep the curvature–torsion angles
        keep = info.first_link - 2
        np.testing.assert_array_equal(mod.q[:keep], ct.q[:keep])


def test_knots_increase_and_end_points_lie_on_the_curve(robot, fits):
    for bb, samples, ct, mod, info in fits:
        knots = info.knots
        assert knots.shape == (robot.n_links - info.first_link + 1,)
        assert np.all(np.diff(knots) >= 0) and knots[-1] <= 1.0 and knots[0] > 0
        assert robot.base_length < info.s_tm <= robot.total_length + 1e-6  # cumulative GL table accuracy
    # the fitted end points are closer to their knot points than the curvature–torsion joints
    # are to the curve at their own arc lengths
    gaps, ct_gaps = [], []
    for bb, samples, ct, mod, info in fits:
        pts = chain_points_from_frames(robot, mod.frames)[info.first_link:]
        gaps.append(np.median(np.linalg.norm(pts - bezier.evaluate(bb.control_points, info.knots), axis=1)))
        ct_pts = chain_points_from_frames(robot, ct.frames)[info.first_link:]
        ct_knots = samples.knot_parameters[info.first_link - robot.n_base_links:]
        ct_gaps.append(np.median(np.linalg.norm(ct_pts - bezier.evaluate(bb.control_points, ct_knots), axis=1)))
    assert np.median(gaps) < 0.5 * np.median(ct_gaps)


def test_knot_matched_error_with_chain_knots_is_eq_17(robot, backbone):
    """With knots at the chain's own arc lengths the s(t_m) error is Eq. (17) itself."""
    ct = discretize_curvature_torsion(robot, backbone)
    assert knot_matched_error(robot, backbone, ct.frames, robot.joint_arclengths) == pytest.approx(ct.error, rel=1e-9)


def test_error_reduction_and_head_accuracy(robot, fits):
    """Summary figures on 40 seeded goals (bench/discretization.py runs 1,000)."""
    ratio = np.array([ct.error / info.error_stm for _, _, ct, _, info in fits])
    tips = np.array([np.linalg.norm(chain_points_from_frames(robot, mod.frames)[-1] - bb.goal)
                     for bb, _, _, mod, _ in fits])
    ct_tips = np.array([np.linalg.norm(chain_points_from_frames(robot, ct.frames)[-1] - bb.goal)
                        for bb, _, ct, _, _ in fits])
    assert np.median(ratio) > 2.0
    assert np.median(tips) < 0.002 and np.percentile(tips, 90) < 0.01 and np.median(ct_tips) > 0.03


def test_head_tangent_term_turns_the_head_towards_r_a(robot, fits):
    bb, samples, ct, mod, info = fits[0]
    angles = []
    for weight in (0.0, 1.0, 5.0):
        m, _ = discretize_modified(robot, bb, samples, ModifiedOptions(head_tangent_weight=weight, **LOOSE_HEAD))
        angles.append(math.acos(np.clip(m.frames[-1, :3, 0] @ bb.tangent, -1, 1)))
    assert angles[2] <= angles[1] + 1e-9 and angles[1] <= angles[0] + 1e-9
    assert angles[2] < angles[0]


def test_warm_start_keeps_neighbouring_goals_on_one_branch(robot):
    """Consecutive goals 5 mm apart, each warm-started from the last, move every joint a little."""
    goal = np.array([-0.2, 0.05, 0.4])
    previous = None
    for step in range(8):
        bb = build_backbone(robot, goal + [0.005 * step, 0, 0], [1, 0, 0])
        samples = sample_backbone(robot, bb)
        mod, _ = discretize_modified(robot, bb, samples, initial_q=previous)
        if previous is not None:
            assert np.max(np.abs(mod.q - previous)) < math.radians(10)
        previous = mod.q


@pytest.mark.parametrize("window", [1, 2, 4, 9])
def test_any_window_size(robot, backbone, window):
    samples = sample_backbone(robot, backbone)
    mod, info = discretize_modified(robot, backbone, samples, ModifiedOptions(window=window))
    assert np.all(np.isfinite(mod.q))
    assert np.linalg.norm(chain_points(robot, mod.q)[-1] - backbone.goal) < 0.02


@pytest.mark.parametrize("kwargs", [{"energy_threshold": 0}, {"energy_threshold": math.nan}, {"window": 0},
                                    {"window": 1.5}, {"head_tangent_weight": -1}, {"head_tolerance": 0},
                                    {"head_angle_tolerance": -1.0}, {"head_tolerance": math.inf}])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        ModifiedOptions(**kwargs)


def test_high_threshold_keeps_curvature_torsion(robot, backbone):
    samples = sample_backbone(robot, backbone)
    ct = discretize_curvature_torsion(robot, backbone, samples)
    mod, info = discretize_modified(robot, backbone, samples, ModifiedOptions(energy_threshold=1e12, **LOOSE_HEAD))
    assert mod.method == "curvature_torsion" and info.first_link is None
    np.testing.assert_array_equal(mod.q, ct.q)


def test_below_threshold_the_head_constraint_still_optimises(robot, backbone):
    """Curvature–torsion angles that miss the head pose are not kept below E_t."""
    samples = sample_backbone(robot, backbone)
    ct = discretize_curvature_torsion(robot, backbone, samples)
    assert _head_pose_errors(robot, backbone, ct.frames)[0] > 1e-3
    mod, info = discretize_modified(robot, backbone, samples,
                                    ModifiedOptions(energy_threshold=1e12, head_constraint=True))
    assert mod.method == "modified" and info.head_met
