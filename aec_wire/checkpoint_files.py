"""Where a node saves its state, and when: checkpoint file names, the parameters that set the
schedule, and the schedule itself. No rclpy.

A node that saves its state after ``frames`` processed frames (the index of the last frame + 1)
writes ``<checkpoint_dir>/<node>_<frames:08d>.npz`` (the aec nodes, :mod:`aec_nodes.state`) or
``.json`` (the head, whose state is plain JSON); files of different nodes taken at the same
frame share the suffix and form one checkpoint set (:mod:`aec_nodes.checkpoints`). The rule
lives here, below both packages, because the head node (``sim_head``) imports nothing of
``aec_nodes``; :mod:`aec_nodes.checkpoints` re-exports it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aec_wire.params import param

__all__ = [
    "SUFFIXES",
    "CheckpointParams",
    "CheckpointSchedule",
    "checkpoint_name",
    "parse_checkpoint_name",
    "write_json_atomically",
]

SUFFIXES = (".npz", ".json")
# A leftover "<node>_<frames>.npz.tmp.npz" does not match: what precedes its last suffix does
# not end in digits.
_NAME = re.compile(r"^(?P<node>.+)_(?P<frames>\d+)\.(?:npz|json)$")


def checkpoint_name(node: str, frames: int, suffix: str = ".npz") -> str:
    """``<node>_<frames:08d>.npz`` (or ``.json``): the file a node writes after ``frames``
    frames."""
    if frames < 0:
        msg = f"expected frames >= 0, got {frames}"
        raise ValueError(msg)
    if suffix not in SUFFIXES:
        msg = f"expected a suffix in {SUFFIXES}, got {suffix!r}"
        raise ValueError(msg)
    return f"{node}_{frames:08d}{suffix}"


def parse_checkpoint_name(name: str) -> tuple[str, int] | None:
    """(node, frames) of a checkpoint file name; None for any other name (temporary files
    included)."""
    m = _NAME.match(name)
    return (m.group("node"), int(m.group("frames"))) if m else None


@dataclasses.dataclass(frozen=True)
class CheckpointParams:
    """The parameters of a node that saves its state (learners, the head, the scheduler)."""

    checkpoint_dir: str = param(
        "", "folder for <node>_<frame:08d>.npz checkpoints (the head's: .json; '' = none)"
    )
    checkpoint_every_frames: int = param(
        0, "write a checkpoint after every N frames processed (0 = only on ~/save_state)", low=0
    )
    initial_state: str = param(
        "", "checkpoint file to start from, at its frame ('' = from nothing, at frame 0)"
    )


class CheckpointSchedule:
    """Periodic saves of one node: ``save(path)`` writes the state to ``path``.

    ``frames`` is the number of frames processed (the index of the last one + 1); a loaded
    state sets it. Only newer frames advance it, so a frame handled twice (the head re-sent it)
    saves once.
    """

    def __init__(self, node: str, params: CheckpointParams, save: Callable[[Path], Any], *,
                 suffix: str = ".npz") -> None:  # fmt: skip
        self.node = node
        self.every = params.checkpoint_every_frames
        self.folder = Path(params.checkpoint_dir) if params.checkpoint_dir else None
        self.frames = 0
        self._save = save
        self._suffix = suffix
        if self.every and self.folder is None:
            msg = "checkpoint_every_frames > 0 needs a checkpoint_dir, got ''"
            raise ValueError(msg)

    def path(self, frames: int) -> Path:
        assert self.folder is not None
        return self.folder / checkpoint_name(self.node, frames, self._suffix)

    def save(self) -> Path:
        """Write the current state now; returns the file written."""
        if self.folder is None:
            msg = f"{self.node}: expected a checkpoint_dir to save into, got ''"
            raise RuntimeError(msg)
        os.makedirs(self.folder, exist_ok=True)
        path = self.path(self.frames)
        self._save(path)
        return path

    def start(self) -> None:
        """Save the starting state (frames 0, or the loaded one's) when saving periodically,
        so a learning curve starts from the untrained point and a resumed run's set is whole."""
        if self.every and self.frames % self.every == 0:
            self.save()

    def frame_done(self, frame: int) -> None:
        """Call after frame ``frame`` was processed; saves when the schedule says so."""
        if frame + 1 <= self.frames:
            return
        self.frames = frame + 1
        if self.every and self.frames % self.every == 0:
            self.save()


def write_json_atomically(path: Path, doc: Any) -> Path:
    """Write ``doc`` as JSON to a temporary name, flush it to disk and rename it to ``path``,
    so a crash never leaves a half file under ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        json.dump(doc, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path
