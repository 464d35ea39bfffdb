"""Checkpoint files of a run: their names, finding them, complete sets, loading an agent.

A learner saves its state after ``frames`` processed frames as ``<node>_<frames:08d>.npz``
(:func:`aec_nodes.state.save_state`, written atomically through a ``*.npz.tmp.npz`` file that a
killed run can leave behind), the head as ``sim_head_<frames:08d>.json``; files of different
nodes taken at the same frame share the suffix and are evaluated (or resumed) together. The
name rule is :mod:`aec_wire.checkpoint_files` (the head node imports nothing of aec_nodes),
re-exported here.

A *checkpoint set* is the files of every saving node of a graph at one frame. Each file is
written atomically, so a set is complete exactly when every node's file for that frame exists
(and says that frame inside): a run killed between two nodes' files leaves an incomplete set,
which :func:`newest_complete_set` passes over for the one before. No rclpy: the nodes, the
launcher, the main job and the offline evaluation all use this module.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aec_nodes.state import StateFormatError, load_state
from aec_wire.checkpoint_files import SUFFIXES, checkpoint_name, parse_checkpoint_name

if TYPE_CHECKING:
    from aec_nodes.agent import AecAgent

__all__ = [
    "Checkpoint",
    "agent_from_parts",
    "checkpoint_frames",
    "checkpoint_name",
    "complete_sets",
    "find_checkpoints",
    "load_agent",
    "merged_parts",
    "newest_checkpoint",
    "newest_complete_set",
    "parse_checkpoint_name",
]

@dataclass(frozen=True)
class Checkpoint:
    """The state files saved after ``frames`` frames (``<node>_<frames:08d>.npz``, any node)."""

    frames: int
    files: tuple[Path, ...]

    def parts(self) -> dict[str, Any]:
        """The merged ``encoder`` / ``policy`` parts of the files (others ignored)."""
        return merged_parts(self.files)


def merged_parts(files: Iterable[Path]) -> dict[str, Any]:
    """The ``encoder`` and ``policy`` parts of state files, merged (later files win; the
    head's ``.json`` state is not an agent's and is skipped)."""
    merged: dict[str, Any] = {}
    for path in files:
        if Path(path).suffix == ".json":
            continue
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


def newest_checkpoint(folder: Path, node: str,
                      suffixes: Sequence[str] = SUFFIXES) -> Path | None:
    """The checkpoint of ``node`` with the most frames directly in ``folder`` (None: none),
    among files ending in one of ``suffixes``."""
    best: tuple[int, Path] | None = None
    for p in (p for suffix in suffixes for p in Path(folder).glob(f"{node}_*{suffix}")):
        parsed = parse_checkpoint_name(p.name)
        if parsed is not None and parsed[0] == node and (best is None or parsed[1] > best[0]):
            best = (parsed[1], p)
    return None if best is None else best[1]


def checkpoint_frames(path: Path) -> int:
    """The frame count a checkpoint file says it was saved at (``node/frames`` of a state
    file, ``frames`` of the head's JSON); raises StateFormatError for a file without one."""
    path = Path(path)
    try:
        if path.suffix == ".json":
            return int(json.loads(path.read_text())["frames"])
        return int(load_state(path)["node"]["frames"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StateFormatError(f"{path}: expected a checkpoint that names its frame: {exc}") from exc


def complete_sets(folder: Path, nodes: Sequence[str]) -> list[Checkpoint]:
    """The checkpoint sets in ``folder`` (not recursive) holding a file of every node of
    ``nodes`` at the same frame, in frame order; files that do not say their frame inside are
    not counted (each is written atomically, so this only happens to a foreign file)."""
    if not nodes:
        msg = "expected the nodes a checkpoint set must hold, got none"
        raise ValueError(msg)
    by_frame: dict[int, dict[str, Path]] = {}
    for p in sorted(Path(folder).glob("*")):
        parsed = parse_checkpoint_name(p.name)
        if parsed is not None and parsed[0] in nodes:
            by_frame.setdefault(parsed[1], {})[parsed[0]] = p
    return [Checkpoint(frames, tuple(files[n] for n in nodes))
            for frames, files in sorted(by_frame.items()) if len(files) == len(set(nodes))]  # fmt: skip


def newest_complete_set(folder: Path, nodes: Sequence[str]) -> Checkpoint | None:
    """The newest checkpoint set in ``folder`` with a file of every node of ``nodes``, each
    saying that frame inside (None: there is none). A run killed between two nodes' files of
    a frame leaves that frame's set incomplete: the set before it is returned."""
    for cp in reversed(complete_sets(folder, nodes)):
        try:
            if all(checkpoint_frames(p) == cp.frames for p in cp.files):
                return cp
        except StateFormatError:
            continue
    return None


def agent_from_parts(parts: dict[str, Any]) -> AecAgent:
    """``AecAgent.from_state(parts)``: the agent with the configuration saved with the state
    (the agent module is imported only when an agent is needed)."""
    from aec_nodes.agent import AecAgent

    return AecAgent.from_state(parts)


def load_agent(files: Iterable[Path]) -> AecAgent:
    """An :class:`aec_nodes.agent.AecAgent` rebuilt from the merged parts of ``files``."""
    return agent_from_parts(merged_parts(files))
