"""What the bag writer, reader and recovery share: the error, the records, the typestore, the
split-file order and the open/close protocol."""

from __future__ import annotations

import re
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple, Self

from rosbags.interfaces import (
    Qos,
)
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

__all__ = ["BAG_VERSION", "BagError", "BagSummary", "Message", "TopicSummary", "bag_files", "jazzy_typestore"]


BAG_VERSION = 9
"""rosbag2 metadata version written (Jazzy's)."""

_MAGIC = b"\x89MCAP0\r\n"
_SPLIT_RE = re.compile(r"_(\d+)\.mcap$")


class BagError(Exception):
    """A bag cannot be written, read or repaired; the message is one line meant for a user."""


class Message(NamedTuple):
    """One recorded message: topic, type name, receive time and the raw CDR payload."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes


class TopicSummary(NamedTuple):
    """What a bag holds for one topic."""

    name: str
    msgtype: str
    count: int
    serialization_format: str
    qos: list[Qos]


@dataclass(frozen=True)
class BagSummary:
    """Bag-level facts, the numbers ``aec-bag info`` prints."""

    path: Path
    files: list[Path]
    size_bytes: int
    storage: str
    compression: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicSummary]
    has_metadata: bool
    ros_distro: str | None = None

    @property
    def duration_ns(self) -> int:
        """Time between the first and last message (0 for an empty bag)."""
        return max(0, self.end_ns - self.start_ns)


def jazzy_typestore() -> Typestore:
    """A fresh ROS 2 Jazzy typestore (fresh, because readers register the bag's own types)."""
    return get_typestore(Stores.ROS2_JAZZY)


def bag_files(directory: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory in split order (``name_0``, ``name_1``, ...)."""

    def key(p: Path) -> tuple[int, str]:
        m = _SPLIT_RE.search(p.name)
        return (int(m.group(1)) if m else -1, p.name)

    return sorted((p for p in directory.glob("*.mcap") if p.is_file()), key=key)


def _dump_yaml(data: Any) -> str:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump(data, stream)
    return stream.getvalue()


class _OpenClose:
    """``with obj:`` = ``obj.open()`` ... ``obj.close()``, for the writer and the reader."""

    def open(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
