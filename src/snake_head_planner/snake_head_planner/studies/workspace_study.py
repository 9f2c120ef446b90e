"""The Sec. 3.1 workspace study end to end: chunks -> Parquet -> counts, hull volume, plots.

Files written to the output folder:
``study.json`` (which study), ``chunks/*.npz`` (resumable pieces), ``workspace.parquet``
(one row per curve: :data:`workspace.COLUMNS`), ``summary.json``, ``fig15_head_points.png``,
``fig16a_hull.png``.

Besides the hull of the valid heads the summary carries its sensitivity (:func:`sensitivity`:
the same heads under stricter conditions, and after-the-fact filters), the heads of the
modified method on a seeded sample of the solved curves (:func:`modified_heads`, in one reading
of :mod:`~snake_head_planner.studies.study_readings`), and the spiral baseline's hulls (Eqs. 43–46, printed parameters).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from snake_head_planner.studies import workspace as ws
from snake_head_planner.studies.columnar import write_columns
from snake_head_planner.studies.studies_runner import (
    Chunk,
    collision_model_of,
    concatenate,
    digest,
    prepare_out_dir,
    robot_of,
    run_chunks,
)
from snake_head_planner.studies.study_readings import READINGS, modified_options

RESULT_FILE = "workspace.parquet"
SUMMARY_FILE = "summary.json"
CHUNK_CURVES = 2000  # curves per chunk: ~1 s of work, ~0.8 MB of results
COM_MARGIN = 0.03  # m, the stricter CoM condition of the sensitivity table
HEAD_ON_GOAL = 0.01  # m, the after-the-fact filter "head within 1 cm of its goal"
MODIFIED_SEED = 0  # seed of the modified-heads sample
MODIFIED_CHUNK = 50  # curves per modified-heads chunk: ~1-2 s of fits
MODIFIED_ENERGY_THRESHOLD = 2.25  # 1/m, the paper's E_t of Sec. 2.3.2


def workspace_identity(robot_text: str, n0: int, n1: int, chunk: int, centre: tuple | None = None) -> dict:
    """What makes two workspace runs the same study (the resumable chunks depend on it)."""
    return {"study": "workspace", "method": "bezier", "n0": n0, "n1": n1, "chunk_curves": chunk,
            "centre": None if centre is None else list(centre), "robot": digest(robot_text), "version": 1}


def workspace_chunks(n0: int, n1: int, chunk: int = CHUNK_CURVES, centre: tuple | None = None) -> list[Chunk]:
    total = n0 * n1
    return [Chunk(key=f"ws_{lo:09d}", fn=ws.workspace_task, args=(n0, n1, lo, min(lo + chunk, total), centre),
                  size=min(lo + chunk, total) - lo)
            for lo in range(0, total, chunk)]


def run_workspace(
    robot_text: str,
    out: Path,
    *,
    n0: int = ws.N0_PAPER,
    n1: int = ws.N1_PAPER,
    conditions: str = "paper",
    workers: int = 1,
    scheduler: str | None = None,
    dashboard: str | None = None,
    overwrite: bool = False,
    chunk: int = CHUNK_CURVES,
    progress: bool = True,
    plots: bool = True,
    centre: tuple | None = None,
    reading: str = "default",
    modified_sample: int = 0,
    spiral: bool = False,
) -> dict:
    """Run (or resume) the Bézier workspace study; returns the summary (SPEC §5 fields) with
    the sensitivity table, the modified heads of ``modified_sample`` solved curves (0: none)
    fitted in ``reading``, and with ``spiral`` the spiral baseline's hulls.
    ``centre``: (x, y, z) m of the hemisphere, default P0 (the base arc's end)."""
    if conditions not in ws.CONDITIONS:
        raise ValueError(f"conditions must be one of {ws.CONDITIONS}, got {conditions!r}")
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
    start = time.perf_counter()
    out = Path(out)
    chunk_dir = prepare_out_dir(out, workspace_identity(robot_text, n0, n1, chunk, centre), overwrite)
    results, resumed = run_chunks(workspace_chunks(n0, n1, chunk, centre), robot_text, chunk_dir, workers=workers,
                                  scheduler=scheduler, dashboard=dashboard, desc="workspace", progress=progress)
    cols = concatenate(results)
    write_columns(out / RESULT_FILE, cols, {"n0": n0, "n1": n1, "robot": digest(robot_text)})
    summary = summarize(robot_text, cols, conditions)
    if modified_sample > 0:
        summary["modified_heads"] = modified_heads(robot_text, cols, modified_sample, reading, chunk_dir,
                                                   workers=workers, scheduler=scheduler, dashboard=dashboard,
                                                   progress=progress)
    if spiral:
        from snake_head_planner.studies.spiral import spiral_hulls

        summary["spiral"] = spiral_hulls(robot_of(robot_text))
    summary.update(n0=n0, n1=n1, centre=None if centre is None else list(centre), chunks=len(results), chunks_resumed=resumed, workers=workers,
                   scheduler=scheduler, result_file=str(out / RESULT_FILE))
    if plots:
        summary["plots"] = _plots(cols, conditions, out, summary)
    summary["seconds"] = time.perf_counter() - start
    (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=1))
    return summary


def summarize(robot_text: str, cols: dict, conditions: str) -> dict:
    """Counts, fractions and hull volumes of per-curve columns for one condition set."""
    robot = robot_of(robot_text)
    n = int(cols["curve"].size)
    valid = cols[f"valid_{conditions}"]
    solved = cols["status"] == 0
    heads = cols["head"][valid]
    out = {
        "method": "bezier",
        "conditions": conditions,
        "n_curves": n,
        "n_solved": int(solved.sum()),
        "n_valid": int(valid.sum()),
        "valid_fraction": float(valid.sum() / n) if n else 0.0,
        "hull_volume": ws.hull_volume(heads),
        "hull_volume_goals": ws.hull_volume(cols["goal"][valid]),
        "hemisphere_volume": 2.0 / 3.0 * math.pi * robot.upper_length**3,
        "n_valid_by_conditions": {c: int(cols[f"valid_{c}"].sum()) for c in ws.CONDITIONS},
        "failing": {name: int((solved & ~cols[name]).sum()) for name in
                    ("self_collision_free", "com_in_base_polygon", "centroids_above_ground", "limits_ok",
                     "boxes_above_ground", "stable")},
        "enm_median_valid": float(np.median(cols["enm"][valid])) if valid.any() else None,
        "sensitivity": sensitivity(cols),
    }
    return out


def sensitivity(cols: dict) -> list[dict]:
    """How the hull of the valid head points (m³) moves with the conditions: the paper's three,
    plus the joint limits, plus a CoM margin of COM_MARGIN to the Eq. (25) polygon, the
    planner's full set, and the after-the-fact filter "head within HEAD_ON_GOAL of its goal"."""
    paper = cols["valid_paper"]
    limits = paper & cols["limits_ok"]
    on_goal = np.linalg.norm(cols["head"] - cols["goal"], axis=1) <= HEAD_ON_GOAL  # NaN heads: False
    rows = [("paper conditions", paper),
            ("paper + joint limits", limits),
            (f"paper + joint limits + CoM margin {100 * COM_MARGIN:g} cm",
             limits & (cols["base_margin"] >= COM_MARGIN)),
            ("full conditions (the planner's)", cols["valid_full"]),
            (f"paper, head within {100 * HEAD_ON_GOAL:g} cm of its goal (a filter)", paper & on_goal)]
    n = max(int(cols["curve"].size), 1)
    return [{"conditions": name, "n_valid": int(mask.sum()), "valid_fraction": float(mask.sum() / n),
             "hull_volume": ws.hull_volume(cols["head"][mask])} for name, mask in rows]


def modified_heads_task(robot_text: str, curves: np.ndarray, goals: np.ndarray, tangents: np.ndarray,
                        reading: str) -> dict:
    """A runner chunk: each curve discretized by the modified method of ``reading`` at the
    paper's E_t (gate on), its head tip and both condition sets checked again (studies_runner)."""
    from snake_head_planner.curves.backbone import build_backbone
    from snake_head_planner.discretize.discretization import sample_backbone
    from snake_head_planner.discretize.modified import discretize_modified
    from snake_head_planner.model.kinematics import chain_points_from_frames
    from snake_head_planner.model.reasons import Refusal

    robot = robot_of(robot_text)
    options = modified_options(reading, MODIFIED_ENERGY_THRESHOLD)
    n = len(curves)
    q, frames = np.zeros((n, robot.n_joints)), np.zeros((n, robot.n_links, 4, 4))
    out = {"curve": np.asarray(curves, dtype=np.int64), "head": np.full((n, 3), np.nan),
           "enm": np.full(n, np.nan), "valid_paper": np.zeros(n, bool), "valid_full": np.zeros(n, bool)}
    ok = np.zeros(n, bool)
    for i in range(n):
        try:
            backbone = build_backbone(robot, goals[i], tangents[i])
        except Refusal:
            continue  # the batched solver found a root the per-goal one did not: no fit
        disc, _ = discretize_modified(robot, backbone, sample_backbone(robot, backbone), options)
        q[i], frames[i], out["enm"][i], ok[i] = disc.q, disc.frames, disc.error, True
    if ok.any():
        checks = ws.check_curves(robot, q[ok], frames[ok], collision_model_of(robot_text))
        out["head"][ok] = chain_points_from_frames(robot, frames[ok])[:, -1]
        out["valid_paper"][ok], out["valid_full"][ok] = checks.valid_paper, checks.valid_full
    return out


def modified_heads(robot_text: str, cols: dict, sample: int, reading: str, chunk_dir: Path, *, workers: int = 1,
                   scheduler: str | None = None, dashboard: str | None = None, progress: bool = True) -> dict:
    """Heads of the modified method on a seeded sample of ``sample`` solved curves (all of them
    if fewer), against the curvature–torsion heads of the same sample: counts valid under the
    paper's conditions and hull volumes (m³). A sample's hull is smaller than the whole set's;
    the two methods are compared on the same curves."""
    from snake_head_planner.studies.threshold_study import draw_curves

    solved = np.flatnonzero(cols["status"] == 0)
    rows = draw_curves(solved, min(sample, solved.size), MODIFIED_SEED)
    m = rows.size
    chunks = [Chunk(key=f"mh_{reading}_m{m}_{lo:07d}", fn=modified_heads_task, size=len(rows[lo:lo + MODIFIED_CHUNK]),
                    args=(cols["curve"][rows[lo:lo + MODIFIED_CHUNK]], cols["goal"][rows[lo:lo + MODIFIED_CHUNK]],
                          cols["tangent"][rows[lo:lo + MODIFIED_CHUNK]], reading))
              for lo in range(0, m, MODIFIED_CHUNK)]
    results, _ = run_chunks(chunks, robot_text, chunk_dir, workers=workers, scheduler=scheduler, dashboard=dashboard,
                            desc=f"modified heads ({reading} reading)", progress=progress)
    res = concatenate(results) if results else {"head": np.empty((0, 3)), "valid_paper": np.zeros(0, bool),
                                                 "enm": np.empty(0)}
    ct_valid = cols["valid_paper"][rows]
    mod_valid = res["valid_paper"]
    goal_gap = np.linalg.norm(res["head"] - cols["goal"][rows], axis=1)
    return {"reading": reading, "energy_threshold": MODIFIED_ENERGY_THRESHOLD, "sample": int(m),
            "seed": MODIFIED_SEED, "n_valid_curvature_torsion": int(ct_valid.sum()),
            "hull_volume_curvature_torsion": ws.hull_volume(cols["head"][rows][ct_valid]),
            "n_valid_modified": int(mod_valid.sum()), "hull_volume_modified": ws.hull_volume(res["head"][mod_valid]),
            "hull_volume_goals_modified": ws.hull_volume(cols["goal"][rows][mod_valid]),
            "head_error_median": float(np.nanmedian(goal_gap)) if m else None,
            "enm_median_modified": float(np.nanmedian(res["enm"])) if m else None}


def _plots(cols: dict, conditions: str, out: Path, summary: dict) -> list[str]:
    from snake_head_planner.studies.study_plots import plot_head_points, plot_hull

    heads = cols["head"][cols[f"valid_{conditions}"]]
    paths = [out / "fig15_head_points.png", out / "fig16a_hull.png"]
    plot_head_points(heads, paths[0], f"Fig. 15: {heads.shape[0]:,} valid head points "
                                      f"({conditions} conditions)")
    plot_hull(heads, paths[1], f"Fig. 16a: hull of the Bézier workspace, {summary['hull_volume']:.4f} m³")
    return [str(p) for p in paths]
