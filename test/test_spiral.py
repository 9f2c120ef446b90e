"""The predefined spiral baseline (Sec. 3.1.1, Eqs. 43–46): continuity, lengths, kinks, the
discretized chain on it and the head trajectory's hull."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from snake_head_planner.model.kinematics import chain_points_from_frames
from snake_head_planner.studies import spiral as sp


@pytest.fixture(scope="module")
def printed():
    return sp.SpiralParams()


def test_pieces_join_continuously(printed):
    for t0 in (printed.t1, printed.t2):
        pts = sp.curve_derivatives(printed, np.array([t0 - 1e-10, t0, t0 + 1e-10]))[0]
        assert np.abs(pts[0] - pts[2]).max() < 1e-9  # C0 at the joins (metres)
    # the line (Eq. 43) ends where the planar spiral (Eq. 44) starts, running along -y
    line = sp.curve_derivatives(printed, np.array([0.0, printed.t1 / 2]))
    np.testing.assert_allclose(line[1], [[0.0, -1e-3, 0.0]] * 2)


def test_lengths_match_an_independent_quadrature_and_the_base(robot, printed):
    table = sp.arc_table(printed)
    assert np.all(np.diff(table.s) > 0)
    assert table.s_planar[0] == pytest.approx(printed.t1 * 1e-3)  # the line is t̂1 mm long

    def speed(t, spatial):
        u, th = printed.t3 - t, t + printed.phi0
        dx = printed.a * printed.b * (u * math.cos(th) - math.sin(th))
        dy = printed.a * (-math.cos(th) - u * math.sin(th))
        return 1e-3 * math.sqrt(dx * dx + dy * dy + (printed.c**2 if spatial else 0.0))

    planar = quad(speed, printed.t1, printed.t2, args=(False,), epsabs=1e-13)[0]
    spatial = quad(speed, printed.t2, printed.t3, args=(True,), epsabs=1e-13, limit=200)[0]
    assert table.s_planar[1] - table.s_planar[0] == pytest.approx(planar, abs=1e-9)
    assert table.s[-1] - table.s_planar[1] == pytest.approx(spatial, abs=1e-9)
    # the paper's assumption: the planar spiral is as long as the base, Σ l1..l8
    assert planar == pytest.approx(robot.base_length, rel=1e-3)


def test_kink_angles_match_closed_form(printed):
    k = sp.kinks(printed)
    u = printed.t3 - printed.t2  # planar speed a sqrt(1 + u²) for b = 1; z rises at c
    assert k["planar_to_spatial"] == pytest.approx(math.degrees(math.atan(printed.c / (printed.a * math.hypot(1, u)))),
                                                  abs=1e-5)
    assert 0 < k["line_to_planar"] < 10


def test_chain_on_the_straight_line_is_straight(robot, printed):
    table = sp.arc_table(printed)
    frames, enm = sp.discretize_window(robot, printed, table, 0.05)  # tail to head on the line
    np.testing.assert_allclose(frames[:, :3, 0], np.tile([0.0, -1.0, 0.0], (17, 1)), atol=1e-12)
    assert enm == pytest.approx(0.0, abs=1e-12)
    tip = chain_points_from_frames(robot, frames)[-1]
    start = sp.curve_derivatives(printed, table.t_at(np.array([0.05])))[0][0]
    np.testing.assert_allclose(tip, start + [0.0, -robot.total_length, 0.0], atol=1e-9)


def test_head_trajectory_rises_continuously_and_its_hull(robot, printed):
    traj = sp.head_trajectory(robot, printed, n_states=120)
    heads = traj["heads"]
    assert heads[0, 2] == pytest.approx(0.0, abs=1e-6)  # state 1: lying on the ground
    assert heads[-1, 2] > 0.2  # state 2: raised on the spatial spiral
    # on the curve the head moves by a chord no longer than the arc step between states
    step = (traj["table"].s_planar[0] + robot.total_length - traj["table"].s_planar[1]) / 119
    assert np.linalg.norm(np.diff(traj["on_curve"], axis=0), axis=1).max() <= step * (1 + 1e-6)
    # the discretized chain's head stays near the curve's (the kinks make it step when they
    # cross a joint: each turns the link it falls in)
    assert np.linalg.norm(heads - traj["on_curve"], axis=1).max() < 0.05
    # on the curve, the head stays on the spatial spiral: z = c (t - t̂2)
    t = traj["table"].t_at(np.linspace(traj["table"].s_planar[1], traj["table"].s_planar[0] + robot.total_length, 120))
    np.testing.assert_allclose(traj["on_curve"][:, 2], 1e-3 * printed.c * (t - printed.t2), atol=1e-9)
    assert traj["enm"].max() < 0.05


def test_spiral_command(tmp_path, capsys):
    from snake_head_sim.cli.main import main

    assert main(["workspace", "--method", "spiral", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["readings"]) == {"printed", "eq46_t1_printed", "eq46_t1_robot"}
    assert doc["hull_volume"] == doc["readings"]["printed"]["hull_volume"] > 0
    # b = 1: t̂1 only turns the spiral, so both Eq. (46) readings trace the same head path on the curve
    r = doc["readings"]
    assert r["eq46_t1_printed"]["hull_volume_on_curve"] == pytest.approx(r["eq46_t1_robot"]["hull_volume_on_curve"],
                                                                           rel=1e-6)
    assert (tmp_path / "fig16b_spiral_hull.png").stat().st_size > 10_000
