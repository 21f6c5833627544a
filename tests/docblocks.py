"""The fenced code blocks of the README and the docs, and what their leading comment lines
say about them (docs/contributing.md, "Code blocks")."""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", ROOT / "BENCHMARKS.md",
         *sorted((ROOT / "docs").rglob("*.md"))]

LANGUAGES = ("bash", "python", "toml", "json", "json5", "text")
NEEDS = ("root", "two machines", "a display", "your files", "a running plant", "minutes")
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>`{3,}|~{3,})(?P<info>.*)$")
COMMENT = {"bash": "#", "python": "#", "toml": "#", "json5": "//"}


@dataclass
class Block:
    page: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    file: str | None = None  # `# file: NAME`
    slow: bool = False  # `# slow`
    ci: bool = False  # `# run by .ci/run as written`
    needs: str | None = None  # `# needs: WHAT`
    problems: list[str] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT).as_posix()}:{self.line}"

    @property
    def runs(self) -> bool:
        """Run by a test (not text, not a saved file, not unrunnable, not CI's)."""
        return (self.lang != "text" and self.file is None and self.needs is None
                and not self.ci)


def blocks(page: Path) -> list[Block]:
    """Every fenced block of ``page``, in order, its markers read."""
    out: list[Block] = []
    lines = page.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence = len(m["indent"]), m["fence"]
        body, j = [], i + 1
        while j < len(lines) and not (lines[j].strip().startswith(fence)
                                      and lines[j].strip().strip(fence[0]) == ""):
            body.append(lines[j][indent:] if lines[j][:indent].strip() == "" else lines[j])
            j += 1
        info = m["info"].strip()
        b = Block(page, i + 1, info.split()[0] if info else "", "\n".join(body) + "\n")
        _markers(b)
        out.append(b)
        i = j + 1
    return out


def _markers(b: Block) -> None:
    if b.lang not in LANGUAGES:
        b.problems.append(f"language {b.lang!r} is not one of {', '.join(LANGUAGES)} "
                          "(`text` for output, formulas, trees)")
        return
    mark = COMMENT.get(b.lang)
    if mark is None:
        return
    for line in b.text.splitlines():
        s = line.strip()
        if not s.startswith(mark):
            break
        s = s[len(mark):].strip()
        if s.startswith("file:"):
            b.file = s[5:].strip()
        elif s == "slow" or s.startswith("slow:"):
            b.slow = True
        elif s == "run by .ci/run as written":
            b.ci = True
        elif s.startswith("needs:"):
            what = s[6:].strip()
            b.needs = next((n for n in NEEDS if what == n or what.startswith(n + " ")), None)
            if b.needs is None:
                b.problems.append(f"needs: {what!r}: not one of {', '.join(NEEDS)}")


def all_blocks() -> list[Block]:
    return [b for page in PAGES for b in blocks(page)]


def commands(script: str) -> list[list[str]]:
    """The simple commands of a shell script, as words (continuations joined, comments,
    redirections and environment assignments dropped, ``sudo`` and ``!`` taken off)."""
    text = script.replace("\\\n", " ")
    out = []
    for line in text.splitlines():
        try:
            words = shlex.split(line, comments=True)
        except ValueError:
            continue
        cmd: list[str] = []
        for w in [*words, ";"]:
            if w in (";", "&&", "||", "|", "&"):
                if cmd:
                    out.append(cmd)
                cmd = []
            else:
                cmd.append(w)
    cleaned = []
    for cmd in out:
        while cmd and (re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", cmd[0]) or cmd[0] in ("sudo", "!")):
            cmd = cmd[1:]
        cmd = [w for k, w in enumerate(cmd) if not re.match(r"^\d?[<>]", w)
               and not (k > 0 and re.match(r"^\d?[<>]", cmd[k - 1]))]
        if cmd:
            cleaned.append(cmd)
    return cleaned
