"""The generated blocks of a document: text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``, read and rewritten (``swingloop.docs`` lists who writes which)."""

from __future__ import annotations

from pathlib import Path


def block(text: str, name: str) -> str:
    """The generated block ``name`` of a document (without its markers)."""
    a, b = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
    i, j = text.index(a) + len(a), text.index(b)
    return text[i:j].rstrip("\n")


def replace_block(path: Path, name: str, body: str) -> None:
    """Rewrite block ``name`` of the file at ``path`` with ``body``."""
    text = path.read_text(encoding="utf-8")
    a, b = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
    i, j = text.index(a) + len(a), text.index(b)
    path.write_text(text[:i] + body.rstrip("\n") + "\n" + text[j:], encoding="utf-8")
