"""What every node's command line shares: signals, exit codes, summaries."""

from __future__ import annotations

import json
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into the same clean path as Ctrl-C."""


def install_signal_handlers() -> None:
    def on_term(signum: int, frame: Any) -> None:
        raise Terminated()

    signal.signal(signal.SIGTERM, on_term)


def write_summary(path: str | None, summary: dict[str, Any]) -> None:
    if path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(json.dumps(summary, indent=1), encoding="utf-8")
        tmp.replace(p)


def err(prog: str, msg: str) -> None:
    print(f"{prog}: error: {msg}", file=sys.stderr, flush=True)


def check_speed(speed: float) -> None:
    from bus.errors import ParameterError

    if not (0 < speed < 1e6):
        raise ParameterError(f"--speed {speed!r} must be in (0, 1e6)")


def guarded(prog: str, body: Callable[[], int]) -> int:
    """Run a node's main body with SIGTERM handled and errors mapped to exit codes:
    bad arguments or scenario 2, bus or run failure 1, interrupted 130."""
    from bus.errors import ParameterError, SwingloopError

    install_signal_handlers()
    try:
        return body()
    except ParameterError as e:
        err(prog, str(e))
        return EXIT_USAGE
    except SwingloopError as e:
        err(prog, str(e))
        return EXIT_FAIL
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
