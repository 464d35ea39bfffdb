"""ROS_DOMAIN_IDs of their own: the runs and test sessions of one machine never share a domain.

Two ROS graphs on one DDS domain (and host, with localhost discovery) see each other: a service
call of the one reaches the other's server too (every server of a name answers), and its topics
reach every subscriber of the same name. A main job whose domain a test session also used took
a scene change the test asked for (``/head/randomize_scene``) in the middle of a fixation, and
was repeatable no more (docs/results.md, "A graph run that was not repeated"). A domain chosen
at random, even seeded by the pid, is shared by two processes of a machine once in ~100 pairs.

So a process claims its domain: it holds an exclusive ``flock`` on ``<tmp>/aec-ros-domains/<id>
.lock`` for as long as it lives (the kernel releases it when the process ends, however it ends),
and :func:`claim_domain` takes only an id whose lock no live process holds. The main job and
the test sessions claim theirs (their children inherit ``ROS_DOMAIN_ID``), a sweep's graph runs
hold the ids the sweep planned while they last (or, for an id another process holds, a free
one). Pure Python (``fcntl``), no rclpy.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

__all__ = ["LOCK_DIR", "MAX_DOMAIN", "claim_domain", "hold_domain", "holds_domain", "release_domain"]

LOCK_DIR = Path(tempfile.gettempdir()) / "aec-ros-domains"
MAX_DOMAIN = 232  # the highest ROS_DOMAIN_ID rmw accepts on Linux (ROS 2's port arithmetic)

_held: dict[Path, int] = {}  # lock file -> the descriptor whose lock this process holds


def _lock_path(domain: int, lock_dir: Path | None) -> Path:
    return (LOCK_DIR if lock_dir is None else lock_dir) / f"{domain}.lock"


def hold_domain(domain: int, *, lock_dir: Path | None = None) -> bool:
    """Hold ``domain``'s lock from now until :func:`release_domain` or the end of this process;
    False (and nothing held) if another process holds it. True if this process already does."""
    if not 0 <= domain <= MAX_DOMAIN:
        raise ValueError(f"expected a ROS_DOMAIN_ID in 0..{MAX_DOMAIN}, got {domain}")
    path = _lock_path(domain, lock_dir)
    if path in _held:
        return True
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # held by another process (BlockingIOError), or no locking there at all
        os.close(fd)
        return False
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())  # for people: who holds it
    _held[path] = fd
    return True


def holds_domain(domain: int, *, lock_dir: Path | None = None) -> bool:
    """Whether this process holds ``domain``'s lock."""
    return _lock_path(domain, lock_dir) in _held


def release_domain(domain: int, *, lock_dir: Path | None = None) -> None:
    """Let ``domain`` go (a run that ended); nothing if this process does not hold it."""
    fd = _held.pop(_lock_path(domain, lock_dir), None)
    if fd is not None:
        os.close(fd)  # closing the descriptor releases its flock


def claim_domain(low: int, high: int, rng: random.Random | None = None, *,
                 lock_dir: Path | None = None) -> int:  # fmt: skip
    """A domain id in ``low..high`` that no other live process holds, held from now on
    (:func:`hold_domain`); the ids are tried in ``rng``'s order (default: seeded by the pid).

    Raises
    ------
    RuntimeError
        If every id of the range is held.
    """
    ids = list(range(low, high + 1))
    (rng if rng is not None else random.Random(os.getpid())).shuffle(ids)
    for domain in ids:
        if hold_domain(domain, lock_dir=lock_dir):
            return domain
    where = _lock_path(low, lock_dir).parent
    raise RuntimeError(f"every ROS_DOMAIN_ID in {low}..{high} is held by another process "
                       f"(locks in {where}); set ROS_DOMAIN_ID yourself")  # fmt: skip

