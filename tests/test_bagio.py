"""Bag I/O round trips on tmp_path: format, splits, bags without metadata, recovery, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from ruamel.yaml import YAML

from aec_nodes.bagio import BagError, BagReader, BagWriter, jazzy_typestore, reindex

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
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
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
    meta = YAML(typ="safe").load((sized / "metadata.yaml").read_text())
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

    result = reindex(bag)
    assert [p.name for p, _ in result.recovered] == ["crashed_0.mcap.truncated"]
    with BagReader(bag) as reader:
        got = [(m.timestamp, msg.data) for m, msg in reader.decoded()]
    assert got == [(1000 + i, f"message {i}") for i in range(30)]  # the cut chunk is lost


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
