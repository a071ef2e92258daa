"""MCAP bag storage in rosbag2's layout: a writer for recorded bytes and a tolerant reader.

Writer (:class:`BagWriter`): MCAP profile ``ros2``, one schema per type
(``ros2msg`` text from :mod:`.schema`), one channel per topic with metadata
``offered_qos_profiles`` and ``topic_type_hash``, message encoding ``cdr``,
log time = receive time, publish time = send time, chunk compression
(zstd, lz4 or none), a ``rosbag2`` metadata record in each file, and for a
bag directory ``metadata.yaml`` version 9 with files ``<dir>_<i>.mcap``.
The bytes given to :meth:`BagWriter.write` are stored as they are: they must
be what the wire delivered (a raw subscription), never re-serialised.

Crash safety: chunks go to the file with unbuffered writes the moment they
are complete, and a chunk is closed at the latest ``max_chunk_age_s`` after
its first message. A SIGKILL therefore loses at most the open chunk (at most
``chunk_size`` bytes or ``max_chunk_age_s`` of data); everything before it is
read back by :class:`BagReader`, which does not need the summary section.

Reader (:class:`BagReader`): a ``.mcap`` file, a bag directory with
``metadata.yaml`` (any tool's: rosbag2, rosbags, ours) or, with a warning, a
directory without one. Truncated files, corrupt chunks and missing files are
reported in :attr:`BagReader.problems` and everything readable is still read.
"""

from __future__ import annotations

import heapq
import os
import re
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from . import __version__
from .metadata import (
    METADATA_FILENAME,
    METADATA_RECORD_NAME,
    BagMetadata,
    FileInfo,
    MetadataError,
    TopicInfo,
    metadata_from_dict,
    read_metadata_yaml,
    serialized_metadata,
    write_metadata_yaml,
)
from .qos import QosProfile, profiles_from_yaml, profiles_to_yaml_text
from .schema import message_definition, normalize_type_name

COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
DEFAULT_CHUNK_SIZE = 768 * 1024  # rosbag2's MCAP default (mcap C++ writer)
LIBRARY = f"itasc_core.bag {__version__}"


class BagError(RuntimeError):
    """A bag cannot be opened or written; the message says what to fix."""


class BagWriteError(BagError):
    """Writing failed (disk full, file size limit, I/O error); data before it is kept."""


class _UnbufferedFile:
    """A file the MCAP writer writes straight to the OS (no user-space buffer lost on SIGKILL).

    Deliberately not an ``io.RawIOBase``: the MCAP writer would wrap one in a
    ``BufferedWriter``.
    """

    def __init__(self, path: Path):
        # O_EXCL: never overwrite an existing recording
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        total = len(view)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += total
        return total

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class _Topic:
    info: TopicInfo
    encoding: str
    schema_text: bytes
    channel_id: int = 0
    file_count: int = 0


@dataclass
class WriterStats:
    message_count: int = 0
    bytes_written: int = 0
    files: int = 0
    topics: int = 0


class BagWriter:
    """Writes a bag directory (``metadata.yaml`` + ``<name>_<i>.mcap``) or one ``.mcap`` file.

    ``output`` ending in ``.mcap`` means a single file (no splitting); anything
    else is a bag directory, created here (it must not exist yet, as with
    ``ros2 bag record -o``). ``max_bag_size`` (bytes) and ``max_bag_duration_ns``
    split the bag into a new file when reached (0 = off).
    """

    def __init__(
        self,
        output: Path | str,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_bag_size: int = 0,
        max_bag_duration_ns: int = 0,
        max_chunk_age_s: float = 1.0,
        custom_data: dict[str, str] | None = None,
    ):
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r}: use one of {', '.join(COMPRESSIONS)}")
        self.output = Path(output)
        self.single_file = self.output.suffix == ".mcap"
        if self.output.exists():
            raise BagError(f"output {self.output} exists already: choose a new name or remove it")
        if self.single_file and (max_bag_size or max_bag_duration_ns):
            raise BagError("splitting (--max-bag-size/--max-bag-duration) needs a bag directory, not a .mcap")
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self.max_chunk_age_s = float(max_chunk_age_s)
        self.custom_data = custom_data
        self._topics: dict[str, _Topic] = {}
        self._files: list[FileInfo] = []
        self._closed_bytes = 0
        self._writer: Writer | None = None
        self._file: _UnbufferedFile | None = None
        self._file_start_ns: int | None = None
        self._file_end_ns = 0
        self._chunk_started: float | None = None
        self._chunk_bytes = 0
        self.stats = WriterStats()
        self.failed: str | None = None
        try:
            if not self.single_file:
                self.output.mkdir(parents=True)
            elif not self.output.parent.is_dir():
                raise BagError(f"directory {self.output.parent} does not exist")
        except OSError as e:
            raise BagError(f"cannot create {self.output}: {e.strerror}") from e
        self._open_file()

    # -- files ---------------------------------------------------------------
    def _file_path(self, index: int) -> Path:
        if self.single_file:
            return self.output
        return self.output / f"{self.output.name}_{index}.mcap"

    def _open_file(self) -> None:
        path = self._file_path(len(self._files))
        try:
            self._file = _UnbufferedFile(path)
            self._writer = Writer(
                self._file,  # type: ignore[arg-type]
                chunk_size=self.chunk_size,
                compression=COMPRESSIONS[self.compression],
                index_types=IndexType.ALL,
                repeat_channels=True,
                repeat_schemas=True,
                use_chunking=True,
                use_statistics=True,
                use_summary_offsets=True,
                # CRCs let a reader tell a corrupt chunk from a good one (zlib crc32 is cheap)
                enable_crcs=True,
            )
            self._writer.start(profile="ros2", library=LIBRARY)
        except OSError as e:
            raise self._fail(f"cannot write {path}: {e.strerror}") from e
        self._files.append(FileInfo(path=path.name))
        self.stats.files = len(self._files)
        self._file_start_ns = None
        self._chunk_started = None
        self._chunk_bytes = 0
        self._schema_ids: dict[str, int] = {}
        for topic in self._topics.values():
            self._register(topic)

    def _register(self, topic: _Topic) -> None:
        assert self._writer is not None
        t = topic.info
        sid = self._schema_ids.get(t.type)
        if sid is None:
            sid = self._writer.register_schema(name=t.type, encoding=topic.encoding, data=topic.schema_text)
            self._schema_ids[t.type] = sid
        topic.channel_id = self._writer.register_channel(
            topic=t.name,
            message_encoding=t.serialization_format,
            schema_id=sid,
            metadata={
                "offered_qos_profiles": profiles_to_yaml_text(t.offered_qos_profiles),
                "topic_type_hash": t.type_description_hash,
            },
        )
        topic.file_count = 0

    def _fail(self, why: str) -> BagWriteError:
        self.failed = why
        return BagWriteError(why)

    def _finish_file(self) -> None:
        if self._writer is None or self._file is None:
            return
        info = self._files[-1]
        info.starting_time_ns = self._file_start_ns or 0
        info.duration_ns = max(0, self._file_end_ns - info.starting_time_ns) if self._file_start_ns else 0
        writer, f = self._writer, self._file
        self._writer, self._file = None, None
        try:
            writer.flush()
            record = {"serialized_metadata": serialized_metadata(self.metadata())}
            writer.add_metadata(METADATA_RECORD_NAME, record)
            writer.finish()
        except OSError as e:
            self._closed_bytes += f.tell()
            f.close()
            raise self._fail(f"cannot finish {info.path}: {e.strerror}") from e
        self._closed_bytes += f.tell()
        f.close()

    # -- topics and messages -----------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: Iterable[QosProfile] = (),
        type_hash: str = "",
        serialization_format: str = "cdr",
    ) -> None:
        """Declare a topic (once); its schema comes from the installed ``.msg`` files."""
        if name in self._topics:
            return
        type_name = normalize_type_name(type_name)
        definition = message_definition(type_name)
        topic = _Topic(
            info=TopicInfo(
                name=name,
                type=type_name,
                serialization_format=serialization_format,
                offered_qos_profiles=list(offered_qos_profiles),
                type_description_hash=type_hash,
            ),
            encoding=definition.encoding,
            schema_text=definition.text.encode("utf-8"),
        )
        self._topics[name] = topic
        self.stats.topics = len(self._topics)
        if self._writer is not None:
            try:
                self._register(topic)
            except OSError as e:
                raise self._fail(f"cannot write topic {name}: {e.strerror}") from e

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one message's serialized bytes; splits and closes chunks as configured."""
        if self.failed:
            raise BagWriteError(self.failed)
        t = self._topics[topic]
        if self._file_start_ns is not None and self._should_split(log_time_ns):
            self.split()
        assert self._writer is not None and self._file is not None
        try:
            self._writer.add_message(
                channel_id=t.channel_id, log_time=int(log_time_ns), data=data, publish_time=int(publish_time_ns)
            )
            if self._chunk_started is None:
                self._chunk_started = time.monotonic()
            # mirror of the writer's chunk fill (record header 31 bytes + data): to know when it closed one
            self._chunk_bytes += 31 + len(data)
            if self._chunk_bytes > self.chunk_size:
                self._chunk_bytes = 0
                self._chunk_started = None
        except OSError as e:
            raise self._fail(f"writing {self._file_path(len(self._files) - 1)} failed: {e.strerror}") from e
        if self._file_start_ns is None:
            self._file_start_ns = int(log_time_ns)
        self._file_end_ns = max(self._file_end_ns, int(log_time_ns))
        t.info.message_count += 1
        t.file_count += 1
        self._files[-1].message_count += 1
        self.stats.message_count += 1
        self.stats.bytes_written = self._closed_bytes + self._file.tell()

    def _should_split(self, log_time_ns: int) -> bool:
        if self.single_file or self._file is None:
            return False
        if self.max_bag_size and self._file.tell() + self._chunk_bytes >= self.max_bag_size:
            return True
        if self.max_bag_duration_ns and self._file_start_ns is not None:
            return log_time_ns - self._file_start_ns >= self.max_bag_duration_ns
        return False

    def split(self) -> None:
        """Close the current file and continue in the next one (``<dir>_<i+1>.mcap``)."""
        if self.single_file:
            return
        self._finish_file()
        self._write_metadata_yaml()
        self._open_file()

    def maybe_flush(self) -> None:
        """Close the open chunk if it is older than ``max_chunk_age_s`` (bounds SIGKILL loss)."""
        if self._writer is None or self._chunk_started is None or self.failed:
            return
        if time.monotonic() - self._chunk_started >= self.max_chunk_age_s:
            try:
                self._writer.flush()
            except OSError as e:
                raise self._fail(f"writing a chunk failed: {e.strerror}") from e
            self._chunk_started = None
            self._chunk_bytes = 0
            if self._file is not None:
                self.stats.bytes_written = self._closed_bytes + self._file.tell()

    def metadata(self) -> BagMetadata:
        files = [FileInfo(f.path, f.starting_time_ns, f.duration_ns, f.message_count) for f in self._files]
        if self._file is not None and files:
            files[-1].starting_time_ns = self._file_start_ns or 0
            files[-1].duration_ns = max(0, self._file_end_ns - (self._file_start_ns or 0))
        starts = [f.starting_time_ns for f in files if f.message_count]
        ends = [f.starting_time_ns + f.duration_ns for f in files if f.message_count]
        start = min(starts) if starts else 0
        return BagMetadata(
            storage_identifier="mcap",
            starting_time_ns=start,
            duration_ns=(max(ends) - start) if ends else 0,
            message_count=self.stats.message_count,
            topics=[
                TopicInfo(
                    t.info.name,
                    t.info.type,
                    t.info.serialization_format,
                    list(t.info.offered_qos_profiles),
                    t.info.type_description_hash,
                    t.info.message_count,
                )
                for t in self._topics.values()
            ],
            # chunk compression is inside the MCAP files; rosbag2's compression fields are
            # for whole-file/message compression and stay empty
            compression_format="",
            compression_mode="",
            relative_file_paths=[f.path for f in files],
            files=files,
            custom_data=self.custom_data,
            ros_distro=os.environ.get("ROS_DISTRO", "jazzy"),
        )

    def _write_metadata_yaml(self) -> None:
        if self.single_file:
            return
        try:
            write_metadata_yaml(self.output, self.metadata())
        except OSError as e:
            raise self._fail(f"cannot write {self.output / METADATA_FILENAME}: {e.strerror}") from e

    def close(self) -> None:
        """Finish the open file and write ``metadata.yaml``; raises BagWriteError if that failed."""
        err: BagWriteError | None = None
        try:
            self._finish_file()
        except BagWriteError as e:
            err = e
        try:
            self._write_metadata_yaml()
        except BagWriteError as e:
            err = err or e
        if self._file is None:
            self.stats.bytes_written = self._closed_bytes
        if err is not None:
            raise err


# ---------------------------------------------------------------------------- reading


@dataclass
class BagMessage:
    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class FileSummary:
    """What one MCAP file holds, from its summary section or, if that is missing, a full scan."""

    path: Path
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    compression: set[str] = field(default_factory=set)
    chunk_count: int = 0
    size: int = 0
    library: str = ""
    complete: bool = True
    metadata: BagMetadata | None = None


def _natural_key(p: Path) -> list:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p.name)]


class BagReader:
    """Reads a bag (``.mcap`` file or bag directory) written by rosbag2, rosbags or ``record``.

    Nothing here raises for damaged data: problems are collected in
    :attr:`problems` (one sentence each) and the readable part is returned.
    :class:`BagError` is raised only when there is nothing to read at all.
    """

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.problems: list[str] = []
        self.metadata: BagMetadata | None = None
        self._summaries: dict[Path, FileSummary] = {}
        if not self.path.exists():
            raise BagError(f"{self.path} does not exist")
        if self.path.is_dir():
            try:
                self.metadata = read_metadata_yaml(self.path)
            except MetadataError as e:
                self.problems.append(f"{e}; reading the .mcap files in it directly")
            if self.metadata is not None:
                names = self.metadata.relative_file_paths or [f.path for f in self.metadata.files]
                self.files = []
                for name in names:
                    p = self.path / name
                    if p.is_file():
                        self.files.append(p)
                    else:
                        self.problems.append(f"{p} is listed in {METADATA_FILENAME} but missing")
                if self.metadata.storage_identifier not in ("mcap", ""):
                    raise BagError(
                        f"{self.path} uses storage {self.metadata.storage_identifier!r}; only mcap is supported"
                    )
            else:
                self.files = sorted(self.path.glob("*.mcap"), key=_natural_key)
            if not self.files:
                raise BagError(f"{self.path} holds no readable .mcap file")
        else:
            self.files = [self.path]

    # -- summaries ---------------------------------------------------------------
    def summary(self, path: Path) -> FileSummary:
        """Per-file contents; from the MCAP summary section when it is intact."""
        if path not in self._summaries:
            s = self._summary_from_index(path)
            if s is None:
                s = self._summary_from_scan(path)
            self._summaries[path] = s
        return self._summaries[path]

    def _summary_from_index(self, path: Path) -> FileSummary | None:
        try:
            with open(path, "rb") as f:
                reader = make_reader(f)
                header = reader.get_header()
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    return None
                out = FileSummary(path=path, size=path.stat().st_size, library=header.library)
                for ch in summary.channels.values():
                    schema = summary.schemas.get(ch.schema_id)
                    out.topics[ch.topic] = _topic_from_channel(ch, schema)
                for cid, n in summary.statistics.channel_message_counts.items():
                    ch = summary.channels.get(cid)
                    if ch is not None:
                        out.topics[ch.topic].message_count += n
                st = summary.statistics
                out.message_count = st.message_count
                if st.message_count:
                    out.start_ns, out.end_ns = st.message_start_time, st.message_end_time
                out.compression = {ci.compression or "none" for ci in summary.chunk_indexes}
                out.chunk_count = len(summary.chunk_indexes)
                for mi in summary.metadata_indexes:
                    if mi.name == METADATA_RECORD_NAME:
                        out.metadata = _metadata_record(reader, METADATA_RECORD_NAME)
                        break
                return out
        except (McapError, OSError, ValueError, struct.error, KeyError, EOFError, MemoryError):
            return None

    def _summary_from_scan(self, path: Path) -> FileSummary:
        out = FileSummary(path=path, complete=False)
        try:
            out.size = path.stat().st_size
        except OSError:
            pass
        counts: dict[str, int] = {}
        for kind, rec in self._scan(path, out):
            if kind == "message":
                msg: BagMessage = rec
                counts[msg.topic] = counts.get(msg.topic, 0) + 1
                out.message_count += 1
                out.start_ns = msg.log_time_ns if out.start_ns is None else min(out.start_ns, msg.log_time_ns)
                out.end_ns = msg.log_time_ns if out.end_ns is None else max(out.end_ns, msg.log_time_ns)
        for name, n in counts.items():
            if name in out.topics:
                out.topics[name].message_count = n
        return out

    def _scan(self, path: Path, out: FileSummary) -> Iterator[tuple[str, object]]:
        """Every record of ``path`` in file order; stops cleanly at truncation or corruption.

        Yields ("message", BagMessage) per message (each chunk's messages in
        log-time order) and fills ``out.topics``/``compression``/``chunk_count``.
        """
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        out.complete = False
        try:
            f = open(path, "rb")
        except OSError as e:
            self._problem(f"cannot open {path}: {e.strerror}")
            return
        with f:
            reader = StreamReader(f, emit_chunks=True, record_size_limit=1 << 31)
            records = reader.records
            offset_msg = ""
            while True:
                try:
                    rec = next(records)
                except StopIteration:
                    out.complete = True
                    break
                except (McapError, struct.error, EOFError, ValueError, UnicodeDecodeError, MemoryError) as e:
                    pos = f.tell()
                    if pos <= 8 and out.chunk_count == 0 and not channels:
                        offset_msg = f"{path} is not an MCAP file ({e})"
                    else:
                        offset_msg = (f"{path} is truncated or corrupt near byte {pos} of {out.size} "
                                      f"({type(e).__name__})")
                    break
                if isinstance(rec, Chunk):
                    out.chunk_count += 1
                    out.compression.add(rec.compression or "none")
                    try:
                        inner = breakup_chunk(rec)
                    except Exception as e:  # noqa: BLE001 - any decompression/parse failure of one chunk
                        self._problem(f"{path}: chunk {out.chunk_count} is corrupt ({type(e).__name__}); skipped")
                        continue
                    msgs = []
                    for r in inner:
                        if isinstance(r, Message):
                            msgs.append(r)
                        else:
                            self._note_record(r, schemas, channels, out)
                    msgs.sort(key=lambda m: m.log_time)
                    for m in msgs:
                        bm = self._bag_message(m, channels, path)
                        if bm is not None:
                            yield "message", bm
                elif isinstance(rec, Message):
                    bm = self._bag_message(rec, channels, path)
                    if bm is not None:
                        yield "message", bm
                elif isinstance(rec, Metadata):
                    if rec.name == METADATA_RECORD_NAME and "serialized_metadata" in rec.metadata:
                        out.metadata = _parse_serialized(rec.metadata["serialized_metadata"])
                elif isinstance(rec, Footer):
                    out.complete = True
                    break
                else:
                    self._note_record(rec, schemas, channels, out)
            if not out.complete:
                self._problem(offset_msg + ("; the data before it was read" if out.chunk_count or channels else ""))

    @staticmethod
    def _note_record(rec, schemas, channels, out: FileSummary) -> None:
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
            if rec.topic not in out.topics:
                out.topics[rec.topic] = _topic_from_channel(rec, schemas.get(rec.schema_id))

    def _bag_message(self, m: Message, channels: dict[int, Channel], path: Path) -> BagMessage | None:
        ch = channels.get(m.channel_id)
        if ch is None:
            self._problem(f"{path}: messages on unknown channel {m.channel_id} skipped")
            return None
        return BagMessage(ch.topic, m.data, m.log_time, m.publish_time)

    def _problem(self, text: str) -> None:
        if text not in self.problems:
            self.problems.append(text)

    # -- public view ---------------------------------------------------------------
    def topics(self) -> dict[str, TopicInfo]:
        """All topics with type, QoS offers, type hash and message count (summed over files)."""
        out: dict[str, TopicInfo] = {}
        for p in self.files:
            for name, t in self.summary(p).topics.items():
                if name in out:
                    out[name].message_count += t.message_count
                else:
                    out[name] = TopicInfo(
                        t.name, t.type, t.serialization_format, list(t.offered_qos_profiles),
                        t.type_description_hash, t.message_count,
                    )
        if self.metadata is not None:
            # metadata.yaml may carry QoS where a foreign writer's channels have none
            for t in self.metadata.topics:
                if t.name in out and not out[t.name].offered_qos_profiles and t.offered_qos_profiles:
                    out[t.name].offered_qos_profiles = list(t.offered_qos_profiles)
        return out

    def time_range(self) -> tuple[int, int] | None:
        starts = [s.start_ns for s in map(self.summary, self.files) if s.start_ns is not None]
        ends = [s.end_ns for s in map(self.summary, self.files) if s.end_ns is not None]
        if not starts:
            return None
        return min(starts), max(ends)

    def messages(self, topics: set[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order (files merged), optionally filtered by topic and start time."""
        streams = [self._file_messages(p, topics, start_ns) for p in self.files]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _file_messages(self, path: Path, topics: set[str] | None, start_ns: int | None) -> Iterator[BagMessage]:
        dummy = FileSummary(path=path)
        try:
            dummy.size = path.stat().st_size
        except OSError:
            pass
        for _kind, m in self._scan(path, dummy):
            msg: BagMessage = m  # type: ignore[assignment]
            if topics is not None and msg.topic not in topics:
                continue
            if start_ns is not None and msg.log_time_ns < start_ns:
                continue
            yield msg


def _topic_from_channel(ch: Channel, schema: Schema | None) -> TopicInfo:
    type_name = schema.name if schema is not None else ""
    try:
        type_name = normalize_type_name(type_name) if type_name else ""
    except ValueError:
        pass
    return TopicInfo(
        name=ch.topic,
        type=type_name,
        serialization_format=ch.message_encoding,
        offered_qos_profiles=profiles_from_yaml(ch.metadata.get("offered_qos_profiles", "")),
        type_description_hash=ch.metadata.get("topic_type_hash", ""),
        message_count=0,
    )


def _parse_serialized(text: str) -> BagMetadata | None:
    import yaml

    try:
        return metadata_from_dict(yaml.safe_load(text))
    except (yaml.YAMLError, MetadataError):
        return None


def _metadata_record(reader, name: str) -> BagMetadata | None:
    try:
        for m in reader.iter_metadata():
            if m.name == name and "serialized_metadata" in m.metadata:
                return _parse_serialized(m.metadata["serialized_metadata"])
    except (McapError, struct.error, ValueError):
        return None
    return None


# ---------------------------------------------------------------------------- repair


def _copy_readable(src: Path, dst: Path, compression: str) -> tuple[int, bool]:
    """Copy every readable record of ``src`` into a complete, indexed MCAP ``dst``.

    Schemas and channels are copied as they were (ids renumbered), messages
    in file order. Returns (messages copied, whether ``src`` ended cleanly).
    """
    with open(src, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=1 << 31)
        records = reader.records
        out = _UnbufferedFile(dst)
        writer = Writer(out, compression=COMPRESSIONS[compression])  # type: ignore[arg-type]
        header_done = False
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        schemas: dict[int, Schema] = {}
        metadata: list[Metadata] = []
        n = 0
        clean = False

        def note(r) -> None:
            nonlocal n
            if isinstance(r, Schema) and r.id not in schema_ids:
                schemas[r.id] = r
                schema_ids[r.id] = writer.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel) and r.id not in channel_ids:
                channel_ids[r.id] = writer.register_channel(
                    r.topic, r.message_encoding, schema_ids.get(r.schema_id, 0), dict(r.metadata)
                )
            elif isinstance(r, Message) and r.channel_id in channel_ids:
                writer.add_message(channel_ids[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence)
                n += 1

        while True:
            try:
                rec = next(records)
            except StopIteration:
                clean = True
                break
            except (McapError, struct.error, EOFError, ValueError, UnicodeDecodeError, MemoryError):
                break
            if not header_done:
                profile = getattr(rec, "profile", "ros2") or "ros2"
                writer.start(profile=profile, library=LIBRARY)
                header_done = True
            if isinstance(rec, Chunk):
                try:
                    inner = breakup_chunk(rec)
                except Exception:  # noqa: BLE001 - a corrupt chunk is skipped, the rest copied
                    continue
                for r in inner:
                    note(r)
            elif isinstance(rec, Metadata):
                metadata.append(rec)
            elif isinstance(rec, Footer):
                clean = True
                break
            else:
                note(rec)
        if not header_done:
            writer.start(profile="ros2", library=LIBRARY)
        for m in metadata:
            writer.add_metadata(m.name, dict(m.metadata))
        writer.finish()
        out.close()
        return n, clean


def reindex(bag_dir: Path | str, compression: str = "zstd") -> list[str]:
    """Make a damaged bag directory (or one ``.mcap``) whole again, like ``ros2 bag reindex``.

    Each ``.mcap`` without an intact summary (a recorder killed by SIGKILL, a
    full disk) is rewritten as a complete, indexed file holding everything
    readable (the original is kept as ``<name>.mcap.damaged``), and
    ``metadata.yaml`` is written from the files' contents. Afterwards rosbag2,
    rosbags and Foxglove open the bag. Returns one line per action.
    """
    bag_dir = Path(bag_dir)
    single = bag_dir.is_file() and bag_dir.suffix == ".mcap"
    if not (bag_dir.is_dir() or single):
        raise BagError(f"{bag_dir} is neither a bag directory nor a .mcap file")
    files = [bag_dir] if single else sorted(bag_dir.glob("*.mcap"), key=_natural_key)
    if not files:
        raise BagError(f"{bag_dir} holds no .mcap file")
    log: list[str] = []
    for p in files:
        if BagReader(p)._summary_from_index(p) is not None:
            continue  # intact summary: nothing to repair
        fixed = p.with_name(p.name + ".recovered")
        try:
            n, _clean = _copy_readable(p, fixed, compression)
            p.rename(p.with_name(p.name + ".damaged"))
            fixed.rename(p)
        except OSError as e:
            raise BagError(f"cannot rewrite {p}: {e.strerror}") from e
        log.append(f"{p.name}: rewrote {n} readable messages into a complete file "
                   f"(original kept as {p.name}.damaged)")
    if single:
        return log
    reader = BagReader(bag_dir) if (bag_dir / METADATA_FILENAME).exists() else None
    if reader is None or reader.problems:
        topics: dict[str, TopicInfo] = {}
        infos = []
        for p in files:
            s = BagReader(p).summary(p)
            for name, t in s.topics.items():
                if name in topics:
                    topics[name].message_count += t.message_count
                else:
                    topics[name] = t
            start = s.start_ns or 0
            infos.append(FileInfo(p.name, start, (s.end_ns or start) - start, s.message_count))
        with_msgs = [f for f in infos if f.message_count]
        start = min((f.starting_time_ns for f in with_msgs), default=0)
        end = max((f.starting_time_ns + f.duration_ns for f in with_msgs), default=0)
        meta = BagMetadata(
            starting_time_ns=start,
            duration_ns=max(0, end - start),
            message_count=sum(f.message_count for f in infos),
            topics=list(topics.values()),
            relative_file_paths=[f.path for f in infos],
            files=infos,
            ros_distro=os.environ.get("ROS_DISTRO", "jazzy"),
        )
        try:
            write_metadata_yaml(bag_dir, meta)
        except OSError as e:
            raise BagError(f"cannot write {bag_dir / METADATA_FILENAME}: {e.strerror}") from e
        log.append(f"wrote {METADATA_FILENAME} ({meta.message_count} messages, {len(topics)} topics)")
    return log
