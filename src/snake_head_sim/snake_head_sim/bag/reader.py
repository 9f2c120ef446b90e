"""Reading rosbag2/MCAP bags back: what is in them (``bag-info``) and their messages (``replay``).

A bag is a directory with ``metadata.yaml`` and ``.mcap`` files, a directory of ``.mcap``
files whose ``metadata.yaml`` is missing (it is rebuilt from the files), or one bare ``.mcap``
file. A file that has its summary is read through it; a file without one (its recorder was
killed, or the file was cut) is scanned record by record up to the first incomplete record:
everything before it is used, and :attr:`FileInfo.lost_bytes` says how much after it is not.

Every chunk is checked when the bag is opened (it decompresses, and its records match the CRC
the writer stored): a chunk that fails is skipped by every reader of the bag, and
:attr:`FileInfo.bad_chunks` / :attr:`FileInfo.bad_messages` count it and the messages it held,
so that ``bag-info``, ``replay`` and ``report`` see the same messages. File paths listed in
``metadata.yaml`` must stay inside the bag folder. Errors are one-line ``ValueError``s naming
the path. No ROS here.
"""

from __future__ import annotations

import datetime as dt
import heapq
import io
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Message, MessageIndex, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from snake_head_planner.model.config import read_yaml_file

from .metadata import BagMetadata, FileRecord, TopicRecord, metadata_from_dict, parse_offered_qos, qos_summary

# what reading damaged MCAP data raises: mcap's own errors and CRC mismatches (a ValueError),
# struct.error on a record cut short, zstd's ZstdError on bad chunk data
READ_ERRORS = (McapError, EOFError, ValueError, OSError, KeyError, IndexError, struct.error, zstandard.ZstdError,
               MemoryError)
_CHUNK_ERRORS = (*READ_ERRORS, RuntimeError)  # and lz4's RuntimeError, caught around a chunk's decoding only


@dataclass(frozen=True)
class RecordedMessage:
    """One message as recorded: topic, type (``pkg/msg/Name``), CDR bytes, times in ns."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class FileInfo:
    """One ``.mcap`` file: its topics' counts, time span (ns), chunk compressions, and whether it
    was complete (has its summary) or how many bytes at its end could not be read."""

    path: Path
    size: int
    complete: bool
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    compression: set[str] = field(default_factory=set)
    lost_bytes: int = 0
    bad_chunks: int = 0  # chunks that did not decompress or failed their CRC (skipped)
    bad_messages: int = 0  # messages those chunks held, as the file's indexes count them
    chunks: int = 0  # chunks in all
    skip: frozenset[int] = frozenset()  # start offsets of the bad chunks of a complete file

    @property
    def message_count(self) -> int:
        """Messages that can be read (those of bad chunks left out)."""
        return sum(self.counts.values())


@dataclass
class BagInfo:
    """A bag: its metadata (read or rebuilt), its files, and notes on what was missing or lost."""

    path: Path
    metadata: BagMetadata
    files: list[FileInfo]
    notes: list[str]

    @property
    def size(self) -> int:
        return sum(f.size for f in self.files)

    def topic(self, name: str) -> TopicRecord | None:
        return next((t for t in self.metadata.topics if t.name == name), None)


def _channel_topics(channels: dict[int, Channel], schemas: dict[int, Schema]) -> dict[int, tuple[str, str]]:
    return {cid: (c.topic, schemas[c.schema_id].name if c.schema_id in schemas else "") for cid, c in channels.items()}


def read_chunk(stream, index: ChunkIndex) -> list:
    """The records of the chunk ``index`` points to, read within its stated length, decompressed
    and checked against its CRC; one of :data:`READ_ERRORS` (or lz4's RuntimeError) when any of that
    fails."""
    end = stream.seek(0, io.SEEK_END)
    if not 9 <= index.chunk_length <= end - index.chunk_start_offset or index.chunk_start_offset < 0:
        raise McapError(f"chunk index points outside the file ({index.chunk_start_offset} + {index.chunk_length})")
    stream.seek(index.chunk_start_offset)
    raw = stream.read(index.chunk_length)
    if len(raw) != index.chunk_length or len(raw) < 9 or raw[0] != Opcode.CHUNK:
        raise McapError(f"no chunk record at offset {index.chunk_start_offset}")
    return breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(raw[9:]))), validate_crc=True)


def _complete_file(path: Path, topics: dict[str, TopicRecord]) -> FileInfo | None:
    """FileInfo from the summary with every chunk checked (:func:`read_chunk`), or None when the
    file has no summary (or it cannot be read)."""
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except READ_ERRORS:
        return None
    if summary is None or summary.statistics is None:
        return None
    info = FileInfo(path, path.stat().st_size, True)
    names = _channel_topics(summary.channels, summary.schemas)
    for cid, channel in summary.channels.items():
        _note_topic(topics, channel, names[cid][1])
    info.compression = {c.compression or "none" for c in summary.chunk_indexes}
    info.chunks = len(summary.chunk_indexes)
    skip = set()
    with open(path, "rb") as stream:
        for index in summary.chunk_indexes:
            try:
                records = read_chunk(stream, index)
            except _CHUNK_ERRORS:
                skip.add(index.chunk_start_offset)
                continue
            for record in records:
                if isinstance(record, Message) and record.channel_id in names:
                    topic = names[record.channel_id][0]
                    info.counts[topic] = info.counts.get(topic, 0) + 1
            if any(isinstance(r, Message) for r in records):
                starts = [index.message_start_time] + ([] if info.start_ns is None else [info.start_ns])
                ends = [index.message_end_time] + ([] if info.end_ns is None else [info.end_ns])
                info.start_ns, info.end_ns = min(starts), max(ends)
    info.skip, info.bad_chunks = frozenset(skip), len(skip)
    info.bad_messages = max(0, summary.statistics.message_count - info.message_count)
    return info


def _note_topic(topics: dict[str, TopicRecord], channel: Channel, type_name: str) -> None:
    if channel.topic in topics:
        return
    try:
        qos = parse_offered_qos(channel.metadata.get("offered_qos_profiles", ""))
    except ValueError:
        qos = []
    topics[channel.topic] = TopicRecord(channel.topic, type_name, qos, channel.metadata.get("topic_type_hash", ""))


class _Position:
    """A read-only file that remembers how far it has been read."""

    def __init__(self, stream) -> None:
        self._stream, self.position = stream, 0

    def read(self, n: int = -1) -> bytes:
        data = self._stream.read(n)
        self.position += len(data)
        return data


def _scan(path: Path,
          topics: dict[str, TopicRecord] | None = None) -> Iterator[tuple[FileInfo, RecordedMessage | None]]:
    """Read ``path`` record by record up to the first incomplete one, skipping chunks that fail
    their check (counted with the messages the message indexes after them list); yields (info so
    far, message) per message and once at the end (message None) with ``lost_bytes`` set."""
    info = FileInfo(path, path.stat().st_size, False)
    topics = {} if topics is None else topics
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    good = 0
    after_bad_chunk = False
    with open(path, "rb") as raw:
        stream = _Position(raw)
        try:
            for record in StreamReader(stream, skip_magic=False, emit_chunks=True).records:
                good = stream.position
                if isinstance(record, MessageIndex):
                    info.bad_messages += len(record.records) if after_bad_chunk else 0
                    continue
                after_bad_chunk = False
                if isinstance(record, Chunk):
                    info.chunks += 1
                    info.compression.add(record.compression or "none")
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except _CHUNK_ERRORS:
                        info.bad_chunks += 1
                        after_bad_chunk = True
                        continue
                else:
                    inner = [record]
                for item in inner:
                    if isinstance(item, Schema):
                        schemas[item.id] = item
                    elif isinstance(item, Channel):
                        channels[item.id] = item
                        _note_topic(topics, item, schemas[item.schema_id].name if item.schema_id in schemas else "")
                    elif isinstance(item, Message) and item.channel_id in channels:
                        channel = channels[item.channel_id]
                        type_name = schemas[channel.schema_id].name if channel.schema_id in schemas else ""
                        info.counts[channel.topic] = info.counts.get(channel.topic, 0) + 1
                        info.start_ns = item.log_time if info.start_ns is None else min(info.start_ns, item.log_time)
                        info.end_ns = item.log_time if info.end_ns is None else max(info.end_ns, item.log_time)
                        yield info, RecordedMessage(channel.topic, type_name, bytes(item.data), item.log_time,
                                                    item.publish_time)
            good = info.size
        except READ_ERRORS:
            pass
    info.lost_bytes = info.size - good
    yield info, None


def _inside(root: Path, file: Path, where: Path) -> Path:
    """``file``, refused unless it lies inside the bag folder ``root`` (symbolic links followed)."""
    try:
        file.resolve().relative_to(root.resolve())
    except ValueError:
        raise ValueError(f"{where}: file {file.name!r} ({file}) lies outside the bag folder {root}") from None
    return file


def _mcap_files(path: Path) -> tuple[Path, list[Path], BagMetadata | None]:
    if not path.exists():
        raise ValueError(f"{path}: no such file or directory")
    if path.is_file():
        if path.suffix != ".mcap":
            raise ValueError(f"{path}: not a bag (a directory with metadata.yaml or an .mcap file)")
        return path.parent, [path], None
    meta_path = path / "metadata.yaml"
    if meta_path.is_file():
        meta = metadata_from_dict(read_yaml_file(meta_path, "bag metadata"), str(meta_path))
        if meta.files and not all(f.path.endswith(".mcap") for f in meta.files):
            raise ValueError(f"{meta_path}: only MCAP storage is supported, files {[f.path for f in meta.files]}")
        files = [_inside(path, path / f.path, meta_path) for f in meta.files]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise ValueError(f"{meta_path}: listed file(s) missing: {', '.join(missing)}")
        return path, files, meta
    files = sorted(path.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
    if not files:
        raise ValueError(f"{path}: no bag here (neither metadata.yaml nor .mcap files)")
    return path, [_inside(path, f, path) for f in files], None


def open_bag(path: str | Path) -> BagInfo:
    """Read what a bag holds (module docstring); ValueError with one line for anything that is
    not a readable bag."""
    root, paths, meta = _mcap_files(Path(path))
    topics: dict[str, TopicRecord] = {t.name: t for t in meta.topics} if meta else {}
    files, notes = [], []
    for file_path in paths:
        info = _complete_file(file_path, topics)
        if info is None:
            for info, _ in _scan(file_path, topics):
                pass
            if info.message_count == 0 and info.lost_bytes == info.size:
                raise ValueError(f"{file_path}: not an MCAP file (or nothing in it is readable)")
            notes.append(f"{file_path.name}: incomplete (no summary; the recorder was killed or the file was cut): "
                         f"{info.message_count} messages readable, last {info.lost_bytes} bytes unreadable")
        if info.bad_chunks:
            notes.append(f"{file_path.name}: {info.bad_chunks} of {info.chunks} chunks unreadable (checksum or "
                         f"decompression failed), skipped: {info.bad_messages} messages lost, "
                         f"{info.message_count} readable")
        files.append(info)
    rebuilt = BagMetadata(topics=list(topics.values()))
    for info in files:
        record = FileRecord(info.path.name)
        if info.message_count:
            record.add(info.start_ns, 0)
            record.add(info.end_ns, info.message_count)
        rebuilt.files.append(record)
    for topic in rebuilt.topics:
        topic.message_count = sum(f.counts.get(topic.name, 0) for f in files)
    if meta is None and Path(path).is_dir():
        notes.append("no metadata.yaml: rebuilt from the .mcap files")
    elif meta is not None and meta.message_count != rebuilt.message_count:
        notes.append(f"metadata.yaml lists {meta.message_count} messages, the files hold {rebuilt.message_count}")
    if meta is not None:
        rebuilt.ros_distro, rebuilt.custom_data = meta.ros_distro, meta.custom_data
        rebuilt.compression_format, rebuilt.compression_mode = meta.compression_format, meta.compression_mode
    return BagInfo(root if Path(path).is_dir() else Path(path), rebuilt, files, notes)


def _complete_messages(info: FileInfo, topics: set[str] | None, start_ns: int) -> Iterator[RecordedMessage]:
    """The messages of a complete file in log-time order, chunk by chunk through its index (the
    chunks :func:`_complete_file` found bad skipped, as any that fails now)."""
    with open(info.path, "rb") as stream:
        summary = make_reader(stream).get_summary()
        kinds = _channel_topics(summary.channels, summary.schemas)
        wanted = None if not topics else {cid for cid, (topic, _) in kinds.items() if topic in topics}
        # (time, 0 = chunk to open / 1 = message, tie-break, item): a chunk opens before any
        # message of the same time is handed out, as mcap's own reader orders them
        heap: list = [(c.message_start_time, 0, (c.chunk_start_offset, 0), c) for c in summary.chunk_indexes
                      if c.chunk_start_offset not in info.skip and c.message_end_time >= start_ns
                      and (wanted is None or not c.message_index_offsets or wanted & set(c.message_index_offsets))]
        heapq.heapify(heap)
        while heap:
            _, kind, order, item = heapq.heappop(heap)
            if kind == 1:
                yield item
                continue
            try:
                records = read_chunk(stream, item)
            except _CHUNK_ERRORS:
                continue
            for i, m in enumerate(records):
                if isinstance(m, Message) and m.channel_id in kinds and m.log_time >= start_ns and \
                        (wanted is None or m.channel_id in wanted):
                    topic, type_name = kinds[m.channel_id]
                    heapq.heappush(heap, (m.log_time, 1, (order[0], i), RecordedMessage(
                        topic, type_name, bytes(m.data), m.log_time, m.publish_time)))


def _file_messages(info: FileInfo, topics: set[str] | None, start_ns: int) -> Iterator[RecordedMessage]:
    if info.complete:
        yield from _complete_messages(info, topics, start_ns)
        return
    buffered = [m for _, m in _scan(info.path) if m is not None and m.log_time_ns >= start_ns
                and (not topics or m.topic in topics)]
    yield from sorted(buffered, key=lambda m: m.log_time_ns)


def iter_messages(bag: BagInfo, topics: Iterable[str] | None = None, start_ns: int = 0) -> Iterator[RecordedMessage]:
    """Messages of ``topics`` (all when None) with log time >= ``start_ns``, in log-time order
    across the bag's files."""
    wanted = set(topics) if topics else None
    return heapq.merge(*(_file_messages(f, wanted, start_ns) for f in bag.files), key=lambda m: m.log_time_ns)


def _stamp(ns: int) -> str:
    when = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.timezone.utc)
    return f"{when:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def format_info(bag: BagInfo) -> str:
    """The bag described like ``ros2 bag info`` (plus chunk compression, QoS and any losses)."""
    meta = bag.metadata
    chunks = sorted(set().union(*(f.compression for f in bag.files))) or ["none"]
    pad = " " * 19
    lines = [
        f"Files:             {(chr(10) + pad).join(f.path.name for f in bag.files)}",
        f"Bag size:          {_size(bag.size)}",
        "Storage id:        mcap",
        f"ROS Distro:        {meta.ros_distro or 'unknown'}",
        f"Duration:          {meta.duration_ns / 1e9:.9f}s",
        f"Start:             {_stamp(meta.start_ns)}",
        f"End:               {_stamp(meta.end_ns)}",
        f"Messages:          {meta.message_count}",
        f"Compression:       {meta.compression_format or ', '.join(chunks)} "
        f"({'rosbag2 ' + meta.compression_mode if meta.compression_format else 'MCAP chunks'})",
    ]
    for i, t in enumerate(meta.topics):
        qos = "; ".join(qos_summary(p) for p in t.offered_qos_profiles) or "unknown"
        head = "Topic information: " if i == 0 else pad
        lines.append(f"{head}Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
                     f"Serialization Format: {t.serialization_format} | QoS: {qos}")
    if not meta.topics:
        lines.append("Topic information: ")
    lines += ["Service:           0", "Service information: "]
    lines += [f"Warning:           {note}" for note in bag.notes]
    return "\n".join(lines)
