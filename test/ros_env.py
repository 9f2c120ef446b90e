"""Isolation for tests that start ROS processes: a ROS_DOMAIN_ID of their own, held by a file
lock so that concurrent test runs (or test files) never share one, and a private ROS_LOG_DIR;
and the two chores every such test and bench repeats: spinning until a condition holds, and
ending a child node by its own pid."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from snake_head_sim.tools.demo_children import child_environment, free_domain

# ROS_DOMAIN_ID of every test not marked ``ros`` (conftest.py): not a number, so rcl refuses to
# initialise in it
UNMARKED_DOMAIN = "unmarked-test-mark-it-pytest.mark.ros"


class UnmarkedRosTest(RuntimeError):
    """A test that is not marked ``ros`` tried to use ROS."""

    def __init__(self, what: str) -> None:
        super().__init__(f"{what} in a test not marked ros: add @pytest.mark.ros (or a module "
                         "pytestmark) so that it runs on a ROS domain of its own")


@contextmanager
def isolated_domain(log_dir: Path) -> Iterator[tuple[int, dict]]:
    """Yield (domain id, environment for child processes) and keep the domain until exit.

    The in-process rclpy context of the test uses the same domain through
    ``rclpy.init(domain_id=...)``; the environment sets ROS_DOMAIN_ID, ROS_LOG_DIR and
    localhost-only discovery for the children (the demo's own pool and environment).
    """
    if os.environ.get("ROS_DOMAIN_ID") == UNMARKED_DOMAIN:
        raise UnmarkedRosTest("isolated_domain")
    log_dir.mkdir(parents=True, exist_ok=True)
    with free_domain() as domain:
        yield domain, child_environment(domain, log_dir)


def spin_until(executor, predicate: Callable[[], object], timeout: float, step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` s have passed; its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """End a child node as Ctrl-C would (SIGINT to its pid); kill it if it is still running
    after ``timeout`` s."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class ClientNode:
    """The test's own rclpy node, on a context of its own in ``domain``, with an executor to
    spin it (subclasses add their publishers and subscriptions)."""

    def __init__(self, domain: int, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate: Callable[[], object], timeout: float = 10.0) -> bool:
        return spin_until(self.executor, predicate, timeout)

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@contextmanager
def client_in_domain(tmp_path: Path, make: Callable[[int], ClientNode]) -> Iterator[tuple[ClientNode, dict]]:
    """``(make(domain), environment for child processes)`` in an isolated domain; the node is
    closed at exit (the body of a test's ``ros`` fixture)."""
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        node = make(domain)
        try:
            yield node, env
        finally:
            node.close()
