"""Generated blocks in the documentation's pages: a command writes its tables between two
marker lines of a Markdown page, and the rest of the page stays as it was written.

:func:`replace_block` is the text operation, :func:`write_block` applies it to a file
atomically (a temporary file, then a rename). ``aec_nodes.fault_report`` writes
docs/reliability.md this way, ``aec_nodes.evaluation.sweep_report --docs`` docs/results.md.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["replace_block", "write_block"]


def replace_block(text: str, block: str, begin: str, end: str) -> str:
    """``text`` with what lies between the lines ``begin`` and ``end`` replaced by ``block``.

    A page without the markers gets them (with ``block``) before its first ``## `` section, or
    at its end. ValueError if the markers are there but not once each, in order.
    """
    begins, ends = text.count(begin), text.count(end)
    body = f"{begin}\n{block.rstrip()}\n{end}"
    if begins == ends == 0:
        found = re.search(r"^## ", text, re.MULTILINE)
        if found is None:
            return text.rstrip("\n") + "\n\n" + body + "\n"
        return text[: found.start()] + body + "\n\n" + text[found.start() :]
    start, stop = text.find(begin), text.find(end)
    if begins != 1 or ends != 1 or stop < start:
        msg = f"expected the markers {begin!r} and {end!r} once each, in order"
        raise ValueError(msg)
    return text[:start] + body + text[stop + len(end) :]


def write_block(page: Path, block: str, begin: str, end: str) -> None:
    """Write ``block`` into ``page`` between the markers (:func:`replace_block`), atomically;
    a page that does not exist yet is created. ValueError (and nothing written) if the
    page's markers are out of order or repeated."""
    page = Path(page)
    text = page.read_text() if page.exists() else ""
    new = replace_block(text, block, begin, end)
    tmp = page.with_name(page.name + ".tmp")
    tmp.write_text(new)
    tmp.replace(page)
