"""`swingloop schema`: the JSON Schema of every message of the wire contract."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import MESSAGE_TYPES, SCHEMA_VERSION, json_schema

NAME = "schema"
HELP = ("write the JSON Schema of every wire message (one file per message type) for "
        "controllers written in any language; see docs/WIRE.md")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out", default="schema", help="output folder (default ./schema)")


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ParameterError(f"--out {out}: {e.strerror}") from None
    for cls in MESSAGE_TYPES:
        path = out / f"{cls.__name__}.schema.json"
        schema = {"$comment": f"swingloop wire schema version {SCHEMA_VERSION}",
                  **json_schema(cls)}
        path.write_text(json.dumps(schema, indent=1) + "\n", encoding="utf-8")
        print(path)
    return EXIT_OK
