"""The head's lock-step rule, without ROS: which commands frame k must get before frame k+1.

Frame k+1 is rendered once, for every awaited joint, a command stamped with frame k arrived;
with ``frames_per_fixation`` N > 1 the gaze joints are awaited only on the last frame of each
fixation (k % N == N - 1), where the saccade scheduler answers. Commands for other frames than
the current one are dropped, with the reason :meth:`LockStep.drop_reason` gives.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["GAZE_JOINTS", "LockStep"]

GAZE_JOINTS = ("eyes_tilt", "eyes_version")  # moved by saccades only


class LockStep:
    """The joints answered so far for the current frame, and what is still awaited."""

    def __init__(self, joints: tuple[str, ...], frames_per_fixation: int = 1) -> None:
        self.joints = tuple(joints)
        self.frames_per_fixation = frames_per_fixation
        self.answered: set[str] = set()

    def awaited(self, frame: int) -> tuple[str, ...]:
        """The joints to be commanded for ``frame`` before the frame after it is rendered."""
        n = self.frames_per_fixation
        if n == 1 or frame % n == n - 1:
            return self.joints
        return tuple(j for j in self.joints if j not in GAZE_JOINTS)

    def missing(self, frame: int) -> list[str]:
        return [j for j in self.awaited(frame) if j not in self.answered]

    @staticmethod
    def drop_reason(stamped: int, current: int) -> str | None:
        """Why a command stamped with frame ``stamped`` is dropped while frame ``current``
        (-1: none yet) is the last published one; None if it answers the current frame."""
        if stamped < current:
            return f"for stale frame {stamped} (current frame {current})"
        if stamped > current:
            if current < 0:
                return f"for frame {stamped}: no frame published yet"
            return (f"for frame {stamped}: expected the current frame {current}, which has not "
                    "been answered yet")  # fmt: skip
        return None

    def answer(self, frame: int, joints: Iterable[str]) -> bool:
        """Count ``joints`` as commanded for ``frame``; True (and a fresh count) once every
        awaited joint is."""
        self.answered.update(joints)
        if self.missing(frame):
            return False
        self.answered.clear()
        return True
