"""The demo's child-process chores: a dead child is found and quoted, a stubborn one is killed
after its grace period, the domain comes from ROS_DOMAIN_ID or a lock, and a sim that cannot
start ends the demo with its name and last log lines."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from snake_head_sim.tools import demo_children as dc

ROOT = Path(__file__).resolve().parents[1]


def _start(tmp_path: Path, name: str, code: str) -> dc.Child:
    log = tmp_path / f"{name}.log"
    with open(log, "w") as out:
        # SIGINT as a terminal delivers it, even when the tests run as a background job (which
        # inherit SIGINT ignored, and Python then installs no KeyboardInterrupt handler)
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=out, stderr=subprocess.STDOUT,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    return dc.Child(dc.ChildSpec(name, "x", lambda _o: []), proc, log)


def test_a_dead_child_is_found_with_its_last_log_lines(tmp_path):
    alive = _start(tmp_path, "alive", "import time; time.sleep(30)")
    dead = _start(tmp_path, "dead", "import sys; [print(f'line {i}') for i in range(30)]; sys.exit(3)")
    dead.proc.wait(timeout=10)
    try:
        assert dc.first_dead([alive, dead]) is dead
        assert dead.proc.returncode == 3
        tail = dead.tail()
        assert tail.endswith("line 29") and "line 17" not in tail and "\n" not in tail
    finally:
        assert dc.stop_child(alive) is not None  # SIGINT ends a plain Python process
    assert dc.first_dead([dead]) is dead


def test_a_child_ignoring_sigint_is_killed_after_the_grace_period(tmp_path):
    stubborn = _start(tmp_path, "stubborn", "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                                            "print('ready', flush=True)\ntime.sleep(60)")
    deadline = time.monotonic() + 10
    while "ready" not in stubborn.log.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    t0 = time.monotonic()
    assert dc.stop_child(stubborn, grace=0.5) is None
    assert stubborn.proc.poll() is not None and time.monotonic() - t0 < 5.0


def test_domain_from_the_environment_or_a_lock(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    with dc.private_domain() as domain:
        assert domain == 42
    monkeypatch.delenv("ROS_DOMAIN_ID")
    with dc.private_domain() as first, dc.private_domain() as second:
        assert first != second and 1 <= first <= 101 and 1 <= second <= 101


@pytest.mark.ros
def test_a_sim_that_cannot_start_ends_the_demo_with_its_log(tmp_path):
    config = tmp_path / "config"
    shutil.copytree(ROOT / "config", config)
    sim = config / "sim.yaml"
    sim.write_text(sim.read_text().replace("gravity: 9.81", "gravity: -5.0"))  # out of its declared range
    out = tmp_path / "run"
    env = {**os.environ, "SNAKE_HEAD_CONFIG_DIR": str(config)}
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "demo", "--out", str(out), "--rtf", "0",
                          "--start", "approach", "--waypoints", "a", "--no-gif"], env=env, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 1
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("snake-head demo: sim_node exited with code 1:") and "cannot start" in line
    result = json.loads((out / "demo.json").read_text())
    assert result["failures"][0] == line.removeprefix("snake-head demo: ")
    assert result["waypoints"] == []
