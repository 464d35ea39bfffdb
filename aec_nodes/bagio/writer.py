"""The bag writer (:class:`BagWriter`) and what it writes besides the messages: the MCAP storage
under rosbag2's file names and metadata.yaml."""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys.store import Typestore

from aec_nodes.bagio.common import (
    BAG_VERSION,
    BagError,
    _dump_yaml,
    _OpenClose,
    jazzy_typestore,
)

__all__ = ["BagWriter"]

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
