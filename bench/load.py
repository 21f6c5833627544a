"""Run a command beside CPU-bound processes: the load a shared CI runner puts on a test.

    python -m bench.load [--procs 2] [--max-seconds 3600] -- COMMAND ...

Starts ``--procs`` busy loops (pure-Python arithmetic, one process each, so on a 2-core
machine two of them take a core each), runs COMMAND, then stops the loops by their own
process ids. The loops also stop by themselves after ``--max-seconds`` (bounded in time even
if this script is killed), and on Ctrl-C. Exits with COMMAND's exit code.

Used for the loaded-machine evidence in BENCHMARKS.md and the closing notes: the test suite
must pass with ``python -m bench.load -- .venv/bin/python -m pytest -q``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

BUSY = ("import time, sys\n"
        "end = time.monotonic() + float(sys.argv[1])\n"
        "x = 0\n"
        "while time.monotonic() < end:\n"
        "    for i in range(100_000):\n"
        "        x = (x * 1103515245 + i) % 2147483648\n")


def start_load(procs: int, max_seconds: float) -> list[subprocess.Popen[bytes]]:
    """``procs`` busy loops, each ending by itself after ``max_seconds``."""
    return [subprocess.Popen([sys.executable, "-c", BUSY, repr(max_seconds)],
                             stdin=subprocess.DEVNULL) for _ in range(procs)]


def stop_load(loops: list[subprocess.Popen[bytes]]) -> None:
    """Stop the loops this script started (by pid), and reap them."""
    for p in loops:
        if p.poll() is None:
            p.terminate()
    for p in loops:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--procs", type=int, default=2, help="busy loops to start (default 2)")
    ap.add_argument("--max-seconds", type=float, default=3600.0,
                    help="the loops stop by themselves after this long (default 3600)")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND ...")
    a = ap.parse_args(argv)
    cmd = a.command[1:] if a.command[:1] == ["--"] else a.command
    if not cmd:
        ap.error("give the command to run after --")
    # the command gets SIGINT's default even when this script runs as a background job of a
    # non-interactive shell (where SIGINT starts ignored, and children inherit that)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    loops = start_load(a.procs, a.max_seconds)
    print(f"load: {a.procs} busy loop(s), pids {', '.join(str(p.pid) for p in loops)}, "
          f"at most {a.max_seconds:g} s", file=sys.stderr, flush=True)
    t0 = time.monotonic()
    try:
        child = subprocess.Popen(cmd)
        try:
            code = child.wait()
        except KeyboardInterrupt:
            # a terminal's Ctrl-C reached the command too; a SIGINT to this script alone did
            # not: pass it on if the command is still running after a moment
            try:
                code = child.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                child.send_signal(signal.SIGINT)
                code = child.wait()
    finally:
        stop_load(loops)
    print(f"load: command exited {code} after {time.monotonic() - t0:.0f} s; loops stopped",
          file=sys.stderr, flush=True)
    return code if code >= 0 else 128 - code


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
