"""Helpers of the bag tests: the test's publishers, a recorder process, and messages turned into
plain values so that rclpy, rosbags and mcap_ros2 objects compare with ``==``."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SNAKE_HEAD = str(Path(sys.executable).parent / "snake-head")
DISCOVERY_S = 30.0  # s, wait for the recorder's subscriptions (discovery can take ~3 s; a busy machine more)


def plain(value: object) -> object:
    """A message (rclpy, rosbags or mcap_ros2 object) as nested dicts/lists of numbers and strings."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if hasattr(value, "get_fields_and_field_types"):  # rclpy message; a single byte is bytes there
        kinds = value.get_fields_and_field_types()
        return {n: getattr(value, n)[0] if k == "octet" else plain(getattr(value, n)) for n, k in kinds.items()}
    if dataclasses.is_dataclass(value):  # rosbags (constants are class variables, not fields)
        names = [f.name for f in dataclasses.fields(value) if not f.name.startswith("__")]
    elif hasattr(value, "__slots__"):  # mcap_ros2 dynamic
        names = [n for n in value.__slots__ if not n.startswith("_")]
    else:
        names = [n for n in vars(value) if not n.startswith("_")]
    # ROS field names are lower case, constants upper case (some rosbags classes list them as fields)
    return {n: plain(getattr(value, n)) for n in names if not n.isupper()}


def start_recorder(output: Path, env: dict, *args: str) -> subprocess.Popen:
    return subprocess.Popen([SNAKE_HEAD, "record", "--output", str(output), *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_matched(executor, publishers, timeout: float = DISCOVERY_S) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in publishers):
            return True
        executor.spin_once(timeout_sec=0.02)
    return False


def end(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 30.0) -> tuple[int, str]:
    """Signal the recorder by its pid and wait; (exit status, stderr)."""
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return proc.returncode, err


def first_difference(a: object, b: object, path: str = "") -> str | None:
    """Where two plain values first differ (for assertion messages), None when equal."""
    if type(a) is not type(b):
        return f"{path}: {a!r:.60} vs {b!r:.60}"
    if isinstance(a, dict):
        for key in list(a) + [k for k in b if k not in a]:
            if key not in a or key not in b:
                return f"{path}.{key}: missing on one side"
            found = first_difference(a[key], b[key], f"{path}.{key}")
            if found:
                return found
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} vs {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def stream_numbers(path: Path) -> tuple[list[int], list[int]]:
    """position[0] and the CDR size of every JointState in one .mcap file, read by mcap's own
    stream reader up to where the file ends or is cut (a killed or full-disk file has no
    summary: rosbags refuses those)."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    numbers, sizes, schemas, channels = [], [], {}, {}
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    decode = DecoderFactory().decoder_for("cdr", schemas[channels[record.channel_id].schema_id])
                    numbers.append(int(decode(record.data).position[0]))
                    sizes.append(len(record.data))
        except (McapError, struct.error):  # the end of a cut file
            pass
    return numbers, sizes
