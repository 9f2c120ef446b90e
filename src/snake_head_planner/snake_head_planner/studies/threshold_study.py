"""The Sec. 3.2 study: how the energy threshold E_t of the modified method sets E_nm (Fig. 17).

Curves are drawn (seeded, without replacement) from the valid set of a workspace run; K values
of log10 E_t are spaced evenly between the largest base local energy (below it every link
would be optimised: the base arc is exact already) and the largest local energy of the drawn
curves (above it nothing is). Every (curve, threshold) sample is discretized by the modified
method (``modified.discretize_modified``, the paper's gate) and its E_nm recorded — with the
paper's s(t_m) normalisation where links were optimised (Sec. 2.3.2), Eq. (17) where the gate
stayed shut (the two agree there).

Deduplication: the threshold enters the modified method only through the first link whose
local energy exceeds it, n_k (clamped to the first upper link), so a curve has at most
``n_upper + 1`` distinct results over any number of thresholds — one fit per distinct n_k,
none for "no link over E_t". This is exact, not an approximation.

Readings (:mod:`~snake_head_planner.studies.study_readings`): ``default`` fits with the planner's modified method,
``paper`` with Eq. (24) alone. Both draw the same curves at the same thresholds; a run fits one
reading, its chunks sit beside the other reading's in the same ``--out`` folder, and the
summary reports every reading whose chunks are all there.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from snake_head_planner.curves.backbone import base_arc, build_backbone
from snake_head_planner.discretize.discretization import discretize_curvature_torsion, sample_backbone
from snake_head_planner.discretize.modified import ModifiedOptions, discretize_modified, first_link_over_threshold
from snake_head_planner.model.robot import Robot
from snake_head_planner.model.types import FloatArray
from snake_head_planner.studies.study_readings import READINGS, enm_bound_eq17, modified_options

N_CURVES_PAPER = 32_580
N_THRESHOLDS_PAPER = 20
SMALL_VARIATION_LOG10 = 1.03  # the paper's "rather small variation" below this log10 E_t
PLATEAU_LOG10 = 3.21  # the paper's "max E_nm keeps 0.3649" above this log10 E_t
_PLATEAU_REL_TOL = 1e-9  # maxima this close are "the same" value
SMALL_VARIATION_REL = 0.10  # relative spread of the median E_nm called "small"


def draw_curves(valid_index: FloatArray, n: int, seed: int) -> FloatArray:
    """``n`` curve indices drawn without replacement from ``valid_index`` (sorted), seeded."""
    valid_index = np.asarray(valid_index)
    if n > valid_index.size:
        raise ValueError(f"cannot draw {n} curves from {valid_index.size} valid ones")
    return np.sort(np.random.default_rng(seed).choice(valid_index, size=n, replace=False))


def threshold_values(local_energy: FloatArray, n_base_links: int, k: int) -> FloatArray:
    """(K,) log10 E_t evenly spaced between the largest base local energy and the largest local
    energy of ``local_energy`` (curves, links), 1/m."""
    lo = float(np.max(local_energy[:, :n_base_links]))
    hi = float(np.max(local_energy))
    return np.linspace(np.log10(lo), np.log10(hi), k)


def gate_key(robot: Robot, local_energy: FloatArray, threshold: float) -> int:
    """The first optimised link the modified method uses at ``threshold`` (0: none, the
    curvature–torsion result)."""
    n_k = first_link_over_threshold(local_energy, threshold)
    return 0 if n_k is None else max(n_k, robot.n_base_links + 1)


def curve_errors(robot: Robot, goal: FloatArray, tangent: FloatArray, thresholds: FloatArray,
                 options: ModifiedOptions | None = None) -> tuple[FloatArray, FloatArray, FloatArray, int, FloatArray]:
    """E_nm of one curve at each threshold (K,) 1/m, one modified fit per distinct n_k.

    ``options``: the modified method's settings but E_t (default ``ModifiedOptions()``).
    Returns (E_nm with s(t_m) (K,), E_nm of Eq. 17 (K,), n_k (K,) int with 0 = none, fits,
    head tip to goal (K,) m).
    """
    base = ModifiedOptions() if options is None else options
    backbone = build_backbone(robot, goal, tangent)
    samples = sample_backbone(robot, backbone)
    ct = discretize_curvature_torsion(robot, backbone, samples)
    keys = np.array([gate_key(robot, ct.local_energy, t) for t in thresholds])
    stm = np.full(thresholds.size, ct.error)
    eq17 = np.full(thresholds.size, ct.error)
    tip = ct.frames[-1, :3, 3] + ct.frames[-1, :3, 0] * robot.link_lengths[-1]
    head = np.full(thresholds.size, float(np.linalg.norm(tip - backbone.goal)))
    fits = 0
    for key in np.unique(keys[keys > 0]):
        members = keys == key
        opts = dataclasses.replace(base, energy_threshold=float(thresholds[members][0]))
        disc, res = discretize_modified(robot, backbone, samples, opts, curvature_torsion=ct)
        stm[members], eq17[members], head[members] = res.error_stm, disc.error, res.head_error
        fits += 1
    return stm, eq17, keys, fits, head


def chunk_key(reading: str, lo: int) -> str:
    """File stem of the chunk of drawn curves from ``lo`` (the default reading keeps the names
    it always had)."""
    return f"ts_{lo:07d}" if reading == "default" else f"ts_{reading}_{lo:07d}"


def threshold_task(robot_text: str, curves: FloatArray, goals: FloatArray, tangents: FloatArray,
                   log10_thresholds: FloatArray, reading: str = "default") -> dict:
    """A runner chunk: :func:`curve_errors` of each curve in one reading (studies_runner)."""
    from snake_head_planner.studies.studies_runner import robot_of

    robot = robot_of(robot_text)
    options = modified_options(reading)
    thresholds = 10.0 ** np.asarray(log10_thresholds, dtype=float)
    n, k = len(curves), thresholds.size
    out = {"curve": np.asarray(curves, dtype=np.int64), "enm": np.empty((n, k)), "enm_eq17": np.empty((n, k)),
           "first_link": np.empty((n, k), dtype=np.int8), "fits": np.empty(n, dtype=np.int8),
           "head_error": np.empty((n, k))}
    for i in range(n):
        (out["enm"][i], out["enm_eq17"][i], out["first_link"][i], out["fits"][i],
         out["head_error"][i]) = curve_errors(robot, goals[i], tangents[i], thresholds, options)
    return out


def per_threshold(log10_t: FloatArray, enm: FloatArray, head_error: FloatArray | None = None) -> list[dict]:
    """Fig. 17's columns: per log10 E_t, min / quartiles / median / max of E_nm (curves, K),
    and with ``head_error`` (curves, K) m the median head tip to goal distance."""
    q = np.quantile(enm, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0)
    cols = [{"log10_threshold": float(t), "threshold": float(10.0**t), "enm_min": float(q[0, i]),
             "enm_q1": float(q[1, i]), "enm_median": float(q[2, i]), "enm_q3": float(q[3, i]),
             "enm_max": float(q[4, i])} for i, t in enumerate(log10_t)]
    if head_error is not None:
        for c, h in zip(cols, np.median(head_error, axis=0)):
            c["head_error_median"] = float(h)
    return cols


def check_claims(columns: list[dict]) -> dict:
    """The paper's two statements about Fig. 17, measured on ``columns`` (:func:`per_threshold`).

    * small variation for log10 E_t ≤ 1.03: the spread (max − min) / min of the median E_nm
      there, "small" if ≤ SMALL_VARIATION_REL;
    * max E_nm constant for log10 E_t ≥ 3.21 (paper 0.3649): the maxima there, and the smallest
      log10 E_t from which the maximum no longer changes.
    """
    t = np.array([c["log10_threshold"] for c in columns])
    med = np.array([c["enm_median"] for c in columns])
    mx = np.array([c["enm_max"] for c in columns])
    low = t <= SMALL_VARIATION_LOG10
    spread = float((med[low].max() - med[low].min()) / med[low].min()) if low.any() else None
    high = t >= PLATEAU_LOG10
    same = np.abs(mx - mx[-1]) <= _PLATEAU_REL_TOL * abs(mx[-1])
    start = int(np.flatnonzero(~same)[-1] + 1) if (~same).any() else 0
    return {
        "small_variation": {"log10_threshold_max": SMALL_VARIATION_LOG10, "n_thresholds": int(low.sum()),
                            "median_min": float(med[low].min()) if low.any() else None,
                            "median_max": float(med[low].max()) if low.any() else None,
                            "relative_spread": spread,
                            "holds": bool(spread is not None and spread <= SMALL_VARIATION_REL)},
        "max_plateau": {"log10_threshold_min": PLATEAU_LOG10, "paper_value": 0.3649,
                        "values": mx[high].tolist(), "holds": bool(high.any() and same[high].all()),
                        "plateau_from_log10": float(t[start]), "plateau_value": float(mx[-1])},
    }


CHUNK_CURVES = 20  # curves per chunk: ~1-2 s of fits
RESULT_FILE = "threshold_study.parquet"
SUMMARY_FILE = "summary.json"


def result_file(reading: str) -> str:
    """Parquet file of a reading's per-sample results (the default reading keeps its name)."""
    return RESULT_FILE if reading == "default" else f"threshold_study_{reading}.parquet"


def figure_file(reading: str) -> str:
    return "fig17_threshold_error.png" if reading == "default" else f"fig17_threshold_error_{reading}.png"


def reading_summary(log10_t: FloatArray, res: dict) -> dict:
    """One reading's report: Fig. 17's columns with the headline E_nm (s(t_m) where links were
    optimised, Eq. 17 where the gate stayed shut) and with Eq. (17) throughout, the paper's two
    claims on each, fits and the head tip's distance to the goal."""
    headline = per_threshold(log10_t, res["enm"], res["head_error"])
    eq17 = per_threshold(log10_t, res["enm_eq17"])
    return {"per_threshold": headline, "per_threshold_eq17": eq17, "claims": check_claims(headline),
            "claims_eq17": check_claims(eq17), "n_fits": int(res["fits"].sum()),
            "head_error_median": float(np.median(res["head_error"][:, 0])),
            "head_error_p90": float(np.quantile(res["head_error"][:, 0], 0.9))}


def study_enm_bound(robot: Robot) -> float:
    """:func:`study_readings.enm_bound_eq17` of this robot's curvature–torsion base (the base
    links are the same for every goal; taken from the curve to the point straight above P0)."""
    arc = base_arc(robot)
    goal = arc.end + np.array([0.0, 0.0, 0.5 * robot.upper_length])
    ct = discretize_curvature_torsion(robot, build_backbone(robot, goal, np.array([0.0, 0.0, 1.0])))
    return enm_bound_eq17(robot, ct.frames, arc)


def run_threshold_study(
    robot_text: str,
    workspace_dir,
    out,
    *,
    n_curves: int = N_CURVES_PAPER,
    n_thresholds: int = N_THRESHOLDS_PAPER,
    seed: int = 0,
    conditions: str = "paper",
    reading: str = "default",
    workers: int = 1,
    scheduler: str | None = None,
    dashboard: str | None = None,
    overwrite: bool = False,
    chunk: int = CHUNK_CURVES,
    progress: bool = True,
    plots: bool = True,
) -> dict:
    """Run (or resume) the threshold study of one reading on a workspace run's valid curves;
    the summary (SPEC §5: ``n_samples``, ``seconds``, ``per_threshold`` of ``reading``) plus
    the claims checked, the E_nm bound of Eq. (17), and under ``readings`` every reading whose
    chunks are in ``out`` (both, once both have run into the same folder)."""
    import json
    import time
    from pathlib import Path

    from snake_head_planner.studies.columnar import read_columns, write_columns
    from snake_head_planner.studies.studies_runner import (
        Chunk,
        StudyError,
        concatenate,
        digest,
        load_chunks,
        prepare_out_dir,
        robot_of,
        run_chunks,
    )
    from snake_head_planner.studies.workspace_study import RESULT_FILE as WS_FILE

    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
    start = time.perf_counter()
    ws_file = Path(workspace_dir) / WS_FILE
    if not ws_file.is_file():
        raise StudyError(f"no workspace result {ws_file}: run `snake-head workspace --out {workspace_dir}` first")
    try:
        cols, meta = read_columns(ws_file)
    except (OSError, ValueError) as exc:
        raise StudyError(f"cannot read {ws_file}: {exc}") from None
    if meta.get("robot") != digest(robot_text):
        raise StudyError(f"{ws_file} was computed for another robot description; run the workspace study again")
    robot = robot_of(robot_text)
    valid = np.flatnonzero(cols[f"valid_{conditions}"])
    if n_curves > valid.size:
        raise StudyError(f"--curves {n_curves} is more than the {valid.size} valid curves of {ws_file}")
    rows = draw_curves(valid, n_curves, seed)  # row i of the workspace file is curve i
    log10_t = threshold_values(cols["local_energy"][rows], robot.n_base_links, n_thresholds)
    identity = {"study": "threshold-study", "curves": n_curves, "thresholds": n_thresholds, "seed": seed,
                "conditions": conditions, "workspace": digest(cols["curve"][rows].tolist()),
                "robot": digest(robot_text), "chunk_curves": chunk, "version": 2}
    chunk_dir = prepare_out_dir(Path(out), identity, overwrite)

    def chunks_of(name: str) -> list:
        return [Chunk(key=chunk_key(name, lo), fn=threshold_task, size=len(rows[lo:lo + chunk]),
                      args=(cols["curve"][rows[lo:lo + chunk]], cols["goal"][rows[lo:lo + chunk]],
                            cols["tangent"][rows[lo:lo + chunk]], log10_t, name))
                for lo in range(0, n_curves, chunk)]

    chunks = chunks_of(reading)
    results, resumed = run_chunks(chunks, robot_text, chunk_dir, workers=workers, scheduler=scheduler,
                                  dashboard=dashboard, desc=f"threshold study ({reading} reading)", progress=progress)
    by_reading = {reading: concatenate(results)}
    for other in READINGS:
        loaded = None if other == reading else load_chunks(chunks_of(other), chunk_dir)
        if loaded is not None:
            by_reading[other] = concatenate(loaded)
    by_reading = {name: by_reading[name] for name in READINGS if name in by_reading}
    for name, res in by_reading.items():
        write_columns(Path(out) / result_file(name), res, {"log10_thresholds": json.dumps(log10_t.tolist()),
                                                            "reading": name})
    readings = {name: reading_summary(log10_t, by_reading[name]) for name in READINGS if name in by_reading}
    own = readings[reading]
    bound = study_enm_bound(robot)
    summary = {
        "n_curves": n_curves, "n_thresholds": n_thresholds, "n_samples": int(by_reading[reading]["enm"].size),
        "n_fits": own["n_fits"], "seed": seed, "conditions": conditions, "reading": reading,
        "threshold_range": [float(10.0 ** log10_t[0]), float(10.0 ** log10_t[-1])],
        "per_threshold": own["per_threshold"], "claims": own["claims"],
        "enm_bound_eq17": bound,
        "enm_eq17_max": max(float(r["enm_eq17"].max()) for r in by_reading.values()),
        "readings": readings, "chunks": len(chunks),
        "chunks_resumed": resumed, "workers": workers, "scheduler": scheduler,
        "result_file": str(Path(out) / result_file(reading)),
    }
    if plots:
        summary["plots"] = _plots(log10_t, by_reading, Path(out), n_curves, n_thresholds, bound)
    summary["seconds"] = time.perf_counter() - start
    (Path(out) / SUMMARY_FILE).write_text(json.dumps(summary, indent=1))
    return summary


def _plots(log10_t: FloatArray, by_reading: dict, out, n_curves: int, n_thresholds: int, bound: float) -> list[str]:
    from snake_head_planner.studies.study_plots import plot_readings, plot_threshold_study

    paths = []
    for name, res in by_reading.items():
        png = out / figure_file(name)
        plot_threshold_study(log10_t, res["enm"], png,
                             f"Fig. 17, {name} reading: E_nm vs log10 E_t ({n_curves:,} curves x {n_thresholds} "
                             f"thresholds)", enm_eq17=res["enm_eq17"], bound=bound)
        paths.append(str(png))
    if len(by_reading) > 1:
        png = out / "fig17_readings.png"
        plot_readings(log10_t, {name: (res["enm"], res["enm_eq17"]) for name, res in by_reading.items()}, png,
                      f"Fig. 17 in both readings ({n_curves:,} curves)", bound=bound)
        paths.append(str(png))
    return paths
