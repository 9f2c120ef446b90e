"""``snake-head urdf``: print the URDF generated from ``config/robot.yaml`` (SPEC §5).

On a full ROS 2 install the same text is installed as ``share/snake_head_sim/urdf/snake_head.urdf``
(a generated copy kept in the source tree; ``test/test_urdf_command.py`` checks it equals the
generator's output) for ``robot_state_publisher``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snake_head_planner.cli.plan_command import CommandError
from snake_head_planner.model.reasons import in_words

INSTALLED_NAME = "snake_head.urdf"


def add_urdf_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("urdf", help="print the URDF generated from config/robot.yaml",
                       description="Print the URDF of the robot (links, joints, limits, masses) generated "
                                   "from robot.yaml, e.g. for robot_state_publisher.")
    p.add_argument("--robot", type=Path, default=None, help="robot description (default config/robot.yaml)")
    p.set_defaults(func=run_urdf)


def run_urdf(args: argparse.Namespace) -> int:
    from snake_head_planner.model.robot import load_robot
    from snake_head_sim.core.urdf import robot_urdf

    try:
        robot = load_robot(args.robot)
    except (OSError, ValueError) as exc:
        raise CommandError(in_words(exc)) from None
    sys.stdout.write(robot_urdf(robot))
    return 0
