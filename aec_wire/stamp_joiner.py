"""Pairing of messages of several topics by exact stamp (pure Python, no ROS)."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["StampJoiner"]


class StampJoiner:
    """Pairs messages of several topics by exact stamp; emits each complete set once, in order.

    Lock-step frames arrive in order on each topic but interleaved across topics; a set is
    complete when every slot holds a message of that stamp. Sets older than a completed one can
    never complete (one topic skipped that frame) and are discarded, so memory stays bounded.
    The head re-publishes a frame unchanged when its commands do not arrive (a message lost
    before discovery finished); a complete repeat of the last frame calls ``on_repeat`` so the
    node can re-send its answer without learning from the frame twice. A message older than the
    last completed set (out of order) is passed to ``on_stale``, so the node can count it.
    """

    def __init__(
        self,
        slots: tuple[str, ...],
        on_complete: Callable[[int, dict[str, Any]], None],
        on_repeat: Callable[[int], None] | None = None,
        on_stale: Callable[[int, Hashable], None] | None = None,
    ):
        self._slots = slots
        self._pending: dict[int, dict[str, Any]] = {}
        self._repeat: set[Hashable] = set()
        self._on_complete = on_complete
        self._on_repeat = on_repeat
        self._on_stale = on_stale
        self.last = -1
        self.dropped = 0

    def put(self, key: int, slot: Hashable, value: Any) -> None:
        """Add ``value`` of ``slot`` for stamp ``key``; a key older than the last completed
        set is stale (out of order): ``on_stale(key, slot)`` is called and it is discarded."""
        if key < self.last:
            if self._on_stale is not None:
                self._on_stale(key, slot)
            return
        if key == self.last:
            self._repeat.add(slot)
            if len(self._repeat) == len(self._slots):
                self._repeat.clear()
                if self._on_repeat is not None:
                    self._on_repeat(key)
            return
        entry = self._pending.setdefault(key, {})
        entry[slot] = value
        if len(entry) == len(self._slots):
            stale = [k for k in self._pending if k <= key]
            for k in stale:
                del self._pending[k]
            self.dropped += len(stale) - 1
            self.last = key
            self._repeat.clear()
            self._on_complete(key, entry)
