"""``snake-head``: the umbrella command (what ``ros2 run``/``ros2 launch``/``ros2 bag`` would do).

Sub-commands are implemented in their home packages; this module only dispatches. Every
command exits 0 on success and non-zero with a one-line reason on stderr otherwise.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from snake_head_planner.cli.goal_command import add_goal_parser
from snake_head_planner.cli.plan_command import CommandError, add_plan_parser
from snake_head_planner.cli.scenario_command import add_scenario_parser
from snake_head_planner.cli.studies_command import add_studies_parsers
from snake_head_planner.cli.trajectory_command import add_trajectory_parser
from snake_head_sim.bag.commands import add_bag_info_parser, add_record_parser, add_reindex_parser, add_replay_parser
from snake_head_sim.cli.parameters_command import add_parameters_parser
from snake_head_sim.cli.urdf_command import add_urdf_parser
from snake_head_sim.tools.demo import add_demo_parser
from snake_head_sim.tools.report import add_report_parser


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr (exit 2), like every other failure of the command."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="snake-head",
                            description="snake_head: Bézier head raising for a 16-module snake robot")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_OneLineParser)
    add_plan_parser(sub)
    add_scenario_parser(sub)
    add_goal_parser(sub)
    add_trajectory_parser(sub)
    add_urdf_parser(sub)
    add_report_parser(sub)
    add_demo_parser(sub)
    add_record_parser(sub)
    add_replay_parser(sub)
    add_bag_info_parser(sub)
    add_reindex_parser(sub)
    add_studies_parsers(sub)
    add_parameters_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CommandError as exc:
        print(f"snake-head {args.command}: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader went away (`snake-head plan ... | head`): not an error of ours, no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        # the command has stopped what it started; another Ctrl-C now (impatient users press it
        # twice) would only print a traceback from the interpreter's exit
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print(f"snake-head {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
