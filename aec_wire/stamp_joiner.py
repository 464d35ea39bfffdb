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
    node can re-send its answer without learning from the frame twice.
    """

    def __init__(
        self,
        slots: tuple[str, ...],
        on_complete: Callable[[int, dict[str, Any]], None],
        on_repeat: Callable[[int], None] | None = None,
    ):
        self._slots = slots
        self._pending: dict[int, dict[str, Any]] = {}
        self._repeat: set[Hashable] = set()
        self._on_complete = on_complete
        self._on_repeat = on_repeat
        self.last = -1
        self.dropped = 0

    def put(self, key: int, slot: Hashable, value: Any) -> None:
        if key < self.last:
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
