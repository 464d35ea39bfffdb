"""Bag I/O: the one package that writes, reads and repairs the project's rosbag2 MCAP bags.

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

Modules: :mod:`~aec_nodes.bagio.writer`, :mod:`~aec_nodes.bagio.reader`,
:mod:`~aec_nodes.bagio.recovery`, :mod:`~aec_nodes.bagio.tf` (TFMessage CDR for bags without a
live ``/tf``), and :mod:`~aec_nodes.bagio.common` for what they share.
"""

from aec_nodes.bagio.common import (
    BAG_VERSION,
    BagError,
    BagSummary,
    Message,
    TopicSummary,
    bag_files,
    jazzy_typestore,
)
from aec_nodes.bagio.reader import BagReader
from aec_nodes.bagio.recovery import ReindexResult, reindex
from aec_nodes.bagio.tf import DERIVE_TF, TF_TYPE, tf_message_cdr
from aec_nodes.bagio.writer import BagWriter

__all__ = [
    "BAG_VERSION",
    "DERIVE_TF",
    "TF_TYPE",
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
    "tf_message_cdr",
]
