"""Corrupt, truncated and hostile bags: one line in every command, damaged chunks counted and
skipped alike by bag-info, replay and report, type names checked before any import, and file
paths kept inside the bag folder."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from bag_check import SNAKE_HEAD
from bag_util import record_simulated_run
from snake_head_msgs_py import topics
from snake_head_sim.bag.reader import iter_messages, open_bag
from snake_head_sim.bag.recorder import message_class
from snake_head_sim.bag.writer import BagWriter
from test_replay import T0, replay, ros, write_bag  # noqa: F401 - ros is the listener fixture

GOAL = ((-0.1, 0.1, 0.45), (0.0, 1.0, 1.0))  # reachable from rest (README)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([SNAKE_HEAD, *args], capture_output=True, text=True, timeout=300)


def _one_line_failure(*args: str) -> str:
    res = _run(*args)
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    return lines[0]


def _chunks(path: Path):
    with open(path, "rb") as stream:
        return make_reader(stream).get_summary().chunk_indexes


def _damage_chunk(path: Path, k: int, seed: int = 5) -> tuple[int, int]:
    """Random bytes over the middle of chunk ``k``'s data; its (first, last) log time."""
    c = _chunks(path)[k]
    data = bytearray(path.read_bytes())
    mid = c.chunk_start_offset + c.chunk_length // 2
    data[mid:mid + 64] = np.random.default_rng(seed).bytes(64)
    path.write_bytes(bytes(data))
    return c.message_start_time, c.message_end_time


def _mcap_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, data) of every message, read by mcap's own reader (independent of ours)."""
    with open(path, "rb") as stream:
        return [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in make_reader(stream).iter_messages()]


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory) -> Path:
    bag = tmp_path_factory.mktemp("good") / "bag"
    write_bag(bag, n=3000, step_ns=1_000_000, payload=300)  # 2.4 KB a message: 7 MB, 8 chunks
    return bag


def test_a_ten_byte_mcap_is_one_line_in_every_command(tmp_path, good_bag):
    (src,) = good_bag.glob("*.mcap")
    tiny = tmp_path / "tiny.mcap"
    tiny.write_bytes(src.read_bytes()[:10])  # the magic and two bytes: struct.error before
    for command in (["bag-info"], ["replay"], ["report", "--out", str(tmp_path / "out")]):
        line = _one_line_failure(command[0], str(tiny), *command[1:])
        assert "not an MCAP file" in line, line


def test_a_damaged_chunk_is_counted_by_bag_info_and_skipped_by_the_reader(tmp_path, good_bag):
    bag = tmp_path / "bag"
    shutil.copytree(good_bag, bag)
    (path,) = bag.glob("*.mcap")
    n_chunks = len(_chunks(path))
    assert n_chunks >= 4
    first, last = _damage_chunk(path, 1)
    expected = [m for m in _mcap_messages(next(good_bag.glob("*.mcap"))) if not first <= m[1] <= last]
    lost = 3001 - len(expected)
    assert lost > 0
    res = _run("bag-info", str(bag))
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert f"Messages:          {len(expected)}" in res.stdout
    assert f"1 of {n_chunks} chunks unreadable" in res.stdout and f"{lost} messages lost" in res.stdout, res.stdout
    got = [(m.topic, m.log_time_ns, m.data) for m in iter_messages(open_bag(bag))]
    assert got == expected  # the same messages in the same (log time) order, the damaged chunk left out
    only = [(m.topic, m.log_time_ns) for m in iter_messages(open_bag(bag), [topics.JOINT_STATES], T0 + 10**9)]
    assert only == [(t, ns) for t, ns, _ in expected if t == topics.JOINT_STATES and ns >= T0 + 10**9]


@pytest.mark.ros
def test_replay_skips_a_damaged_chunk_and_says_how_many_messages(ros, tmp_path, good_bag):  # noqa: F811
    listener, env = ros
    bag = tmp_path / "bag"
    shutil.copytree(good_bag, bag)
    (path,) = bag.glob("*.mcap")
    first, last = _damage_chunk(path, 2)
    expected = [int(k) for k, (_, ns, _) in enumerate(
        m for m in _mcap_messages(next(good_bag.glob("*.mcap"))) if m[0] == topics.JOINT_STATES)
        if not first <= ns <= last]
    code, err = replay(env, listener, str(bag), "--rate", "5")
    assert code == 0 and "Traceback" not in err and "ZstdError" not in err, err
    lost = 3000 - len(expected)
    assert f"{lost} messages of unreadable chunks skipped" in err.strip().splitlines()[-1], err
    assert [k for _, k in listener.joints] == expected


def test_report_reads_what_bag_info_reads_of_a_cut_and_damaged_bag(tmp_path):
    recorded = tmp_path / "recorded"
    record_simulated_run(recorded, [], goal=GOAL, start_s=0.05, tail_s=0.0)
    bag = tmp_path / "bag"
    with BagWriter(bag, chunk_size=8192) as writer:  # small chunks: many to cut and damage
        index = {}
        for m in iter_messages(open_bag(recorded)):
            if m.topic not in index:
                index[m.topic] = writer.add_topic(m.topic, m.type, [])
            writer.write(index[m.topic], m.data, m.log_time_ns)
    (path,) = bag.glob("*.mcap")
    _damage_chunk(path, 3)
    path.write_bytes(path.read_bytes()[: path.stat().st_size * 3 // 4])
    info = _run("bag-info", str(bag))
    assert info.returncode == 0 and "incomplete" in info.stdout and "chunks unreadable" in info.stdout, info.stdout
    count = int(info.stdout.split(f"Topic: {topics.JOINT_STATES} |")[1].split("Count: ")[1].split()[0])
    out = tmp_path / "out"
    res = _run("report", str(bag), "--out", str(out), "--no-gif")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert "incomplete" in res.stderr and "chunks unreadable" in res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < count == summary["topics"][topics.JOINT_STATES]
    assert summary["tracking"]["n_samples"] <= count and summary["bag_notes"]


def _bag_with_type(tmp_path: Path, type_name: str) -> Path:
    bag = tmp_path / "typed"
    write_bag(bag, n=5)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"]["type"] = type_name
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    return bag


@pytest.mark.parametrize("type_name, words", [
    ("this/msg/UInt64", "unknown message type this/msg/UInt64"),
    ("os/msg/path", "not a message type name"),
    ("sensor_msgs/msg/../../x/JointState", "not a message type name"),
])
def test_a_type_name_from_a_bag_is_checked_before_any_import(tmp_path, type_name, words):
    bag = _bag_with_type(tmp_path, type_name)
    res = _run("replay", str(bag), "--no-wait-for-subscribers")
    assert res.returncode == 1 and words in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "Zen of Python" not in res.stdout  # importing the module 'this' prints it
    probe = subprocess.run([sys.executable, "-c", (
        "import sys\nfrom snake_head_sim.bag.recorder import message_class\n"
        f"try:\n    message_class({type_name!r})\nexcept ValueError:\n    pass\n"
        "print(sorted(m for m in ('this', 'os.msg') if m in sys.modules))")], capture_output=True, text=True)
    assert probe.stdout.strip() == "[]", probe.stdout + probe.stderr


def test_installed_types_still_resolve():
    from sensor_msgs.msg import JointState

    assert message_class("sensor_msgs/msg/JointState") is JointState


@pytest.mark.parametrize("escape", ["../outside.mcap", "/ABS/outside.mcap", "link.mcap"])
def test_a_file_path_that_leaves_the_bag_folder_is_refused(tmp_path, good_bag, escape):
    bag = tmp_path / "bags" / "bag"
    shutil.copytree(good_bag, bag)
    (path,) = bag.glob("*.mcap")
    outside = tmp_path / "bags" / "outside.mcap"
    shutil.move(path, outside)
    escape = escape.replace("/ABS", str(tmp_path / "bags"))
    if escape == "link.mcap":
        (bag / "link.mcap").symlink_to(outside)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = [escape]
    info["files"][0]["path"] = escape
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    for command in ("bag-info", "replay"):
        line = _one_line_failure(command, str(bag))
        assert "lies outside the bag folder" in line, line
