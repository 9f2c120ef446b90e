"""The installed commands work from the virtual environment alone — activated the usual way or
called by path, with no ``AMENT_PREFIX_PATH`` (which only ``./dev`` and a sourced ROS set): the
message definitions are found in the installed packages themselves."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

VENV_BIN = Path(sys.executable).parent
REDUCED = ["--rtf", "0", "--start", "approach", "--waypoints", "a", "--no-gif"]


def _plain_env(tmp_path: Path) -> dict[str, str]:
    """What a login shell has after ``source .venv/bin/activate``, minus VIRTUAL_ENV: PATH only."""
    return {"PATH": f"{VENV_BIN}{os.pathsep}/usr/bin{os.pathsep}/bin", "HOME": str(tmp_path),
            "ROS_LOG_DIR": str(tmp_path / "ros_log"), "LANG": "C.UTF-8"}


def test_message_definitions_without_ament_prefix_path(tmp_path):
    code = ("import os; from snake_head_sim.bag.msgdefs import message_definition, type_hash; "
            "print(os.environ['AMENT_PREFIX_PATH']); print(type_hash('sensor_msgs/msg/JointState')); "
            "print(len(message_definition('visualization_msgs/msg/MarkerArray')))")
    res = subprocess.run([str(VENV_BIN / "python"), "-c", code], env=_plain_env(tmp_path), capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    prefix, digest, size = res.stdout.split()
    assert Path(prefix) == VENV_BIN.parent and digest.startswith("RIHS01_") and int(size) > 1000


def test_a_set_prefix_is_left_alone(tmp_path):
    env = {**_plain_env(tmp_path), "AMENT_PREFIX_PATH": f"/opt/elsewhere{os.pathsep}{VENV_BIN.parent}"}
    res = subprocess.run([str(VENV_BIN / "python"), "-c", "import os, snake_head_msgs_py; "
                          "print(os.environ['AMENT_PREFIX_PATH'])"], env=env, capture_output=True, text=True,
                         timeout=60)
    assert res.stdout.strip() == env["AMENT_PREFIX_PATH"], res.stderr


@pytest.mark.ros
def test_the_demo_runs_from_the_plain_venv(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run(["snake-head", "demo", "--out", str(out), *REDUCED], env=_plain_env(tmp_path),
                         capture_output=True, text=True, timeout=400)
    result = json.loads((out / "demo.json").read_text())
    assert res.returncode == (1 if result["failures"] else 0), res.stdout + res.stderr
    assert result["stand_ins"] == [] and "recorder_node up" in res.stdout
    recorder_log = (out / "logs" / "recorder_node.log").read_text()
    assert "unknown message type" not in recorder_log, recorder_log
    topics = {t["topic_metadata"]["name"]: t["message_count"]
              for t in yaml.safe_load((out / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
              ["topics_with_message_count"]}
    assert topics.get("/joint_states", 0) > 0 and topics.get("/snake_head/plan_status", 0) > 0, topics
