"""Where a run's bag and checkpoints are: a bag directory, a bare ``.mcap`` or a run folder."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from aec_nodes.checkpoints import Checkpoint, find_checkpoints
from aec_nodes.evaluation.config import EvaluationError

__all__ = ["RunPaths", "resolve_run"]


@dataclass(frozen=True)
class RunPaths:
    """Where a run's bag and checkpoints are."""

    name: str
    root: Path
    bag: Path
    checkpoints: list[Checkpoint] = field(default_factory=list)


def _is_bag(path: Path) -> bool:
    return (path.is_file() and path.suffix == ".mcap") or (
        path.is_dir() and ((path / "metadata.yaml").exists() or any(path.glob("*.mcap")))
    )


def resolve_run(path: Path | str) -> RunPaths:
    """A bag (directory or bare ``.mcap``) or a run folder holding one bag -> :class:`RunPaths`.

    Checkpoints are looked for in the run folder (recursively): the bag directory itself, the
    folder of a bare ``.mcap``, or the folder around the bag; plus a ``checkpoints/`` folder
    beside a bag directory.

    Raises
    ------
    EvaluationError
        Missing path, or neither a bag nor a folder with exactly one bag in it.
    """
    p = Path(path)
    if not p.exists():
        raise EvaluationError(f"{p}: no such file or directory")
    if _is_bag(p):
        bag = p
        root = p.parent if p.is_file() else p
        folders = [root] + ([p.parent / "checkpoints"] if p.is_dir() else [])
    elif p.is_dir():
        bags = [c for c in sorted(p.iterdir()) if _is_bag(c)]
        if len(bags) != 1:
            found = ", ".join(b.name for b in bags) or "none"
            msg = (f"{p}: not a bag or run folder: expected metadata.yaml or .mcap files, or one "
                   f"bag in it; found {found}")  # fmt: skip
            raise EvaluationError(msg)
        bag, root, folders = bags[0], p, [p]
    else:
        raise EvaluationError(f"{p}: not a bag: expected a bag directory, a .mcap file or a run folder")
    name = root.name if root != bag else bag.name
    return RunPaths(name=name, root=root, bag=bag, checkpoints=find_checkpoints(folders))
