"""``snake-head demo --out DIR``: what ``--overwrite`` may remove is what the previous demo listed in
its manifest, nothing else — the user's own files under ``DIR/logs`` and ``DIR/report`` stay, and a
non-empty folder no demo wrote is refused in one line before anything starts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from snake_head_planner.cli.plan_command import CommandError
from snake_head_sim.tools.demo import MANIFEST, prepare_out, previous_run, write_manifest


def _demo(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "demo", *args], capture_output=True,
                          text=True, timeout=120)


def _a_finished_run(out: Path) -> None:
    """The files a demo leaves (a few of them), listed as a finished demo lists them."""
    out.mkdir(parents=True, exist_ok=True)
    prepare_out(out, previous_run(out, overwrite=False))
    for rel in ("bag/bag_0.mcap", "bag/metadata.yaml", "logs/sim_node.log", "logs/ros/x/y.log", "report/summary.json",
                "demo.json"):
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text("demo")
    write_manifest(out, complete=True)


def test_overwrite_removes_what_the_demo_wrote_and_keeps_the_users_files(tmp_path):
    out = tmp_path / "o"
    _a_finished_run(out)
    assert json.loads((out / MANIFEST).read_text())["files"] == sorted(
        ["bag/bag_0.mcap", "bag/metadata.yaml", "logs/sim_node.log", "logs/ros/x/y.log", "report/summary.json",
         "demo.json"])
    mine = [out / "logs" / "my_notes.txt", out / "report" / "figure_for_paper.png", out / "README"]
    for path in mine:
        path.write_text("mine")
    previous = previous_run(out, overwrite=True)
    # the user's files sit in the demo's output folders: the demo removes its own and then refuses
    # to write beside them (it would mix runs and, next time, could not tell them apart)
    with pytest.raises(CommandError, match="logs, report holds files no demo wrote"):
        prepare_out(out, previous)
    assert all(p.read_text() == "mine" for p in mine)
    assert not (out / "bag").exists() and not (out / "demo.json").exists()
    assert not (out / "logs" / "sim_node.log").exists() and not (out / "logs" / "ros").exists()


def test_a_second_run_replaces_the_first(tmp_path):
    out = tmp_path / "o"
    _a_finished_run(out)
    (out / "mine.txt").write_text("mine")  # beside the outputs, not in them: no conflict
    prepare_out(out, previous_run(out, overwrite=True))
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "logs", "mine.txt"]
    assert json.loads((out / MANIFEST).read_text())["complete"] is False  # claimed, run not over


def test_refusals_are_one_line_and_remove_nothing(tmp_path):
    users = tmp_path / "users"
    (users / "logs").mkdir(parents=True)
    (users / "logs" / "important.log").write_text("mine")
    res = _demo("--out", str(users), "--overwrite")
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.strip().splitlines() == [
        f"snake-head demo: --out {users} is not empty and holds no {MANIFEST} (not a demo's folder): "
        "choose an empty or new folder"]
    assert (users / "logs" / "important.log").read_text() == "mine"

    previous = tmp_path / "previous"
    _a_finished_run(previous)
    res = _demo("--out", str(previous))
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1
    assert "holds a previous run: use --overwrite" in res.stderr and (previous / "demo.json").exists()

    killed = tmp_path / "killed"
    _a_finished_run(killed)
    write_manifest(killed, complete=False)
    with pytest.raises(CommandError, match="killed before listing what it wrote"):
        previous_run(killed, overwrite=True)

    outside = tmp_path / "outside"
    _a_finished_run(outside)
    (outside / MANIFEST).write_text(json.dumps({"complete": True, "files": ["../users/logs/important.log"],
                                                "dirs": []}))
    with pytest.raises(CommandError, match="is outside"):
        previous_run(outside, overwrite=True)
    assert (users / "logs" / "important.log").read_text() == "mine"
