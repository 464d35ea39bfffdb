"""What the bag writer, reader and recovery share: the error, the records, the typestore, the
split-file order, the QoS and YAML text of rosbag2 metadata, and the open/close protocol."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple, Self

import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "BAG_VERSION",
    "BagError",
    "BagStorageError",
    "BagSummary",
    "Message",
    "TopicSummary",
    "bag_files",
    "jazzy_typestore",
    "qos_from_yaml",
    "qos_to_yaml",
]


BAG_VERSION = 9
"""rosbag2 metadata version written (Jazzy's)."""

_SPLIT_RE = re.compile(r"_(\d+)\.mcap$")


class BagError(Exception):
    """A bag cannot be written, read or repaired; the message is one line meant for a user."""


class BagStorageError(BagError):
    """Writing stopped because the filesystem refused a write (``errno``: ENOSPC, EDQUOT, EIO,
    ...); the bag was finished up to its last flush and can be read."""

    errno: int | None = None

    @classmethod
    def of(cls, message: str, errno: int | None) -> BagStorageError:
        """The error with ``message`` for a refused write of ``errno``."""
        err = cls(message)
        err.errno = errno
        return err

    @property
    def disk_full(self) -> bool:
        """Whether the filesystem (or a quota or the file size limit) ran out of space."""
        import errno as errnos

        return self.errno in (errnos.ENOSPC, errnos.EDQUOT, errnos.EFBIG)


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
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def _load_yaml(text: str) -> Any:
    return yaml.safe_load(text)


# ------------------------------------------------------------------ QoS in rosbag2 metadata
# Version 9 writes the policies by name (``reliable``); older bags wrote their enum values.


def _qos_time(t: QosTime) -> dict[str, int]:
    return {"sec": t.sec, "nsec": t.nsec}


def qos_to_yaml(qos: Iterable[Qos]) -> list[dict[str, Any]]:
    """Offered QoS profiles as the ``offered_qos_profiles`` list of metadata version 9."""
    return [
        {
            "history": q.history.name.lower(),
            "depth": q.depth,
            "reliability": q.reliability.name.lower(),
            "durability": q.durability.name.lower(),
            "deadline": _qos_time(q.deadline),
            "lifespan": _qos_time(q.lifespan),
            "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": _qos_time(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions,
        }
        for q in qos
    ]


def _policy(enum: Any, value: Any) -> Any:
    try:
        return enum(value) if isinstance(value, int) else enum[str(value).upper()]
    except (KeyError, ValueError):
        return enum.UNKNOWN


def qos_from_yaml(items: str | Iterable[Mapping[str, Any]] | None) -> list[Qos]:
    """Offered QoS profiles from metadata (a list, or its YAML text as in MCAP channels).

    Unknown policy values become ``UNKNOWN``; profiles that do not parse give ``[]``, since a
    foreign writer's odd QoS must not make the data unreadable.
    """
    try:
        if isinstance(items, str):
            items = _load_yaml(items)
        if not items:
            return []

        def time(d: Mapping[str, Any]) -> QosTime:
            return QosTime(int(d["sec"]), int(d["nsec"]))

        return [
            Qos(
                _policy(QosHistory, q["history"]),
                int(q["depth"]),
                _policy(QosReliability, q["reliability"]),
                _policy(QosDurability, q["durability"]),
                time(q["deadline"]),
                time(q["lifespan"]),
                _policy(QosLiveliness, q["liveliness"]),
                time(q["liveliness_lease_duration"]),
                bool(q["avoid_ros_namespace_conventions"]),
            )
            for q in items
        ]
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        return []


def _qos_text(qos: Iterable[Qos]) -> str:
    """The YAML text of the QoS profiles, as rosbag2 stores it in MCAP channel metadata."""
    items = qos_to_yaml(qos)
    return _dump_yaml(items).strip() if items else ""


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
