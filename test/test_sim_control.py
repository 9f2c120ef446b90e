"""Gravity compensation, PD gains and real-time pacing of the sim, without physics stepping."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pybullet
import pytest

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.model.kinematics import link_centres, link_frames
from snake_head_planner.model.robot import load_robot
from snake_head_sim.core import control
from snake_head_sim.core.physics import SnakeWorld, quat_from_matrix
from snake_head_sim.core.simulation import StepPacer
from snake_head_sim.core.urdf import urdf_file
from snake_head_sim.node.sim_params import load_defaults, node_config

G = 9.81  # m/s^2
BAND = 1e-3  # m, contact band of config/sim.yaml
# A head-raised pose of the planner (goal (-0.2, 0.02, 0.45), tangent +x): base arc on the
# ground, upper part rising from the end of the base.
RAISED = np.array([0.0, 0.8413, 0.0, 0.8413, 0.0, 0.8413, 0.0, -0.2212,
                   1.3421, 0.0893, 0.4615, 0.6459, 0.6898, 0.5178, 0.2455, 0.1431])


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _state(robot, q):
    frames = link_frames(robot, q)
    return control.LinkState(link_centres(robot, frames), frames[:, :3, :3])


def test_a_chain_lying_flat_needs_no_torque(robot):
    corners = control.box_corners(robot)
    for q in (np.zeros(robot.n_joints), rest_joint_positions(robot)):
        tau = control.gravity_torques(robot, _state(robot, q), corners, BAND, G)
        np.testing.assert_allclose(tau, 0.0, atol=1e-12)


def test_modelled_ground_carries_the_weight_under_the_com(robot):
    state = _state(robot, RAISED)
    points, forces = control.ground_reactions(robot, state, control.box_corners(robot), BAND, G)
    assert forces.sum() == pytest.approx(robot.total_mass * G)
    cop = np.array([(forces * points[:, 0]).sum(), (forces * points[:, 1]).sum()]) / forces.sum()
    com = robot.link_masses @ state.com / robot.total_mass
    np.testing.assert_allclose(cop, com[:2], atol=1e-12)
    assert np.all(forces[points[:, 2, :] - robot.ground_z > BAND] == 0.0)


def test_raised_joints_get_the_fixed_base_inverse_dynamics(robot):
    """Joints whose whole child side is off the ground: the exact gravity moment of that side."""
    state = _state(robot, RAISED)
    corners = control.box_corners(robot)
    tau = control.gravity_torques(robot, state, corners, BAND, G)
    heights = (state.rotation @ corners + state.com[:, :, None])[:, 2, :] - robot.ground_z
    link_clear = heights.min(axis=1) > BAND
    raised = np.array([link_clear[i + 1 :].all() for i in range(robot.n_joints)])
    assert raised.sum() >= 6  # joints 10..16 at least
    client = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0, 0, -G, physicsClientId=client)
        with urdf_file(robot) as path:
            body = pybullet.loadURDF(
                str(path), basePosition=tuple(robot.tail_frame[:3, 3]),
                baseOrientation=quat_from_matrix(robot.tail_frame[:3, :3]), useFixedBase=True,
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client,
            )
        zero = [0.0] * robot.n_joints
        fixed = np.array(pybullet.calculateInverseDynamics(body, RAISED.tolist(), zero, zero, physicsClientId=client))
    finally:
        pybullet.disconnect(physicsClientId=client)
    np.testing.assert_allclose(tau[raised], fixed[raised], atol=1e-6)
    # Joints whose child side still rests on the ground carry less than the cantilever moment.
    assert np.all(np.abs(tau[~raised]) < np.abs(fixed[~raised]) + 1e-9)


def test_gains_are_the_free_chain_inertia_shaped(robot):
    cfg = node_config(load_defaults()).sim
    with SnakeWorld(robot, cfg.world, RAISED, robot.tail_frame) as world:
        mass = world.mass_matrix(RAISED)
    inertia = control.joint_space_inertia(mass)
    np.testing.assert_allclose(inertia, inertia.T, atol=1e-12)
    assert np.linalg.eigvalsh(inertia).min() > 0.0
    # Lambda^-1 is the joint block of M^-1.
    np.testing.assert_allclose(np.linalg.inv(inertia), np.linalg.inv(mass)[6:, 6:], rtol=1e-8, atol=1e-8)
    gains = control.pd_gains(inertia, 10.0, 1.0, 5.0, robot.effort_limit)
    omega = 2 * np.pi * 10.0
    np.testing.assert_allclose(gains.kp, inertia * omega**2 + 5.0 * np.eye(robot.n_joints))
    np.testing.assert_allclose(gains.kd, 2.0 * omega * inertia)
    tau = control.pd_torques(gains, np.zeros(16), np.zeros(16), np.full(16, 10.0), np.zeros(16), np.zeros(16))
    assert np.all(np.abs(tau) <= robot.effort_limit)
    with pytest.raises(ValueError, match="frequency"):
        control.pd_gains(inertia, 0.0, 1.0, 5.0, robot.effort_limit)


def test_world_matches_core_frames(robot):
    cfg = node_config(load_defaults()).sim
    q = rest_joint_positions(robot)
    with SnakeWorld(robot, cfg.world, q, robot.tail_frame) as world:
        motion = world.link_motion()
        state = world.link_state()
    expected = link_frames(robot, q)
    np.testing.assert_allclose(motion.frames, expected, atol=1e-6)
    np.testing.assert_allclose(state.com, link_centres(robot, expected), atol=1e-6)
    np.testing.assert_allclose(state.rotation, expected[:, :3, :3], atol=1e-6)


def test_pacer_keeps_an_absolute_schedule():
    pacer = StepPacer(0.001, 1.0, max_steps=20, now=100.0)
    assert pacer.due(100.0) == 0
    assert pacer.due(100.0105) == 10
    pacer.done(10)
    assert pacer.due(100.0105) == 0
    assert pacer.due(100.05) == 20  # capped per tick
    pacer.done(20)
    assert pacer.due(100.05) == 20
    pacer.done(20)
    assert pacer.due(100.05) == 0  # caught up: 50 steps at 50 ms
    assert pacer.next_due_in(100.05) == pytest.approx(0.001)
    half = StepPacer(0.001, 0.5, 20, now=0.0)
    assert half.due(0.02) == 10


def test_pacer_drops_a_backlog_and_runs_flat_out_at_zero():
    pacer = StepPacer(0.001, 1.0, max_steps=20, now=0.0, max_lag=0.1)
    assert pacer.due(1.0) == 20 and pacer.lag_events == 1
    pacer.done(20)
    assert pacer.due(1.0) == 0  # re-anchored at the current step
    fast = StepPacer(0.001, 0.0, max_steps=7, now=0.0)
    assert fast.due(0.0) == 7 and fast.next_due_in(0.0) == 0.0
    with pytest.raises(ValueError):
        StepPacer(0.0, 1.0, 1, 0.0)


def test_sim_core_runs_without_ros():
    """physics, control, trajectory, urdf, params, simulation: no rclpy, no message packages."""
    code = (
        "import sys\n"
        "for name in ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'snake_head_msgs_py'):\n"
        "    sys.modules[name] = None\n"
        "import snake_head_sim.core.control, snake_head_sim.node.sim_params, snake_head_sim.core.physics\n"
        "import snake_head_sim.core.simulation, snake_head_planner.motion.reference, snake_head_sim.core.urdf\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=60)
