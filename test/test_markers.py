"""The ``ros`` marker's rules (conftest.py): a marked test runs on a ROS domain held for it alone;
an unmarked test that initialises rclpy, asks for a domain or starts a child that calls
``rclpy.init`` fails, while importing rclpy and building messages stay allowed."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from ros_env import UNMARKED_DOMAIN, UnmarkedRosTest, isolated_domain

_CHILD_INIT = "import rclpy; rclpy.init(); rclpy.shutdown()"


def _lock_is_held(domain: int) -> bool:
    with open(Path(tempfile.gettempdir()) / f"snake_head_ros_domain_{domain}.lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
        return False


def test_an_unmarked_test_cannot_initialise_rclpy_even_on_an_explicit_domain():
    import rclpy

    context = rclpy.Context()
    with pytest.raises(UnmarkedRosTest, match="not marked ros"):
        rclpy.init(context=context, domain_id=7)
    assert not context.ok()


def test_an_unmarked_test_gets_no_domain(tmp_path):
    assert os.environ["ROS_DOMAIN_ID"] == UNMARKED_DOMAIN
    with pytest.raises(UnmarkedRosTest, match="isolated_domain"):
        with isolated_domain(tmp_path / "ros_log"):
            pass


def test_a_child_of_an_unmarked_test_may_import_rclpy_but_not_initialise_it():
    imported = subprocess.run([sys.executable, "-c", "import rclpy, snake_head_msgs_py"], capture_output=True,
                              text=True, timeout=60)
    assert imported.returncode == 0, imported.stderr
    started = subprocess.run([sys.executable, "-c", _CHILD_INIT], capture_output=True, text=True, timeout=60)
    assert started.returncode != 0
    assert "ROS_DOMAIN_ID" in started.stderr


@pytest.mark.ros
def test_a_ros_test_runs_on_a_domain_held_for_it(tmp_path):
    domain = int(os.environ["ROS_DOMAIN_ID"])
    assert _lock_is_held(domain)
    with isolated_domain(tmp_path / "ros_log") as (child_domain, env):
        assert child_domain != domain
        assert _lock_is_held(child_domain)
        started = subprocess.run([sys.executable, "-c", _CHILD_INIT], env=env, capture_output=True, text=True,
                                 timeout=60)
        assert started.returncode == 0, started.stderr
