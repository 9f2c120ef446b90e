"""A rosbag2 bag writer in MCAP storage that keeps what it has written readable if it dies.

:class:`BagWriter` writes ``<dir>/<dir name>_<k>.mcap`` files (profile ``ros2``, ``ros2msg``
schemas, ``cdr`` channels carrying ``offered_qos_profiles`` and ``topic_type_hash`` metadata,
zstd or lz4 chunks, message indexes and a summary on close) and one ``<dir>/metadata.yaml``.

Crash safety: the files are unbuffered, so every finished chunk is in the operating system's
hands the moment it is written. A chunk is finished when it reaches ``chunk_size`` bytes or
when :meth:`BagWriter.poll` finds it older than ``flush_period_s``; ``metadata.yaml`` is written
at open and rewritten (atomically, by rename) whenever a chunk is finished, counting the
messages that are on disk. A process killed outright therefore leaves every message but those
of the last unfinished chunk readable, and a ``metadata.yaml`` that lists exactly those.

Write errors (a full disk, ENOSPC; any ``OSError`` of the file or of ``metadata.yaml``): the
writer stops for good and raises :class:`BagWriteError` once, saying how many messages the bag
keeps. The file is cut back to the end of its last finished chunk (what ``metadata.yaml`` last
counted) and a last metadata rewrite is tried, so the bag reads as a cut one reads: every
finished chunk, nothing half written. No ROS here: bytes in, bytes out.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from . import msgdefs
from .metadata import BagMetadata, FileRecord, TopicRecord

PROFILE = "ros2"
LIBRARY = "snake_head recorder (mcap python)"
DEFAULT_CHUNK_SIZE = 1024 * 1024  # bytes of uncompressed messages per chunk (rosbag2's default)
DEFAULT_FLUSH_PERIOD_S = 1.0  # s, longest time a message waits in an unfinished chunk
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagWriteError(Exception):
    """The bag could not be written (disk full, I/O error); ``kept`` messages are in it."""

    def __init__(self, directory: Path, reason: str, kept: int) -> None:
        super().__init__(f"cannot write the bag {directory}: {reason}; it keeps the {kept} messages written "
                         "before (every finished chunk)")
        self.directory, self.reason, self.kept = directory, reason, kept


class _DirectFile:
    """A file whose every ``write`` goes straight to the operating system (no user-space buffer:
    ``mcap``'s Writer would wrap a raw ``FileIO`` in a ``BufferedWriter``, which a SIGKILL empties)."""

    def __init__(self, path: Path) -> None:
        self._raw = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by close()
        self._position = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            view = view[self._raw.write(view):]
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is buffered here."""

    def cut(self, size: int) -> None:
        """Drop everything after ``size`` bytes (a half-written record after a write error)."""
        self._raw.truncate(size)
        self._position = size

    def close(self) -> None:
        self._raw.close()


def prepare_output(directory: str | Path) -> Path:
    """Create ``directory`` (or accept an empty one) and check it is writable; ValueError with one
    line otherwise. Called before anything subscribes."""
    path = Path(directory)
    if path.exists() and not path.is_dir():
        raise ValueError(f"output {path} exists and is not a directory")
    if path.is_dir() and any(path.iterdir()):
        raise ValueError(f"output directory {path} is not empty (a bag is never written over another)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".snake_head_write_test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"cannot write to output directory {path}: {exc.strerror or exc}") from None
    return path


class BagWriter:
    """Split-file rosbag2/MCAP writer (see the module docstring). Use as a context manager;
    :meth:`close` is idempotent.

    Args:
        directory: bag directory (created; must be empty if it exists).
        compression: "zstd", "lz4" or "none" (chunk compression).
        chunk_size: bytes of uncompressed records per chunk.
        max_bag_size: bytes; a file reaching it is closed and the next one started (0 = no limit).
        max_bag_duration_ns: ns of log time per file (0 = no limit).
        flush_period_s: s, see :meth:`poll`.
    """

    def __init__(self, directory: str | Path, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 max_bag_size: int = 0, max_bag_duration_ns: int = 0,
                 flush_period_s: float = DEFAULT_FLUSH_PERIOD_S) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {compression!r}")
        if max_bag_size < 0 or max_bag_duration_ns < 0 or chunk_size <= 0:
            raise ValueError("chunk size must be > 0 and split limits >= 0")
        self.directory = prepare_output(directory)
        self._compression = COMPRESSIONS[compression]
        self._chunk_size = chunk_size
        self._max_size, self._max_duration = max_bag_size, max_bag_duration_ns
        self._flush_period = flush_period_s
        self.meta = BagMetadata(custom_data={})
        self._pending: dict[int, int] = {}  # topic index -> messages in the unfinished chunk
        self._pending_times: list[int] = []
        self._pending_bytes = 0
        self._stream = None
        self._writer: Writer | None = None
        self._channels: dict[int, int] = {}  # topic index -> channel id in the current file
        self._file: FileRecord | None = None
        self._written = 0  # bytes on disk of the current file
        self._chunk_opened = 0.0  # monotonic s at which the unfinished chunk got its first message
        self._sequence = 0
        self._closed = False
        self.error: BagWriteError | None = None  # set by the first write error; nothing is written after
        try:
            self._open_file()
            self._write_metadata()
        except OSError as exc:  # e.g. a full disk: nothing recorded yet
            raise ValueError(f"cannot write to output directory {self.directory}: {exc.strerror or exc}") from None

    # ---- topics and messages --------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: list[dict]) -> int:
        """Register a topic (``pkg/msg/Name``); its index for :meth:`write`. ValueError for a type
        without an installed definition; :class:`BagWriteError` when the bag cannot be written."""
        package, base = msgdefs.normalize_type(type_name)
        full = f"{package}/msg/{base}"
        record = TopicRecord(name, full, list(offered_qos_profiles), msgdefs.type_hash(full))
        msgdefs.message_definition(full)  # fail now, not in the middle of a file
        self._check_open()
        self.meta.topics.append(record)
        index = len(self.meta.topics) - 1
        with self._guard():
            self._register(index)
            self._write_metadata()
        return index

    def write(self, topic: int, data: bytes, log_time_ns: int, publish_time_ns: int = 0) -> None:
        """Write one serialized (CDR) message as received, with its receive and publish times;
        :class:`BagWriteError` when the bag cannot be written (then and on every later call)."""
        self._check_open()
        with self._guard():
            self._write(topic, data, log_time_ns, publish_time_ns)

    def _check_open(self) -> None:
        if self.error is not None:
            raise self.error
        if self._writer is None:
            raise ValueError("bag writer is closed")

    @contextlib.contextmanager
    def _guard(self):
        """Turn the first OSError into :class:`BagWriteError` after leaving a readable bag."""
        try:
            yield
        except OSError as exc:
            self._fail(exc)
            raise self.error from None

    def _fail(self, exc: OSError) -> None:
        """Stop for good: cut the file back to its last finished chunk, try a last metadata.yaml."""
        kept = self.meta.message_count
        self.error = BagWriteError(self.directory, exc.strerror or str(exc), kept)
        self._writer, self._closed = None, True
        self._pending, self._pending_times, self._pending_bytes = {}, [], 0
        with contextlib.suppress(OSError):
            self._stream.cut(self._written)
        with contextlib.suppress(OSError):
            self._stream.close()
        try:
            self._write_metadata()  # the cut may have freed the space it needs
        except OSError:
            with contextlib.suppress(OSError):
                (self.directory / "metadata.yaml.tmp").unlink(missing_ok=True)

    def _write(self, topic: int, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self._split_due(log_time_ns):
            self._roll()
        if not self._pending_times:
            self._chunk_opened = time.monotonic()
        self._sequence += 1
        self._writer.add_message(self._channels[topic], log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns or log_time_ns, sequence=self._sequence)
        self._pending[topic] = self._pending.get(topic, 0) + 1
        self._pending_times.append(log_time_ns)
        self._pending_bytes += len(data)
        if self._stream.tell() != self._written:  # the writer finished a chunk: it is on disk
            self._chunk_done()

    def poll(self) -> None:
        """Finish the unfinished chunk if its first message is ``flush_period_s`` old (call it
        from a timer, so that a quiet topic's messages reach the disk too)."""
        if self._writer is not None and self._pending_times and \
                time.monotonic() - self._chunk_opened >= self._flush_period:
            with self._guard():
                self._writer.flush()
                self._chunk_done()

    @property
    def message_count(self) -> int:
        """Messages written so far (on disk or in the unfinished chunk)."""
        return self.meta.message_count + sum(self._pending.values())

    # ---- files ---------------------------------------------------------------------------
    def _open_file(self) -> None:
        name = f"{self.directory.name}_{len(self.meta.files)}.mcap"
        self._stream = _DirectFile(self.directory / name)
        self._writer = Writer(self._stream, chunk_size=self._chunk_size, compression=self._compression)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._file = FileRecord(name)
        self.meta.files.append(self._file)
        self._channels = {}
        for index in range(len(self.meta.topics)):
            self._register(index)
        self._written = self._stream.tell()

    def _register(self, index: int) -> None:
        topic = self.meta.topics[index]
        schema = self._writer.register_schema(name=topic.type, encoding="ros2msg",
                                              data=msgdefs.message_definition(topic.type).encode())
        qos_text = yaml.safe_dump(topic.offered_qos_profiles, sort_keys=False, default_flow_style=False).strip()
        self._channels[index] = self._writer.register_channel(
            topic=topic.name, message_encoding="cdr", schema_id=schema,
            metadata={"offered_qos_profiles": qos_text, "topic_type_hash": topic.type_hash})

    def _split_due(self, log_time_ns: int) -> bool:
        f = self._file
        if f is None or f.message_count + sum(self._pending.values()) == 0:
            return False
        if self._max_size and self._written + self._pending_bytes >= self._max_size:
            return True
        start = f.start_ns if f.start_ns is not None else self._pending_times[0]
        return bool(self._max_duration) and log_time_ns - start >= self._max_duration

    def _chunk_done(self) -> None:
        """Everything written so far is on disk: count it and rewrite metadata.yaml."""
        self._written = self._stream.tell()
        for index, n in self._pending.items():
            self.meta.topics[index].message_count += n
        if self._pending_times:
            self._file.add(min(self._pending_times), 0)
            self._file.add(max(self._pending_times), len(self._pending_times))
        self._pending, self._pending_times, self._pending_bytes = {}, [], 0
        self._write_metadata()

    def _close_file(self) -> None:
        self._writer.flush()
        self._chunk_done()
        self._writer.add_metadata("rosbag2", {"serialized_metadata": self.meta.to_yaml(), "ROS_DISTRO": "jazzy"})
        self._writer.finish()
        self._stream.close()
        self._writer = None

    def _roll(self) -> None:
        self._close_file()
        self._open_file()
        self._write_metadata()

    def _write_metadata(self) -> None:
        tmp = self.directory / "metadata.yaml.tmp"
        tmp.write_text(self.meta.to_yaml(), encoding="utf-8")
        os.replace(tmp, self.directory / "metadata.yaml")

    def close(self) -> None:
        """Finish the last chunk and file (summary) and write the final metadata.yaml;
        :class:`BagWriteError` when that cannot be written (the bag is then left as after a
        failed write; a second call returns quietly)."""
        if self._closed:
            return
        with self._guard():
            if self._writer is not None:
                self._close_file()
            self._write_metadata()
        self._closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
