"""One rosbag2 MCAP storage file (:class:`McapFile`), written with mcap's public ``Writer``:
the ``ros2`` profile, ``ros2msg`` schemas, ``cdr`` channels carrying their offered QoS and type
hash, zstd chunks, and the ``rosbag2`` metadata record that ``ros2 bag`` writes."""

from __future__ import annotations

import os
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from aec_nodes.bagio.common import BagError

__all__ = ["CHUNK_SIZE", "McapFile"]

CHUNK_SIZE = 1 << 20
"""Uncompressed bytes after which mcap closes a chunk by itself (a flush closes it earlier)."""

_PROFILE = "ros2"  # rosbags' and rosbag2's readers refuse other profiles
_LIBRARY = f"aec-head bagio, {LIBRARY_IDENTIFIER}"
_MESSAGE_OVERHEAD = 31  # opcode, length, channel, sequence, log and publish time of a record
_MAGIC_SIZE = 8  # the file's leading magic bytes, which also end it


def _cut_end(magic: bytes) -> bytes:
    """What ends a file cut back to its last complete record: a Data End record (no data CRC)
    and a Footer whose zero summary offsets say "no summary" (readers then scan the data
    section, as rosbags does; it holds every schema and channel inside its chunks), then the
    magic the file starts with."""
    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return bytes(builder.end()) + magic


class _Sink:
    """The file as mcap's Writer sees it: unbuffered, so that after a failed write the bytes on
    disk are known (everything up to :attr:`McapFile.committed` is whole records) and closing
    never retries a buffered write."""

    def __init__(self, path: Path) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)  # read: cut()
        self.pos = 0

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            self.pos += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:  # nothing is buffered here
        pass

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class McapFile:
    """Writes one ``.mcap`` file; ``add_schema`` and ``add_channel`` return the file's ids.

    ``path`` must not exist. Messages go into chunks that are compressed and written when they
    reach ``chunk_size`` bytes or on :meth:`flush`; :meth:`close` writes the summary and footer.
    When a write fails (``OSError``: a full disk), :meth:`cut` ends the file after its last
    complete record instead, so it stays readable.
    """

    def __init__(
        self,
        path: Path,
        *,
        chunk_size: int = CHUNK_SIZE,
        compression: CompressionType = CompressionType.ZSTD,
    ) -> None:
        try:
            self.stream = _Sink(path)
        except FileExistsError:
            raise BagError(f"{path} exists already, not overwriting") from None
        self.path = path
        self.committed = 0  # the file's size after its last complete record
        self.writer = Writer(self.stream, chunk_size=chunk_size, compression=compression)
        self.schemas: dict[str, int] = {}
        self._pending = 0  # bytes of messages not yet in a written chunk (an estimate)
        try:
            self.writer.start(profile=_PROFILE, library=_LIBRARY)
        except OSError:
            self.stream.close()
            raise
        self.committed = self.stream.pos

    @property
    def bytes_written(self) -> int:
        """Bytes of the file so far, including the pending chunk (uncompressed)."""
        return self.stream.tell() + self._pending

    def add_schema(self, name: str, encoding: str, data: str) -> int:
        """The id of the schema ``name``, registered on first use."""
        if name not in self.schemas:
            self.schemas[name] = self.writer.register_schema(name, encoding, data.encode())
            self.committed = self.stream.pos
        return self.schemas[name]

    def add_channel(
        self, topic: str, schema_id: int, message_encoding: str, metadata: dict[str, str]
    ) -> int:
        """Register a channel; returns its id in this file."""
        channel = self.writer.register_channel(topic, message_encoding, schema_id, metadata)
        self.committed = self.stream.pos
        return channel

    def write(self, channel_id: int, timestamp: int, data: bytes | memoryview) -> None:
        """Add one message (receive time = publish time, as rosbag2 records it)."""
        before = self.stream.tell()
        self.writer.add_message(channel_id, timestamp, bytes(data), timestamp)
        # mcap writes a chunk once it is full; the file then grows, and nothing is pending.
        self._pending = (
            0 if self.stream.tell() != before else self._pending + len(data) + _MESSAGE_OVERHEAD
        )
        self.committed = self.stream.pos  # a chunk, if one was written, ended whole

    def flush(self) -> None:
        """Write the pending chunk to the OS (what a SIGKILL cannot lose)."""
        self.writer.flush()
        self._pending = 0
        self.committed = self.stream.pos

    def cut(self) -> None:
        """After a failed write: drop what follows the last complete record, end the file with
        a footer without summary, and close it. Readers that scan (rosbags) read every message
        up to the last flush or full chunk."""
        try:
            magic = os.pread(self.stream.fd, _MAGIC_SIZE, 0)  # mcap's start() wrote it first
            os.ftruncate(self.stream.fd, self.committed)
            os.pwrite(self.stream.fd, _cut_end(magic), self.committed)
        finally:
            self.stream.close()

    def close(self, serialized_metadata: str = "", ros_distro: str = "jazzy") -> None:
        """Write the ``rosbag2`` metadata record, the index and the footer; close the file.

        On ``OSError`` the file is left open for :meth:`cut`."""
        self.flush()  # the last chunk before the metadata, as rosbag2 orders them
        self.writer.add_metadata(
            "rosbag2", {"serialized_metadata": serialized_metadata, "ROS_DISTRO": ros_distro}
        )
        self.writer.finish()
        self.stream.close()
