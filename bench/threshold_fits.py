"""The threshold study's work (Sec. 3.2) on a subset, SciPy window fit against the compiled one.

Not a test: run on demand, `./dev run python bench/threshold_fits.py [--curves 100] [--seed 0]`.
Each curve runs ``threshold_study.curve_errors`` (one modified fit per distinct n_k over 20
thresholds) with the SciPy twin and with the compiled kernel, interleaved curve by curve, and
the CPU of each is summed (the other kernels, e.g. the arc-length inversion, run in both rows;
with ``SNAKE_HEAD_COMPILED=0`` only the numpy/SciPy row runs: start one such process beside a
default one for the code without any kernel). Goals are bench/plan_latency's distribution, not the study's
workspace grid, and the thresholds span these curves' own local energies (as
``threshold_values`` does for the study's): the ratio, not the absolute time, is what carries
over to the full study (whose CPU is almost all in these fits).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.discretization import discretize_curvature_torsion
from snake_head_planner.discretize.modified import ModifiedOptions, _warm_window_kernel
from snake_head_planner.model import compiled
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot
from snake_head_planner.studies import threshold_study as ts
from snake_head_planner.studies.studies_runner import single_threaded_blas

sys.path.insert(0, os.path.dirname(__file__))
from plan_latency import random_goals  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = load_robot()
    rng = np.random.default_rng(args.seed)
    p0 = base_arc(robot).end
    curves, energies = [], []
    while len(curves) < args.curves:
        for goal, tangent in zip(*random_goals(rng, p0, args.curves)):
            try:
                energies.append(discretize_curvature_torsion(robot, build_backbone(robot, goal, tangent)).local_energy)
            except Refusal:
                continue
            curves.append((goal, tangent))
    curves = curves[: args.curves]
    thresholds = 10.0 ** ts.threshold_values(np.array(energies), robot.n_base_links, ts.N_THRESHOLDS_PAPER)
    solvers = ("scipy", "compiled") if compiled.available("window fit", _warm_window_kernel) else ("scipy",)
    cpu = dict.fromkeys(solvers, 0.0)
    fits = dict.fromkeys(solvers, 0)
    with single_threaded_blas():  # as a study chunk runs
        for goal, tangent in curves:
            for solver in cpu:
                start = time.process_time()
                fits[solver] += ts.curve_errors(robot, goal, tangent, thresholds, ModifiedOptions(solver=solver))[3]
                cpu[solver] += time.process_time() - start
    print(f"{len(curves)} curves x {thresholds.size} thresholds (seed {args.seed}), {fits['scipy']} modified fits")
    for solver in cpu:
        print(f"| {solver} | {cpu[solver]:.2f} s CPU | {cpu[solver] / max(fits[solver], 1) * 1e3:.2f} ms a fit |")
    if "compiled" in cpu:
        ratio = cpu["scipy"] / cpu["compiled"]
        print(f"ratio {ratio:.1f}x; the full study's 14 min 50 s (2 idle cores) scaled by it: {890.0 / ratio:.0f} s")


if __name__ == "__main__":
    main()
