"""Recovery of a killed recording (:func:`reindex`): metadata.yaml rebuilt from the ``.mcap``
files, every complete record of a truncated file copied into a new indexed file (the original
is kept as ``<file>.truncated``)."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from io import BytesIO
from pathlib import Path
from typing import BinaryIO, NamedTuple

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.enums import CompressionMode
from rosbags.typesys.store import Typestore

from aec_nodes.bagio.common import _MAGIC, BAG_VERSION, BagError, bag_files, jazzy_typestore
from aec_nodes.bagio.reader import _parse_qos_text
from aec_nodes.bagio.writer import (
    _FileStats,
    _metadata,
    _open_storage,
    _TopicStats,
    _write_metadata,
)

__all__ = ["ReindexResult", "reindex"]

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
