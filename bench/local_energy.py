"""Local energies of Eq. (23): what the adaptive integration costs and what it changes.

Not a test: `./dev run python bench/local_energy.py [--goals 500] [--seed 0] [--workspace DIR --curves N]`.

* Random goals (as bench/plan_latency.py draws them): time per curve of the single-curve
  discretization (``discretize_curvature_torsion``, energies included) and of the energies
  alone, time per curve of the batched path (``batch_backbone.discretize_batch``), and how far
  the former 8-node Gauss–Legendre rule a link (the samples' own nodes) is from the adaptive
  value: the worst link of each curve, relative.
* ``--workspace DIR`` (a ``snake-head workspace`` run): the threshold study's draw (seed 0, its
  valid set, the first ``--curves`` of it) and its 20 values of log10 E_t; for each, how many
  curves have another first link over E_t (the gate's n_k, threshold_study.gate_key) with the
  8-node energies than with the exact ones, on both rules' threshold ranges.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.batch_backbone import discretize_batch
from snake_head_planner.discretize.discretization import discretize_curvature_torsion, local_energies, sample_backbone
from snake_head_planner.model.robot import load_robot


def random_goals(rng: np.random.Generator, p0: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """bench/plan_latency.py's goals: head tip 0.15–0.65 m from P0, upper half space, random tangent."""
    rho = rng.uniform(0.15, 0.65, n)
    az = rng.uniform(0, 2 * np.pi, n)
    el = rng.uniform(0.05, np.pi / 2, n)
    goals = p0 + rho[:, None] * np.stack((np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)), axis=1)
    return goals, rng.normal(size=(n, 3))


def fixed_rule_energies(samples) -> np.ndarray:
    """(17,) the former local energies: 8-node Gauss–Legendre on each link's arc-length interval."""
    return np.einsum("ln,ln->l", samples.weights, samples.kappa**2 + samples.tau**2)


def random_goal_figures(robot, n_goals: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    p0 = base_arc(robot).end
    backbones = []
    while len(backbones) < n_goals:
        for goal, tangent in zip(*random_goals(rng, p0, n_goals)):
            try:
                backbones.append(build_backbone(robot, goal, tangent))
            except ValueError:  # no backbone for this goal: drawn again
                continue
    backbones = backbones[:n_goals]
    discretize_curvature_torsion(robot, backbones[0])  # warm-up
    disc_ms, disc_cpu, energy_ms, energy_cpu, worst = [], [], [], [], []
    for bb in tqdm(backbones, desc="curves", file=sys.stderr):
        samples = sample_backbone(robot, bb)
        start, cpu = time.perf_counter(), time.process_time()
        ct = discretize_curvature_torsion(robot, bb, samples)
        disc_ms.append((time.perf_counter() - start) * 1e3)
        disc_cpu.append((time.process_time() - cpu) * 1e3)
        start, cpu = time.perf_counter(), time.process_time()
        local_energies(robot, bb, samples)
        energy_ms.append((time.perf_counter() - start) * 1e3)
        energy_cpu.append((time.process_time() - cpu) * 1e3)
        worst.append(np.max(np.abs(fixed_rule_energies(samples) / ct.local_energy - 1.0)))
    ctrl = np.stack([bb.control_points for bb in backbones])
    start, cpu = time.perf_counter(), time.process_time()
    discretize_batch(robot, ctrl)
    batch_us = (time.perf_counter() - start) / len(backbones) * 1e6
    batch_cpu_us = (time.process_time() - cpu) / len(backbones) * 1e6
    worst = np.array(worst)
    print(f"{len(backbones)} random goals (seed {seed})")
    for name, wall, cpu in (("discretize_curvature_torsion", disc_ms, disc_cpu),
                            ("  of which the local energies", energy_ms, energy_cpu)):
        print(f"  {name}: p50 {np.median(wall):.3f} ms, p95 {np.percentile(wall, 95):.3f} ms "
              f"(CPU p50 {np.median(cpu):.3f} ms, p95 {np.percentile(cpu, 95):.3f} ms)")
    print(f"  discretize_batch: {batch_us:.1f} us a curve ({batch_cpu_us:.1f} us CPU)")
    print(f"  8-node rule vs adaptive, worst link of a curve: median {np.median(worst):.3g}, p90 "
          f"{np.percentile(worst, 90):.3g}, max {worst.max():.3g}; curves off by > 1e-4: {np.sum(worst > 1e-4)}")


def gate_figures(robot, workspace: Path, n_curves: int) -> None:
    from snake_head_planner.studies.columnar import read_columns
    from snake_head_planner.studies.threshold_study import N_THRESHOLDS_PAPER, draw_curves, gate_key, threshold_values
    from snake_head_planner.studies.workspace_study import RESULT_FILE

    cols, _ = read_columns(workspace / RESULT_FILE)
    valid = np.flatnonzero(cols["valid_paper"])
    rows = draw_curves(valid, min(n_curves, valid.size), 0)
    exact = cols["local_energy"][rows]
    fixed = np.empty_like(exact)
    for i, r in enumerate(tqdm(rows, desc="8-node energies", file=sys.stderr)):
        bb = build_backbone(robot, cols["goal"][r], cols["tangent"][r])
        fixed[i] = fixed_rule_energies(sample_backbone(robot, bb))
    nb = robot.n_base_links
    print(f"\nthreshold study draw: {rows.size} of {valid.size} valid curves (seed 0) of {workspace}")
    print(f"  largest local energy: exact {exact.max():,.1f} 1/m, 8-node {fixed.max():,.1f} 1/m "
          f"(its curve: exact {exact.max(axis=1)[np.argmax(fixed.max(axis=1))]:,.1f})")
    print("| log10 E_t (exact range) | curves whose first link over E_t changes | log10 E_t (8-node range) | changes |")
    print("|---|---|---|---|")
    grids = [threshold_values(e, nb, N_THRESHOLDS_PAPER) for e in (exact, fixed)]
    for t_exact, t_fixed in zip(*grids):
        counts = []
        for t in (t_exact, t_fixed):
            e_t = 10.0**t
            changed = sum(gate_key(robot, a, e_t) != gate_key(robot, b, e_t) for a, b in zip(exact, fixed))
            counts.append(changed)
        print(f"| {t_exact:.3f} | {counts[0]} ({counts[0] / rows.size:.1%}) | {t_fixed:.3f} | "
              f"{counts[1]} ({counts[1] / rows.size:.1%}) |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workspace", type=Path, default=None, help="a workspace run for the gate figures")
    parser.add_argument("--curves", type=int, default=32_580, help="curves of the threshold study's draw")
    args = parser.parse_args()
    robot = load_robot()
    random_goal_figures(robot, args.goals, args.seed)
    if args.workspace is not None:
        gate_figures(robot, args.workspace, args.curves)


if __name__ == "__main__":
    main()
