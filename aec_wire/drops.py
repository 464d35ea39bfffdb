"""Counting the messages a node rejects (:class:`DropCounter`), with bounded logging, and the
``~/drop_counts`` service that reports the counts.

Every node of the graph drops a malformed message (it does not parse, has the wrong encoding or
size, a stamp off the frame grid or older than the frame in hand, non-finite values) instead of
crashing; each drop goes through one counter per node, keyed by the resolved topic name, so a
test or a user can check that every bad message was seen and refused
(``aec-service call /encoder/drop_counts``; ``aec_nodes.tools.fuzz_topics``). The node is
passed in, so this module does not import rclpy.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from std_srvs.srv import Trigger

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["DROP_COUNTS_SERVICE", "DropCounter", "parse_drop_counts"]

DROP_COUNTS_SERVICE = "~/drop_counts"
"""std_srvs/Trigger of every node that drops messages; ``message`` is the counts as JSON."""


class DropCounter:
    """Counts and logs the messages ``node`` drops, per resolved topic name.

    Each drop is logged as a warning with its reason, except in a flood: past ``burst``
    warnings for a topic within ``window_s`` seconds the rest of that window is only counted,
    and the next warning says how many were not logged. Counts are exact either way.

    Parameters
    ----------
    node : the node whose drops these are; ``~/drop_counts`` is created on it.
    burst, window_s : at most ``burst`` warnings per topic per ``window_s`` seconds.
    clock : monotonic seconds (a fake one in tests).
    """

    def __init__(
        self, node: Node, *, burst: int = 20, window_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:  # fmt: skip
        self._node = node
        self._burst, self._window_s, self._clock = burst, window_s, clock
        self.counts: dict[str, int] = {}
        self._names: dict[str, str] = {}  # name as given -> resolved
        self._window: dict[str, tuple[float, int, int]] = {}  # start, logged, not logged
        node.create_service(Trigger, DROP_COUNTS_SERVICE, self._on_request)

    @property
    def total(self) -> int:
        """Messages dropped so far, over all topics."""
        return sum(self.counts.values())

    def resolve(self, topic: str) -> str:
        """The node's resolved name of ``topic`` (cached: it is asked on every drop)."""
        name = self._names.get(topic)
        if name is None:
            try:
                name = self._node.resolve_topic_name(topic)
            except (RuntimeError, TypeError):  # not a topic name: keep it as given
                name = topic
            self._names[topic] = name
        return name

    def drop(self, topic: str, reason: str) -> None:
        """Count one message of ``topic`` as dropped and log ``reason`` (bounded)."""
        name = self.resolve(topic)
        self.counts[name] = self.counts.get(name, 0) + 1
        now = self._clock()
        start, logged, quiet = self._window.get(name, (now, 0, 0))
        if now - start >= self._window_s:
            start, logged = now, 0
        if logged < self._burst:
            note = f" ({quiet} more dropped on it, not logged)" if quiet else ""
            self._node.get_logger().warning(f"dropping {name}: {reason}{note}")
            self._window[name] = (start, logged + 1, 0)
        else:
            self._window[name] = (start, logged, quiet + 1)

    def _on_request(self, _request: Any, response: Any) -> Any:
        response.success = True
        response.message = json.dumps(dict(sorted(self.counts.items())))
        return response


def parse_drop_counts(message: str) -> dict[str, int]:
    """The counts of a ``~/drop_counts`` answer's ``message``.

    Raises
    ------
    ValueError
        If it is not a JSON object of topic -> count.
    """
    try:
        counts = json.loads(message)
    except json.JSONDecodeError as err:
        msg = f"expected drop counts as JSON, got {message[:80]!r} ({err})"
        raise ValueError(msg) from None
    if not isinstance(counts, dict) or not all(
        isinstance(k, str) and isinstance(v, int) for k, v in counts.items()
    ):
        msg = f"expected a JSON object of topic -> count, got {message[:80]!r}"
        raise ValueError(msg)
    return counts
