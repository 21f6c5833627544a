"""`swingloop reproduce`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import (
    add_scenario,
    add_study,
    load,
    progress,
)

NAME = "reproduce"
HELP = ("regenerate every result of the paper into docs/REPRODUCTION.md with PNG figures "
        "(Figs 9a-c, 10, 13, 14 analogues)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--out", default="docs", help="output folder (default docs)")
    add_study(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.reproduce import reproduce

    scn = load(args)
    with progress(0, "reproduce", not args.no_progress) as bar:
        path, res = reproduce(scn, Path(args.out), jobs=args.jobs, progress=bar,
                              readme=readme_of(Path(args.out)))
    c = res.cct
    print(f"wrote {path} and its figures in {res.wall_s:.0f} s of studies")
    print(f"  CCT: uncontrolled {c['none'].cct_s:.4f} s, SMES {c['smes'].cct_s:.4f} s, "
          f"SSSC {c['sssc'].cct_s:.4f} s (paper 0.294 / 0.373 / 0.330)")
    return EXIT_OK


def readme_of(out: Path, block: str = "results") -> Path | None:
    """The page of the project that has the ``block`` markers: its README beside the docs
    folder ``out``, or a page of the user guide (``out``/guide); None when none has."""
    for p in (out.resolve().parent / "README.md", *sorted((out / "guide").glob("*.md"))):
        try:
            if f"<!-- {block}:start -->" in p.read_text(encoding="utf-8"):
                return p
        except OSError:
            continue
    return None
