"""The saccade scheduler's scene changes: a ``std_srvs/Trigger`` call to the head, asked again
when it stays unanswered (a lost reply would stall the lock-step for good)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

from rclpy.client import Client
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger

__all__ = ["SceneClient"]


class SceneCall(NamedTuple):
    """A scene-change request in flight."""

    future: Future
    sent: float  # time.monotonic() when it went out
    request_again: Callable[[], None]


class SceneClient:
    """At most one scene change in flight; only the newest request's reply counts."""

    def __init__(self, node: Node, client: Client, timeout: float) -> None:
        self._node = node
        self._client = client
        self.service = client.srv_name
        self._timeout = timeout
        self._call: SceneCall | None = None

    @property
    def ready(self) -> bool:
        return self._client.service_is_ready()

    @property
    def pending(self) -> bool:
        """A request went out and its reply has not been taken."""
        return self._call is not None

    def cancel(self) -> None:
        """Forget the request in flight (a newer saccade frame supersedes it)."""
        self._call = None

    def request(
        self, again: Callable[[], None], answered: Callable[[Trigger.Response | None], None]
    ) -> None:
        """Ask for a new scene; ``answered(response)`` runs once its reply came (None: none).
        ``again`` asks again, should the reply be late (:meth:`retry_if_late`)."""
        future = self._client.call_async(Trigger.Request())
        self._call = SceneCall(future, time.monotonic(), again)

        def done(fut: Future) -> None:
            if self._call is None or self._call.future is not fut:
                return  # superseded by a newer request or saccade frame
            self._call = None
            answered(fut.result())

        future.add_done_callback(done)

    def retry_if_late(self, frame: int) -> None:
        """At the head's re-send of ``frame``: ask again if unanswered for ``timeout`` seconds
        (the lock-step head changes the scene at most once per rendered frame and cannot render
        the next one before the answer, so a repeat is safe)."""
        call = self._call
        if call is None:
            return
        waited = time.monotonic() - call.sent
        if not call.future.done() and waited >= self._timeout:
            self._node.get_logger().warning(
                f"frame {frame}: no answer from {self.service} after {waited:.1f} s; asking again"
            )
            self._client.remove_pending_request(call.future)  # a late reply is dropped
            self._call = None
            call.request_again()
