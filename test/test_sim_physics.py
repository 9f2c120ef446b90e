"""The simulation core without ROS: resting, tracking, ZMP vs centre of pressure, tipping, obstacles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet
import pytest

from snake_head_planner.judge.stability import signed_margin, static_stability
from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.model.tolerances import TOLERANCE_LENGTH
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.core.stability_window import envelope_distances
from snake_head_sim.node.sim_params import load_defaults

G = 9.81  # m/s^2
# Two head-raised poses of the planner (goals (-0.2, 0.02, 0.45) and (-0.2, 0.05, 0.55), end
# tangent +x): the base arc lies on the ground, the upper part leans back over it.
POSE_A = np.array([0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, -0.2212,
                   1.3421, 0.0893, 0.4615, 0.6459, 0.6898, 0.5178, 0.2455, 0.1431])
POSE_B = np.array([0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, 0.1299,
                   1.5647, 0.0939, 0.1883, 0.3155, 0.2582, 0.7118, 0.3068, 0.4375])
RAISE_S = 6.0  # s, duration of the slow head raise A -> B
RAISE_POINTS = 6  # trajectory points (quintic between them)
SETTLE_STEPS = 300  # 0.3 s at 1 kHz to let the contacts settle after the spawn
SAMPLE_EVERY = 20  # steps between checks (the stability rate of sim.yaml)
TIP_MARGIN = 0.002  # m, centre of pressure this close to the contact hull's edge: tipping




def _quintic(a: np.ndarray, b: np.ndarray, duration: float, n: int):
    """Time-scaled minimum-jerk points from a to b: times (n,), positions, velocities, accelerations."""
    times = np.linspace(0.0, duration, n + 1)[1:]
    s = times / duration
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    accel = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    d = b - a
    return times, a + np.outer(shape, d), np.outer(rate, d), np.outer(accel, d)


def _base_xy(sim: Simulation) -> np.ndarray:
    return sim.link_motion().frames[0, :2, 3].copy()


def test_rest_lies_on_the_ground_at_the_tail_frame(robot, sim_params):
    with Simulation(robot, sim_params) as sim:
        sim.step(500)
        motion = sim.link_motion()
        np.testing.assert_allclose(motion.frames[0, :3, 3], robot.tail_frame[:3, 3], atol=1e-3)
        contacts = sim.world.ground_contacts()
        assert contacts.forces.sum() == pytest.approx(robot.total_mass * G, rel=1e-3)
        assert np.all(np.abs(contacts.points[:, 2] - robot.ground_z) < 1e-6)
        err = sim.joint_states().positions - sim.reference().positions
        assert np.abs(err).max() < np.radians(0.1)
        assert sim.time_ns == 500 * sim.step_ns


def test_stepping_is_deterministic(robot, sim_params):
    runs = []
    for _ in range(2):
        with Simulation(robot, sim_params, q0=POSE_A) as sim:
            sim.step(100)
            sim.accept_trajectory(robot.joint_names, [0.3], POSE_B[None, :])
            sim.step(300)
            js = sim.joint_states()
            runs.append(np.concatenate((js.positions, js.velocities, js.efforts, sim.stability().zmp)))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.fixture(scope="module")
def slow_raise(robot, sim_params):
    """Track a slow head raise A -> B; record errors, base slide and stability samples."""
    path = [static_stability(robot, POSE_A + (POSE_B - POSE_A) * s).margin for s in np.linspace(0, 1, 11)]
    assert min(path) > 0.01  # the motion itself is statically stable (precondition)
    with Simulation(robot, sim_params, q0=POSE_A) as sim:
        sim.step(SETTLE_STEPS)
        start_xy = _base_xy(sim)
        sim.accept_trajectory(robot.joint_names, *_quintic(POSE_A, POSE_B, RAISE_S, RAISE_POINTS))
        errors, samples, efforts = [], [], []
        for _ in range(int((RAISE_S + 1.0) * 1000) // SAMPLE_EVERY):
            sim.step(SAMPLE_EVERY)
            js = sim.joint_states()
            errors.append(js.positions - sim.reference().positions)
            efforts.append(js.efforts)
            samples.append(sim.stability())
        final = sim.joint_states().positions - POSE_B
        slide = np.linalg.norm(_base_xy(sim) - start_xy)
    return np.array(errors), final, slide, samples, np.array(efforts)


def test_slow_raise_is_tracked(slow_raise, robot):
    errors, final, slide, _, efforts = slow_raise
    rms = np.sqrt(np.mean(errors**2, axis=0))
    assert np.degrees(rms).max() <= 1.0
    assert np.degrees(np.abs(final)).max() <= 0.5
    assert slide < 0.005
    assert np.abs(efforts).max() <= robot.effort_limit


def test_kinematic_zmp_and_contact_cop_agree(slow_raise):
    _, _, _, samples, _ = slow_raise
    for s in samples:
        assert np.linalg.norm(s.zmp - s.cop) <= 0.01
        assert s.zmp_margin > 0.0 and s.com_margin > 0.0 and s.stable
        assert signed_margin(s.support_polygon, s.cop) > 0.0
        assert s.cop_margin > 0.0
        assert signed_margin(s.contact_polygon, s.zmp) > 0.0


def test_leaning_out_is_reported_unstable_before_the_robot_tips(robot, sim_params):
    """Pitch the raised part forward, out of the base: the margin goes negative, then it tips.

    Tipping is read from the contact forces alone: the centre of pressure reaching the edge of
    the contact hull (the robot pivots on that edge).
    """
    lean = POSE_A.copy()
    lean[8] -= np.radians(60.0)  # joint_9
    assert static_stability(robot, lean).margin < -0.01
    with Simulation(robot, sim_params, q0=POSE_A) as sim:
        sim.step(SETTLE_STEPS)
        sim.accept_trajectory(robot.joint_names, [4.0], lean[None, :])
        unstable_at = tipped_at = None
        while sim.time < 6.0 and tipped_at is None:
            sim.step(SAMPLE_EVERY)
            s = sim.stability()
            if unstable_at is None and not s.stable:
                unstable_at = sim.time
                assert s.com_margin < 0.0 or s.zmp_margin < 0.0
            if s.cop_margin < TIP_MARGIN:
                tipped_at = sim.time
    assert unstable_at is not None and tipped_at is not None
    assert unstable_at < tipped_at - 0.2


def test_bad_trajectories_are_rejected_and_the_robot_holds(robot, sim_params):
    with Simulation(robot, sim_params, q0=POSE_A) as sim:
        sim.step(100)
        before = sim.reference().positions.copy()
        bad = [
            (robot.joint_names, [1.0], np.full((1, 16), np.nan)),
            (("joint_1", "joint_42"), [1.0], np.zeros((1, 2))),
            (robot.joint_names, [1.0, 0.5], np.zeros((2, 16))),
            (robot.joint_names, [], np.zeros((0, 16))),
        ]
        for names, times, positions in bad:
            with pytest.raises(ValueError):
                sim.accept_trajectory(names, np.asarray(times, float), positions)
        sim.step(200)
        np.testing.assert_array_equal(sim.reference().positions, before)
        assert np.degrees(np.abs(sim.joint_states().positions - before)).max() < 0.1
        # A partial trajectory moves only its joints; the others hold.
        sim.accept_trajectory(("joint_16",), [0.5], [[0.0]])
        sim.step(1000)
        after = sim.reference().positions
        assert after[15] == 0.0
        np.testing.assert_array_equal(after[:15], before[:15])


def test_obstacles_are_bodies_and_the_envelope_distance_is_algorithm_1(robot, sim_params):
    with Simulation(robot, sim_params, q0=POSE_A) as sim:
        assert sim.min_obstacle_distance() is None
        points = chain_points(robot, POSE_A)
        head = points[-1]
        sim.set_obstacles({1: (head + (0.0, 0.0, 0.2), 0.05), 2: (head + (0.3, 0.0, 0.0), 0.05)})
        assert sim.world.sphere_ids == (1, 2)
        # Independent check: dense points on every link axis.
        s = np.linspace(0.0, 1.0, 2001)
        dense = points[:-1, None, :] + s[None, :, None] * (points[1:] - points[:-1])[:, None, :]
        centres = np.array([head + (0.0, 0.0, 0.2), head + (0.3, 0.0, 0.0)])
        brute = np.linalg.norm(dense[None] - centres[:, None, None, :], axis=-1).min(axis=-1)
        expected = (brute - 0.05 - robot.envelope_radius - TOLERANCE_LENGTH).min()
        assert sim.min_obstacle_distance() == pytest.approx(expected, abs=1e-4)
        ds = envelope_distances(points, centres, np.full(2, 0.05), robot.envelope_radius, TOLERANCE_LENGTH)
        assert ds.shape == (2, robot.n_links)
        np.testing.assert_allclose(ds.min(), expected, atol=1e-4)
        # Moving sphere 1 onto the head would put a solid body inside the robot: refused, unchanged.
        with pytest.raises(ValueError, match="sphere 1 would overlap link_17"):
            sim.set_obstacles({1: (head, 0.05), 2: (head + (0.3, 0.0, 0.0), 0.05)})
        assert sim.world.sphere_ids == (1, 2)
        assert sim.min_obstacle_distance() == pytest.approx(expected, abs=1e-4)
        sim.step(5)
        assert not pybullet.getContactPoints(sim.world.body, sim.world._spheres[1][0], physicsClientId=sim.world.client)
        sim.set_obstacles({2: (head + (0.3, 0.0, 0.0), 0.07)})
        assert sim.world.sphere_ids == (2,)
        sim.set_obstacles({})
        assert sim.world.sphere_ids == () and sim.min_obstacle_distance() is None


def test_the_contact_friction_is_robot_yaml_s(robot, sim_params):
    """pybullet multiplies the two bodies' coefficients: every link-ground contact must be the
    one value config/robot.yaml states (ground.friction)."""
    with Simulation(robot, sim_params) as sim:
        world = sim.world
        links = [pybullet.getDynamicsInfo(world.body, k, physicsClientId=world.client)[1]
                 for k in range(-1, robot.n_joints)]
        ground = pybullet.getDynamicsInfo(world.ground, -1, physicsClientId=world.client)[1]
    assert np.allclose(np.array(links) * ground, robot.friction)


def test_the_time_step_and_window_come_from_the_yaml(sim_params):
    values = load_defaults()
    assert sim_params.world.time_step == values["time_step"]
    assert sim_params.stability_period == round(1.0 / (values["stability_rate"] * values["time_step"]))
    # 0 in the yaml: a sample covers its whole period (every step counted, bench/sim_zmp.py)
    assert sim_params.stability_window == (values["stability_window"] or sim_params.stability_period)
    with pytest.raises(ValueError, match="stability_window"):
        dataclasses.replace(sim_params, stability_window=sim_params.stability_period + 1)


def test_a_window_without_a_zmp_is_reported_and_the_others_still_count(robot, sim_params, monkeypatch):
    """A free fall has no ZMP (M g + dP_z/dt ~ 0): that window gives no sample and says why, the
    windows before and after it still give theirs (one bad window must not block every later
    sample by leaving its failed batch queued)."""
    import snake_head_sim.core.simulation as simulation

    real, calls = simulation.finish_window, []

    def second_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise ValueError("M g + dP_z/dt vanishes (min |.| = 0 N): no ZMP in free fall")
        return real(*args, **kwargs)

    monkeypatch.setattr(simulation, "finish_window", second_fails)
    with Simulation(robot, sim_params) as sim:
        sim.step(3 * sim_params.stability_period)
        samples = sim.stability_samples()
        assert len(samples) == 2 and samples[0].stamp_ns < samples[1].stamp_ns
        assert sim.stability_errors == ["M g + dP_z/dt vanishes (min |.| = 0 N): no ZMP in free fall"]
        sim.step(sim_params.stability_period)
        assert len(sim.stability_samples()) == 1 and sim.stability_errors == []


@pytest.mark.parametrize("q0, words", [(np.zeros(3), "16 finite angles"), (np.full(16, np.nan), "16 finite angles"),
                                       (np.full(16, 2.0), "outside the joint limits")])
def test_bad_initial_joint_positions_are_refused(robot, sim_params, q0, words):
    with pytest.raises(ValueError, match=words):
        Simulation(robot, sim_params, q0=q0)
