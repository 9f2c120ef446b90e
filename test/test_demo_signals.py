"""``snake-head demo`` stopped from outside: SIGTERM (a service manager, ``kill PID``) stops its
children as Ctrl-C does instead of leaving them running under PID 1, and Ctrl-C pressed twice
stops everything without a traceback — from the demo or any child."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

pytestmark = pytest.mark.ros  # the demo starts the ROS nodes

REDUCED = ["--rtf", "0", "--start", "approach", "--waypoints", "a", "--no-gif"]
UP_S = 120.0  # s for the children to come up on a loaded 2-core machine


def _children(pid: int) -> list[int]:
    """Pids whose parent is ``pid``."""
    try:
        return [child.pid for child in psutil.Process(pid).children()]
    except psutil.NoSuchProcess:
        return []


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _start_demo(out: Path) -> tuple[subprocess.Popen, list[str], list[int]]:
    """The demo in its own session (as from a terminal: SIGINT not ignored), once its nodes are up;
    its stdout lines so far (collected on) and its children's pids."""
    proc = subprocess.Popen([sys.executable, "-m", "snake_head_sim.cli.main", "demo", "--out", str(out), *REDUCED],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    deadline = time.monotonic() + UP_S
    while not any("recorder_node up" in line for line in lines) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
    assert any("recorder_node up" in line for line in lines), lines
    children = _children(proc.pid)
    assert len(children) >= 4, children  # sim, planner, obstacles, recorder
    return proc, lines, children


def _finish(proc: subprocess.Popen, children: list[int]) -> str:
    try:
        proc.wait(timeout=90)
    finally:
        for pid in children:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    return proc.stderr.read()


def test_sigterm_stops_the_children(tmp_path):
    proc, _, children = _start_demo(tmp_path / "run")
    proc.send_signal(signal.SIGTERM)
    stderr = _finish(proc, children)
    assert [pid for pid in children if _alive(pid)] == [], "children left running after SIGTERM"
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines() == ["snake-head demo: interrupted"], stderr


def test_ctrl_c_twice_stops_everything_quietly(tmp_path):
    out = tmp_path / "run"
    proc, _, children = _start_demo(out)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal sends it: to the demo and its children
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGINT)
    stderr = _finish(proc, children)
    assert [pid for pid in children if _alive(pid)] == []
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    for log in (out / "logs").glob("*.log"):
        text = log.read_text()
        assert "Traceback" not in text and "KeyboardInterrupt" not in text, f"{log.name}: {text}"
