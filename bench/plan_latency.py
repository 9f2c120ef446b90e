"""Latency of one `plan` call (backbone + discretization + E_nm) over random reachable goals.

Not a test: run on demand, `./dev run python bench/plan_latency.py [--goals 1000] [--seed 0]`.
Goals: head tip at distance 0.15-0.65 m from P0 in the upper half space, random tangents;
goals the method refuses (no arc-length root) are drawn again and counted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from snake_head_planner.backbone import base_arc
from snake_head_planner.plan import plan_head_pose
from snake_head_planner.robot import load_robot


def random_goals(rng: np.random.Generator, p0: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    rho = rng.uniform(0.15, 0.65, n)
    az = rng.uniform(0, 2 * np.pi, n)
    el = rng.uniform(0.05, np.pi / 2, n)
    goals = p0 + rho[:, None] * np.stack((np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)), axis=1)
    tangents = rng.normal(size=(n, 3))
    return goals, tangents


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = load_robot()
    rng = np.random.default_rng(args.seed)
    p0 = base_arc(robot).end
    plan_head_pose(robot, p0 + [0, 0, 0.3], [0, 0, 1])  # warm-up: imports, caches
    times, refused, errors = [], 0, []
    while len(times) < args.goals:
        goals, tangents = random_goals(rng, p0, args.goals)
        for goal, tangent in zip(goals, tangents):
            start = time.perf_counter()
            plan = plan_head_pose(robot, goal, tangent)
            elapsed = (time.perf_counter() - start) * 1e3
            if not plan.ok:
                refused += 1
                continue
            times.append(elapsed)
            errors.append(plan.discretization.error)
            if len(times) == args.goals:
                break
    t = np.array(times)
    print(f"plan latency over {len(t)} reachable goals (seed {args.seed}; {refused} refused goals redrawn)")
    print("| statistic | ms |")
    print("|---|---|")
    for name, value in (("p50", np.percentile(t, 50)), ("p95", np.percentile(t, 95)), ("mean", t.mean()), ("max", t.max())):
        print(f"| {name} | {value:.3f} |")
    print(f"E_nm median {np.median(errors):.5f}, 90th percentile {np.percentile(errors, 90):.5f}")


if __name__ == "__main__":
    main()
