"""Obstacle avoidance (Algorithm 1 and beyond) over seeded random sphere placements.

Not a test: run on demand, `./dev run python bench/avoidance.py [--placements 200] [--seed 0]`.

Each placement: a random reachable goal whose plain plan is valid (head tip 0.25-0.6 m from
P0, upper half space, random tangent), then one sphere (radius 0.02-0.06 m) whose centre is
at a distance rho < r + R from a random point of the initial upper curve between 15 % and 85 %
of its length — the sphere intersects the curve's envelope, and the curve itself when
rho < r. Placements no curve can avoid by construction (the sphere overlaps the base, contains
the goal or reaches the head link, which the goal fixes) are drawn again and counted.
Reported: latency of the whole `plan_head_pose` call per keyframe (p50/p95), success rate
(collision-free d_min > 0 and every validity check passed), degrees and moves used.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from snake_head_planner.avoidance.elevation import Sphere, check_obstacles, segment_clearances
from snake_head_planner.curves import bezier
from snake_head_planner.curves.backbone import base_arc
from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose

ACCEPTANCE: list[Acceptance] = []  # the run's acceptance (built in main)


def random_goal(rng: np.random.Generator, p0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rho, az, el = rng.uniform(0.25, 0.6), rng.uniform(0, 2 * np.pi), rng.uniform(0.1, np.pi / 2)
    goal = p0 + rho * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
    return goal, rng.normal(size=3)


def placements(robot, rng: np.random.Generator, n: int, options: PlanOptions | None = None):
    """Yield (goal, tangent, sphere, plain plan, cuts the curve) for n placements; count redraws."""
    p0 = base_arc(robot).end
    redrawn = Counter()
    made = 0
    while made < n:
        goal, tangent = random_goal(rng, p0)
        plain = plan_head_pose(robot, goal, tangent, options, acceptance=ACCEPTANCE[0])
        if not plain.ok:
            redrawn["goal without a valid plan"] += 1
            continue
        ctrl = plain.backbone.control_points
        u = bezier.parameters_at_arclength(ctrl, np.array([rng.uniform(0.15, 0.85) * plain.backbone.upper.length]))
        point = bezier.evaluate(ctrl, u)[0]
        r = rng.uniform(0.02, 0.06)
        rho = rng.uniform(0.0, r + robot.envelope_radius)
        direction = rng.normal(size=3)
        sphere = Sphere(point + rho * direction / np.linalg.norm(direction), r, 1)
        try:
            check_obstacles(robot, [sphere], plain.goal)
        except Refusal:
            redrawn["sphere overlaps the base or holds the goal"] += 1
            continue
        head = segment_clearances((plain.goal - robot.link_lengths[-1] * plain.tangent)[None], plain.goal[None],
                                  np.array([[*sphere.centre, r]]), robot.envelope_radius).ds
        if head.min() <= 0.0:
            redrawn["sphere reaches the head link"] += 1
            continue
        made += 1
        yield goal, tangent, sphere, plain, rho < r
    print(f"redrawn: {dict(redrawn)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--window", type=int, default=ModifiedOptions.window,
                        help="m0 of the modified discretization (default %(default)s)")
    parser.add_argument("--no-refine", action="store_true", help="modified discretization without the global refit")
    args = parser.parse_args()
    modified = ModifiedOptions(window=args.window, global_refine=not args.no_refine)
    robot = load_robot()
    ACCEPTANCE[:] = [Acceptance(robot)]  # as the planner node: one, with its collision model
    rng = np.random.default_rng(args.seed)
    plan_head_pose(robot, [-0.2, 0.05, 0.4], [1, 0, 0], PlanOptions(obstacles=[Sphere((0, 0, 1), 0.05)]),
                   acceptance=ACCEPTANCE[0])  # warm-up
    rows = []
    failures = Counter()
    plain_ms = []
    for goal, tangent, sphere, plain, cuts in placements(robot, rng, args.placements, PlanOptions(modified=modified)):
        plain_ms.append(plain.planning_ms)
        start, cpu = time.perf_counter(), time.process_time()
        plan = plan_head_pose(robot, goal, tangent, PlanOptions(obstacles=[sphere], modified=modified),
                              acceptance=ACCEPTANCE[0])
        ms = (time.perf_counter() - start) * 1e3
        cpu_ms = (time.process_time() - cpu) * 1e3
        av = plan.avoidance
        rows.append((ms, cpu_ms, plan.ok, cuts, av.degree, av.iterations, av.rounds, plan.min_obstacle_distance,
                     float(plain.min_obstacle_distance if plain.min_obstacle_distance is not None else np.nan)))
        if not plan.ok:
            failures[str(plan.reason_code)] += 1
    ms, cpu_ms, ok, cuts, degree, moves, rounds, d_min, _ = (np.array(c) for c in zip(*rows))
    print(f"{len(rows)} placements (seed {args.seed}); {int(cuts.sum())} spheres cut the curve itself")
    print("| population | placements | success | p50 ms | p95 ms | mean ms | max ms | CPU p50 ms | CPU p95 ms |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, mask in (("all", np.ones_like(ok)), ("envelope only (r <= rho < r + R)", ~cuts),
                       ("curve cut (rho < r)", cuts)):
        if mask.sum() == 0:
            continue
        t = ms[mask]
        print(f"| {name} | {int(mask.sum())} | {ok[mask].mean() * 100:.1f} % | {np.percentile(t, 50):.1f} | "
              f"{np.percentile(t, 95):.1f} | {t.mean():.1f} | {t.max():.1f} | {np.percentile(cpu_ms[mask], 50):.1f} | "
              f"{np.percentile(cpu_ms[mask], 95):.1f} |")
    print(f"degrees used: {dict(sorted(Counter(degree.tolist()).items()))}; moves p50 {np.median(moves):.0f}, "
          f"max {moves.max()}; discretizations p50 {np.median(rounds):.0f}, max {rounds.max()}")
    print(f"the same goals planned without the sphere: p50 {np.percentile(plain_ms, 50):.1f} ms, "
          f"p95 {np.percentile(plain_ms, 95):.1f} ms (modified window {args.window}, refit {not args.no_refine})")
    print(f"d_min of the successes: min {d_min[ok].min() * 1e3:.2f} mm, median {np.median(d_min[ok]) * 1e3:.2f} mm")
    if failures:
        print(f"failures by reason: {dict(failures)}")


if __name__ == "__main__":
    main()
