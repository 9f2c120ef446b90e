"""The sim's measured ZMP at every physics step, and what a stability sample makes of it (not a test).

Usage::

    python bench/sim_zmp.py [--scenario config/scenarios/paper_obstacles.yaml] [--waypoint a] [--bag BAG] [--json]

Plans the demo's first two motions in the core (from rest to the demo's approach goal, then to
the scenario's waypoint ``--waypoint``, with its spheres, the planner's defaults), tracks them
back to back in the sim core (no ROS; config/sim.yaml's settings) and takes a stability sample
at *every* physics step (a window of one step: the ZMP of Eqs. 29-42 from the momentum change
over that step, and the contact centre of pressure). ``--bag``: the first two trajectories
recorded in a demo bag instead (``snake-head demo --out D`` writes D/bag), at their recorded
spacing. Prints:

* the per-step series: smallest ZMP margin, and the excursions of ZMP − CoM margin below
  −5 mm: how many, how long (steps), how far;
* the worst any 2-step snapshot could report, whatever its phase: the smallest mean of two
  consecutive one-step margins;
* what the 25 Hz samples of ``Simulation`` report, the same motions run again (the physics does
  not depend on how it is sampled): with a window of 2 steps (a snapshot every 40 steps, 38 of
  them never looked at) and with the whole period (the momentum change over all 40 steps).

The contact solver rings for 1-4 steps when the contacts of a link on the ground change (the
CoP jumps with the ZMP: an impulse, not a sensor artefact); a snapshot reports such a step at
full size when it lands on one, at random — at a 12 mm CoM margin, outside the polygon.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from tqdm import tqdm

from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.trajectory import MotionState, TrajectoryConfig, plan_trajectory, rest_state
from snake_head_planner.studies.scenario import load_scenario
from snake_head_sim.core.simulation import Simulation
from snake_head_sim.node.sim_params import load_defaults, node_config
from snake_head_sim.tools.demo import DEFAULT_APPROACH

ROOT = Path(__file__).resolve().parents[1]
SETTLE_STEPS = 300  # contacts settle after the spawn
AFTER_S = 0.5  # s tracked after the last motion
EXCURSION = -0.005  # m, ZMP − CoM margin counted as an excursion


def _plans(robot, scenario_path: str, waypoint: str):
    scenario = load_scenario(scenario_path)
    spheres = scenario.spheres
    goal = next((w for w in scenario.waypoints if w.name == waypoint), None)
    if goal is None:
        raise SystemExit(f"sim_zmp: no waypoint {waypoint!r} in {scenario_path}")
    config = TrajectoryConfig()
    first = plan_trajectory(robot, rest_state(robot), np.array(DEFAULT_APPROACH[:3]), np.array(DEFAULT_APPROACH[3:]),
                            config, spheres)
    if not first.ok:
        raise SystemExit(f"sim_zmp: the approach was not planned: {first.reason}")
    second = plan_trajectory(robot, MotionState.at_rest(first.trajectory.positions[-1]), np.array(goal.position),
                             np.array(goal.tangent), config, spheres)
    if not second.ok:
        raise SystemExit(f"sim_zmp: waypoint {waypoint} was not planned: {second.reason}")
    return [first.trajectory, second.trajectory]


def _recorded(robot, bag: str):
    """The first two trajectories of a recorded run, the second delayed by their stamps' gap."""
    from snake_head_sim.tools.report_data import read_run

    recorded = [t for _, t in read_run(bag, robot).trajectories[:2]]
    if len(recorded) < 2:
        raise SystemExit(f"sim_zmp: {bag} holds fewer than two trajectories")
    gap = (recorded[1].stamp_ns - recorded[0].stamp_ns) * 1e-9
    # in the shape _run feeds the sim; duration: how long to run each (the first until the second)
    return [SimpleNamespace(times=m.times_s, positions=m.positions, velocities=m.velocities,
                            accelerations=m.accelerations, duration=d)
            for m, d in zip(recorded, (gap, recorded[1].times_s[-1]))]


def _run(robot, trajectories, period: int, window: int) -> dict[str, np.ndarray]:
    """Stability samples every ``period`` steps over ``window`` steps while the trajectories run
    back to back."""
    params = dataclasses.replace(node_config(load_defaults()).sim, stability_period=period, stability_window=window)
    samples = []
    with Simulation(robot, params, q0=trajectories[0].positions[0]) as sim:
        sim.step(SETTLE_STEPS)
        sim.stability_samples()
        total = round((sum(t.duration for t in trajectories) + AFTER_S) / params.world.time_step)
        with tqdm(total=total, unit="step", desc=f"sim core, window {window}", leave=False) as bar:
            for k, trajectory in enumerate(trajectories):
                sim.accept_trajectory(robot.joint_names, trajectory.times, trajectory.positions,
                                      trajectory.velocities, trajectory.accelerations)
                end = sim.time + trajectory.duration + (AFTER_S if k == len(trajectories) - 1 else 0.0)
                while sim.time < end:
                    sim.step(100)
                    samples.extend(sim.stability_samples())
                    bar.update(100)
    return {"zmp": np.array([s.zmp_margin for s in samples]), "com": np.array([s.com_margin for s in samples]),
            "cop": np.array([s.cop_margin for s in samples]), "point": np.array([s.zmp for s in samples]),
            "polygon": [s.support_polygon for s in samples]}


def _worst_phase(series: dict, period: int) -> float:
    """Smallest margin a whole-period sample could report whatever its phase: for every step k,
    the mean of the one-step ZMP points over the period ending at k, against k's polygon (as a
    sample judges its mean ZMP against the polygon at its end), m."""
    from snake_head_planner.judge.stability import signed_margin

    points = series["point"]
    means = np.cumsum(np.vstack((np.zeros((1, 2)), points)), axis=0)
    means = (means[period:] - means[:-period]) / period  # mean over steps k - period + 1 .. k
    return float(min(signed_margin(series["polygon"][k], means[k - period + 1])
                     for k in range(period - 1, len(points))))


def _excursions(d: np.ndarray) -> list[tuple[int, float]]:
    """(length in steps, deepest value) of each run of ``d`` below EXCURSION."""
    bad = np.concatenate(([0], (d < EXCURSION).astype(int), [0]))
    edges = np.flatnonzero(np.diff(bad))
    return [(int(b - a), float(d[a:b].min())) for a, b in zip(edges[::2], edges[1::2])]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default=str(ROOT / "config/scenarios/paper_obstacles.yaml"))
    p.add_argument("--waypoint", default="a")
    p.add_argument("--bag", help="replay the first two trajectories of this demo bag instead of planning")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    robot = load_robot()
    if args.bag:
        trajectories = _recorded(robot, args.bag)
    else:
        print("planning the approach and waypoint", args.waypoint, "...", file=sys.stderr)
        trajectories = _plans(robot, args.scenario, args.waypoint)
    series = _run(robot, trajectories, 1, 1)
    zmp, com = series["zmp"], series["com"]
    runs = _excursions(zmp - com)
    period = node_config(load_defaults()).sim.stability_period
    snapshot = _run(robot, trajectories, period, 2)
    whole = _run(robot, trajectories, period, period)
    out = {
        "steps": int(zmp.size),
        "per_step_zmp_margin_min_mm": float(zmp.min() * 1e3),
        "per_step_cop_margin_min_mm": float(np.nanmin(series["cop"]) * 1e3),
        "excursions": len(runs),
        "excursion_steps": sorted(length for length, _ in runs),
        "excursion_depth_min_mm": min((depth for _, depth in runs), default=0.0) * 1e3,
        "any_2_steps_zmp_margin_min_mm": float((0.5 * (zmp[1:] + zmp[:-1])).min() * 1e3),
        "any_period_zmp_margin_min_mm": _worst_phase(series, period) * 1e3,
        "samples": int(whole["zmp"].size),
        "window_2_zmp_margin_min_mm": float(snapshot["zmp"].min() * 1e3),
        "window_2_zmp_minus_com_min_mm": float((snapshot["zmp"] - snapshot["com"]).min() * 1e3),
        "whole_period_zmp_margin_min_mm": float(whole["zmp"].min() * 1e3),
        "whole_period_zmp_minus_com_min_mm": float((whole["zmp"] - whole["com"]).min() * 1e3),
        "com_margin_min_mm": float(com.min() * 1e3),
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{out['steps']} steps ({out['steps'] / 1000:.1f} s of sim time at 1 kHz)")
    print(f"per step: ZMP margin min {out['per_step_zmp_margin_min_mm']:.2f} mm, CoP margin min "
          f"{out['per_step_cop_margin_min_mm']:.2f} mm, CoM margin min {out['com_margin_min_mm']:.2f} mm")
    print(f"  {out['excursions']} excursions of ZMP - CoM margin below {EXCURSION * 1e3:g} mm, deepest "
          f"{out['excursion_depth_min_mm']:.1f} mm; their lengths in steps: {out['excursion_steps']}")
    print(f"  any 2 consecutive steps: mean ZMP margin min {out['any_2_steps_zmp_margin_min_mm']:.2f} mm; any "
          f"{period} (whole-period samples at every phase): {out['any_period_zmp_margin_min_mm']:.2f} mm")
    for name, key in (("a 2-step window", "window_2"), ("the whole period", "whole_period")):
        print(f"25 Hz samples ({out['samples']}) with {name}: ZMP margin min {out[key + '_zmp_margin_min_mm']:.2f} mm, "
              f"ZMP - CoM margin min {out[key + '_zmp_minus_com_min_mm']:.2f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
