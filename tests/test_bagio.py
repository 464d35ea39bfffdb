"""Bag I/O round trips on tmp_path: format, splits, bags without metadata, recovery, bad input."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from aec_nodes.bagio import BagError, BagReader, BagWriter, jazzy_typestore, reindex
from aec_nodes.bagio.writer import RESERVE_BYTES

TS = jazzy_typestore()
STRING = "std_msgs/msg/String"
IMAGE = "sensor_msgs/msg/Image"
INF = QosTime(9223372036, 854775807)
RELIABLE = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
               INF, INF, QosLiveliness.AUTOMATIC, INF, False)


def _string(i: int) -> bytes:
    return TS.serialize_cdr(TS.types[STRING](data=f"message {i}"), STRING)


def _image(i: int, size: int = 16) -> bytes:
    img = TS.types[IMAGE]
    hdr = TS.types["std_msgs/msg/Header"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=0, nanosec=i), frame_id="left"
    )
    rng = np.random.default_rng(i)
    data = rng.integers(0, 256, size * size, dtype=np.uint8)
    return TS.serialize_cdr(
        img(header=hdr, height=size, width=size, encoding="mono8", is_bigendian=0, step=size,
            data=data),
        IMAGE,
    )


def _write(path: Path, n: int = 30, **kwargs) -> list[tuple[str, int]]:
    """Interleaved String (every 10 ms) and Image (every 20 ms) messages; returns what was written."""
    written = []
    with BagWriter(path, **kwargs) as w:
        s = w.add_topic("/chatter", STRING, qos=[RELIABLE])
        im = w.add_topic("/cam/image_raw", IMAGE, qos=[RELIABLE])
        for i in range(n):
            t = 1_000_000_000 + i * 10_000_000
            w.write(s, t, _string(i))
            written.append(("/chatter", t))
            if i % 2 == 0:
                w.write(im, t + 1, _image(i))
                written.append(("/cam/image_raw", t + 1))
    return written


def test_round_trip_counts_order_types_qos_version(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    written = _write(bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == len(written)
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert by_topic["/chatter"]["message_count"] == 30
    assert by_topic["/cam/image_raw"]["message_count"] == 15
    qos = by_topic["/chatter"]["topic_metadata"]["offered_qos_profiles"]
    assert qos and qos[0]["reliability"] == "reliable"

    with BagReader(bag) as reader:
        got = list(reader.decoded())
        summary = reader.summary()
    assert [(m.topic, m.timestamp) for m, _ in got] == written
    assert {m.msgtype for m, _ in got} == {STRING, IMAGE}
    assert got[2][1].data == "message 1"
    first_image = next(msg for m, msg in got if m.msgtype == IMAGE)
    assert first_image.width == 16 and first_image.header.frame_id == "left"
    assert summary.compression == "zstd"
    assert summary.topics[0].qos == [RELIABLE]
    assert summary.start_ns == written[0][1] and summary.end_ns == written[-1][1]


def test_readable_by_the_independent_mcap_reader(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "run"
    written = _write(bag)
    with (bag / "run_0.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(log_time_order=True))
        summary = reader.get_summary()
    assert [(c.topic, m.log_time) for _, c, m, _ in decoded] == written
    assert decoded[0][3].data == "message 0"
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    channel = next(c for c in summary.channels.values() if c.topic == "/chatter")
    assert "reliable" in channel.metadata["offered_qos_profiles"]


def test_split_by_size_and_duration(tmp_path: Path) -> None:
    sized = tmp_path / "sized"
    written = _write(sized, n=60, max_bag_size=4000, flush_interval=0)
    files = sorted(p.name for p in sized.glob("*.mcap"))
    assert len(files) > 1
    meta = yaml.safe_load((sized / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert sorted(info["relative_file_paths"]) == files
    assert sum(f["message_count"] for f in info["files"]) == len(written)
    with BagReader(sized) as reader:
        assert [(m.topic, m.timestamp) for m in reader.messages()] == written

    timed = tmp_path / "timed"
    _write(timed, n=60, max_bag_duration=200_000_000)  # 600 ms of messages, 200 ms per file
    assert len(list(timed.glob("*.mcap"))) == 3


def test_bare_mcap_and_missing_metadata(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    written = _write(bag, n=40, max_bag_size=4000)
    with BagReader(bag / "run_0.mcap") as reader:
        first_file = reader.summary().message_count
    assert 0 < first_file < len(written)
    (bag / "metadata.yaml").unlink()
    with BagReader(bag) as reader:
        assert not reader.has_metadata
        assert [(m.topic, m.timestamp) for m in reader.messages()] == written
        counts = {t.name: t.count for t in reader.topics}
    assert counts == {"/chatter": 40, "/cam/image_raw": 20}
    result = reindex(bag)
    assert result.message_count == len(written) and not result.recovered
    with BagReader(bag) as reader:
        assert reader.has_metadata and reader.summary().message_count == len(written)


def test_reindex_recovers_a_file_cut_off_mid_chunk(tmp_path: Path) -> None:
    bag = tmp_path / "crashed"
    w = BagWriter(bag, flush_interval=0)
    w.open()
    conn = w.add_topic("/chatter", STRING)
    first_chunks_end = 0
    for i in range(50):
        w.write(conn, 1000 + i, _string(i))
        if i == 29:
            w.flush()  # messages 0..29 are on disk in complete chunks
            first_chunks_end = (bag / "crashed_0.mcap").stat().st_size
    w.flush()
    mcap = bag / "crashed_0.mcap"
    # Cut into the second chunk, as a SIGKILL during its write would.
    mcap.write_bytes(mcap.read_bytes()[: first_chunks_end + 40])
    with pytest.raises(BagError, match="reindex"):
        BagReader(bag).open()
    assert (bag / ".reserve").exists()  # a killed writer never gave its reserve back

    result = reindex(bag)
    assert [p.name for p, _ in result.recovered] == ["crashed_0.mcap.truncated"]
    assert not (bag / ".reserve").exists(), "reindex left the dead writer's reserve"
    with BagReader(bag) as reader:
        got = [(m.timestamp, msg.data) for m, msg in reader.decoded()]
    assert got == [(1000 + i, f"message {i}") for i in range(30)]  # the cut chunk is lost


@pytest.mark.parametrize("code", [errno.EOPNOTSUPP, errno.EINVAL], ids=["EOPNOTSUPP", "EINVAL"])
def test_reserve_is_written_where_fallocate_is_unsupported(tmp_path: Path, monkeypatch,
                                                          code: int) -> None:  # fmt: skip
    def unsupported(fd: int, offset: int, length: int) -> None:
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(os, "posix_fallocate", unsupported)
    w = BagWriter(tmp_path / "run")
    w.open()
    reserve = tmp_path / "run" / ".reserve"
    assert reserve.stat().st_size == RESERVE_BYTES
    assert reserve.read_bytes() == bytes(RESERVE_BYTES)
    w.close()
    assert not reserve.exists()


def test_bad_input_gives_bag_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such file"):
        BagReader(tmp_path / "missing")
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match="not a bag"):
        BagReader(tmp_path / "folder")
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(BagError, match="cannot read"):
        BagReader(corrupt).open()
    with pytest.raises(BagError, match="bad magic"):
        reindex(corrupt)
    assert corrupt.exists()  # nothing moved when recovery is impossible
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "folder")
    with BagWriter(tmp_path / "w") as w, pytest.raises(BagError, match="unknown message type"):
        w.add_topic("/x", "foo_msgs/msg/Nope")


def test_rosbags_anyreader_reads_the_bag_and_checks_its_type_hashes(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run"
    written = _write(bag, n=20, max_bag_size=4000)
    with AnyReader([bag]) as reader:  # verifies each topic's RIHS01 against its definition
        got = [(c.topic, t) for c, t, _ in reader.messages()]
        conn = next(c for c in reader.connections if c.topic == "/chatter")
        first = next(raw for _, _, raw in reader.messages([conn]))
        assert reader.deserialize(first, STRING).data == "message 0"
    assert got == written


# ------------------------------------------------------------- public APIs of rosbags and mcap

BAGIO = Path(__file__).resolve().parents[1] / "aec_nodes" / "bagio"
# What the bag layer must not use: the storage internals of rosbags (its MCAP writer's buffers
# and chunk handling, its storage plugin module), attributes with a leading underscore of any
# object but our own (``self._x``) or name-mangled ones, private modules, and MCAP records
# parsed by hand (struct, opcode numbers, the magic bytes).
PRIVATE_USES = {
    "a .bio buffer": r"\.bio\b",
    "close_chunk": r"\bclose_chunk\b",
    "rosbags' storage plugins": r"\bstorage_mcap\b|\bMcapWriter\b|\bMcapReader\b",
    "an underscore attribute of another object": r"(?<!\bself)(?<!\bcls)\._\w",
    "an underscore attribute through getattr/setattr": r"\b(?:get|set)attr\([^,]+,\s*['\"]_",
    "a private module or name of rosbags/mcap": r"\b(?:rosbags|mcap)(?:\.\w+)*\._\w|"
    r"from\s+(?:rosbags|mcap)[\w.]*\s+import\s+(?:\([^)]*\b_\w|[^\n(]*\b_\w)",
    "hand-written record parsing": r"^\s*(?:import|from)\s+struct\b|\bstruct\.(?:un)?pack",
    "an MCAP opcode": r"\bopcode\b|\bOpcode\b|\b0x0[0-9a-fA-F]\b|\b0x1[0-9a-fA-F]\b",
    "the MCAP magic": r"MCAP0|\\x89MCAP",
}


def _private_uses(text: str) -> list[str]:
    import re

    code = "\n".join(line.split("#", 1)[0] for line in text.splitlines())  # comments aside
    return [w for w, pattern in PRIVATE_USES.items() if re.search(pattern, code, re.MULTILINE)]


def test_the_private_name_check_catches_what_the_old_bag_layer_did() -> None:
    old = {
        "storage.bio.tell() + storage.chunk.bio.tell()": "a .bio buffer",
        "storage.close_chunk()": "close_chunk",
        "from rosbags.rosbag2.storage_mcap import McapWriter": "rosbags' storage plugins",
        "writer._Writer__stream.tell()": "an underscore attribute of another object",
        "conn._replace(digest='')": "an underscore attribute of another object",
        "getattr(w, '_Writer__chunk_builder')": "an underscore attribute through getattr/setattr",
        "from mcap._chunk_builder import ChunkBuilder": "a private module or name of rosbags/mcap",
        "from rosbags.rosbag2.reader import _x": "a private module or name of rosbags/mcap",
        "import struct": "hand-written record parsing",
        "op, size = struct.unpack('<BQ', head)": "hand-written record parsing",
        "if op == 0x06:": "an MCAP opcode",
        "from mcap.opcode import Opcode": "an MCAP opcode",
        "_MAGIC = b'\\x89MCAP0\\r\\n'": "the MCAP magic",
    }
    for line, what in old.items():
        assert what in _private_uses(line), line
    assert _private_uses("self._topics[conn.id].count += 1\nreader.records  # ._x") == []


def test_bag_layer_uses_only_public_rosbags_and_mcap_apis() -> None:
    sources = sorted(BAGIO.glob("*.py"))
    assert len(sources) >= 6
    found = {p.name: uses for p in sources if (uses := _private_uses(p.read_text()))}
    assert found == {}, f"private rosbags/mcap names or hand-parsed MCAP in bagio: {found}"
    text = "\n".join(p.read_text() for p in sources)
    for undeclared in ("ruamel", "backports", "zstandard", "lz4"):  # not our dependencies
        assert f"import {undeclared}" not in text and f"from {undeclared}" not in text, undeclared
