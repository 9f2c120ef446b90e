"""The Sec. 3.1 workspace study end to end: chunks -> Parquet -> counts, hull volume, plots.

Files written to the output folder:
``study.json`` (which study), ``chunks/*.npz`` (resumable pieces), ``workspace.parquet``
(one row per curve: :data:`workspace.COLUMNS`), ``summary.json``, ``fig15_head_points.png``,
``fig16a_hull.png``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from . import workspace as ws
from .columnar import write_columns
from .studies_runner import Chunk, concatenate, digest, prepare_out_dir, robot_of, run_chunks

RESULT_FILE = "workspace.parquet"
SUMMARY_FILE = "summary.json"
CHUNK_CURVES = 2000  # curves per chunk: ~1 s of work, ~0.8 MB of results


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
    overwrite: bool = False,
    chunk: int = CHUNK_CURVES,
    progress: bool = True,
    plots: bool = True,
    centre: tuple | None = None,
) -> dict:
    """Run (or resume) the Bézier workspace study; returns the summary (SPEC §5 fields).
    ``centre``: (x, y, z) m of the hemisphere, default P0 (the base arc's end)."""
    if conditions not in ws.CONDITIONS:
        raise ValueError(f"conditions must be one of {ws.CONDITIONS}, got {conditions!r}")
    start = time.perf_counter()
    out = Path(out)
    chunk_dir = prepare_out_dir(out, workspace_identity(robot_text, n0, n1, chunk, centre), overwrite)
    results, resumed = run_chunks(workspace_chunks(n0, n1, chunk, centre), robot_text, chunk_dir, workers=workers,
                                  scheduler=scheduler, desc="workspace", progress=progress)
    cols = concatenate(results)
    write_columns(out / RESULT_FILE, cols, {"n0": n0, "n1": n1, "robot": digest(robot_text)})
    summary = summarize(robot_text, cols, conditions)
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
    }
    return out


def _plots(cols: dict, conditions: str, out: Path, summary: dict) -> list[str]:
    from .study_plots import plot_head_points, plot_hull

    heads = cols["head"][cols[f"valid_{conditions}"]]
    paths = [out / "fig15_head_points.png", out / "fig16a_hull.png"]
    plot_head_points(heads, paths[0], f"Fig. 15: {heads.shape[0]:,} valid head points "
                                      f"({conditions} conditions)")
    plot_hull(heads, paths[1], f"Fig. 16a: hull of the Bézier workspace, {summary['hull_volume']:.4f} m³")
    return [str(p) for p in paths]
