"""The studies' ``--scheduler``: an address a Dask client cannot use is one line before anything
runs (a TLS address without TLS settings was a 51-line TypeError), and the embedded LocalCluster
opens no dashboard unless ``--dashboard`` asks for one (Dask's default serves one on port 8787)."""

from __future__ import annotations

import subprocess
import sys
import urllib.error
import urllib.request

import pytest

from snake_head_planner.studies.studies_runner import _connect, check_scheduler


@pytest.mark.parametrize("address, words", [
    ("tls://127.0.0.1:8786", "a TLS scheduler needs the client's TLS settings"),
    ("127.0.0.1:8786", "is not a Dask scheduler address"),
    ("udp://127.0.0.1:8786", "is not a Dask scheduler address"),
    ("tcp://127.0.0.1", "expected tcp://HOST:PORT"),
    ("tcp://:8786", "expected tcp://HOST:PORT"),
    ("tcp://host:99999", "expected tcp://HOST:PORT"),
])
def test_unusable_scheduler_addresses_are_one_line(tmp_path, address, words):
    with pytest.raises(ValueError, match=words):
        check_scheduler(address)
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "workspace", "--n0", "2", "--n1", "2",
                          "--out", str(tmp_path / "ws"), "--scheduler", address], capture_output=True, text=True,
                         timeout=60)
    lines = [line for line in res.stderr.splitlines() if not line.startswith("pybullet build time")]
    assert res.returncode == 2 and len(lines) == 1 and words in lines[0], res.stderr
    assert not (tmp_path / "ws").exists()


def test_usable_addresses_pass():
    for address in ("local", "tcp://127.0.0.1:8786", "tcp://[::1]:8786", "ws://host:80", "inproc://10.0.0.1/1/2"):
        assert check_scheduler(address) == address


def test_dashboard_only_with_the_local_scheduler(tmp_path):
    res = subprocess.run([sys.executable, "-m", "snake_head_sim.cli.main", "workspace", "--n0", "2", "--n1", "2",
                          "--out", str(tmp_path / "ws"), "--dashboard", "127.0.0.1:8787"], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 1 and "--dashboard is the dashboard of --scheduler local" in res.stderr


def _http_ports(cluster) -> list[int]:
    return [s.getsockname()[1] for s in cluster.scheduler.http_server._sockets.values()]


def _status(port: int, path: str = "/status") -> int:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_the_local_cluster_has_a_dashboard_only_when_asked():
    client, cluster = _connect("local", 1)
    try:
        ports = _http_ports(cluster)
        assert 8787 not in ports
        # no dashboard and none of Dask's other pages (its cluster info pages were served on 8787)
        assert all(_status(p, path) == 404 for p in ports for path in ("/status", "/info/main/workers.html",
                                                                       "/health"))
        assert all(s.getsockname()[0] == "127.0.0.1" for s in cluster.scheduler.http_server._sockets.values())
    finally:
        client.close()
        cluster.close()
    client, cluster = _connect("local", 1, dashboard="127.0.0.1:0")
    try:
        assert all(_status(p) == 200 for p in _http_ports(cluster))
    finally:
        client.close()
        cluster.close()
