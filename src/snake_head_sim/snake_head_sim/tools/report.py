"""``snake-head report BAG [BAG_NO_AVOIDANCE] --out DIR``: plots and ``summary.json`` of a recorded run.

From the bag alone (read by :mod:`~snake_head_sim.tools.report_data` with ``rosbags``; no live nodes):

=====================  ==============================================================  ==============
file                   what                                                            needs
=====================  ==============================================================  ==============
``dmin.png``           d_min over time per sphere, recomputed from the joint states    joint states +
                       (link envelope, Algorithm 1), the sim's own min distance, and   obstacles
                       the run without avoidance dashed when given (Fig. 22)
``stability.png``      ZMP, CoM and contact-CoP margins over time (Fig. 23)            stability
``stability_top.png``  top view: support polygon, ZMP, CoM, CoP paths (Fig. 23)        stability
``tracking.png``       commanded − measured per joint, RMS per joint                   joint states +
                                                                                       trajectories
``head_path.png``      head tip path in 3-D with the spheres                           joint states
``robot.gif``          the chain from the recorded joint states, spheres, polygon      joint states
``summary.json``       the numbers (see :func:`summarize`)                             —
=====================  ==============================================================  ==============

A bag without some topics: the command names them on stderr (one line), writes what it can, and
lists the missing topics and skipped plots in ``summary.json``; it fails (one line, exit 1) only
when the bag cannot be read or holds none of the report topics.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from snake_head_planner.cli.plan_command import CommandError
from snake_head_planner.model.reasons import in_words
from snake_head_planner.model.robot import Robot
from snake_head_sim.tools import report_data as rd

_MAX_COLLISIONS = 50  # collision intervals listed in the summary at most


def add_report_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="plots (PNG, GIF) and summary.json of a recorded run, from the bag alone",
                       description="Read a rosbag2 bag of a run (and optionally one of the same run without "
                                   "avoidance) and write plots and summary.json.")
    p.add_argument("bag", type=Path, help="rosbag2 bag directory (or .mcap file) of the run")
    p.add_argument("bag_no_avoidance", type=Path, nargs="?", default=None,
                   help="bag of the same scenario run with avoidance off (drawn dashed in dmin.png)")
    p.add_argument("--out", type=Path, required=True, help="output folder (created)")
    p.add_argument("--robot", type=Path, default=None, help="robot description (default config/robot.yaml)")
    p.add_argument("--no-gif", action="store_true", help="skip the animation (the slowest output)")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="namespace the recorded nodes ran in (/robot1: reads /robot1/joint_states, ...; default /)")
    p.set_defaults(func=run_report)


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last)] index runs where the (N,) ``mask`` is true."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def dmin_summary(run: rd.RunData, robot: Robot, ds: np.ndarray) -> dict:
    """Recomputed d_min (m) and where the links cut the spheres; ``ds`` (N, M, L) clearances."""
    t_s = run.js_t / rd.NS_PER_S
    ids = [s.id for s in run.spheres]
    out: dict = {"sphere_ids": ids, "min_m": None, "per_sphere_min_m": {}, "sim_min_m": None}
    if run.sim_dmin.size:
        out["sim_min_m"] = float(run.sim_dmin.min())
    if ds.size == 0:
        return out
    n, m, links = np.unravel_index(int(np.argmin(ds)), ds.shape)
    out.update(min_m=float(ds[n, m, links]), time_of_min_s=float(t_s[n]), sphere_of_min=ids[m],
               link_of_min=robot.link_names[links],
               per_sphere_min_m={str(i): float(v) for i, v in zip(ids, ds.min(axis=(0, 2)))})
    if run.sim_dmin.size:
        recomputed = np.interp(run.sim_dmin_t, run.js_t, ds.min(axis=(1, 2)))
        out["sim_vs_recomputed_max_abs_m"] = float(np.abs(recomputed - run.sim_dmin).max())
    collisions = []
    for j, sid in enumerate(ids):
        for k in range(robot.n_links):
            for a, b in _intervals(ds[:, j, k] < 0.0):
                collisions.append({"sphere": sid, "link": robot.link_names[k], "from_s": float(t_s[a]),
                                   "to_s": float(t_s[b]), "depth_m": float(-ds[a:b + 1, j, k].min())})
    collisions.sort(key=lambda c: (c["from_s"], -c["depth_m"]))
    out["n_collisions"] = len(collisions)
    out["collisions"] = collisions[:_MAX_COLLISIONS]
    return out


def stability_summary(run: rd.RunData) -> dict:
    """Margins (m) of the recorded stability reports; ``None`` values without reports."""
    r = run.stability
    if not r:
        return {"n_samples": 0}
    zmp, com = np.array([x.zmp_margin for x in r]), np.array([x.com_margin for x in r])
    cop = np.array([x.cop_margin for x in r])
    gap = np.array([np.linalg.norm(x.zmp - x.cop) for x in r])
    return {
        "n_samples": len(r),
        "zmp_margin_min_m": float(zmp.min()),
        "com_margin_min_m": float(com.min()),
        "cop_margin_min_m": float(np.nanmin(cop)) if np.isfinite(cop).any() else None,
        "stable_fraction": float(np.mean([x.stable for x in r])),
        "zmp_inside_throughout": bool(zmp.min() > 0.0),
        "zmp_cop_distance_max_m": float(np.nanmax(gap)) if np.isfinite(gap).any() else None,
    }


def tracking_summary(run: rd.RunData, robot: Robot, error: np.ndarray) -> dict:
    """RMS and largest |measured − commanded| per joint (deg) from the first trajectory on."""
    if error.shape[0] == 0:
        return {"n_samples": 0, "n_trajectories": len(run.trajectories)}
    rms = np.degrees(np.sqrt(np.mean(error**2, axis=0)))
    return {
        "n_samples": int(error.shape[0]),
        "n_trajectories": len(run.trajectories),
        "rms_deg": dict(zip(robot.joint_names, rms.round(6).tolist())),
        "rms_max_deg": float(rms.max()),
        "rms_all_deg": float(np.degrees(np.sqrt(np.mean(error**2)))),
        "max_abs_deg": float(np.degrees(np.abs(error).max())),
    }


def _plan_statuses(run: rd.RunData) -> list[dict]:
    return [{"goal": s["goal"], "level": s["level"], "message": s["message"],
             "planning_ms": s["values"].get("planning_ms")} for s in run.statuses]


def summarize(run: rd.RunData, robot: Robot) -> tuple[dict, dict]:
    """(summary, arrays for the plots) of one run; lengths m, times s (sim), angles deg."""
    base = run.js_base if run.js_base.shape[0] == run.js_q.shape[0] else None
    ds = rd.clearances(robot, run.js_q, run.spheres, base=base)
    first = rd.first_command_index(run)
    error = (run.js_q - rd.commanded_positions(run, robot))[first:] if run.trajectories else np.zeros((0, 16))
    chains = rd.chain_points(robot, run.js_q, base) if run.js_q.shape[0] else np.zeros((0, robot.n_links + 1, 3))
    head = chains[:, -1] if chains.shape[0] else np.zeros((0, 3))
    summary = {
        "topics": dict(sorted(run.counts.items())),
        "missing_topics": run.missing,
        "undecodable_messages": run.skipped,
        "undecodable_first_error": run.first_error,
        "duration_s": float((run.js_t[-1] - run.js_t[0]) / rd.NS_PER_S) if run.js_t.size else None,
        "base_pose": (f"measured (/snake_head/base_pose) for {run.base_measured} of {run.js_q.shape[0]} joint states"
                      if run.base_measured else "modelled (no /snake_head/base_pose in the bag)"),
        "spheres": [{"id": s.id, "centre": list(s.centre), "radius": s.radius} for s in run.spheres],
        "d_min": dmin_summary(run, robot, ds),
        "stability": stability_summary(run),
        "tracking": tracking_summary(run, robot, error),
        "head": {"final_position": head[-1].tolist() if head.shape[0] else None,
                 "path_length_m": float(np.linalg.norm(np.diff(head, axis=0), axis=1).sum()) if head.shape[0] else None},
        "plan_status": _plan_statuses(run),
    }
    arrays = {"ds": ds, "first": first, "error": error, "chains": chains, "head": head}
    return summary, arrays


def _polygons_at(run: rd.RunData) -> list:
    """The support polygon in force at each joint-state stamp (None before the first report)."""
    if not run.stability:
        return [None] * run.js_t.size
    stamps = np.array([r.stamp_ns for r in run.stability])
    idx = np.searchsorted(stamps, run.js_t, side="right") - 1
    return [None if i < 0 else run.stability[i].support_polygon for i in idx]


def _plots(out: Path, run: rd.RunData, robot: Robot, arrays: dict, other, gif: bool) -> tuple[list, dict]:
    from snake_head_sim.tools import report_plots as rp

    made, skipped = [], {}
    t_s = run.js_t / rd.NS_PER_S
    has_js = run.js_t.size > 0
    if has_js and run.spheres:
        other_xy = None
        if other is not None and other[0].js_t.size and other[1]["ds"].size:
            other_xy = (other[0].js_t / rd.NS_PER_S, other[1]["ds"].min(axis=2))
        rp.plot_dmin(out / "dmin.png", t_s, arrays["ds"].min(axis=2), [s.id for s in run.spheres],
                     run.sim_dmin_t / rd.NS_PER_S, run.sim_dmin, other_xy)
        made.append("dmin.png")
    else:
        skipped["dmin.png"] = "needs /joint_states and /snake_head/obstacles"
    if run.stability:
        st = run.stability
        ts = np.array([r.stamp_ns for r in st]) / rd.NS_PER_S
        rp.plot_stability_time(out / "stability.png", ts, [r.zmp_margin for r in st], [r.com_margin for r in st],
                               [r.cop_margin for r in st])
        base = arrays["chains"][0, : robot.n_base_links + 1] if has_js else None
        rp.plot_stability_top(out / "stability_top.png", st[-1].support_polygon, np.array([r.zmp for r in st]),
                              np.array([r.com for r in st]), np.array([r.cop for r in st]), base)
        made += ["stability.png", "stability_top.png"]
    else:
        skipped["stability.png"] = skipped["stability_top.png"] = "needs /snake_head/stability"
    if arrays["error"].shape[0]:
        rp.plot_tracking(out / "tracking.png", t_s[arrays["first"]:], np.degrees(arrays["error"]), robot.joint_names)
        made.append("tracking.png")
    else:
        skipped["tracking.png"] = "needs /joint_states and /snake_head/joint_trajectory"
    if has_js:
        rp.plot_head_path(out / "head_path.png", arrays["head"], run.spheres, arrays["chains"][-1])
        made.append("head_path.png")
        if gif:
            rp.write_animation(out / "robot.gif", t_s, arrays["chains"], run.spheres, _polygons_at(run),
                               robot.ground_z)
            made.append("robot.gif")
    else:
        skipped["head_path.png"] = skipped["robot.gif"] = "needs /joint_states"
    return made, skipped


def write_report(bag: Path, out: Path, robot: Robot, bag_no_avoidance: Path | None = None,
                 gif: bool = True, namespace: str = "/") -> dict:
    """Read the bag(s) of nodes run in ``namespace``, write the plots and ``summary.json`` into
    ``out``; return the summary.

    Raises:
        ValueError: a bag that cannot be read, or holds none of the report topics (one line).
    """
    run = rd.read_run(bag, robot, namespace)
    if len(run.missing) == len(rd.REPORT_TOPICS):
        raise ValueError(f"bag {bag} holds none of the report topics {sorted(run.report_topics)}")
    summary, arrays = summarize(run, robot)
    other = None
    if bag_no_avoidance is not None:
        other_run = rd.read_run(bag_no_avoidance, robot, namespace)
        other_summary, other_arrays = summarize(other_run, robot)
        other = (other_run, other_arrays)
        summary["no_avoidance"] = {"bag": str(bag_no_avoidance), "missing_topics": other_run.missing,
                                   "d_min": other_summary["d_min"], "stability": other_summary["stability"]}
    out.mkdir(parents=True, exist_ok=True)
    made, skipped = _plots(out, run, robot, arrays, other, gif)
    summary = {"bag": str(bag), "bag_notes": run.notes, "plots": made, "skipped_plots": skipped, **summary}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False, default=_json_default) + "\n")
    return summary


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def run_report(args: argparse.Namespace) -> int:
    from snake_head_planner.model.robot import load_robot

    try:
        robot = load_robot(args.robot)
        summary = write_report(args.bag, args.out, robot, args.bag_no_avoidance, gif=not args.no_gif,
                               namespace=args.namespace)
    except (OSError, ValueError) as exc:
        raise CommandError(in_words(exc)) from None
    for note in summary["bag_notes"]:  # the same warnings bag-info and replay give
        print(f"snake-head report: {args.bag}: {note}", file=sys.stderr)
    if summary["missing_topics"]:
        print(f"snake-head report: {args.bag} lacks {', '.join(summary['missing_topics'])}; skipped "
              f"{', '.join(summary['skipped_plots']) or 'no plot'}", file=sys.stderr)
    d = summary["d_min"]
    parts = [f"wrote {len(summary['plots'])} plot(s) and summary.json to {args.out}"]
    if d.get("min_m") is not None:
        parts.append(f"d_min {d['min_m'] * 1e3:.2f} mm")
    if summary["stability"].get("n_samples"):
        parts.append(f"ZMP margin >= {summary['stability']['zmp_margin_min_m'] * 1e3:.1f} mm")
    if summary["tracking"].get("n_samples"):
        parts.append(f"tracking RMS <= {summary['tracking']['rms_max_deg']:.2f} deg")
    print(", ".join(parts))
    return 0
