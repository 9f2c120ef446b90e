"""``snake-head urdf`` prints the generator's URDF; the installed copy is that same text."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from snake_head_planner.model.robot import load_robot
from snake_head_sim.core.urdf import robot_urdf

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "src" / "snake_head_sim" / "urdf" / "snake_head.urdf"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", *args], capture_output=True, text=True,
                          timeout=60)


def test_urdf_prints_the_generated_robot():
    res = _run("urdf")
    assert res.returncode == 0, res.stderr
    assert res.stdout == robot_urdf(load_robot())
    assert res.stdout.count("<link ") == 17 and res.stdout.count('type="revolute"') == 16


def test_shipped_urdf_equals_the_generator_output():
    # regenerate with: ./dev run snake-head urdf > src/snake_head_sim/urdf/snake_head.urdf
    assert SHIPPED.read_text() == robot_urdf(load_robot())


def test_bad_robot_file_is_one_line(tmp_path):
    bad = tmp_path / "robot.yaml"
    bad.write_text("links: [")
    res = _run("urdf", "--robot", str(bad))
    assert res.returncode == 1 and res.stdout == ""
    assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith("snake-head urdf:")
