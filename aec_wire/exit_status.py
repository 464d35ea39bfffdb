"""Exit statuses of the node processes and of ``aec-launch``, defined once.

A node process exits with :data:`BAD_PARAMETERS` when it refuses its parameters at start-up and
the recorder with :data:`DISK_FULL` when its bag's filesystem is full; the launcher stops the
graph and exits with the status of the first node that ended (:func:`launcher_status`), so a
caller can tell a bad command line and a full disk from a node that crashed.
"""

from __future__ import annotations

__all__ = ["BAD_PARAMETERS", "DISK_FULL", "NODE_DIED", "OK", "launcher_status"]

OK = 0
NODE_DIED = 1
"""A node crashed or was killed (any status but the ones below)."""
BAD_PARAMETERS = 2
"""A node refused its parameters (unknown name, out of range, malformed): nothing ran."""
DISK_FULL = 3
"""The recorder stopped: no space left for its bag (the bag holds what was flushed)."""


def launcher_status(child_status: int) -> int:
    """The launcher's exit status when a node ended with ``child_status`` (negative: a signal)."""
    if child_status in (OK, BAD_PARAMETERS, DISK_FULL):
        return child_status
    return NODE_DIED
