"""Replay a recorded demo's trajectories in the sim core (no ROS) and print what each did to the base.

Usage::

    ./dev run python bench/demo_replay.py /tmp/demo/bag [--upto N] [--old-friction]

Reads the bag as ``snake-head report`` does (:func:`snake_head_sim.tools.report_data.read_run`),
spawns a :class:`~snake_head_sim.core.simulation.Simulation` with the node's defaults
(config/sim.yaml) at the bag's first joint state, puts the bag's spheres in, and feeds every
recorded ``JointTrajectory`` at the sim time the sim received it, with its own header stamp,
as the sim node did. Per trajectory: the base's (link_1's) horizontal travel from where it was
when the trajectory came (at the next one's arrival, and the largest on the way), its heading
change, and the sim's d_min (Algorithm 1's envelope distance) over that interval.

The planner planned these trajectories from the demo's measured states, so a replay that slides
the base differently from the demo (the sim's contacts depend on the whole history, not on the
pose alone: a fresh spawn at the same pose does not slide) shows up as a d_min that differs.
``--old-friction``: link_1 0.64 and every other link 0.4 (0.5 x 0.8: what a ``changeDynamics``
call that also sets the damping leaves, pybullet drops it for links), to compare the same
trajectories under another contact friction.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
import pybullet

from snake_head_planner.model.robot import load_robot
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config
from snake_head_sim.tools.report_data import NS_PER_S, read_run

STEP_CHUNK = 20  # physics steps between two reads of the base pose and d_min (20 ms)
AFTER_LAST_S = 2.0  # s, stepped after the last trajectory's end


def _pose(frame: np.ndarray) -> tuple[np.ndarray, float]:
    return frame[:2, 3].copy(), math.atan2(frame[1, 0], frame[0, 0])


def _old_friction(sim: Simulation, robot) -> None:
    w = sim.world
    pybullet.changeDynamics(w.body, -1, lateralFriction=0.64, physicsClientId=w.client)
    for link in range(robot.n_joints):
        pybullet.changeDynamics(w.body, link, lateralFriction=0.4, physicsClientId=w.client)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--upto", type=int, default=0, help="replay the first N trajectories only (0: all)")
    ap.add_argument("--old-friction", action="store_true", help="link_1 0.64, the other links 0.4")
    args = ap.parse_args(argv)
    robot = load_robot()
    params = node_config(load_defaults()).sim
    run = read_run(args.bag, robot)
    events = sorted(run.trajectories, key=lambda e: e[0])
    if args.upto:
        events = events[: args.upto]
    dt = params.world.time_step
    with Simulation(robot, params, q0=run.js_q[0]) as sim:
        if args.old_friction:
            _old_friction(sim, robot)
        sim.set_obstacles({s.id: (np.asarray(s.centre, dtype=float), s.radius) for s in run.spheres})
        for k, (received, data) in enumerate(events):
            n = int(round((received / NS_PER_S - sim.time) / dt))
            sim.step(max(n, 0))
            if k + 1 < len(events):
                end = events[k + 1][0] / NS_PER_S
            else:
                end = data.stamp_ns / NS_PER_S + float(data.times_s[-1]) + AFTER_LAST_S
            xy0, yaw0 = _pose(sim.world.base_frame())
            try:
                sim.accept_trajectory(data.joint_names, data.times_s, data.positions, data.velocities,
                                      data.accelerations, stamp_ns=data.stamp_ns)
            except ValueError as exc:
                print(f"{k + 1:2d}: refused by the sim: {exc}")
            travel, d_min = 0.0, math.inf
            while sim.time < end:
                sim.step(STEP_CHUNK)
                xy, yaw = _pose(sim.world.base_frame())
                travel = max(travel, float(np.linalg.norm(xy - xy0)))
                d = sim.min_obstacle_distance()
                d_min = min(d_min, math.inf if d is None else d)
            print(f"{k + 1:2d} at {received / NS_PER_S:7.2f} s ({float(data.times_s[-1]):5.2f} s long): base "
                  f"{np.linalg.norm(xy - xy0) * 1e3:6.2f} mm (max {travel * 1e3:6.2f}), "
                  f"{math.degrees(math.remainder(yaw - yaw0, math.tau)):+.2f} deg, d_min {d_min * 1e3:7.2f} mm",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
