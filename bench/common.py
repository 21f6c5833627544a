"""Shared helpers: machine description, repeated timing, BENCHMARKS.md sections."""

from __future__ import annotations

import re
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from swingloop.sysinfo import machine

ROOT = Path(__file__).resolve().parent.parent
BENCH_FILE = ROOT / "BENCHMARKS.md"


def timeit(fn: Callable[[], object], repeat: int = 5) -> tuple[float, float]:
    """(median, min) wall seconds over ``repeat`` runs (timings here are noisy: use medians)."""
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts)


def write_section(name: str, body: str, command: str) -> None:
    """Replace (or append) the section ``name`` of BENCHMARKS.md."""
    text = BENCH_FILE.read_text() if BENCH_FILE.exists() else (
        "# Benchmarks\n\nMeasured, not asserted: every table says the machine and the command "
        "that produced it. Timings on a shared 2-core VM are noisy; medians of repeats.\n")
    start, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"
    block = f"{start}\n{body.rstrip()}\n\n_Machine: {machine()}; {time.strftime('%Y-%m-%d')}; " \
            f"command: `{command}`_\n{end}"
    pat = re.compile(re.escape(start) + r".*?" + re.escape(end), re.S)
    if pat.search(text):
        text = pat.sub(lambda _m: block, text)
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    BENCH_FILE.write_text(text)
