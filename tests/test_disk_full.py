"""A full disk: the bag writer and the recorder stop cleanly, the bag reads up to its last flush.

The filesystem is a real size-limited one: a 2 MiB tmpfs mounted for the test (``mount -t
tmpfs -o size=2m``; needs root, as CI has). Where mounting is refused the test fails and says
so: it does not skip, since a skipped test would hide a recorder that dies with a traceback
storm on a full disk.

Oracles: the writer test writes incompressible messages it keeps a copy of and flushes every
50, so the bag after the failure must hold exactly the messages of the last flush, byte for
byte, as rosbags reads them; the graph test runs the training graph with its recorder on the
small disk, and the launcher must exit 3 (aec_wire.exit_status.DISK_FULL) with one line on
stderr, the recorder's log must hold no traceback, and ``aec-bag info`` and rosbags must agree
with the count the error line gives.
"""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from helpers import ROOT, children

from aec_nodes.tools.launch import descendants

SIZE = "2m"


@pytest.fixture
def small_disk(tmp_path: Path):
    """A fresh 2 MiB tmpfs; unmounted afterwards."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={SIZE}", "tmpfs", str(mnt)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.fail(f"cannot mount a {SIZE} tmpfs at {mnt} (the test needs root, as CI runs): "
                    f"{done.stderr.strip()}")  # fmt: skip
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _string_cdr(payload: bytes) -> bytes:
    """A std_msgs/String of ``payload`` (printable bytes), little-endian CDR."""
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(payload) + 1) + payload + b"\x00"


def test_writer_stops_cleanly_and_keeps_everything_flushed(small_disk: Path) -> None:
    from rosbags.rosbag2 import Reader

    from aec_nodes.bagio import BagReader, BagStorageError, BagWriter

    rng = __import__("numpy").random.default_rng(0)
    sent, flushed = [], 0
    writer = BagWriter(small_disk / "bag", flush_interval=0.0)
    writer.open()
    conn = writer.add_topic("/noise", "std_msgs/msg/String")
    with pytest.raises(BagStorageError) as stopped:
        for i in range(100_000):
            # printable but incompressible: zstd cannot shrink the chunks below the disk size
            payload = bytes(rng.integers(33, 127, 4000, dtype="uint8"))
            writer.write(conn, 1_000 + i, _string_cdr(payload))
            sent.append(_string_cdr(payload))
            if len(sent) % 50 == 0:
                writer.flush()
                flushed = len(sent)
    err = stopped.value
    assert err.disk_full and "No space left on device" in str(err), err
    assert f"holds its first {flushed} of the {len(sent)} messages written" in str(err), (
        str(err), flushed)
    assert 0 < flushed < len(sent) + 1
    assert writer.storage is None
    writer.close()  # a no-op now, and no error
    assert not (small_disk / "bag" / ".reserve").exists()
    reader = Reader(small_disk / "bag")
    reader.open()
    try:
        got = [data for _, _, data in reader.messages()]
        assert reader.message_count == flushed
    finally:
        reader.close()
    assert got == sent[:flushed]
    with BagReader(small_disk / "bag") as bag:  # the project's reader too
        assert bag.summary().message_count == flushed


def _kill_all(pids) -> None:
    for pid in pids:
        try:
            psutil.Process(pid).kill()
        except psutil.Error:
            pass


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_recorder_on_a_full_disk_stops_the_graph_with_status_3(
    ros_domain_id: int, small_disk: Path, tmp_path: Path, composed: bool
) -> None:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag = small_disk / "bag"
    env = dict(os.environ, TMPDIR=str(tmp_path))
    out, err = (tmp_path / "out.txt").open("w+"), (tmp_path / "err.txt").open("w+")
    proc = subprocess.Popen(
        [sys.executable, "-m", "aec_nodes.tools.launch", "aec_nodes", "train_head.launch.yaml",
         "--set", f"recorder.output={bag}", *(["--composed"] if composed else [])],
        stdout=out, stderr=err, cwd=ROOT, env=env,
    )  # fmt: skip
    seen: set[int] = set()
    deadline = time.monotonic() + 240
    try:
        while proc.poll() is None:
            seen.update(descendants(proc.pid))
            assert time.monotonic() < deadline, "the graph did not stop on the full disk"
            time.sleep(0.1)
    finally:
        if proc.poll() is None:
            _kill_all(descendants(proc.pid))
            proc.kill()
            proc.wait()
    out.seek(0), err.seek(0)
    stdout, stderr = out.read(), err.read()
    assert proc.returncode == 3, (stdout[-3000:], stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aec-launch: error: "), stderr
    assert "No space left on device: recording stopped" in lines[0], lines[0]
    assert "Traceback" not in stdout and "FATAL" not in stdout, stdout[-3000:]
    found = re.search(r"holds its first (\d+) of the (\d+) messages written", lines[0])
    assert found, lines[0]
    kept, written = int(found.group(1)), int(found.group(2))
    assert 0 < kept <= written
    left = [p for p in seen if psutil.pid_exists(p)
            and psutil.Process(p).status() != psutil.STATUS_ZOMBIE] + children(str(tmp_path))
    _kill_all(left)
    assert not left, f"processes left running: {left}"

    info = subprocess.run([sys.executable, "-m", "aec_nodes.tools.bag", "info", str(bag)],
                          capture_output=True, text=True, cwd=ROOT, check=False)  # fmt: skip
    assert info.returncode == 0, info.stderr
    assert re.search(rf"^Messages:\s+{kept}$", info.stdout, re.MULTILINE), info.stdout
    typestore = get_typestore(Stores.ROS2_JAZZY)
    reader = Reader(bag)
    reader.open()
    try:
        assert reader.message_count == kept
        topics = {c.topic for c in reader.connections if c.msgcount}
        assert "/head/left/image_raw" in topics, topics
        decoded = sum(1 for conn, _, data in reader.messages()
                      if typestore.deserialize_cdr(data, conn.msgtype) is not None)  # fmt: skip
    finally:
        reader.close()
    assert decoded == kept
