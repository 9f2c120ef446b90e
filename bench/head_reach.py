"""Head-pose refusals against a generic IK: how many goals refused ``head_unreachable`` the
chain can in fact reach, and what planning costs.

Not a test: `./dev run python bench/head_reach.py [--goals 60] [--seeds 1,2] [--starts 40]`.
Goals as in bench/plan_latency.py (head tip 0.15-0.65 m from P0, upper half space, random
tangent; goals without a backbone are drawn again), planned as the CLI and the planner node do
(the head pose a constraint, 1 mm / 2 deg). Each goal refused ``head_unreachable`` is given to
a generic bounded least-squares IK of the head pose alone over joints 8..16 (the base on its
arc, joint limits from config/robot.yaml, ``--starts`` seeded random starts): "reachable" when
a start puts the head tip within 0.9 mm and the head link within 1.8 deg of the goal.

Prints, per seed: refusals by reason code, the head_unreachable goals the IK reaches, plan
time (wall and CPU) of all goals and CPU time of those whose fit missed the head, and a sha1 of
the joint angles of the plans whose fit met the head (equal before and after a change that only
adds a fallback for the others).
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plan_latency import random_goals  # noqa: E402
from snake_head_planner.curves.backbone import base_arc, build_backbone  # noqa: E402
from snake_head_planner.discretize.modified import ModifiedOptions  # noqa: E402
from snake_head_planner.judge.acceptance import Acceptance  # noqa: E402
from snake_head_planner.model.kinematics import link_frames  # noqa: E402
from snake_head_planner.model.reasons import Refusal  # noqa: E402
from snake_head_planner.model.robot import load_robot  # noqa: E402
from snake_head_planner.motion.plan import PlanOptions, plan_head_pose  # noqa: E402

REACH_TIP = 0.9e-3  # m: reachable with margin under the planner's 1 mm
REACH_ANGLE = np.radians(1.8)  # rad: ... and its 2 deg


def generic_ik(robot, q_base, goal, tangent, rng, starts):
    """Best (tip miss m, angle miss rad) of ``starts`` bounded LSQ fits of joints 8..16."""
    joints = np.arange(robot.n_base_links - 1, robot.n_joints)
    lo, hi = robot.lower_limits[joints], robot.upper_limits[joints]

    def residual(x):
        q = q_base.copy()
        q[joints] = x
        head = link_frames(robot, q)[-1]
        tip = head[:3, 3] + head[:3, 0] * robot.link_lengths[-1]
        return np.concatenate((tip - goal, robot.link_lengths[-1] * (head[:3, 0] - tangent)))

    best = (np.inf, np.inf)
    for _ in range(starts):
        r = least_squares(residual, rng.uniform(lo, hi), bounds=(lo, hi), method="trf").fun
        tip, chord = np.linalg.norm(r[:3]), np.linalg.norm(r[3:]) / robot.link_lengths[-1]
        miss = (float(tip), float(2 * np.arcsin(min(chord / 2, 1.0))))
        if miss[0] <= REACH_TIP and miss[1] <= REACH_ANGLE:
            return miss
        best = min(best, miss)
    return best


def goal_set(robot, seed: int, n: int):
    rng = np.random.default_rng(seed)
    p0 = base_arc(robot).end
    goals = []
    while len(goals) < n:
        for goal, tangent in zip(*random_goals(rng, p0, n)):
            try:
                build_backbone(robot, goal, tangent)
            except (Refusal, ValueError):  # no backbone
                continue
            goals.append((goal, tangent / np.linalg.norm(tangent)))
    return goals[:n]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=60)
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--starts", type=int, default=40)
    args = parser.parse_args()
    robot = load_robot()
    acceptance = Acceptance(robot)
    options = PlanOptions(modified=ModifiedOptions(head_constraint=True))
    p0 = base_arc(robot).end
    plan_head_pose(robot, p0 + [0, 0, 0.3], [0, 0, 1], options, acceptance=acceptance)  # warm-up
    for seed in (int(s) for s in args.seeds.split(",")):
        codes, times, cpu, refused_ms, reachable = collections.Counter(), [], [], [], []
        digest, kept = hashlib.sha1(), 0
        rng = np.random.default_rng(1000 + seed)
        for i, (goal, tangent) in enumerate(goal_set(robot, seed, args.goals)):
            start, start_cpu = time.perf_counter(), time.process_time()
            plan = plan_head_pose(robot, goal, tangent, options, acceptance=acceptance)
            times.append((time.perf_counter() - start) * 1e3)
            cpu.append((time.process_time() - start_cpu) * 1e3)
            codes[str(plan.reason_code) or "ok"] += 1
            m = plan.modified
            if plan.q is not None and (m is None or (m.head_met and getattr(m, "head_search", None) is None)):
                # the normal path met the head: a change that only adds a fallback keeps these bytes
                digest.update(np.asarray(plan.q, dtype=np.float64).tobytes())
                kept += 1
            searched = m is not None and getattr(m, "head_search", None) is not None
            if searched or plan.reason_code == "head_unreachable":
                refused_ms.append(cpu[-1])  # the goals the normal path did not meet
            if plan.reason_code == "head_unreachable":
                miss = generic_ik(robot, plan.q, goal, tangent, rng, args.starts)
                if miss[0] <= REACH_TIP and miss[1] <= REACH_ANGLE:
                    reachable.append((i, plan.head_error * 1e3, np.degrees(plan.head_angle_error)))
        t, c, r = np.array(times), np.array(cpu), np.array(refused_ms)
        print(f"seed {seed}: {args.goals} goals; " + ", ".join(f"{k} {v}" for k, v in sorted(codes.items())))
        print(f"  head_unreachable the generic IK reaches ({args.starts} starts): {len(reachable)} of "
              f"{codes['head_unreachable']}"
              + "".join(f"\n    goal {i}: planner missed by {tip:.2f} mm / {ang:.2f} deg" for i, tip, ang in reachable))
        print(f"  plan wall ms p50 {np.percentile(t, 50):.1f}, p95 {np.percentile(t, 95):.1f}; CPU ms p50 "
              f"{np.percentile(c, 50):.1f}, p95 {np.percentile(c, 95):.1f}, max {c.max():.1f}, "
              f"total {c.sum() / 1e3:.2f} s")
        if r.size:
            print(f"  goals whose fit missed the head ({r.size}): CPU ms p50 {np.percentile(r, 50):.1f}, "
                  f"max {r.max():.1f}, total {r.sum() / 1e3:.2f} s")
        print(f"  sha1 of the {kept} plans whose fit met the head: {digest.hexdigest()}")


if __name__ == "__main__":
    main()
