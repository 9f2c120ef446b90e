"""Message definitions as rosbag2 stores them: ``ros2msg`` schema text and RIHS01 type hashes.

Both come from the interface files the message packages install, found through
``AMENT_PREFIX_PATH`` (``<prefix>/share/<pkg>/msg/<Name>.msg`` and ``<Name>.json``), never from
a generated class. The schema text is the type's ``.msg`` file followed by every type it
depends on, each once, as a block::

    ================================================================================
    MSG: pkg/Name
    <that type's .msg text>

which is the layout rosbag2 writes and ``mcap_ros2`` / ``rosbags`` parse.
"""

from __future__ import annotations

import json
import os
import re
from functools import lru_cache
from pathlib import Path

from snake_head_msgs_py.ament_prefix import default_ament_prefix_path

SEPARATOR = "=" * 80
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
})
_CONSTANT = re.compile(r"^\S+\s+\w+\s*=")
_TYPE_NAME = re.compile(r"^([A-Za-z_][\w]*)/(?:msg/)?([A-Za-z_]\w*)$")


def normalize_type(type_name: str) -> tuple[str, str]:
    """(package, Name) of ``pkg/msg/Name`` or ``pkg/Name``; ValueError otherwise."""
    match = _TYPE_NAME.match(type_name.strip())
    if match is None:
        raise ValueError(f"not a message type name (pkg/msg/Name): {type_name!r}")
    return match.group(1), match.group(2)


def _prefixes() -> list[Path]:
    return [Path(p) for p in default_ament_prefix_path().split(os.pathsep) if p]


def _interface_file(package: str, name: str, suffix: str) -> Path:
    for prefix in _prefixes():
        path = prefix / "share" / package / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise ValueError(f"unknown message type {package}/msg/{name}: no share/{package}/msg/{name}{suffix} "
                     f"under AMENT_PREFIX_PATH")


def _field_types(text: str, package: str) -> list[tuple[str, str]]:
    """(package, Name) of every non-primitive field type of a ``.msg`` text, in order."""
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if _CONSTANT.match(line):  # TYPE NAME=VALUE: constants are always primitive
            continue
        field_type = line.split()[0]
        base = re.sub(r"\[.*\]$", "", field_type)
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES:
            continue
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            out.append(normalize_type(base))
        else:
            out.append((package, base))
    return out


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name`` (``pkg/msg/Name``) with its dependencies."""
    package, name = normalize_type(type_name)
    root = _interface_file(package, name, ".msg").read_text(encoding="utf-8")
    blocks, seen = [root], {(package, name)}
    stack = list(reversed(_field_types(root, package)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        text = _interface_file(dep[0], dep[1], ".msg").read_text(encoding="utf-8")
        blocks.append(f"{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{text}")
        stack.extend(reversed(_field_types(text, dep[0])))
    return "\n".join(block.rstrip("\n") for block in blocks) + "\n"


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of ``type_name`` as its package installed it (``share/<pkg>/msg/*.json``)."""
    package, name = normalize_type(type_name)
    path = _interface_file(package, name, ".json")
    full = f"{package}/msg/{name}"
    for entry in json.loads(path.read_text(encoding="utf-8")).get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise ValueError(f"{path}: no type hash for {full}")
