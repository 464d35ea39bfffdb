"""Bag I/O: the one package that writes, reads and repairs the project's rosbag2 MCAP bags.

Everything here is pure Python (no rclpy) over public APIs only, so the offline evaluation and
the bag tools share it: mcap's ``Writer`` writes, rosbags' ``AnyReader`` (and its rosbag2
``Reader``) reads, mcap's ``StreamReader`` salvages. Bags are real rosbag2 directories:
``metadata.yaml`` version 9 plus one or more ``<name>_<i>.mcap`` split files with the ``ros2``
profile, CDR payloads, ``ros2msg`` schemas, zstd-compressed chunks, and the offered QoS profiles
and type hash of every topic in both the metadata and the MCAP channel metadata, as ``ros2 bag``
writes them.

Durability: MCAP stores its index at the end of a file and the writer buffers one chunk in
memory, so a killed recorder leaves a file without footer and loses the pending chunk.
``BagWriter`` therefore flushes the pending chunk every ``flush_interval`` seconds (bounding what
a SIGKILL loses), and :func:`reindex` rebuilds ``metadata.yaml`` from the ``.mcap`` files,
copying every complete message of a truncated file into a new indexed file (the original is kept
as ``<file>.truncated``). A full disk stops the writer cleanly: it gives back the space of its
``.reserve`` file, cuts the open file back to its last complete chunk, ends it with a footer and
rebuilds metadata.yaml, so the bag reads up to the last flush (:class:`BagStorageError`).

Modules: :mod:`~aec_nodes.bagio.writer`, :mod:`~aec_nodes.bagio.reader`,
:mod:`~aec_nodes.bagio.recovery`, :mod:`~aec_nodes.bagio.storage` (one MCAP file),
:mod:`~aec_nodes.bagio.tf` (TFMessage CDR for bags without a live ``/tf``), and
:mod:`~aec_nodes.bagio.common` for what they share.
"""

from aec_nodes.bagio.common import (
    BAG_VERSION,
    BagError,
    BagStorageError,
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
    "BagStorageError",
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
