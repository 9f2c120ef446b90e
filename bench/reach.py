"""Reach: fast vs full state validity, OMPL joint-space paths, the trajectory pipeline, the sim.

Not a test: `./dev run python bench/reach.py [--parts validity,ompl,compare,rest,pairs,track]
[--goals 200] [--pairs 200] [--track 50] [--upper-friction MU] [--seed 0] [--planning-work 80000]
[--planning-time 30] [--compare 30]
[--planners RRTConnect,BKPIECE1,LBKPIECE1,KPIECE1,RRT] [--resolution 0.005]`.

Goals (seeded): head tip 0.3-0.72 m from P0 = `backbone.base_arc(robot).end` (upper half space),
random tangents, kept when `plan_head_pose` calls them valid with the trajectory's acceptance
(`TrajectoryConfig().acceptance(robot)`: limits, self-collision, ground, CoM 5 mm inside the
support, the planner node's margin).

Parts (`--parts`, default all; each prints its own table):
- validity: per-state validity time, fast (one state a call, and `valid_many` batches as the
  motion validators use it) vs `validity.check_configuration`, on states sampled
  as in test/test_fast_validity.py (around rest, curled, anything), split by the answer;
- ompl: `joint_space.plan_joint_motion` alone from rest over all goals (no time scaling);
- compare: a planner comparison on the first `--compare` goals;
- rest: the whole pipeline, `trajectory.plan_trajectory` from `rest_state` (head path first,
  the OMPL joint-space fallback when it is refused): success, motion, refusal codes,
  goal -> trajectory time;
- pairs: the same between `--pairs` random valid -> valid pairs (start: a goal's configuration
  at rest);
- track (needs rest or pairs): the first `--track` from-rest (and pair) trajectories run in the
  sim core (`bench/reach_track.py`): base slide, sim ZMP / contact CoP margins, final head tip
  error, ground clearance, the friction model's predicted slip against the measured one;
  ``--upper-friction 0`` (a diagnosis) makes the upper part frictionless in
  the sim, which shows what drives the base slide.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from tqdm import tqdm

from reach_pipeline import pipeline_table, plan_pipeline, random_pairs
from reach_track import track_table, track_trajectories
from snake_head_planner.curves.backbone import base_arc
from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.judge import collision, validity
from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.judge.joint_checks import motion_checks
from snake_head_planner.model.robot import load_robot
from snake_head_planner.motion.joint_space import (
    DEFAULT_PLANNER,
    DEFAULT_PLANNING_TIME,
    DEFAULT_PLANNING_WORK,
    DEFAULT_RESOLUTION,
    plan_joint_motion,
)
from snake_head_planner.motion.plan import plan_head_pose
from snake_head_planner.motion.replan import rest_state
from snake_head_planner.motion.timing import MotionState
from snake_head_planner.motion.trajectory import TrajectoryConfig, plan_trajectory

COM_MARGIN = TrajectoryConfig().zmp_margin  # m, the node's margin (config/planner.yaml zmp_margin)
PARTS = ("validity", "ompl", "compare", "rest", "pairs", "track")


def random_goals(robot, rng, n):
    """(position, tangent, plan) of n goals valid by plan_head_pose with the trajectory's
    options and acceptance (the head pose within the node's tolerances, the CoM the node's margin
    inside the support), and how many were drawn."""
    p0 = base_arc(robot).end
    config = TrajectoryConfig()
    acceptance = config.acceptance(robot)
    out, drawn = [], 0
    with tqdm(total=n, desc="goals", file=sys.stderr) as bar:
        while len(out) < n:
            drawn += 1
            rho, az, el = rng.uniform(0.3, 0.72), rng.uniform(0, 2 * np.pi), rng.uniform(0.05, np.pi / 2)
            goal = p0 + rho * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
            tangent = rng.normal(size=3)
            tangent /= np.linalg.norm(tangent)
            plan = plan_head_pose(robot, goal, tangent, config.plan_options, acceptance=acceptance)
            if plan.ok:
                out.append((goal, tangent, plan))
                bar.update()
    return out, drawn


def validity_timing(robot, rng, n=3000):
    rest = rest_joint_positions(robot)
    q = np.tile(rest, (n, 1))
    k = n // 3
    q[:k, 7:] += rng.uniform(-1, 1, (k, 9)) * rng.uniform(0, 1, (k, 1)) ** 2 * 1.7
    q[k : 2 * k, 7:] = rng.uniform(-1, 1, (k, 9)) * robot.upper_limits[7:]
    q[2 * k :, 7:] += rng.uniform(-1, 1, (n - 2 * k, 9)) * 0.6
    fast = FastValidity(robot, com_margin=0.0)
    model = collision.SelfCollisionModel(robot)
    for row in q[:50]:  # warm-up: caches, imports
        fast.is_valid(row)
    t_fast, t_full, answer = [], [], []
    for row in tqdm(q, desc="validity timing", file=sys.stderr):
        t0 = time.process_time()
        ok = fast.is_valid(row)
        t1 = time.process_time()
        full = validity.check_configuration(robot, row, model=model).valid
        t2 = time.process_time()
        if ok and not full:
            raise SystemExit(f"fast check called a refused state valid: {row.tolist()}")
        t_fast.append(t1 - t0)
        t_full.append(t2 - t1)
        answer.append(full)
    t_fast, t_full, answer = np.array(t_fast) * 1e6, np.array(t_full) * 1e6, np.array(answer)
    print(f"## per-state validity (CPU time, {n} states, {answer.mean():.0%} valid)")
    print("| states | fast mean us | full mean us | speed-up |")
    print("|---|---|---|---|")
    for name, sel in (("valid", answer), ("refused", ~answer), ("all", np.ones_like(answer))):
        print(f"| {name} ({sel.sum()}) | {t_fast[sel].mean():.1f} | {t_full[sel].mean():.1f} | "
              f"{t_full[sel].mean() / t_fast[sel].mean():.1f}x |")
    # the motion validators' form: an edge's states in batches (joint_checks.segment_valid)
    for size in (8, 64, 256):
        t0 = time.process_time()
        batched = np.concatenate([fast.valid_many(q[lo : lo + size]) for lo in range(0, n, size)])
        per_state = (time.process_time() - t0) / n * 1e6
        if np.any(batched != np.array([fast.is_valid(row) for row in q])):
            raise SystemExit("valid_many disagrees with is_valid")
        print(f"| all, batches of {size} (valid_many) | {per_state:.1f} | {t_full.mean():.1f} | "
              f"{t_full.mean() / per_state:.1f}x |")


def plan_all(robot, goals, planner, args, desc):
    rest = rest_state(robot)
    checks = motion_checks(TrajectoryConfig().acceptance(robot))
    rows = []
    for i, (_, _, plan) in enumerate(tqdm(goals, desc=desc, file=sys.stderr)):
        path, info = plan_joint_motion(robot, rest.q, plan.q, checks, planning_time=args.planning_time,
                                       seed=args.seed + i, planner=planner, resolution=args.resolution,
                                       planning_work=args.planning_work)
        rows.append((info.ok, info.seconds, info.validity_checks, 0 if path is None else len(path)))
    ok = np.array([r[0] for r in rows])
    sec = np.array([r[1] for r in rows])
    return ok, sec, np.array([r[2] for r in rows]), np.array([r[3] for r in rows])


def ompl_from_rest(robot, goals, drawn, args) -> None:
    """Part "ompl": the joint-space planner alone from rest, and the head path beside it."""
    rest = rest_state(robot)
    head_ok = np.array([plan_trajectory(robot, rest, g, t, TrajectoryConfig(joint_space=False)).ok
                        for g, t, _ in tqdm(goals, desc="head path from rest", file=sys.stderr)])
    ok, sec, checks, waypoints = plan_all(robot, goals, DEFAULT_PLANNER, args, "joint space from rest")
    print()
    print(f"## OMPL alone from rest: {len(goals)} goals valid by plan_head_pose with a {COM_MARGIN * 1e3:g} mm "
          f"CoM margin (of {drawn} drawn), seed {args.seed}, "
          f"budget {args.planning_work} state checks (cap {args.planning_time:g} s), "
          f"resolution {args.resolution * 1e3:g} mm")
    print("| motion | success | time p50 s | time p95 s | time max s |")
    print("|---|---|---|---|---|")
    print(f"| head path only (plan_trajectory, joint_space=False) | {head_ok.mean():.1%} | | | |")
    p50, p95, top = (np.percentile(sec[ok], 50), np.percentile(sec[ok], 95), sec[ok].max()) if ok.any() else (np.nan,) * 3
    print(f"| joint space ({DEFAULT_PLANNER}, plan_joint_motion) | {ok.mean():.1%} | {p50:.2f} | {p95:.2f} | {top:.2f} |")
    print(f"| head path or joint space | {(ok | head_ok).mean():.1%} | | | |")
    if ok.any():
        print(f"validity checks per plan: median {np.median(checks):.0f}; waypoints median {np.median(waypoints[ok]):.0f}; "
              f"straight segments only (3 waypoints): {np.mean(waypoints[ok] == 3):.0%} of the paths")


def planner_comparison(robot, goals, args) -> None:
    """Part "compare": OMPL planners on the first ``--compare`` goals."""
    sub = goals[: args.compare]
    print()
    print(f"## planner comparison, first {len(sub)} goals, budget {args.planning_work} state checks "
          f"(cap {args.planning_time:g} s)")
    print("| planner | success | time p50 s | time p95 s | checks median |")
    print("|---|---|---|---|---|")
    for name in args.planners.split(","):
        ok, sec, checks, _ = plan_all(robot, sub, name, args, name)
        p50 = np.percentile(sec[ok], 50) if ok.any() else float("nan")
        p95 = np.percentile(sec[ok], 95) if ok.any() else float("nan")
        print(f"| {name} | {ok.mean():.1%} | {p50:.2f} | {p95:.2f} | {np.median(checks):.0f} |")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated subset of {','.join(PARTS)}")
    parser.add_argument("--goals", type=int, default=200, help="seeded statically valid goals")
    parser.add_argument("--pairs", type=int, default=200, help="random valid -> valid pairs (part pairs)")
    parser.add_argument("--track", type=int, default=50, help="from-rest trajectories run in the sim (part track)")
    parser.add_argument("--upper-friction", type=float, default=None,
                        help="diagnosis of the base slide: friction coefficient of links 8-17 in the sim (part track)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planning-work", type=int, default=DEFAULT_PLANNING_WORK,
                        help="state checks, the joint-space budget")
    parser.add_argument("--planning-time", type=float, default=DEFAULT_PLANNING_TIME,
                        help="s, the joint-space planner's wall-clock safety cap")
    parser.add_argument("--resolution", type=float, default=DEFAULT_RESOLUTION, help="m (joint_space)")
    parser.add_argument("--compare", type=int, default=30, help="goals for the planner comparison (0: none)")
    parser.add_argument("--planners", default="RRTConnect,BKPIECE1,LBKPIECE1,KPIECE1,RRT")
    args = parser.parse_args(argv)
    parts = [p for p in args.parts.split(",") if p]
    bad = sorted(set(parts) - set(PARTS))
    if bad:
        parser.error(f"unknown part(s) {','.join(bad)}; choose from {','.join(PARTS)}")
    if "track" in parts and not {"rest", "pairs"} & set(parts):
        parser.error("part track runs the from-rest or pair trajectories: add rest or pairs to --parts")
    if (min(args.goals, args.pairs, args.track) < 0 or args.goals < 2 or args.planning_time <= 0
            or args.planning_work < 1):
        parser.error("--goals must be >= 2, --pairs and --track >= 0, --planning-time > 0, --planning-work >= 1")
    args.parts = parts
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    robot = load_robot()
    # One generator per purpose: a part run alone sees the same goals and pairs as in a full run.
    if "validity" in args.parts:
        validity_timing(robot, np.random.default_rng([args.seed, 1]))
    if set(args.parts) == {"validity"}:
        return
    goals, drawn = random_goals(robot, np.random.default_rng([args.seed, 0]), args.goals)
    print(f"\ngoals: {len(goals)} valid of {drawn} drawn (seed {args.seed})")
    if "ompl" in args.parts:
        ompl_from_rest(robot, goals, drawn, args)
    if "compare" in args.parts and args.compare > 0:
        planner_comparison(robot, goals, args)
    config = TrajectoryConfig(planning_time=args.planning_time, planning_work=args.planning_work,
                              resolution=args.resolution)
    if "rest" in args.parts:
        rest = rest_state(robot)
        runs = plan_pipeline(robot, [(rest, g, t) for g, t, _ in goals], config, "pipeline from rest")
        pipeline_table(f"from rest, {len(goals)} goals", runs, config)
        if "track" in args.parts and args.track > 0:
            done = [(r.result.trajectory, g) for r, (g, _, _) in zip(runs, goals) if r.result.ok]
            tracked = track_trajectories(robot, done[: args.track], args.upper_friction)
            track_table(robot, tracked, len(done), args.upper_friction)
    if "pairs" in args.parts and args.pairs > 0:
        pairs = random_pairs(goals, args.pairs, np.random.default_rng([args.seed, 2]))
        cases = [(MotionState.at_rest(goals[i][2].q), goals[j][0], goals[j][1]) for i, j in pairs]
        runs = plan_pipeline(robot, cases, config, "pipeline valid -> valid")
        pipeline_table(f"valid -> valid, {len(cases)} random pairs of the goals", runs, config)
        if "track" in args.parts and args.track > 0:
            done = [(r.result.trajectory, cases[k][1]) for k, r in enumerate(runs) if r.result.ok]
            tracked = track_trajectories(robot, done[: args.track], args.upper_friction)
            track_table(robot, tracked, len(done), args.upper_friction, "valid -> valid")


if __name__ == "__main__":
    main()
