"""What every node's command line shares: signals, exit codes, summaries."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into the same clean path as Ctrl-C."""


# the signal this process was asked to stop by (0: none): set before the handler raises,
# so an exception swallowed where it was raised (an at-fork handler, a __del__, a weakref
# callback: Python ignores exceptions there) is raised again at the next safe point
_received = [0]
_deferring = [0]  # depth of deferred_interrupts() blocks: the handlers only take note


@contextlib.contextmanager
def deferred_interrupts(*, raise_after: bool = True) -> Any:
    """SIGINT and SIGTERM are noted but not raised inside the block, and raised at its end
    (``raise_after``; a cleanup that is already on its way out passes False). For what must
    not be cut in half: a process pool being created (an interrupt raised inside its
    constructor leaves the workers it forked running, orphaned, waiting on their queue) or
    terminated. Blocking the signals is not enough there: a process-directed signal goes to
    any thread that does not block it, and Python runs the handler in the main thread. Only
    our handlers defer (:func:`install_signal_handlers`); without them the block changes
    nothing."""
    _deferring[0] += 1
    try:
        yield
    finally:
        _deferring[0] -= 1
    if raise_after and not _deferring[0]:
        check_interrupted()


# modules an exception must never be raised in: the compiler calls back into Python from C
# (llvmlite's object cache through ctypes), where an exception is printed and dropped and
# the C side goes on with what it did not get (seen: a segmentation fault, exit -11, after
# Ctrl-C while a kernel was being loaded)
_NO_RAISE_IN = ("numba", "llvmlite")
RETRY_S = 0.02  # how often an interrupt held back out of the compiler is tried again


def _in_compiler(frame: Any) -> bool:
    """Whether ``frame`` or any frame below it runs code of :data:`_NO_RAISE_IN`."""
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if name.partition(".")[0] in _NO_RAISE_IN:
            return True
        frame = frame.f_back
    return False


def _raise_for(signum: int, frame: Any) -> None:
    """Raise the interrupt for ``signum``, unless the interrupted code may not take one: in
    a :func:`deferred_interrupts` block it waits for the block's end; inside the compiler,
    a timer tries again every :data:`RETRY_S` s until the compiler has returned, so a
    Ctrl-C during a kernel's compilation or loading lands just after it."""
    if _deferring[0]:
        return
    if _in_compiler(frame):
        signal.setitimer(signal.ITIMER_REAL, RETRY_S)
        return
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt


def install_signal_handlers() -> None:
    """SIGTERM raises :class:`Terminated`, SIGINT KeyboardInterrupt (even when this process
    started with SIGINT ignored: a background job of a non-interactive shell, whose children
    inherit that, and the launcher stops its nodes with SIGINT first). Either is also
    remembered, for :func:`check_interrupted`, and never raised inside the compiler
    (:func:`_raise_for`)."""
    def on_signal(signum: int, frame: Any) -> None:
        _received[0] = signum
        _raise_for(signum, frame)

    def on_retry(signum: int, frame: Any) -> None:
        if _received[0]:
            _raise_for(_received[0], frame)

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGALRM, on_retry)


def interrupted() -> bool:
    """Whether SIGINT or SIGTERM has arrived since :func:`install_signal_handlers`."""
    return _received[0] != 0


def check_interrupted() -> None:
    """A safe point of a long loop: raise the interrupt again if one arrived and was lost
    (the handler's exception swallowed where it was raised)."""
    if _received[0] == signal.SIGTERM:
        raise Terminated()
    if _received[0]:
        raise KeyboardInterrupt


def summary_fallback(path: str | Path) -> Path:
    """Where a summary goes when its own path cannot be written (a full or read-only disk):
    the system's temporary folder, named after the intended path (the launcher looks there
    too)."""
    flat = str(Path(path).resolve()).strip("/").replace("/", "_")
    return Path(tempfile.gettempdir()) / "swingloop-summaries" / flat


def write_summary(path: str | None, summary: dict[str, Any]) -> None:
    """Write the summary JSON atomically; when that fails, say so on stderr and write it to
    :func:`summary_fallback` instead (and to stderr when even that fails)."""
    if not path:
        return
    text = json.dumps(summary, indent=1)
    try:
        _write_atomic(Path(path), text)
        return
    except OSError as e:
        reason = f"cannot write the summary to {path} ({e.strerror})"
    alt = summary_fallback(path)
    try:
        _write_atomic(alt, text)
        say(f"{reason}; it is in {alt}")
    except OSError:
        say(f"{reason}; here it is:\n{text}")


def _write_atomic(p: Path, text: str) -> None:
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(p)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def say(msg: str) -> None:
    """A line on stderr that survives a stderr on a full disk (then it is lost, not fatal)."""
    with contextlib.suppress(OSError):
        print(msg, file=sys.stderr, flush=True)


def err(prog: str, msg: str) -> None:
    say(f"{prog}: error: {msg}")


def check_speed(speed: float) -> None:
    from swingloop.bus.errors import ParameterError

    if not (0 < speed < 1e6):
        raise ParameterError(f"--speed {speed!r} must be in (0, 1e6)")


def guarded(prog: str, body: Callable[[], int]) -> int:
    """Run a node's main body with SIGTERM handled and errors mapped to exit codes:
    bad arguments or scenario 2, bus or run failure 1, interrupted 130."""
    from swingloop.bus.errors import ParameterError, SwingloopError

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
