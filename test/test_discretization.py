"""Curvature–torsion discretization (Eqs. 8–10), E_nm (Eq. 17), local energy (Eq. 23)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from paper import REFERENCE  # noqa: E402 - test/data/paper_reference.yaml
from snake_head_planner.curves import bezier, frenet as geometry
from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.discretization import (
    BackboneSamples,
    discretization_error,
    discretize_curvature_torsion,
    rest_joint_positions,
    sample_backbone,
)
from snake_head_planner.model.kinematics import chain_points, link_frames
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot


def test_rest_configuration_reproduces_the_papers_base_points(robot):
    """Tail point and joints 1..8 within 1 cm of Sec. 4.2's base points (residual ≈ 5 mm:
    the paper's yaw angles are ≈ 47.85 deg, an exact π arc over 0.646 m gives 48.2 deg)."""
    points = chain_points(robot, rest_joint_positions(robot))[: robot.n_base_links + 1]
    ref = np.array(REFERENCE["base_link_end_points"], dtype=float)
    residual = np.linalg.norm(points - ref, axis=1)
    assert residual.max() < 0.01, residual
    assert residual.max() > 0.004  # the documented 48.2 vs 47.85 deg difference, not zero by accident
    yaw = np.degrees(rest_joint_positions(robot)[1:7:2])
    np.testing.assert_allclose(yaw, math.degrees(math.pi / 0.646 * 0.173), atol=1e-9)


def test_base_curvature_goes_to_yaw_joints_only(robot, backbone):
    q = discretize_curvature_torsion(robot, backbone).q
    np.testing.assert_allclose(q[0:7:2], 0.0, atol=1e-9)  # pitch joints 1, 3, 5, 7
    np.testing.assert_allclose(q[1:6:2], math.pi / robot.base_length * 2 * 0.0865, atol=1e-9)


def _dense_frenet_phase(ctrl, n=40001):
    """Eq. (9) done the paper's way on a dense grid: φ(s) = ∫ τ ds with τ from Eq. (22)."""
    t = np.linspace(0.0, 1.0, n)
    d1, d2, d3 = bezier.derivatives(ctrl, t, 3)[1:]
    cross = np.cross(d1, d2)
    tau = np.einsum("ij,ij->i", cross, d3) / np.einsum("ij,ij->i", cross, cross)
    kappa = np.linalg.norm(cross, axis=1) / np.linalg.norm(d1, axis=1) ** 3
    speed = np.linalg.norm(d1, axis=1)
    ds = 0.5 * (speed[1:] + speed[:-1]) * np.diff(t)
    s = np.concatenate(([0.0], np.cumsum(ds)))
    phi = np.concatenate(([0.0], np.cumsum(0.5 * (tau[1:] + tau[:-1]) * ds)))
    return s, phi, kappa


def test_joint_angles_match_eq_8_to_10_with_frenet_phase(robot, backbone):
    """Where κ > 0 throughout, the Bishop-frame projection equals κ cos φ / κ sin φ of Eqs. 8–9."""
    disc = discretize_curvature_torsion(robot, backbone)
    s, phi, kappa = _dense_frenet_phase(backbone.control_points)
    assert kappa.min() > 0.5  # the fixture has no inflection
    s_world = s + robot.base_length
    kappa_y = kappa * np.cos(phi)
    kappa_p = kappa * np.sin(phi)
    s_joint = robot.joint_arclengths

    def integral(values, a, b):
        inside = (s_world >= a) & (s_world <= b)
        return np.trapezoid(values[inside], s_world[inside])

    arc_k = 1.0 / base_arc(robot).radius
    for j in range(robot.n_base_links, 16):  # joints 9..16 (0-based 8..15) lie on the Bézier
        a, b = s_joint[j], s_joint[j + 2]
        comp = kappa_p if robot.joint_types[j] == "pitch" else kappa_y
        expected = integral(comp, max(a, robot.base_length), b)
        if robot.joint_types[j] == "yaw" and a < robot.base_length:
            expected += arc_k * (robot.base_length - a)
        assert disc.q[j] == pytest.approx(expected, abs=2e-3), f"joint_{j + 1}"


def test_bishop_frame_of_a_planar_s_curve_keeps_its_normal():
    """Through an inflection the Frenet binormal flips; the frame used for Eq. (9) must not."""
    ctrl = np.array([[0, 0, 0], [0.1, 0, 0.1], [0.2, 0, -0.1], [0.3, 0, 0.0]], dtype=float)
    t = np.linspace(0, 1, 200)
    d0, d1, d2 = bezier.derivatives(ctrl, t, 2)[:3]
    tangents = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    normal = np.array([0.0, 1.0, 0.0])
    r = geometry.rotation_minimizing_frames(d0, tangents, normal)
    np.testing.assert_allclose(r, np.broadcast_to(normal, r.shape), atol=1e-9)
    b = geometry.frenet_frame(d1, d2)[2]
    assert b[5] @ b[-5] < -0.99  # the binormal really flips


def test_bishop_frame_stays_orthonormal(robot, backbone):
    samples = sample_backbone(robot, backbone)
    np.testing.assert_allclose(np.linalg.norm(samples.yaw_axes, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("lnk,lnk->ln", samples.yaw_axes, samples.tangents), 0.0, atol=1e-9)


def _straight_samples(robot, nodes=8):
    x, w = bezier.gauss_legendre(nodes)
    sj = robot.joint_arclengths
    lengths = np.diff(sj)
    s = sj[:-1, None] + lengths[:, None] * x
    heading = robot.tail_rotation[:, 0]
    points = robot.tail_position + s[..., None] * heading
    zeros = np.zeros_like(points)
    return BackboneSamples(s, lengths[:, None] * w, points, zeros, zeros, s * 0, s * 0, zeros, np.zeros(1))


def test_error_of_a_straight_line_is_zero(robot):
    samples = _straight_samples(robot)
    assert discretization_error(robot, samples, link_frames(robot, np.zeros(16))) == pytest.approx(0.0, abs=1e-15)
    # and a bent chain against the same line is not
    q = np.zeros(16)
    q[10] = 0.2
    err = discretization_error(robot, samples, link_frames(robot, q))
    assert err > 1e-3


def test_error_definition_eq_17(robot, backbone):
    """E_nm by brute force: dense arc-length samples of curve and chain, trapezoid rule."""
    disc = discretize_curvature_torsion(robot, backbone)
    arc = backbone.arc
    s = np.linspace(0.0, robot.total_length, 20001)
    curve = np.empty((s.size, 3))
    base = s <= robot.base_length
    curve[base] = arc.point_at_arclength(s[base])
    t = bezier.parameters_at_arclength(backbone.control_points,
                                       np.minimum(s[~base] - robot.base_length, backbone.upper.length))
    curve[~base] = bezier.evaluate(backbone.control_points, t)
    pts = chain_points(robot, disc.q)
    link = np.clip(np.searchsorted(robot.joint_arclengths, s, side="right") - 1, 0, 16)
    axis = (pts[link + 1] - pts[link]) / robot.link_lengths[link][:, None]
    chain = pts[link] + (s - robot.joint_arclengths[link])[:, None] * axis
    brute = np.trapezoid(np.linalg.norm(curve - chain, axis=1), s) / robot.total_length**2
    assert disc.error == pytest.approx(brute, rel=1e-4)


def test_constant_curvature_arc_is_discretized_closely(robot):
    """The base arc (constant κ) against its discretized links. Only every other joint bends
    in the plane, so two collinear links span each bend: the gap is about the sagitta of a
    two-link chord, r (1 − cos(κ l)), ≈ 1.8 cm here."""
    arc = base_arc(robot)
    pts = chain_points(robot, rest_joint_positions(robot))
    s = np.linspace(0, robot.base_length, 4001)
    link = np.clip(np.searchsorted(robot.joint_arclengths, s, side="right") - 1, 0, robot.n_base_links - 1)
    axis = (pts[link + 1] - pts[link]) / robot.link_lengths[link][:, None]
    chain = pts[link] + (s - robot.joint_arclengths[link])[:, None] * axis
    gap = np.linalg.norm(arc.point_at_arclength(s) - chain, axis=1)
    sagitta = arc.radius * (1 - math.cos(0.0865 / arc.radius))
    assert gap.max() < sagitta + 0.003
    mean_gap = np.trapezoid(gap, s) / robot.base_length
    assert mean_gap < 2 / 3 * sagitta + 0.002  # a parabola-shaped gap averages 2/3 of its peak


def test_local_energy_of_the_base_is_length_over_r_squared(robot, backbone):
    disc = discretize_curvature_torsion(robot, backbone)
    r = base_arc(robot).radius
    np.testing.assert_allclose(disc.local_energy[:8], robot.link_lengths[:8] / r**2, rtol=1e-12)
    assert disc.local_energy.shape == (17,)
    assert np.all(disc.local_energy[8:] > 0)
    # the paper's lower bound of E_t (Sec. 3.2) is the base's largest local energy, 2.01563;
    # ours is 1.5 % higher, the square of the 48.2 vs ≈ 47.85 deg base-angle difference
    gap = disc.local_energy[:8].max() / 2.01563 - 1.0
    assert gap == pytest.approx((48.2 / 47.85) ** 2 - 1.0, abs=0.002)


def test_torsion_is_zero_not_nan_where_the_curve_is_straight():
    ctrl = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0], [0.4, 0, 0]], dtype=float)
    d = bezier.derivatives(ctrl, np.linspace(0, 1, 11), 3)
    tau = geometry.torsion(d[1], d[2], d[3])
    assert np.all(tau == 0.0)
    assert np.all(geometry.curvature(d[1], d[2]) == 0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.15, 0.65), st.floats(0, 2 * math.pi), st.floats(0.1, 1.4), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-1, 1))
def test_random_goals_give_finite_consistent_discretizations(rho, az, el, tx, ty, tz):
    robot = load_robot()
    arc = base_arc(robot)
    goal = arc.end + rho * np.array([math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)])
    tangent = np.array([tx, ty, tz])
    assume(np.linalg.norm(tangent) > 0.1)
    try:
        bb = build_backbone(robot, goal, tangent)
    except Refusal:
        assume(False)
    disc = discretize_curvature_torsion(robot, bb)
    assert np.all(np.isfinite(disc.q)) and np.all(np.isfinite(disc.local_energy))
    assert 0.0 <= disc.error < 0.5
    pts = chain_points(robot, disc.q)
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), robot.link_lengths, atol=1e-12)
    np.testing.assert_allclose(pts[: robot.n_base_links + 1],
                               chain_points(robot, rest_joint_positions(robot))[:9], atol=1e-12)


@pytest.mark.skipif(__import__("snake_head_planner.model.primitives", fromlist=["frame_kernel"]).frame_kernel() is None,
                    reason="numba cannot build the Bishop frame kernel here")
def test_the_compiled_bishop_frame_matches_both_numpy_twins():
    """1,000 seeded random curves of degree 3-6 sampled at 81 parameters: the compiled double
    reflection equals the single-curve twin (3 x 3 maps) and the batched one (reflections) to
    rounding, and stays a unit vector normal to the tangent."""
    from snake_head_planner.model import primitives

    rng = np.random.default_rng(51)
    t = np.linspace(0.0, 1.0, 81)
    for degree in range(3, 7):
        ctrl = rng.normal(size=(250, degree + 1, 3))
        d0 = np.stack([bezier.evaluate(c, t) for c in ctrl])
        d1 = np.stack([bezier.evaluate(bezier.hodograph(c), t) for c in ctrl])
        tan = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
        r0 = np.cross(tan[:, 0], rng.normal(size=(250, 3)))
        r0 /= np.linalg.norm(r0, axis=-1, keepdims=True)
        got = geometry.rotation_minimizing_frames(d0, tan, r0)
        np.testing.assert_allclose(got, primitives.rotation_minimizing_frames(d0, tan, r0, compiled=False),
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(got, geometry.rotation_minimizing_frames(d0, tan, r0, compiled=False),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[7], geometry.rotation_minimizing_frames(d0[7], tan[7], r0[7]), rtol=0, atol=0)
        np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.einsum("nmk,nmk->nm", got, tan), 0.0, atol=1e-12)


@pytest.mark.skipif(__import__("snake_head_planner.discretize.discretization", fromlist=["_sample_kernel"])
                    ._sample_kernel() is None, reason="numba cannot build the samples' kernel here")
def test_the_compiled_samples_match_the_numpy_twin(robot):
    """1,000 seeded reachable goals (as bench/plan_latency.py draws them): the upper curve's
    points, tangents, curvature vectors, κ, τ, yaw axes and knots of the compiled pass equal the
    numpy code's to rounding (measured <= 1.5e-13 of each field's scale, near-cusp curves included)."""
    arc = base_arc(robot)
    rng = np.random.default_rng(61)
    fields = ("points", "tangents", "curvature_vectors", "kappa", "tau", "yaw_axes", "knot_parameters")
    done = 0
    while done < 1000:
        rho, az, el = rng.uniform(0.15, 0.65), rng.uniform(0, 2 * np.pi), rng.uniform(0.05, np.pi / 2)
        goal = arc.end + rho * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
        try:
            bb = build_backbone(robot, goal, rng.normal(size=3))
        except Refusal:
            continue
        got, want = sample_backbone(robot, bb), sample_backbone(robot, bb, compiled=False)
        for name in fields:
            a, b = getattr(got, name), getattr(want, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, float(np.abs(b).max())), err_msg=name)
        done += 1
