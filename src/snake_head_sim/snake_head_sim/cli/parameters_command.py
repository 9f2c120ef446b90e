"""``snake-head parameters``: the nodes' parameter files and table, from their declarations.

Each node declares its parameters once (:mod:`snake_head_planner.model.param_spec`); this command
prints what follows from a declaration: the node's ``config/*.yaml`` (``snake-head parameters
sim_node > config/sim.yaml`` regenerates it), the parameter tables of ``doc/parameters.md``
(``--markdown``), or the check of a parameter file against the declaration (``--check FILE``).
"""

from __future__ import annotations

import argparse
from types import ModuleType

from snake_head_planner.cli.plan_command import CommandError
from snake_head_planner.model.config import ros_parameters
from snake_head_planner.model.param_spec import check_values, markdown_table

_DOC_HEADER = """\
# Node parameters

Every parameter of the four nodes, as each node declares it (type, default, unit, range,
read-only, description). Read-only parameters are fixed at start-up; rclpy refuses a value
outside its range, or of another type, at start-up (one FATAL line, exit status 1) and at run
time (`ros2 param set` answers why). The `config/*.yaml` files hold these defaults.

Generated from the declarations: `./dev run snake-head parameters --markdown > doc/parameters.md`
(a test fails when this page or a `config/*.yaml` file differs from them).
"""


NODES = ("obstacle_node", "planner_node", "recorder_node", "sim_node")  # imported when asked (the sim's pybullet)


def node_modules() -> dict[str, ModuleType]:
    """The module declaring each node's parameters (``NODE_NAME``, ``FILE_NAME``,
    ``PARAMETERS``, ``parameter_file()``), by node name."""
    from snake_head_planner.motion import planner_params as planner
    from snake_head_sim.bag import commands as recorder
    from snake_head_sim.node import obstacle_node, sim_params as sim

    return {m.NODE_NAME: m for m in (planner, sim, obstacle_node, recorder)}


def parameters_page() -> str:
    """The text of ``doc/parameters.md``."""
    return _DOC_HEADER + "".join("\n" + markdown_table(name, m.PARAMETERS) for name, m in node_modules().items())


def add_parameters_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("parameters", help="print a node's parameter file or the parameter tables, from the "
                                          "declarations; check a parameter file",
                       description="Print a node's parameter file (config/*.yaml) as generated from its "
                                   "declaration, the tables of every node (--markdown), or check a parameter "
                                   "file against the declaration (--check FILE).")
    p.add_argument("node", nargs="?", choices=NODES, help="the node")
    p.add_argument("--markdown", action="store_true", help="the parameter tables of every node (doc/parameters.md)")
    p.add_argument("--check", metavar="FILE", help="check FILE (NODE: ros__parameters: ...) against the declaration: "
                                                   "every name declared, every value of its type and in range")
    p.set_defaults(func=run_parameters)


def run_parameters(args: argparse.Namespace) -> int:
    if args.markdown:
        if args.node or args.check:
            raise CommandError("--markdown prints every node's table: give no node and no --check")
        print(parameters_page(), end="")
        return 0
    if args.node is None:
        raise CommandError("give a node (or --markdown)")
    module = node_modules()[args.node]
    if args.check:
        try:
            check_values(module.PARAMETERS, ros_parameters(args.check, args.node, "parameter file"),
                         f"parameter file {args.check}", complete=False)
        except ValueError as exc:
            raise CommandError(str(exc)) from None
        print(f"{args.check}: every parameter a {args.node} parameter, of its type and within its range")
        return 0
    print(module.parameter_file(), end="")
    return 0
