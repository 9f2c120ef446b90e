"""The child processes of ``snake-head demo``: a table of nodes, a private ROS domain, start and stop.

Each node is one :class:`ChildSpec` row (module run with ``python -m``, its arguments built from
the demo's options); a node whose module is not installed is skipped and the runner stands in
for it (the obstacle and recorder nodes of a partial install). Children get their own ROS
domain (``ROS_DOMAIN_ID`` if set, else a free id held by a lock file, the same lock files the
test suite uses), localhost discovery and a log folder under the output directory; each one's
stdout and stderr go to ``<out>/logs/<name>.log``. They are stopped by their own pid: SIGINT,
then SIGKILL after a grace period.
"""

from __future__ import annotations

import fcntl
import importlib.util
import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

# Fast DDS domains 1..101 (0, the default, never): the demo and the tests share the pool
_DOMAIN_FIRST, _DOMAIN_COUNT = 1, 101
_LOG_TAIL_LINES = 12  # lines of a dead child's log shown to the user
STOP_GRACE_S = 10.0  # s between SIGINT and SIGKILL (the recorder finalises its bag on SIGINT)


@dataclass(frozen=True)
class ChildSpec:
    """One node of the demo: ``name``, the ``module`` run with ``python -m``, ``args(options)``
    returning its command-line arguments (``--ros-args ...``) from the demo's option namespace,
    and ``ready(client)``: true once the node is up as seen from the runner's node (a message
    received, or its publishers/subscriptions matched); ``up`` says what that means, in words."""

    name: str
    module: str
    args: Callable[[object], list[str]]
    ready: Callable[[object], bool] = lambda _client: True
    up: str = "started"

    @property
    def installed(self) -> bool:
        try:
            return importlib.util.find_spec(self.module) is not None
        except ModuleNotFoundError:
            return False


@dataclass
class Child:
    """A running child: its spec, process and log file."""

    spec: ChildSpec
    proc: subprocess.Popen
    log: Path

    def tail(self, n: int = _LOG_TAIL_LINES) -> str:
        """The last ``n`` lines of its log, joined by " | " (one line for the user)."""
        try:
            lines = [ln.strip() for ln in self.log.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return "(no log)"
        return " | ".join(lines[-n:]) or "(empty log)"


@contextmanager
def private_domain() -> Iterator[int]:
    """Yield a ROS domain id for the demo: ``$ROS_DOMAIN_ID`` when set, else :func:`free_domain`."""
    if os.environ.get("ROS_DOMAIN_ID", "").strip():
        yield int(os.environ["ROS_DOMAIN_ID"])
        return
    with free_domain() as domain:
        yield domain


@contextmanager
def free_domain() -> Iterator[int]:
    """Yield a free ROS domain id of the pool, held by an exclusive lock file until exit (the
    demo and the test suite share the pool, so concurrent runs never meet). RuntimeError when
    every id is taken."""
    lock_dir = Path(tempfile.gettempdir())
    start = os.getpid() % _DOMAIN_COUNT
    for k in range(_DOMAIN_COUNT):
        domain = _DOMAIN_FIRST + (start + k) % _DOMAIN_COUNT
        handle = open(lock_dir / f"snake_head_ros_domain_{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            handle.close()
        return
    raise RuntimeError(f"no free ROS domain id in {_DOMAIN_FIRST}..{_DOMAIN_FIRST + _DOMAIN_COUNT - 1}")


def child_environment(domain: int, log_dir: Path) -> dict[str, str]:
    """The environment of every child: the domain, localhost discovery, logs in ``log_dir``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(log_dir),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return env


def start_child(spec: ChildSpec, options: object, env: dict[str, str], log_dir: Path) -> Child:
    """Start ``spec`` as ``python -m module args`` with its output in ``log_dir/<name>.log``."""
    log = log_dir / f"{spec.name}.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", spec.module, *spec.args(options)], env=env,
                                stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    return Child(spec, proc, log)


def stop_child(child: Child, grace: float = STOP_GRACE_S) -> int | None:
    """End ``child`` as Ctrl-C would (SIGINT to its pid), SIGKILL after ``grace`` s; its exit code
    (None if it was killed)."""
    proc = child.proc
    if proc.poll() is not None:
        return proc.returncode
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None


def first_dead(children: list[Child]) -> Child | None:
    """The first child that has exited, if any."""
    return next((c for c in children if c.proc.poll() is not None), None)
