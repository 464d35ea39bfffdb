"""Bag I/O: the one module that writes, reads and repairs the project's rosbag2 MCAP bags.

Everything here is pure Python over ``rosbags`` (no rclpy), so the offline evaluation and the
bag tools share it. Bags are real rosbag2 directories: ``metadata.yaml`` version 9 plus one or
more ``<name>_<i>.mcap`` split files, CDR payloads, zstd-compressed MCAP chunks, the offered QoS
profiles of every topic in both the metadata and the MCAP channel metadata, as ``ros2 bag``
writes them.

Durability: MCAP stores its index at the end of a file and rosbags buffers one chunk in memory,
so a killed recorder leaves a file without footer and loses the pending chunk. ``BagWriter``
therefore closes and flushes the pending chunk every ``flush_interval`` seconds (bounding what a
SIGKILL loses), and :func:`reindex` rebuilds ``metadata.yaml`` from the ``.mcap`` files, copying
every complete record of a truncated file into a new indexed file (the original is kept as
``<file>.truncated``).
"""

from __future__ import annotations

import heapq
import re
import struct
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from io import BytesIO, StringIO
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, NamedTuple, Self

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

__all__ = [
    "BAG_VERSION",
    "BagError",
    "BagReader",
    "BagSummary",
    "BagWriter",
    "Message",
    "ReindexResult",
    "TopicSummary",
    "bag_files",
    "jazzy_typestore",
    "reindex",
]

BAG_VERSION = 9
"""rosbag2 metadata version written (Jazzy's)."""

_MAGIC = b"\x89MCAP0\r\n"
_SPLIT_RE = re.compile(r"_(\d+)\.mcap$")


class BagError(Exception):
    """A bag cannot be written, read or repaired; the message is one line meant for a user."""


class Message(NamedTuple):
    """One recorded message: topic, type name, receive time and the raw CDR payload."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes


class TopicSummary(NamedTuple):
    """What a bag holds for one topic."""

    name: str
    msgtype: str
    count: int
    serialization_format: str
    qos: list[Qos]


@dataclass(frozen=True)
class BagSummary:
    """Bag-level facts, the numbers ``aec-bag info`` prints."""

    path: Path
    files: list[Path]
    size_bytes: int
    storage: str
    compression: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicSummary]
    has_metadata: bool
    ros_distro: str | None = None

    @property
    def duration_ns(self) -> int:
        """Time between the first and last message (0 for an empty bag)."""
        return max(0, self.end_ns - self.start_ns)


def jazzy_typestore() -> Typestore:
    """A fresh ROS 2 Jazzy typestore (fresh, because readers register the bag's own types)."""
    return get_typestore(Stores.ROS2_JAZZY)


def bag_files(directory: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory in split order (``name_0``, ``name_1``, ...)."""

    def key(p: Path) -> tuple[int, str]:
        m = _SPLIT_RE.search(p.name)
        return (int(m.group(1)) if m else -1, p.name)

    return sorted((p for p in directory.glob("*.mcap") if p.is_file()), key=key)


def _dump_yaml(data: Any) -> str:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump(data, stream)
    return stream.getvalue()


def _open_storage(target: Path, mode: CompressionMode) -> McapWriter:
    """A rosbags MCAP storage writing to ``target``.

    rosbags names its file after the directory it is given; writing through a private temporary
    directory and renaming the open file lets one bag hold split files named like rosbag2's.
    """
    if target.exists():
        raise BagError(f"{target} exists already, not overwriting")
    tmp = target.parent / f".{target.name}.d"
    tmp.mkdir()
    try:
        storage = McapWriter(tmp, mode)
        storage.path.rename(target)
        storage.path = target
    finally:
        tmp.rmdir()
    return storage


@dataclass
class _FileStats:
    path: Path
    start: int = 2**63 - 1
    end: int = 0
    count: int = 0

    def add(self, timestamp: int) -> None:
        self.start = min(self.start, timestamp)
        self.end = max(self.end, timestamp)
        self.count += 1

    def as_metadata(self) -> dict[str, Any]:
        start = self.start if self.count else 0
        return {
            "path": self.path.name,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": max(0, self.end - start) if self.count else 0},
            "message_count": self.count,
        }


@dataclass
class _TopicStats:
    name: str
    msgtype: str
    serialization_format: str
    qos: list[Qos]
    digest: str
    count: int = 0


def _metadata(
    files: Sequence[_FileStats], topics: Iterable[_TopicStats], custom: dict[str, str]
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of metadata.yaml, version 9."""
    used = [f for f in files if f.count]
    start = min((f.start for f in used), default=0)
    end = max((f.end for f in used), default=0)
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "relative_file_paths": [f.path.name for f in files],
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msgtype,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": dump_qos_v9(t.qos),
                    "type_description_hash": t.digest,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        # Chunk compression lives inside the MCAP files; rosbag2 then records no bag-level mode.
        "compression_format": "",
        "compression_mode": "",
        "files": [f.as_metadata() for f in files],
        "custom_data": custom or None,
        "ros_distro": "jazzy",
    }


def _write_metadata(path: Path, info: dict[str, Any]) -> None:
    meta = path / "metadata.yaml"
    tmp = meta.with_suffix(".yaml.tmp")
    tmp.write_text(_dump_yaml({"rosbag2_bagfile_information": info}), "utf8")
    tmp.replace(meta)


def _qos_text(qos: Sequence[Qos]) -> str:
    return _dump_yaml(dump_qos_v9(list(qos))).strip() if qos else ""


class _OpenClose:
    """``with obj:`` = ``obj.open()`` ... ``obj.close()``, for the writer and the reader."""

    def open(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class BagWriter(_OpenClose, Writer):
    """rosbag2 MCAP bag writer: version 9, zstd chunks, QoS metadata, split by size or duration.

    Parameters
    ----------
    path : directory to create (must not exist).
    max_bag_size : start a new split file once the current one reaches this many bytes (0: never).
    max_bag_duration : start a new split file once it spans this many nanoseconds (0: never).
    flush_interval : seconds between forced chunk flushes; bounds what a SIGKILL loses (0: only
        when a 1 MiB chunk fills).
    typestore : where message definitions and type hashes come from (default: Jazzy).

    Use as a context manager; ``add_topic`` then ``write``.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        max_bag_size: int = 0,
        max_bag_duration: int = 0,
        flush_interval: float = 1.0,
        typestore: Typestore | None = None,
    ) -> None:
        if max_bag_size < 0 or max_bag_duration < 0 or flush_interval < 0:
            raise BagError(
                "expected max_bag_size, max_bag_duration and flush_interval >= 0, got "
                f"{max_bag_size}, {max_bag_duration}, {flush_interval}"
            )
        try:
            super().__init__(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        except Exception as err:  # rosbags' WriterError: target exists
            raise BagError(str(err)) from err
        self.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.max_bag_size = max_bag_size
        self.max_bag_duration = max_bag_duration
        self.flush_interval = flush_interval
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        self.files: list[_FileStats] = []
        self._topics: dict[int, _TopicStats] = {}
        self._by_topic: dict[str, Connection] = {}
        self._last_flush = time.monotonic()

    @property
    def bytes_written(self) -> int:
        """Bytes of the current split file, including the pending chunk (uncompressed)."""
        if self.storage is None:
            return 0
        storage: McapWriter = self.storage  # type: ignore[assignment]
        return storage.bio.tell() + storage.chunk.bio.tell()

    def open(self) -> None:
        """Create the bag directory and its first split file ``<name>_0.mcap``."""
        try:
            self.path.mkdir(mode=0o755, parents=True)
        except FileExistsError:
            raise BagError(f"{self.path} exists already, not overwriting") from None
        self._open_file()

    def _open_file(self) -> None:
        target = self.path / f"{self.path.name}_{len(self.files)}.mcap"
        storage = _open_storage(target, self.compression_mode)
        self.storage = storage  # type: ignore[assignment]
        self.files.append(_FileStats(target))
        for msgtype in sorted(self.added_types, key=self._first_index):
            storage.add_msgtype(next(c for c in self.connections if c.msgtype == msgtype))
        for conn in self.connections:
            storage.add_connection(conn, _qos_text(self._topics[conn.id].qos))

    def _first_index(self, msgtype: str) -> int:
        return next(i for i, c in enumerate(self.connections) if c.msgtype == msgtype)

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        qos: Sequence[Qos] = (),
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> Connection:
        """Register a topic; its definition comes from the typestore unless given."""
        if topic in self._by_topic:
            raise BagError(f"topic {topic} was added already")
        if msgdef is None or rihs01 is None:
            try:
                msgdef, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
                rihs01 = self.typestore.hash_rihs01(msgtype)
            except Exception as err:  # rosbags raises KeyError-like TypesysError
                raise BagError(f"unknown message type {msgtype!r}: {err}") from err
        conn = self.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=list(qos)
        )
        self._topics[conn.id] = _TopicStats(topic, msgtype, "cdr", list(qos), rihs01)
        self._by_topic[topic] = conn
        return conn

    def connection(self, topic: str) -> Connection | None:
        """The connection of a registered topic, or None."""
        return self._by_topic.get(topic)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Write one CDR message, starting a new split file first if a limit is reached."""
        if self.storage is None:
            raise BagError("bag is not open")
        current = self.files[-1]
        if current.count and (
            (self.max_bag_size and self.bytes_written >= self.max_bag_size)
            or (self.max_bag_duration and timestamp - current.start >= self.max_bag_duration)
        ):
            self._close_file()
            self._open_file()
        super().write(connection, timestamp, data)
        self.files[-1].add(timestamp)
        self._topics[connection.id].count += 1
        if self.flush_interval and time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        """Write the pending chunk and flush the file, so a crash loses nothing written so far."""
        storage: McapWriter | None = self.storage  # type: ignore[assignment]
        if storage is None:
            return
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        self._last_flush = time.monotonic()

    def _close_file(self) -> None:
        storage = self.storage
        assert storage is not None
        info = _metadata(self.files, self._topics.values(), self.custom_data)
        storage.close(BAG_VERSION, _dump_yaml(info).strip())
        self.storage = None

    def close(self) -> None:
        """Finish the last split file and write metadata.yaml."""
        if self.storage is None:
            return
        self._close_file()
        _write_metadata(self.path, _metadata(self.files, self._topics.values(), self.custom_data))


def _parse_qos_text(text: str) -> list[Qos]:
    try:
        return parse_qos(text)
    except Exception:  # a foreign writer's odd QoS must not make the data unreadable
        return []


class BagReader(_OpenClose):
    """Reads a bag directory (with or without metadata.yaml) or a bare ``.mcap`` file.

    ``messages`` yields :class:`Message` in receive-time order across split files;
    ``decoded`` also deserialises them with the Jazzy typestore (plus any type the bag defines).
    """

    def __init__(self, path: Path | str, *, typestore: Typestore | None = None) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file or directory")
        if self.path.is_dir():
            self.has_metadata = (self.path / "metadata.yaml").exists()
            if self.has_metadata:
                self._sources = [self.path]
            else:
                self._sources = bag_files(self.path)
                if not self._sources:
                    raise BagError(
                        f"{self.path}: not a bag: expected metadata.yaml or .mcap files in it"
                    )
        elif self.path.suffix == ".mcap":
            self.has_metadata = False
            self._sources = [self.path]
        else:
            raise BagError(f"{self.path}: not a bag: expected a bag directory or a .mcap file")
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        self._readers: list[Reader] = []
        self._registered: set[str] = set()

    def _hint(self) -> str:
        return f"if the recording was cut off, run `aec-bag reindex {self.path}`"

    def open(self) -> None:
        """Open every storage file; errors become one-line :class:`BagError`."""
        for source in self._sources:
            reader = Reader(source)
            try:
                reader.open()
            except Exception as err:
                self.close()
                raise BagError(f"{source}: cannot read bag ({err}); {self._hint()}") from err
            self._readers.append(reader)

    def close(self) -> None:
        """Close all storage files."""
        for reader in self._readers:
            reader.close()
        self._readers.clear()

    def _check_open(self) -> None:
        if not self._readers:
            raise BagError(f"{self.path}: bag is not open")

    @property
    def files(self) -> list[Path]:
        """The storage files, in split order."""
        if self.has_metadata:
            meta = YAML(typ="safe").load((self.path / "metadata.yaml").read_text())
            names = meta["rosbag2_bagfile_information"]["relative_file_paths"]
            return [self.path / Path(name).name for name in names]
        return list(self._sources)

    @property
    def topics(self) -> list[TopicSummary]:
        """Per-topic type, count and offered QoS, merged over split files."""
        self._check_open()
        merged: dict[tuple[str, str], TopicSummary] = {}
        for reader in self._readers:
            for conn in reader.connections:
                ext = conn.ext
                assert isinstance(ext, ConnectionExtRosbag2)
                key = (conn.topic, conn.msgtype)
                old = merged.get(key)
                merged[key] = TopicSummary(
                    conn.topic,
                    conn.msgtype,
                    conn.msgcount + (old.count if old else 0),
                    ext.serialization_format,
                    (old.qos if old and old.qos else list(ext.offered_qos_profiles)),
                )
        return list(merged.values())

    def summary(self) -> BagSummary:
        """Bag-level facts: size, time range, counts, storage and chunk compression."""
        self._check_open()
        starts = [r.start_time for r in self._readers if r.message_count]
        ends = [r.end_time - 1 for r in self._readers if r.message_count]
        files = self.files
        first = self._readers[0]
        return BagSummary(
            path=self.path,
            files=files,
            size_bytes=sum(f.stat().st_size for f in files),
            storage="mcap",
            compression=_chunk_compression(files) or (first.compression_format or "none"),
            start_ns=min(starts, default=0),
            end_ns=max(ends, default=0),
            message_count=sum(r.message_count for r in self._readers),
            topics=self.topics,
            has_metadata=self.has_metadata,
            ros_distro=first.ros_distro if self.has_metadata else None,
        )

    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        start: int | None = None,
        stop: int | None = None,
    ) -> Iterator[Message]:
        """Messages in timestamp order, optionally only some topics and ``start <= t < stop``."""
        self._check_open()
        wanted = None if topics is None else set(topics)
        streams = []
        for reader in self._readers:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if conns:
                streams.append(reader.messages(connections=conns, start=start, stop=stop))
        try:
            for conn, stamp, raw in heapq.merge(*streams, key=lambda m: m[1]):
                yield Message(conn.topic, conn.msgtype, stamp, bytes(raw))
        except BagError:
            raise
        except Exception as err:
            raise BagError(f"{self.path}: corrupt message data ({err}); {self._hint()}") from err

    def deserialize(self, message: Message) -> Any:
        """Decode one message's CDR payload into a rosbags message object."""
        self._ensure_type(message.msgtype)
        try:
            return self.typestore.deserialize_cdr(message.data, message.msgtype)
        except Exception as err:
            raise BagError(
                f"cannot decode a {message.msgtype} message on {message.topic}: {err}"
            ) from err

    def decoded(
        self,
        topics: Iterable[str] | None = None,
        *,
        start: int | None = None,
        stop: int | None = None,
    ) -> Iterator[tuple[Message, Any]]:
        """Like :meth:`messages`, paired with the decoded message."""
        for message in self.messages(topics, start=start, stop=stop):
            yield message, self.deserialize(message)

    def _ensure_type(self, msgtype: str) -> None:
        if msgtype in self._registered or msgtype in self.typestore.fielddefs:
            return
        for reader in self._readers:
            for conn in reader.connections:
                if conn.msgtype == msgtype and conn.msgdef.format == MessageDefinitionFormat.MSG:
                    self.typestore.register(get_types_from_msg(conn.msgdef.data, msgtype))
                    self._registered.add(msgtype)
                    return
        raise BagError(f"unknown message type {msgtype!r}: not in Jazzy and not defined in the bag")


def _chunk_compression(files: Sequence[Path]) -> str:
    """Chunk compression named in the MCAP summaries (``zstd``), '' if unknown or none."""
    from mcap.reader import make_reader  # the independent MCAP reader, also a format check

    kinds: set[str] = set()
    for path in files:
        try:
            with path.open("rb") as f:
                summary = make_reader(f).get_summary()
        except Exception:
            continue
        if summary is not None:
            kinds.update(c.compression for c in summary.chunk_indexes if c.compression)
    return ",".join(sorted(kinds))


# --- recovery -------------------------------------------------------------------------------


class _Salvage(NamedTuple):
    schemas: dict[int, tuple[str, str, str]]  # id -> (name, encoding, data)
    channels: dict[int, tuple[int, str, str, dict[str, str]]]  # id -> (schema, topic, enc, meta)


def _read(bio: BinaryIO, n: int) -> bytes:
    data = bio.read(n)
    if len(data) != n:
        raise EOFError
    return data


def _string(rec: BytesIO) -> str:
    (n,) = struct.unpack("<I", _read(rec, 4))
    return _read(rec, n).decode()


def _records(bio: BinaryIO, end: int | None = None) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of complete records; stops quietly at a truncated one."""
    while end is None or bio.tell() < end:
        head = bio.read(9)
        if len(head) < 9:
            return
        op, size = struct.unpack("<BQ", head)
        body = bio.read(size)
        if len(body) != size:
            return
        yield op, body


def _salvage_messages(path: Path, found: _Salvage) -> Iterator[tuple[int, int, bytes]]:
    """(channel id, log time, data) of every complete message of a possibly truncated MCAP.

    Streams the file record by record. Schemas and channels seen on the way are stored into
    ``found``; a record or chunk that does not parse or decompress (cut off or damaged) ends the
    scan, as everything after it is suspect.
    """
    from backports import zstd

    def parse(op: int, body: bytes) -> Iterator[tuple[int, int, bytes]]:
        rec = BytesIO(body)
        if op == 0x03:
            (sid,) = struct.unpack("<H", _read(rec, 2))
            found.schemas[sid] = (_string(rec), _string(rec), _string(rec))
        elif op == 0x04:
            cid, sid = struct.unpack("<HH", _read(rec, 4))
            topic, encoding = _string(rec), _string(rec)
            meta_rec = BytesIO(_read(rec, struct.unpack("<I", _read(rec, 4))[0]))
            meta: dict[str, str] = {}
            while meta_rec.tell() < len(meta_rec.getbuffer()):
                key = _string(meta_rec)
                meta[key] = _string(meta_rec)
            found.channels[cid] = (sid, topic, encoding, meta)
        elif op == 0x05:
            cid, _seq, log_time, _pub = struct.unpack("<HIQQ", _read(rec, 22))
            yield cid, log_time, rec.read()
        elif op == 0x06:
            _s, _e, size, _crc = struct.unpack("<QQQI", _read(rec, 28))
            compression = _string(rec)
            (csize,) = struct.unpack("<Q", _read(rec, 8))
            data = _read(rec, csize)
            if compression not in ("", "zstd"):
                raise EOFError
            raw = zstd.decompress(data) if compression == "zstd" else data
            if len(raw) != size:
                raise EOFError
            for inner_op, inner_body in _records(BytesIO(raw)):
                yield from parse(inner_op, inner_body)

    with path.open("rb") as bio:
        bio.seek(len(_MAGIC))
        try:
            for op, body in _records(bio):
                yield from parse(op, body)
        except (EOFError, UnicodeDecodeError, struct.error, zstd.ZstdError):
            return


def _recover_file(path: Path, typestore: Typestore) -> tuple[Path, int]:
    """Copy the complete records of a truncated MCAP into a new indexed file at ``path``.

    The original is renamed to ``<name>.truncated``. Returns (that name, messages kept).
    """
    with path.open("rb") as f:
        if f.read(8) != _MAGIC:
            raise BagError(f"{path}: not an MCAP file (bad magic), cannot recover it")
    kept = path.with_name(path.name + ".truncated")
    if kept.exists():
        raise BagError(f"{kept} exists already; move it away before reindexing again")
    path.rename(kept)
    found = _Salvage({}, {})
    storage = _open_storage(path, CompressionMode.STORAGE)
    conns: dict[int, Connection] = {}
    types_added: set[str] = set()
    count = 0
    try:
        for cid, log_time, data in _salvage_messages(kept, found):
            if cid not in conns:
                if cid not in found.channels:
                    continue  # channel record lost: its messages cannot be typed
                sid, topic, encoding, meta = found.channels[cid]
                name, sencoding, sdata = found.schemas.get(sid, ("", "", ""))
                fmt = (
                    MessageDefinitionFormat.MSG
                    if sencoding == "ros2msg"
                    else MessageDefinitionFormat.IDL
                )
                qos = meta.get("offered_qos_profiles", "")
                digest = ""
                if name in typestore.fielddefs:
                    digest = typestore.hash_rihs01(name)
                conn = Connection(
                    len(conns) + 1,
                    topic,
                    name,
                    MessageDefinition(fmt, sdata),
                    digest,
                    0,
                    ConnectionExtRosbag2(encoding, _parse_qos_text(qos)),
                    None,
                )
                if name not in types_added:
                    storage.add_msgtype(conn)
                    types_added.add(name)
                storage.add_connection(conn, qos)
                conns[cid] = conn
            storage.write(conns[cid], log_time, data)
            count += 1
    finally:
        storage.close(BAG_VERSION, "")
    return kept, count


class ReindexResult(NamedTuple):
    """What :func:`reindex` did: storage files indexed, truncated files rewritten, counts."""

    path: Path
    files: list[Path]
    recovered: list[tuple[Path, int]]
    message_count: int


def reindex(path: Path | str) -> ReindexResult:
    """Rebuild ``metadata.yaml`` of a bag directory from its ``.mcap`` files.

    A file that does not open (no footer after a crash) is rewritten from its complete records
    first; its original is kept as ``<file>.truncated``. Existing metadata is replaced. Given a
    bare ``.mcap`` file, only that file is recovered (if needed); no metadata is written.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    typestore = jazzy_typestore()
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path}: not a bag: expected a bag directory or a .mcap file")
        return _reindex_file(path, typestore)
    files = bag_files(path)
    if not files:
        raise BagError(f"{path}: not a bag: no .mcap files in it")
    recovered: list[tuple[Path, int]] = []
    stats: list[_FileStats] = []
    topics: dict[tuple[str, str], _TopicStats] = {}
    for file in files:
        reader = Reader(file)
        try:
            reader.open()
        except Exception:
            kept, _count = _recover_file(file, typestore)
            recovered.append((kept, _count))
            reader = Reader(file)
            try:
                reader.open()
            except Exception as err:
                raise BagError(f"{file}: recovered file does not open: {err}") from err
        try:
            fstats = _FileStats(file)
            for conn in reader.connections:
                ext = conn.ext
                assert isinstance(ext, ConnectionExtRosbag2)
                key = (conn.topic, conn.msgtype)
                if key not in topics:
                    digest = conn.digest
                    if not digest and conn.msgtype in typestore.fielddefs:
                        digest = typestore.hash_rihs01(conn.msgtype)
                    topics[key] = _TopicStats(
                        conn.topic,
                        conn.msgtype,
                        ext.serialization_format,
                        list(ext.offered_qos_profiles),
                        digest,
                    )
                topics[key].count += conn.msgcount
            if reader.message_count:
                fstats.start, fstats.end = reader.start_time, reader.end_time - 1
                fstats.count = reader.message_count
            stats.append(fstats)
        finally:
            reader.close()
    _write_metadata(path, _metadata(stats, topics.values(), {}))
    return ReindexResult(path, files, recovered, sum(s.count for s in stats))


def _reindex_file(path: Path, typestore: Typestore) -> ReindexResult:
    reader = Reader(path)
    try:
        reader.open()
        recovered: list[tuple[Path, int]] = []
    except Exception:
        recovered = [_recover_file(path, typestore)]
        reader = Reader(path)
        reader.open()
    count = reader.message_count
    reader.close()
    return ReindexResult(path, [path], recovered, count)
