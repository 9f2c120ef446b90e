"""The modified method's window fit: compiled kernel (window_kernel) against its SciPy twin.

Not a test: run on demand, `./dev run python bench/window_fit.py [--goals 1000] [--seed 0]`.
For each seeded goal (bench/plan_latency's distribution) the whole modified discretization is
run three times, interleaved: SciPy (the reference), the compiled kernel, and SciPy from a start
moved by 1e-15 (relative) — SciPy's own reproducibility, the floor any agreement can reach.
Reports how often E_nm (s(t_m)) agrees within 1e-9 relative and the joints on a limit are the
same, the largest differences, the CPU time of each path, and the kernel's cold start (compile
into an empty cache) and warm start (load from the cache) in fresh processes.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.optimize import least_squares

from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize import modified
from snake_head_planner.discretize.discretization import sample_backbone
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot

sys.path.insert(0, os.path.dirname(__file__))
from plan_latency import random_goals  # noqa: E402

_START = ("import time; t, c = time.perf_counter(), time.process_time(); "
          "from snake_head_planner.discretize import modified; "
          "modified._warm_window_kernel(); print(time.perf_counter() - t, time.process_time() - c)")


def start_times() -> tuple[list[float], list[float]]:
    """([wall s, CPU s] to compile the kernel into an empty cache, [wall s, CPU s] to load it
    from that cache), each in a fresh process (imports included)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cold, warm = ([float(v) for v in subprocess.run([sys.executable, "-c", _START], env=env, check=True,
                                                        capture_output=True, text=True).stdout.split()]
                      for _ in range(2))
    return cold, warm


def nudged_least_squares(fun, x0, **kw):
    lower, upper = kw["bounds"]
    return least_squares(fun, np.clip(x0 * (1 + 1e-15), lower, upper), **kw)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cold, warm = start_times()
    print(f"kernel start in a fresh process (wall / CPU): compile into an empty cache {cold[0]:.1f} / {cold[1]:.1f} s, "
          f"load from that cache {warm[0]:.2f} / {warm[1]:.2f} s")
    robot = load_robot()
    rng = np.random.default_rng(args.seed)
    p0 = base_arc(robot).end
    modified._warm_window_kernel()
    rows, cpu = [], {"scipy": [], "compiled": []}
    reference_ls = modified.least_squares
    while len(rows) < args.goals:
        for goal, tangent in zip(*random_goals(rng, p0, args.goals)):
            if len(rows) == args.goals:
                break
            try:
                bb = build_backbone(robot, goal, tangent)
            except Refusal:
                continue
            samples = sample_backbone(robot, bb)
            out = {}
            for name in ("scipy", "compiled", "nudged"):
                modified.least_squares = nudged_least_squares if name == "nudged" else reference_ls
                start = time.process_time()
                out[name] = modified.discretize_modified(robot, bb, samples, modified.ModifiedOptions(
                    solver="compiled" if name == "compiled" else "scipy"))[1]
                if name in cpu:
                    cpu[name].append(time.process_time() - start)
            modified.least_squares = reference_ls
            ref = out["scipy"]
            rows.append([abs(out[k].error_stm - ref.error_stm) / ref.error_stm for k in ("compiled", "nudged")]
                        + [out[k].at_limit == ref.at_limit for k in ("compiled", "nudged")]
                        + [out["compiled"].error_stm - ref.error_stm])
    r = np.array(rows, dtype=float)
    n = r.shape[0]
    print(f"{n} goals (seed {args.seed}), the whole modified discretization, default options")
    print("| against SciPy | E_nm within 1e-9 rel | same joints at a limit | largest E_nm difference (rel) |")
    print("|---|---|---|---|")
    for k, name in enumerate(("compiled kernel", "SciPy from x0 (1 + 1e-15)")):
        print(f"| {name} | {int((r[:, k] <= 1e-9).sum())} / {n} | {int(r[:, 2 + k].sum())} / {n} "
              f"| {r[:, k].max():.3g} |")
    worse = r[:, 4] > 0
    print(f"compiled E_nm above SciPy's where they differ by > 1e-9: {int((worse & (r[:, 0] > 1e-9)).sum())}, "
          f"below: {int((~worse & (r[:, 0] > 1e-9)).sum())}")
    s, c = np.array(cpu["scipy"]) * 1e3, np.array(cpu["compiled"]) * 1e3
    print(f"CPU a discretization: SciPy p50 {np.median(s):.2f} ms / p95 {np.percentile(s, 95):.2f}, compiled p50 "
          f"{np.median(c):.2f} ms / p95 {np.percentile(c, 95):.2f}; total ratio {s.sum() / c.sum():.1f}x")


if __name__ == "__main__":
    main()
