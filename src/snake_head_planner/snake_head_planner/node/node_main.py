"""The ``main()`` of every snake_head node, in the Jazzy form (``ros2/demos``,
``quality_of_service_demo/rclpy``): ``rclpy.init``, spin, Ctrl-C or an external shutdown end it
quietly, ``destroy_node`` and ``rclpy.try_shutdown`` always run. A node that cannot start — a
malformed file or an out-of-range parameter (``ValueError``, ``ParameterException``), or a
``--params-file`` that is missing, not YAML, empty, for another node or with a key the node does not
have (:mod:`~snake_head_planner.node.params_file`, checked before ``rclpy.init``, which would
print a traceback or ignore it) — logs one FATAL line and exits with status 1 instead of a traceback.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Iterable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from snake_head_planner.model.param_spec import ParamSpec
from snake_head_planner.node.params_file import check_command_line

_INTERRUPTED_TAKE = "Unable to convert call argument"  # pybind11's text for an interrupted take


def check_params_files_or_exit(name: str, parameters: Iterable[ParamSpec], args: list[str] | None) -> None:
    """The ``--params-file`` arguments of ``args`` (``sys.argv`` if None) checked for node ``name``
    with the declaration ``parameters``: one FATAL line and exit 1 when one cannot be used."""
    try:
        check_command_line(sys.argv if args is None else args, name, parameters)
    except ValueError as exc:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
        raise SystemExit(1) from None


def spin_node(make_node: Callable[[], Node], name: str, args: list[str] | None = None,
              parameters: Iterable[ParamSpec] = ()) -> None:
    """Run the node ``make_node()`` (logger ``name`` for a failed start) until shut down; its
    parameter files are checked against ``parameters``, the node's declaration, first."""
    check_params_files_or_exit(name, parameters, args)
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = make_node()
        except (ValueError, ParameterException, RuntimeError) as exc:
            if not rclpy.ok():
                # SIGINT/SIGTERM while the node was being made: rclpy's handler shut the context
                # down and the next endpoint could not be created on it. A stop, not a failure
                return
            if isinstance(exc, RuntimeError):
                raise
            rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
            raise SystemExit(1) from None
        if not rclpy.ok():
            # SIGINT/SIGTERM while the node started, in a process that inherited SIGINT ignored
            # (a background job): rclpy's handler shut the context down without a
            # KeyboardInterrupt, and spinning would build an executor on it (a traceback)
            return
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError as exc:
        # Ctrl-C landing inside take_message: pybind11 meets the pending KeyboardInterrupt while
        # converting its arguments and raises this RuntimeError instead (seen when the demo stops
        # a planner flooded by a flat-out sim); or a timer that publishes after SIGINT/SIGTERM
        # shut the context down ("publisher's context is invalid", the sim's marker timer). Both
        # are the shutdown; a RuntimeError while the context is still up is a bug.
        if rclpy.ok() and not str(exc).startswith(_INTERRUPTED_TAKE):
            raise
    finally:
        # a second Ctrl-C (the terminal's, then the demo's own SIGINT) while the node is
        # destroyed would be a KeyboardInterrupt traceback out of destroy_node
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
