"""`colcon build` of the three ament_python packages puts every ROS executable where
`ros2 run <pkg> <exe>` looks for it (install/<pkg>/lib/<pkg>/<exe>), and each one starts."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_env import isolated_domain

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("snake_head_msgs_py", "snake_head_planner", "snake_head_sim")
# SPEC §5 executables; those declared so far must be installed
SPEC_EXECUTABLES = {
    "snake_head_planner": ["planner_node"],
    "snake_head_sim": ["sim_node", "obstacle_node", "recorder_node", "snake-head"],
}


def declared_scripts(package: str) -> list[str]:
    text = (ROOT / "src" / package / "setup.py").read_text()
    return re.findall(r'"([\w-]+)\s*=\s*[\w.]+:\w+"', text)


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    work = tmp_path_factory.mktemp("colcon")
    shutil.copytree(ROOT / "src", work / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    shutil.copytree(ROOT / "config", work / "config")
    shutil.copytree(ROOT / "launch", work / "launch")
    colcon = Path(sys.executable).parent / "colcon"
    assert colcon.exists(), "colcon must be installed in the same venv as rclpy"
    env = dict(os.environ, COLCON_LOG_PATH=str(work / "log"))
    res = subprocess.run([str(colcon), "build"], cwd=work, capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    return work


def test_every_package_is_registered(install):
    for pkg in PACKAGES:
        assert (install / "install" / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()
        assert (install / "install" / pkg / "share" / pkg / "package.xml").exists()
    assert (install / "install" / "snake_head_planner" / "share" / "snake_head_planner" / "config" / "robot.yaml").exists()
    sim_share = install / "install" / "snake_head_sim" / "share" / "snake_head_sim"
    assert (sim_share / "urdf" / "snake_head.urdf").read_text() == (ROOT / "src/snake_head_sim/urdf/snake_head.urdf").read_text()
    assert (sim_share / "launch" / "demo.launch.py").exists()


def test_declared_executables_are_in_lib_pkg(install):
    for pkg, names in SPEC_EXECUTABLES.items():
        declared = set(declared_scripts(pkg))
        for exe in names:
            if exe in declared:
                path = install / "install" / pkg / "lib" / pkg / exe
                assert path.exists() and os.access(path, os.X_OK), path
    assert "snake-head" in declared_scripts("snake_head_sim")


def test_the_kernels_are_compiled_into_the_install(install):
    """numba's cache is keyed by each source's path: the install holds its own, made at build time."""
    site = next((install / "install" / "snake_head_planner" / "lib").glob("python3*/site-packages/snake_head_planner"))
    kernels = sorted(site.rglob("*_kernel.py"))
    assert len(kernels) >= 8
    for source in kernels:
        cached = list((source.parent / "__pycache__").glob(f"{source.stem}.*.nbi"))
        assert cached, f"no compiled cache for {source.relative_to(site)}"


def _run_installed(install: Path, command: str, **kwargs) -> subprocess.Popen:
    script = f"source '{install}/install/setup.bash' && exec {command}"
    return subprocess.Popen(["bash", "-c", script], cwd=install, **kwargs)


def test_umbrella_command_runs_from_the_install(install):
    proc = _run_installed(install, "install/snake_head_sim/lib/snake_head_sim/snake-head plan --position -0.2 0.05 0.4 "
                                   "--tangent 1 0 0 --json", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert '"status": "ok"' in out


@pytest.mark.ros
def test_ros_executables_start_and_stop_on_sigint(install, tmp_path):
    nodes = [(pkg, exe) for pkg, names in SPEC_EXECUTABLES.items() for exe in names
             if exe != "snake-head" and exe in declared_scripts(pkg)]
    assert nodes, "no ROS executable declared"
    with isolated_domain(tmp_path / "ros_log") as (domain, env):
        import rclpy

        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        watcher = rclpy.create_node("colcon_layout_test", context=context)
        try:
            for pkg, exe in nodes:
                _start_and_stop(install, pkg, exe, env, watcher, tmp_path)
        finally:
            watcher.destroy_node()
            rclpy.try_shutdown(context=context)


def _start_and_stop(install: Path, pkg: str, exe: str, env: dict, watcher, tmp_path: Path) -> None:
    """Start the installed executable, wait until its node is on the graph (not a fixed
    sleep: a slow start must not meet SIGINT before rclpy handles it), then SIGINT it."""
    log = tmp_path / f"{exe}.log"
    with open(log, "w") as out:
        proc = _run_installed(install, f"install/{pkg}/lib/{pkg}/{exe}", env=env, stdout=out, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 30.0
            while exe not in watcher.get_node_names() and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.1)
            assert proc.poll() is None, f"{exe} exited early: {log.read_text()}"
            assert exe in watcher.get_node_names(), f"{exe} never appeared on the ROS graph: {log.read_text()}"
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=20)
            text = log.read_text()
            assert proc.returncode in (0, -signal.SIGINT, 130), f"{exe}: {text}"
            assert "Traceback" not in text, text
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
