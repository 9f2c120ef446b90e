"""Latency of one `plan` call over random reachable goals: the curvature–torsion core
(backbone + discretization + E_nm) and the default plan (modified method +
validity checks), with the compiled window fit and with its SciPy twin, interleaved goal by goal.

Not a test: run on demand, `./dev run python bench/plan_latency.py [--goals 1000] [--seed 0]`.
Goals: head tip at distance 0.15-0.65 m from P0 in the upper half space, random tangents;
goals the method refuses (no arc-length root) are drawn again and counted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.discretization import discretize_curvature_torsion
from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose


def random_goals(rng: np.random.Generator, p0: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    rho = rng.uniform(0.15, 0.65, n)
    az = rng.uniform(0, 2 * np.pi, n)
    el = rng.uniform(0.05, np.pi / 2, n)
    goals = p0 + rho[:, None] * np.stack((np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)), axis=1)
    tangents = rng.normal(size=(n, 3))
    return goals, tangents


def core(robot, goal, tangent):
    """The planning core without the acceptance: backbone, curvature-torsion angles, E_nm."""
    return discretize_curvature_torsion(robot, build_backbone(robot, goal, tangent))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = load_robot()
    rng = np.random.default_rng(args.seed)
    p0 = base_arc(robot).end
    acceptance = Acceptance(robot)  # the planner's: one collision model for every call
    plan_head_pose(robot, p0 + [0, 0, 0.3], [0, 0, 1], acceptance=acceptance)  # warm-up: imports, caches
    goals, tangents, refused = [], [], 0
    while len(goals) < args.goals:
        for goal, tangent in zip(*random_goals(rng, p0, args.goals)):
            try:
                core(robot, goal, tangent)
            except Refusal:
                refused += 1
                continue
            goals.append(goal)
            tangents.append(tangent)
    goals, tangents = goals[: args.goals], tangents[: args.goals]
    print(f"{len(goals)} reachable goals (seed {args.seed}; {refused} goals without a backbone redrawn)")
    print("| plan call | p50 ms | p95 ms | mean ms | max ms | CPU p50 ms |")
    print("|---|---|---|---|---|---|")
    scipy_fit = PlanOptions(modified=ModifiedOptions(solver="scipy"))
    calls = (("backbone + curvature-torsion + E_nm", lambda g, t: core(robot, g, t)),
             ("default: + modified method + validity",
              lambda g, t: plan_head_pose(robot, g, t, PlanOptions(), acceptance=acceptance)),
             ("the same, SciPy window fit (the compiled fit's twin)",
              lambda g, t: plan_head_pose(robot, g, t, scipy_fit, acceptance=acceptance)))
    times = {name: [] for name, _ in calls}
    cpu = {name: [] for name, _ in calls}
    for goal, tangent in zip(goals, tangents):  # interleaved: the machine's load falls on every call alike
        for name, call in calls:
            start, start_cpu = time.perf_counter(), time.process_time()
            call(goal, tangent)
            times[name].append((time.perf_counter() - start) * 1e3)
            cpu[name].append((time.process_time() - start_cpu) * 1e3)
    for name, _ in calls:
        t = np.array(times[name])
        print(f"| {name} | {np.percentile(t, 50):.3f} | {np.percentile(t, 95):.3f} | {t.mean():.3f} | {t.max():.3f} "
              f"| {np.percentile(cpu[name], 50):.3f} |")

if __name__ == "__main__":
    main()
