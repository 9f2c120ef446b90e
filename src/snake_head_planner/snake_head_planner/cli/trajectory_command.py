"""``snake-head trajectory``: the planner node's core offline (SPEC §5).

From a start state (the rest pose, or a JSON file with ``q`` and optionally ``qd``, ``qdd``,
16 values each, rad, rad/s, rad/s²) to a head goal: the checked JointTrajectory the planner
node would publish, with the node's declared settings (:mod:`~snake_head_planner.motion.planner_params`), the paper's head path
first and the joint-space (OMPL) fallback when it is refused. Prints status, reason,
reason_code, motion (head_path or joint_space), duration, planning time and margins; with
``--points`` the trajectory points (t, q, qd, qdd). Exit 1 with one line on stderr when refused.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from snake_head_planner.cli.plan_command import CommandError, add_head_arguments, head_options
from snake_head_planner.model.config import read_yaml_file
from snake_head_planner.model.param_spec import by_name, cli_help
from snake_head_planner.model.robot import Robot, load_robot
from snake_head_planner.motion.planner_params import PARAMETERS, load_defaults
from snake_head_planner.studies.scenario import load_spheres


def add_trajectory_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("trajectory", help="plan a checked joint trajectory to a head goal offline (the planner node's core)",
                       description="Plan the trajectory the planner node would publish, from the rest pose or a "
                                   "given joint state, to a head goal (world frame, m).")
    p.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="head tip goal, m")
    p.add_argument("--tangent", nargs=3, type=float, required=True, metavar=("TX", "TY", "TZ"), help="end tangent r_a")
    p.add_argument("--from", dest="start", default="rest", metavar="rest|FILE",
                   help='start state: "rest" (default) or a JSON file {"q": [16], "qd": [16], "qdd": [16]} (rad...)')
    p.add_argument("--obstacles", type=Path, metavar="FILE", help="spheres: a YAML list or a scenario file")
    param = by_name(PARAMETERS)
    p.add_argument("--planning-work", type=int, default=param["planning_work"].default, metavar="N",
                   help=cli_help(param["planning_work"], "budget of the joint-space planner"))
    p.add_argument("--planning-time", type=float, default=param["planning_time"].default, metavar="S",
                   help=cli_help(param["planning_time"], "wall-clock safety cap of the joint-space planner"))
    p.add_argument("--seed", type=int, default=param["seed"].default, help=cli_help(param["seed"]))
    p.add_argument("--no-joint-space", action="store_true", help="the head path only, no joint-space fallback")
    add_head_arguments(p)
    p.add_argument("--robot", type=Path, default=None, help="robot description (default config/robot.yaml)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--points", action="store_true", help="also print the trajectory points (t, q, qd, qdd)")
    p.set_defaults(func=run_trajectory)


def _start_state(robot: Robot, start: str):
    from snake_head_planner.motion.trajectory import MotionState, rest_state

    if start == "rest":
        return rest_state(robot)
    doc = read_yaml_file(start, "start state file")  # JSON is YAML
    if not isinstance(doc, dict) or "q" not in doc:
        raise ValueError(f"start state file {start}: expected an object with \"q\" (and optionally \"qd\", \"qdd\")")
    values = {}
    for key in ("q", "qd", "qdd"):
        raw = doc.get(key, [0.0] * robot.n_joints)
        try:
            arr = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            arr = np.empty(0)
        if arr.shape != (robot.n_joints,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"start state file {start}: {key!r} must be {robot.n_joints} finite numbers")
        values[key] = arr
    return MotionState(values["q"], values["qd"], values["qdd"])


def _config(args: argparse.Namespace):
    from snake_head_planner.motion.trajectory import config_from_parameters

    params = load_defaults()
    head = head_options(args)
    params["head_tolerance"] = head["head_tolerance"]
    params["head_angle_tolerance"] = head["head_angle_tolerance"]
    if not (math.isfinite(args.planning_time) and 0.0 < args.planning_time <= 600.0):
        raise CommandError(f"--planning-time must be in (0, 600] s, got {args.planning_time}")
    params["planning_time"] = args.planning_time
    if args.planning_work < 1:
        raise CommandError(f"--planning-work must be a whole number of state checks >= 1, got {args.planning_work}")
    params["planning_work"] = args.planning_work
    params["seed"] = args.seed
    if args.no_joint_space:
        params["joint_space"] = False
    config = config_from_parameters(params)
    if not head["head_constraint"]:
        import dataclasses

        modified = dataclasses.replace(config.plan_options.modified, head_constraint=False)
        config = dataclasses.replace(config, plan_options=dataclasses.replace(config.plan_options, modified=modified))
    return config


def result_to_dict(robot: Robot, result, points: bool) -> dict:
    """The JSON object of ``snake-head trajectory --json``."""
    traj, plan, info = result.trajectory, result.goal_plan, result.joint_path
    out = {
        "status": result.status, "reason": result.reason, "reason_code": str(result.reason_code),
        "motion": result.motion or None, "duration": None if traj is None else traj.duration,
        "planning_ms": result.planning_ms, "min_zmp_margin": result.min_zmp_margin,
        "min_com_margin": result.min_com_margin, "min_obstacle_distance": result.min_obstacle_distance,
        "min_self_distance": result.min_self_distance, "min_ground_clearance": result.min_ground_clearance,
        "slowdown": result.slowdown, "keyframes_dropped": list(result.keyframes_dropped),
        "head_position_error": None if plan is None else plan.head_error,
        "head_direction_error": None if plan is None else plan.head_angle_error,
        "joint_space": None if info is None else {
            "status": info.status, "reason": info.reason, "planner": info.planner, "seconds": info.seconds,
            "validity_checks": info.validity_checks, "length": info.length, "exhausted": info.exhausted},
        "joint_names": list(robot.joint_names),
    }
    if points and traj is not None:
        out["points"] = [{"t": float(t), "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist()}
                         for t, q, qd, qdd in zip(traj.times, traj.positions, traj.velocities, traj.accelerations)]
    return out


def _num(value, scale: float, unit: str) -> str:
    return "-" if value is None else f"{value * scale:.1f} {unit}"


def run_trajectory(args: argparse.Namespace) -> int:
    from snake_head_planner.motion.trajectory import plan_trajectory

    try:
        robot = load_robot(args.robot)
        config = _config(args)
        start = _start_state(robot, args.start)
        obstacles = load_spheres(args.obstacles) if args.obstacles is not None else None
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    result = plan_trajectory(robot, start, args.position, args.tangent, config, obstacles)
    out = result_to_dict(robot, result, args.points)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"status: {result.status}{'' if result.ok else f' ({result.reason_code})'}  motion: {out['motion'] or '-'}"
              f"  planning: {result.planning_ms:.0f} ms")
        if result.ok:
            print(f"duration: {out['duration']:.2f} s, {result.trajectory.times.size} points; ZMP margin "
                  f"{_num(result.min_zmp_margin, 1e3, 'mm')}, CoM margin {_num(result.min_com_margin, 1e3, 'mm')}, "
                  f"d_min {_num(result.min_obstacle_distance, 1e3, 'mm')}, self distance "
                  f"{_num(result.min_self_distance, 1e3, 'mm')}; head tip error "
                  f"{_num(out['head_position_error'], 1e3, 'mm')}")
            if args.points:
                for p in out["points"]:
                    print(f"t = {p['t']:.3f} s  q = {np.round(p['q'], 4).tolist()}")
    if not result.ok:
        print(f"snake-head trajectory: refused ({result.reason_code}): {result.reason}", file=sys.stderr)
        return 1
    return 0
