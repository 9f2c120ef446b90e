"""The ``main()`` of every snake_head node, in the Jazzy form (``ros2/demos``,
``quality_of_service_demo/rclpy``): ``rclpy.init``, spin, Ctrl-C or an external shutdown end it
quietly, ``destroy_node`` and ``rclpy.try_shutdown`` always run. A node that cannot start — a
malformed file or an out-of-range parameter (``ValueError``, ``ParameterException``), a
``--params-file`` that is missing, not YAML, empty, for another node or with a key the node does not
have (:mod:`~snake_head_planner.node.params_file`, checked before ``rclpy.init``, which would
print a traceback or ignore it), or a node of the same fully qualified name already running in the
domain (:func:`name_taken`: two sims in one namespace would drive one robot's topics from two
physics worlds) — logs one FATAL line and exits with status 1 instead of a traceback.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Iterable

import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from snake_head_msgs_py import qos
from snake_head_planner.model.param_spec import ParamSpec
from snake_head_planner.node.params_file import check_command_line

_INTERRUPTED_TAKE = "Unable to convert call argument"  # pybind11's text for an interrupted take
# s a starting node looks at the graph before it takes its name: another process's node is listed
# after 0.1-0.3 s from a bare rclpy process, about 1 s from a sim starting beside a sim stepping
# flat out (the node list comes over ros_discovery_info, after endpoint discovery), later on two
# busy cores (qos.DISCOVERY_S)
DISCOVERY_WAIT_S = qos.DISCOVERY_S
# s for a node of the same name to answer a parameter request, twice: one killed with SIGKILL stays
# listed until its DDS lease runs out (Fast DDS: 20 s), and a dead node does not answer
_ANSWER_S = 1.5


def name_taken(name: str, wait_s: float = DISCOVERY_WAIT_S) -> str:
    """The fully qualified name node ``name`` would have here (after the ``--ros-args`` remaps of
    the default context, ``__ns`` and ``__node`` alike) when a live node of that name is already on
    the graph; "" otherwise. Looked at from a probe node of that name without parameter services,
    after ``wait_s`` of discovery; a listed node counts only when it answers a parameter request
    (a killed one does not). Two nodes started within the wait of each other both pass."""
    probe = rclpy.create_node(name, start_parameter_services=False, enable_rosout=False)
    try:
        me = (probe.get_name(), probe.get_namespace())
        fqn = probe.get_fully_qualified_name()
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and probe.get_node_names_and_namespaces().count(me) < 2:
            time.sleep(0.05)
        if probe.get_node_names_and_namespaces().count(me) < 2:  # the probe is listed itself
            return ""
        client = probe.create_client(GetParameters, f"{fqn}/get_parameters")
        executor = SingleThreadedExecutor()
        executor.add_node(probe)
        try:
            for _attempt in range(2):  # an answer can be lost while the service's endpoints still match
                if not client.wait_for_service(timeout_sec=_ANSWER_S):
                    return ""
                future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
                executor.spin_until_future_complete(future, timeout_sec=_ANSWER_S)
                if future.done() and future.result() is not None:
                    return fqn
            return ""
        finally:
            executor.shutdown()
    finally:
        probe.destroy_node()


def check_params_files_or_exit(name: str, parameters: Iterable[ParamSpec], args: list[str] | None) -> None:
    """The ``--params-file`` arguments of ``args`` (``sys.argv`` if None) checked for node ``name``
    with the declaration ``parameters``: one FATAL line and exit 1 when one cannot be used."""
    try:
        check_command_line(sys.argv if args is None else args, name, parameters)
    except ValueError as exc:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
        raise SystemExit(1) from None


def _no_keyboard_interrupt(_signum, _frame) -> None:
    """Python's side of SIGINT in a node: nothing (rclpy's handler, called first, shuts down)."""


def spin_node(make_node: Callable[[], Node], name: str, args: list[str] | None = None,
              parameters: Iterable[ParamSpec] = ()) -> None:
    """Run the node ``make_node()`` (logger ``name`` for a failed start) until shut down; its
    parameter files are checked against ``parameters``, the node's declaration, first."""
    check_params_files_or_exit(name, parameters, args)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        # Ctrl-C stops the node through rclpy's own handler, which shuts the context down (spin
        # ends with ExternalShutdownException); Python's KeyboardInterrupt would land wherever
        # the main thread is, e.g. inside an import's module lock, and print a traceback there
        signal.signal(signal.SIGINT, _no_keyboard_interrupt)
    rclpy.init(args=args)
    node = None
    try:
        taken = name_taken(name)
        if taken:
            rclpy.logging.get_logger(name).fatal(
                f"cannot start: {taken} is already running in this ROS domain; a second robot needs its own "
                "namespace (--ros-args -r __ns:=/robot2)")
            raise SystemExit(1)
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
