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
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .backbone import build_backbone
from .discretization import discretize_curvature_torsion, sample_backbone
from .modified import ModifiedOptions, discretize_modified, first_link_over_threshold
from .robot import Robot
from .types import FloatArray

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
                 options: ModifiedOptions | None = None) -> tuple[FloatArray, FloatArray, FloatArray, int]:
    """E_nm of one curve at each threshold (K,) 1/m, one modified fit per distinct n_k.

    Returns (E_nm with s(t_m) (K,), E_nm of Eq. 17 (K,), n_k (K,) int with 0 = none, fits).
    """
    base = ModifiedOptions() if options is None else options
    backbone = build_backbone(robot, goal, tangent)
    samples = sample_backbone(robot, backbone)
    ct = discretize_curvature_torsion(robot, backbone, samples)
    keys = np.array([gate_key(robot, ct.local_energy, t) for t in thresholds])
    stm = np.full(thresholds.size, ct.error)
    eq17 = np.full(thresholds.size, ct.error)
    fits = 0
    for key in np.unique(keys[keys > 0]):
        members = keys == key
        opts = dataclasses.replace(base, energy_threshold=float(thresholds[members][0]))
        disc, res = discretize_modified(robot, backbone, samples, opts)
        stm[members], eq17[members] = res.error_stm, disc.error
        fits += 1
    return stm, eq17, keys, fits


def threshold_task(robot_text: str, curves: FloatArray, goals: FloatArray, tangents: FloatArray,
                   log10_thresholds: FloatArray) -> dict:
    """A runner chunk: :func:`curve_errors` of each curve (studies_runner)."""
    from .studies_runner import robot_of

    robot = robot_of(robot_text)
    thresholds = 10.0 ** np.asarray(log10_thresholds, dtype=float)
    n, k = len(curves), thresholds.size
    out = {"curve": np.asarray(curves, dtype=np.int64), "enm": np.empty((n, k)), "enm_eq17": np.empty((n, k)),
           "first_link": np.empty((n, k), dtype=np.int8), "fits": np.empty(n, dtype=np.int8)}
    for i in range(n):
        out["enm"][i], out["enm_eq17"][i], out["first_link"][i], out["fits"][i] = curve_errors(
            robot, goals[i], tangents[i], thresholds)
    return out


def per_threshold(log10_t: FloatArray, enm: FloatArray) -> list[dict]:
    """Fig. 17's columns: per log10 E_t, min / quartiles / median / max of E_nm (curves, K)."""
    q = np.quantile(enm, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0)
    return [{"log10_threshold": float(t), "threshold": float(10.0**t), "enm_min": float(q[0, i]),
             "enm_q1": float(q[1, i]), "enm_median": float(q[2, i]), "enm_q3": float(q[3, i]),
             "enm_max": float(q[4, i])} for i, t in enumerate(log10_t)]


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


def run_threshold_study(
    robot_text: str,
    workspace_dir,
    out,
    *,
    n_curves: int = N_CURVES_PAPER,
    n_thresholds: int = N_THRESHOLDS_PAPER,
    seed: int = 0,
    conditions: str = "paper",
    workers: int = 1,
    scheduler: str | None = None,
    overwrite: bool = False,
    chunk: int = CHUNK_CURVES,
    progress: bool = True,
    plots: bool = True,
) -> dict:
    """Run (or resume) the threshold study on a workspace run's valid curves; the summary
    (SPEC §5: ``n_samples``, ``seconds``, ``per_threshold``) plus the claims checked."""
    import json
    import time
    from pathlib import Path

    from .columnar import read_columns, write_columns
    from .studies_runner import Chunk, StudyError, concatenate, digest, prepare_out_dir, robot_of, run_chunks
    from .workspace_study import RESULT_FILE as WS_FILE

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
                "robot": digest(robot_text), "chunk_curves": chunk, "version": 1}
    chunk_dir = prepare_out_dir(Path(out), identity, overwrite)
    chunks = [Chunk(key=f"ts_{lo:07d}", fn=threshold_task, size=len(rows[lo:lo + chunk]),
                    args=(cols["curve"][rows[lo:lo + chunk]], cols["goal"][rows[lo:lo + chunk]],
                          cols["tangent"][rows[lo:lo + chunk]], log10_t))
              for lo in range(0, n_curves, chunk)]
    results, resumed = run_chunks(chunks, robot_text, chunk_dir, workers=workers, scheduler=scheduler,
                                  desc="threshold study", progress=progress)
    res = concatenate(results)
    write_columns(Path(out) / RESULT_FILE, res, {"log10_thresholds": json.dumps(log10_t.tolist())})
    columns = per_threshold(log10_t, res["enm"])
    summary = {
        "n_curves": n_curves, "n_thresholds": n_thresholds, "n_samples": int(res["enm"].size),
        "n_fits": int(res["fits"].sum()), "seed": seed, "conditions": conditions,
        "threshold_range": [float(10.0 ** log10_t[0]), float(10.0 ** log10_t[-1])],
        "per_threshold": columns, "claims": check_claims(columns), "chunks": len(chunks),
        "chunks_resumed": resumed, "workers": workers, "scheduler": scheduler,
        "result_file": str(Path(out) / RESULT_FILE),
    }
    if plots:
        from .study_plots import plot_threshold_study

        png = Path(out) / "fig17_threshold_error.png"
        plot_threshold_study(log10_t, res["enm"], png,
                             f"Fig. 17: E_nm vs log10 E_t ({n_curves:,} curves x {n_thresholds} thresholds)")
        summary["plots"] = [str(png)]
    summary["seconds"] = time.perf_counter() - start
    (Path(out) / SUMMARY_FILE).write_text(json.dumps(summary, indent=1))
    return summary
