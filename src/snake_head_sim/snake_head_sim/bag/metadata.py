"""rosbag2 ``metadata.yaml`` as ROS 2 Jazzy writes it (version 9), and QoS profiles as mappings.

Layout (``rosbag2_bagfile_information``): ``version: 9``, ``storage_identifier: mcap``,
``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``, ``message_count``,
``topics_with_message_count`` (each ``topic_metadata`` with ``name``, ``type``,
``serialization_format: cdr``, ``offered_qos_profiles`` as a list of QoS mappings and
``type_description_hash: RIHS01_...``, plus its ``message_count``), ``compression_format`` and
``compression_mode`` (rosbag2's file/message compression: empty, MCAP compresses chunks
itself), ``relative_file_paths``, ``files`` (per file: ``path``, ``starting_time``,
``duration``, ``message_count``), ``custom_data`` and ``ros_distro``. All times are integer
nanoseconds (UNIX epoch for instants).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import yaml

from snake_head_planner.model.reasons import in_words

VERSION = 9
ROS_DISTRO = "jazzy"
STORAGE_ID = "mcap"
INFINITE_NS = 2**63 - 1  # rmw's "infinite" duration: sec 9223372036, nsec 854775807
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _split_ns(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def qos_to_dict(profile: object) -> dict:
    """A version-9 QoS mapping of an rclpy ``QoSProfile`` (duck-typed: policies are enums,
    durations have ``nanoseconds``; a zero duration is rmw's "default", written as infinite)."""
    out = {
        "history": profile.history.name.lower(),  # type: ignore[attr-defined]
        "depth": int(profile.depth),  # type: ignore[attr-defined]
        "reliability": profile.reliability.name.lower(),  # type: ignore[attr-defined]
        "durability": profile.durability.name.lower(),  # type: ignore[attr-defined]
    }
    for name in _DURATIONS[:2]:
        ns = int(getattr(profile, name).nanoseconds)
        out[name] = _split_ns(ns or INFINITE_NS)
    out["liveliness"] = profile.liveliness.name.lower()  # type: ignore[attr-defined]
    ns = int(profile.liveliness_lease_duration.nanoseconds)  # type: ignore[attr-defined]
    out["liveliness_lease_duration"] = _split_ns(ns or INFINITE_NS)
    out["avoid_ros_namespace_conventions"] = bool(profile.avoid_ros_namespace_conventions)  # type: ignore[attr-defined]
    return out


def qos_summary(profile: Mapping) -> str:
    """``reliable/transient_local/keep_last 1``: the policies that decide whether two ends match."""
    history = str(profile.get("history", "?"))
    depth = f" {profile.get('depth')}" if history == "keep_last" else ""
    return f"{profile.get('reliability', '?')}/{profile.get('durability', '?')}/{history}{depth}"


@dataclass
class TopicRecord:
    """One recorded topic: name, type (``pkg/msg/Name``), offered QoS mappings, RIHS01 hash."""

    name: str
    type: str
    offered_qos_profiles: list[dict]
    type_hash: str
    message_count: int = 0
    serialization_format: str = "cdr"


@dataclass
class FileRecord:
    """One ``.mcap`` file of the bag: relative path, first/last log time (ns), messages."""

    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0

    def add(self, log_time_ns: int, count: int = 1) -> None:
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
        self.message_count += count


@dataclass
class BagMetadata:
    """Everything ``metadata.yaml`` holds (see the module docstring)."""

    topics: list[TopicRecord] = field(default_factory=list)
    files: list[FileRecord] = field(default_factory=list)
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = ROS_DISTRO
    compression_format: str = ""
    compression_mode: str = ""

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    @property
    def start_ns(self) -> int:
        starts = [f.start_ns for f in self.files if f.start_ns is not None]
        return min(starts) if starts else 0

    @property
    def end_ns(self) -> int:
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        return max(ends) if ends else 0

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def to_dict(self) -> dict:
        def file_entry(f: FileRecord) -> dict:
            start = f.start_ns or 0
            return {"path": f.path, "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": max(0, (f.end_ns or start) - start)},
                    "message_count": f.message_count}

        return {"rosbag2_bagfile_information": {
            "version": VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": {"nanoseconds_since_epoch": self.start_ns},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": t.serialization_format,
                                    "offered_qos_profiles": t.offered_qos_profiles,
                                    "type_description_hash": t.type_hash},
                 "message_count": t.message_count}
                for t in self.topics
            ],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": [f.path for f in self.files],
            "files": [file_entry(f) for f in self.files],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }}

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=False)


def parse_offered_qos(value: object) -> list[dict]:
    """Offered QoS profiles of version 9 (a list) or version ≤ 8 (a YAML string of that list)."""
    if isinstance(value, str):
        value = yaml.safe_load(value) if value.strip() else []
    if not isinstance(value, list) or not all(isinstance(p, Mapping) for p in value):
        raise ValueError(f"offered_qos_profiles must be a list of QoS mappings, got {value!r:.80}")
    return [dict(p) for p in value]


def metadata_from_dict(doc: object, where: str = "metadata.yaml") -> BagMetadata:
    """Parse a ``metadata.yaml`` document (versions 4-9); one-line ValueError naming ``where``."""
    try:
        info = doc["rosbag2_bagfile_information"]  # type: ignore[index]
        topics = [
            TopicRecord(name=str(e["topic_metadata"]["name"]), type=str(e["topic_metadata"]["type"]),
                        offered_qos_profiles=parse_offered_qos(e["topic_metadata"].get("offered_qos_profiles", [])),
                        type_hash=str(e["topic_metadata"].get("type_description_hash", "")),
                        message_count=int(e.get("message_count", 0)),
                        serialization_format=str(e["topic_metadata"].get("serialization_format", "cdr")))
            for e in info.get("topics_with_message_count") or []
        ]
        paths: Sequence[str] = info.get("relative_file_paths") or []
        by_path = {str(f["path"]): f for f in info.get("files") or []}
        files = []
        for path in paths:
            entry = by_path.get(str(path))
            record = FileRecord(str(path))
            if entry is not None and int(entry.get("message_count", 0)) > 0:
                start = int(entry["starting_time"]["nanoseconds_since_epoch"])
                record = FileRecord(str(path), start, start + int(entry["duration"]["nanoseconds"]),
                                    int(entry["message_count"]))
            files.append(record)
        return BagMetadata(topics=topics, files=files, custom_data=dict(info.get("custom_data") or {}),
                           ros_distro=str(info.get("ros_distro", "")),
                           compression_format=str(info.get("compression_format", "") or ""),
                           compression_mode=str(info.get("compression_mode", "") or ""))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"{where}: not a rosbag2 metadata file ({in_words(exc)})") from None
