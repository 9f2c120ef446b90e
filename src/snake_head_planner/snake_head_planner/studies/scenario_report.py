"""What a planned scenario run looks like to a user: its JSON object, its table and its d_min plot
(``snake-head scenario``, Figs. 20-22)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from snake_head_planner.model.tolerances import TOLERANCE_LENGTH
from snake_head_planner.studies.scenario import Keyframe, ScenarioRun

_PLOT_TOP = 0.03  # m, top of the d_min plot's axis


def keyframe_to_dict(keyframe: Keyframe) -> dict:
    """The per-keyframe numbers of ``snake-head scenario --json``."""
    plan = keyframe.plan
    disc, val, av = plan.discretization, plan.validity, plan.avoidance
    return {
        "index": keyframe.index,
        "name": keyframe.waypoint.name,
        "position": list(keyframe.waypoint.position),
        "tangent": list(keyframe.waypoint.tangent),
        "status": plan.status,
        "reason": plan.reason,
        "reason_code": plan.reason_code,
        "min_obstacle_distance": keyframe.d_min,
        "degree": keyframe.degree,
        "avoidance_iterations": keyframe.iterations,
        "discretizations": None if av is None else av.rounds + av.estimates,
        "discretization_error": None if disc is None else disc.error,
        "stability_margin": None if val is None else float(val.stability.margin),
        "valid": None if val is None else bool(val.valid),
        "joint_jump": keyframe.joint_jump,
        "joint_jump_joint": keyframe.jump_joint,
        "joint_positions": None if plan.q is None else plan.q.tolist(),
        "control_points": None if plan.backbone is None else plan.backbone.control_points.tolist(),
        "planning_ms": plan.planning_ms,
    }


def run_to_dict(run: ScenarioRun) -> dict:
    """The JSON object of ``snake-head scenario --json``."""
    d_min = run.d_min
    return {
        "scenario": run.scenario.name,
        "avoidance": run.avoidance,
        "ok": run.ok,
        "spheres": [{"id": s.id, "centre": list(s.centre), "radius": s.radius} for s in run.scenario.spheres],
        "tolerance_length": TOLERANCE_LENGTH,
        "max_joint_jump_allowed": run.scenario.max_joint_jump,
        "max_joint_jump": run.max_joint_jump,
        "min_obstacle_distance": None if np.all(np.isnan(d_min)) else float(np.nanmin(d_min)),
        "failures": run.failures(),
        "keyframes": [keyframe_to_dict(k) for k in run.keyframes],
    }


def format_run(run: ScenarioRun) -> str:
    """A per-keyframe table: d_min, degree, moves, E_nm, stability margin, joint jump."""
    mode = "with avoidance" if run.avoidance else "without avoidance"
    lines = [f"scenario {run.scenario.name!r} {mode}: {len(run.keyframes)} keyframes, "
             f"{len(run.scenario.spheres)} spheres",
             f"{'#':>3} {'name':<8} {'status':<14} {'d_min mm':>9} {'degree':>6} {'moves':>5} {'E_nm':>8} "
             f"{'margin mm':>9} {'jump deg':>8} {'ms':>6}"]
    for k in run.keyframes:
        plan = k.plan
        val, disc = plan.validity, plan.discretization
        status = "ok" if k.ok else k.reason_code
        lines.append(
            f"{k.index:>3} {k.waypoint.name:<8} {status:<14} "
            f"{_num(k.d_min, 1e3, '.2f'):>9} {_num(k.degree, 1, 'd'):>6} {k.iterations:>5} "
            f"{_num(None if disc is None else disc.error, 1, '.5f'):>8} "
            f"{_num(None if val is None else val.stability.margin, 1e3, '.1f'):>9} "
            f"{_num(None if k.joint_jump is None else math.degrees(k.joint_jump), 1, '.1f'):>8} {plan.planning_ms:>6.0f}")
    d_min = run.d_min
    jump = run.max_joint_jump
    lines.append(f"d_min over the run: {_num(None if np.all(np.isnan(d_min)) else float(np.nanmin(d_min)), 1e3, '.2f')} mm; "
                 f"largest joint jump: {_num(None if jump is None else math.degrees(jump), 1, '.1f')} deg "
                 f"(bound {math.degrees(run.scenario.max_joint_jump):.1f} deg)")
    return "\n".join(lines)


def _num(value, scale: float, fmt: str) -> str:
    return "-" if value is None else format(value * scale if scale != 1 else value, fmt)


def plot_runs(with_avoidance: ScenarioRun, without_avoidance: ScenarioRun, path: str | Path) -> None:
    """d_min per keyframe with and without avoidance (the offline Fig. 22) as a PNG.

    The y axis stops at _PLOT_TOP (the far keyframes of an approach would flatten the region
    around zero that matters); keyframes above it are marked at the top with their value.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k.waypoint.name for k in with_avoidance.keyframes]
    x = np.arange(len(names))
    on = with_avoidance.d_min * 1e3
    off = without_avoidance.d_min * 1e3
    low = min(-2.0, float(np.nanmin(np.concatenate((on, off)))) * 1.15)
    top = _PLOT_TOP * 1e3
    fig, ax = plt.subplots(figsize=(max(6.4, 0.3 * len(names) + 2.5), 4.2), dpi=120)
    ax.axhspan(low, 0.0, color="#d62728", alpha=0.07, lw=0)
    ax.axhline(0.0, color="#d62728", lw=1.0, ls="--", label="collision: $d_{min} \\leq 0$")
    ax.plot(x, np.minimum(off, top), "o-", color="#7f7f7f", ms=4, lw=1.4, label="without avoidance (quartic)")
    ax.plot(x, np.minimum(on, top), "s-", color="#1f77b4", ms=4, lw=1.8, label="with avoidance (degree elevation)")
    for k in with_avoidance.keyframes:
        if k.degree is not None and k.degree > 4 and k.d_min is not None:
            ax.annotate(f"deg {k.degree}", (k.index, min(k.d_min * 1e3, top)), textcoords="offset points",
                        xytext=(0, 7), ha="center", fontsize=7, color="#1f77b4")
    for i in np.flatnonzero(np.nan_to_num(on, nan=-np.inf) > top):
        ax.annotate(f"{on[i]:.0f}", (i, top), textcoords="offset points", xytext=(0, -12), ha="center",
                    fontsize=7, color="#555555")
    ax.set_ylim(low, top * 1.08)
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=0 if len(names) <= 30 else 90, fontsize=8)
    ax.set_xlabel("keyframe (head waypoint)")
    ax.set_ylabel("$d_{min}$ (mm)")
    ax.set_title(f"{with_avoidance.scenario.name}: smallest link–sphere clearance $d_{{min}}$ per keyframe "
                 f"(axis cut at {top:.0f} mm)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
