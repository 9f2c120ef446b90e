"""Goals planned from *measured* states, one after another, in the sim core.

Each of 20 goals is planned (:func:`trajectory.plan_trajectory`) from the sim's joint state after
the previous one was executed (:class:`snake_head_sim.core.simulation.Simulation`, no ROS): its
positions, at rest, as the node starts a standing motion. Before the one contact model, the
planner refused measured states for the sim's contact noise (10-21 µm below the ground by its
kinematics) and lost support points the sim still had.
"""

from __future__ import annotations

import numpy as np

from snake_head_planner.model.kinematics import chain_points
from snake_head_planner.model.reasons import ReasonCode
from snake_head_planner.motion import trajectory as tj
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config

README_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])
GOALS = [README_GOAL, ([-0.35, 0.15, 0.55], [0.0, 1.0, 1.0]), ([-0.15, 0.2, 0.25], [0.0, 1.0, 0.0]),
         ([-0.1, -0.1, 0.55], [0.0, 0.0, 1.0]), ([-0.2, 0.05, 0.40], [1.0, 0.0, 0.0])]
N_GOALS = 20
SETTLE_S = 0.8  # s sim after each motion before the next goal is planned
STABLE_MARGIN = 0.005  # m, "the sim reports stable with margin": both margins above this
NOISE_CODES = (ReasonCode.GROUND, ReasonCode.UNSTABLE)


def test_twenty_goals_from_measured_states_are_not_refused_for_contact_noise(robot):
    config = tj.TrajectoryConfig()
    acceptance = config.acceptance(robot)
    planned, refusals = 0, []
    with Simulation(robot, node_config(load_defaults()).sim) as sim:
        sim.step(500)
        for k in range(N_GOALS):
            position, tangent = GOALS[k % len(GOALS)]
            js = sim.joint_states()
            sample = sim.stability()
            stable = sample.stable and min(sample.zmp_margin, sample.com_margin) > STABLE_MARGIN
            # the node's standing start (replan.replan_start): the measured positions, at rest. The
            # measured velocity is the loop settling (2.5-5 mrad/s here); carried into a plan it
            # sinks the base 0.11 mm into the ground as the held joints brake (goal 18, refused)
            measured = tj.MotionState(js.positions, js.velocities, np.zeros(robot.n_joints))
            start, _ = tj.replan_start(None, measured, robot, 0.0, 0.0)
            result = tj.plan_trajectory(robot, start, position, tangent, config, None, acceptance)
            if not result.ok:
                refusals.append((k, result.reason_code, result.reason, stable, result.motion))
                continue
            planned += 1
            traj = result.trajectory
            np.testing.assert_allclose(traj.positions[0], js.positions, atol=1e-9)  # from the measured state
            sim.accept_trajectory(robot.joint_names, traj.times, traj.positions, traj.velocities,
                                  traj.accelerations)
            sim.step(int(round((traj.duration + SETTLE_S) / sim.params.world.time_step)))
            assert sim.watchdog.trips == 0
            tip = chain_points(robot, sim.joint_states().positions)[-1]
            assert np.linalg.norm(tip - position) < 0.02  # it really went there (tracking + head error)
    noise = [r for r in refusals if r[1] in NOISE_CODES and r[3]]
    assert not noise, f"refused for ground or stability although the sim reported stable: {noise}"
    assert planned == N_GOALS, refusals
