"""The ``main()`` of every snake_head node, in the Jazzy form (``ros2/demos``,
``quality_of_service_demo/rclpy``): ``rclpy.init``, spin, Ctrl-C or an external shutdown end it
quietly, ``destroy_node`` and ``rclpy.try_shutdown`` always run. A node that cannot start — a
malformed file or an out-of-range parameter (``ValueError``, ``ParameterException``) — logs one
FATAL line and exits with status 1 instead of a traceback.
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def spin_node(make_node: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """Run the node ``make_node()`` (logger ``name`` for a failed start) until shut down."""
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = make_node()
        except (ValueError, ParameterException) as exc:
            rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
            raise SystemExit(1) from None
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # SIGINT while a message is being taken: rclpy's handler has shut the context down and
        # take_message fails with a pybind11 conversion error instead of ExternalShutdownException
        # (seen when the demo stops a planner flooded by a flat-out sim). Anything else is a bug.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
