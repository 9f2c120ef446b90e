"""Offline planning commands of ``snake-head`` (no ROS): ``plan`` (``scenario`` lives in
:mod:`~snake_head_planner.cli.scenario_command`).

Each command prints its result on stdout, a one-line reason on stderr when something fails,
and exits non-zero then.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from snake_head_planner.discretize.modified import ModifiedOptions
from snake_head_planner.judge.acceptance import Acceptance
from snake_head_planner.model.config import read_text_file
from snake_head_planner.model.param_spec import by_name, cli_help
from snake_head_planner.model.robot import Robot, load_robot
from snake_head_planner.motion.plan import METHODS, Plan, PlanOptions, plan_head_pose, plan_to_dict
from snake_head_planner.motion.planner_params import PARAMETERS
from snake_head_planner.studies.scenario import load_spheres

_PARAM = by_name(PARAMETERS)  # the planner node's parameters: the options of the same settings follow them


class CommandError(Exception):
    """A failure the command reports as one line on stderr (exit status 1)."""


def add_plan_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan one head pose offline and print the result",
                       description="Plan the configuration that puts the head tip at a goal point with a goal "
                                   "end tangent (world frame, metres).")
    p.add_argument("--position", nargs=3, type=float, metavar=("X", "Y", "Z"), help="head tip goal, m")
    p.add_argument("--tangent", nargs=3, type=float, metavar=("TX", "TY", "TZ"), help="desired end tangent r_a")
    p.add_argument("--batch", type=Path, metavar="FILE",
                   help='JSON lines {"position": [x, y, z], "tangent": [tx, ty, tz]}; one JSON result per line')
    p.add_argument("--k", type=float, default=_PARAM["k"].default, help=cli_help(_PARAM["k"]))
    p.add_argument("--method", choices=METHODS, default=_PARAM["method"].default,
                   help=cli_help(_PARAM["method"], "auto: the paper's energy gate; curvature_torsion; modified "
                                                   "(always optimise)"))
    p.add_argument("--energy-threshold", type=float, default=_PARAM["energy_threshold"].default, metavar="E_T",
                   help=cli_help(_PARAM["energy_threshold"]))
    p.add_argument("--window", type=int, default=_PARAM["window"].default, metavar="M0",
                   help=cli_help(_PARAM["window"]))
    add_head_arguments(p)
    p.add_argument("--obstacles", type=Path, metavar="FILE",
                   help="YAML list of spheres {id, centre: [x, y, z], radius} (m, world frame), or a scenario "
                        "file: plan around them by degree elevation (Algorithm 1)")
    p.add_argument("--robot", type=Path, default=None, help="robot description (default config/robot.yaml)")
    p.add_argument("--json", action="store_true", help="print the SPEC §5 JSON object")
    p.set_defaults(func=run_plan)


def add_head_arguments(p: argparse.ArgumentParser) -> None:
    """The head-pose constraint's options (plan and trajectory commands)."""
    tip, angle = _PARAM["head_tolerance"], _PARAM["head_angle_tolerance"]
    p.add_argument("--head-tolerance", type=float, default=tip.default, metavar="M", help=cli_help(tip))
    p.add_argument("--head-angle-tolerance", type=float, default=math.degrees(angle.default), metavar="DEG",
                   help=cli_help(angle, f"{angle.description}, in degrees", f"{math.degrees(angle.default):g} deg"))
    p.add_argument("--no-head-constraint", action="store_true",
                   help="the paper's weighted head pull only: report the head error instead of refusing it")


def head_options(args: argparse.Namespace) -> dict:
    """ModifiedOptions keywords of the head-constraint options; CommandError for bad values."""
    for name, value in (("--head-tolerance", args.head_tolerance),
                        ("--head-angle-tolerance", args.head_angle_tolerance)):
        if not (math.isfinite(value) and value > 0.0):
            raise CommandError(f"{name} must be a positive number, got {value}")
    return {"head_constraint": not args.no_head_constraint, "head_tolerance": args.head_tolerance,
            "head_angle_tolerance": math.radians(args.head_angle_tolerance)}


def _options(args: argparse.Namespace, robot: Robot) -> PlanOptions:
    if not (args.k >= 0 and math.isfinite(args.k)):
        raise CommandError(f"--k must be a length >= 0 (0: a quarter of the upper part), got {args.k}")
    n_upper = robot.n_links - robot.n_base_links
    if not 1 <= args.window <= n_upper:
        raise CommandError(f"--window must be 1..{n_upper} links (the upper part has {n_upper}), got {args.window}")
    try:
        modified = ModifiedOptions(energy_threshold=args.energy_threshold, window=args.window, **head_options(args))
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    obstacles = ()
    if getattr(args, "obstacles", None) is not None:
        try:
            obstacles = load_spheres(args.obstacles)
        except ValueError as exc:
            raise CommandError(str(exc)) from None
    return PlanOptions(k=args.k or None, method=args.method, modified=modified, obstacles=obstacles)


def _load_robot(path: Path | None) -> Robot:
    try:
        return load_robot(path)
    except (OSError, ValueError) as exc:
        raise CommandError(str(exc)) from None


def _summary(robot: Robot, plan: Plan) -> str:
    d = plan_to_dict(robot, plan)
    q = np.degrees(plan.q)
    status = plan.status if plan.ok else f"{plan.status} ({plan.reason_code})"
    lines = [
        f"status: {status}  method: {d['method']}  planning: {plan.planning_ms:.2f} ms",
        f"goal: {np.round(plan.goal, 4).tolist()}  tangent: {np.round(plan.tangent, 4).tolist()}",
        f"control points (degree {d['degree']}): {np.round(plan.backbone.control_points, 4).tolist()}",
        f"discretization error E_nm (Eq. 17): {d['discretization_error']:.6f}",
        f"head tip error: {plan.head_error * 1e3:.2f} mm  head direction error: "
        f"{math.degrees(plan.head_angle_error):.2f} deg",
        f"max local energy (Eq. 23): {max(d['local_energy']):.3f} 1/m"
        + ("" if d["first_optimized_link"] is None else
           f"  (optimised from link_{d['first_optimized_link']}; E_nm with s(t_m): {d['discretization_error_stm']:.6f})"),
        f"validity: {'valid' if d['valid'] else 'INVALID: ' + plan.reason}  stability margin "
        f"{d['stability_margin'] * 1e3:.1f} mm  ground clearance {d['min_ground_clearance'] * 1e3:.1f} mm  "
        f"self distance {d['min_self_distance'] * 1e3:.1f} mm",
        "joint angles (deg): " + " ".join(f"{name}={v:.2f}" for name, v in zip(robot.joint_names, q)),
    ]
    if d["min_obstacle_distance"] is not None:
        closest = d["obstacle_closest"]
        av = plan.avoidance
        moves = "" if av is None else f"  avoidance: {av.iterations} moves, {av.rounds} discretizations ({av.message})"
        lines.insert(-1, f"obstacles: d_min {d['min_obstacle_distance'] * 1e3:.2f} mm ({closest['link']} / sphere "
                         f"{closest['sphere']}), degree {d['degree']}" + moves)
    return "\n".join(lines)


def run_plan(args: argparse.Namespace) -> int:
    if args.batch is None and (args.position is None or args.tangent is None):
        raise CommandError("plan needs --position X Y Z and --tangent TX TY TZ, or --batch FILE")
    if args.batch is not None and (args.position is not None or args.tangent is not None):
        raise CommandError("give either --batch or --position/--tangent, not both")
    robot = _load_robot(args.robot)
    options = _options(args, robot)
    if args.batch is not None:
        return _run_batch(robot, options, args.batch)
    plan = plan_head_pose(robot, args.position, args.tangent, options)
    if args.json:
        print(json.dumps(plan_to_dict(robot, plan, options.modified.energy_threshold)))
    elif plan.discretization is not None:
        print(_summary(robot, plan))
    if not plan.ok:
        print(f"snake-head plan: {plan.reason}", file=sys.stderr)
        return 1
    return 0


def _run_batch(robot: Robot, options: PlanOptions, path: Path) -> int:
    try:
        lines = read_text_file(path, "batch file").splitlines()
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    failed = 0
    acceptance = Acceptance(robot)  # one collision model for the whole batch
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            goal = json.loads(line)
            if not isinstance(goal, dict) or "position" not in goal or "tangent" not in goal:
                raise ValueError('expected an object with "position" and "tangent"')
            plan = plan_head_pose(robot, goal["position"], goal["tangent"], options, acceptance=acceptance)
            result = plan_to_dict(robot, plan, options.modified.energy_threshold)
        except ValueError as exc:  # json.JSONDecodeError is a ValueError
            result = {"status": "error", "reason": f"line {number}: {exc}", "reason_code": "bad_input"}
        result["line"] = number
        failed += result["status"] != "ok"
        print(json.dumps(result), flush=True)
    if failed:
        print(f"snake-head plan: {failed} of the goals in {path} could not be planned", file=sys.stderr)
        return 1
    return 0
