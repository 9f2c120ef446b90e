"""Discretization quality over random reachable goals: curvature–torsion (Eqs. 8–10), the
modified method (Eq. 24, our default) and a plain least-squares baseline.

Not a test: `./dev run python bench/discretization.py [--goals 1000] [--seed 0]`.
Goals as in bench/plan_latency.py (head tip 0.15–0.65 m from P0, upper half space, random
tangent); goals without a backbone (no arc-length root) are drawn again.

Baseline ("plain LSQ"): the nine upper joints (joint_8..joint_16) fitted at once so that the
joints 9..16 and the head tip land on the curve at the chain's own arc lengths s_i (bounded
least squares from the curvature–torsion angles).

E_nm is given two ways: Eq. (17) as printed (curve and chain compared at equal arc length s,
normalised by L²) and with the paper's s(t_m) convention for the modified method (each link
matched to the curve between its end points' knots, normalised by s(t_m)², Sec. 2.3.2; for
curvature–torsion and the baseline the knots are the s_i, so both conventions agree there).

``--ceilings`` also asks what limits the reduction on the hard curves (CT E_nm >= 0.04): their
largest upper-part curvature against what the chain can bend (a ±99° joint every two 86.5 mm
links: about 10 1/m about one axis), how many fits end with a joint on a limit, and the median
reduction without joint limits, from the best of three starts, and with the head left free.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plan_latency import random_goals  # noqa: E402
from snake_head_planner.curves import bezier  # noqa: E402
from snake_head_planner.curves.backbone import base_arc, build_backbone  # noqa: E402
from snake_head_planner.discretize import modified  # noqa: E402
from snake_head_planner.discretize.discretization import (  # noqa: E402
    discretization_error,
    discretize_curvature_torsion,
    sample_backbone,
)
from snake_head_planner.discretize.head_search import HeadSearch  # noqa: E402
from snake_head_planner.discretize.modified import ModifiedOptions, discretize_modified  # noqa: E402
from snake_head_planner.judge.validity import check_configuration  # noqa: E402
from snake_head_planner.model.kinematics import chain_points, link_frames  # noqa: E402
from snake_head_planner.model.reasons import Refusal
from snake_head_planner.model.robot import load_robot  # noqa: E402

HARD_E_NM = 0.04  # curvature-torsion E_nm from which a curve counts as hard (Fig. 7(b)-like)


def plain_least_squares(robot, backbone, samples, q0):
    """The baseline: joints 8..16 so that chain points 9..17 hit C(s_9..s_17)."""
    joints = np.arange(robot.n_base_links - 1, robot.n_joints)
    targets = bezier.evaluate(backbone.control_points, samples.knot_parameters[1:])

    def residual(x):
        q = q0.copy()
        q[joints] = x
        return (chain_points(robot, q)[robot.n_base_links + 1 :] - targets).ravel()

    sol = least_squares(residual, q0[joints].clip(robot.lower_limits[joints], robot.upper_limits[joints]),
                        bounds=(robot.lower_limits[joints], robot.upper_limits[joints]), method="trf")
    q = q0.copy()
    q[joints] = sol.x
    return q


def head_errors(robot, backbone, q):
    frames = link_frames(robot, q)
    tip = chain_points(robot, q)[-1]
    angle = math.degrees(math.acos(np.clip(frames[-1, :3, 0] @ backbone.tangent, -1.0, 1.0)))
    return float(np.linalg.norm(tip - backbone.goal)), angle


def ceilings(robot, hard_cases, options) -> None:
    """Print what bounds the hard-curve reduction (see the module docstring).

    ``hard_cases``: (backbone, samples, curvature-torsion result, default fit's ModifiedResult,
    plain-LSQ angles) per hard curve, as the main loop computed them."""
    if not hard_cases:
        print("\nno hard curves among these goals: no ceilings to study (draw more with --goals)")
        return
    free_robot = dataclasses.replace(robot, lower_limits=np.full(robot.n_joints, -np.pi),
                                     upper_limits=np.full(robot.n_joints, np.pi))
    free_head = dataclasses.replace(options, head_position_weight=0.0, head_tangent_weight=0.0)
    nb = robot.n_base_links
    out = {k: [] for k in ("kmax", "at_limit", "e_ct", "default", "no_limits", "best_of_3", "free_head")}
    for bb, samples, ct, info, q_lsq in tqdm(hard_cases, desc="ceilings", file=sys.stderr):
        out["kmax"].append(samples.kappa[nb:].max())
        out["at_limit"].append(len(info.at_limit))
        out["e_ct"].append(ct.error)
        out["default"].append(ct.error / info.error_stm)
        out["no_limits"].append(ct.error / discretize_modified(free_robot, bb, samples, options)[1].error_stm)
        starts = (ct.q, q_lsq)
        best = min([info.error_stm] + [discretize_modified(robot, bb, samples, options, initial_q=q)[1].error_stm
                                       for q in starts])
        out["best_of_3"].append(ct.error / best)
        out["free_head"].append(ct.error / discretize_modified(robot, bb, samples, free_head)[1].error_stm)
    col = {k: np.array(v) for k, v in out.items()}
    print()
    print(f"ceilings on the {len(hard_cases)} hard curves: largest upper-part curvature min "
          f"{col['kmax'].min():.1f}, median {np.median(col['kmax']):.1f} 1/m; fits with a joint on a limit "
          f"{np.mean(col['at_limit'] > 0):.0%}")
    for k in range(0, 4):
        sel = col["at_limit"] == k if k < 3 else col["at_limit"] >= k
        if sel.any():
            print(f"  {'>= ' if k == 3 else ''}{k} joints on a limit: {sel.sum()} curves, reduction median "
                  f"{np.median(col['default'][sel]):.2f}x")
    for lo, hi in ((HARD_E_NM, 0.06), (0.06, 0.1), (0.1, np.inf)):
        sel = (col["e_ct"] >= lo) & (col["e_ct"] < hi)
        if sel.any():
            print(f"  CT E_nm in [{lo}, {hi}): {sel.sum()} curves, reduction median {np.median(col['default'][sel]):.2f}x")
    print("| hard-curve reduction, median | default | no joint limits | best of 3 starts (windows, CT, plain LSQ) "
          "| head free (no tip or tangent pull) |")
    print("|---|---|---|---|---|")
    print(f"| s(t_m) convention | {np.median(col['default']):.2f}x | {np.median(col['no_limits']):.2f}x | "
          f"{np.median(col['best_of_3']):.2f}x | {np.median(col['free_head']):.2f}x |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ceilings", action="store_true", help="also study what bounds the hard-curve reduction")
    parser.add_argument("--head-constraint", action="store_true",
                        help="the head pose as a constraint (1 mm / 2 deg); default off, the weighted pull")
    parser.add_argument("--no-head-search", action="store_true",
                        help="with --head-constraint: give the head pose up when the curve fits miss it, without "
                             "the search of the head pose alone (what the search adds, side by side)")
    args = parser.parse_args()
    robot = load_robot()
    options = ModifiedOptions(head_constraint=args.head_constraint)
    if args.no_head_search:
        modified._head_search_fit = lambda *a, **k: (None, HeadSearch(np.empty((0, robot.n_joints)), np.inf, np.inf, 0))
    rng = np.random.default_rng(args.seed)
    p0 = base_arc(robot).end
    backbones = []
    while len(backbones) < args.goals:
        for goal, tangent in zip(*random_goals(rng, p0, args.goals)):
            try:
                backbones.append(build_backbone(robot, goal, tangent))
            except Refusal:
                continue
    backbones = backbones[: args.goals]
    discretize_modified(robot, backbones[0], sample_backbone(robot, backbones[0]))  # warm-up
    rows, hard_cases = [], []
    for bb in tqdm(backbones, desc="goals", file=sys.stderr):
        samples = sample_backbone(robot, bb)
        ct = discretize_curvature_torsion(robot, bb, samples)
        start, cpu = time.perf_counter(), time.process_time()
        mod, info = discretize_modified(robot, bb, samples, options)
        ms, cpu_ms = (time.perf_counter() - start) * 1e3, (time.process_time() - cpu) * 1e3
        q_lsq = plain_least_squares(robot, bb, samples, ct.q)
        e_lsq = discretization_error(robot, samples, link_frames(robot, q_lsq))
        rows.append({
            "e_ct": ct.error, "e_mod": mod.error, "e_mod_stm": info.error_stm, "e_lsq": e_lsq,
            "tip_ct": head_errors(robot, bb, ct.q), "tip_mod": head_errors(robot, bb, mod.q),
            "tip_lsq": head_errors(robot, bb, q_lsq),
            "valid_ct": check_configuration(robot, ct.q).valid, "valid_mod": check_configuration(robot, mod.q).valid,
            "over": info.first_link is not None, "ms": ms, "cpu_ms": cpu_ms,
            "met": info.head_met, "refits": info.head_refits,
        })
        if ct.error >= HARD_E_NM:
            hard_cases.append((bb, samples, ct, info, q_lsq))
    col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    hard = col["e_ct"] >= HARD_E_NM
    over = col["over"]
    print(f"{len(rows)} goals with a backbone (seed {args.seed}); E_t = {options.energy_threshold} 1/m, "
          f"m0 = {options.window}; {hard.sum()} hard (curvature–torsion E_nm >= {HARD_E_NM}), {over.sum()} over E_t")
    print()
    print("| method | E_nm median | E_nm p90 | reduction, median (all over E_t) | reduction, median (hard) "
          "| head tip median mm | head tip p90 mm | head angle median deg | head angle p90 deg | fully valid |")
    print("|---|---|---|---|---|---|---|---|---|---|")

    def line(name, e, tip, valid):
        red_all = np.median(col["e_ct"][over] / e[over])
        red_hard = np.median(col["e_ct"][hard] / e[hard]) if hard.any() else float("nan")
        tips, angles = tip[:, 0] * 1e3, tip[:, 1]
        valid_text = "—" if valid is None else f"{valid.mean():.1%}"
        print(f"| {name} | {np.median(e):.5f} | {np.percentile(e, 90):.5f} | {red_all:.2f}x | {red_hard:.2f}x | "
              f"{np.median(tips):.2f} | {np.percentile(tips, 90):.2f} | {np.median(angles):.2f} | "
              f"{np.percentile(angles, 90):.2f} | {valid_text} |")

    line("curvature–torsion (Eq. 17)", col["e_ct"], col["tip_ct"], col["valid_ct"])
    line("plain LSQ, 9 upper joints (Eq. 17)", col["e_lsq"], col["tip_lsq"], None)
    line("modified (Eq. 17 as printed)", col["e_mod"], col["tip_mod"], col["valid_mod"])
    line("modified (s(t_m) convention)", col["e_mod_stm"], col["tip_mod"], col["valid_mod"])
    met = col["met"]
    tips, angles = col["tip_mod"][:, 0] * 1e3, col["tip_mod"][:, 1]
    within = (tips <= options.head_tolerance * 1e3 + 1e-9) & (angles <= math.degrees(options.head_angle_tolerance) + 1e-9)
    print()
    print(f"head constraint {'on' if options.head_constraint else 'off'} (tolerance {options.head_tolerance * 1e3:g} mm / "
          f"{math.degrees(options.head_angle_tolerance):g} deg): {met.sum()} met ({np.sum(within & met)} of them within tolerance measured on the chain), "
          f"{(~met).sum()} head_unreachable; refits median {np.median(col['refits']):.0f}, max {col['refits'].max()}")
    if (~met).any():
        print(f"  unreachable misses: tip median {np.median(tips[~met]):.2f} mm, max {tips[~met].max():.1f} mm; "
              f"angle median {np.median(angles[~met]):.2f} deg, max {angles[~met].max():.1f} deg")
    if met.any():
        e_met = col["e_mod_stm"][met]
        red = col["e_ct"][met & hard] / col["e_mod_stm"][met & hard]
        print(f"  met goals: E_nm (s(t_m)) median {np.median(e_met):.5f}, hard-curve reduction median "
              f"{np.median(red) if red.size else float('nan'):.2f}x over {red.size} hard curves")
    print()
    print(f"modified-method latency: p50 {np.percentile(col['ms'], 50):.1f} ms, p95 {np.percentile(col['ms'], 95):.1f} ms, "
          f"max {col['ms'].max():.1f} ms; CPU time p50 {np.percentile(col['cpu_ms'], 50):.1f} ms, "
          f"p95 {np.percentile(col['cpu_ms'], 95):.1f} ms (the VM's wall clock swings up to 2x between runs)")
    if args.ceilings:
        ceilings(robot, hard_cases, options)


if __name__ == "__main__":
    main()
