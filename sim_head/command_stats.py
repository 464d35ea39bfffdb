"""What the head counts about its frames and the commands answering them (pure Python, no ROS).

:class:`CommandStats` keeps when each recent frame was published and, for every command whose
stamp names one of them, the latency from that publication to the command's arrival; it counts
frames published, commands taken, late ones (the next frame was already out) and stale ones.
The rule for stale commands in real time is :meth:`CommandStats.realtime_stale_reason`: a
command stamped before the newest command already taken for one of its joints would move the
joint back to an older decision, and one stamped more than ``max_age`` frames before the frame
now out answers a view long gone; both are rejected. (Lock-step has its own rule,
:class:`sim_head.lockstep.LockStep`.) The head node answers ``~/command_stats`` with
:meth:`CommandStats.as_dict` as JSON.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

__all__ = ["COMMAND_STATS_SERVICE", "CommandStats"]

COMMAND_STATS_SERVICE = "~/command_stats"
"""std_srvs/Trigger of the head node; ``message`` is :meth:`CommandStats.as_dict` as JSON."""


class CommandStats:
    """Publication times of the last ``keep_frames`` frames, command latencies and counts.

    Parameters
    ----------
    keep_frames : frames whose publication time is kept (an answer older than that gets no
        latency; 256 frames are 10 s at 25 Hz).
    keep_latencies : latencies kept, the newest (about 13 min of commands at 25 Hz).
    """

    def __init__(self, *, keep_frames: int = 256, keep_latencies: int = 20_000) -> None:
        self._keep_frames = keep_frames
        self._sent: dict[int, float] = {}  # stamp (ns) -> time.monotonic() of its publication
        self._newest: dict[str, int] = {}  # joint -> stamp (ns) of the newest command taken
        self.latencies_s: deque[float] = deque(maxlen=keep_latencies)
        self.latencies_seen = 0  # all of them, kept or not
        self.frames_published = 0
        self.commands_taken = 0
        self.commands_late = 0
        self.stale_rejected = 0

    def published(self, stamp_ns: int, at: float) -> None:
        """Frame of stamp ``stamp_ns`` went out (first time) at ``at`` (monotonic seconds)."""
        self.frames_published += 1
        self._sent[stamp_ns] = at
        if len(self._sent) > self._keep_frames:
            del self._sent[next(iter(self._sent))]  # dicts keep insertion order: the oldest

    def arrived(self, stamp_ns: int, at: float, current_ns: int | None) -> None:
        """A command stamped ``stamp_ns`` arrived at ``at`` while the frame stamped
        ``current_ns`` (None before the first) was the last published one."""
        sent = self._sent.get(stamp_ns)
        if sent is not None:
            self.latencies_s.append(at - sent)
            self.latencies_seen += 1
            if current_ns is not None and stamp_ns < current_ns:
                self.commands_late += 1

    def realtime_stale_reason(self, stamp_ns: int, joints: Iterable[str],
                              current_ns: int | None = None,
                              max_age_ns: int | None = None) -> str | None:
        """Why a command of ``joints`` stamped ``stamp_ns`` is stale in real time, or None.

        Stale: stamped before the newest command already taken for one of its joints, or
        (with ``current_ns``, the stamp of the frame now out, and ``max_age_ns``) stamped more
        than ``max_age_ns`` before it. An unstamped command (stamp 0) is never stale (frame 0's
        stamp is 0 too). A stale command is counted in :attr:`stale_rejected`.
        """
        if stamp_ns == 0:  # unstamped (e.g. `aec-topic pub`): always taken
            return None
        joints = list(joints)
        older = [j for j in joints if stamp_ns < self._newest.get(j, stamp_ns)]
        if older:
            self.stale_rejected += 1
            newest = max(self._newest[j] for j in older)
            return (f"stale: stamped {stamp_ns} ns, before the newest command taken for {older} "
                    f"({newest} ns)")  # fmt: skip
        if (stamp_ns > 0 and current_ns is not None and max_age_ns is not None
                and current_ns - stamp_ns > max_age_ns):
            self.stale_rejected += 1
            return (f"stale: stamped {stamp_ns} ns, {(current_ns - stamp_ns) / 1e6:.0f} ms before "
                    f"the frame now out ({current_ns} ns; at most {max_age_ns / 1e6:.0f} ms)")
        return None

    def taken(self, stamp_ns: int, joints: Iterable[str]) -> None:
        """A command of ``joints`` stamped ``stamp_ns`` was taken (its targets applied next)."""
        self.commands_taken += 1
        for j in joints:
            self._newest[j] = max(stamp_ns, self._newest.get(j, stamp_ns))

    def as_dict(self) -> dict:
        """The counts and the kept latencies (milliseconds), for ``~/command_stats``."""
        return {
            "frames_published": self.frames_published,
            "commands_taken": self.commands_taken,
            "commands_late": self.commands_late,
            "stale_commands_rejected": self.stale_rejected,
            "latencies_seen": self.latencies_seen,
            "latency_ms": [round(1e3 * s, 3) for s in self.latencies_s],
        }
