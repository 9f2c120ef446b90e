"""The quasi-static friction check (snake_head_planner.judge.friction): its ground reactions against
hand computations, and its verdicts against the sim's measured slip.

The two sim motions are the same turn of joint 8 (0.42 -> 1.26 rad, link 9 dragged along the
ground) in two shapes of the raised upper part: the goal shape of the bench's first goal
(seed 0), which leans out beyond link 9 and loads it, and a shape folded back over the base.
"""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.judge.friction import friction_use, slip_travel, support
from snake_head_planner.model.kinematics import chain_points, link_centres, link_frames
from snake_head_planner.model.tolerances import SLIDE_TOL
from snake_head_planner.motion.replan import rest_state
from snake_head_planner.motion.trajectory import TrajectoryConfig
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config

G = 9.81  # m/s^2, the model's and the sim's gravity
_BASE = [0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0]  # joints 1-7: the base arc, rad
LEANING = _BASE + [0.4207, 1.1366, 0.2043, -0.0931, -0.6468, 0.1697, -0.8525, 0.0808, -0.2869]
FOLDED = _BASE + [0.4207, 1.1437, 0.4549, 1.3054, -0.1342, 1.347, 0.2918, 1.5883, 0.3885]
TURN_TO = 1.258  # rad, joint 8 at the end of the turn
TURN_S, SETTLE_S, AFTER_S = 4.0, 0.3, 0.5  # s


def _turn(shape: list[float], n: int = 201) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """times (n,), positions, velocities, accelerations (n, 16): joint 8 from the shape's angle
    to TURN_TO on a quintic (minimum-jerk) profile over TURN_S, the other joints held."""
    t = np.linspace(0.0, TURN_S, n)
    u = t / TURN_S
    s, ds, dds = 10 * u**3 - 15 * u**4 + 6 * u**5, (30 * u**2 - 60 * u**3 + 30 * u**4) / TURN_S, \
        (60 * u - 180 * u**2 + 120 * u**3) / TURN_S**2
    q0 = np.array(shape)
    q = np.tile(q0, (n, 1))
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    q[:, 7] = q0[7] + (TURN_TO - q0[7]) * s
    qd[:, 7], qdd[:, 7] = (TURN_TO - q0[7]) * ds, (TURN_TO - q0[7]) * dds
    return t, q, qd, qdd


def test_a_chain_lying_flat_rests_on_the_ground_link_by_link(robot):
    """Flat and uniform, every link carries its own weight, a quarter on each bottom corner."""
    q = np.zeros(robot.n_joints)
    s = support(robot, link_frames(robot, q))
    per_link = s.forces.reshape(robot.n_links, -1).sum(axis=1)
    assert np.allclose(per_link, robot.link_masses * G, rtol=1e-9)
    top = s.points[:, 2] > robot.ground_z + 0.01
    assert top.sum() == 4 * robot.n_links and np.all(s.forces[top] == 0.0)
    assert np.allclose(s.forces[~top], np.repeat(robot.link_masses * G / 4.0, 4), rtol=1e-9)


@pytest.mark.parametrize("shape", [LEANING, FOLDED, None], ids=["leaning", "folded", "rest"])
def test_the_reactions_carry_the_weight_under_the_centre_of_mass(robot, shape):
    q = rest_state(robot).q if shape is None else np.array(shape)
    frames = link_frames(robot, q)
    s = support(robot, frames)
    com = robot.link_masses @ link_centres(robot, frames) / robot.total_mass
    assert s.forces.sum() == pytest.approx(robot.total_mass * G, rel=1e-9)
    cop = (s.forces[:, None] * s.points[:, :2]).sum(axis=0) / s.forces.sum()
    assert np.allclose(cop, com[:2], atol=1e-9)
    assert np.all(s.forces >= 0.0)
    lifted = s.points[:, 2] - robot.ground_z > 1e-3
    assert np.all(s.forces[lifted] == 0.0)


def test_a_turn_of_joint_8_drags_link_9_as_coulomb_says(robot):
    """Joint 8 alone, the upper part in the air: only link 9's corners slide, each along its
    circle about joint 8, with mu times its load; the capacity is mu times the rest of the weight."""
    _, q, _, _ = _turn(LEANING, 21)
    use = friction_use(robot, q)
    frames = link_frames(robot, q)
    s = support(robot, frames)
    corners = slice(8 * 8, 9 * 8)  # link 9's
    n9 = s.forces[:, corners].sum(axis=1)
    assert np.all(n9 > 0.1 * robot.total_mass * G)
    assert np.allclose(s.forces.sum(axis=1) - n9 - s.forces[:, : 8 * 8].sum(axis=1), 0.0)  # links 10-17 in the air
    r = s.points[:, corners, :2] - chain_points(robot, q)[:, 8, None, :2]  # from joint 8
    sense = np.sign(TURN_TO - LEANING[7])
    tangent = sense * np.stack((-r[..., 1], r[..., 0]), axis=-1) / np.linalg.norm(r, axis=-1, keepdims=True)
    drag = np.linalg.norm((robot.friction * s.forces[:, corners, None] * tangent).sum(axis=1), axis=-1)
    # each interval is judged at the worse of its two ends
    end = np.where(np.abs(use.sliding_load - n9[:-1]) < 1e-9, 0, 1)
    k = np.arange(use.use.size) + end
    assert np.allclose(use.sliding_load, n9[k], rtol=1e-9)
    assert np.allclose(use.drag_force, drag[k], rtol=1e-6)
    assert np.all(use.drag_force < robot.friction * use.sliding_load)  # the corners beside the pivot pull apart
    assert np.allclose(use.capacity_force, robot.friction * (robot.total_mass * G - use.sliding_load), rtol=1e-9)


def test_the_friction_use_does_not_depend_on_mu(robot):
    _, q, _, _ = _turn(LEANING, 21)
    a, b = friction_use(robot, q, mu=0.3), friction_use(robot, q, mu=1.2)
    assert np.allclose(a.use, b.use, rtol=1e-12)
    assert np.allclose(b.drag_force, 4.0 * a.drag_force, rtol=1e-12)


def test_nothing_slides_where_nothing_moves(robot):
    q = np.tile(np.array(LEANING), (5, 1))
    use = friction_use(robot, q)
    assert np.all(use.use == 0.0) and np.all(slip_travel(use) == 0.0)


def _sim_slide(robot, shape) -> tuple[float, float]:
    """(largest base slide m, base turn rad) of the turn of ``shape`` run in the sim core."""
    params = node_config(load_defaults()).sim
    t, q, qd, qdd = _turn(shape)
    with Simulation(robot, params, q0=q[0]) as sim:
        sim.step(round(SETTLE_S / params.world.time_step))
        base0 = sim.world.base_frame()
        sim.accept_trajectory(robot.joint_names, t, q, qd, qdd)
        end, slide = sim.time + TURN_S + AFTER_S, 0.0
        while sim.time < end:
            sim.step(40)
            slide = max(slide, float(np.linalg.norm(sim.world.base_frame()[:2, 3] - base0[:2, 3])))
        turn = float(np.arccos(np.clip(base0[:3, 0] @ sim.world.base_frame()[:3, 0], -1.0, 1.0)))
    return slide, turn


def test_a_turn_the_check_refuses_slides_the_base_in_the_sim(robot):
    t, q, _, _ = _turn(LEANING)
    verdict = TrajectoryConfig().acceptance(robot).motion(t, q)
    assert not verdict.ok and "slip" in verdict.message, verdict.message
    slide, turn = _sim_slide(robot, LEANING)
    assert slide > 0.005, f"the base slid {slide * 1e3:.2f} mm"


def test_a_turn_the_check_accepts_leaves_the_base_in_place(robot):
    t, q, _, _ = _turn(FOLDED)
    verdict = TrajectoryConfig().acceptance(robot).motion(t, q)
    assert verdict.ok, verdict.message
    assert verdict.values["base_slip"] <= SLIDE_TOL
    slide, turn = _sim_slide(robot, FOLDED)
    assert slide <= 0.001 and turn <= 0.005, f"the base slid {slide * 1e3:.2f} mm, turned {np.degrees(turn):.2f} deg"


def _settle(robot, shape, amount: float):
    """``shape`` held while joint 2 moves by ``amount`` rad over 2 s (41 samples): a measured
    base settling onto the planned arc (or, large, the base itself moving)."""
    q = np.tile(np.array(shape), (41, 1))
    q[:, 1] += np.linspace(0.0, amount, 41)
    return np.linspace(0.0, 2.0, 41), q


def test_a_base_settling_by_its_tracking_error_is_not_a_slip(robot, monkeypatch):
    """A measured start whose base is off the plan's arc (1.3 mrad at joint 2 sixteen goals into
    test_goal_sequence: joint 8 moves 0.5 mm) settles onto it during a motion: that moves the
    base's own links, not links dragged along the resting base. The folded shape's joint-8 turn
    with that settle is judged as the turn alone; with the base's corners judged as dragged
    links it is refused (there at 99x the friction use, here 50x)."""
    from snake_head_planner.model import tolerances

    acceptance = TrajectoryConfig().acceptance(robot)
    t, q, _, _ = _turn(FOLDED)
    alone = acceptance.motion(t, q)
    q[:, 1] += np.linspace(0.0, 1.3e-3, q.shape[0])
    verdict = acceptance.motion(t, q)
    assert alone.ok and verdict.ok, verdict.message
    assert verdict.values["friction_use"] == alone.values["friction_use"] < 1.0
    monkeypatch.setattr(tolerances, "BASE_SETTLE", 0.0)  # the base's corners judged as dragged links
    refused = acceptance.motion(t, q)
    assert not refused.ok and "slip" in refused.message, refused.message
    assert refused.values["friction_use"] > 10.0


def test_a_base_moving_beyond_the_settle_is_judged_as_it_is(robot):
    """The settle is measured where the base moves, not per joint: 0.05 rad at joint 2 (20 mm at
    joint 8), and 9 mrad at each of joints 2, 4, 6 (7.6 mm; each joint alone under 10 mrad) are
    judged with the base moving, and refused."""
    acceptance = TrajectoryConfig().acceptance(robot)
    t, q = _settle(robot, FOLDED, 0.05)
    q3 = np.tile(np.array(FOLDED), (41, 1))
    q3[:, [1, 3, 5]] += np.linspace(0.0, 9e-3, 41)[:, None]
    for motion in (q, q3):
        verdict = acceptance.motion(t, motion)
        assert verdict.values["friction_use"] > 1.0 and not verdict.ok, verdict.message
