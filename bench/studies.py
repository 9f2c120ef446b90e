"""Speed of the Section 3 studies: the batched workspace and the deduplicated threshold study
against naive per-curve / per-sample loops, and the same chunks on a Dask LocalCluster of 1
and 2 workers.

Not a test: run on demand, e.g.
    ./dev run python bench/studies.py                       # full size: 314,160 curves, 651,600 samples
    ./dev run python bench/studies.py --n0 2000 --curves 2000 --scaling-n0 1000
Every full run writes its results under --out (default /tmp/snake_head_studies) and resumes
from its chunks when started again with the same settings (pass --fresh to time it anew).
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import time
from pathlib import Path

import numpy as np

from snake_head_planner.curves.backbone import build_backbone
from snake_head_planner.discretize import batch_backbone as bb
from snake_head_planner.discretize.discretization import discretize_curvature_torsion, sample_backbone
from snake_head_planner.discretize.modified import discretize_modified
from snake_head_planner.judge.validity import check_configuration
from snake_head_planner.model.config import default_robot_file
from snake_head_planner.model.memory import keep_freed_memory
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot
from snake_head_planner.studies import threshold_study as ts, workspace as ws, workspace_study
from snake_head_planner.studies.columnar import read_columns
from snake_head_planner.studies.studies_runner import single_threaded_blas
from snake_head_planner.studies.study_readings import READINGS, modified_options


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and of its finished children (worker processes), s."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def cpu_breakdown(robot, n0: int, n1: int, count: int = 20_000, chunk: int = 2000) -> dict:
    """CPU ms per curve of the batched stages (solve, discretize, check) over the study's first
    ``count`` curves in chunks of ``chunk``, run as a study chunk runs (one BLAS thread, malloc
    keeping freed memory)."""
    keep_freed_memory()
    spent = {"solve": 0.0, "discretize": 0.0, "check": 0.0}
    model = ws.SelfCollisionModel(robot)
    with single_threaded_blas():
        ws.workspace_chunk(robot, n0, n1, np.arange(min(200, count)), model=model)  # warm caches and imports
        for lo in range(0, count, chunk):
            t0 = time.process_time()
            goals, tangents = ws.curve_goals(robot, n0, n1, np.arange(lo, min(lo + chunk, count)))
            lam, status = bb.solve_lambdas(robot, goals, tangents)
            t1 = time.process_time()
            ok = status == bb.SOLVED
            disc = bb.discretize_batch(robot, bb.upper_control_points(robot, goals[ok], tangents[ok], lam[ok]))
            t2 = time.process_time()
            ws.check_curves(robot, disc.q, disc.frames, model)
            t3 = time.process_time()
            for name, dt in zip(spent, (t1 - t0, t2 - t1, t3 - t2)):
                spent[name] += dt
    return {name: 1000.0 * dt / count for name, dt in spent.items()}


def naive_workspace(robot, n0: int, n1: int, count: int) -> float:
    """Seconds per curve of the per-goal path: build_backbone + curvature-torsion +
    check_configuration, over the study's first ``count`` curves."""
    goals, tangents = ws.curve_goals(robot, n0, n1, np.arange(count))
    start = time.perf_counter()
    for goal, tangent in zip(goals, tangents):
        try:
            disc = discretize_curvature_torsion(robot, build_backbone(robot, goal, tangent))
        except Refusal:
            continue
        check_configuration(robot, disc.q)
    return (time.perf_counter() - start) / count


def naive_threshold(robot, cols: dict, rows: np.ndarray, log10_t: np.ndarray, samples: int,
                    reading: str = "default") -> float:
    """Seconds per sample of one modified discretization (of ``reading``) per (curve, threshold), no dedup."""
    start = time.perf_counter()
    done = 0
    for r in rows:
        backbone = build_backbone(robot, cols["goal"][r], cols["tangent"][r])
        smp = sample_backbone(robot, backbone)
        for t in log10_t:
            discretize_modified(robot, backbone, smp, modified_options(reading, 10.0**t))
            done += 1
            if done >= samples:
                return (time.perf_counter() - start) / done
    return (time.perf_counter() - start) / max(done, 1)


def _earlier_seconds(folder: Path) -> float | None:
    """``seconds`` of an earlier run's summary.json in ``folder`` (the run that computed the
    chunks a resumed run only reads back)."""
    try:
        return float(json.loads((folder / "summary.json").read_text())["seconds"])
    except (OSError, ValueError, KeyError):
        return None


def _timed(summary: dict, earlier: float | None) -> tuple[float, str]:
    if summary["chunks_resumed"] == summary["chunks"] and earlier is not None:
        return earlier, " (all chunks resumed: time of the run that computed them)"
    if summary["chunks_resumed"]:
        return summary["seconds"], f" ({summary['chunks_resumed']} chunks resumed: a partial timing)"
    return summary["seconds"], ""


def scaling(text: str, n0: int, out: Path) -> dict:
    """Wall time of the same workspace chunks on a LocalCluster of 1 and of 2 workers."""
    from dask.distributed import Client, LocalCluster

    times = {}
    for workers in (1, 2):
        target = out / f"scaling_{workers}"
        shutil.rmtree(target, ignore_errors=True)
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
            with Client(cl) as client:
                client.run(lambda: __import__("snake_head_planner.studies.workspace"))  # warm imports
                start = time.perf_counter()
                workspace_study.run_workspace(text, target, n0=n0, scheduler=cl.scheduler_address,
                                              progress=False, plots=False)
                times[workers] = time.perf_counter() - start
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n0", type=int, default=ws.N0_PAPER)
    parser.add_argument("--n1", type=int, default=ws.N1_PAPER)
    parser.add_argument("--curves", type=int, default=ts.N_CURVES_PAPER)
    parser.add_argument("--thresholds", type=int, default=ts.N_THRESHOLDS_PAPER)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--naive", type=int, default=500, help="curves (and samples) of the naive loops")
    parser.add_argument("--scaling-n0", type=int, default=2000, help="grid of the LocalCluster 1 vs 2 run")
    parser.add_argument("--skip-threshold", action="store_true")
    parser.add_argument("--reading", choices=READINGS, default="default", help="the threshold study's reading")
    parser.add_argument("--out", type=Path, default=Path("/tmp/snake_head_studies"))
    parser.add_argument("--fresh", action="store_true", help="remove earlier results under --out first")
    args = parser.parse_args()
    if args.fresh:
        shutil.rmtree(args.out, ignore_errors=True)
    text = default_robot_file().read_text()
    robot = load_robot()
    n = args.n0 * args.n1
    print(f"workspace study: n0 = {args.n0:,}, n1 = {args.n1} -> {n:,} curves, {args.workers} workers")
    earlier = _earlier_seconds(args.out / "workspace")
    cpu0 = cpu_seconds()
    s = workspace_study.run_workspace(text, args.out / "workspace", n0=args.n0, n1=args.n1, workers=args.workers,
                                      overwrite=True)
    cpu = cpu_seconds() - cpu0
    print(f"workspace: {s['seconds']:.1f} s wall, {cpu:.1f} s CPU (this process and its workers; "
          f"{s['chunks_resumed']} of {s['chunks']} chunks resumed)")
    stages = cpu_breakdown(robot, args.n0, args.n1, min(20_000, n))
    print("CPU a curve, one process: " + ", ".join(f"{k} {v:.3f} ms" for k, v in stages.items())
          + f", total {sum(stages.values()):.3f} ms -> {sum(stages.values()) * n / 1000:.0f} s of CPU for {n:,} curves")
    per_curve = naive_workspace(robot, args.n0, args.n1, args.naive)
    rows = [("workspace (both condition sets)", *_timed(s, earlier), per_curve * n, n)]
    summary = {"workspace": {k: s[k] for k in ("n_curves", "n_valid", "valid_fraction", "hull_volume",
                                                 "hull_volume_goals", "n_valid_by_conditions", "seconds")}}
    summary["workspace"].update(cpu_seconds=cpu, cpu_ms_per_curve=stages)
    full = workspace_study.summarize(text,
                                     read_columns(args.out / "workspace" / workspace_study.RESULT_FILE)[0], "full")
    summary["workspace_full"] = {k: full[k] for k in ("n_valid", "valid_fraction", "hull_volume")}
    if not args.skip_threshold:
        k = args.curves * args.thresholds
        print(f"threshold study: {args.curves:,} curves x {args.thresholds} thresholds = {k:,} samples")
        earlier = _earlier_seconds(args.out / "threshold")
        t = ts.run_threshold_study(text, args.out / "workspace", args.out / "threshold", n_curves=args.curves,
                                   n_thresholds=args.thresholds, reading=args.reading, workers=args.workers,
                                   overwrite=True)
        cols = read_columns(args.out / "workspace" / workspace_study.RESULT_FILE)[0]
        res = read_columns(args.out / "threshold" / ts.result_file(args.reading))[0]
        idx = np.searchsorted(cols["curve"], res["curve"][: args.naive])
        log10_t = np.array([c["log10_threshold"] for c in t["per_threshold"]])
        per_sample = naive_threshold(robot, cols, idx, log10_t, args.naive, args.reading)
        rows.append((f"threshold study ({args.reading} reading)", *_timed(t, earlier), per_sample * k, k))
        summary["threshold"] = {"n_fits": t["n_fits"], "fits_per_curve": t["n_fits"] / args.curves,
                                "threshold_range": t["threshold_range"], "claims": t["claims"],
                                "seconds": t["seconds"]}
    print(f"\n| study | items | batched/deduplicated, {args.workers} workers | naive loop (first {args.naive}, "
          f"extrapolated, 1 process) | speed-up |")
    print("|---|---|---|---|---|")
    for name, fast, note, slow, items in rows:
        print(f"| {name} | {items:,} | {fast:.1f} s{note} | {slow:.0f} s | {slow / fast:.1f}x |")
    times = scaling(text, args.scaling_n0, args.out)
    print(f"\nLocalCluster, same {args.scaling_n0 * args.n1:,}-curve chunks: 1 worker {times[1]:.1f} s, "
          f"2 workers {times[2]:.1f} s, speed-up {times[1] / times[2]:.2f}x")
    summary["scaling"] = {"curves": args.scaling_n0 * args.n1, "seconds": times}
    print("\n" + json.dumps(summary, indent=1, default=float))


if __name__ == "__main__":
    main()
