"""Checkpoint files of a run: their names, finding them, and loading an agent from them.

A learner saves its state after ``frames`` processed frames as ``<node>_<frames:08d>.npz``
(:func:`aec_nodes.state.save_state`, written atomically through a ``*.npz.tmp.npz`` file that a
killed run can leave behind); files of different learners taken at the same frame share the
suffix and are evaluated together. No rclpy: the nodes, the launcher, the main job and the
offline evaluation all use this module.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aec_nodes.state import load_state

if TYPE_CHECKING:
    from aec_nodes.agent import AecAgent

__all__ = [
    "Checkpoint",
    "agent_from_parts",
    "checkpoint_name",
    "find_checkpoints",
    "load_agent",
    "merged_parts",
    "newest_checkpoint",
    "parse_checkpoint_name",
]

# A leftover "<node>_<frames>.npz.tmp.npz" does not match: what precedes its last ".npz" does
# not end in digits.
_NAME = re.compile(r"^(?P<node>.+)_(?P<frames>\d+)\.npz$")


def checkpoint_name(node: str, frames: int) -> str:
    """``<node>_<frames:08d>.npz``: the file a learner writes after ``frames`` frames."""
    if frames < 0:
        msg = f"expected frames >= 0, got {frames}"
        raise ValueError(msg)
    return f"{node}_{frames:08d}.npz"


def parse_checkpoint_name(name: str) -> tuple[str, int] | None:
    """(node, frames) of a checkpoint file name; None for any other name (temporary files
    included)."""
    m = _NAME.match(name)
    return (m.group("node"), int(m.group("frames"))) if m else None


@dataclass(frozen=True)
class Checkpoint:
    """The state files saved after ``frames`` frames (``<node>_<frames:08d>.npz``, any node)."""

    frames: int
    files: tuple[Path, ...]

    def parts(self) -> dict[str, Any]:
        """The merged ``encoder`` / ``policy`` parts of the files (others ignored)."""
        return merged_parts(self.files)


def merged_parts(files: Iterable[Path]) -> dict[str, Any]:
    """The ``encoder`` and ``policy`` parts of state files, merged (later files win)."""
    merged: dict[str, Any] = {}
    for path in files:
        state = load_state(path)
        merged.update({k: v for k, v in state.items() if k in ("encoder", "policy")})
    return merged


def find_checkpoints(folders: Iterable[Path], *, recursive: bool = True) -> list[Checkpoint]:
    """Checkpoint files in ``folders`` (recursively by default), grouped by frame count, in
    frame order."""
    found: dict[int, list[Path]] = {}
    for folder in dict.fromkeys(Path(f) for f in folders):
        if not folder.is_dir():
            continue
        for p in sorted(folder.rglob("*.npz") if recursive else folder.glob("*.npz")):
            parsed = parse_checkpoint_name(p.name)
            if parsed is not None:
                found.setdefault(parsed[1], []).append(p)
    return [Checkpoint(frames, tuple(files)) for frames, files in sorted(found.items())]


def newest_checkpoint(folder: Path, node: str) -> Path | None:
    """The checkpoint of ``node`` with the most frames directly in ``folder`` (None: none)."""
    best: tuple[int, Path] | None = None
    for p in Path(folder).glob(f"{node}_*.npz"):
        parsed = parse_checkpoint_name(p.name)
        if parsed is not None and parsed[0] == node and (best is None or parsed[1] > best[0]):
            best = (parsed[1], p)
    return None if best is None else best[1]


def agent_from_parts(parts: dict[str, Any]) -> AecAgent:
    """``AecAgent.from_state(parts)``: the agent with the configuration saved with the state
    (the agent module is imported only when an agent is needed)."""
    from aec_nodes.agent import AecAgent

    return AecAgent.from_state(parts)


def load_agent(files: Iterable[Path]) -> AecAgent:
    """An :class:`aec_nodes.agent.AecAgent` rebuilt from the merged parts of ``files``."""
    return agent_from_parts(merged_parts(files))
