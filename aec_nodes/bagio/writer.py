"""The bag writer (:class:`BagWriter`) and what it writes besides the messages: split files
under rosbag2's names (``<name>_<i>.mcap``) and metadata.yaml."""

from __future__ import annotations

import errno
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.typesys.store import Typestore

from aec_nodes.bagio.common import (
    BAG_VERSION,
    BagError,
    BagStorageError,
    _dump_yaml,
    _OpenClose,
    _qos_text,
    jazzy_typestore,
    qos_to_yaml,
)
from aec_nodes.bagio.storage import McapFile

__all__ = ["RESERVE_BYTES", "BagWriter"]

RESERVE_BYTES = 256 * 1024
"""Space the writer holds in ``<bag>/.reserve`` while it records and gives back when a write
fails for want of space, so that the footer and metadata.yaml still fit (about 50 bytes and a
few KiB per topic)."""
_RESERVE_NAME = ".reserve"  # in the bag directory; a writer killed outright leaves it (reindex)


def _reserve_space(f: BinaryIO) -> None:
    """Allocate :data:`RESERVE_BYTES` to the open file ``f``: ``posix_fallocate``, or where the
    filesystem has none (EOPNOTSUPP, EINVAL: some network and FUSE filesystems), zeros written
    and synced, which take real blocks just the same."""
    try:
        os.posix_fallocate(f.fileno(), 0, RESERVE_BYTES)
    except OSError as err:
        if err.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
            raise
        f.write(bytes(RESERVE_BYTES))
        f.flush()
        os.fsync(f.fileno())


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
                    "offered_qos_profiles": qos_to_yaml(t.qos),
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


def _serialized_metadata(info: dict[str, Any]) -> str:
    """metadata.yaml's text, which rosbag2 also stores in each file's ``rosbag2`` record."""
    return _dump_yaml({"rosbag2_bagfile_information": info})


def _write_metadata(path: Path, info: dict[str, Any]) -> None:
    meta = path / "metadata.yaml"
    tmp = meta.with_suffix(".yaml.tmp")
    tmp.write_text(_serialized_metadata(info), "utf8")
    tmp.replace(meta)


def _channel_metadata(qos: Sequence[Qos], digest: str) -> dict[str, str]:
    """What rosbag2's MCAP plugin stores per channel besides topic and encoding."""
    meta = {"offered_qos_profiles": _qos_text(qos)}
    if digest:
        meta["topic_type_hash"] = digest
    return meta


class BagWriter(_OpenClose):
    """rosbag2 MCAP bag writer: version 9, zstd chunks, QoS metadata, split by size or duration.

    Parameters
    ----------
    path : directory to create (must not exist).
    max_bag_size : start a new split file once the current one reaches this many bytes (0: never).
    max_bag_duration : start a new split file once it spans this many nanoseconds (0: never).
    flush_interval : seconds between forced chunk flushes; bounds what a SIGKILL loses (0: only
        when a 1 MiB chunk fills).
    typestore : where message definitions and type hashes come from (default: Jazzy).
    unique : if ``path`` is taken when :meth:`open` creates it, create ``<path>_2``, ``<path>_3``,
        ... instead (a default, timestamped name: two recorders started in the same second);
        :attr:`path` is then the directory made. Otherwise a taken ``path`` is an error.

    Use as a context manager; ``add_topic`` then ``write``. ``storage`` is the open split file
    (None once closed).

    A write, flush or close that the filesystem refuses (a full disk: ``OSError``) stops the
    bag instead of leaving it half-written: the reserve file is removed, the open split file is
    cut back to its last complete chunk and given a footer, metadata.yaml is rebuilt from the
    files (:func:`~aec_nodes.bagio.recovery.reindex`), and :class:`BagStorageError` says so.
    Everything flushed before the failure stays readable; what was pending is lost.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        max_bag_size: int = 0,
        max_bag_duration: int = 0,
        flush_interval: float = 1.0,
        typestore: Typestore | None = None,
        unique: bool = False,
    ) -> None:
        if max_bag_size < 0 or max_bag_duration < 0 or flush_interval < 0:
            raise BagError(
                "expected max_bag_size, max_bag_duration and flush_interval >= 0, got "
                f"{max_bag_size}, {max_bag_duration}, {flush_interval}"
            )
        self.path = Path(path)
        self.unique = unique
        if self.path.exists() and not unique:
            raise BagError(f"{self.path} exists already, not overwriting")
        self.max_bag_size = max_bag_size
        self.max_bag_duration = max_bag_duration
        self.flush_interval = flush_interval
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        self.storage: McapFile | None = None
        self.files: list[_FileStats] = []
        self.connections: list[Connection] = []
        self.custom_data: dict[str, str] = {}
        self._topics: dict[int, _TopicStats] = {}
        self._by_topic: dict[str, Connection] = {}
        self._channels: dict[int, int] = {}  # connection id -> channel id in the open file
        self._last_flush = time.monotonic()
        self.failed: BagStorageError | None = None  # why writing stopped, if it did

    @property
    def bytes_written(self) -> int:
        """Bytes of the current split file, including the pending chunk (uncompressed)."""
        return 0 if self.storage is None else self.storage.bytes_written

    def open(self) -> None:
        """Create the bag directory and its first split file ``<name>_0.mcap``.

        The directory is claimed by ``mkdir`` itself (no test first), so of two writers of one
        name only one gets it; with ``unique`` the other takes the next free suffix.
        """
        base, n = self.path, 1
        while True:
            try:
                self.path.mkdir(mode=0o755, parents=True)
                break
            except FileExistsError:
                if not self.unique:
                    raise BagError(f"{self.path} exists already, not overwriting") from None
                n += 1
                self.path = base.with_name(f"{base.name}_{n}")
        try:
            with open(self._reserve, "xb") as f:
                _reserve_space(f)
            self._open_file()
        except OSError as err:
            self._reserve.unlink(missing_ok=True)
            msg = f"{self.path}: cannot start the bag: {err.strerror}"
            raise BagStorageError.of(msg, err.errno) from None

    @property
    def _reserve(self) -> Path:
        return self.path / _RESERVE_NAME

    def _stop(self, err: OSError) -> BagStorageError:
        """A write failed: finish the bag up to its last complete chunk; the error to raise."""
        from aec_nodes.bagio.recovery import reindex  # recovery builds on this module

        self._reserve.unlink(missing_ok=True)
        written = sum(t.count for t in self._topics.values())
        storage, self.storage = self.storage, None
        try:
            if storage is not None:
                storage.cut()
            kept = reindex(self.path).message_count
            note = (f"the bag holds its first {kept} of the {written} messages written "
                    "(up to the last flush)")  # fmt: skip
        except (BagError, OSError) as again:
            note = f"the bag could not be finished ({again}); try aec-bag reindex {self.path}"
        self.failed = BagStorageError.of(
            f"{self.path}: {err.strerror or err}: recording stopped; {note}", err.errno)
        return self.failed

    def _open_file(self) -> None:
        target = self.path / f"{self.path.name}_{len(self.files)}.mcap"
        self.storage = McapFile(target)
        self.files.append(_FileStats(target))
        self._channels.clear()
        for conn in self.connections:
            self._register(conn)

    def _register(self, conn: Connection) -> None:
        """Schema and channel of ``conn`` in the open file (every split file has them all)."""
        assert self.storage is not None
        stats = self._topics[conn.id]
        schema = self.storage.add_schema(conn.msgtype, "ros2msg", conn.msgdef.data)
        self._channels[conn.id] = self.storage.add_channel(
            conn.topic,
            schema,
            stats.serialization_format,
            _channel_metadata(stats.qos, stats.digest),
        )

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
        conn = Connection(
            id=len(self.connections) + 1,
            topic=topic,
            msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, msgdef),
            digest=rihs01,
            msgcount=0,
            ext=ConnectionExtRosbag2("cdr", list(qos)),
            owner=self,
        )
        self.connections.append(conn)
        self._topics[conn.id] = _TopicStats(topic, msgtype, "cdr", list(qos), rihs01)
        self._by_topic[topic] = conn
        if self.storage is not None:
            self._register(conn)
        return conn

    def connection(self, topic: str) -> Connection | None:
        """The connection of a registered topic, or None."""
        return self._by_topic.get(topic)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Write one CDR message, starting a new split file first if a limit is reached."""
        if self.storage is None:
            raise BagError("bag is not open")
        if connection.owner is not self or connection.id not in self._channels:
            raise BagError(f"topic {connection.topic} was not added to this bag")
        current = self.files[-1]
        try:
            if current.count and (
                (self.max_bag_size and self.bytes_written >= self.max_bag_size)
                or (self.max_bag_duration and timestamp - current.start >= self.max_bag_duration)
            ):
                self._close_file()
                self._open_file()
            assert self.storage is not None
            self.storage.write(self._channels[connection.id], timestamp, data)
        except OSError as err:
            raise self._stop(err) from None
        self.files[-1].add(timestamp)
        self._topics[connection.id].count += 1
        if self.flush_interval and time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        """Write the pending chunk to the file, so a crash loses nothing written so far."""
        if self.storage is None:
            return
        try:
            self.storage.flush()
        except OSError as err:
            raise self._stop(err) from None
        self._last_flush = time.monotonic()

    def _close_file(self) -> None:
        assert self.storage is not None
        info = _metadata(self.files, self._topics.values(), self.custom_data)
        self.storage.close(_serialized_metadata(info))
        self.storage = None

    def close(self) -> None:
        """Finish the last split file and write metadata.yaml (a no-op once writing stopped)."""
        if self.storage is None:
            return
        try:
            self._close_file()
            _write_metadata(self.path, _metadata(self.files, self._topics.values(),
                                                 self.custom_data))  # fmt: skip
        except OSError as err:
            raise self._stop(err) from None
        self._reserve.unlink(missing_ok=True)
