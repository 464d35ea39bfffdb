"""Recovery of a killed recording (:func:`reindex`): metadata.yaml rebuilt from the ``.mcap``
files, every complete record of a truncated file copied into a new indexed file (the original
is kept as ``<file>.truncated``)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2 import Reader
from rosbags.typesys.store import Typestore

from aec_nodes.bagio.common import BagError, bag_files, jazzy_typestore
from aec_nodes.bagio.storage import McapFile
from aec_nodes.bagio.writer import (
    _RESERVE_NAME,
    _FileStats,
    _metadata,
    _TopicStats,
    _write_metadata,
)

__all__ = ["ReindexResult", "reindex"]


class _Salvage(NamedTuple):
    schemas: dict[int, Schema]
    channels: dict[int, Channel]


def _check_mcap(path: Path) -> None:
    """Refuse (before anything is moved) a file that does not start as an MCAP file does."""
    try:
        with path.open("rb") as f:
            first = next(iter(StreamReader(f, record_size_limit=path.stat().st_size).records))
    except Exception as err:  # mcap's InvalidMagic or EndOfFile, or an empty file
        raise BagError(f"{path}: not an MCAP file (bad magic), cannot recover it") from err
    if not isinstance(first, Header):
        raise BagError(f"{path}: not an MCAP file (no header record), cannot recover it")


def _salvage_messages(path: Path, found: _Salvage) -> Iterator[Message]:
    """Every complete message of a possibly truncated MCAP, in file order.

    mcap's StreamReader reads the file record by record and yields the records of a chunk once
    the whole chunk is read, decompressed and its CRC checked. Schemas and channels seen on the
    way are stored into ``found``; a record or chunk that does not parse (cut off or damaged)
    ends the scan, as everything after it is suspect.
    """
    with path.open("rb") as f:
        reader = StreamReader(f, validate_crcs=True, record_size_limit=path.stat().st_size)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    found.schemas[record.id] = record
                elif isinstance(record, Channel):
                    found.channels[record.id] = record
                elif isinstance(record, Message):
                    yield record
        # mcap's own errors, and what the decompressors and struct raise on damaged bytes
        except Exception:  # noqa: BLE001
            return


def _recover_file(path: Path, typestore: Typestore) -> tuple[Path, int]:
    """Copy the complete records of a truncated MCAP into a new indexed file at ``path``.

    The original is renamed to ``<name>.truncated``. Returns (that name, messages kept).
    """
    _check_mcap(path)
    kept = path.with_name(path.name + ".truncated")
    if kept.exists():
        raise BagError(f"{kept} exists already; move it away before reindexing again")
    path.rename(kept)
    found = _Salvage({}, {})
    storage = McapFile(path)
    channels: dict[int, int] = {}  # channel id in the truncated file -> in the new one
    count = 0
    try:
        for message in _salvage_messages(kept, found):
            if message.channel_id not in channels:
                channel = found.channels.get(message.channel_id)
                if channel is None:
                    continue  # channel record lost: its messages cannot be typed
                schema = found.schemas.get(channel.schema_id)
                name = schema.name if schema else ""
                metadata = dict(channel.metadata)
                if not metadata.get("topic_type_hash") and name in typestore.fielddefs:
                    metadata["topic_type_hash"] = typestore.hash_rihs01(name)
                schema_id = 0
                if schema is not None:
                    schema_id = storage.add_schema(name, schema.encoding, schema.data.decode())
                channels[message.channel_id] = storage.add_channel(
                    channel.topic, schema_id, channel.message_encoding, metadata
                )
            storage.write(channels[message.channel_id], message.log_time, message.data)
            count += 1
    finally:
        storage.close()
    return kept, count


class ReindexResult(NamedTuple):
    """What :func:`reindex` did: storage files indexed, truncated files rewritten, counts."""

    path: Path
    files: list[Path]
    recovered: list[tuple[Path, int]]
    message_count: int


def _open_or_recover(file: Path, typestore: Typestore, recovered: list[tuple[Path, int]]) -> Reader:
    """rosbags' Reader on ``file``, recovering the file first if it does not open."""
    reader = Reader(file)
    try:
        reader.open()
        return reader
    except Exception:  # noqa: BLE001 (ReaderError, and whatever a cut-off file makes rosbags raise)
        recovered.append(_recover_file(file, typestore))
    reader = Reader(file)
    try:
        reader.open()
    except Exception as err:
        raise BagError(f"{file}: recovered file does not open: {err}") from err
    return reader


def reindex(path: Path | str) -> ReindexResult:
    """Rebuild ``metadata.yaml`` of a bag directory from its ``.mcap`` files.

    A file that does not open (no footer after a crash) is rewritten from its complete records
    first; its original is kept as ``<file>.truncated``. Existing metadata is replaced, and the
    ``.reserve`` file a killed writer left is removed (so reindex only a bag no writer has
    open). Given a bare ``.mcap`` file, only that file is
    recovered (if needed); no metadata is written.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    typestore = jazzy_typestore()
    recovered: list[tuple[Path, int]] = []
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path}: not a bag: expected a bag directory or a .mcap file")
        reader = _open_or_recover(path, typestore, recovered)
        count = reader.message_count
        reader.close()
        return ReindexResult(path, [path], recovered, count)
    files = bag_files(path)
    if not files:
        raise BagError(f"{path}: not a bag: no .mcap files in it")
    stats: list[_FileStats] = []
    topics: dict[tuple[str, str], _TopicStats] = {}
    for file in files:
        reader = _open_or_recover(file, typestore, recovered)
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
    (path / _RESERVE_NAME).unlink(missing_ok=True)
    return ReindexResult(path, files, recovered, sum(s.count for s in stats))
