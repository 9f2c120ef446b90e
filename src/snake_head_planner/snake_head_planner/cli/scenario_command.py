"""``snake-head scenario FILE``: plan a scenario's head waypoints offline through its spheres.

Prints one line per keyframe (d_min, Bézier degree, avoidance moves, E_nm, stability margin,
largest joint jump), or the JSON object of :func:`scenario_report.run_to_dict` with ``--json``;
``--plot PNG`` also plans the other variant and draws d_min per keyframe with and without
avoidance (the offline Fig. 22). Exits 0 when every keyframe is valid, clear of the spheres
and within the joint-jump bound, 1 with a one-line reason otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from snake_head_planner.cli.plan_command import CommandError
from snake_head_planner.model.robot import Robot, load_robot
from snake_head_planner.studies.scenario import load_scenario, run_scenario
from snake_head_planner.studies.scenario_report import format_run, plot_runs, run_to_dict


def add_scenario_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenario", help="plan a scenario's head waypoints offline through its spheres",
                       description="Plan every head waypoint of a scenario file (spheres + waypoints, YAML) in order, "
                                   "each warm-started from the previous keyframe, and report per keyframe.")
    p.add_argument("file", type=Path, metavar="FILE", help="scenario file, e.g. config/scenarios/paper_obstacles.yaml")
    p.add_argument("--no-avoidance", action="store_true",
                   help="plan the quartics only and measure d_min (the keyframes that collide fail)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--plot", type=Path, metavar="PNG",
                   help="write d_min per keyframe with and without avoidance (offline Fig. 22) to this PNG")
    p.add_argument("--robot", type=Path, default=None,
                   help="robot description (default: the scenario's, else config/robot.yaml)")
    p.set_defaults(func=run_scenario_command)


def _robot(path: Path | None) -> Robot:
    try:
        return load_robot(path)
    except (OSError, ValueError) as exc:
        raise CommandError(str(exc)) from None


def run_scenario_command(args: argparse.Namespace) -> int:
    try:
        scenario = load_scenario(args.file)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    robot = _robot(args.robot if args.robot is not None else scenario.robot_file)
    avoid = not args.no_avoidance
    try:
        run = run_scenario(robot, scenario, avoidance=avoid)
        other = run_scenario(robot, scenario, avoidance=not avoid) if args.plot is not None else None
    except ValueError as exc:
        raise CommandError(f"{args.file}: {exc}") from None
    if other is not None:
        try:
            plot_runs(run if avoid else other, other if avoid else run, args.plot)
        except OSError as exc:
            raise CommandError(f"cannot write {args.plot}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(run_to_dict(run)))
    else:
        print(format_run(run))
        if args.plot is not None:
            print(f"plot: {args.plot}")
    if not run.ok:
        failures = run.failures()
        failed = sum(not k.ok for k in run.keyframes)
        print(f"snake-head scenario: {failed} of {len(run.keyframes)} keyframes failed; first: {failures[0]}",
              file=sys.stderr)
        return 1
    return 0
