"""The command reference (``docs/reference/commands.md``), written from the argument parsers
themselves: every ``swingloop`` command and the node processes, each flag with its help.

The usage lines are built here from the parsers' actions, not from argparse's own help
formatter, so the text does not depend on the terminal's width or on the Python version.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterator

WRAP = 88  # usage lines are wrapped to this width


def parsers() -> Iterator[tuple[str, str, argparse.ArgumentParser]]:
    """(program, one-line help, parser) of every command a user runs: the ``swingloop``
    commands in their own order, then the node processes started by hand."""
    from controller_node.__main__ import parser as controller_parser
    from plant_node.__main__ import parser as plant_parser
    from swingloop.c37118.__main__ import parser as c37118_parser
    from swingloop.cli import build_parser

    top = build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help or "" for a in sub._choices_actions}
    for name, p in sub.choices.items():
        yield f"swingloop {name}", helps[name].replace("%%", "%"), p
    for p in (plant_parser(), controller_parser(), c37118_parser()):
        yield p.prog, (p.description or "").split(". ")[0].rstrip(".") + ".", p


def _metavar(a: argparse.Action) -> str:
    if a.metavar is not None:
        return a.metavar if isinstance(a.metavar, str) else " ".join(a.metavar)
    if a.choices is not None:
        return "{" + ",".join(map(str, a.choices)) + "}"
    return a.dest.upper()


def _takes_value(a: argparse.Action) -> bool:
    return a.nargs != 0


def _usage_item(a: argparse.Action) -> str:
    if not a.option_strings:
        m = _metavar(a)
        if a.nargs == "?":
            return f"[{m}]"
        if a.nargs in ("*", argparse.REMAINDER):
            return f"[{m} ...]"
        if a.nargs == "+":
            return f"{m} [{m} ...]"
        return m
    flag = max(a.option_strings, key=len)
    text = f"{flag} {_metavar(a)}" if _takes_value(a) else flag
    return text if a.required else f"[{text}]"


def _actions(p: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in p._actions if a.help != argparse.SUPPRESS
            and not isinstance(a, argparse._HelpAction)]


def usage(prog: str, p: argparse.ArgumentParser) -> str:
    """The usage line, wrapped at ``WRAP`` columns with a hanging indent."""
    lines, line = [], prog
    for item in map(_usage_item, _actions(p)):
        if len(line) + 1 + len(item) > WRAP and line.strip():
            lines.append(line)
            line = " " * (len(prog.split(" ")[0]) + 1) + item
        else:
            line += " " + item
    lines.append(line)
    return "\n".join(lines)


def _help(a: argparse.Action, prog: str) -> str:
    text = a.help or ""
    if "%" in text:
        params = {**vars(a), "prog": prog, "default": a.default}
        if a.choices is not None:
            params["choices"] = ", ".join(map(str, a.choices))
        text = text % params
    return " ".join(text.split())


def _flag(a: argparse.Action) -> str:
    if not a.option_strings:
        return f"`{_metavar(a)}`"
    names = ", ".join(a.option_strings)
    return f"`{names} {_metavar(a)}`" if _takes_value(a) else f"`{names}`"


def _escape(text: str) -> str:
    """Plain help text as Markdown: no HTML, no emphasis (``bus.priority_*``), no end of a
    table cell; code spans stay as written."""
    out, last = [], 0
    for m in re.finditer(r"`[^`]*`", text):
        out += [_plain(text[last:m.start()]), m.group(0)]
        last = m.end()
    return "".join([*out, _plain(text[last:])])


def _plain(text: str) -> str:
    for a, b in (("<", "&lt;"), (">", "&gt;"), ("*", "\\*"), ("|", "\\|")):
        text = text.replace(a, b)
    return text


def section(prog: str, p: argparse.ArgumentParser) -> str:
    """One command: its description, usage and every argument."""
    out = [f"## {prog}", "", _escape(" ".join((p.description or "").split())), "",
           "```text", usage(prog, p), "```", ""]
    for a in _actions(p):
        extra = ""
        if a.required and a.option_strings:
            extra = " Required."
        if a.nargs == argparse.REMAINDER or a.nargs == "*":
            extra += " Everything after it is taken as is."
        out.append(f"- {_flag(a)}: {_escape(_help(a, prog))}{extra}".rstrip())
    return "\n".join(out).rstrip() + "\n"


def anchor(prog: str) -> str:
    """The heading's anchor (GitHub's and the site's slug of ``## prog``)."""
    return "".join(c if c.isalnum() or c in "-_" else "-" if c == " " else ""
                   for c in prog.lower())


def commands_markdown() -> str:
    """The generated part of docs/reference/commands.md: an index, then every command."""
    items = list(parsers())
    index = [f"| [`{prog}`](#{anchor(prog)}) | {_escape(' '.join(h.split()))} |"
             for prog, h, _ in items]
    body = [section(prog, p) for prog, _, p in items]
    return ("| command | what it does |\n|---|---|\n" + "\n".join(index) + "\n\n"
            + "\n".join(body))
