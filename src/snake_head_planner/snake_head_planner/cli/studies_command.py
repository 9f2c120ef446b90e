"""``snake-head workspace`` and ``snake-head threshold-study``: the paper's Section 3 studies.

Both run their chunks in this process (``--workers 1``), on local processes (``--workers N``),
on an embedded Dask LocalCluster (``--scheduler local``) or on an existing Dask cluster
(``--scheduler tcp://HOST:PORT``); a run stopped half way resumes from the chunks in ``--out``.
Results: Parquet per curve, ``summary.json``, PNG figures, and the SPEC §5 JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from snake_head_planner.cli.plan_command import CommandError
from snake_head_planner.model.config import default_robot_file, read_text_file
from snake_head_planner.model.robot import robot_from_dict
from snake_head_planner.studies.studies_runner import LOCAL, StudyError, check_scheduler
from snake_head_planner.studies.study_readings import READINGS

MAX_WORKERS = 256
MAX_THRESHOLDS = 1000
MAX_STUDY_CURVES = 50_000_000
MODIFIED_SAMPLE = 1000  # curves of the workspace's modified-heads sample: ~40 s of CPU in the default reading


def _scheduler(text: str) -> str:
    try:
        return check_scheduler(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _common(p: argparse.ArgumentParser, out: str) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: the CPUs of this machine; 1 = in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDR", type=_scheduler,
                   help=f"run the chunks on a Dask cluster: a scheduler address (tcp://host:8786), or "
                        f"'{LOCAL}' for an embedded LocalCluster of --workers processes")
    p.add_argument("--dashboard", default=None, metavar="HOST:PORT",
                   help=f"serve the Dask dashboard of --scheduler {LOCAL} there, e.g. 127.0.0.1:8787 (default: none)")
    p.add_argument("--out", type=Path, default=None, help=f"output folder (default {out})")
    p.add_argument("--overwrite", action="store_true", help="replace another study's results in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--robot", type=Path, default=None, help="robot description (default config/robot.yaml)")
    p.add_argument("--json", action="store_true", help="print the SPEC §5 JSON object")
    p.add_argument("--reading", choices=READINGS, default="default",
                   help="the modified method's reading of Sec. 2.3.2: default = the planner's (head pulls, a "
                        "global refit), paper = Eq. (24) alone (default %(default)s)")


def add_workspace_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("workspace", help="the Sec. 3.1 workspace study (Bézier method or the spiral baseline)",
                       description="Bézier: n0 goal points in the hemisphere of radius r0 around P0, n1 end "
                                   "tangents each; solve, discretize and check every curve; count the valid ones "
                                   "and the convex-hull volume of their head points. Spiral: the predefined spiral "
                                   "curve's head trajectory (Eqs. 43-46) and its hull.")
    p.add_argument("--method", choices=("bezier", "spiral"), default="bezier")
    p.add_argument("--n0", type=int, default=15_708, help="grid points in the hemisphere (default %(default)s)")
    p.add_argument("--n1", type=int, default=20, help="tangent directions per grid point (default %(default)s)")
    p.add_argument("--centre", nargs=3, type=float, default=None, metavar=("X", "Y", "Z"),
                   help="centre of the hemisphere, m (default P0, the base arc's end; the paper prints "
                        "P0 = -0.2051 0.0066 0, which in this frame is the base arc's centre)")
    p.add_argument("--conditions", choices=("paper", "full"), default="paper",
                   help="paper: the paper's three conditions; full: plus joint limits and the planner's support "
                        "polygon and ground check (both are computed and stored either way)")
    p.add_argument("--modified-sample", type=int, default=MODIFIED_SAMPLE, metavar="M",
                   help="solved curves (seeded draw) also discretized by the modified method of --reading, "
                        "for the sensitivity table's modified heads; 0 = none (default %(default)s)")
    _common(p, "studies/workspace, studies/spiral for --method spiral")
    p.set_defaults(func=run_workspace_command)


def add_threshold_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("threshold-study", help="the Sec. 3.2 threshold vs discretization error study (Fig. 17)",
                       description="Draw curves from a workspace run's valid set, discretize each with the modified "
                                   "method at K thresholds log10 E_t, and report E_nm per threshold.")
    p.add_argument("--curves", type=int, default=32_580, help="curves drawn from the valid set (default %(default)s)")
    p.add_argument("--thresholds", type=int, default=20, help="values of log10 E_t (default %(default)s)")
    p.add_argument("--workspace", type=Path, default=Path("studies/workspace"),
                   help="folder of a `snake-head workspace` run (default %(default)s)")
    p.add_argument("--conditions", choices=("paper", "full"), default="paper", help="which valid set to draw from")
    p.add_argument("--seed", type=int, default=0, help="seed of the draw (default %(default)s)")
    _common(p, "studies/threshold")
    p.set_defaults(func=run_threshold_command)


def _robot_text(path: Path | None) -> str:
    import yaml

    file = default_robot_file() if path is None else path
    try:
        text = read_text_file(file, "robot file")
        robot_from_dict(yaml.safe_load(text))
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise CommandError(str(exc).splitlines()[0]) from None
    return text


def _workers(args: argparse.Namespace) -> int:
    if args.dashboard is not None and args.scheduler != LOCAL:
        raise CommandError(f"--dashboard is the dashboard of --scheduler {LOCAL} (a remote cluster has its own)")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if not 1 <= workers <= MAX_WORKERS:
        raise CommandError(f"--workers must be 1..{MAX_WORKERS}, got {workers}")
    return workers


def _positive(name: str, value: int, high: int) -> None:
    if not 1 <= value <= high:
        raise CommandError(f"{name} must be 1..{high:,}, got {value}")


def _print(args: argparse.Namespace, summary: dict, lines: list[str]) -> None:
    if args.json:
        print(json.dumps(summary))
    else:
        print("\n".join(lines))


def run_workspace_command(args: argparse.Namespace) -> int:
    text = _robot_text(args.robot)
    workers = _workers(args)
    if args.method == "spiral":
        return _run_spiral(args, text)
    args.out = Path("studies/workspace") if args.out is None else args.out
    _positive("--n0", args.n0, MAX_STUDY_CURVES)
    _positive("--n1", args.n1, MAX_STUDY_CURVES)
    if args.n0 * args.n1 > MAX_STUDY_CURVES:
        raise CommandError(f"--n0 x --n1 = {args.n0 * args.n1:,} curves is more than {MAX_STUDY_CURVES:,}")
    if not 0 <= args.modified_sample <= MAX_STUDY_CURVES:
        raise CommandError(f"--modified-sample must be 0..{MAX_STUDY_CURVES:,}, got {args.modified_sample}")
    from snake_head_planner.studies.workspace_study import run_workspace

    try:
        s = run_workspace(text, args.out, n0=args.n0, n1=args.n1, conditions=args.conditions, workers=workers,
                          scheduler=args.scheduler, dashboard=args.dashboard, overwrite=args.overwrite,
                          progress=not args.no_progress,
                          plots=not args.no_plots, centre=None if args.centre is None else tuple(args.centre),
                          reading=args.reading, modified_sample=args.modified_sample, spiral=True)
    except (StudyError, OSError) as exc:
        raise CommandError(str(exc)) from None
    _print(args, s, [
        f"curves: {s['n_curves']:,} ({s['n_solved']:,} solved)  valid ({s['conditions']}): {s['n_valid']:,} "
        f"= {100 * s['valid_fraction']:.1f} %  (paper 75,160 = 23.9 %)",
        f"valid under each condition set: {s['n_valid_by_conditions']}",
        f"hull of the valid head points: {s['hull_volume']:.4f} m³ (paper 0.1991)  of their goals: "
        f"{s['hull_volume_goals']:.4f} m³",
        *_sensitivity_lines(s),
        f"time: {s['seconds']:.1f} s ({s['chunks_resumed']} of {s['chunks']} chunks resumed)  results: {s['result_file']}",
    ])
    return 0


def _sensitivity_lines(s: dict) -> list[str]:
    lines = ["hull of the valid heads under other conditions (paper 0.1991 m³):"]
    lines += [f"  {r['conditions']}: {r['n_valid']:,} valid = {100 * r['valid_fraction']:.1f} %, "
              f"hull {r['hull_volume']:.4f} m³" for r in s["sensitivity"]]
    m = s.get("modified_heads")
    if m:
        lines.append(f"  sample of {m['sample']:,} solved curves, E_t = {m['energy_threshold']} 1/m, {m['reading']} "
                     f"reading: curvature-torsion {m['n_valid_curvature_torsion']:,} valid, hull "
                     f"{m['hull_volume_curvature_torsion']:.4f} m³; modified {m['n_valid_modified']:,} valid, hull "
                     f"{m['hull_volume_modified']:.4f} m³ (head to goal median {1e3 * m['head_error_median']:.1f} mm)")
    sp = s.get("spiral")
    if sp:
        need = sp["path_length_for_paper_volume"]
        lines.append(f"spiral (Eqs. 43-46, printed parameters): hull {sp['hull_volume']:.3g} m³ discretized, "
                     f"{sp['hull_volume_on_curve']:.3g} m³ on the curve (paper {sp['paper_hull_volume']}, which needs "
                     f"a head path of {'-' if need is None else f'{need:.3f}'} m of the "
                     f"{sp['head_path_length_on_curve']:.3f} m)")
    return lines


def _run_spiral(args: argparse.Namespace, text: str) -> int:
    from snake_head_planner.studies.spiral import run_spiral_study

    try:
        s = run_spiral_study(text, Path("studies/spiral") if args.out is None else args.out, overwrite=args.overwrite,
                             plots=not args.no_plots)
    except (StudyError, OSError) as exc:
        raise CommandError(str(exc)) from None
    lines = [f"spiral head trajectory hull ({r}): {v['hull_volume']:.6g} m³ (paper 0.00023985)"
             for r, v in s["readings"].items()]
    _print(args, s, lines + [f"time: {s['seconds']:.2f} s"])
    return 0


def run_threshold_command(args: argparse.Namespace) -> int:
    text = _robot_text(args.robot)
    workers = _workers(args)
    _positive("--curves", args.curves, MAX_STUDY_CURVES)
    _positive("--thresholds", args.thresholds, MAX_THRESHOLDS)
    from snake_head_planner.studies.threshold_study import run_threshold_study

    args.out = Path("studies/threshold") if args.out is None else args.out
    try:
        s = run_threshold_study(text, args.workspace, args.out, n_curves=args.curves, n_thresholds=args.thresholds,
                                seed=args.seed, conditions=args.conditions, reading=args.reading, workers=workers,
                                scheduler=args.scheduler, dashboard=args.dashboard, overwrite=args.overwrite,
                                progress=not args.no_progress, plots=not args.no_plots)
    except (StudyError, OSError) as exc:
        raise CommandError(str(exc)) from None
    lines = [f"samples: {s['n_samples']:,} ({s['n_fits']:,} modified fits, {s['reading']} reading)  E_t in "
             f"[{s['threshold_range'][0]:.5g}, {s['threshold_range'][1]:.6g}] 1/m  time {s['seconds']:.1f} s",
             "log10 E_t   min       median    max       (E_nm with s(t_m) where links were optimised)"]
    lines += [f"{c['log10_threshold']:8.3f}  {c['enm_min']:.6f}  {c['enm_median']:.6f}  {c['enm_max']:.6f}"
              for c in s["per_threshold"]]
    for name, r in s["readings"].items():
        for label, claims in (("s(t_m)", r["claims"]), ("Eq. 17", r["claims_eq17"])):
            sv, mp = claims["small_variation"], claims["max_plateau"]
            lines.append(f"{name} reading, E_nm {label}: median spread for log10 E_t <= 1.03 "
                         f"{sv['relative_spread']:.4f} "
                         f"(holds={sv['holds']}); max constant from log10 E_t = {mp['plateau_from_log10']:.3f} at "
                         f"{mp['plateau_value']:.4f} (paper: from 3.21 at 0.3649)")
        lines.append(f"{name} reading: head tip to goal at the lowest E_t, median "
                     f"{1e3 * r['head_error_median']:.1f} mm, "
                     f"p90 {1e3 * r['head_error_p90']:.1f} mm")
    lines.append(f"Eq. (17) is at most {s['enm_bound_eq17']:.4f} for this robot (largest here {s['enm_eq17_max']:.4f}; "
                 f"paper's plateau 0.3649)")
    _print(args, s, lines)
    return 0


def add_studies_parsers(sub: argparse._SubParsersAction) -> None:
    """Both study commands (one line to register in the ``snake-head`` dispatcher)."""
    add_workspace_parser(sub)
    add_threshold_parser(sub)
