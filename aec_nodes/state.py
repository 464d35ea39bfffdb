"""One versioned ``.npz`` file for every learned quantity of an agent (or of one part of it).

Layout: nested ``state_dict`` trees are flattened to ``"part/sub/key"`` array entries, plus
``__format__`` (``"aec-state"``) and ``__version__``. Strings (configs, RNG states) are stored as
0-d unicode arrays holding JSON, so the file loads with ``allow_pickle=False`` and never runs
code. Loading a file of another format or version raises :class:`StateFormatError`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FORMAT",
    "VERSION",
    "StateFormatError",
    "save_state",
    "load_state",
    "rng_state",
    "set_rng_state",
]

FORMAT = "aec-state"
VERSION = 1
_SEP = "/"


class StateFormatError(ValueError):
    """The file is not an agent state this code can load."""


def rng_state(rng: np.random.Generator) -> np.ndarray:
    """The generator's full state as a 0-d JSON string array (exact resume)."""
    return np.array(json.dumps(rng.bit_generator.state))


def set_rng_state(rng: np.random.Generator, state: np.ndarray) -> None:
    """Restore :func:`rng_state` output into ``rng`` (same bit generator type)."""
    st = json.loads(str(np.asarray(state)))
    expected = type(rng.bit_generator).__name__
    if st.get("bit_generator") != expected:
        msg = f"expected an RNG state of {expected}, got {st.get('bit_generator')!r}"
        raise StateFormatError(msg)
    rng.bit_generator.state = st


def _flatten(tree: dict[str, Any], prefix: str, out: dict[str, np.ndarray]) -> None:
    for key, value in tree.items():
        if _SEP in key or key.startswith("__"):
            raise ValueError(f"expected state keys without {_SEP!r} or leading '__', got {key!r}")
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            _flatten(value, name + _SEP, out)
        else:
            out[name] = np.asarray(value)


def save_state(path: str | os.PathLike[str], parts: dict[str, dict[str, Any]]) -> Path:
    """Write ``parts`` (e.g. ``{"encoder": enc.state_dict(), "policy": pol.state_dict()}``).

    The file is written to a temporary name, flushed to disk (fsync) and renamed, so a crash
    never leaves a half file under ``path``.
    Returns the path written (``.npz`` appended if missing).
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    flat: dict[str, np.ndarray] = {}
    _flatten(parts, "", flat)
    flat["__format__"] = np.array(FORMAT)
    flat["__version__"] = np.array(VERSION)
    tmp = path.with_name(path.name + ".tmp.npz")
    with open(tmp, "wb") as fh:
        np.savez(fh, **flat)
        fh.flush()
        os.fsync(fh.fileno())  # the bytes are on disk before the name points at them
    os.replace(tmp, path)
    _fsync_folder(path.parent)
    return path


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the filesystem allows opening folders)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def load_state(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a file written by :func:`save_state` back into the nested ``parts`` dict."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise StateFormatError(f"{path} is not a readable .npz state file: {exc}") from exc
    with data:
        keys = set(data.files)
        if "__format__" not in keys or str(data["__format__"]) != FORMAT:
            raise StateFormatError(f"{path} is not an {FORMAT!r} file")
        version = int(data["__version__"])
        if version != VERSION:
            msg = f"{path} has state version {version}, this code reads version {VERSION}"
            raise StateFormatError(msg)
        tree: dict[str, Any] = {}
        for key in keys - {"__format__", "__version__"}:
            node = tree
            *parents, leaf = key.split(_SEP)
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = data[key]
    return tree
