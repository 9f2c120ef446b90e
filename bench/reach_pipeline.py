"""The trajectory pipeline over many goals, for bench/reach.py (parts ``rest`` and ``pairs``).

Each case is ``trajectory.plan_trajectory(robot, start, position, tangent, config, acceptance=...)``
with one shared acceptance (``config.acceptance(robot)``, the node's 5 mm CoM/ZMP margin), as the
planner node calls it. Goal -> trajectory time is the wall time of that call (perf_counter) and,
beside it, its CPU time (process_time): the machine is shared, so the wall time carries other
processes' load and the CPU time is the planner's own cost.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from snake_head_planner.motion.trajectory import HEAD_PATH, JOINT_SPACE, TrajectoryResult, plan_trajectory


@dataclass(frozen=True)
class Run:
    """One goal through the pipeline: the result, wall and CPU seconds of the call."""

    result: TrajectoryResult
    wall: float
    cpu: float


def random_pairs(goals: list, n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """``n`` random (start, goal) index pairs of distinct goals."""
    out = []
    while len(out) < n:
        i, j = (int(v) for v in rng.choice(len(goals), size=2, replace=False))
        out.append((i, j))
    return out


def plan_pipeline(robot, cases: list, config, desc: str) -> list[Run]:
    """``plan_trajectory`` for every (start MotionState, position (3,) m, tangent (3,)) case."""
    acceptance = config.acceptance(robot)
    runs = []
    for start, position, tangent in tqdm(cases, desc=desc, file=sys.stderr):
        t0, c0 = time.perf_counter(), time.process_time()
        result = plan_trajectory(robot, start, position, tangent, config, acceptance=acceptance)
        runs.append(Run(result, time.perf_counter() - t0, time.process_time() - c0))
    return runs


def _pct(values: np.ndarray, q: float) -> str:
    return f"{np.percentile(values, q):.2f}" if values.size else "-"


def pipeline_table(title: str, runs: list[Run], config) -> None:
    """Print success by motion, refusal codes and goal -> trajectory times (s)."""
    ok = np.array([r.result.ok for r in runs])
    motion = np.array([r.result.motion if r.result.ok else "" for r in runs])
    wall = np.array([r.wall for r in runs])
    cpu = np.array([r.cpu for r in runs])
    print()
    print(f"## {title}: plan_trajectory (head path, then OMPL joint space), budget {config.planning_work} state "
          f"checks (cap {config.planning_time:g} s), seed {config.seed}")
    print(f"trajectory for {ok.sum()} of {len(runs)} = {ok.mean():.1%}")
    print("| motion | goals | share | wall p50 s | wall p95 s | wall max s | CPU p50 s | CPU p95 s |")
    print("|---|---|---|---|---|---|---|---|")
    for name in (HEAD_PATH, JOINT_SPACE):
        sel = motion == name
        print(f"| {name} | {sel.sum()} | {sel.mean():.1%} | {_pct(wall[sel], 50)} | {_pct(wall[sel], 95)} | "
              f"{(f'{wall[sel].max():.2f}' if sel.any() else '-')} | {_pct(cpu[sel], 50)} | {_pct(cpu[sel], 95)} |")
    refused = ~ok
    print(f"| refused | {refused.sum()} | {refused.mean():.1%} | {_pct(wall[refused], 50)} | "
          f"{_pct(wall[refused], 95)} | {(f'{wall[refused].max():.2f}' if refused.any() else '-')} | "
          f"{_pct(cpu[refused], 50)} | {_pct(cpu[refused], 95)} |")
    codes = Counter(str(r.result.reason_code) for r in runs if not r.result.ok)
    if codes:
        print("refusal codes: " + ", ".join(f"{code} {n}" for code, n in codes.most_common()))
        for r in [r for r in runs if not r.result.ok][:3]:
            print(f"  e.g. {r.result.reason_code}: {r.result.reason[:160]}")
    tried = [r for r in runs if r.result.joint_path is not None]
    if tried:
        js = np.array([r.result.joint_path.seconds for r in tried])
        print(f"joint-space planner asked for {len(tried)} goals: its own time p50 {np.percentile(js, 50):.2f} s, "
              f"p95 {np.percentile(js, 95):.2f} s")
        work = np.array([r.result.joint_path.validity_checks for r in tried if r.result.joint_path.ok])
        if work.size:
            rate = work / np.array([r.result.joint_path.seconds for r in tried if r.result.joint_path.ok])
            print(f"  work of its {work.size} paths (state checks): p50 {np.percentile(work, 50):.0f}, "
                  f"p95 {np.percentile(work, 95):.0f}, max {work.max()}; checks/s p50 {np.percentile(rate, 50):.0f}")
        ran_out = Counter(r.result.joint_path.exhausted for r in tried if r.result.joint_path.exhausted)
        if ran_out:
            print("  searches ended by " + ", ".join(f"{name} {n}" for name, n in ran_out.most_common()))
        split = np.array([(r.result.goal_plan.planning_ms / 1e3, r.result.joint_path.seconds,
                           r.result.planning_ms / 1e3)
                          for r in tried if r.result.goal_plan is not None]).reshape(-1, 3)
        rest = split[:, 2] - split[:, 0] - split[:, 1]
        print(f"  wall-time split of the {len(split)} with a goal plan (p50): goal configuration {_pct(split[:, 0], 50)} s, "
              f"joint-space planner {_pct(split[:, 1], 50)} s, the rest (head-path keyframes, the refused head path's "
              f"timing and dense check, the joint path's) {_pct(rest, 50)} s (p95 {_pct(rest, 95)} s)")
    durations = np.array([r.result.trajectory.duration for r in runs if r.result.ok])
    if durations.size:
        print(f"trajectory duration p50 {np.percentile(durations, 50):.1f} s, p95 {np.percentile(durations, 95):.1f} s, "
              f"max {durations.max():.1f} s")
