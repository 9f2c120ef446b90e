"""A goal from rest becomes motion the simulated robot follows: the planner's
joint-space trajectory, run in the sim core (pybullet, no ROS), leaves the base where it was
and puts the head on the goal.

From rest the head path is refused and the joint-space motion lifts the flat upper part off
the ground before it turns it; a motion that swings it along the ground slides the base
0.28 m (doc/reach-bench.md). Judged on the sim's own link poses, not on the planner's numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.model.kinematics import chain_points_from_frames
from snake_head_planner.motion.trajectory import TrajectoryConfig, plan_trajectory, rest_state
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config

README_GOAL = ([-0.1, 0.1, 0.45], [0.0, 1.0, 1.0])  # the README's goal: the head over the base
SETTLE_S, AFTER_S = 0.3, 1.0  # s: contacts settle after the spawn; stepped on after the end


@pytest.fixture(scope="module")
def run(robot):
    position, tangent = README_GOAL
    result = plan_trajectory(robot, rest_state(robot), position, tangent, TrajectoryConfig())
    assert result.ok and result.motion == "joint_space", result.reason
    traj = result.trajectory
    params = node_config(load_defaults()).sim  # config/sim.yaml, as the sim node runs
    with Simulation(robot, params, q0=traj.positions[0]) as sim:
        sim.step(round(SETTLE_S / params.world.time_step))
        sim.stability_samples()  # the settling transient is not the motion's
        base0 = sim.world.base_frame()
        sim.accept_trajectory(robot.joint_names, traj.times, traj.positions, traj.velocities, traj.accelerations)
        end = sim.time + traj.duration + AFTER_S
        slide, samples = 0.0, []
        while sim.time < end:
            sim.step(40)
            frame = sim.world.base_frame()
            slide = max(slide, float(np.linalg.norm(frame[:2, 3] - base0[:2, 3])))
            samples.extend(sim.stability_samples())
        tip = chain_points_from_frames(robot, sim.link_motion().frames)[-1]
        turn = float(np.arccos(np.clip(base0[:3, 0] @ sim.world.base_frame()[:3, 0], -1.0, 1.0)))
    return {"slide": slide, "turn": turn, "tip": tip, "samples": samples, "goal": np.array(position)}


def test_the_base_stays_put(run):
    assert run["slide"] <= 0.005, f"base slid {run['slide'] * 1e3:.1f} mm"
    assert run["turn"] <= 0.01, f"base turned {np.degrees(run['turn']):.2f} deg"


def test_the_head_reaches_the_goal_in_the_sim(run):
    assert np.linalg.norm(run["tip"] - run["goal"]) <= 0.005


def test_the_sim_zmp_and_centre_of_pressure_stay_inside(run):
    samples = run["samples"]
    assert len(samples) > 100
    assert min(s.zmp_margin for s in samples) > 0.0
    assert np.nanmin([s.cop_margin for s in samples]) > 0.0
